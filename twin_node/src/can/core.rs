//! The bridge's logic without sockets: PLC samples to frames, frames to setpoints, the
//! counter checks and the stale-command watchdog. Deterministic, so tested on any host.

use super::stats::CanStats;
use crate::runtime::{SetpointRequest, Source, TwinEvent};
use dem_core::plant::{PlcSample, Setpoint, VibrationState};
use msgs::can::{self, CanError, CounterCheck, Frame};
use std::sync::Arc;

/// A frame as read from the socket, reduced to what the bridge needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RxFrame<'a> {
    /// A data frame.
    Data {
        /// Identifier (29 or 11 bits, no flags).
        id: u32,
        /// 29-bit identifier.
        extended: bool,
        /// Payload.
        data: &'a [u8],
    },
    /// A remote (RTR) frame.
    Remote {
        /// Identifier.
        id: u32,
    },
    /// An error frame (error class bits of the identifier).
    Error {
        /// Error class.
        class: u32,
    },
}

/// What a received frame amounted to.
#[derive(Clone, Debug, PartialEq)]
pub enum RxOutcome {
    /// A valid command: hand it to the runtime.
    Setpoint(SetpointRequest),
    /// Not a command (another node's traffic), counted.
    Ignored,
    /// Refused and counted.
    Rejected(CanError),
    /// An error frame, counted.
    ErrorFrame,
}

/// Settings of the bridge logic.
#[derive(Clone, Copy, Debug)]
pub struct CoreConfig {
    /// A command stream is stale after this much simulated time without a valid frame, s.
    pub command_timeout_s: f64,
}

impl Default for CoreConfig {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.3,
        }
    }
}

/// One command stream (vibration or speed): its counter check and watchdog.
#[derive(Debug, Default)]
struct Stream {
    counter: CounterCheck,
    /// Simulated time of the last valid frame; `None` = not armed (never heard, or fallen
    /// back): the watchdog only guards a stream that a PLC has started.
    last_s: Option<f64>,
}

/// The bridge logic.
#[derive(Debug)]
pub struct BridgeCore {
    config: CoreConfig,
    stats: Arc<CanStats>,
    vibration: Stream,
    speed: Stream,
    /// Latest simulated time heard from the runtime.
    sim_time_s: f64,
    /// Travelled distance for the speed-and-distance messages, m.
    distance_m: f64,
    last_plc_s: Option<f64>,
    status_counter: u8,
    setpoints_counter: u8,
    /// Source of the last accepted setpoint (SetpointSource values).
    last_source: u8,
}

/// SetpointSource value of a source.
fn source_code(s: Source) -> u8 {
    match s {
        Source::Ros => 1,
        Source::Can => 2,
        Source::Replay => 3,
        Source::Fallback => 4,
    }
}

impl BridgeCore {
    /// A fresh bridge logic counting into `stats`.
    pub fn new(config: CoreConfig, stats: Arc<CanStats>) -> Self {
        Self {
            config,
            stats,
            vibration: Stream::default(),
            speed: Stream::default(),
            sim_time_s: 0.0,
            distance_m: 0.0,
            last_plc_s: None,
            status_counter: 0,
            setpoints_counter: 0,
            last_source: 7,
        }
    }

    /// Handles a runtime event: the frames to send now (one set per PLC cycle), and the
    /// fallback setpoints the watchdog wants applied.
    pub fn on_event(&mut self, e: &TwinEvent) -> (Vec<(u32, [u8; 8])>, Vec<SetpointRequest>) {
        let mut frames = Vec::new();
        let mut fallbacks = Vec::new();
        match e {
            TwinEvent::Clock(t) => {
                self.sim_time_s = self.sim_time_s.max(*t);
                self.watchdog(&mut fallbacks);
            }
            TwinEvent::Plc(s) => {
                self.sim_time_s = self.sim_time_s.max(s.time_s);
                self.watchdog(&mut fallbacks);
                frames = self.frames(s);
            }
            TwinEvent::Accepted {
                time_s, request, ..
            } => {
                self.sim_time_s = self.sim_time_s.max(*time_s);
                self.last_source = source_code(request.source);
            }
            TwinEvent::Rejected { request, .. } if request.source == Source::Can => {
                CanStats::inc(&self.stats.setpoints_rejected);
            }
            _ => {}
        }
        (frames, fallbacks)
    }

    /// Stale-command check at the current simulated time.
    fn watchdog(&mut self, out: &mut Vec<SetpointRequest>) {
        let now = self.sim_time_s;
        let timeout = self.config.command_timeout_s;
        for (stream, setpoint, flag, what) in [
            (
                &mut self.vibration,
                Setpoint::VibrationHz(0.0),
                &self.stats.vibration_fallback,
                "vibration off (0 Hz)",
            ),
            (
                &mut self.speed,
                Setpoint::SpeedKmh(0.0),
                &self.stats.speed_fallback,
                "speed 0 km/h (the tractor decelerates through its lag)",
            ),
        ] {
            if let Some(last) = stream.last_s {
                if now - last > timeout + 1e-9 {
                    tracing::warn!(
                        "CAN command stale: no valid {} frame for {:.3} s of simulated time (timeout {timeout} s) at t = {now:.3} s; fallback: {what}",
                        if matches!(setpoint, Setpoint::VibrationHz(_)) { "VibrationCommand" } else { "SpeedCommand" },
                        now - last
                    );
                    stream.last_s = None;
                    // A restarted PLC may start its counter anywhere.
                    stream.counter.reset();
                    flag.store(true, std::sync::atomic::Ordering::Relaxed);
                    CanStats::inc(&self.stats.stale_fallbacks);
                    out.push(SetpointRequest {
                        setpoint,
                        source: Source::Fallback,
                    });
                }
            }
        }
    }

    /// The frames of one PLC cycle.
    fn frames(&mut self, s: &PlcSample) -> Vec<(u32, [u8; 8])> {
        let dt = self.last_plc_s.map_or(0.0, |l| (s.time_s - l).max(0.0));
        self.last_plc_s = Some(s.time_s);
        let v_mps = s.speed_kmh / 3.6;
        self.distance_m += v_mps * dt;
        let digging = s.depth_m > 0.0;
        let hitch = can::RearHitchStatus {
            position_pct: None,
            limit_status: 7,
            in_work: u8::from(digging),
            lower_link_force_pct: None,
            draft_n: Some(s.draught_n),
        };
        let wheel = can::WheelBasedSpeedDist {
            speed_mps: Some(v_mps),
            distance_m: Some(self.distance_m),
            max_time_of_power_min: None,
            direction: 1,
            key_switch: 3,
            start_stop: 3,
            operator_reversed: 3,
        };
        let ground = can::GroundBasedSpeedDist {
            speed_mps: Some(v_mps),
            distance_m: Some(self.distance_m),
            direction: 1,
        };
        let status = can::HarvesterStatus {
            draught_n: s.draught_n,
            frequency_hz: s.frequency_hz,
            speed_kmh: s.speed_kmh,
            depth_m: s.depth_m,
            counter: self.status_counter,
            vibration_state: match s.vibration_state {
                VibrationState::Off => 0,
                VibrationState::Ramping => 1,
                VibrationState::On => 2,
                VibrationState::Fault => 3,
            },
        };
        let setpoints = can::HarvesterSetpoints {
            amplitude_mm: s.amplitude_m * 1000.0,
            frequency_hz: s.frequency_setpoint_hz,
            speed_kmh: s.speed_setpoint_kmh,
            fallback: self
                .stats
                .vibration_fallback
                .load(std::sync::atomic::Ordering::Relaxed)
                || self
                    .stats
                    .speed_fallback
                    .load(std::sync::atomic::Ordering::Relaxed),
            source: self.last_source,
            counter: self.setpoints_counter,
        };
        self.status_counter = (self.status_counter + 1) & 0x0F;
        self.setpoints_counter = (self.setpoints_counter + 1) & 0x0F;
        vec![
            (can::REAR_HITCH_STATUS.id, hitch.encode()),
            (can::WHEEL_BASED_SPEED_DIST.id, wheel.encode()),
            (can::GROUND_BASED_SPEED_DIST.id, ground.encode()),
            (can::HARVESTER_STATUS.id, status.encode()),
            (can::HARVESTER_SETPOINTS.id, setpoints.encode()),
        ]
    }

    /// Handles one received frame: counts it, and returns the setpoint of a valid command.
    /// Never fails: bad traffic is counted and dropped.
    pub fn on_frame(&mut self, f: RxFrame<'_>) -> RxOutcome {
        let st = &self.stats;
        CanStats::inc(&st.rx_frames);
        let (id, data) = match f {
            RxFrame::Error { .. } => {
                CanStats::inc(&st.error_frames);
                return RxOutcome::ErrorFrame;
            }
            RxFrame::Remote { id } => {
                CanStats::inc(&st.remote_frames);
                return RxOutcome::Rejected(CanError::Remote { id });
            }
            RxFrame::Data {
                id,
                extended: false,
                ..
            } => {
                CanStats::inc(&st.unknown_id);
                return RxOutcome::Rejected(CanError::StandardId { id });
            }
            RxFrame::Data { id, data, .. } => (id, data),
        };
        let outcome = match can::decode(id, data) {
            Ok(Frame::VibrationCommand(c)) => Self::accept(
                &mut self.vibration,
                "VibrationCommand",
                c.counter,
                self.sim_time_s,
            )
            .map(|()| Setpoint::VibrationHz(c.frequency_hz)),
            Ok(Frame::SpeedCommand(c)) => {
                Self::accept(&mut self.speed, "SpeedCommand", c.counter, self.sim_time_s)
                    .map(|()| Setpoint::SpeedKmh(c.speed_kmh))
            }
            Ok(_) => {
                CanStats::inc(&st.foreign_status);
                return RxOutcome::Ignored;
            }
            Err(e) => Err(e),
        };
        match outcome {
            Ok(setpoint) => {
                CanStats::inc(&st.commands_accepted);
                let flag = match setpoint {
                    Setpoint::VibrationHz(_) => &st.vibration_fallback,
                    Setpoint::SpeedKmh(_) => &st.speed_fallback,
                };
                if flag.swap(false, std::sync::atomic::Ordering::Relaxed) {
                    tracing::info!("CAN command stream back: {setpoint:?} ends its fallback");
                }
                RxOutcome::Setpoint(SetpointRequest {
                    setpoint,
                    source: Source::Can,
                })
            }
            Err(e) => {
                let c = match &e {
                    CanError::BadLength { .. } => &st.bad_length,
                    CanError::BadChecksum { .. } => &st.bad_checksum,
                    CanError::RepeatedCounter { .. } => &st.repeated_counter,
                    CanError::StaleCounter { .. } => &st.stale_counter,
                    CanError::NotAvailable { .. } => &st.not_available,
                    _ => &st.unknown_id,
                };
                CanStats::inc(c);
                tracing::debug!("CAN frame 0x{id:08X} rejected: {e}");
                RxOutcome::Rejected(e)
            }
        }
    }

    /// Counter check of a command stream, arming its watchdog when accepted.
    fn accept(
        stream: &mut Stream,
        name: &'static str,
        counter: u8,
        now: f64,
    ) -> Result<(), CanError> {
        stream.counter.check(name, counter)?;
        stream.last_s = Some(now);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::can::{SpeedCommand, VibrationCommand};

    fn data(id: u32, d: &[u8]) -> RxFrame<'_> {
        RxFrame::Data {
            id,
            extended: true,
            data: d,
        }
    }

    fn vib(f: f64, c: u8) -> [u8; 8] {
        VibrationCommand {
            frequency_hz: f,
            counter: c,
        }
        .encode()
        .unwrap()
    }

    #[test]
    fn bad_traffic_is_counted_and_valid_frames_pass() {
        let stats = Arc::new(CanStats::default());
        let mut core = BridgeCore::new(CoreConfig::default(), stats.clone());
        let id = can::VIBRATION_COMMAND.id;
        let ok = |o: RxOutcome, hz: f64| {
            assert_eq!(
                o,
                RxOutcome::Setpoint(SetpointRequest {
                    setpoint: Setpoint::VibrationHz(hz),
                    source: Source::Can
                })
            )
        };
        ok(core.on_frame(data(id, &vib(10.0, 0))), 10.0);
        // Wrong length, bad checksum, repeated and stale counters, unknown ids, remote and
        // error frames, an 11-bit frame, n/a values.
        core.on_frame(data(id, &vib(11.0, 1)[..6]));
        let mut bad = vib(11.0, 1);
        bad[0] ^= 0x40;
        core.on_frame(data(id, &bad));
        core.on_frame(data(id, &vib(11.0, 0)));
        core.on_frame(data(id, &vib(11.0, 9)));
        core.on_frame(data(0x18FF_3081, &[0; 8]));
        core.on_frame(RxFrame::Data {
            id: 0x123,
            extended: false,
            data: &[1, 2],
        });
        core.on_frame(RxFrame::Remote { id });
        core.on_frame(RxFrame::Error { class: 0x4 });
        core.on_frame(data(id, &can::VIBRATION_COMMAND.pack(&[0xFFFF, 1, 0])));
        // Another node's status frame is not ours to act on.
        let st = can::HarvesterStatus {
            draught_n: 1.0,
            frequency_hz: 1.0,
            speed_kmh: 1.0,
            depth_m: 0.1,
            counter: 0,
            vibration_state: 0,
        };
        assert_eq!(
            core.on_frame(data(can::HARVESTER_STATUS.id, &st.encode())),
            RxOutcome::Ignored
        );
        // The next valid frame still passes (counter 1 follows 0).
        ok(core.on_frame(data(id, &vib(12.0, 1))), 12.0);
        let d = stats.snapshot("test");
        assert_eq!(d.rx_frames, 12);
        assert_eq!(d.commands_accepted, 2);
        assert_eq!(
            (
                d.bad_length,
                d.bad_checksum,
                d.repeated_counter,
                d.stale_counter
            ),
            (1, 1, 1, 1)
        );
        assert_eq!((d.unknown_id, d.remote_frames, d.error_frames), (2, 1, 1));
        assert_eq!((d.not_available, d.foreign_status), (1, 1));
        assert_eq!(d.rejected_frames(), 9);
    }

    fn plc(t: f64) -> TwinEvent {
        TwinEvent::Plc(PlcSample {
            time_s: t,
            sequence: 0,
            draught_n: 6420.0,
            frequency_hz: 9.75,
            amplitude_m: 0.011,
            speed_kmh: 2.0,
            depth_m: 0.2,
            frequency_setpoint_hz: 9.75,
            speed_setpoint_kmh: 2.0,
            vibration_state: VibrationState::On,
        })
    }

    #[test]
    fn stale_command_falls_back_once_and_rearms() {
        let stats = Arc::new(CanStats::default());
        let mut core = BridgeCore::new(CoreConfig::default(), stats.clone());
        // Not armed: no fallback without a PLC.
        assert!(core.on_event(&plc(1.0)).1.is_empty());
        core.on_frame(data(can::VIBRATION_COMMAND.id, &vib(10.0, 3)));
        let sc = SpeedCommand {
            speed_kmh: 2.0,
            counter: 0,
        }
        .encode()
        .unwrap();
        core.on_frame(data(can::SPEED_COMMAND.id, &sc));
        assert!(
            core.on_event(&plc(1.3)).1.is_empty(),
            "0.3 s is not stale yet"
        );
        let (frames, fb) = core.on_event(&plc(1.4));
        assert_eq!(frames.len(), 5);
        assert_eq!(
            fb.iter()
                .map(|r| (r.setpoint, r.source))
                .collect::<Vec<_>>(),
            vec![
                (Setpoint::VibrationHz(0.0), Source::Fallback),
                (Setpoint::SpeedKmh(0.0), Source::Fallback)
            ]
        );
        assert!(core.on_event(&plc(1.5)).1.is_empty(), "falls back once");
        let d = stats.snapshot("t");
        assert_eq!(d.stale_fallbacks, 2);
        assert!(d.vibration_fallback && d.speed_fallback);
        // The setpoints frame says so.
        let (frames, _) = core.on_event(&plc(1.6));
        let sp = can::HarvesterSetpoints::decode(&frames[4].1).unwrap();
        assert!(sp.fallback);
        // A restarted PLC (any counter) ends the fallback of its stream.
        assert!(matches!(
            core.on_frame(data(can::VIBRATION_COMMAND.id, &vib(8.0, 0))),
            RxOutcome::Setpoint(_)
        ));
        assert!(!stats.snapshot("t").vibration_fallback);
    }

    #[test]
    fn frames_of_a_cycle_decode() {
        let stats = Arc::new(CanStats::default());
        let mut core = BridgeCore::new(CoreConfig::default(), stats);
        core.on_event(&plc(0.0));
        let (frames, _) = core.on_event(&plc(0.1));
        let mut seen = 0;
        for (id, d) in frames {
            match can::decode(id, &d).unwrap() {
                Frame::HarvesterStatus(s) => {
                    assert_eq!(s.draught_n, 6420.0);
                    assert_eq!(s.frequency_hz, 9.75);
                    assert_eq!(s.counter, 1);
                    assert_eq!(s.vibration_state, 2);
                    seen += 1;
                }
                Frame::RearHitchStatus(h) => {
                    assert_eq!(h.draft_n, Some(6420.0));
                    assert_eq!(h.in_work, 1);
                    seen += 1;
                }
                Frame::GroundBasedSpeedDist(g) => {
                    assert_eq!(g.speed_mps, Some(0.556));
                    assert_eq!(g.distance_m, Some(0.056));
                    seen += 1;
                }
                _ => {}
            }
        }
        assert_eq!(seen, 3);
    }
}

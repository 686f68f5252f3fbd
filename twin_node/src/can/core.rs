//! The bridge's logic without sockets: PLC samples to frames, frames to setpoints, the
//! counter checks, the stale-command watchdog and the address claim. Deterministic, so tested
//! on any host: simulated time comes from the runtime's events, wall time (for the address
//! claim's hold-off) from the caller.

use super::address_claim::{self, AddressClaimer, ClaimEvent, ClaimState};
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
    /// Address-claim traffic (Address Claimed, Request): the frames to send in reply.
    Network(Vec<(u32, [u8; 8])>),
}

/// Source address of the twin's tractor-ECU role (the ISO 11783-7 frames), which the address
/// claim of the harvester ECU never takes.
pub const TRACTOR_ROLE_ADDRESS: u8 = (can::REAR_HITCH_STATUS.id & 0xFF) as u8;

/// Checks a `--can-timeout`: finite, positive and at least one PLC cycle (a shorter one would
/// fall back between two frames of a PLC that sends every cycle).
pub fn check_command_timeout(timeout_s: f64, plc_cycle_s: f64) -> Result<f64, String> {
    if !timeout_s.is_finite() || timeout_s <= 0.0 {
        return Err(format!(
            "CAN command timeout {timeout_s} s must be a positive number of seconds (default 0.3)"
        ));
    }
    if timeout_s < plc_cycle_s - 1e-9 {
        return Err(format!(
            "CAN command timeout {timeout_s} s is shorter than one PLC cycle ({plc_cycle_s} s): a PLC sending every cycle would be judged stale; use at least {plc_cycle_s} (3 cycles is usual)"
        ));
    }
    Ok(timeout_s)
}

/// Settings of the bridge logic.
#[derive(Clone, Copy, Debug)]
pub struct CoreConfig {
    /// A command stream is stale after this much simulated time without a valid frame, s
    /// (`twin run --can-timeout`, checked by [`check_command_timeout`]).
    pub command_timeout_s: f64,
    /// The harvester ECU's 64-bit NAME (`--can-name`; [`address_claim::default_name`]).
    pub name: u64,
    /// The address it claims first (`--can-address`; default 0x80, that of harvester.dbc).
    pub address: u8,
}

impl Default for CoreConfig {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.3,
            name: address_claim::default_name().to_u64(),
            address: (can::HARVESTER_STATUS.id & 0xFF) as u8,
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
    claim: AddressClaimer,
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
        use std::sync::atomic::Ordering::Relaxed;
        stats.name.store(config.name, Relaxed);
        stats
            .command_timeout_bits
            .store(config.command_timeout_s.to_bits(), Relaxed);
        stats.source_address.store(config.address, Relaxed);
        Self {
            claim: AddressClaimer::new(config.name, config.address, &[TRACTOR_ROLE_ADDRESS]),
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

    /// Latest simulated time heard from the runtime, s (the bag time of recorded frames).
    pub fn sim_time_s(&self) -> f64 {
        self.sim_time_s
    }

    /// The bus is (back) up: the Address Claimed frame to send first; status frames follow
    /// once the claim's hold-off (`now_s` + 250 ms, wall time) has passed.
    pub fn on_connect(&mut self, now_s: f64) -> (u32, [u8; 8]) {
        let f = self.claim.start(now_s);
        CanStats::inc(&self.stats.claims_sent);
        self.publish_claim(now_s);
        tracing::info!(
            "CAN address claim: 0x{:02X} with NAME 0x{:016X}; status frames follow after {} ms",
            self.claim.address(),
            self.claim.name(),
            address_claim::HOLD_OFF_S * 1000.0
        );
        f
    }

    /// The bus is gone: the claim must be made again on reconnection.
    pub fn on_disconnect(&mut self) {
        self.claim.stop();
        self.publish_claim(0.0);
    }

    fn publish_claim(&mut self, now_s: f64) {
        use std::sync::atomic::Ordering::Relaxed;
        let state = self.claim.state(now_s);
        let old = self.stats.address_state.swap(state.code(), Relaxed);
        self.stats
            .source_address
            .store(self.claim.address(), Relaxed);
        if state == ClaimState::Claimed && old != state.code() {
            tracing::info!("CAN address 0x{:02X} claimed", self.claim.address());
        }
    }

    /// Handles a runtime event at wall time `now_s`: the frames to send now (one set per PLC
    /// cycle, none while the address claim holds them back), and the fallback setpoints the
    /// watchdog wants applied.
    pub fn on_event(
        &mut self,
        e: &TwinEvent,
        now_s: f64,
    ) -> (Vec<(u32, [u8; 8])>, Vec<SetpointRequest>) {
        let mut frames = Vec::new();
        let mut fallbacks = Vec::new();
        self.publish_claim(now_s);
        match e {
            TwinEvent::Clock(t) => {
                self.sim_time_s = self.sim_time_s.max(*t);
                self.watchdog(&mut fallbacks);
            }
            TwinEvent::Plc(s) => {
                self.sim_time_s = self.sim_time_s.max(s.time_s);
                self.watchdog(&mut fallbacks);
                let send = self.claim.may_send(now_s);
                frames = self.frames(s, send);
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

    /// The frames of one PLC cycle; none when `send` is false (the distance still counts,
    /// the rolling counters do not advance, so a receiver sees no gap beyond the pause).
    fn frames(&mut self, s: &PlcSample, send: bool) -> Vec<(u32, [u8; 8])> {
        let dt = self.last_plc_s.map_or(0.0, |l| (s.time_s - l).max(0.0));
        self.last_plc_s = Some(s.time_s);
        let v_mps = s.speed_kmh / 3.6;
        self.distance_m += v_mps * dt;
        if !send {
            self.stats.tx_held.fetch_add(
                FRAMES_PER_CYCLE as u64,
                std::sync::atomic::Ordering::Relaxed,
            );
            return Vec::new();
        }
        // The harvester ECU's frames go out from its claimed address.
        let own = |id: u32| (id & !0xFF) | u32::from(self.claim.address());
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
            (own(can::HARVESTER_STATUS.id), status.encode()),
            (own(can::HARVESTER_SETPOINTS.id), setpoints.encode()),
        ]
    }

    /// Address-claim traffic of a received 29-bit frame: counted, logged, answered.
    fn network(&mut self, id: u32, data: &[u8], now_s: f64) -> Option<Vec<(u32, [u8; 8])>> {
        let out = self.claim.on_frame(id, data, now_s);
        let st = &self.stats;
        match out.event {
            Some(ClaimEvent::Defended { address, rival }) => {
                CanStats::inc(&st.address_contests);
                tracing::info!("CAN address 0x{address:02X} contested by NAME 0x{rival:016X}: ours is lower, kept");
            }
            Some(ClaimEvent::Moved { from, to, rival }) => {
                CanStats::inc(&st.address_contests);
                CanStats::inc(&st.address_changes);
                tracing::warn!("CAN address 0x{from:02X} lost to NAME 0x{rival:016X} (lower NAME wins); claiming 0x{to:02X}");
            }
            Some(ClaimEvent::CannotClaim {
                address,
                rival,
                self_configurable,
            }) => {
                CanStats::inc(&st.address_contests);
                CanStats::inc(&st.cannot_claim);
                if self_configurable {
                    tracing::warn!("CAN address 0x{address:02X} lost to NAME 0x{rival:016X} and no dynamic address (128-247) is free: Cannot Claim sent, the twin sends no more frames; fix: free an address on the bus, or give the twin a free one with --can-address");
                } else {
                    tracing::warn!("CAN address 0x{address:02X} lost to NAME 0x{rival:016X} (lower NAME wins) and the twin's NAME is not self-configurable: Cannot Claim sent, the twin sends no more frames; fix: give it a free address with --can-address, or set bit 63 (self-configurable) of --can-name");
                }
            }
            Some(ClaimEvent::RequestAnswered) => CanStats::inc(&st.claim_requests),
            None => {}
        }
        st.claims_sent.fetch_add(
            out.frames.len() as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
        self.publish_claim(now_s);
        out.network_management.then_some(out.frames)
    }

    /// Handles one received frame at wall time `now_s`: counts it, and returns the setpoint
    /// of a valid command, or the answers to address-claim traffic. Never fails: bad traffic
    /// is counted and dropped.
    pub fn on_frame(&mut self, f: RxFrame<'_>, now_s: f64) -> RxOutcome {
        CanStats::inc(&self.stats.rx_frames);
        if let RxFrame::Data {
            id,
            extended: true,
            data,
        } = f
        {
            if let Some(reply) = self.network(id, data, now_s) {
                return RxOutcome::Network(reply);
            }
        }
        let st = &self.stats;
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

/// Frames of one PLC cycle.
const FRAMES_PER_CYCLE: usize = 5;

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::can::{SpeedCommand, VibrationCommand};

    /// Wall time of the calls: past the address claim's hold-off.
    const T: f64 = 1.0;

    /// A core on a bus whose address claim was sent at wall time 0.
    fn on_bus(config: CoreConfig, stats: Arc<CanStats>) -> BridgeCore {
        let mut core = BridgeCore::new(config, stats);
        core.on_connect(0.0);
        core
    }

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
        let mut core = on_bus(CoreConfig::default(), stats.clone());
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
        ok(core.on_frame(data(id, &vib(10.0, 0)), T), 10.0);
        // Wrong length, bad checksum, repeated and stale counters, unknown ids, remote and
        // error frames, an 11-bit frame, n/a values.
        core.on_frame(data(id, &vib(11.0, 1)[..6]), T);
        let mut bad = vib(11.0, 1);
        bad[0] ^= 0x40;
        core.on_frame(data(id, &bad), T);
        core.on_frame(data(id, &vib(11.0, 0)), T);
        core.on_frame(data(id, &vib(11.0, 9)), T);
        core.on_frame(data(0x18FF_3081, &[0; 8]), T);
        core.on_frame(
            RxFrame::Data {
                id: 0x123,
                extended: false,
                data: &[1, 2],
            },
            T,
        );
        core.on_frame(RxFrame::Remote { id }, T);
        core.on_frame(RxFrame::Error { class: 0x4 }, T);
        core.on_frame(data(id, &can::VIBRATION_COMMAND.pack(&[0xFFFF, 1, 0])), T);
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
            core.on_frame(data(can::HARVESTER_STATUS.id, &st.encode()), T),
            RxOutcome::Ignored
        );
        // The next valid frame still passes (counter 1 follows 0).
        ok(core.on_frame(data(id, &vib(12.0, 1)), T), 12.0);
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
        let mut core = on_bus(CoreConfig::default(), stats.clone());
        // Not armed: no fallback without a PLC.
        assert!(core.on_event(&plc(1.0), T).1.is_empty());
        core.on_frame(data(can::VIBRATION_COMMAND.id, &vib(10.0, 3)), T);
        let sc = SpeedCommand {
            speed_kmh: 2.0,
            counter: 0,
        }
        .encode()
        .unwrap();
        core.on_frame(data(can::SPEED_COMMAND.id, &sc), T);
        assert!(
            core.on_event(&plc(1.3), T).1.is_empty(),
            "0.3 s is not stale yet"
        );
        let (frames, fb) = core.on_event(&plc(1.4), T);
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
        assert!(core.on_event(&plc(1.5), T).1.is_empty(), "falls back once");
        let d = stats.snapshot("t");
        assert_eq!(d.stale_fallbacks, 2);
        assert!(d.vibration_fallback && d.speed_fallback);
        // The setpoints frame says so.
        let (frames, _) = core.on_event(&plc(1.6), T);
        let sp = can::HarvesterSetpoints::decode(&frames[4].1).unwrap();
        assert!(sp.fallback);
        // A restarted PLC (any counter) ends the fallback of its stream.
        assert!(matches!(
            core.on_frame(data(can::VIBRATION_COMMAND.id, &vib(8.0, 0)), T),
            RxOutcome::Setpoint(_)
        ));
        assert!(!stats.snapshot("t").vibration_fallback);
    }

    #[test]
    fn frames_of_a_cycle_decode() {
        let stats = Arc::new(CanStats::default());
        let mut core = on_bus(CoreConfig::default(), stats);
        core.on_event(&plc(0.0), T);
        let (frames, _) = core.on_event(&plc(0.1), T);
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

    #[test]
    fn the_fallback_follows_the_configured_timeout() {
        for timeout in [0.15, 0.8] {
            let stats = Arc::new(CanStats::default());
            let config = CoreConfig {
                command_timeout_s: timeout,
                ..CoreConfig::default()
            };
            let mut core = on_bus(config, stats.clone());
            assert_eq!(stats.snapshot("t").command_timeout_s, timeout);
            core.on_event(&plc(1.0), T);
            core.on_frame(data(can::VIBRATION_COMMAND.id, &vib(10.0, 0)), T);
            // Just inside the timeout: nothing; just past it: vibration off.
            let inside = 1.0 + timeout - 0.01;
            assert!(core.on_event(&plc(inside), T).1.is_empty(), "{timeout}");
            let (_, fb) = core.on_event(&plc(1.0 + timeout + 0.01), T);
            assert_eq!(
                fb.iter().map(|r| r.setpoint).collect::<Vec<_>>(),
                vec![Setpoint::VibrationHz(0.0)],
                "{timeout}"
            );
        }
    }

    #[test]
    fn command_timeout_is_checked() {
        assert_eq!(check_command_timeout(0.3, 0.1), Ok(0.3));
        assert_eq!(check_command_timeout(0.1, 0.1), Ok(0.1));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = check_command_timeout(bad, 0.1).unwrap_err();
            assert!(e.contains("positive"), "{e}");
        }
        let e = check_command_timeout(0.05, 0.1).unwrap_err();
        assert!(e.contains("shorter than one PLC cycle"), "{e}");
    }

    fn source(frames: &[(u32, [u8; 8])], pgn: u32) -> u8 {
        let (id, _) = frames
            .iter()
            .find(|(id, _)| msgs::can::j1939::pgn(*id) == pgn)
            .expect("frame sent");
        msgs::can::j1939::source_address(*id)
    }

    #[test]
    fn status_waits_for_the_claim_and_follows_the_claimed_address() {
        use msgs::can::j1939::{address_claimed, request, PGN_ADDRESS_CLAIMED};
        let stats = Arc::new(CanStats::default());
        let mut core = BridgeCore::new(CoreConfig::default(), stats.clone());
        // Not connected: nothing is sent.
        assert!(core.on_event(&plc(0.0), 0.0).0.is_empty());
        let claim = core.on_connect(10.0);
        assert_eq!(claim, address_claimed(core.config.name, 0x80));
        assert!(core.on_event(&plc(0.1), 10.2).0.is_empty(), "hold-off");
        assert_eq!(stats.snapshot("t").address_state, "claiming");
        let (frames, _) = core.on_event(&plc(0.2), 10.25);
        assert_eq!(frames.len(), 5);
        assert_eq!(source(&frames, can::HARVESTER_STATUS.pgn), 0x80);
        assert_eq!(source(&frames, can::REAR_HITCH_STATUS.pgn), 0xF0);
        let st = can::HarvesterStatus::decode(&frames[3].1).unwrap();
        assert_eq!(st.counter, 0, "held cycles do not advance the counter");
        assert_eq!(stats.snapshot("t").tx_held, 10);
        // A lower NAME takes 0x80: the twin claims the next free address (0x81 was heard).
        core.on_frame(data(can::VIBRATION_COMMAND.id, &vib(10.0, 0)), 10.3);
        let (id, d) = address_claimed(1, 0x80);
        let out = core.on_frame(data(id, &d), 10.4);
        assert_eq!(
            out,
            RxOutcome::Network(vec![address_claimed(core.config.name, 0x82)])
        );
        assert!(
            core.on_event(&plc(0.3), 10.5).0.is_empty(),
            "hold-off again"
        );
        let (frames, _) = core.on_event(&plc(0.4), 10.7);
        assert_eq!(source(&frames, can::HARVESTER_STATUS.pgn), 0x82);
        assert_eq!(source(&frames, can::HARVESTER_SETPOINTS.pgn), 0x82);
        assert_eq!(source(&frames, can::WHEEL_BASED_SPEED_DIST.pgn), 0xF0);
        // Requests for Address Claimed are answered from the new address.
        let (rid, rd) = request(PGN_ADDRESS_CLAIMED, 0xFE, 0xFF);
        assert_eq!(
            core.on_frame(data(rid, &rd), 11.0),
            RxOutcome::Network(vec![address_claimed(core.config.name, 0x82)])
        );
        // Commands from any address still count.
        assert!(matches!(
            core.on_frame(data(0x18FF_2082, &vib(11.0, 1)), 11.0),
            RxOutcome::Setpoint(_)
        ));
        let d = stats.snapshot("t");
        assert_eq!(
            (d.address_changes, d.address_contests, d.claim_requests),
            (1, 1, 1)
        );
        assert_eq!((d.claims_sent, d.source_address), (3, 0x82));
        assert_eq!(d.address_state, "claimed");
        assert_eq!(d.name, "0xA010800000000001");
        assert_eq!(
            d.rejected_frames(),
            0,
            "claims and requests are not bad traffic"
        );
        // Reconnection claims again, with the hold-off.
        core.on_disconnect();
        assert_eq!(stats.snapshot("t").address_state, "idle");
        assert_eq!(
            core.on_connect(20.0),
            address_claimed(core.config.name, 0x82)
        );
        assert!(core.on_event(&plc(0.5), 20.1).0.is_empty());
    }

    #[test]
    fn losing_without_self_configuration_stops_sending() {
        use msgs::can::j1939::{address_claimed, Name};
        let name = Name {
            self_configurable: false,
            ..address_claim::default_name()
        }
        .to_u64();
        let stats = Arc::new(CanStats::default());
        let config = CoreConfig {
            name,
            address: 0x90,
            ..CoreConfig::default()
        };
        let mut core = on_bus(config, stats.clone());
        assert_eq!(source(&core.on_event(&plc(0.1), T).0, 0xFF10), 0x90);
        let (id, d) = address_claimed(7, 0x90);
        assert_eq!(
            core.on_frame(data(id, &d), T),
            RxOutcome::Network(vec![address_claimed(name, 0xFE)])
        );
        for k in 2..6 {
            assert!(core
                .on_event(&plc(0.1 * k as f64), T + k as f64)
                .0
                .is_empty());
        }
        let d = stats.snapshot("t");
        assert_eq!(
            (d.cannot_claim, d.address_state.as_str()),
            (1, "cannot_claim")
        );
        // Commands are still heard (the PLC may still drive the twin).
        assert!(matches!(
            core.on_frame(data(can::VIBRATION_COMMAND.id, &vib(10.0, 0)), T),
            RxOutcome::Setpoint(_)
        ));
    }
}

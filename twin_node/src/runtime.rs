//! The twin's runtime: one thread that owns the [`Plant`], advances it in real-time-scaled
//! mode, applies setpoints from every adapter at the simulated time they arrive, and fans
//! the plant's outputs out to the adapters (ROS 2, CAN, recorder, console).
//!
//! Adapters talk to it through plain `std::sync::mpsc` channels, so the runtime needs no
//! async executor and each adapter may use its own (ROS 2 and SocketCAN do).
//!
//! # Real-time scaling
//! Simulated time t is held at `t0 + scale · (wall − wall0)`: after each DEM step the
//! runtime sleeps until the wall time at which that simulated time is due. When the DEM is
//! slower than that, it never skips physics: simulated time falls behind, the achieved
//! factor (Δt_sim / Δt_wall over the last diagnostics period) is reported, and every PLC
//! cycle that completes later than its wall deadline counts as an overrun. `max` runs as
//! fast as possible. Setpoints apply at the simulated time at which the runtime takes them
//! from the channel, between two DEM steps (at most one step, ≈0.1 ms of simulated time,
//! after arrival).
//!
//! # Precedence of setpoint sources
//! The most recent valid setpoint wins, whatever its source (ROS 2 topic, CAN frame, replay):
//! the PLC holds one value per setpoint and every source overwrites it.

use dem_core::digging::ToolLoad;
use dem_core::plant::{Plant, PlcSample, Setpoint, SetpointError, Setpoints};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The achieved real-time factor must reach this fraction of the requested one to count as
/// keeping pace (`/diagnostics` OK, no console warning).
const RTF_TOLERANCE: f64 = 0.95;

/// Whether the DEM falls behind a requested time scale at an achieved real-time factor: the
/// one test behind the console warning and the `/diagnostics` WARN.
pub fn falls_behind(achieved: f64, requested: f64) -> bool {
    achieved < RTF_TOLERANCE * requested
}

/// How fast simulated time runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeScale {
    /// Simulated seconds per wall second (1.0 = real time).
    Factor(f64),
    /// As fast as the DEM runs.
    Max,
}

impl std::str::FromStr for TimeScale {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "max" {
            return Ok(TimeScale::Max);
        }
        match s.parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 => Ok(TimeScale::Factor(f)),
            _ => Err(format!(
                "time scale '{s}' must be a positive number (1 = real time) or 'max'"
            )),
        }
    }
}

impl std::fmt::Display for TimeScale {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TimeScale::Factor(x) => write!(f, "{x}"),
            TimeScale::Max => write!(f, "max"),
        }
    }
}

/// Where a setpoint came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// A ROS 2 topic.
    Ros,
    /// A CAN command frame.
    Can,
    /// Bag replay (`twin replay --drive`).
    Replay,
    /// A safety fallback (e.g. a stale CAN command).
    Fallback,
}

/// A setpoint handed to the runtime.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetpointRequest {
    /// The setpoint (not yet validated).
    pub setpoint: Setpoint,
    /// Its source.
    pub source: Source,
}

/// Something the runtime tells its adapters.
#[derive(Clone, Debug)]
pub enum TwinEvent {
    /// A PLC cycle completed.
    Plc(PlcSample),
    /// Tool load averaged over the PLC cycle that just ended (full width, SI).
    Wrench {
        /// Simulated time, s.
        time_s: f64,
        /// The load.
        load: ToolLoad,
    },
    /// Simulated time advanced (every `clock_period_s`).
    Clock(f64),
    /// A setpoint was accepted.
    Accepted {
        /// Simulated time of application, s.
        time_s: f64,
        /// What was applied.
        request: SetpointRequest,
        /// Setpoints now held.
        now: Setpoints,
    },
    /// A setpoint was rejected (the plant keeps the last good value).
    Rejected {
        /// Simulated time, s.
        time_s: f64,
        /// What was refused.
        request: SetpointRequest,
        /// Why.
        error: SetpointError,
    },
    /// Runtime health, every `diagnostics_period` of wall time.
    Diagnostics(RuntimeDiagnostics),
    /// The runtime stopped (last event).
    Stopped(RuntimeDiagnostics),
}

/// A change of runtime settings while it runs (e.g. from the ROS 2 parameter services).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RuntimeControl {
    /// New time scale; the schedule is re-anchored at the current simulated and wall time,
    /// so simulated time neither jumps nor races to catch up.
    TimeScale(TimeScale),
}

/// Runtime health figures.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RuntimeDiagnostics {
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall time since start, s.
    pub wall_time_s: f64,
    /// Requested time scale (`None` = max).
    pub requested_scale: Option<f64>,
    /// Achieved Δsim/Δwall over the last period.
    pub achieved_factor: f64,
    /// Achieved factor since start.
    pub mean_factor: f64,
    /// Mean wall time per DEM step over the last period, s.
    pub step_time_s: f64,
    /// DEM time step, s.
    pub dt_s: f64,
    /// PLC cycles that completed after their wall deadline.
    pub overruns: u64,
    /// Setpoints accepted / rejected so far.
    pub accepted: u64,
    /// Rejected setpoints so far.
    pub rejected: u64,
    /// Particles in the DEM window.
    pub particles: usize,
    /// Setpoints held.
    pub setpoints: Option<Setpoints>,
    /// Actual speed (km/h) and frequency (Hz).
    pub actual_speed_kmh: f64,
    /// Actual frequency, Hz.
    pub actual_frequency_hz: f64,
    /// Last plant error, if the plant stopped on one.
    pub error: Option<String>,
    /// CAN bridge counters, when `twin run --can` attached one ([`RuntimeHandle::attach_can`]).
    pub can: Option<crate::can::CanDiagnostics>,
}

/// Runtime settings.
#[derive(Clone, Debug)]
pub struct RuntimeConfig {
    /// Time scale.
    pub time_scale: TimeScale,
    /// Period of [`TwinEvent::Clock`], s of simulated time.
    pub clock_period_s: f64,
    /// Period of [`TwinEvent::Diagnostics`], wall time.
    pub diagnostics_period: Duration,
    /// Stop at this simulated time (`None`: run until stopped).
    pub until_s: Option<f64>,
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        Self {
            time_scale: TimeScale::Factor(1.0),
            clock_period_s: 0.01,
            diagnostics_period: Duration::from_secs(1),
            until_s: None,
        }
    }
}

type Subscribers = Arc<Mutex<Vec<Sender<TwinEvent>>>>;
/// The CAN bridge's interface and counters, read into every diagnostics snapshot.
type CanSlot = Arc<std::sync::OnceLock<(String, Arc<crate::can::CanStats>)>>;

/// Handle on a running runtime.
pub struct RuntimeHandle {
    commands: Sender<SetpointRequest>,
    control: Sender<RuntimeControl>,
    subscribers: Subscribers,
    stop: Arc<AtomicBool>,
    can: CanSlot,
    thread: Option<std::thread::JoinHandle<RuntimeDiagnostics>>,
}

impl RuntimeHandle {
    /// A sender for setpoints (clone it for each adapter).
    pub fn commands(&self) -> Sender<SetpointRequest> {
        self.commands.clone()
    }

    /// A sender for runtime setting changes ([`RuntimeControl`]).
    pub fn control(&self) -> Sender<RuntimeControl> {
        self.control.clone()
    }

    /// A new event stream (receives everything from now on).
    pub fn subscribe(&self) -> Receiver<TwinEvent> {
        let (tx, rx) = mpsc::channel();
        self.subscribers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(tx);
        rx
    }

    /// Puts a CAN bridge's counters into every [`RuntimeDiagnostics`] from now on (once).
    pub fn attach_can(&self, interface: &str, stats: Arc<crate::can::CanStats>) {
        let _ = self.can.set((interface.to_string(), stats));
    }

    /// A flag that stops the runtime when set (for signal handlers).
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }

    /// Whether the runtime thread has ended (reached `until_s` or failed).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Stops the runtime and waits for it; returns the final diagnostics.
    pub fn stop(mut self) -> RuntimeDiagnostics {
        self.stop.store(true, Ordering::SeqCst);
        self.join_inner()
    }

    fn join_inner(&mut self) -> RuntimeDiagnostics {
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(d)) => d,
            Some(Err(_)) => RuntimeDiagnostics {
                error: Some("the runtime thread panicked".into()),
                ..Default::default()
            },
            None => RuntimeDiagnostics::default(),
        }
    }
}

impl Drop for RuntimeHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Starts the runtime thread on a built plant.
pub fn spawn(plant: Plant, config: RuntimeConfig) -> RuntimeHandle {
    let (tx, rx) = mpsc::channel();
    let (ctl_tx, ctl_rx) = mpsc::channel();
    let subscribers: Subscribers = Arc::new(Mutex::new(Vec::new()));
    let stop = Arc::new(AtomicBool::new(false));
    let (s2, st2) = (subscribers.clone(), stop.clone());
    let can = CanSlot::default();
    let can2 = can.clone();
    let thread = std::thread::Builder::new()
        .name("twin-runtime".into())
        // On a worker of the DEM's pool: the step's parallel passes start from there.
        .spawn(move || {
            dem_core::simulation::on_pool(move || {
                run_loop(plant, config, rx, ctl_rx, s2, st2, can2)
            })
        })
        .expect("spawning the runtime thread");
    RuntimeHandle {
        commands: tx,
        control: ctl_tx,
        subscribers,
        stop,
        can,
        thread: Some(thread),
    }
}

fn publish(subs: &Subscribers, e: TwinEvent) {
    let mut s = subs.lock().unwrap_or_else(|e| e.into_inner());
    // A dropped receiver unsubscribes.
    s.retain(|tx| tx.send(e.clone()).is_ok());
}

/// What the console is told about pace, when it changes.
#[derive(Debug, PartialEq)]
enum PaceNews {
    /// The DEM fell behind the requested time scale.
    FallsBehind(String),
    /// It keeps pace again.
    KeepsPace(String),
}

/// Whether the DEM is behind `requested` at the `achieved` factor of the last diagnostics
/// period, and what to say when that differs from what the user was last told (`told`).
fn pace_news(achieved: f64, requested: f64, told: bool) -> (bool, Option<PaceNews>) {
    let behind = falls_behind(achieved, requested);
    let news = match (behind, told) {
        (true, false) => Some(PaceNews::FallsBehind(format!(
            "the DEM runs at {achieved:.2} x real time, slower than the requested {requested}: simulated time falls behind the wall clock (no physics is skipped; stamps and /clock stay simulated time); --time-scale {:.2} would keep pace now",
            (0.9 * achieved).max(0.01)
        ))),
        (false, true) => Some(PaceNews::KeepsPace(format!(
            "the DEM keeps pace again: {achieved:.2} x real time (requested {requested})"
        ))),
        _ => None,
    };
    (behind, news)
}

fn run_loop(
    mut plant: Plant,
    mut config: RuntimeConfig,
    commands: Receiver<SetpointRequest>,
    control: Receiver<RuntimeControl>,
    subs: Subscribers,
    stop: Arc<AtomicBool>,
    can: CanSlot,
) -> RuntimeDiagnostics {
    let wall0 = Instant::now();
    let t0 = plant.time();
    let mut diag = RuntimeDiagnostics {
        requested_scale: match config.time_scale {
            TimeScale::Factor(f) => Some(f),
            TimeScale::Max => None,
        },
        dt_s: plant.dt(),
        ..Default::default()
    };
    // Anchor of the real-time schedule: moved when the time scale changes at runtime.
    let (mut sched_wall0, mut sched_t0) = (wall0, t0);
    let mut next_clock = t0;
    let mut last_diag = (wall0, t0, 0u64);
    let mut steps = 0u64;
    // Whether the user has been told that the DEM falls behind the requested time scale.
    let mut behind_told = false;
    let fill = |d: &mut RuntimeDiagnostics, plant: &Plant| {
        d.sim_time_s = plant.time();
        d.wall_time_s = wall0.elapsed().as_secs_f64();
        d.mean_factor = (plant.time() - t0) / d.wall_time_s.max(1e-9);
        d.particles = plant.strip().simulation().particles.len();
        d.setpoints = Some(plant.setpoints());
        let (v, f) = plant.actual();
        d.actual_speed_kmh = v;
        d.actual_frequency_hz = f;
        d.can = can.get().map(|(i, s)| s.snapshot(i));
    };
    while !stop.load(Ordering::SeqCst) {
        if config
            .until_s
            .is_some_and(|u| plant.time() >= u - 0.5 * plant.dt())
        {
            break;
        }
        while let Ok(c) = control.try_recv() {
            match c {
                RuntimeControl::TimeScale(scale) => {
                    tracing::info!(
                        "time scale {} -> {scale} at t = {:.3} s",
                        config.time_scale,
                        plant.time()
                    );
                    config.time_scale = scale;
                    diag.requested_scale = match scale {
                        TimeScale::Factor(f) => Some(f),
                        TimeScale::Max => None,
                    };
                    (sched_wall0, sched_t0) = (Instant::now(), plant.time());
                    // Judged afresh against the new scale.
                    behind_told = false;
                }
            }
        }
        while let Ok(req) = commands.try_recv() {
            let time_s = plant.time();
            match plant.apply(req.setpoint) {
                Ok(now) => {
                    diag.accepted += 1;
                    tracing::info!(?req, "setpoint accepted at t = {time_s:.3} s");
                    publish(
                        &subs,
                        TwinEvent::Accepted {
                            time_s,
                            request: req,
                            now,
                        },
                    );
                }
                Err(error) => {
                    diag.rejected += 1;
                    tracing::warn!(source = ?req.source, "setpoint rejected: {error}");
                    publish(
                        &subs,
                        TwinEvent::Rejected {
                            time_s,
                            request: req,
                            error,
                        },
                    );
                }
            }
        }
        let sample = match plant.step() {
            Ok(s) => s,
            Err(e) => {
                tracing::error!("plant stopped: {e}");
                diag.error = Some(e.to_string());
                break;
            }
        };
        steps += 1;
        let t = plant.time();
        if t + 1e-12 >= next_clock {
            publish(&subs, TwinEvent::Clock(t));
            next_clock += config.clock_period_s;
        }
        if let Some(s) = sample {
            publish(
                &subs,
                TwinEvent::Wrench {
                    time_s: s.time_s,
                    load: plant.cycle_load(),
                },
            );
            publish(&subs, TwinEvent::Plc(s));
            if let TimeScale::Factor(scale) = config.time_scale {
                let due =
                    sched_wall0 + Duration::from_secs_f64((s.time_s - sched_t0).max(0.0) / scale);
                let now = Instant::now();
                if now > due + Duration::from_secs_f64(plant.config().plc.cycle_s / scale) {
                    diag.overruns += 1;
                }
            }
        }
        if let TimeScale::Factor(scale) = config.time_scale {
            let due = sched_wall0 + Duration::from_secs_f64((t - sched_t0).max(0.0) / scale);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        let now = Instant::now();
        if now.duration_since(last_diag.0) >= config.diagnostics_period {
            let dw = now.duration_since(last_diag.0).as_secs_f64();
            diag.achieved_factor = (t - last_diag.1) / dw;
            diag.step_time_s = dw / (steps - last_diag.2).max(1) as f64;
            if let TimeScale::Factor(f) = config.time_scale {
                let (behind, news) = pace_news(diag.achieved_factor, f, behind_told);
                match news {
                    Some(PaceNews::FallsBehind(m)) => tracing::warn!("{m}"),
                    Some(PaceNews::KeepsPace(m)) => tracing::info!("{m}"),
                    None => {}
                }
                behind_told = behind;
            }
            fill(&mut diag, &plant);
            publish(&subs, TwinEvent::Diagnostics(diag.clone()));
            last_diag = (now, t, steps);
        }
    }
    fill(&mut diag, &plant);
    publish(&subs, TwinEvent::Stopped(diag.clone()));
    diag
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pace_is_told_once_per_change() {
        // Behind at 0.5 of 1: told once, with a time scale that keeps pace.
        let (behind, news) = pace_news(0.5, 1.0, false);
        assert!(behind);
        match news {
            Some(PaceNews::FallsBehind(m)) => {
                assert!(
                    m.contains("0.50 x real time") && m.contains("--time-scale 0.45"),
                    "{m}"
                )
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(pace_news(0.4, 1.0, true), (true, None));
        // Within the tolerance of the request counts as keeping pace.
        let (behind, news) = pace_news(0.96, 1.0, true);
        assert!(!behind);
        assert!(matches!(news, Some(PaceNews::KeepsPace(_))), "{news:?}");
        assert_eq!(pace_news(0.2, 0.1, false), (false, None));
        // A request below what the DEM achieves is met, however slow the DEM.
        assert_eq!(pace_news(0.05, 0.05, false), (false, None));
    }
}

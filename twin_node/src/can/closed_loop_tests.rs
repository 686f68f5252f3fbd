//! The draught limiter (PLC logic) against the real twin, frames through the codec and the
//! bridge logic (everything of the CAN path but the socket; the VM test adds the socket).

use super::controller::{DraughtLimiter, LimiterConfig};
use super::{BridgeCore, CanStats, CoreConfig, RxFrame, RxOutcome};
use crate::plant_setup::PlantArgs;
use crate::runtime::{self, RuntimeConfig, TimeScale, TwinEvent};
use clap::Parser;
use dem_core::plant::{PlcConfig, Setpoints};
use std::sync::Arc;
use std::time::Duration;

#[derive(Parser)]
struct Defaults {
    #[command(flatten)]
    plant: PlantArgs,
}

/// Runs the closed loop for `duration_s` of simulated time; returns (time, draught,
/// commanded Hz) per PLC cycle and the bridge counters.
fn closed_loop(limit_n: f64, duration_s: f64) -> (Vec<(f64, f64, f64)>, super::CanDiagnostics) {
    let plant = Defaults::parse_from(["test"])
        .plant
        .build(
            Setpoints {
                frequency_hz: 9.75,
                speed_kmh: 2.0,
            },
            PlcConfig::default(),
        )
        .expect("plant");
    let handle = runtime::spawn(
        plant,
        RuntimeConfig {
            time_scale: TimeScale::Max,
            until_s: Some(duration_s),
            ..RuntimeConfig::default()
        },
    );
    let events = handle.subscribe();
    let commands = handle.commands();
    let stats = Arc::new(CanStats::default());
    let mut core = BridgeCore::new(CoreConfig::default(), stats.clone());
    // Wall time of the bridge: the address claim at 0, everything after its hold-off.
    core.on_connect(0.0);
    const NOW: f64 = 1.0;
    let mut lim = DraughtLimiter::new(LimiterConfig {
        limit_n,
        ..LimiterConfig::default()
    });
    let mut trace = Vec::new();
    while let Ok(e) = events.recv_timeout(Duration::from_secs(120)) {
        let stopped = matches!(e, TwinEvent::Stopped(_));
        let t = match &e {
            TwinEvent::Plc(s) => s.time_s,
            _ => 0.0,
        };
        let (frames, fallbacks) = core.on_event(&e, NOW);
        assert!(
            fallbacks.is_empty(),
            "the loop answers every cycle: no fallback"
        );
        for (id, data) in frames {
            if id != msgs::can::HARVESTER_STATUS.id {
                continue;
            }
            let (s, cmd) = lim
                .on_status(&data)
                .expect("the twin's status frames are valid");
            trace.push((t, s.draught_n, lim.last_command_hz));
            match core.on_frame(
                RxFrame::Data {
                    id: msgs::can::VIBRATION_COMMAND.id,
                    extended: true,
                    data: &cmd,
                },
                NOW,
            ) {
                // The runtime may already have reached its end time.
                RxOutcome::Setpoint(req) => {
                    let _ = commands.send(req);
                }
                other => panic!("the controller's command was refused: {other:?}"),
            }
        }
        if stopped {
            break;
        }
    }
    let d = handle.stop();
    assert!(d.error.is_none(), "{:?}", d.error);
    (trace, stats.snapshot("in-process"))
}

/// With a limit above the draught the twin develops, the limiter backs off from its base
/// frequency and settles (command steady within 0.5 Hz), the draught stays under the limit,
/// and every command is accepted.
///
/// The limit sits above the draught of the twin's clay at 2 km/h (11–16 kN cycle to cycle
/// with its dimers), so the test covers the loop's plumbing and its settling, not limiting;
/// the PI itself is shown to settle at the limit on a responsive surrogate plant in
/// `controller::tests`.
#[test]
fn limiter_against_the_twin_settles() {
    const LIMIT_N: f64 = 20_000.0;
    let (trace, d) = closed_loop(LIMIT_N, 4.0);
    assert!(trace.len() >= 38, "{} cycles", trace.len());
    assert_eq!(d.commands_accepted as usize, trace.len());
    assert_eq!(d.rejected_frames(), 0);
    // Past the soil build-up (≈1 m of travel at 2 km/h): the command holds still.
    let tail: Vec<_> = trace.iter().filter(|p| p.0 >= 3.0).collect();
    assert!(tail.len() >= 8, "{trace:?}");
    let lo = tail.iter().map(|p| p.2).fold(f64::INFINITY, f64::min);
    let hi = tail.iter().map(|p| p.2).fold(f64::NEG_INFINITY, f64::max);
    assert!(
        hi - lo < 0.5,
        "command not settled: {lo}..{hi} Hz; {trace:?}"
    );
    assert!(
        hi < 9.75,
        "under the limit the limiter backs off from its base frequency"
    );
    for &&(t, draught, _) in &tail {
        assert!(draught < LIMIT_N, "t {t}: draught {draught} over the limit");
    }
}

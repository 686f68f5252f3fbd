//! The ROS 2 node of `twin run` against an independent DDS implementation: the Cyclone DDS
//! peer `tests/python/ros/peer.py` (PyPI `cyclonedds`), both inside a network namespace this
//! test creates and deletes (DEVELOPERS.md, Network rule; needs root and `ip`).
//!
//! One scenario serves every test here (the DEM is expensive): the twin starts at 5 Hz and
//! 1 km/h at `--time-scale max`; the peer, scheduling on the simulated time it reads from
//! `plc/status`, raises the vibration to 14.5 Hz, then sends an out-of-range setpoint, a NaN
//! and a truncated (malformed) speed command; at the end the twin gets SIGTERM.
//!
//! Needs the release binary: `cargo build --release -p twin_node` (or `TWIN_BIN=path`).

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Simulated time of the vibration step 5 → 14.5 Hz, s.
const STEP_S: f64 = 9.0;
/// End of the scenario, simulated s (room for the step to land up to 2 s late).
const UNTIL_S: f64 = 20.0;
/// Draught windows (simulated s): before the step, and after its transient (motor lag
/// 0.4 s, soil flow settling) counted from the cycle where the setpoint took effect: at
/// `--time-scale max` the peer's command lands a variable time after STEP_S.
const BEFORE: (f64, f64) = (3.0, 9.0);
const AFTER_STEP: (f64, f64) = (2.0, 9.0);

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

use integration_tests::{twin_bin, Guard, Netns};

/// What one run of the scenario produced.
struct Run {
    peer: Value,
    twin_log: String,
    twin_exit: Option<i32>,
    sigterm_to_exit_s: f64,
}

fn scenario() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(run_scenario)
}

fn run_scenario() -> Run {
    let bin = twin_bin();
    let ns = Netns::new("ros");
    let dir = std::env::temp_dir().join(format!("twin-ros-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("peer.json");
    let log = dir.join("twin.log");
    let cyclone_lo = r#"<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo"/></Interfaces></General></Domain></CycloneDDS>"#;

    let mut peer = Guard(
        ns.command(Path::new("python3"))
            .arg(workspace().join("tests/python/ros/peer.py"))
            .args(["--until", &UNTIL_S.to_string(), "--timeout", "420"])
            .args(["--at", &format!("{STEP_S}:vibration:14.5")])
            .args(["--at", &format!("{}:vibration:50", STEP_S + 0.5)])
            .args(["--at", &format!("{}:vibration:nan", STEP_S + 1.0)])
            .args(["--at", &format!("{}:malformed_speed", STEP_S + 1.5)])
            .arg("--out")
            .arg(&out)
            .env("CYCLONEDDS_URI", cyclone_lo)
            .env("ROS_DOMAIN_ID", "0")
            .stdout(Stdio::inherit())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starting the Cyclone DDS peer (python3 with `pip install cyclonedds`)"),
    );
    let mut twin = Guard(
        ns.command(&bin)
            .args([
                "run",
                "--time-scale",
                "max",
                "--frequency",
                "5",
                "--speed",
                "1",
            ])
            // The default log filter, so the test sees what a user sees.
            .arg("--quiet")
            .env_remove("TWIN_LOG")
            .env("ROS_DOMAIN_ID", "0")
            .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .expect("starting twin run"),
    );
    let peer_status = peer.wait_for(Duration::from_secs(440));
    // Clean shutdown: SIGTERM to the twin (by its PID), which must exit 0 promptly.
    let t0 = Instant::now();
    let _ = Command::new("kill")
        .args(["-TERM", &twin.0.id().to_string()])
        .status();
    let twin_status = twin.wait_for(Duration::from_secs(20));
    let sigterm_to_exit_s = t0.elapsed().as_secs_f64();
    let twin_log = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        peer_status.is_some_and(|s| s.success()),
        "peer failed or timed out ({peer_status:?}); twin log:\n{twin_log}"
    );
    let peer: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    Run {
        peer,
        twin_log,
        twin_exit: twin_status.and_then(|s| s.code()),
        sigterm_to_exit_s,
    }
}

fn plc(run: &Run) -> &Vec<Value> {
    run.peer["plc"].as_array().expect("plc array")
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or(f64::NAN)
}

fn mean_draught(run: &Run, (a, b): (f64, f64)) -> (f64, usize) {
    let xs: Vec<f64> = plc(run)
        .iter()
        .filter(|s| (a..b).contains(&f(s, "stamp")))
        .map(|s| f(s, "draught_n"))
        .collect();
    (xs.iter().sum::<f64>() / xs.len().max(1) as f64, xs.len())
}

#[test]
fn plc_status_arrives_at_the_configured_cycle_in_simulated_time() {
    let run = scenario();
    let s = plc(run);
    assert!(s.len() >= 50, "only {} plc/status received", s.len());
    let mut gaps = 0;
    for w in s.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let dseq = b["seq"].as_u64().unwrap() - a["seq"].as_u64().unwrap();
        gaps += (dseq != 1) as u32;
        let dt = f(b, "stamp") - f(a, "stamp");
        assert!(
            (dt - 0.1 * dseq as f64).abs() < 1e-6,
            "PLC cycle {dt} s for {dseq} sequence steps (expected 0.1 s each)"
        );
    }
    // Best effort on loopback: a few losses would be legal, but not many.
    assert!(
        gaps * 20 < s.len() as u32,
        "{gaps} gaps in {} samples",
        s.len()
    );
    assert_eq!(s[0]["frame"], "hitch_link");
}

#[test]
fn clock_advances() {
    let run = scenario();
    let c: Vec<f64> = run.peer["clock_samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(c.len() >= 20, "{} /clock samples", c.len());
    assert!(c.windows(2).all(|w| w[1] >= w[0]), "/clock went backwards");
    assert!(
        c.last().unwrap() - c[0] > 5.0,
        "/clock from {} to {}",
        c[0],
        c.last().unwrap()
    );
}

#[test]
// The field's draught falls 23 % from 5 to 12.5 Hz at 1 km/h. Since the tile-seam fix
// (2026-12-17) the twin's falls much less: 14 % between the calibration's steady runs, and
// in this live step 5 -> 14.5 Hz 3.7 % (8484 -> 8168 N; at 4 km/h 1.1 %). Until the physics
// gives the field's effect (issue 4), this guards the direction: the draught must not rise.
fn higher_vibration_setpoint_does_not_raise_the_reported_draught() {
    let run = scenario();
    let t_step = plc(run)
        .iter()
        .find(|s| f(s, "frequency_setpoint_hz") == 14.5)
        .map(|s| f(s, "stamp"))
        .expect("the 14.5 Hz setpoint never took effect");
    assert!(
        t_step >= BEFORE.1,
        "setpoint at {t_step} s, inside the 'before' window"
    );
    let after_w = (t_step + AFTER_STEP.0, t_step + AFTER_STEP.1);
    let (before, n0) = mean_draught(run, BEFORE);
    let (after, n1) = mean_draught(run, after_w);
    eprintln!("draught 5 Hz {before:.0} N ({n0} samples, {BEFORE:?} s) → 14.5 Hz {after:.0} N ({n1} samples, {after_w:?} s; step at {t_step:.1} s)");
    assert!(n0 >= 15 && n1 >= 15, "too few samples: {n0}, {n1}");
    // The step must reach the plant: the measured frequency follows it.
    let f_after: Vec<f64> = plc(run)
        .iter()
        .filter(|s| f(s, "stamp") >= after_w.0)
        .map(|s| f(s, "frequency_hz"))
        .collect();
    assert!(
        f_after.iter().all(|x| (x - 14.5).abs() < 0.3),
        "frequency after the step: {f_after:?}"
    );
    // Windows of 6 and 7 s (1.7 and 1.9 m of travel); they still carry the soil's own
    // variation of a few per cent, hence the 2 % margin.
    assert!(
        after < 1.02 * before,
        "draught at 14.5 Hz ({after:.0} N) rose above that at 5 Hz ({before:.0} N)"
    );
}

#[test]
fn out_of_range_setpoint_is_rejected_and_on_diagnostics() {
    let run = scenario();
    let diag = run.peer["diagnostics"].as_array().unwrap();
    let setpoint_status = |d: &Value| {
        d["status"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["name"].as_str().unwrap().ends_with("setpoints"))
            .cloned()
    };
    let warned = diag.iter().filter_map(setpoint_status).find(|s| {
        s["level"] == 1
            && s["message"]
                .as_str()
                .unwrap()
                .contains("50 Hz is out of range")
    });
    assert!(
        warned.is_some(),
        "no WARN with the rejection on /diagnostics"
    );
    let nan = diag.iter().filter_map(setpoint_status).any(|s| {
        s["message"]
            .as_str()
            .unwrap()
            .contains("not a finite number")
    });
    assert!(nan, "NaN setpoint not reported");
    // The node keeps the last good value.
    for s in plc(run).iter().filter(|s| f(s, "stamp") > STEP_S + 0.7) {
        assert_eq!(f(s, "frequency_setpoint_hz"), 14.5);
    }
    assert!(run.twin_log.contains("setpoint rejected"), "no log line");
    // The runtime diagnostics carry the figures.
    let last = diag.last().unwrap();
    let rt = &last["status"][0]["values"];
    for k in ["achieved_real_time_factor", "step_time_s", "overruns"] {
        assert!(rt.get(k).is_some(), "{k} missing from /diagnostics");
    }
}

#[test]
fn malformed_command_is_counted_not_fatal() {
    let run = scenario();
    let diag = run.peer["diagnostics"].as_array().unwrap();
    let counted = diag.iter().any(|d| {
        d["status"][1]["values"]["malformed"]
            .as_str()
            .is_some_and(|v| v != "0")
    });
    assert!(counted, "the truncated speed command was not counted");
    // The node kept running: PLC status continued after it.
    let t_bad = STEP_S + 1.5;
    assert!(plc(run).iter().any(|s| f(s, "stamp") > t_bad + 1.0));
}

#[test]
fn best_effort_subscriber_receives_and_names_are_ros2s() {
    let run = scenario();
    let c = &run.peer["counts"];
    assert!(c["plc_sensor_qos"].as_u64().unwrap() > 10, "{c}");
    assert!(c["wrench"].as_u64().unwrap() > 10, "{c}");
    // A reliable reader does not match the best-effort writer (as with ROS 2).
    assert_eq!(c["plc_reliable_qos"].as_u64().unwrap(), 0, "{c}");
    let w = &run.peer["wrench_last"];
    assert_eq!(w["frame"], "shovel_pin");
    assert!(f(w, "fx") < 0.0, "force.x = −draught: {w}");
    let pubs = &run.peer["endpoints"]["publications"];
    let subs = &run.peer["endpoints"]["subscriptions"];
    for (topic, ty) in [
        (
            "rt/harvester/plc/status",
            "harvester_msgs::msg::dds_::PlcStatus_",
        ),
        (
            "rt/harvester/tool/wrench",
            "geometry_msgs::msg::dds_::WrenchStamped_",
        ),
        ("rt/clock", "rosgraph_msgs::msg::dds_::Clock_"),
        (
            "rt/diagnostics",
            "diagnostic_msgs::msg::dds_::DiagnosticArray_",
        ),
        (
            "rr/harvester/twin/get_parametersReply",
            "rcl_interfaces::srv::dds_::GetParameters_Response_",
        ),
    ] {
        assert_eq!(pubs[topic], ty, "publication {topic}");
    }
    for (topic, ty) in [
        (
            "rt/harvester/plc/cmd/vibration",
            "harvester_msgs::msg::dds_::VibrationCommand_",
        ),
        (
            "rt/harvester/plc/cmd/speed",
            "harvester_msgs::msg::dds_::SpeedCommand_",
        ),
        (
            "rq/harvester/twin/set_parametersRequest",
            "rcl_interfaces::srv::dds_::SetParameters_Request_",
        ),
    ] {
        assert_eq!(subs[topic], ty, "subscription {topic}");
    }
}

#[test]
fn sigterm_stops_the_node_cleanly() {
    let run = scenario();
    assert_eq!(run.twin_exit, Some(0), "twin log:\n{}", run.twin_log);
    assert!(run.sigterm_to_exit_s < 10.0, "{} s", run.sigterm_to_exit_s);
    assert!(run.twin_log.contains("ROS 2 node /harvester/twin stopped"));
}

#[test]
fn a_run_with_a_peer_logs_no_error_from_start_to_shutdown() {
    // Before the teardown order and the log filter were fixed, every run logged three
    // (RustDDS endpoint removal, ros2-client's spinner signal, and its /clock reader's type).
    let run = scenario();
    let errors: Vec<&str> = run
        .twin_log
        .lines()
        .filter(|l| l.contains(" ERROR "))
        .collect();
    assert!(
        errors.is_empty(),
        "error lines in the twin's log:\n{}",
        errors.join("\n")
    );
}

//! Recording and replay end to end (issue 7): `twin run --record` bags read completely by the
//! twin's reader and by the Python readers (tests/python/bags/check_bag.py); SIGINT finishes
//! the bag; SIGKILL leaves a bag that `twin bag recover` restores; `twin replay --drive`
//! follows a recorded frequency step and replays a bag written by `mcap-ros2-support`.
//!
//! Needs the release binary (`cargo build --release -p twin_node`, or `TWIN_BIN=path`) and
//! python3 with `pip install rosbags mcap mcap-ros2-support`. The DEM runs at ≈0.3× real
//! time on 2 cores, so every run is a second or two of simulated time.

use bags::{Bag, BagError, BagWriter, Qos, WriterOptions};
use msgs::builtin_interfaces::Time;
use msgs::harvester_msgs::{PlcStatus, VibrationCommand};
use msgs::rosgraph_msgs::Clock;
use msgs::std_msgs::Header;
use serde_json::json;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const STATUS: &str = "/harvester/plc/status";
const PIP_HINT: &str = "pip install rosbags mcap mcap-ros2-support";

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

use integration_tests::{twin_bin, Scratch};

fn scratch(name: &str) -> Scratch {
    Scratch::new("record-replay", name)
}

/// Runs `twin ARGS` to completion; panics with its output on failure.
fn twin(args: &[&str]) -> String {
    let o = Command::new(twin_bin())
        .current_dir(workspace())
        .args(["--log", "warn"])
        .args(args)
        .output()
        .expect("running twin");
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "twin {args:?} failed:\n{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// A recording `twin run` that runs until signalled.
struct Recording {
    child: Child,
    /// The writer's "bag flushed: N messages" log lines: (flushes seen, N of the last).
    flushed: Arc<Mutex<(u32, u64)>>,
}

impl Recording {
    /// Waits (up to `limit`) until at least `flushes` periodic flushes have put at least
    /// `messages` on disk, so that a kill leaves a known minimum however slow the machine;
    /// returns the messages on disk as of the last flush seen.
    fn wait_flushed(&self, flushes: u32, messages: u64, limit: Duration) -> u64 {
        let t0 = Instant::now();
        loop {
            let (n, m) = *self.flushed.lock().unwrap();
            if n >= flushes && m >= messages {
                return m;
            }
            assert!(
                t0.elapsed() < limit,
                "after {limit:?}, {n} flushes with {m} messages on disk"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// Starts a recording `twin run`; returns once the bag exists.
fn spawn_recording(bag: &Path, time_scale: &str) -> Recording {
    let mut child = Command::new(twin_bin())
        .current_dir(workspace())
        .args([
            "--log",
            "info,bags=debug",
            "run",
            "--no-ros",
            "--quiet",
            "--time-scale",
        ])
        .arg(time_scale)
        .arg("--record")
        .arg(bag)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn twin run");
    let stderr = child.stderr.take().expect("stderr");
    let mut lines = BufReader::new(stderr).lines();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        match lines.next() {
            Some(Ok(l)) if l.contains("recording to") => break,
            Some(Ok(_)) if Instant::now() < deadline => {}
            other => panic!("twin run did not start recording: {other:?}"),
        }
    }
    let flushed = Arc::new(Mutex::new((0, 0)));
    let seen = Arc::clone(&flushed);
    // Keeps draining stderr so the child never blocks on a full pipe.
    std::thread::spawn(move || {
        for l in lines.map_while(Result::ok) {
            let n = l
                .split_once("bag flushed: ")
                .and_then(|(_, rest)| rest.split_whitespace().next()?.parse::<u64>().ok());
            if let Some(n) = n {
                let mut f = seen.lock().unwrap();
                *f = (f.0 + 1, n);
            }
        }
    });
    Recording { child, flushed }
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(ok.success(), "kill {sig} failed");
}

fn wait(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("wait") {
            return s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("twin did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn python() -> &'static str {
    match Command::new("python3")
        .args(["-c", "import rosbags, mcap, mcap_ros2"])
        .output()
    {
        Ok(o) if o.status.success() => "python3",
        Ok(o) => panic!(
            "the Python bag readers are missing ({}); run: {PIP_HINT}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => panic!("python3 not found ({e}); install Python 3, then: {PIP_HINT}"),
    }
}

/// Per-topic counts of a bag as the twin's reader sees them (non-empty topics).
fn counts(bag: &Bag) -> BTreeMap<String, u64> {
    bag.info()
        .topics
        .iter()
        .filter(|t| t.message_count > 0)
        .map(|t| (t.name.clone(), t.message_count))
        .collect()
}

/// Both Python readers decode every message of `bag` with the same counts as ours.
fn check_with_python(bag: &Path, expect: serde_json::Value) {
    let py = python();
    let expect_path = bag.with_extension("expect.json");
    std::fs::write(&expect_path, expect.to_string()).expect("expect.json");
    let out = Command::new(py)
        .arg(workspace().join("tests/python/bags/check_bag.py"))
        .arg(bag)
        .arg("--msg-dir")
        .arg(workspace().join("msgs/msg"))
        .arg("--expect")
        .arg(&expect_path)
        .output()
        .expect("run check_bag.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "check_bag.py failed on {}:\n{stdout}\n{}",
        bag.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).expect("report json");
    assert_eq!(report["failures"], json!([]), "{stdout}");
    for reader in ["rosbags_file", "mcap_ros2", "rosbags_dir"] {
        assert_eq!(report[reader], expect["topics"], "{reader}: {stdout}");
    }
}

/// Every topic's log times are non-decreasing, and each PLC status is stamped with its log time.
fn assert_monotonic(bag: &Bag) {
    let mut last: BTreeMap<String, u64> = BTreeMap::new();
    for m in bag.messages() {
        let m = m.expect("message");
        let prev = last
            .insert(m.topic().to_string(), m.log_time_ns)
            .unwrap_or(0);
        assert!(m.log_time_ns >= prev, "{} goes back in time", m.topic());
    }
    for (t, s) in bag.read_topic::<PlcStatus>(STATUS).expect("status") {
        assert_eq!(s.header.stamp.as_nanos() as u64, t, "stamp = sim time");
    }
}

#[test]
fn run_record_writes_a_bag_that_every_reader_reads_completely() {
    let root = scratch("run");
    let bag_dir = root.join("run2s");
    let out = twin(&[
        "run",
        "--no-ros",
        "--quiet",
        "--time-scale",
        "max",
        "--duration",
        "2",
        "--record",
        bag_dir.to_str().unwrap(),
    ]);
    assert!(out.contains("recorded"), "{out}");
    let bag = Bag::open(&bag_dir).expect("a finished bag");
    let c = counts(&bag);
    let status = c[STATUS];
    assert!(
        (19..=21).contains(&status),
        "PLC status count {status}: {c:?}"
    );
    assert_eq!(c["/harvester/tool/wrench"], status);
    assert!(c["/clock"] >= 190, "clock every 10 ms: {c:?}");
    assert!(c["/diagnostics"] >= 1, "{c:?}");
    let topics = &bag.info().topics;
    let qos = |name: &str| topics.iter().find(|t| t.name == name).unwrap().qos.clone();
    assert_eq!(qos(STATUS), Some(vec![Qos::sensor_data()]));
    assert_monotonic(&bag);
    let seq: Vec<u32> = bag
        .read_topic::<PlcStatus>(STATUS)
        .unwrap()
        .iter()
        .map(|(_, s)| s.sequence_number)
        .collect();
    assert!(seq.windows(2).all(|w| w[1] == w[0] + 1), "{seq:?}");
    let clock = bag.read_topic::<Clock>("/clock").unwrap();
    assert!(clock.last().unwrap().1.clock.as_secs_f64() > 1.99);
    check_with_python(
        &bag_dir,
        json!({
            "topics": c,
            "rosbag2_metadata_record": true,
            "values": [
                {"topic": STATUS, "index": 0, "field": "header.frame_id", "value": "hitch_link"},
                {"topic": STATUS, "index": 4, "field": "vibration_frequency_setpoint_hz", "value": 9.75},
                {"topic": STATUS, "index": 4, "field": "forward_speed_setpoint_kmh", "value": 2.0}
            ]
        }),
    );
}

#[test]
fn sigint_to_a_recording_run_leaves_a_finished_bag() {
    let root = scratch("sigint");
    let bag_dir = root.join("interrupted");
    let mut rec = spawn_recording(&bag_dir, "max");
    rec.wait_flushed(2, 60, Duration::from_secs(120));
    signal(&rec.child, "-INT");
    let status = wait(&mut rec.child, Duration::from_secs(30));
    assert!(status.success(), "twin run after SIGINT: {status}");
    assert!(bag_dir.join("metadata.yaml").exists());
    let bag = Bag::open(&bag_dir).expect("SIGINT leaves a finished bag");
    let c = counts(&bag);
    assert!(c[STATUS] >= 3, "{c:?}");
    assert_monotonic(&bag);
    check_with_python(
        &bag_dir,
        json!({"topics": c, "rosbag2_metadata_record": true}),
    );
}

#[test]
fn sigkill_leaves_a_bag_that_twin_bag_recover_restores() {
    let root = scratch("sigkill");
    let bag_dir = root.join("killed");
    let mut rec = spawn_recording(&bag_dir, "max");
    // Several periodic (1 s) flushes holding at least 1.5 simulated seconds (≈ 130 /clock,
    // 13 PLC cycles), then a kill between two of them.
    let on_disk = rec.wait_flushed(3, 150, Duration::from_secs(120));
    signal(&rec.child, "-KILL");
    let _ = wait(&mut rec.child, Duration::from_secs(10));
    assert!(
        !bag_dir.join("metadata.yaml").exists(),
        "killed before finish"
    );
    match Bag::open(&bag_dir) {
        Err(BagError::Truncated { .. }) | Err(BagError::Corrupt { .. }) => {}
        Err(e) => panic!("unexpected error for a killed recording: {e}"),
        Ok(_) => panic!("a killed recording cannot be a finished bag"),
    }
    let fixed = root.join("recovered");
    twin(&[
        "bag",
        "recover",
        bag_dir.to_str().unwrap(),
        fixed.to_str().unwrap(),
    ]);
    let bag = Bag::open(&fixed).expect("recovered bag");
    let c = counts(&bag);
    // Everything the writer reported on disk before the kill, at least.
    let total: u64 = c.values().sum();
    assert!(
        total >= on_disk,
        "recovered {total} of {on_disk} flushed: {c:?}"
    );
    assert!(c[STATUS] >= 8, "{c:?}");
    assert!(c["/clock"] >= 80, "{c:?}");
    assert_monotonic(&bag);
    // Everything up to the last flush, without gaps.
    let seq: Vec<u32> = bag
        .read_topic::<PlcStatus>(STATUS)
        .unwrap()
        .iter()
        .map(|(_, s)| s.sequence_number)
        .collect();
    assert!(seq.windows(2).all(|w| w[1] == w[0] + 1), "{seq:?}");
    check_with_python(&fixed, json!({"topics": c}));
}

fn status_msg(t_ns: u64, seq: u32, f_set: f64, f: f64) -> PlcStatus {
    PlcStatus {
        header: Header::new(Time::from_nanos(t_ns as i64), "hitch_link"),
        sequence_number: seq,
        draught_force_n: 17_000.0,
        vibration_frequency_hz: f,
        vibration_amplitude_m: 0.018,
        forward_speed_kmh: 2.0,
        working_depth_m: 0.2,
        vibration_frequency_setpoint_hz: f_set,
        forward_speed_setpoint_kmh: 2.0,
        vibration_state: PlcStatus::VIBRATION_ON,
    }
}

/// A recorded run with a vibration step 9.75 → 12 Hz at `step_s`, stamped from `t0_ns`.
fn step_bag(dir: &Path, t0_ns: u64, step_s: f64, end_s: f64, with_command: bool) {
    let mut w = BagWriter::create(dir, WriterOptions::default()).expect("create");
    let st = w
        .add_message_topic::<PlcStatus>(STATUS, &Qos::sensor_data())
        .expect("status");
    let n = (end_s / 0.1).round() as u32;
    for i in 1..=n {
        let t = f64::from(i) * 0.1;
        let f = if t + 1e-9 < step_s { 9.75 } else { 12.0 };
        let ns = t0_ns + (t * 1e9).round() as u64;
        w.write_message(st, ns, &status_msg(ns, i, f, f)).unwrap();
    }
    if with_command {
        let cmd = w
            .add_message_topic::<VibrationCommand>(
                "/harvester/plc/cmd/vibration",
                &Qos::reliable(10),
            )
            .expect("cmd");
        let ns = t0_ns + (step_s * 1e9).round() as u64;
        w.write_message(
            cmd,
            ns,
            &VibrationCommand {
                header: Header::new(Time::from_nanos(ns as i64), ""),
                frequency_hz: 12.0,
            },
        )
        .unwrap();
    }
    w.finish().expect("finish");
}

/// The twin's PLC status of a driven bag follows the step at `step_ns`.
fn assert_follows_step(out: &Path, step_ns: u64) {
    let bag = Bag::open(out).expect("replay output");
    let twin = bag.read_topic::<PlcStatus>(STATUS).expect("twin status");
    assert!(twin.len() >= 8, "{} twin PLC status messages", twin.len());
    let before: Vec<_> = twin.iter().filter(|(t, _)| *t < step_ns).collect();
    let after: Vec<_> = twin
        .iter()
        .filter(|(t, _)| *t > step_ns + 50_000_000)
        .collect();
    assert!(!before.is_empty() && !after.is_empty());
    for (_, s) in &before {
        assert_eq!(s.vibration_frequency_setpoint_hz, 9.75);
    }
    for (_, s) in &after {
        assert_eq!(s.vibration_frequency_setpoint_hz, 12.0);
    }
    let f_before = before.last().unwrap().1.vibration_frequency_hz;
    let f_end = after.last().unwrap().1.vibration_frequency_hz;
    assert!(
        f_end > f_before + 0.5,
        "measured frequency follows the step: {f_before} -> {f_end} Hz"
    );
    let c = counts(&bag);
    assert!(c.contains_key("/recorded/harvester/plc/status"), "{c:?}");
    check_with_python(out, json!({"topics": c, "rosbag2_metadata_record": true}));
}

#[test]
fn replay_drive_follows_a_recorded_frequency_step() {
    let root = scratch("drive");
    // Sim-time bag with a setpoint command at 0.6 s.
    let bag = root.join("step");
    step_bag(&bag, 0, 0.6, 1.4, true);
    let out = root.join("step_out");
    let text = twin(&[
        "replay",
        bag.to_str().unwrap(),
        "--drive",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(text.contains("1 setpoints applied"), "{text}");
    assert_follows_step(&out, 600_000_000);
    let b = Bag::open(&out).unwrap();
    assert_eq!(counts(&b)["/recorded/harvester/plc/status"], 14);
    assert_eq!(
        b.read_topic::<VibrationCommand>("/harvester/plc/cmd/vibration")
            .unwrap()
            .len(),
        1
    );
}

#[test]
fn replay_drive_uses_status_setpoints_of_a_wall_clock_bag() {
    let root = scratch("drive-status");
    // A field-style log stamped with wall-clock time and no commands: the setpoint fields
    // drive the twin, and its output lies on the bag's own time axis.
    let t0 = 1_765_000_000_000_000_000u64;
    let bag = root.join("field_step");
    step_bag(&bag, t0, 0.5, 1.2, false);
    let out = root.join("field_step_drive");
    twin(&["replay", bag.to_str().unwrap(), "--drive"]);
    assert!(out.exists(), "default output beside the bag");
    let b = Bag::open(&out).unwrap();
    assert!(b.info().start_ns >= t0, "aligned on the recorded times");
    assert_follows_step(&out, t0 + 500_000_000);
}

#[test]
fn a_bag_written_by_mcap_ros2_support_replays_with_drive() {
    let py = python();
    let root = scratch("pywriter");
    let file = root.join("py.mcap");
    let o = Command::new(py)
        .arg(workspace().join("tests/python/bags/write_bag.py"))
        .arg(&file)
        .arg("--msgs-root")
        .arg(workspace().join("msgs"))
        .args(["--count", "12"])
        .output()
        .expect("write_bag.py");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = root.join("py_drive");
    twin(&[
        "replay",
        file.to_str().unwrap(),
        "--drive",
        "--out",
        out.to_str().unwrap(),
    ]);
    let bag = Bag::open(&out).expect("output");
    let c = counts(&bag);
    assert_eq!(c["/recorded/harvester/plc/status"], 12, "{c:?}");
    assert!((10..=12).contains(&c[STATUS]), "{c:?}");
    let twin_status = bag.read_topic::<PlcStatus>(STATUS).unwrap();
    assert!(twin_status
        .iter()
        .all(|(_, s)| s.vibration_frequency_setpoint_hz == 9.75));
    check_with_python(&out, json!({"topics": c, "rosbag2_metadata_record": true}));
}

#[test]
fn replay_refuses_bad_input_with_a_clear_error() {
    let root = scratch("bad");
    let junk = root.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let o = Command::new(twin_bin())
        .args(["--log", "warn", "replay"])
        .arg(&junk)
        .arg("--drive")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("junk.mcap"), "{err}");
    // A bag without setpoints or status names what is missing.
    let dir = root.join("clock_only");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    let c = w
        .add_message_topic::<Clock>("/clock", &Qos::default())
        .unwrap();
    w.write_message(c, 1, &Clock { clock: Time::ZERO }).unwrap();
    w.finish().unwrap();
    let o = Command::new(twin_bin())
        .args(["--log", "warn", "replay"])
        .arg(&dir)
        .arg("--drive")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no setpoints to replay"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

//! Bags the project writes, checked with independent real readers: PyPI `rosbags` and
//! `mcap` + `mcap-ros2-support` (tests/python/bags/check_bag.py); a bag written by
//! `mcap-ros2-support` (write_bag.py) read by the twin; a recording killed with SIGKILL
//! recovered to all its complete data.
//!
//! Needs python3 with `pip install rosbags mcap mcap-ros2-support`; without them these tests
//! fail and say so (CI installs them).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use integration_tests::Scratch;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bags::field::{import_csv, shipped_clay_csv, ImportOptions, FIELD_TOPIC, PLC_TOPIC};
use bags::{recover, Bag, BagError, BagWriter, Qos, RecoverOptions, WriterOptions};
use msgs::builtin_interfaces::Time;
use msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use msgs::geometry_msgs::{Vector3, Wrench, WrenchStamped};
use msgs::harvester_msgs::{PlcStatus, SpeedCommand, VibrationCommand};
use msgs::rosgraph_msgs::Clock;
use msgs::std_msgs::Header;
use serde_json::json;

const PIP_HINT: &str = "pip install rosbags mcap mcap-ros2-support";

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("repo root")
        .to_path_buf()
}

fn scratch(name: &str) -> Scratch {
    Scratch::new("bags-readers", name)
}

/// Fails the test (never skips) when python3 or the reader packages are missing.
fn python() -> &'static str {
    let ok = Command::new("python3")
        .args(["-c", "import rosbags, mcap, mcap_ros2"])
        .output();
    match ok {
        Ok(o) if o.status.success() => "python3",
        Ok(o) => panic!(
            "the Python bag readers are missing ({}); run: {PIP_HINT}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => panic!("python3 not found ({e}); install Python 3, then: {PIP_HINT}"),
    }
}

/// Runs check_bag.py on `bag` with the expectations; panics with its report on failure.
fn check_with_python(bag: &Path, expect: serde_json::Value) {
    let py = python();
    let expect_path = bag.with_extension("expect.json");
    std::fs::write(&expect_path, expect.to_string()).expect("expect.json");
    let out = Command::new(py)
        .arg(repo().join("tests/python/bags/check_bag.py"))
        .arg(bag)
        .arg("--msg-dir")
        .arg(repo().join("msgs/msg"))
        .arg("--expect")
        .arg(&expect_path)
        .output()
        .expect("run check_bag.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "check_bag.py failed on {}:\n{stdout}\n{stderr}",
        bag.display()
    );
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).expect("report json");
    assert_eq!(report["failures"], json!([]), "{stdout}");
    // Both readers (and rosbags on the directory) saw the expected counts.
    for reader in ["rosbags_file", "mcap_ros2"] {
        assert_eq!(report[reader], expect["topics"], "{reader}: {stdout}");
    }
    if bag.is_dir() {
        assert_eq!(report["rosbags_dir"], expect["topics"], "{stdout}");
    }
}

fn plc(i: u32) -> PlcStatus {
    PlcStatus {
        header: Header::new(Time::from_nanos(i64::from(i) * 100_000_000), "hitch_link"),
        sequence_number: i,
        draught_force_n: 17_000.0 + f64::from(i) * 0.5,
        vibration_frequency_hz: 9.75,
        vibration_amplitude_m: f64::NAN,
        forward_speed_kmh: 2.0,
        working_depth_m: 0.2,
        vibration_frequency_setpoint_hz: 9.75,
        forward_speed_setpoint_kmh: 2.0,
        vibration_state: PlcStatus::VIBRATION_ON,
    }
}

#[test]
fn every_kind_of_twin_bag_opens_in_rosbags_and_mcap_ros2() {
    let root = scratch("kinds");

    // 1. A twin recording with every topic type the node publishes.
    let dir = root.join("twin_run");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("create");
    let status = w
        .add_message_topic::<PlcStatus>(PLC_TOPIC, &Qos::default())
        .expect("status");
    let wrench = w
        .add_message_topic::<WrenchStamped>("/harvester/tool/wrench", &Qos::sensor_data())
        .expect("wrench");
    let vib = w
        .add_message_topic::<VibrationCommand>("/harvester/plc/cmd/vibration", &Qos::default())
        .expect("vib");
    let speed = w
        .add_message_topic::<SpeedCommand>("/harvester/plc/cmd/speed", &Qos::default())
        .expect("speed");
    let clock = w
        .add_message_topic::<Clock>("/clock", &Qos::reliable(1))
        .expect("clock");
    let diag = w
        .add_message_topic::<DiagnosticArray>("/diagnostics", &Qos::latched())
        .expect("diag");
    for i in 0..500u32 {
        let t = u64::from(i) * 100_000_000;
        let stamp = Time::from_nanos(t as i64);
        w.write_message(status, t, &plc(i)).expect("status");
        w.write_message(
            wrench,
            t,
            &WrenchStamped {
                header: Header::new(stamp, "tool"),
                wrench: Wrench {
                    force: Vector3::new(-17_000.0 - f64::from(i), 0.0, 3_000.0),
                    torque: Vector3::new(0.0, 120.0, 0.0),
                },
            },
        )
        .expect("wrench");
        w.write_message(clock, t, &Clock { clock: stamp })
            .expect("clock");
        if i.is_multiple_of(100) {
            w.write_message(
                vib,
                t,
                &VibrationCommand {
                    header: Header::new(stamp, ""),
                    frequency_hz: 5.0 + f64::from(i / 100),
                },
            )
            .expect("vib");
            w.write_message(
                speed,
                t,
                &SpeedCommand {
                    header: Header::new(stamp, ""),
                    speed_kmh: 1.0 + f64::from(i / 100),
                },
            )
            .expect("speed");
            w.write_message(
                diag,
                t,
                &DiagnosticArray {
                    header: Header::new(stamp, ""),
                    status: vec![DiagnosticStatus {
                        level: DiagnosticStatus::OK,
                        name: "twin: plc".into(),
                        message: "running".into(),
                        hardware_id: "twin".into(),
                        values: vec![KeyValue {
                            key: "cycle".into(),
                            value: i.to_string(),
                        }],
                    }],
                },
            )
            .expect("diag");
        }
    }
    w.finish().expect("finish");
    check_with_python(
        &dir,
        json!({
            "topics": {
                PLC_TOPIC: 500, "/harvester/tool/wrench": 500, "/clock": 500,
                "/harvester/plc/cmd/vibration": 5, "/harvester/plc/cmd/speed": 5,
                "/diagnostics": 5
            },
            "rosbag2_metadata_record": true,
            "values": [
                {"topic": PLC_TOPIC, "index": 0, "field": "header.frame_id", "value": "hitch_link"},
                {"topic": PLC_TOPIC, "index": 321, "field": "sequence_number", "value": 321},
                {"topic": PLC_TOPIC, "index": 321, "field": "draught_force_n", "value": 17160.5},
                {"topic": PLC_TOPIC, "index": 321, "field": "header.stamp.sec", "value": 32},
                {"topic": PLC_TOPIC, "index": 321, "field": "header.stamp.nanosec", "value": 100000000},
                {"topic": PLC_TOPIC, "index": 7, "field": "vibration_amplitude_m", "value": "nan"},
                {"topic": PLC_TOPIC, "index": 7, "field": "vibration_state", "value": 2},
                {"topic": "/harvester/tool/wrench", "index": 499, "field": "wrench.force.x", "value": -17499.0},
                {"topic": "/harvester/plc/cmd/vibration", "index": 4, "field": "frequency_hz", "value": 9.0},
                {"topic": "/harvester/plc/cmd/speed", "index": 2, "field": "speed_kmh", "value": 3.0},
                {"topic": "/clock", "index": 499, "field": "clock.sec", "value": 49},
                {"topic": "/diagnostics", "index": 3, "field": "status.0.name", "value": "twin: plc"}
            ]
        }),
    );

    // 2. The shipped field CSV imported as FieldObservation messages.
    let field = root.join("clay_field");
    let opts = ImportOptions {
        soil: "clay".into(),
        depth_m: 0.2,
        ..ImportOptions::default()
    };
    import_csv(shipped_clay_csv(), &field, &opts).expect("import");
    check_with_python(
        &field,
        json!({
            "topics": {FIELD_TOPIC: 9},
            "rosbag2_metadata_record": true,
            "values": [
                {"topic": FIELD_TOPIC, "index": 0, "field": "draught_n", "value": 16542.170},
                {"topic": FIELD_TOPIC, "index": 8, "field": "frequency_hz", "value": 12.5},
                {"topic": FIELD_TOPIC, "index": 8, "field": "speed_kmh", "value": 4.0},
                {"topic": FIELD_TOPIC, "index": 8, "field": "drawbar_power_kw", "value": 21.644},
                {"topic": FIELD_TOPIC, "index": 4, "field": "soil", "value": "clay"},
                {"topic": FIELD_TOPIC, "index": 4, "field": "source", "value": "clay_training"}
            ]
        }),
    );

    // 3. A field time series imported as PlcStatus.
    let csv = root.join("log.csv");
    std::fs::write(
        &csv,
        "time_s,draught_n,frequency_hz,speed_kmh\n0,10,5,1\n0.5,11,5,1\n1.0,12,5,1\n",
    )
    .expect("csv");
    let series = root.join("field_log");
    import_csv(&csv, &series, &ImportOptions::default()).expect("import series");
    check_with_python(
        &series,
        json!({
            "topics": {PLC_TOPIC: 3},
            "values": [
                {"topic": PLC_TOPIC, "index": 1, "field": "header.stamp.nanosec", "value": 500000000},
                {"topic": PLC_TOPIC, "index": 2, "field": "draught_force_n", "value": 12.0}
            ]
        }),
    );

    // 4. A recovered bag (cut copy of the twin run).
    let mcap = std::fs::read(dir.join("twin_run_0.mcap")).expect("mcap");
    let cut = root.join("cut.mcap");
    std::fs::write(&cut, &mcap[..mcap.len() * 2 / 3]).expect("cut");
    let rec = root.join("recovered");
    let report = recover(&cut, &rec, RecoverOptions::default()).expect("recover");
    let per_topic = report.salvage.per_topic.clone();
    assert!(report.output.metadata.message_count > 0);
    check_with_python(
        &rec,
        json!({
            "topics": per_topic,
            "rosbag2_metadata_record": true,
            "values": [{"topic": PLC_TOPIC, "index": 0, "field": "sequence_number", "value": 0}]
        }),
    );
}

#[test]
fn a_bag_written_by_mcap_ros2_support_reads_in_the_twin() {
    let py = python();
    let root = scratch("pywriter");
    let file = root.join("py.mcap");
    let out = Command::new(py)
        .arg(repo().join("tests/python/bags/write_bag.py"))
        .arg(&file)
        .arg("--msgs-root")
        .arg(repo().join("msgs"))
        .args(["--count", "250"])
        .output()
        .expect("run write_bag.py");
    assert!(
        out.status.success(),
        "write_bag.py failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let bag = Bag::open(&file).expect("open the Python-written file");
    let info = bag.info();
    assert_eq!(info.message_count, 250);
    assert_eq!(info.files[0].profile, "ros2");
    assert_eq!(info.topics.len(), 1);
    assert_eq!(info.topics[0].type_name, "harvester_msgs/msg/PlcStatus");
    assert_eq!(info.topics[0].qos, None, "mcap-ros2-support writes no QoS");
    assert_eq!(info.end_ns, 249 * 100_000_000);
    let msgs = bag.read_topic::<PlcStatus>(PLC_TOPIC).expect("decode");
    assert_eq!(msgs.len(), 250);
    for (i, (t, m)) in msgs.iter().enumerate() {
        let i = i as u32;
        assert_eq!(*t, u64::from(i) * 100_000_000);
        assert_eq!(m.sequence_number, i);
        assert_eq!(m.draught_force_n, 1000.0 + f64::from(i));
        assert_eq!(m.header.stamp.as_nanos(), i64::from(i) * 100_000_000);
        assert_eq!(m.header.frame_id, "hitch_link");
        assert_eq!(m.vibration_state, PlcStatus::VIBRATION_ON);
    }
    // Rewritten as a rosbag2 directory (QoS filled in, metadata.yaml), rosbags reads the
    // directory too, which it would not for the raw file placed in a directory (§6).
    let rec = root.join("as_bag");
    let report = recover(&file, &rec, RecoverOptions::default()).expect("rewrite");
    assert!(report
        .notes
        .iter()
        .any(|n| n.contains("offered_qos_profiles")));
    check_with_python(
        &rec,
        json!({
            "topics": {PLC_TOPIC: 250},
            "values": [{"topic": PLC_TOPIC, "index": 249, "field": "draught_force_n", "value": 1249.0}]
        }),
    );
}

/// Child half of the SIGKILL test: records PlcStatus until killed, printing after each
/// periodic flush how many messages are on disk. Does nothing unless the parent set the
/// directory variable.
#[test]
#[ignore = "helper process of sigkill_mid_recording_recovers_all_flushed_data"]
fn child_recorder() {
    let Ok(dir) = std::env::var("BAGS_KILL_CHILD_DIR") else {
        return;
    };
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("create");
    let t = w
        .add_message_topic::<PlcStatus>(PLC_TOPIC, &Qos::default())
        .expect("topic");
    let mut last = 0;
    let mut i = 0u32;
    loop {
        w.write_message(t, u64::from(i) * 100_000_000, &plc(i))
            .expect("write");
        i = i.wrapping_add(1);
        if w.flushed_messages() != last {
            last = w.flushed_messages();
            println!("flushed {last}");
        }
        if i.is_multiple_of(64) {
            // About 30,000 messages/s: a busy recorder, not a tight loop.
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

#[test]
fn sigkill_mid_recording_recovers_all_flushed_data() {
    let root = scratch("sigkill");
    let dir = root.join("killed");
    let mut child = Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "--exact",
            "child_recorder",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("BAGS_KILL_CHILD_DIR", &dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn recorder");
    let stdout = child.stdout.take().expect("stdout");
    let mut lines = BufReader::new(stdout).lines();
    let mut flushed = 0u64;
    let mut flushes = 0;
    let deadline = Instant::now() + Duration::from_secs(60);
    while flushes < 3 && Instant::now() < deadline {
        match lines.next() {
            Some(Ok(l)) => {
                if let Some(n) = l
                    .strip_prefix("flushed ")
                    .and_then(|n| n.trim().parse().ok())
                {
                    flushed = n;
                    flushes += 1;
                }
            }
            _ => break,
        }
    }
    // Kill while it writes: half a flush interval after the third flush.
    std::thread::sleep(Duration::from_millis(500));
    let pid = child.id().to_string();
    let killed = Command::new("kill")
        .args(["-9", &pid])
        .status()
        .expect("kill -9");
    assert!(killed.success(), "kill -9 {pid} failed");
    let status = child.wait().expect("wait");
    assert!(!status.success(), "the recorder must have died by SIGKILL");
    assert!(flushes >= 3, "the recorder reported only {flushes} flushes");

    let mcap_file = std::fs::read_dir(&dir)
        .expect("bag dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .expect("mcap file");
    assert!(
        !dir.join("metadata.yaml").exists(),
        "a killed recording has no metadata.yaml"
    );
    match Bag::open(&mcap_file) {
        Err(e @ BagError::Truncated { .. }) => {
            assert!(e.to_string().contains("twin bag recover"), "{e}")
        }
        Err(e) => panic!("expected a truncation error, got {e}"),
        Ok(_) => panic!("a killed recording opened as finished"),
    }
    let rec = root.join("recovered");
    let report = recover(&dir, &rec, RecoverOptions::default()).expect("recover");
    let n = report.output.metadata.message_count;
    assert!(
        n >= flushed,
        "recovered {n} < {flushed} messages that were flushed before the kill\n{report}"
    );
    // All complete data, in order, nothing invented: sequence numbers 0..n.
    let got = Bag::open(&rec)
        .expect("open recovered")
        .read_topic::<PlcStatus>(PLC_TOPIC)
        .expect("decode");
    assert_eq!(got.len() as u64, n);
    for (i, (t, m)) in got.iter().enumerate() {
        assert_eq!(m.sequence_number, i as u32);
        assert_eq!(*t, i as u64 * 100_000_000);
        assert_eq!(m.draught_force_n, plc(i as u32).draught_force_n);
    }
    check_with_python(
        &rec,
        json!({
            "topics": {PLC_TOPIC: n},
            "rosbag2_metadata_record": true,
            "values": [
                {"topic": PLC_TOPIC, "index": 0, "field": "sequence_number", "value": 0},
                {"topic": PLC_TOPIC, "index": n - 1, "field": "sequence_number", "value": n - 1}
            ]
        }),
    );
}

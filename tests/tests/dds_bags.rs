//! Bags on DDS: `twin replay BAG` (publishing a bag like `ros2 bag play`) against the Cyclone
//! DDS peer `tests/python/ros/replay_peer.py`, and `twin record OUT_DIR` (recording like
//! `ros2 bag record`) of a live `twin run`, read back with the twin's reader and the Python
//! readers (`tests/python/bags/check_bag.py`). Every process with a DDS participant runs in a
//! network namespace the test creates and deletes (scripts/netns.sh; needs root and `ip`).
//!
//! Needs the twin binary (`cargo build --release -p twin_node`, or `TWIN_BIN=path`), python3
//! with `pip install cyclonedds rosbags mcap mcap-ros2-support`.

use bags::{Bag, BagWriter, Qos, WriterOptions};
use msgs::builtin_interfaces::Time;
use msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
use msgs::geometry_msgs::{Vector3, Wrench, WrenchStamped};
use msgs::harvester_msgs::PlcStatus;
use msgs::rosgraph_msgs::Clock;
use msgs::std_msgs::Header;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use integration_tests::{twin_bin, workspace, Guard, Netns, Scratch};

const STATUS: &str = "/harvester/plc/status";
const WRENCH: &str = "/harvester/tool/wrench";
const CYCLONE_LO: &str = r#"<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo"/></Interfaces></General></Domain></CycloneDDS>"#;

/// `program` inside the namespace, with the ROS environment of a localhost-only peer.
fn dds_command(ns: &Netns, program: &Path) -> Command {
    let mut c = ns.command(program);
    c.env("ROS_DOMAIN_ID", "0")
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .env("CYCLONEDDS_URI", CYCLONE_LO);
    c
}

/// `twin ARGS` inside the namespace.
fn twin_in(ns: &Netns, args: &[&str]) -> Command {
    let mut c = dds_command(ns, &twin_bin());
    c.current_dir(workspace())
        .args(["--log", "info,rustdds=error,ros2_client=error"])
        .args(args);
    c
}

fn scratch(name: &str) -> Scratch {
    Scratch::new("dds-bags", name)
}

fn text(o: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The JSON after `prefix` on a line of `stdout`.
fn json_line(stdout: &str, prefix: &str) -> Value {
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix(prefix))
        .unwrap_or_else(|| panic!("no '{prefix}' line in:\n{stdout}"));
    serde_json::from_str(line).expect("summary json")
}

fn status_msg(i: u32, t_ns: u64) -> PlcStatus {
    PlcStatus {
        header: Header::new(Time::from_nanos(t_ns as i64), "hitch_link"),
        sequence_number: i,
        draught_force_n: 4000.0 + 12.5 * f64::from(i),
        vibration_frequency_hz: 9.7,
        vibration_amplitude_m: 0.011,
        forward_speed_kmh: 2.0,
        working_depth_m: 0.2,
        vibration_frequency_setpoint_hz: 9.75,
        forward_speed_setpoint_kmh: 2.0,
        vibration_state: PlcStatus::VIBRATION_ON,
    }
}

/// Bag times: 2 s of a twin-like recording, stamped with simulated time.
const CYCLES: u32 = 20;
const CYCLE_NS: u64 = 100_000_000;

/// A twin-like bag: PLC status and wrench every 0.1 s, its own /clock every 10 ms, two
/// diagnostics arrays; ends at 2.0 s.
fn twin_like_bag(dir: &Path) {
    let mut w = BagWriter::create(dir, WriterOptions::default()).expect("create");
    let st = w
        .add_message_topic::<PlcStatus>(STATUS, &Qos::sensor_data())
        .unwrap();
    let wr = w
        .add_message_topic::<WrenchStamped>(WRENCH, &Qos::sensor_data())
        .unwrap();
    let ck = w
        .add_message_topic::<Clock>(
            "/clock",
            &Qos {
                depth: 1,
                ..Qos::sensor_data()
            },
        )
        .unwrap();
    let dg = w
        .add_message_topic::<DiagnosticArray>("/diagnostics", &Qos::reliable(10))
        .unwrap();
    for k in 1..=200u64 {
        let ns = k * 10_000_000;
        w.write_message(
            ck,
            ns,
            &Clock {
                clock: Time::from_nanos(ns as i64),
            },
        )
        .unwrap();
        if k % 10 == 0 {
            let i = (k / 10) as u32;
            w.write_message(st, ns, &status_msg(i, ns)).unwrap();
            w.write_message(
                wr,
                ns,
                &WrenchStamped {
                    header: Header::new(Time::from_nanos(ns as i64), "shovel_pin"),
                    wrench: Wrench {
                        force: Vector3::new(-(4000.0 + 12.5 * f64::from(i)), 0.0, -800.0),
                        torque: Vector3::new(0.0, 100.0, 0.0),
                    },
                },
            )
            .unwrap();
        }
        if k % 100 == 0 {
            w.write_message(
                dg,
                ns,
                &DiagnosticArray {
                    header: Header::new(Time::from_nanos(ns as i64), ""),
                    status: vec![DiagnosticStatus::default()],
                },
            )
            .unwrap();
        }
    }
    w.finish().expect("finish");
}

/// Runs the replay peer and `twin replay BAG ARGS` in `ns`; returns the peer's report and
/// the replay's stdout.
fn replay_with_peer(
    ns: &Netns,
    dir: &Path,
    tag: &str,
    bag: &Path,
    args: &[&str],
) -> (Value, String) {
    let ready = dir.join(format!("{tag}.ready"));
    let out = dir.join(format!("{tag}.json"));
    let mut peer = Guard(
        dds_command(ns, Path::new("python3"))
            .arg(workspace().join("tests/python/ros/replay_peer.py"))
            .args(["--idle", "1.5", "--timeout", "40"])
            .arg("--ready")
            .arg(&ready)
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::inherit())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starting the Cyclone DDS peer (python3 with `pip install cyclonedds`)"),
    );
    let t0 = Instant::now();
    while !ready.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the replay peer did not start"
        );
        if let Ok(Some(s)) = peer.0.try_wait() {
            panic!("the replay peer exited at start: {s}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut replay = twin_in(ns, &["replay"]);
    replay.arg(bag).args(args);
    let o = replay.output().expect("running twin replay");
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "twin replay failed:\n{}", text(&o));
    let st = peer.wait_for(Duration::from_secs(30));
    assert!(st.is_some_and(|s| s.success()), "peer: {st:?}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    (report, stdout)
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or(f64::NAN)
}

#[test]
fn dds_replay_publishes_the_bag_on_its_schedule_with_clock_and_topic_filter() {
    let dir = scratch("replay");
    let bag = dir.join("twin_like");
    twin_like_bag(&bag);
    let ns = Netns::new("replay");

    // --rate 2 --clock: every recorded message but the bag's own /clock.
    let (peer, stdout) = replay_with_peer(
        &ns,
        &dir,
        "all",
        &bag,
        &["--rate", "2", "--clock", "--delay", "1"],
    );
    let summary = json_line(&stdout, "replay summary: ");
    assert_eq!(summary["topics"][STATUS]["published"], CYCLES, "{summary}");
    assert!(summary["not_replayed"]["/clock"].is_string(), "{summary}");
    let plc = peer["plc"].as_array().unwrap();
    assert_eq!(plc.len(), CYCLES as usize, "PLC status received: {peer}");
    assert_eq!(peer["wrench"].as_array().unwrap().len(), CYCLES as usize);
    assert_eq!(
        peer["diagnostics"].as_array().unwrap().len(),
        2,
        "diagnostics: {}",
        peer["diagnostics"]
    );
    // Payloads pass unchanged.
    for (k, s) in plc.iter().enumerate() {
        let i = k as u32 + 1;
        let want = status_msg(i, u64::from(i) * CYCLE_NS);
        assert_eq!(s["seq"], i);
        assert_eq!(f(s, "draught_n"), want.draught_force_n);
        assert_eq!(f(s, "frequency_setpoint_hz"), 9.75);
        assert_eq!(f(s, "amplitude_m"), 0.011);
        assert_eq!(s["frame"], "hitch_link");
        assert!((f(s, "stamp") - i as f64 * 0.1).abs() < 1e-9);
        assert_eq!(s["state"], u64::from(PlcStatus::VIBRATION_ON));
    }
    // Wall spacing: 0.1 s of bag at rate 2 = 50 ms.
    let walls: Vec<f64> = plc.iter().map(|s| f(s, "wall")).collect();
    let span = walls.last().unwrap() - walls[0];
    let want = f64::from(CYCLES - 1) * 0.05;
    assert!(
        (span - want).abs() < 0.15,
        "PLC status spread over {span:.3} s of wall time, expected {want:.3} s"
    );
    let mut gaps: Vec<f64> = walls.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    assert!(
        (0.035..0.065).contains(&median),
        "median inter-arrival {median:.4} s (expected 0.05 s): {gaps:?}"
    );
    // /clock: one source (the replay's), monotonic, in bag time, at about 2x wall time.
    let clock = peer["clock"].as_array().unwrap();
    let ct: Vec<f64> = clock.iter().map(|c| f(c, "t")).collect();
    let cw: Vec<f64> = clock.iter().map(|c| f(c, "wall")).collect();
    assert!(ct.len() >= 50, "{} /clock samples", ct.len());
    assert!(
        ct.len() < 150,
        "{} /clock samples in ~1 s: the recorded /clock was published too",
        ct.len()
    );
    assert!(
        ct.windows(2).all(|w| w[1] >= w[0]),
        "/clock went back: {ct:?}"
    );
    assert!(
        ct[0] >= 0.01 - 1e-9 && ct[0] < 0.1,
        "first /clock {}",
        ct[0]
    );
    assert!(
        (ct.last().unwrap() - 2.0).abs() < 1e-9,
        "last /clock {:?}",
        ct.last()
    );
    let slope = (ct[ct.len() - 2] - ct[0]) / (cw[cw.len() - 2] - cw[0]);
    assert!(
        (slope - 2.0).abs() < 0.3,
        "/clock runs at {slope:.2}x wall time"
    );
    // Each status arrives when /clock has reached (about) its log time.
    for s in plc {
        let w = f(s, "wall");
        let before: Vec<f64> = clock
            .iter()
            .filter(|c| f(c, "wall") <= w)
            .map(|c| f(c, "t"))
            .collect();
        if let Some(c) = before.last() {
            assert!(
                (c - f(s, "stamp")).abs() < 0.12,
                "status {} at /clock {c}",
                f(s, "stamp")
            );
        }
    }

    // --topics: only PLC status arrives.
    let (peer, stdout) = replay_with_peer(
        &ns,
        &dir,
        "status_only",
        &bag,
        &["--rate", "4", "--topics", STATUS, "--delay", "1"],
    );
    assert_eq!(
        peer["plc"].as_array().unwrap().len(),
        CYCLES as usize,
        "{peer}"
    );
    for k in ["wrench", "clock", "diagnostics"] {
        assert_eq!(peer[k].as_array().unwrap().len(), 0, "{k}: {peer}");
    }
    let summary = json_line(&stdout, "replay summary: ");
    assert_eq!(summary["topics"].as_object().unwrap().len(), 1, "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn python_readers() {
    let o = Command::new("python3")
        .args(["-c", "import rosbags, mcap, mcap_ros2"])
        .output()
        .expect("python3");
    assert!(
        o.status.success(),
        "the Python bag readers are missing; run: pip install rosbags mcap mcap-ros2-support"
    );
}

/// Waits until a line of `child`'s stderr contains `marker`; keeps draining it afterwards.
fn wait_for_line(child: &mut Child, marker: &str, limit: Duration) -> Vec<String> {
    let stderr = child.stderr.take().expect("piped stderr");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    let t0 = Instant::now();
    let mut seen = Vec::new();
    while t0.elapsed() < limit {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(l) => {
                let hit = l.contains(marker);
                seen.push(l);
                if hit {
                    // Later lines are dropped; the thread keeps the pipe from filling.
                    std::thread::spawn(move || for _ in rx {});
                    return seen;
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(_) => break,
        }
    }
    panic!(
        "no '{marker}' within {limit:?}; stderr so far:\n{}",
        seen.join("\n")
    );
}

#[test]
fn dds_record_of_a_live_twin_gives_a_bag_every_reader_reads() {
    python_readers();
    let dir = scratch("record");
    let out = dir.join("recorded");
    let ns = Netns::new("record");
    let mut twin = Guard(
        twin_in(&ns, &["run", "--time-scale", "max", "--quiet"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting twin run"),
    );
    wait_for_line(
        &mut twin.0,
        "ROS 2 node /harvester/twin up",
        Duration::from_secs(60),
    );
    let mut rec = Guard(
        twin_in(&ns, &["record"])
            .arg(&out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting twin record"),
    );
    let stdout = rec.0.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut BufReader::new(stdout), &mut s);
        s
    });
    wait_for_line(
        &mut rec.0,
        "recording /harvester/plc/status",
        Duration::from_secs(15),
    );
    std::thread::sleep(Duration::from_millis(3500));
    rec.signal("-INT");
    let st = rec.wait_for(Duration::from_secs(15));
    twin.signal("-TERM");
    let twin_st = twin.wait_for(Duration::from_secs(20));
    let stdout = reader.join().unwrap();
    assert!(
        st.is_some_and(|s| s.success()),
        "twin record after SIGINT: {st:?}\n{stdout}"
    );
    assert!(
        twin_st.is_some_and(|s| s.success()),
        "twin run: {twin_st:?}"
    );
    let summary = json_line(&stdout, "record summary: ");
    // Finished: the reader accepts it only with summary and footer.
    assert!(out.join("metadata.yaml").exists());
    let bag = Bag::open(&out).expect("SIGINT leaves a finished bag");
    let counts: BTreeMap<String, u64> = bag
        .info()
        .topics
        .iter()
        .map(|t| (t.name.clone(), t.message_count))
        .collect();
    for t in [STATUS, WRENCH, "/clock", "/diagnostics"] {
        assert!(counts.get(t).copied().unwrap_or(0) > 0, "{t}: {counts:?}");
        assert_eq!(
            summary["topics"][t]["messages"].as_u64(),
            counts.get(t).copied(),
            "{summary}"
        );
    }
    let qos = |name: &str| {
        bag.info()
            .topics
            .iter()
            .find(|t| t.name == name)
            .and_then(|t| t.qos.clone())
            .unwrap()
    };
    assert_eq!(
        qos(STATUS)[0].reliability,
        bags::qos::Reliability::BestEffort
    );
    assert_eq!(
        qos("/diagnostics")[0].reliability,
        bags::qos::Reliability::Reliable
    );
    assert_eq!(
        summary["topics"]["/diagnostics"]["subscription"],
        "reliable"
    );
    assert_eq!(summary["topics"][STATUS]["subscription"], "best_effort");
    // The raw CDR decodes: the twin's PLC status with its setpoints, in sequence.
    let status = bag
        .read_topic::<PlcStatus>(STATUS)
        .expect("PlcStatus decodes");
    assert!(status.len() >= 3, "{} status messages", status.len());
    for w in status.windows(2) {
        assert!(w[1].1.sequence_number > w[0].1.sequence_number);
        assert!(w[1].0 >= w[0].0, "log times in order");
    }
    for (_, s) in &status {
        assert_eq!(s.header.frame_id, "hitch_link");
        assert_eq!(s.vibration_frequency_setpoint_hz, 9.75);
        assert_eq!(s.forward_speed_setpoint_kmh, 2.0);
        assert!(s.draught_force_n.is_finite() && s.draught_force_n >= 0.0);
        assert!((0.0..0.5).contains(&s.working_depth_m));
    }
    // Log time = receive (wall) time, publish time = the twin's source timestamp.
    for m in bag.messages().take(50) {
        let m = m.unwrap();
        assert!(
            m.log_time_ns > 1_600_000_000_000_000_000,
            "wall-clock log time"
        );
        assert!(m.publish_time_ns <= m.log_time_ns + 5_000_000);
        assert!(m.log_time_ns - m.publish_time_ns.min(m.log_time_ns) < 1_000_000_000);
    }
    let clock = bag.read_topic::<Clock>("/clock").unwrap();
    assert!(clock.windows(2).all(|w| w[1].1.clock >= w[0].1.clock));
    // The Python readers agree.
    let nonzero: BTreeMap<&String, &u64> = counts.iter().filter(|(_, n)| **n > 0).collect();
    let expect = json!({"topics": nonzero, "rosbag2_metadata_record": true,
        "values": [{"topic": STATUS, "index": 0, "field": "header.frame_id", "value": "hitch_link"},
                   {"topic": STATUS, "index": 0, "field": "forward_speed_setpoint_kmh", "value": 2.0}]});
    let expect_path = dir.join("expect.json");
    std::fs::write(&expect_path, expect.to_string()).unwrap();
    let o = Command::new("python3")
        .arg(workspace().join("tests/python/bags/check_bag.py"))
        .arg(&out)
        .arg("--msg-dir")
        .arg(workspace().join("msgs/msg"))
        .arg("--expect")
        .arg(&expect_path)
        .output()
        .expect("check_bag.py");
    assert!(o.status.success(), "check_bag.py:\n{}", text(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `twin ARGS` in `ns`, expecting a clear failure; returns stderr.
fn fails(ns: &Netns, args: &[&str]) -> String {
    let o = twin_in(ns, args).output().expect("running twin");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        !o.status.success(),
        "twin {args:?} succeeded:\n{}",
        text(&o)
    );
    assert!(!err.contains("panicked"), "twin {args:?} panicked:\n{err}");
    err
}

#[test]
fn bad_replay_and_record_input_fails_clearly() {
    let dir = scratch("bad");
    let bag = dir.join("good");
    twin_like_bag(&bag);
    let b = bag.to_str().unwrap();
    let ns = Netns::new("bad");
    for rate in ["0", "NaN", "-2", "inf"] {
        let err = fails(&ns, &["replay", b, &format!("--rate={rate}")]);
        assert!(err.contains("--rate") && err.contains("above 0"), "{err}");
    }
    for flag in ["--delay", "--linger"] {
        let err = fails(&ns, &["replay", b, &format!("{flag}=-1")]);
        assert!(err.contains(flag) && err.contains("≥ 0"), "{err}");
    }
    let err = fails(&ns, &["replay", b, "--topics", "/harvester/plc/stat"]);
    assert!(err.contains("/harvester/plc/stat is not in"), "{err}");
    assert!(
        err.contains(STATUS) && err.contains(WRENCH),
        "lists the bag's topics: {err}"
    );
    // A cut-off copy: the reader's error, with the recovery command.
    let cut = dir.join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let mcap = std::fs::read_dir(&bag)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .unwrap();
    let data = std::fs::read(&mcap).unwrap();
    std::fs::write(cut.join("cut_0.mcap"), &data[..data.len() * 2 / 3]).unwrap();
    let err = fails(&ns, &["replay", cut.to_str().unwrap()]);
    assert!(err.contains("truncated"), "{err}");
    assert!(err.contains("twin bag recover"), "{err}");
    // Recording: a bad duration, an existing bag.
    let err = fails(
        &ns,
        &["record", dir.join("r").to_str().unwrap(), "--duration", "0"],
    );
    assert!(err.contains("--duration"), "{err}");
    let err = fails(&ns, &["record", b, "--duration", "1"]);
    assert!(err.contains("not empty"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

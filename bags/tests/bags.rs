//! Writer → reader round trips, truncation and corruption recovery, bad input.

use std::path::Path;

use integration_tests::Scratch;

use bags::{
    recover, Bag, BagError, BagWriter, ChunkCompression, Qos, RecoverOptions, WriterOptions,
};
use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::{Vector3, Wrench, WrenchStamped};
use msgs::harvester_msgs::{FieldObservation, PlcStatus};
use msgs::std_msgs::Header;
use msgs::RosMessage;

/// A fresh, empty scratch directory for one test.
fn scratch(name: &str) -> Scratch {
    Scratch::new("bags-test", name)
}

fn plc(i: u32) -> PlcStatus {
    PlcStatus {
        header: Header::new(Time::from_nanos(i64::from(i) * 10_000_000), "hitch_link"),
        sequence_number: i,
        draught_force_n: 15_000.0 + f64::from(i),
        vibration_frequency_hz: 9.75,
        vibration_amplitude_m: 0.012,
        forward_speed_kmh: 2.0,
        working_depth_m: 0.2,
        vibration_frequency_setpoint_hz: 9.75,
        forward_speed_setpoint_kmh: 2.0,
        vibration_state: PlcStatus::VIBRATION_ON,
    }
}

/// Writes `n` PlcStatus messages at 10 ms spacing.
fn write_plc_bag(dir: &Path, n: u32, options: WriterOptions) -> bags::WrittenBag {
    let mut w = BagWriter::create(dir, options).expect("create");
    let t = w
        .add_message_topic::<PlcStatus>("/harvester/plc/status", &Qos::default())
        .expect("topic");
    for i in 0..n {
        w.write_message(t, u64::from(i) * 10_000_000, &plc(i))
            .expect("write");
    }
    w.finish().expect("finish")
}

#[test]
fn write_read_round_trip_keeps_counts_values_and_metadata() {
    let dir_root = scratch("roundtrip");
    let dir = dir_root.join("run1");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("create");
    let status = w
        .add_message_topic::<PlcStatus>("/harvester/plc/status", &Qos::default())
        .expect("status topic");
    let wrench = w
        .add_message_topic::<WrenchStamped>("/harvester/tool/wrench", &Qos::sensor_data())
        .expect("wrench topic");
    let field = w
        .add_message_topic::<FieldObservation>("/harvester/field/observation", &Qos::latched())
        .expect("field topic");
    // Adding the same topic again is idempotent; another type is refused.
    assert_eq!(
        w.add_message_topic::<PlcStatus>("/harvester/plc/status", &Qos::default())
            .expect("again"),
        status
    );
    assert!(matches!(
        w.add_message_topic::<WrenchStamped>("/harvester/plc/status", &Qos::default()),
        Err(BagError::TopicConflict { .. })
    ));
    for i in 0..1000u32 {
        w.write_message(status, 1_000_000_000 + u64::from(i) * 10_000_000, &plc(i))
            .expect("status");
        if i % 10 == 0 {
            let m = WrenchStamped {
                header: Header::new(Time::from_nanos(i64::from(i)), "tool"),
                wrench: Wrench {
                    force: Vector3::new(-f64::from(i), 0.5, 2.0),
                    torque: Vector3::new(0.0, 0.0, 1.0),
                },
            };
            w.write_message(wrench, 1_000_000_000 + u64::from(i) * 10_000_000, &m)
                .expect("wrench");
        }
    }
    let obs = FieldObservation {
        header: Header::default(),
        source: "test \"quoted\" source".into(),
        label: "plot 1".into(),
        frequency_hz: 5.0,
        speed_kmh: 1.0,
        soil: "clay".into(),
        depth_m: 0.2,
        draught_n: 16542.17,
        drawbar_power_kw: f64::NAN,
    };
    w.write_message(field, 1_000_000_000, &obs).expect("field");
    w.write(status, 0, &[1, 2]).expect("raw payload");
    let written = w.finish().expect("finish");
    assert_eq!(written.metadata.message_count, 1000 + 100 + 1 + 1);

    let bag = Bag::open(&dir).expect("open");
    let info = bag.info();
    assert_eq!(info.message_count, 1102);
    assert_eq!(info.start_ns, 0, "the raw write at t = 0");
    assert_eq!(info.end_ns, 1_000_000_000 + 999 * 10_000_000);
    assert_eq!(info.duration_ns, info.end_ns);
    assert_eq!(info.files.len(), 1);
    assert_eq!(info.files[0].profile, "ros2");
    assert_eq!(info.files[0].compression, vec!["zstd".to_string()]);
    assert!(info.warnings.is_empty(), "{:?}", info.warnings);
    let topic = |n: &str| info.topics.iter().find(|t| t.name == n).expect("topic");
    assert_eq!(topic("/harvester/plc/status").message_count, 1001);
    assert_eq!(
        topic("/harvester/plc/status").type_name,
        "harvester_msgs/msg/PlcStatus"
    );
    assert_eq!(topic("/harvester/plc/status").schema_encoding, "ros2msg");
    assert_eq!(topic("/harvester/plc/status").message_encoding, "cdr");
    assert_eq!(topic("/harvester/tool/wrench").message_count, 100);
    assert_eq!(
        topic("/harvester/tool/wrench").qos.as_deref(),
        Some(&[Qos::sensor_data()][..])
    );
    assert_eq!(
        topic("/harvester/field/observation").qos.as_deref(),
        Some(&[Qos::latched()][..])
    );
    let text = info.to_string();
    assert!(text.contains("Messages:         1102"), "{text}");
    assert!(
        text.contains("best_effort, volatile, keep_last 5"),
        "{text}"
    );

    // Values survive; the raw 2-byte payload is not a PlcStatus and must fail to decode.
    let mut decoded = 0;
    let mut bad = 0;
    for m in bag.messages() {
        let m = m.expect("message");
        if m.topic() != "/harvester/plc/status" {
            continue;
        }
        match m.decode::<PlcStatus>() {
            Ok(s) => {
                // The writer's buffered encoder gives the bytes of msgs::to_cdr.
                assert_eq!(m.data, msgs::to_cdr(&s).expect("encode"));
                assert_eq!(s, plc(s.sequence_number));
                assert_eq!(
                    m.log_time_ns,
                    1_000_000_000 + u64::from(s.sequence_number) * 10_000_000
                );
                decoded += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains("/harvester/plc/status"), "{e}");
                bad += 1;
            }
        }
    }
    assert_eq!((decoded, bad), (1000, 1));
    let wrenches = bag
        .read_topic::<WrenchStamped>("/harvester/tool/wrench")
        .expect("wrenches");
    assert_eq!(wrenches.len(), 100);
    assert_eq!(wrenches[7].1.wrench.force.x, -70.0);
    let field_obs = bag.read_type::<FieldObservation>().expect("obs");
    assert_eq!(field_obs.len(), 1);
    assert_eq!(field_obs[0].2.source, obs.source);
    assert!(field_obs[0].2.drawbar_power_kw.is_nan());
    match bag.messages().find_map(|m| {
        let m = m.ok()?;
        (m.topic() == "/harvester/tool/wrench").then_some(m)
    }) {
        Some(m) => assert!(matches!(
            m.decode_known(),
            Ok(Some(bags::Decoded::WrenchStamped(_)))
        )),
        None => panic!("no wrench message"),
    }

    // metadata.yaml: v9, counts, QoS list; the MCAP holds the rosbag2 metadata record.
    let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).expect("metadata.yaml");
    assert!(yaml.contains("  message_count: 1102\n"), "{yaml}");
    assert!(yaml.contains("      message_count: 1001\n"), "{yaml}");
    assert!(yaml.contains("    - run1_0.mcap\n"), "{yaml}");
    assert!(yaml.contains("reliability: best_effort"), "{yaml}");
    let buf = std::fs::read(dir.join("run1_0.mcap")).expect("mcap");
    let summary = mcap::Summary::read(&buf).expect("summary").expect("some");
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| !c.message_index_offsets.is_empty()));
    let idx = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "rosbag2")
        .expect("rosbag2 metadata record");
    let rec = mcap::read::metadata(&buf, idx).expect("metadata record");
    assert!(rec.metadata["serialized_metadata"].contains("message_count: 1102"));
    let channel = summary
        .channels
        .values()
        .find(|c| c.topic == "/harvester/plc/status")
        .expect("channel");
    assert!(channel.metadata["offered_qos_profiles"].starts_with("- history: keep_last\n"));
    let schema = channel.schema.as_ref().expect("schema");
    let text = std::str::from_utf8(&schema.data).expect("utf8");
    assert!(
        text.contains("\nMSG: std_msgs/Header\n")
            && text.contains("\nMSG: builtin_interfaces/Time\n")
    );

    // A non-empty output directory is refused.
    assert!(matches!(
        BagWriter::create(&dir, WriterOptions::default()),
        Err(BagError::OutputExists { .. })
    ));
}

/// (log time, payload) of every message, in file order.
fn messages_of(path: &Path) -> Vec<(u64, Vec<u8>)> {
    Bag::open(path)
        .expect("open")
        .messages()
        .map(|m| {
            let m = m.expect("message");
            (m.log_time_ns, m.data)
        })
        .collect()
}

/// File offsets at which each message record ends, from the summary's chunk and message
/// indexes (independent of the crate's scanner); valid for uncompressed chunks only.
fn message_ends(buf: &[u8]) -> Vec<u64> {
    let summary = mcap::Summary::read(buf).expect("summary").expect("some");
    let mut ends = Vec::new();
    for ci in &summary.chunk_indexes {
        assert_eq!(ci.compression, "");
        // Chunk record: opcode + length, then start, end, size, crc, "" + u32, compressed size.
        let data_start = ci.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + 8;
        let idx = summary
            .read_message_indexes(buf, ci)
            .expect("message index");
        let mut chunk_ends: Vec<u64> = Vec::new();
        for entries in idx.values() {
            for e in entries {
                let at = (data_start + e.offset) as usize;
                let len = u64::from_le_bytes(buf[at + 1..at + 9].try_into().expect("8 bytes"));
                chunk_ends.push(data_start + e.offset + 9 + len);
            }
        }
        chunk_ends.sort_unstable();
        ends.extend(chunk_ends);
    }
    ends
}

#[test]
fn truncation_at_many_offsets_recovers_every_complete_message() {
    let root = scratch("truncate");
    for compression in [ChunkCompression::None, ChunkCompression::Zstd] {
        let src = root.join(format!("src-{compression:?}"));
        let options = WriterOptions {
            compression,
            chunk_size: 4096,
            ..WriterOptions::default()
        };
        let written = write_plc_bag(&src, 3000, options);
        let original = messages_of(&src);
        assert_eq!(original.len(), 3000);
        let buf = std::fs::read(&written.mcap_path).expect("read");
        let summary = mcap::Summary::read(&buf).expect("summary").expect("some");
        assert!(summary.chunk_indexes.len() > 10, "want many chunks");
        let exact = (compression == ChunkCompression::None).then(|| message_ends(&buf));
        let mut cuts: Vec<usize> = (0..150).map(|k| k * buf.len() / 150).collect();
        for c in &summary.chunk_indexes {
            let end = (c.chunk_start_offset + c.chunk_length) as usize;
            cuts.extend([end - 1, end, end + 1, c.chunk_start_offset as usize + 60]);
        }
        cuts.extend([1, 7, 8, 9, buf.len() - 1]);
        cuts.sort_unstable();
        cuts.dedup();
        for cut in cuts {
            let case = root.join(format!("cut-{compression:?}-{cut}"));
            std::fs::create_dir_all(&case).expect("case dir");
            let file = case.join("cut.mcap");
            std::fs::write(&file, &buf[..cut]).expect("write cut");
            let out = case.join("recovered");
            if cut == 0 {
                let e = recover(&file, &out, RecoverOptions::default()).expect_err("empty file");
                assert!(matches!(e, BagError::NotMcap { .. }), "{e}");
                assert!(!out.exists(), "nothing may be created for a non-MCAP input");
                continue;
            }
            match Bag::open(&file) {
                Err(e @ BagError::Truncated { .. }) => {
                    let s = e.to_string();
                    assert!(
                        s.contains("twin bag recover") && s.contains("complete messages"),
                        "{s}"
                    );
                }
                Err(e) => panic!("cut {cut}: expected a truncation error, got {e}"),
                Ok(_) => panic!("cut {cut}: a truncated file opened as finished"),
            }
            let report = recover(&file, &out, RecoverOptions::default())
                .unwrap_or_else(|e| panic!("cut {cut}: recover failed: {e}"));
            let got = messages_of(&out);
            assert_eq!(got.len() as u64, report.output.metadata.message_count);
            assert_eq!(got[..], original[..got.len()], "cut {cut}: not a prefix");
            if let Some(ends) = &exact {
                let want = ends.iter().filter(|e| **e as usize <= cut).count();
                assert_eq!(
                    got.len(),
                    want,
                    "cut {cut}: uncompressed recovery must be exact"
                );
            } else {
                // Every message of a chunk that ends before the cut is there.
                let mut in_complete = 0;
                for c in &summary.chunk_indexes {
                    if ((c.chunk_start_offset + c.chunk_length) as usize) <= cut {
                        let idx = summary.read_message_indexes(&buf, c).expect("index");
                        in_complete += idx.values().map(Vec::len).sum::<usize>();
                    }
                }
                assert!(
                    got.len() >= in_complete,
                    "cut {cut}: {} < {in_complete}",
                    got.len()
                );
            }
            // The recovered bag is finished and has fresh metadata.
            let yaml = std::fs::read_to_string(out.join("metadata.yaml")).expect("yaml");
            assert!(yaml.contains(&format!("  message_count: {}\n", got.len())));
            std::fs::remove_dir_all(&case).expect("clean");
        }
    }
}

#[test]
fn corrupt_chunk_in_the_middle_is_skipped_and_reported() {
    let root = scratch("corrupt");
    let src = root.join("src");
    let options = WriterOptions {
        chunk_size: 4096,
        ..WriterOptions::default()
    };
    let written = write_plc_bag(&src, 2000, options);
    let mut buf = std::fs::read(&written.mcap_path).expect("read");
    let summary = mcap::Summary::read(&buf).expect("summary").expect("some");
    let victim = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    let in_victim: usize = summary
        .read_message_indexes(&buf, victim)
        .expect("index")
        .values()
        .map(Vec::len)
        .sum();
    // Scribble over the middle of the compressed data.
    let mid = (victim.chunk_start_offset + victim.chunk_length / 2) as usize;
    for b in &mut buf[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let file = root.join("corrupt.mcap");
    std::fs::write(&file, &buf).expect("write");
    let bag = Bag::open(&file).expect("summary intact: opens");
    let err = bag
        .messages()
        .find_map(|m| m.err())
        .expect("reading must fail at the damaged chunk");
    let s = err.to_string();
    assert!(matches!(err, BagError::Corrupt { .. }), "{s}");
    assert!(
        s.contains("twin bag recover") && s.contains("complete messages"),
        "{s}"
    );
    let report = recover(&file, root.join("out"), RecoverOptions::default()).expect("recover");
    let n = report.output.metadata.message_count as usize;
    assert_eq!(
        n,
        2000 - in_victim,
        "every message outside the damaged chunk"
    );
    assert_eq!(report.salvage.dropped_messages as usize, in_victim);
    assert!(report.to_string().contains("CRC mismatch"), "{report}");
    let got = messages_of(&root.join("out"));
    assert_eq!(got.len(), n);
    // What is kept is exactly the original minus the damaged chunk's messages.
    let original = messages_of(&src);
    let victim_times: Vec<u64> = summary
        .read_message_indexes(&std::fs::read(&written.mcap_path).expect("r"), victim)
        .expect("index")
        .values()
        .flatten()
        .map(|e| e.log_time)
        .collect();
    let expected: Vec<_> = original
        .into_iter()
        .filter(|(t, _)| !victim_times.contains(t))
        .collect();
    assert_eq!(got, expected);
    // Keeping unverified chunks keeps all 2000 (some possibly damaged).
    let opts = RecoverOptions {
        keep_unverified: true,
        ..RecoverOptions::default()
    };
    let all = recover(&file, root.join("out2"), opts).expect("recover all");
    assert_eq!(all.output.metadata.message_count, 2000);
}

#[test]
fn non_mcap_inputs_give_clear_errors() {
    let root = scratch("notmcap");
    let text = root.join("notes.mcap");
    std::fs::write(&text, "frequency_hz,speed_kmh\n5,1\n").expect("write");
    for e in [
        Bag::open(&text).err().expect("text file"),
        recover(&text, root.join("out"), RecoverOptions::default()).expect_err("recover"),
    ] {
        let s = e.to_string();
        assert!(matches!(e, BagError::NotMcap { .. }), "{s}");
        assert!(
            s.contains("not an MCAP file") && s.contains("frequenc"),
            "{s}"
        );
    }
    assert!(!root.join("out").exists());
    let empty_dir = root.join("emptybag");
    std::fs::create_dir_all(&empty_dir).expect("dir");
    let e = Bag::open(&empty_dir).err().expect("no mcap");
    assert!(e.to_string().contains("holds no .mcap file"), "{e}");
    let missing = Bag::open(root.join("missing")).err().expect("missing");
    assert!(matches!(missing, BagError::Io { .. }), "{missing}");
    // Random bytes after a valid magic: truncated/corrupt, never a panic.
    let mut junk = mcap::MAGIC.to_vec();
    junk.extend((0..5000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8));
    let f = root.join("junk.mcap");
    std::fs::write(&f, &junk).expect("junk");
    let e = Bag::open(&f).err().expect("junk");
    assert!(
        matches!(e, BagError::Truncated { .. } | BagError::Corrupt { .. }),
        "{e}"
    );
    let r = recover(&f, root.join("junk-out"), RecoverOptions::default()).expect("recover junk");
    assert_eq!(r.output.metadata.message_count, 0);
}

#[test]
fn stale_or_missing_metadata_yaml_is_reported() {
    let root = scratch("stale");
    let dir = root.join("bag");
    write_plc_bag(&dir, 10, WriterOptions::default());
    let yaml = dir.join("metadata.yaml");
    let text = std::fs::read_to_string(&yaml).expect("yaml");
    std::fs::write(
        &yaml,
        text.replace("  message_count: 10\n", "  message_count: 99\n"),
    )
    .expect("edit");
    let info = Bag::open(&dir).expect("open").info().clone();
    assert!(
        info.warnings.iter().any(|w| w.contains("stale")),
        "{:?}",
        info.warnings
    );
    std::fs::remove_file(&yaml).expect("rm");
    let info = Bag::open(&dir).expect("open").info().clone();
    assert!(
        info.warnings.iter().any(|w| w.contains("missing")),
        "{:?}",
        info.warnings
    );
}

#[test]
fn flush_interval_closes_chunks_on_time() {
    let root = scratch("flush");
    let dir = root.join("bag");
    let options = WriterOptions {
        flush_interval: Some(std::time::Duration::from_millis(0)),
        ..WriterOptions::default()
    };
    let mut w = BagWriter::create(&dir, options).expect("create");
    let t = w
        .add_message_topic::<PlcStatus>("/s", &Qos::default())
        .expect("topic");
    for i in 0..1024u32 {
        w.write_message(t, u64::from(i), &plc(i)).expect("write");
    }
    // Without finishing: the file on disk must already hold the flushed messages.
    let on_disk = std::fs::read(w.mcap_path()).expect("read");
    let copy = root.join("live.mcap");
    std::fs::write(&copy, &on_disk).expect("copy");
    let s = bags::salvage_scan(&copy).expect("scan");
    assert_eq!(
        s.messages, 1024,
        "every 256 writes the chunk is closed: {s}"
    );
    drop(w); // Drop finishes the bag.
    assert_eq!(Bag::open(&dir).expect("open").info().message_count, 1024);
}

#[test]
fn channels_carry_the_rep2011_type_hash() {
    use msgs::ros::type_hash::type_hash;
    let dir_root = scratch("typehash");
    let dir = dir_root.join("bag");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("create");
    w.add_message_topic::<PlcStatus>("/harvester/plc/status", &Qos::default())
        .expect("status");
    w.add_message_topic::<WrenchStamped>("/harvester/tool/wrench", &Qos::sensor_data())
        .expect("wrench");
    // A type outside the msgs crate: hashed from the schema it comes with.
    let foreign = "float64 x\nstd_msgs/Header header\n";
    w.add_topic("/other", "other_msgs/msg/Probe", foreign, &Qos::default())
        .expect("foreign");
    // A schema that does not give a hash is still recorded (never lose data), hash empty.
    w.add_topic("/bad", "other_msgs/msg/Bad", "Missing m\n", &Qos::default())
        .expect("a topic without a hash is still recorded");
    w.finish().expect("finish");

    let foreign_hash = msgs::ros::type_hash::type_hash_with("other_msgs/msg/Probe", |n| {
        if n == "other_msgs/Probe" {
            Some(foreign)
        } else {
            msgs::ros::definition(n)
        }
    })
    .expect("foreign hash");
    let expected = [
        (
            "/harvester/plc/status",
            type_hash(PlcStatus::TYPE_NAME).unwrap(),
        ),
        (
            "/harvester/tool/wrench",
            type_hash(WrenchStamped::TYPE_NAME).unwrap(),
        ),
        ("/other", foreign_hash),
        ("/bad", String::new()),
    ];
    // Generator value for PlcStatus (rosidl_generator_type_description 4.9.5, Kilted wheels).
    assert_eq!(
        expected[0].1,
        "RIHS01_50c056194e0f0ae1bd041e5f7a0224f3a6338aad1273af6b94687da3a2ce5dcd"
    );
    let buf = std::fs::read(dir.join("bag_0.mcap")).expect("mcap");
    let summary = mcap::Summary::read(&buf).expect("summary").expect("some");
    let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).expect("metadata.yaml");
    assert_eq!(summary.channels.len(), expected.len());
    for (topic, hash) in &expected {
        let channel = summary
            .channels
            .values()
            .find(|c| c.topic == *topic)
            .unwrap_or_else(|| panic!("channel {topic}"));
        assert_eq!(&channel.metadata["topic_type_hash"], hash, "{topic}");
        assert!(
            yaml.contains(&format!("type_description_hash: {}", hash))
                || yaml.contains(&format!("type_description_hash: \"{}\"", hash)),
            "{topic}: {yaml}"
        );
    }
}

//! The CAN codec against `dbc/harvester.dbc`: every signal compared with the parsed DBC, golden
//! vectors produced by the codec compared with the committed file, and the file cross-checked
//! with cantools (PyPI) in both directions.
//!
//! Regenerate the golden file after a deliberate change: `UPDATE_GOLDEN=1 cargo test -p msgs
//! --test can_dbc`.

use can_dbc::{ByteOrder, Dbc, MessageId, NumericValue, ValueType};
use msgs::can::*;
use serde_json::{json, Value};
use std::path::PathBuf;

fn manifest(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn num(v: &NumericValue) -> f64 {
    match *v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn codec_agrees_with_dbc() {
    let text = std::fs::read_to_string(manifest("dbc/harvester.dbc")).unwrap();
    let dbc = Dbc::try_from(text.as_str()).expect("harvester.dbc parses");
    assert_eq!(dbc.messages.len(), MESSAGES.len(), "same message count");
    for m in MESSAGES {
        let d = dbc
            .messages
            .iter()
            .find(|d| d.name == m.name)
            .unwrap_or_else(|| panic!("{} is not in the DBC", m.name));
        assert_eq!(d.id, MessageId::Extended(m.id), "{}: identifier", m.name);
        assert_eq!(j1939::pgn(m.id), m.pgn, "{}: PGN of the id", m.name);
        assert_eq!(d.size as usize, m.dlc, "{}: DLC", m.name);
        assert_eq!(d.transmitter.as_deref(), Some(m.transmitter), "{}", m.name);
        let cycle = dbc
            .attribute_values_message
            .iter()
            .find(|a| a.name == "GenMsgCycleTime" && a.message_id == d.id)
            .map(|a| format!("{:?}", a.value));
        assert!(
            cycle
                .as_deref()
                .is_some_and(|c| c.contains(&m.cycle_ms.to_string())),
            "{}: cycle time {cycle:?} vs {} ms",
            m.name,
            m.cycle_ms
        );
        assert_eq!(d.signals.len(), m.signals.len(), "{}: signal count", m.name);
        for (ds, s) in d.signals.iter().zip(m.signals) {
            let what = format!("{}.{}", m.name, s.name);
            assert_eq!(ds.name, s.name, "{what}: name / order");
            assert_eq!(ds.start_bit, u64::from(s.start_bit), "{what}: start bit");
            assert_eq!(ds.size, u64::from(s.len), "{what}: length");
            assert_eq!(ds.byte_order, ByteOrder::LittleEndian, "{what}: byte order");
            assert_eq!(ds.value_type, ValueType::Unsigned, "{what}: sign");
            assert!(close(ds.factor, s.factor), "{what}: factor");
            assert!(close(ds.offset, s.offset), "{what}: offset");
            assert!(close(num(&ds.min), s.min), "{what}: min");
            assert!(close(num(&ds.max), s.max), "{what}: max");
            assert_eq!(ds.unit, s.unit, "{what}: unit");
            assert!(s.start_bit + s.len <= 64, "{what}: inside 8 bytes");
        }
        // No two signals overlap.
        let mut used = 0u64;
        for s in m.signals {
            let mask = s.raw_max() << s.start_bit;
            assert_eq!(used & mask, 0, "{}.{} overlaps", m.name, s.name);
            used |= mask;
        }
        if let Some(c) = m.counter {
            assert!(m.signals[c].name.ends_with("Counter") && m.signals[c].len == 4);
        }
        if let Some(c) = m.checksum {
            let s = &m.signals[c];
            assert!(s.name.ends_with("Checksum") && s.len == 8 && s.start_bit == 56);
        }
    }
}

/// The golden cases: typed values, encoded by the codec.
fn golden_frames() -> Vec<(&'static MessageDef, [u8; 8])> {
    let st = |draught_n, frequency_hz, speed_kmh, depth_m, counter, vibration_state| {
        HarvesterStatus {
            draught_n,
            frequency_hz,
            speed_kmh,
            depth_m,
            counter,
            vibration_state,
        }
        .encode()
    };
    let sp = |amplitude_mm, frequency_hz, speed_kmh, fallback, source, counter| {
        HarvesterSetpoints {
            amplitude_mm,
            frequency_hz,
            speed_kmh,
            fallback,
            source,
            counter,
        }
        .encode()
    };
    let hitch = |in_work, draft_n| {
        RearHitchStatus {
            position_pct: None,
            limit_status: 7,
            in_work,
            lower_link_force_pct: None,
            draft_n,
        }
        .encode()
    };
    let wb = |v: Option<f64>, d: Option<f64>, direction| {
        WheelBasedSpeedDist {
            speed_mps: v,
            distance_m: d,
            max_time_of_power_min: None,
            direction,
            key_switch: 3,
            start_stop: 3,
            operator_reversed: 3,
        }
        .encode()
    };
    let gb = |v: Option<f64>, d: Option<f64>, direction| {
        GroundBasedSpeedDist {
            speed_mps: v,
            distance_m: d,
            direction,
        }
        .encode()
    };
    let vc = |f, c| {
        VibrationCommand {
            frequency_hz: f,
            counter: c,
        }
        .encode()
        .unwrap()
    };
    let sc = |v, c| {
        SpeedCommand {
            speed_kmh: v,
            counter: c,
        }
        .encode()
        .unwrap()
    };
    vec![
        (&REAR_HITCH_STATUS, hitch(1, Some(6420.0))),
        (&REAR_HITCH_STATUS, hitch(0, Some(-1500.0))),
        (&REAR_HITCH_STATUS, hitch(3, None)),
        (&WHEEL_BASED_SPEED_DIST, wb(Some(0.556), Some(12.345), 1)),
        (&WHEEL_BASED_SPEED_DIST, wb(None, None, 3)),
        (&GROUND_BASED_SPEED_DIST, gb(Some(2.222), Some(4000.5), 1)),
        (&GROUND_BASED_SPEED_DIST, gb(Some(0.0), Some(0.0), 0)),
        (&HARVESTER_STATUS, st(6420.0, 9.75, 2.0, 0.2, 0, 2)),
        (&HARVESTER_STATUS, st(0.0, 0.0, 0.0, 0.0, 15, 0)),
        (&HARVESTER_STATUS, st(-1234.0, 14.5, 3.47, 0.35, 9, 1)),
        (&HARVESTER_STATUS, st(64510.0, 40.0, 10.0, 1.0, 5, 3)),
        (&HARVESTER_SETPOINTS, sp(11.0, 9.75, 2.0, false, 0, 0)),
        (&HARVESTER_SETPOINTS, sp(0.0, 0.0, 0.0, true, 4, 12)),
        (&HARVESTER_SETPOINTS, sp(25.5, 20.0, 8.0, false, 2, 7)),
        (&VIBRATION_COMMAND, vc(0.0, 0)),
        (&VIBRATION_COMMAND, vc(9.75, 1)),
        (&VIBRATION_COMMAND, vc(20.0, 15)),
        (&SPEED_COMMAND, sc(0.0, 3)),
        (&SPEED_COMMAND, sc(2.5, 4)),
        (&SPEED_COMMAND, sc(8.0, 11)),
    ]
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02X}")).collect()
}

fn golden_json() -> Value {
    let vectors: Vec<Value> = golden_frames()
        .into_iter()
        .map(|(m, d)| {
            let raws = m.unpack(&d).expect("own frames decode");
            let raw: serde_json::Map<String, Value> = m
                .signals
                .iter()
                .zip(&raws)
                .map(|(s, &r)| (s.name.to_string(), json!(r)))
                .collect();
            let physical: serde_json::Map<String, Value> = m
                .signals
                .iter()
                .zip(&raws)
                .map(|(s, &r)| (s.name.to_string(), json!(s.physical(r))))
                .collect();
            // Whether every physical value lies in its DBC range (cantools encodes it strictly).
            let in_range = m
                .signals
                .iter()
                .zip(&raws)
                .all(|(s, &r)| (s.min..=s.max).contains(&s.physical(r)));
            json!({
                "message": m.name,
                "frame_id": format!("0x{:08X}", m.id),
                "pgn": m.pgn,
                "data": hex(&d),
                "raw": raw,
                "physical": physical,
                "physical_in_range": in_range,
            })
        })
        .collect();
    json!({
        "about": "Golden frames of msgs/dbc/harvester.dbc, written by the Rust codec (msgs/tests/can_dbc.rs), checked by cantools (msgs/tests/python/can_crosscheck.py). Checksums: CRC-8 SAE J1850 over PGN (3 bytes LE) + data bytes 0..6.",
        "vectors": vectors,
    })
}

#[test]
fn golden_vectors_match_the_codec() {
    let path = manifest("tests/data/can_golden.json");
    let now = golden_json();
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&now).unwrap() + "\n").unwrap();
    }
    let file: Value = serde_json::from_str(
        &std::fs::read_to_string(&path).expect("golden file (UPDATE_GOLDEN=1 writes it)"),
    )
    .unwrap();
    assert_eq!(
        file,
        now,
        "the codec's frames differ from {}: a wire change? (UPDATE_GOLDEN=1 to accept)",
        path.display()
    );
    // And the file decodes through the public API (by identifier, checksums verified).
    for v in file["vectors"].as_array().unwrap() {
        let id = u32::from_str_radix(v["frame_id"].as_str().unwrap().trim_start_matches("0x"), 16)
            .unwrap();
        let s = v["data"].as_str().unwrap();
        let data: Vec<u8> = (0..8)
            .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).unwrap())
            .collect();
        let m = message_by_id(id).unwrap();
        assert_eq!(m.name, v["message"]);
        let raws = m.unpack(&data).unwrap();
        for (sig, r) in m.signals.iter().zip(raws) {
            assert_eq!(v["raw"][sig.name], json!(r), "{}.{}", m.name, sig.name);
        }
        let decoded = decode(id, &data);
        if m.pgn == 0xFF20 || m.pgn == 0xFF21 || m.checksum.is_some() {
            assert!(decoded.is_ok(), "{}: {decoded:?}", m.name);
        }
    }
}

#[test]
fn cantools_crosscheck() {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = std::process::Command::new(&python)
        .args(["-c", "import cantools"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        _ => panic!(
            "cantools is missing for {python}: `pip install cantools` (PyPI), then rerun; this test cross-checks the golden CAN frames with it"
        ),
    }
    let out = std::process::Command::new(&python)
        .arg(manifest("tests/python/can_crosscheck.py"))
        .arg(manifest("dbc/harvester.dbc"))
        .arg(manifest("tests/data/can_golden.json"))
        .output()
        .expect("running the cross-check script");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "cantools cross-check failed:\n{text}");
    assert!(text.contains("vectors agree"), "{text}");
}

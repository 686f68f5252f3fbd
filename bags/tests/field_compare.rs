//! Field CSV import and the twin-vs-field comparison.

use integration_tests::Scratch;

use bags::compare::{compare, load_dataset, write_report, DatasetKind, LoadOptions};
use bags::field::{import_csv, shipped_clay_csv, ImportOptions, FIELD_TOPIC, PLC_TOPIC};
use bags::{Bag, BagError, BagWriter, Qos, WriterOptions};
use msgs::builtin_interfaces::Time;
use msgs::harvester_msgs::{FieldObservation, PlcStatus};
use msgs::std_msgs::Header;

fn scratch(name: &str) -> Scratch {
    Scratch::new("bags-fc", name)
}

/// The shipped CSV's rows: frequency, speed, draught, drawbar, reference DEM draught.
const CLAY: [(f64, f64, f64, f64, f64); 9] = [
    (5.0, 1.0, 16542.170, 4.595, 15926.626),
    (5.0, 2.0, 20951.889, 11.640, 20105.592),
    (5.0, 4.0, 26036.022, 28.929, 25019.387),
    (9.75, 1.0, 13288.189, 3.691, 12867.725),
    (9.75, 2.0, 17684.548, 9.825, 17270.654),
    (9.75, 4.0, 22677.284, 25.197, 21915.671),
    (12.5, 1.0, 12819.620, 3.561, 12362.924),
    (12.5, 2.0, 16586.874, 9.215, 15699.174),
    (12.5, 4.0, 19479.821, 21.644, 18863.692),
];

#[test]
fn shipped_clay_csv_imports_as_nine_observations() {
    let out_root = scratch("import");
    let out = out_root.join("clay_bag");
    let opts = ImportOptions {
        soil: "clay".into(),
        depth_m: 0.2,
        source: Some("field study".into()),
        start_ns: 0,
    };
    let report = import_csv(shipped_clay_csv(), &out, &opts).expect("import");
    assert_eq!(report.messages, 9);
    assert_eq!(report.topic, FIELD_TOPIC);
    assert_eq!(report.ignored_columns, vec!["reference_dem_n".to_string()]);
    let bag = Bag::open(&out).expect("open");
    assert_eq!(bag.info().message_count, 9);
    assert_eq!(bag.info().duration_ns, 0, "no invented time series");
    let obs = bag
        .read_topic::<FieldObservation>(FIELD_TOPIC)
        .expect("decode");
    assert_eq!(obs.len(), 9);
    for ((t, o), row) in obs.iter().zip(CLAY) {
        assert_eq!(*t, 0);
        assert_eq!(o.header.stamp, Time::ZERO);
        assert_eq!(
            (o.frequency_hz, o.speed_kmh, o.draught_n, o.drawbar_power_kw),
            (row.0, row.1, row.2, row.3)
        );
        assert_eq!(o.soil, "clay");
        assert_eq!(o.depth_m, 0.2);
        assert_eq!(o.source, "field study");
        assert!(o.label.contains(&format!("{} Hz", row.0)), "{}", o.label);
    }
}

#[test]
fn bad_csv_names_line_and_column() {
    let dir = scratch("badcsv");
    let csv = dir.join("bad.csv");
    std::fs::write(
        &csv,
        "# comment\n# another\nfrequency_hz,speed_kmh,draught_n,drawbar_kw\n5,1,100,1\n5,2,abc,2\n",
    )
    .expect("write");
    let e = import_csv(&csv, dir.join("out"), &ImportOptions::default()).expect_err("bad");
    assert!(matches!(e, BagError::Csv { line: 5, .. }), "{e}");
    let s = e.to_string();
    assert!(
        s.contains("line 5") && s.contains("draught_n") && s.contains("abc"),
        "{s}"
    );
    assert!(!dir.join("out").exists(), "no bag for a bad CSV");
}

#[test]
fn time_series_csv_imports_as_plc_status_with_stamps() {
    let dir = scratch("series");
    let csv = dir.join("log.csv");
    std::fs::write(
        &csv,
        "time_s,draught_n,frequency_hz,speed_kmh\n0.0,100,5,1\n0.1,101,5,1\n0.25,102,5,1\n",
    )
    .expect("write");
    let opts = ImportOptions {
        start_ns: 5_000_000_000,
        ..ImportOptions::default()
    };
    let report = import_csv(&csv, dir.join("bag"), &opts).expect("import");
    assert_eq!((report.topic.as_str(), report.messages), (PLC_TOPIC, 3));
    let s = Bag::open(dir.join("bag"))
        .expect("open")
        .read_topic::<PlcStatus>(PLC_TOPIC)
        .expect("decode");
    let times: Vec<u64> = s.iter().map(|(t, _)| *t).collect();
    assert_eq!(times, vec![5_000_000_000, 5_100_000_000, 5_250_000_000]);
    assert_eq!(s[2].1.draught_force_n, 102.0);
    assert_eq!(s[2].1.header.stamp.as_nanos(), 5_250_000_000);
}

/// Writes the clay CSV with draught × (1 + e_d[i]) and drawbar × (1 + e_p[i]).
fn perturbed_csv(path: &std::path::Path, e_d: &[f64; 9], e_p: &[f64; 9]) {
    let mut s = String::from("# perturbed copy\nfrequency_hz,speed_kmh,draught_n,drawbar_kw\n");
    for (i, r) in CLAY.iter().enumerate() {
        s.push_str(&format!(
            "{},{},{:.12},{:.12}\n",
            r.0,
            r.1,
            r.2 * (1.0 + e_d[i]),
            r.3 * (1.0 + e_p[i])
        ));
    }
    std::fs::write(path, s).expect("write");
}

#[test]
fn compare_against_a_perturbed_copy_gives_the_expected_errors() {
    let dir = scratch("compare");
    let e_d = [0.05, -0.10, 0.02, 0.0, 0.08, -0.04, 0.03, -0.01, 0.06];
    let e_p = [-0.02, 0.04, 0.0, 0.1, -0.05, 0.01, 0.0, 0.02, -0.03];
    let sim = dir.join("twin.csv");
    perturbed_csv(&sim, &e_d, &e_p);
    let field = load_dataset(shipped_clay_csv(), &LoadOptions::default()).expect("field");
    let twin = load_dataset(&sim, &LoadOptions::default()).expect("twin");
    assert_eq!(field.kind, DatasetKind::Steady);
    let cmp = compare(&field, &twin).expect("compare");
    assert_eq!(cmp.points.len(), 9);
    assert!(cmp.unmatched_field.is_empty() && cmp.unmatched_twin.is_empty());
    for (i, p) in cmp.points.iter().enumerate() {
        let d = p.draught_rel_error.expect("draught error");
        let w = p.drawbar_rel_error.expect("drawbar error");
        assert!((d - e_d[i]).abs() < 1e-9, "point {i}: {d} vs {}", e_d[i]);
        assert!((w - e_p[i]).abs() < 1e-9, "point {i}: {w} vs {}", e_p[i]);
    }
    let mare = e_d.iter().map(|e| e.abs()).sum::<f64>() / 9.0;
    assert!((cmp.draught_mean_rel_error.expect("mare") - mare).abs() < 1e-9);
    let bias = e_d.iter().sum::<f64>() / 9.0;
    assert!((cmp.draught_mean_bias.expect("bias") - bias).abs() < 1e-9);
    let mare_p = e_p.iter().map(|e| e.abs()).sum::<f64>() / 9.0;
    assert!((cmp.drawbar_mean_rel_error.expect("mare") - mare_p).abs() < 1e-9);

    // Field statistics: all three models estimable on the 3 × 3 points; the quadratic fits
    // the field draught well (the study's R² are above 0.95).
    let fd = cmp
        .field_stats
        .draught
        .as_ref()
        .expect("field draught stats");
    assert_eq!(fd.n_points, 9);
    let names: Vec<&str> = fd.models.iter().map(|m| m.model.as_str()).collect();
    assert_eq!(names, ["Linear", "2FI", "Quadratic"]);
    let q = &fd.models[2];
    assert!(q.r_squared.expect("R2") > 0.95, "{q:?}");
    assert!(q.adj_r_squared.expect("adj") <= q.r_squared.expect("R2"));
    assert!(q.pred_r_squared.expect("pred") <= q.adj_r_squared.expect("adj"));
    assert!(q.p_value.expect("p") < 0.05);
    assert_eq!(q.terms.len(), 5);

    let out = dir.join("report");
    let files = write_report(&cmp, &field, &twin, &out).expect("report");
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(
        md.contains("| 5 | 1 | 16542.2 | 17369.3 | +5.0 % |"),
        "{md}"
    );
    assert!(md.contains("pred. R²") && md.contains("Quadratic"), "{md}");
    for name in [
        "draught_field_contour.svg",
        "draught_twin_contour.svg",
        "drawbar_field_contour.svg",
        "field_vs_twin.svg",
    ] {
        assert!(
            files.iter().any(|f| f.ends_with(name)),
            "{name} missing: {files:?}"
        );
        let svg = std::fs::read_to_string(out.join(name)).expect("svg");
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{name}");
        assert!(md.contains(&format!("]({name})")), "{name} not linked");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("comparison.json")).expect("json"))
            .expect("valid json");
    assert_eq!(json["points"].as_array().map(Vec::len), Some(9));
}

#[test]
fn reference_dem_column_and_unmatched_points() {
    let opts = LoadOptions {
        draught_column: Some("reference_dem_n".into()),
        ..LoadOptions::default()
    };
    let field = load_dataset(shipped_clay_csv(), &LoadOptions::default()).expect("field");
    let dem = load_dataset(shipped_clay_csv(), &opts).expect("dem");
    let cmp = compare(&field, &dem).expect("compare");
    for (p, r) in cmp.points.iter().zip(CLAY) {
        let want = (r.4 - r.2) / r.2;
        assert!((p.draught_rel_error.expect("e") - want).abs() < 1e-12);
        // Drawbar of the DEM side is derived as draught × speed.
        assert!((p.twin_drawbar_kw - r.4 * r.1 / 3.6 / 1000.0).abs() < 1e-9);
    }
    let bad = LoadOptions {
        draught_column: Some("nope".into()),
        ..LoadOptions::default()
    };
    let e = load_dataset(shipped_clay_csv(), &bad).expect_err("no column");
    assert!(e.to_string().contains("reference_dem_n"), "{e}");
    // Disjoint operating points: a clear error.
    let dir = scratch("disjoint");
    let other = dir.join("other.csv");
    std::fs::write(&other, "frequency_hz,speed_kmh,draught_n\n20,7,1\n21,8,2\n").expect("w");
    let o = load_dataset(&other, &LoadOptions::default()).expect("load");
    let e = compare(&field, &o).expect_err("disjoint");
    assert!(e.to_string().contains("no common operating point"), "{e}");
}

#[test]
fn plc_status_bag_is_averaged_per_operating_point() {
    // A twin-like run: each field operating point held for 2 s at 10 Hz; the first quarter
    // is a transient (draught off by +50 %) that the averaging must drop.
    let dir = scratch("plcbag");
    let bag_dir = dir.join("twin_run");
    let mut w = BagWriter::create(&bag_dir, WriterOptions::default()).expect("create");
    let t = w
        .add_message_topic::<PlcStatus>(PLC_TOPIC, &Qos::default())
        .expect("topic");
    let mut k = 0u32;
    for r in CLAY {
        for s in 0..20 {
            let time = Time::from_nanos(i64::from(k) * 100_000_000);
            let transient = s < 4;
            let draught = if transient { r.2 * 1.5 } else { r.2 * 1.1 };
            let m = PlcStatus {
                header: Header::new(time, "hitch_link"),
                sequence_number: k,
                draught_force_n: draught,
                vibration_frequency_hz: r.0,
                vibration_amplitude_m: 0.01,
                forward_speed_kmh: r.1,
                working_depth_m: 0.2,
                vibration_frequency_setpoint_hz: r.0,
                forward_speed_setpoint_kmh: r.1,
                vibration_state: PlcStatus::VIBRATION_ON,
            };
            w.write_message(t, time.as_nanos() as u64, &m)
                .expect("write");
            k += 1;
        }
    }
    w.finish().expect("finish");
    let twin = load_dataset(&bag_dir, &LoadOptions::default()).expect("twin");
    assert_eq!(twin.kind, DatasetKind::Series);
    assert_eq!(twin.points.len(), 9);
    assert_eq!(twin.series.len(), 180);
    let field = load_dataset(shipped_clay_csv(), &LoadOptions::default()).expect("field");
    let cmp = compare(&field, &twin).expect("compare");
    for p in &cmp.points {
        assert!(
            (p.draught_rel_error.expect("e") - 0.1).abs() < 1e-9,
            "{p:?}"
        );
    }
    let out = dir.join("report");
    let files = write_report(&cmp, &field, &twin, &out).expect("report");
    assert!(files.iter().any(|f| f.ends_with("time_series.svg")));
    // A field bag (imported CSV) compares the same as the CSV itself.
    let field_bag = dir.join("field_bag");
    import_csv(shipped_clay_csv(), &field_bag, &ImportOptions::default()).expect("import");
    let from_bag = load_dataset(&field_bag, &LoadOptions::default()).expect("bag");
    let cmp2 = compare(&from_bag, &twin).expect("compare");
    assert_eq!(cmp2.points, cmp.points);
}

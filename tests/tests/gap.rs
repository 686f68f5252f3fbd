//! `twin gap` end to end on the committed DEM run cache (`data/gap/*.json`): no DEM runs,
//! seconds on 2 cores. The proof suite runs a small seeded version; the diagnosis of the
//! real clay file must produce a complete report; bad input must fail cleanly.
//!
//! Needs the release binary: `cargo build --release -p twin_node` (or `TWIN_BIN=path`).

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

use integration_tests::twin_bin;

fn twin(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(twin_bin())
        .current_dir(workspace())
        .args(["--log", "warn"])
        .args(args)
        .output()
        .expect("running twin");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn proof_suite_small_seeded() {
    let (ok, out, err) = twin(&[
        "gap", "validate", "--trials", "12", "--seed", "7", "--format", "json",
    ]);
    assert!(ok, "{err}");
    let s: Value = serde_json::from_str(&out).unwrap();
    let f = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k} missing"));
    // Targets of issue 8, on a small sample: leave a margin for it.
    assert!(
        f("null_false_attribution") <= 0.2,
        "null: {}",
        f("null_false_attribution")
    );
    // Issue target 90 % named first is not met for the rolling resistance / offset pair
    // (identical columns on steady means, see docs/gap/clay.md); guard against regression,
    // and require the effects no other column can mimic to be named first.
    assert!(
        f("single_in_group") >= 0.6,
        "in group: {}",
        f("single_in_group")
    );
    assert!(
        f("single_named_first_distinguishable") >= 0.9,
        "named first, distinguishable: {}",
        f("single_named_first_distinguishable")
    );
    // Leave-one-effect-out: no confident hand-over where the remaining library holds no
    // exact alias of the left-out effect; and, since an effect the data cannot tell from a
    // generic constant or scale is never confident, none where it does either (the
    // rolling resistance / offset pair).
    assert!(
        f("leave_out_confident_wrong_unaliased") <= 0.1,
        "leave-out confident wrong: {}",
        f("leave_out_confident_wrong_unaliased")
    );
    assert!(
        f("leave_out_confident_wrong") <= 0.1,
        "leave-out confident wrong, all: {}",
        f("leave_out_confident_wrong")
    );
    assert!(
        f("out_of_library_confident") <= 0.35,
        "ool: {}",
        f("out_of_library_confident")
    );
    assert!(
        f("median_shrinkage") >= 0.5,
        "shrinkage: {}",
        f("median_shrinkage")
    );
    let cases = s["cases"].as_array().unwrap();
    assert!(cases.iter().any(|c| c["case"] == "null"));
    assert!(cases
        .iter()
        .any(|c| c["case"].as_str().unwrap().starts_with("leave-out")));
}

#[test]
fn diagnoses_the_clay_file() {
    let dir = std::env::temp_dir().join(format!("gap-test-{}", std::process::id()));
    let (ok, out, err) = twin(&[
        "gap",
        "data/field/clay_training.csv",
        "--format",
        "json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let r: Value = serde_json::from_str(&out).unwrap();
    let d = &r["diagnosis"];
    assert_eq!(d["points"].as_array().unwrap().len(), 9);
    assert!(["none", "attributed", "unexplained"].contains(&d["verdict"].as_str().unwrap()));
    // Nine singles at most, 2 × 3 folds.
    assert_eq!(d["folds"].as_array().unwrap().len(), 6);
    assert!(!d["ranking"].as_array().unwrap().is_empty());
    assert!(d["identifiability"]["invisible"]
        .to_string()
        .contains("measurement_lag"));
    for f in [
        "clay.md",
        "clay.json",
        "clay_draught.svg",
        "clay_residual.svg",
        "clay_ranking.svg",
        "clay_profiles.svg",
    ] {
        assert!(dir.join(f).exists(), "{f} not written");
    }
    // The best partial model is checked against a generic constant and scale.
    assert!(!d["generic"].as_array().unwrap().is_empty());
    let md = std::fs::read_to_string(dir.join("clay.md")).unwrap();
    assert!(md.contains("What the data cannot decide"));
    assert!(md.contains("Generic alternatives"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_field_input_fails_cleanly() {
    let dir = std::env::temp_dir().join(format!("gap-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        (
            "missing.csv",
            "frequency_hz,draught_n\n5,100\n",
            "speed_kmh",
        ),
        (
            "nan.csv",
            "frequency_hz,speed_kmh,draught_n\n5,1,NaN\n",
            "draught_n",
        ),
        (
            "one_speed.csv",
            "frequency_hz,speed_kmh,draught_n\n5,1,16000\n9.75,1,13000\n12.5,1,12000\n",
            "calibration points",
        ),
        (
            "unknown_point.csv",
            "frequency_hz,speed_kmh,draught_n\n7,3,16000\n5,1,16000\n",
            "no twin run",
        ),
    ];
    for (name, text, needle) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let (ok, _, err) = twin(&["gap", p.to_str().unwrap()]);
        assert!(!ok, "{name} accepted");
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    let (ok, _, err) = twin(&["gap", "data/field/clay_training.csv", "--holdout", "random"]);
    assert!(!ok && err.contains("frequency, speed or both"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

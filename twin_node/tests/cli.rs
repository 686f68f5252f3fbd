//! The `twin` command line end to end: the offline scene runner and the benchmark's JSON.

use std::process::Command;

fn twin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_twin"))
}

/// Runs the command and fails the test with its stderr unless it succeeds.
fn succeed(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn sim_runs_the_builtin_scene_and_writes_its_outputs() {
    let dir = std::env::temp_dir().join(format!("twin-sim-{}", std::process::id()));
    succeed(
        twin()
            .args(["sim", "--quiet", "--duration", "0.004", "--out"])
            .arg(&dir),
    );
    let csv = std::fs::read_to_string(dir.join("wall_forces.csv")).unwrap();
    assert!(csv.starts_with("time_s,wall,fx_n"));
    // 125 steps, a row per wall per 50 steps: 2 windows × 4 walls.
    assert_eq!(csv.lines().count(), 1 + 2 * 4);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["particles"], 19744);
    assert_eq!(summary["steps"], 125);
    // The bed pushes down on the floor with about its weight.
    let floor = summary["mean_wall_force_n"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w[0] == "floor")
        .unwrap();
    let fz = floor[1][2].as_f64().unwrap();
    assert!(fz < -200.0 && fz > -330.0, "floor force {fz}");
    let vtu = std::fs::read_to_string(dir.join("particles_0000.vtu")).unwrap();
    assert!(vtu.contains(r#"NumberOfPoints="19744""#));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sim_rejects_a_bad_scene_with_a_clear_message() {
    let dir = std::env::temp_dir().join(format!("twin-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("bad.toml");
    std::fs::write(&scene, "[simulation]\nduration = 0.1\n[domain]\nlo = [0,0,0]\nhi = [1,1,1]\n[[materials]]\nname = \"a\"\ndensity = -5.0\nyoungs_modulus = 1e7\npoisson_ratio = 0.3\n").unwrap();
    let out = twin()
        .args(["sim", "--quiet"])
        .arg(&scene)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("density") && err.contains("'a'"), "{err}");
    std::fs::write(&scene, "[simulation]\nduration = 0.1\nbogus = 1\n").unwrap();
    let out = twin()
        .args(["sim", "--quiet"])
        .arg(&scene)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("bogus"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `twin bench --format json --case b --steps 20 --physics-steps PHYSICS ARGS`: its JSON lines.
fn bench_case_b_json(args: &[&str], physics_steps: u32) -> Vec<serde_json::Value> {
    let out = succeed(
        twin()
            .args(["bench", "--format", "json", "--case", "b", "--steps", "20"])
            .args(["--physics-steps", &physics_steps.to_string()])
            .args(args),
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn bench_prints_one_json_object_per_run_with_the_documented_keys() {
    let lines = bench_case_b_json(&["--rolling", "cdt", "--threads", "1,2"], 40);
    assert_eq!(lines.len(), 2);
    for (l, t) in lines.iter().zip([1, 2]) {
        for key in [
            "case",
            "rolling",
            "threads",
            "particles",
            "steps",
            "particle_steps_per_s",
            "peak_rss_bytes_per_particle",
            "mean_fx_n",
            "mean_fz_n",
        ] {
            assert!(l.get(key).is_some(), "missing {key} in {l}");
        }
        assert_eq!(l["case"], "B");
        assert_eq!(l["threads"], t);
        assert_eq!(l["particles"], 19744);
        assert!(l["particle_steps_per_s"].as_f64().unwrap() > 1e5);
    }
}

/// Case B's blade force in its first 0.1 s window is the same bits with `flag` at each of
/// `values` (60 steps, epsd2, on `threads`), and an unknown `bad` value is refused by name.
fn same_blade_force_with(flag: &str, values: [&str; 2], threads: &str, bad: &str) {
    let run = |value: &str| -> f64 {
        let args = ["--rolling", "epsd2", "--threads", threads, flag, value];
        // 60 steps lie in the first 0.1 s window; the t = 0.2-0.4 s means are empty here.
        bench_case_b_json(&args, 60).remove(0)["fx_per_0_1s_window_n"][0]
            .as_f64()
            .unwrap()
    };
    let (a, b) = (run(values[0]), run(values[1]));
    assert!(
        a < 0.0,
        "blade force {a} N: the blade never pushed into the bed"
    );
    assert_eq!(
        a.to_bits(),
        b.to_bits(),
        "{flag} {}: {a} N, {}: {b} N",
        values[0],
        values[1]
    );
    let out = twin().args(["bench", flag, bad]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(bad));
}

#[test]
fn bench_one_pass_and_two_pass_steps_give_the_same_blade_forces() {
    same_blade_force_with("--step", ["one-pass", "two-pass"], "2", "three-pass");
}

#[test]
fn bench_simd_paths_give_the_same_blade_forces() {
    // The pair loop on two lanes (SSE2) and on the widest path this CPU has.
    same_blade_force_with("--simd", ["best", "sse2"], "1", "avx9");
}

#[test]
fn repose_reports_each_fill_and_their_mean_and_rejects_unknown_settings() {
    let out = succeed(
        twin()
            .args([
                "repose",
                "--set",
                "wall_cohesion=0",
                "--seeds",
                "2",
                "--particles",
                "150",
            ])
            .args([
                "--base-radius",
                "0.01",
                "--tube-radius",
                "0.1",
                "--format",
                "json",
            ]),
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let seeds = r["seeds"].as_array().unwrap();
    assert_eq!(seeds.len(), 2);
    let a: Vec<f64> = seeds
        .iter()
        .map(|s| s["angle_deg"].as_f64().unwrap())
        .collect();
    // Two different fills give two different heaps, each a physical slope.
    assert!(
        a[0] != a[1] && a.iter().all(|x| *x > 5.0 && *x < 75.0),
        "{a:?}"
    );
    let mean = r["mean_deg"].as_f64().unwrap();
    assert!((mean - 0.5 * (a[0] + a[1])).abs() < 1e-9);
    let se = r["se_deg"].as_f64().unwrap();
    assert!(
        (se - (a[0] - a[1]).abs() / 2.0).abs() < 1e-9,
        "SE of two: {se}"
    );
    let bad = twin()
        .args(["repose", "--set", "wall_glue=1", "--particles", "150"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("wall_glue") && err.contains("wall_cohesion"),
        "{err}"
    );
    let not_a_set =
        std::env::temp_dir().join(format!("twin-not-a-set-{}.toml", std::process::id()));
    std::fs::write(&not_a_set, "name = \"loam\"\nfriction = 0.4\n").unwrap();
    let bad = twin()
        .args(["repose", "--material", not_a_set.to_str().unwrap()])
        .output()
        .unwrap();
    std::fs::remove_file(&not_a_set).unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("is not a material set") && err.contains("twin-not-a-set"),
        "{err}"
    );
}

#[test]
fn calibrate_runs_a_small_design_end_to_end_and_writes_a_loadable_material() {
    let dir = std::env::temp_dir().join(format!("twin-calibrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Start from a material file: the sandy loam without soil–steel adhesion, so that a rig
    // this small leaves a heap rather than soil hanging on the lifted tube.
    let mut start = dem_core::soils::MaterialSet::builtin("sandy-loam").unwrap();
    for e in start.pairs.iter_mut() {
        if e.materials.contains(&"steel".to_string()) && e.materials.contains(&"soil".to_string()) {
            e.coefficients.cohesion_scale = 0.0;
        }
    }
    let start_file = dir.join("start.toml");
    std::fs::write(&start_file, start.to_toml()).unwrap();
    let out = succeed(twin().args([
        "calibrate",
        "--material",
        start_file.to_str().unwrap(),
        "--design",
        "i-optimal",
        "--runs",
        "4",
        "--factor",
        "friction=0.3:0.6",
        "--target",
        "18",
        "--particles",
        "600",
        "--tube-radius",
        "0.08",
        "--quiet",
        "-o",
        dir.to_str().unwrap(),
    ]));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("friction = "), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4, "every run of the design measured: {runs:?}");
    // The 4-run I-optimal design of a quadratic in one factor repeats its centre: the
    // replicate fills the tube with its own seed, so the two angles differ (pure error > 0).
    let centre: Vec<&serde_json::Value> = runs
        .iter()
        .filter(|r| (r["natural"][0].as_f64().unwrap() - 0.45).abs() < 1e-9)
        .collect();
    assert_eq!(centre.len(), 2, "{runs:?}");
    assert_ne!(centre[0]["seed"], centre[1]["seed"]);
    assert_ne!(centre[0]["angle_deg"], centre[1]["angle_deg"]);
    assert!(runs.iter().all(|r| {
        let a = r["angle_deg"].as_f64().unwrap();
        a > 5.0 && a < 60.0
    }));
    let optimum = summary["optimum"][0][1].as_f64().unwrap();
    assert!((0.3..=0.6).contains(&optimum), "{optimum}");
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for needle in [
        "## ANOVA",
        "| F | p |",
        "Pure Error",
        "adjusted R² = ",
        "## Optimum toward 18.00°",
    ] {
        assert!(report.contains(needle), "report lacks {needle}:\n{report}");
    }
    // The calibrated material is a material set `twin` reads, with the optimum in it and the
    // starting file's other values kept.
    let toml = std::fs::read_to_string(dir.join("calibrated_material.toml")).unwrap();
    let set = dem_core::soils::MaterialSet::from_toml(&toml).unwrap();
    let pair = |a: &str, b: &str| {
        set.pairs
            .iter()
            .find(|e| e.materials.contains(&a.to_string()) && e.materials.contains(&b.to_string()))
            .unwrap()
            .coefficients
    };
    assert!((pair("soil", "soil").friction - optimum).abs() < 1e-6);
    assert_eq!(pair("soil", "steel").cohesion_scale, 0.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bin_compacts_the_sandy_loam_to_its_target_and_leaves_the_clay_as_settled() {
    let dir = std::env::temp_dir().join(format!("twin-bin-{}", std::process::id()));
    let run = |soil: &str, file: &str| {
        let out = succeed(
            twin()
                .args(["bin", "--soil", soil, "--size", "0.2x0.2x0.08", "-o"])
                .arg(dir.join(file)),
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let sandy = run("sandy-loam", "sandy.txt");
    assert!(sandy.contains("(target 1536, "), "{sandy}");
    let rho: f64 = sandy
        .split("bulk density ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no density in: {sandy}"));
    // Four grains deep, the core is thin (dem_core's own test holds a deeper bin to 0.5 %).
    assert!((rho - 1536.0).abs() <= 0.02 * 1536.0, "{sandy}");
    let text = std::fs::read_to_string(dir.join("sandy.txt")).unwrap();
    assert!(text.lines().count() > 100, "saved bin too short");
    let clay = run("clay", "clay.txt");
    assert!(clay.contains("(as settled, no target)"), "{clay}");
    let bad = twin()
        .args(["bin", "--bulk-density=-5", "-o"])
        .arg(dir.join("bad.txt"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("--bulk-density") && err.contains("positive"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn predict_with_crop_refuses_a_soil_without_plants_and_a_strip_too_narrow() {
    let fails = |args: &[&str]| {
        let out = twin()
            .args(["predict", "--frequency", "12", "--speed", "2", "--crop"])
            .args(args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!err.contains("panicked"), "{err}");
        err
    };
    let err = fails(&["--soil", "clay"]);
    assert!(
        err.contains("tuber") && err.contains("--soil sandy-loam"),
        "{err}"
    );
    let err = fails(&["--soil", "sandy-loam", "--strip-width", "0.2"]);
    assert!(
        err.contains("periodic image") && err.contains("--strip-width"),
        "{err}"
    );
}

/// A longest warm-up too short for the settling test to compare anything is named as such
/// (not as "changed by NaN %"), and the run still answers.
#[test]
fn predict_says_when_the_warmup_cap_left_too_few_blocks_to_test() {
    let out = twin()
        .args([
            "predict",
            "--frequency",
            "12.5",
            "--speed",
            "4",
            "--max-warmup",
            "1.6",
            "--window",
            "0.3",
            "--format",
            "json",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("settling blocks, fewer than") && err.contains("--max-warmup"),
        "{err}"
    );
    assert!(!err.contains("NaN"), "{err}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["runs"][0]["settled"], false);
    assert!(json["draught_n"]["mean"].as_f64().unwrap() > 0.0);
}

/// The engine's speed-ups must not move a bit of the physics: a calibration-cache run (its
/// name carries its settings) is reproduced exactly, so the shipped calibration stays what
/// `twin predict` computes.
#[test]
fn predict_reproduces_a_calibration_cache_run_bit_for_bit() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let cache = root.join(
        "docs/calibration/runs/twin-d0.80-L0.40-settle12-w1.20-A0.0060-s8.000-f12.5-v4-seed3.json",
    );
    let cached: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cache).unwrap()).unwrap();
    let out = succeed(twin().args([
        "--log",
        "error",
        "predict",
        "--frequency",
        "12.5",
        "--speed",
        "4",
        "--seed",
        "3",
        "--amplitude",
        "0.006",
        "--dimers",
        "0.8",
        "--tile-length",
        "0.4",
        "--max-warmup",
        "12",
        "--window",
        "1.2",
        "--format",
        "json",
    ]));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (now, then) = (
        json["draught_n"]["mean"].as_f64().unwrap(),
        cached["draught"].as_f64().unwrap(),
    );
    assert_eq!(
        now.to_bits(),
        then.to_bits(),
        "draught {now} N against the cache's {then} N: the physics changed, so the calibration \
         caches must be run again (`twin calibrate-field --verify --seeds 6`)"
    );
}

#[test]
fn predict_refuses_a_stiffness_scale_that_does_not_soften() {
    for bad in [
        "--stiffness-scale=0",
        "--stiffness-scale=1.5",
        "--stiffness-scale=NaN",
    ] {
        let out = twin()
            .args(["predict", "--frequency", "5", "--speed", "1", bad])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{bad} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains("--stiffness-scale") && err.contains("at most 1"),
            "{bad}: {err}"
        );
    }
}

#[test]
fn predict_refuses_a_warmup_that_is_not_a_travel() {
    // Each bad value, and what its error must say besides the flag.
    for (bad, says) in [
        ("--warmup=-1", ">= 0 m"),
        ("--warmup=NaN", ">= 0 m"),
        ("--warmup=inf", ">= 0 m"),
        ("--max-warmup=-3", ">= 0 m"),
        ("--max-warmup=NaN", ">= 0 m"),
        ("--settle-tolerance=0", "settle_tolerance"),
        ("--settle-tolerance=NaN", "settle_tolerance"),
    ] {
        let out = twin()
            .args(["predict", "--frequency", "5", "--speed", "1", bad])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{bad} succeeded");
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!err.contains("panicked"), "{err}");
        let flag = bad.split('=').next().unwrap();
        assert!(err.contains(flag) && err.contains(says), "{bad}: {err}");
    }
}

/// The shipped clay calibration report is what its shipped cache gives: the fit, the holdouts
/// and the profile come back byte for byte without a DEM run.
#[test]
fn calibrate_field_regenerates_the_shipped_report_from_its_cache() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("twin-cal-{}", std::process::id()));
    succeed(
        twin()
            .current_dir(&root)
            .args([
                "calibrate-field",
                "--verify",
                "--seeds",
                "6",
                "--cached-only",
            ])
            .arg("--out")
            .arg(&dir),
    );
    let made = std::fs::read_to_string(dir.join("clay.md")).unwrap();
    let shipped = std::fs::read_to_string(root.join("docs/calibration/clay.md")).unwrap();
    assert!(made == shipped, "regenerated report differs:\n{made}");
    assert!(dir.join("clay_twin_contour.svg").exists());
    // A run the cache lacks is named, not run.
    let out = twin()
        .current_dir(&root)
        .args(["calibrate-field", "--seeds", "7", "--cached-only"])
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("not in the cache") && err.contains("-seed7.json"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

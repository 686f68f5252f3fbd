//! The digging strip and the plant: the soil window stays bounded while the tool travels,
//! exchanges keep the soil continuous, setpoints act through the drives, the PLC samples at
//! its cycle, and the effects act where they belong.

use dem_core::digging::{DiggingSpec, DiggingStrip, FreshSoil, StripCrop};
use dem_core::plant::effects::{Effects, MeasurementEffects, RollingResistance};
use dem_core::plant::steady::{run_steady, settle_change, SteadyOptions};
use dem_core::plant::{Plant, PlantConfig, PlcConfig, Preset, Setpoint, Setpoints};
use dem_core::shovel::ShovelSpec;
use dem_core::vibration::ShovelMotion;

/// The twin preset's strip in `soil`, dug shallow in a shallow bed so that it runs quickly.
fn shallow(soil: &str) -> DiggingSpec {
    let mut s = Preset::Twin.digging_spec(soil, ShovelSpec::fork());
    s.shovel.depth = 0.12;
    s.bed_depth = 0.2;
    s.behind = 0.1;
    s
}

/// A small, fast strip: coarse grains, short window, shallow bed.
fn small_spec() -> DiggingSpec {
    let mut s = shallow("clay");
    s.ahead = 0.15;
    // Single spheres on a short tile: many exchanges in a short travel (dimers: own test).
    s.tile_length = 0.2;
    s.dimer_fraction = None;
    s
}

fn config(spec: DiggingSpec, f: f64, v: f64, effects: Effects) -> PlantConfig {
    PlantConfig {
        digging: spec,
        plc: PlcConfig::default(),
        effects,
        initial: Setpoints {
            frequency_hz: f,
            speed_kmh: v,
        },
    }
}

#[test]
fn soil_window_travels_with_the_tool_and_stays_bounded() {
    let spec = small_spec();
    let tile = FreshSoil::generate(&spec).unwrap();
    assert!(
        tile.bulk_density > 1300.0 && tile.bulk_density < 1700.0,
        "{}",
        tile.bulk_density
    );
    let per_metre = tile.particles.len() as f64 / tile.length;
    // 4 km/h for 1.2 s: 1.33 m of travel, several tile lengths.
    let motion = ShovelMotion::steady(spec.mechanism, 4.0 / 3.6, 10.0);
    let mut strip = DiggingStrip::new(&spec, tile, motion).unwrap();
    let mut max_n = 0;
    let mut draught = 0.0;
    let mut n = 0;
    while strip.time() < 1.2 {
        strip.step().unwrap();
        max_n = max_n.max(strip.simulation().particles.len());
        if strip.time() > 0.6 {
            draught += strip.load().draught_n;
            n += 1;
        }
    }
    let travelled = strip.edge_x();
    assert!(
        (travelled - strip.time() * 4.0 / 3.6).abs() < 1e-9,
        "{travelled}"
    );
    let (exchanges, removed) = strip.exchanges();
    assert!(exchanges >= 5, "{exchanges} exchanges");
    assert!(removed > 0);
    // The window holds ahead + tool + behind + one tile (+ the soil heaped on the tool);
    // a window that grew with the travel would hold 1.33 m more soil.
    let window = spec.ahead + 0.46 + spec.behind + spec.tile_length;
    assert!(
        (max_n as f64) < 2.0 * window * per_metre,
        "max {max_n} particles for a {window:.2} m window at {per_metre:.0}/m"
    );
    // Every particle sits near the tool: nothing left behind, nothing flung far.
    let edge = strip.edge_x();
    for x in &strip.simulation().particles.pos {
        assert!(x.x > edge - 1.0 && x.x < edge + 0.8 && x.z < 1.0, "{x:?}");
    }
    let mean = draught / n as f64;
    assert!(
        mean > 500.0,
        "the tool must be digging: mean draught {mean:.0} N"
    );
    assert!(strip.translocation_rate() >= 0.0);
}

#[test]
fn plant_applies_setpoints_through_the_drives_and_samples_at_the_plc_cycle() {
    let spec = small_spec();
    let tile = FreshSoil::generate(&spec).unwrap();
    let mut plant = Plant::new(config(spec, 10.0, 2.0, Effects::default()), tile).unwrap();
    let s = plant.advance_to(0.5).unwrap();
    assert_eq!(s.len(), 5, "five 100 ms cycles in 0.5 s");
    for (k, w) in s.windows(2).enumerate() {
        assert!((w[1].time_s - w[0].time_s - 0.1).abs() < 1e-9, "cycle {k}");
        assert_eq!(w[1].sequence, w[0].sequence + 1);
    }
    assert_eq!(s[4].frequency_hz, 10.0);
    assert!(plant.apply(Setpoint::VibrationHz(25.0)).is_err());
    assert!(plant.apply(Setpoint::SpeedKmh(f64::NAN)).is_err());
    assert_eq!(
        plant.setpoints().frequency_hz,
        10.0,
        "rejected values change nothing"
    );
    plant.apply(Setpoint::VibrationHz(14.5)).unwrap();
    let s = plant.advance_to(0.7).unwrap();
    let last = s.last().unwrap();
    assert_eq!(last.frequency_setpoint_hz, 14.5);
    // The motor lags (0.4 s): after 0.2 s it is on its way, not there.
    assert!(
        last.frequency_hz > 10.5 && last.frequency_hz < 14.0,
        "{}",
        last.frequency_hz
    );
    assert_eq!(
        last.vibration_state,
        dem_core::plant::VibrationState::Ramping
    );
}

#[test]
fn body_and_measurement_effects_act_after_the_dem() {
    let spec = small_spec();
    let tile = FreshSoil::generate(&spec).unwrap();
    let effects = Effects {
        rolling_resistance: Some(RollingResistance {
            coefficient: 0.1,
            wheel_load_n: 30_000.0,
        }),
        measurement: MeasurementEffects {
            offset_n: 1000.0,
            ..MeasurementEffects::default()
        },
        ..Effects::default()
    };
    let mut a = Plant::new(
        config(spec.clone(), 10.0, 2.0, Effects::default()),
        tile.clone(),
    )
    .unwrap();
    let mut b = Plant::new(config(spec, 10.0, 2.0, effects), tile).unwrap();
    let sa = a.advance_to(0.3).unwrap();
    let sb = b.advance_to(0.3).unwrap();
    // Same DEM (same tile and seed, deterministic engine), hitch + 3 kN, PLC + 1 kN more.
    assert!((b.hitch_force() - a.hitch_force() - 3000.0).abs() < 1e-6);
    let d = sb.last().unwrap().draught_n - sa.last().unwrap().draught_n;
    assert!((d - 4000.0).abs() <= 10.0, "{d}");
}

#[test]
fn dimers_glue_touching_pairs_and_hold_through_the_window() {
    let mut spec = small_spec();
    spec.dimer_fraction = Some(0.8);
    let tile = FreshSoil::generate(&spec).unwrap();
    let n = tile.particles.len();
    let pairs = tile.bonds.len();
    // Touching free neighbours run out before every grain is paired; most are.
    assert!(
        pairs * 2 <= (0.8 * n as f64).round() as usize + 1 && pairs * 2 >= n / 2,
        "{pairs} dimers of {n} grains"
    );
    let by_id = |id: u64| tile.particles.iter().find(|p| p.id == id).unwrap();
    let mut seen = std::collections::HashSet::new();
    for &(a, b) in &tile.bonds {
        assert!(seen.insert(a) && seen.insert(b), "a grain in two dimers");
        let (pa, pb) = (by_id(a), by_id(b));
        // Touching directly, not through the tile's periodic edges.
        let gap = (pa.pos - pb.pos).norm() - pa.radius - pb.radius;
        assert!(gap < 0.05 * pa.radius.min(pb.radius), "gap {gap}");
    }
    // The same tile with another seed pairs other grains.
    let mut other = spec.clone();
    other.seed += 1;
    assert_ne!(FreshSoil::generate(&other).unwrap().bonds, tile.bonds);

    let motion = ShovelMotion::steady(spec.mechanism, 4.0 / 3.6, 10.0);
    let mut strip = DiggingStrip::new(&spec, tile, motion).unwrap();
    let dt0 = strip.simulation().dt();
    while strip.time() < 0.5 {
        strip.step().unwrap();
    }
    let sim = strip.simulation();
    let (intact, broken) = sim.bond_counts();
    assert_eq!(broken, 0, "the glue never breaks");
    assert!(intact > 0, "window copies carry their dimers");
    assert!(dt0 > 1e-4, "the glue must not shorten the time step: {dt0}");
}

#[test]
fn trimers_grow_from_dimers_by_a_touching_grain_and_are_refused_without_them() {
    let mut spec = small_spec();
    spec.dimer_fraction = Some(0.8);
    let dimers = FreshSoil::generate(&spec).unwrap();
    let (singles0, dimers0, trimers0) = dimers.clumps();
    assert_eq!(trimers0, 0);
    assert_eq!(singles0 + 2 * dimers0, dimers.particles.len());
    spec.trimer_share = Some(0.5);
    let tile = FreshSoil::generate(&spec).unwrap();
    let (singles, pairs, trimers) = tile.clumps();
    // The same packing and dimers (same seed), then a free grain glued to some of them:
    // as many as asked or as free touching grains allow, never more.
    assert_eq!(tile.particles.len(), dimers.particles.len());
    assert_eq!(tile.bonds[..dimers.bonds.len()], dimers.bonds[..]);
    assert_eq!(tile.bonds.len(), dimers.bonds.len() + trimers);
    assert!(
        trimers > 0 && trimers <= (0.5 * dimers0 as f64).round() as usize,
        "{trimers}"
    );
    assert_eq!((pairs + trimers, singles + trimers), (dimers0, singles0));
    let by_id = |id: u64| tile.particles.iter().find(|p| p.id == id).unwrap();
    let mut degree = std::collections::HashMap::new();
    for &(a, b) in &tile.bonds {
        *degree.entry(a).or_insert(0) += 1;
        *degree.entry(b).or_insert(0) += 1;
        let (pa, pb) = (by_id(a), by_id(b));
        let gap = (pa.pos - pb.pos).norm() - pa.radius - pb.radius;
        assert!(gap < 0.05 * pa.radius.min(pb.radius), "gap {gap}");
    }
    // Chains: the middle grain of a trimer holds two bonds, no grain more.
    assert_eq!(degree.values().filter(|&&d| d == 2).count(), trimers);
    assert!(degree.values().all(|&d| d <= 2));

    spec.dimer_fraction = None;
    let e = spec.validate().unwrap_err().to_string();
    assert!(
        e.contains("trimer_share") && e.contains("dimer_fraction"),
        "{e}"
    );
    spec.dimer_fraction = Some(0.8);
    spec.trimer_share = Some(1.5);
    assert!(spec
        .validate()
        .unwrap_err()
        .to_string()
        .contains("trimer_share"));
}

/// A sandy-loam strip with plants every 0.3 m (denser than the field, so a short run sees
/// several), shallow so that it runs quickly.
fn crop_spec() -> DiggingSpec {
    let mut s = shallow("sandy-loam");
    s.ahead = 0.15;
    s.crop = Some(StripCrop {
        spacing: [0.3, 0.3],
        tuber_depth: 0.1,
        ..Preset::Twin.crop()
    });
    s
}

#[test]
fn crop_plants_enter_bonded_at_their_density_clear_of_the_soil() {
    let spec = crop_spec();
    let crop = spec.crop.clone().unwrap();
    let width = spec.strip_width();
    // The default strip (0.2 m, two tine pitches) would hold a plant next to its own image.
    assert!(width >= 2.0 * crop.reach() + 0.02, "{width}");
    assert!(
        (width / 0.1 - (width / 0.1).round()).abs() < 1e-9,
        "whole tine pitches"
    );
    let mut narrow = spec.clone();
    narrow.strip_width = Some(0.2);
    let err = narrow.validate().unwrap_err().to_string();
    assert!(
        err.contains("periodic image") && err.contains("--strip-width"),
        "{err}"
    );
    let mut clay = spec.clone();
    clay.soil = "clay".into();
    clay.crop = spec.crop.clone();
    let clay_tile = FreshSoil::generate(&small_spec()).unwrap();
    let motion = ShovelMotion::steady(spec.mechanism, 4.0 / 3.6, 10.0);
    clay.strip_width = Some(clay_tile.width);
    clay.crop.as_mut().unwrap().plant.root_length = 0.02;
    let err = DiggingStrip::new(&clay, clay_tile, motion)
        .expect_err("clay has no crop materials")
        .to_string();
    assert!(err.contains("tuber") && err.contains("sandy loam"), "{err}");

    let tile = FreshSoil::generate(&spec).unwrap();
    let mut plain = spec.clone();
    plain.crop = None;
    plain.strip_width = Some(width);
    let dt_plain = DiggingStrip::new(&plain, tile.clone(), motion)
        .unwrap()
        .simulation()
        .dt();
    let mut strip = DiggingStrip::new(&spec, tile, motion).unwrap();
    // The plants set the step, even before one is in the window; the twin's coarse plant
    // costs at most 4x (the field's plant: 23x, its stem's Rayleigh time).
    assert!(
        strip.dt() < 0.9 * dt_plain && strip.dt() > dt_plain / 4.0,
        "{} vs {dt_plain}",
        strip.dt()
    );
    let plant = |mats| crop.plant.build(Default::default(), 0.0, mats, 0);
    let m0 = dem_core::crop::CropMaterials {
        tuber: 0,
        root: 0,
        stem: 0,
    };
    let (per_plant, bonds_per_plant) = (plant(m0).particles.len(), plant(m0).bonds.len());
    let placed0 = strip.plants_placed();
    let mut checked = 0;
    let plant_volume: f64 = plant(m0)
        .particles
        .iter()
        .map(|m| 4.0 / 3.0 * std::f64::consts::PI * m.radius.powi(3))
        .sum();
    while checked < 2 && strip.time() < 0.6 {
        let before = strip.plants_placed();
        let (taken0, displaced0) = strip.crop_cavity_kg();
        strip.step().unwrap();
        if strip.plants_placed() == before {
            continue;
        }
        assert_eq!(strip.plants_placed(), before + 1, "one plant per 0.3 m");
        checked += 1;
        // The cavity books: the soil the plant's volume displaces, and the (larger) soil taken.
        let (taken, displaced) = strip.crop_cavity_kg();
        let expect = plant_volume * strip.fresh_bulk_density();
        assert!(
            ((displaced - displaced0) - expect).abs() < 1e-9 * expect,
            "{} vs {expect}",
            displaced - displaced0
        );
        assert!(taken - taken0 > 0.5 * expect, "{} kg taken", taken - taken0);
        eprintln!(
            "plant {}: {:.3} kg of soil taken for {:.3} kg displaced",
            strip.plants_placed(),
            taken - taken0,
            displaced - displaced0
        );
        // The newest ids are the plant's: all of its members, and nothing else new after them.
        let sim = strip.simulation();
        let p = &sim.particles;
        let mut by_id: Vec<usize> = (0..p.len()).collect();
        by_id.sort_by_key(|&i| std::cmp::Reverse(p.id[i]));
        let soil = p.material[by_id[per_plant]];
        let members = &by_id[..per_plant];
        assert!(
            members.iter().all(|&m| p.material[m] != soil),
            "the newest particles are the plant's"
        );
        let (intact, _) = sim.bond_counts();
        assert!(intact >= bonds_per_plant, "{intact} bonds");
        // The soil in its way was taken out.
        for &m in members {
            for i in 0..p.len() {
                if p.material[i] != soil {
                    continue;
                }
                let mut d = p.pos[i] - p.pos[m];
                d.y -= width * (d.y / width).round();
                assert!(
                    d.norm() > 0.95 * (p.radius[i] + p.radius[m]),
                    "grain {i} inside the new plant's member {m}"
                );
            }
        }
        // At its row's x, wholly ahead of the tool.
        let xs: Vec<f64> = members.iter().map(|&m| p.pos[m].x).collect();
        let (x_lo, x_hi) = xs
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        let row = crop.row_spacing(width);
        let x_mid = 0.5 * (x_lo + x_hi);
        let k = (x_mid / row - 0.5).round();
        assert!(
            (x_mid - (k + 0.5) * row).abs() < 0.05,
            "plant at x {x_mid}, rows every {row}"
        );
        assert!(x_lo > strip.edge_x() + 0.02, "plant under the tool");
        // It stays in place until the tool comes: placement injected no energy. (It drops into
        // the cavity of the grains taken out, a few mm, and its light roots rattle there at
        // under 1 m/s; a placement that overlapped the soil or the tool threw members at
        // 3–360 m/s.)
        let ids: Vec<u64> = members.iter().map(|&m| p.id[m]).collect();
        let start: Vec<_> = members.iter().map(|&m| p.pos[m]).collect();
        for _ in 0..300 {
            if strip.edge_x() > x_lo - 0.15 || strip.plants_placed() > before + 1 {
                break;
            }
            strip.step().unwrap();
        }
        let p = &strip.simulation().particles;
        for (id, x0) in ids.iter().zip(&start) {
            let i = p.id.iter().position(|q| q == id).expect("member kept");
            let mut d = p.pos[i] - x0;
            d.y -= width * (d.y / width).round();
            assert!(
                d.norm() < 0.02 && p.vel[i].norm() < 1.5,
                "member {id} moved {:.4} m, at {:.3} m/s",
                d.norm(),
                p.vel[i].norm()
            );
        }
    }
    assert_eq!(
        checked,
        2,
        "plants placed {placed0} -> {}",
        strip.plants_placed()
    );
}

#[test]
fn exchanges_lay_fresh_soil_without_flinging_grains() {
    // The sandy loam's stiff, cohesionless contacts made every seam clash visible: grains of
    // a new tile copy overlapping the relaxed soil face (or pushed by the end wall) shot out
    // at 8–16 m/s, 0.2 m ahead of the tool. The tool moves at 1.1 m/s and vibrates at 0.4 m/s.
    let spec = shallow("sandy-loam");
    let tile = FreshSoil::generate(&spec).unwrap();
    let motion = ShovelMotion::steady(spec.mechanism, 4.0 / 3.6, 10.0);
    let mut strip = DiggingStrip::new(&spec, tile, motion).unwrap();
    // Away from the tool, where only the exchanges act (at the tines' tips a squeezed grain
    // can briefly reach a few m/s).
    let mut fastest: f64 = 0.0;
    while strip.time() < 0.8 {
        strip.step().unwrap();
        let edge = strip.edge_x();
        let p = &strip.simulation().particles;
        for (x, v) in p.pos.iter().zip(&p.vel) {
            if x.x > edge + 0.1 {
                fastest = fastest.max(v.norm());
            }
        }
    }
    assert!(strip.exchanges().0 >= 3, "{:?}", strip.exchanges());
    assert!(
        fastest < 4.0,
        "a grain ahead of the tool reached {fastest:.1} m/s"
    );
}

#[test]
fn plants_in_a_soil_of_dimers_take_out_whole_dimers() {
    // A plant removes the grains in its way; a removed grain's dimer glue must go with it
    // (a bond to a missing grain is an error at build and at exchange).
    let mut spec = crop_spec();
    spec.dimer_fraction = Some(0.8);
    let tile = FreshSoil::generate(&spec).unwrap();
    assert!(!tile.bonds.is_empty());
    let motion = ShovelMotion::steady(spec.mechanism, 4.0 / 3.6, 10.0);
    let mut strip = DiggingStrip::new(&spec, tile, motion).unwrap();
    let placed = strip.plants_placed();
    while strip.plants_placed() < placed + 1 && strip.time() < 0.4 {
        strip.step().unwrap();
    }
    assert!(strip.plants_placed() > placed, "no plant placed in 0.4 s");
    assert!(strip.simulation().bond_counts().0 > 0);
}

#[test]
fn the_compaction_lid_lets_go_of_the_sandy_loam_before_it_is_taken_away() {
    // The twin's sandy-loam tile springs back under the lid: after the old fixed 0.05 s lift
    // the lid still carried 600-2 900 N (3-17x the tile's weight), and parking it then flung
    // the top grains at 4 m/s (seed 16 blew up). The lid now lifts until the bed lets go.
    let spec = DiggingSpec {
        seed: 16,
        ..Preset::Twin.digging_spec("sandy-loam", ShovelSpec::fork())
    };
    let (bin, law, table) = FreshSoil::bin_spec(&spec).unwrap();
    let bin = bin.generate(law, &table).unwrap();
    assert_eq!(
        bin.lid_load_at_release_n, 0.0,
        "lid taken away while pressed"
    );
    assert!(bin.bulk_density > 1350.0, "{} kg/m³", bin.bulk_density);
}

#[test]
fn softer_contacts_lengthen_the_step_as_one_over_root_scale_and_bad_scales_are_refused() {
    // The clay twin with its dimers: Rayleigh, hysteretic and glue bounds all soften together.
    let mut spec = small_spec();
    spec.dimer_fraction = Some(0.8);
    let dt_at = |k: f64| {
        let mut s = spec.clone();
        s.stiffness_scale = k;
        let tile = FreshSoil::generate(&s).unwrap();
        let motion = ShovelMotion::steady(s.mechanism, 2.0 / 3.6, 10.0);
        DiggingStrip::new(&s, tile, motion)
            .unwrap()
            .simulation()
            .dt()
    };
    let (stiff, soft) = (dt_at(1.0), dt_at(0.25));
    assert!(
        (soft / stiff - 2.0).abs() < 0.02,
        "a quarter of the stiffness gave {soft:.4e} s against {stiff:.4e} s"
    );
    let (set, _) = DiggingSpec {
        stiffness_scale: 0.5,
        ..spec.clone()
    }
    .materials()
    .unwrap();
    let (base, _) = spec.materials().unwrap();
    for (a, b) in set.materials.iter().zip(&base.materials) {
        assert_eq!(a.youngs_modulus, 0.5 * b.youngs_modulus, "{}", a.name);
        assert_eq!(a.yield_strength, 0.5 * b.yield_strength, "{}", a.name);
    }
    for bad in [0.0, -1.0, 1.5, f64::NAN] {
        let s = DiggingSpec {
            stiffness_scale: bad,
            ..DiggingSpec::default()
        };
        let err = s.validate().unwrap_err().to_string();
        assert!(err.contains("stiffness_scale"), "{bad}: {err}");
    }
}

#[test]
fn a_radius_spread_that_is_not_low_to_high_is_refused_by_name() {
    for bad in [
        [1.2, 0.8],
        [0.0, 1.0],
        [f64::NAN, 1.0],
        [0.8, f64::INFINITY],
    ] {
        let spec = DiggingSpec {
            radius_scale: bad,
            ..DiggingSpec::default()
        };
        let err = spec.validate().unwrap_err().to_string();
        assert!(err.contains("radius_scale"), "{bad:?}: {err}");
    }
    let ok = DiggingSpec {
        radius_scale: [1.0, 1.0],
        ..DiggingSpec::default()
    };
    ok.validate().unwrap();
}

#[test]
fn a_steady_run_warms_up_until_the_draught_settles_or_its_longest_travel() {
    let spec = small_spec();
    let tile = FreshSoil::generate(&spec).unwrap();
    let fixed = SteadyOptions {
        max_warmup_travel_m: 0.0,
        window_travel_m: 0.4,
        min_window_s: 0.5,
        min_warmup_s: 0.5,
        ..SteadyOptions::default()
    };
    let r = run_steady(
        config(spec.clone(), 10.0, 4.0, Effects::default()),
        tile.clone(),
        &fixed,
    )
    .unwrap();
    assert!(r.settled && r.warmup_blocks_n.is_empty() && r.settle_change.is_nan());
    assert!(
        (r.warmup_travel_m - fixed.durations(4.0).0 * 4.0 / 3.6).abs() < 0.01,
        "{}",
        r.warmup_travel_m
    );
    // A tolerance no draught meets: the warm-up runs to its longest travel, in whole blocks.
    let strict = SteadyOptions {
        max_warmup_travel_m: 2.6,
        settle_block_m: 0.4,
        min_settle_block_s: 0.3,
        settle_blocks: 4,
        settle_tolerance: 1e-9,
        ..fixed
    };
    let s = run_steady(
        config(spec.clone(), 10.0, 4.0, Effects::default()),
        tile.clone(),
        &strict,
    )
    .unwrap();
    assert!(!s.settled, "{s:?}");
    assert_eq!(s.warmup_blocks_n.len(), 4, "{:?}", s.warmup_blocks_n);
    assert!(
        (s.warmup_travel_m - 2.6).abs() < 0.05,
        "{}",
        s.warmup_travel_m
    );
    assert!(s.warmup_blocks_n.iter().all(|b| b.is_finite() && *b > 0.0));
    let c = settle_change(&s.warmup_blocks_n, 4).unwrap();
    assert_eq!(c, s.settle_change);
    // A tolerance any draught meets: settled at the first test, after `settle_blocks` blocks.
    let loose = SteadyOptions {
        settle_tolerance: 10.0,
        ..strict
    };
    let l = run_steady(config(spec, 10.0, 4.0, Effects::default()), tile, &loose).unwrap();
    assert!(l.settled && l.warmup_blocks_n.len() == 4, "{l:?}");
    // The same packing and physics up to the first test: the blocks agree to the bit.
    assert_eq!(l.warmup_blocks_n, s.warmup_blocks_n);
}

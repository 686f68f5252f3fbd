//! `twin gap`: the sim-to-real gap diagnosis (issue 8). `twin gap FIELD` diagnoses field data
//! against the cached twin runs; `twin gap sweep` builds that cache with the DEM;
//! `twin gap validate` runs the withheld-effect proof suite.

use crate::gap::cache::{self, CacheConfig, CachedRun, Levels, RunCache, RunKind, RunSpec};
use crate::gap::field;
use crate::plant_setup::{build_tile, PlantArgs, CALIBRATED_AMPLITUDE_M};
use anyhow::{Context, Result};
use dem_core::plant::effects::{DepthOffset, FrictionReduction, SoilStrength};
use dem_core::plant::steady::{run_steady, SteadyOptions};
use dem_core::plant::{PlcConfig, Preset, Setpoints};
use std::path::PathBuf;

/// Arguments of `twin gap`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct GapArgs {
    #[command(subcommand)]
    pub sub: Option<GapSub>,
    #[command(flatten)]
    pub diagnose: DiagnoseArgs,
}

/// Subcommands of `twin gap`.
// Parsed once per process: the size of the largest variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(clap::Subcommand, Debug)]
pub enum GapSub {
    /// Build the DEM run cache (`data/gap/<set>.json`) at the field's operating points.
    Sweep(SweepArgs),
    /// Withheld-effect proof suite on the cached emulators; prints the scores.
    Validate(ValidateArgs),
}

/// Arguments of the diagnosis proper.
#[derive(clap::Args, Debug)]
pub struct DiagnoseArgs {
    /// Field CSV (frequency_hz, speed_kmh, draught_n[, drawbar_kw][, kind]; kind = dig
    /// (default), standstill or tow).
    pub field: Option<PathBuf>,
    /// Twin run cache to diagnose against.
    #[arg(long, default_value = "data/gap/twin.json")]
    pub sim: PathBuf,
    /// Held-out blocks: frequency, speed or both.
    #[arg(long, default_value = "both")]
    pub holdout: String,
    /// Output: markdown or json (on stdout; files go to --out).
    #[arg(long, default_value = "markdown")]
    pub format: String,
    /// Directory for the report (`<stem>.md`, `<stem>.json`, SVG plots).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Assumed repeatability of a field steady mean, fraction of draught (1 SD).
    #[arg(long, default_value_t = 0.02)]
    pub field_noise: f64,
    /// Assumed model-form level discrepancy of the twin, fraction of its draught (1 SD,
    /// common to all points): a level gap within it is not attributed to an effect.
    #[arg(long, default_value_t = 0.0)]
    pub level_sd: f64,
    /// Re-run the DEM with the chosen effect at the held-out points (shrinkage check).
    #[arg(long)]
    pub rerun: bool,
}

/// Arguments of `twin gap sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Which set: twin (the diagnosed configuration), truth (another seed and particle size,
    /// the proof suite's "field"), check (emulator check runs) or all.
    #[arg(long, default_value = "all")]
    pub set: String,
    /// Field CSV whose operating points are swept.
    #[arg(long, default_value = "data/field/clay_training.csv")]
    pub field: PathBuf,
    /// Cache directory.
    #[arg(long, default_value = "data/gap")]
    pub out: PathBuf,
    /// Travel averaged over per run, m.
    #[arg(long, default_value_t = 0.8)]
    pub window: f64,
    /// Longest warm-up per run, m (see `twin predict --max-warmup`): each run warms up
    /// until its draught settles, as in `twin predict`; 0 is the fixed 1 m of before.
    #[arg(long, default_value_t = SteadyOptions::default().max_warmup_travel_m)]
    pub max_warmup: f64,
    /// Plan only: list the runs still missing.
    #[arg(long)]
    pub dry_run: bool,
    #[command(flatten)]
    pub plant: PlantArgs,
}

/// Arguments of `twin gap validate`.
#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    /// Trials per case.
    #[arg(long, default_value_t = 40)]
    pub trials: usize,
    /// Random seed of the suite.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Twin cache (diagnosed).
    #[arg(long, default_value = "data/gap/twin.json")]
    pub sim: PathBuf,
    /// Truth cache (the "field" generator: another seed and particle size).
    #[arg(long, default_value = "data/gap/truth.json")]
    pub truth: PathBuf,
    /// Output: text, confusion (text plus confusion tables) or json (with every trial).
    #[arg(long, default_value = "text")]
    pub format: String,
    /// Give every synthetic campaign a standstill row and a tow row at 2 km/h (shovel
    /// lifted), as field CSVs can with the `kind` column.
    #[arg(long)]
    pub aux_rows: bool,
    /// The diagnoser's model-form level SD (see `twin gap --level-sd`).
    #[arg(long, default_value_t = 0.0)]
    pub level_sd: f64,
}

/// Seed offset and base radius of the truth set: another packing and a 10 % larger grain,
/// so the proof suite never diagnoses its own model (no inverse crime).
const TRUTH_SEED_OFFSET: u64 = 100;
const TRUTH_BASE_RADIUS_M: f64 = 0.022;

/// `twin gap ...`.
pub fn run(a: GapArgs) -> Result<()> {
    match a.sub {
        Some(GapSub::Sweep(s)) => sweep(s),
        Some(GapSub::Validate(v)) => crate::gap::validate::run_cli(&v),
        None => crate::gap::report::run_cli(&a.diagnose),
    }
}

struct SetPlan {
    name: &'static str,
    description: &'static str,
    seed: u64,
    base_radius: Option<f64>,
    specs: Vec<RunSpec>,
}

fn sweep(a: SweepArgs) -> Result<()> {
    // Each set fixes its own grains (the truth set is coarser on purpose), and the cache
    // records only the base radius: a grain flag would be overridden or leave the cache
    // describing other grains than it holds.
    if a.plant.base_radius.is_some() || a.plant.radius_spread.is_some() {
        anyhow::bail!(
            "twin gap sweep sets the grains of its twin and truth sets itself: drop \
             --base-radius and --radius-spread (they are for twin run and twin predict)"
        );
    }
    // Standstill and tow rows need no DEM run: the shovel is lifted.
    let pts: Vec<(f64, f64)> = field::read_field(&a.field)?
        .iter()
        .filter(|p| !p.kind.is_aux())
        .map(|p| (p.frequency_hz, p.speed_kmh))
        .collect();
    let amp = a.plant.amplitude.unwrap_or(CALIBRATED_AMPLITUDE_M);
    let twin_lv = Levels {
        strength_scale: 1.3,
        depth_offset_m: 0.03,
        friction_reduction: 0.4,
        extra_seeds: 1,
        extra_sensitivity_seeds: 1,
    };
    let truth_lv = Levels {
        strength_scale: 1.4,
        depth_offset_m: 0.04,
        friction_reduction: 0.35,
        extra_seeds: 1,
        extra_sensitivity_seeds: 1,
    };
    let mut sets = Vec::new();
    let want = |s: &str| a.set == "all" || a.set == s;
    if !["all", "twin", "truth", "check"].contains(&a.set.as_str()) {
        anyhow::bail!("unknown set '{}': use twin, truth, check or all", a.set);
    }
    if want("twin") {
        sets.push(SetPlan {
            name: "twin",
            description: "the diagnosed twin: baseline (2 seeds) and DEM sensitivity runs",
            seed: a.plant.seed,
            base_radius: None,
            specs: cache::plan(&pts, a.plant.seed, amp, &twin_lv),
        });
    }
    if want("truth") {
        sets.push(SetPlan {
            name: "truth",
            description: "proof-suite 'field' generator: another seed and a 22 mm base radius",
            seed: a.plant.seed + TRUTH_SEED_OFFSET,
            base_radius: Some(TRUTH_BASE_RADIUS_M),
            specs: cache::plan(&pts, a.plant.seed + TRUTH_SEED_OFFSET, amp, &truth_lv),
        });
    }
    if want("check") {
        // Intermediate magnitudes at two points, to measure the emulator's error.
        let mut specs = Vec::new();
        for &(f, v) in &[(9.75, 1.0), (12.5, 2.0)] {
            for (kind, m) in [
                (RunKind::Strength, 1.15),
                (RunKind::Depth, 0.015),
                (RunKind::Friction, 0.2),
            ] {
                specs.push(RunSpec {
                    kind,
                    magnitude: m,
                    seed: a.plant.seed,
                    frequency_hz: f,
                    speed_kmh: v,
                });
            }
        }
        sets.push(SetPlan {
            name: "check",
            description: "emulator check: the twin at intermediate effect magnitudes",
            seed: a.plant.seed,
            base_radius: None,
            specs,
        });
    }
    for s in sets {
        run_set(&a, amp, s)?;
    }
    Ok(())
}

fn run_set(a: &SweepArgs, amp: f64, s: SetPlan) -> Result<()> {
    let preset = Preset::from_name(&a.plant.preset)?;
    let base_radius = s.base_radius.unwrap_or_else(|| {
        preset
            .digging_spec(&a.plant.soil, a.plant.shovel_spec().unwrap_or_default())
            .base_radius
    });
    let config = CacheConfig {
        soil: a.plant.soil.clone(),
        shovel: a.plant.shovel.clone(),
        depth_m: a.plant.depth,
        preset: a.plant.preset.clone(),
        seed: s.seed,
        amplitude_m: amp,
        hysteretic_damping: a.plant.hysteretic_damping,
        cohesion_scale: a.plant.cohesion_scale,
        restitution_floor: a.plant.restitution_floor,
        base_radius_m: base_radius,
        window_travel_m: a.window,
        max_warmup_travel_m: a.max_warmup,
        kinematics: cache::KINEMATICS_VERSION,
        soil_shape: cache::soil_shape_of(&a.plant)?,
    };
    let path = a.out.join(format!("{}.json", s.name));
    let mut c = match RunCache::load(&path) {
        Ok(c) if c.config == config => c,
        Ok(_) => {
            tracing::warn!("{}: configuration changed, starting afresh", path.display());
            fresh(&s, &config)
        }
        Err(_) => fresh(&s, &config),
    };
    let todo: Vec<RunSpec> = s
        .specs
        .iter()
        .filter(|sp| !c.runs.iter().any(|r| r.matches(sp)))
        .copied()
        .collect();
    tracing::info!(
        "set {}: {} runs planned, {} to do",
        s.name,
        s.specs.len(),
        todo.len()
    );
    if a.dry_run {
        for t in &todo {
            println!(
                "{} {:?} {} seed {} at {} Hz {} km/h",
                s.name, t.kind, t.magnitude, t.seed, t.frequency_hz, t.speed_kmh
            );
        }
        return Ok(());
    }
    let opts = SteadyOptions {
        window_travel_m: a.window,
        max_warmup_travel_m: a.max_warmup,
        ..SteadyOptions::default()
    };
    opts.validate()?;
    for (k, sp) in todo.iter().enumerate() {
        let t0 = std::time::Instant::now();
        let mut pa = a.plant.clone();
        pa.seed = sp.seed;
        pa.effects = None;
        let set = Setpoints {
            frequency_hz: sp.frequency_hz,
            speed_kmh: sp.speed_kmh,
        }
        .validate()?;
        let mut cfg = pa.config(set, PlcConfig::default())?;
        cfg.digging.base_radius = base_radius;
        match sp.kind {
            RunKind::Base => {}
            RunKind::Strength => {
                cfg.effects.soil_strength = Some(SoilStrength {
                    scale: sp.magnitude,
                })
            }
            RunKind::Depth => {
                cfg.effects.depth_offset = Some(DepthOffset {
                    offset_m: sp.magnitude,
                })
            }
            RunKind::Friction => {
                cfg.effects.friction_reduction = Some(FrictionReduction {
                    max_reduction: sp.magnitude,
                })
            }
        }
        cfg.validate()?;
        let tile = build_tile(&cfg)?;
        let r = run_steady(cfg, tile, &opts).context("DEM run")?;
        let run = CachedRun {
            kind: sp.kind,
            magnitude: sp.magnitude,
            seed: sp.seed,
            frequency_hz: sp.frequency_hz,
            speed_kmh: sp.speed_kmh,
            plc_draught_n: r.plc_draught_n,
            tool_draught_n: r.draught_n,
            draught_se_n: r.draught_se_n,
            vertical_n: r.vertical_n,
            bulk_density_fresh: r.bulk_density_fresh,
            sim_time_s: r.sim_time_s,
            wall_s: t0.elapsed().as_secs_f64(),
        };
        tracing::info!(
            "{} [{}/{}] {:?} {} seed {} at {} Hz {} km/h: PLC draught {:.0} N ({:.0} s wall)",
            s.name,
            k + 1,
            todo.len(),
            sp.kind,
            sp.magnitude,
            sp.seed,
            sp.frequency_hz,
            sp.speed_kmh,
            run.plc_draught_n,
            run.wall_s
        );
        c.runs.push(run);
        c.save(&path)?;
    }
    Ok(())
}

fn fresh(s: &SetPlan, config: &CacheConfig) -> RunCache {
    RunCache {
        schema: cache::SCHEMA,
        set: s.name.to_string(),
        description: s.description.to_string(),
        config: config.clone(),
        runs: Vec::new(),
    }
}

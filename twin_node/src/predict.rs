//! `twin predict`: steady-state draught, vertical force and drawbar power at one operating
//! point, with their spread over soil-packing seeds.

use crate::plant_setup::{build_tile, PlantArgs};
use anyhow::Result;
use dem_core::plant::steady::{run_steady, SteadyOptions, SteadyResult};
use dem_core::plant::{PlcConfig, Setpoints};
use serde::Serialize;

/// Arguments of `twin predict`.
#[derive(clap::Args, Debug)]
pub struct PredictArgs {
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Vibration frequency, Hz (0 = off).
    #[arg(long)]
    pub frequency: f64,
    /// Forward speed, km/h.
    #[arg(long)]
    pub speed: f64,
    /// Number of packing seeds (seed, seed+1, ...); the spread is over seeds.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// Travel averaged over per seed, m (`twin calibrate-field` averages over 1.2 m: pass
    /// `--window 1.2` to reproduce its cached runs).
    #[arg(long, default_value_t = 0.8)]
    pub window: f64,
    /// Shortest travel before the window, m: the soil ahead of the tool builds up over it.
    #[arg(long, default_value_t = SteadyOptions::default().warmup_travel_m)]
    pub warmup: f64,
    /// Longest travel before the window, m: past `--warmup` the run goes on until the
    /// draught has no trend over the last 2.4 m (within 5 %), or this travel. At or below
    /// `--warmup` the warm-up is fixed at `--warmup` (how the gap caches were made).
    #[arg(long, default_value_t = SteadyOptions::default().max_warmup_travel_m)]
    pub max_warmup: f64,
    /// The settling test's tolerance: the largest relative change between the halves of the
    /// last 2.4 m that counts as settled.
    #[arg(long, default_value_t = SteadyOptions::default().settle_tolerance)]
    pub settle_tolerance: f64,
    /// Output: text or json.
    #[arg(long, default_value = "text")]
    pub format: String,
}

/// Mean and sample standard deviation over seeds.
#[derive(Debug, Serialize, Clone, Copy)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (NaN for one seed).
    pub sd: f64,
}

fn spread(x: &[f64]) -> Spread {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let sd = if x.len() > 1 {
        (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    Spread { mean, sd }
}

/// The prediction at one operating point.
#[derive(Debug, Serialize)]
pub struct Prediction {
    /// Soil.
    pub soil: String,
    /// Shovel.
    pub shovel: String,
    /// Preset.
    pub preset: String,
    /// Depth, m.
    pub depth_m: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Draught at the hitch, N.
    pub draught_n: Spread,
    /// Vertical tool force, N.
    pub vertical_n: Spread,
    /// Drawbar power, kW.
    pub drawbar_kw: Spread,
    /// Soil translocation to the rear, kg/s.
    pub translocation_kg_s: Spread,
    /// The crop's part of it, kg/s (0 without `--crop`).
    pub crop_translocation_kg_s: Spread,
    /// Bulk density behind the tool, kg/m³.
    pub bulk_density_behind: Spread,
    /// Per-seed results.
    pub runs: Vec<SteadyResult>,
    /// Wall time, s.
    pub wall_s: f64,
}

/// The steady-run options of `twin predict`'s flags, each checked under its flag's name.
pub fn steady_options(
    window: f64,
    warmup: f64,
    max_warmup: f64,
    settle_tolerance: f64,
) -> Result<SteadyOptions> {
    for (flag, m) in [("--warmup", warmup), ("--max-warmup", max_warmup)] {
        if !(m.is_finite() && m >= 0.0) {
            anyhow::bail!("{flag} {m} m is not a travel: give a finite distance >= 0 m");
        }
    }
    if !(window.is_finite() && window > 0.0) {
        anyhow::bail!("--window {window} m is not a travel: give a finite distance > 0 m");
    }
    let opts = SteadyOptions {
        window_travel_m: window,
        warmup_travel_m: warmup,
        max_warmup_travel_m: max_warmup,
        settle_tolerance,
        ..SteadyOptions::default()
    };
    if let Err(e) = opts.validate() {
        anyhow::bail!("{e} (--settle-tolerance wants a fraction > 0, e.g. 0.05)");
    }
    Ok(opts)
}

/// Runs the prediction (used by `twin predict` and the calibration).
pub fn predict(
    plant: &PlantArgs,
    frequency: f64,
    speed: f64,
    seeds: u64,
    opts: &SteadyOptions,
) -> Result<Prediction> {
    let t0 = std::time::Instant::now();
    let sp = Setpoints {
        frequency_hz: frequency,
        speed_kmh: speed,
    }
    .validate()?;
    let mut runs = Vec::new();
    for k in 0..seeds.max(1) {
        let mut p = plant.clone();
        p.seed = plant.seed + k;
        let cfg = p.config(sp, PlcConfig::default())?;
        let tile = build_tile(&cfg)?;
        let r = run_steady(cfg, tile, opts)?;
        tracing::info!(
            "seed {}: draught {:.0} N ± {:.0} (block SE), {:.1} s simulated, warm-up {:.1} m{}",
            p.seed,
            r.hitch_n,
            r.draught_se_n,
            r.sim_time_s,
            r.warmup_travel_m,
            if r.settled { "" } else { " (not settled)" }
        );
        if !r.settled {
            if r.settle_change.is_finite() {
                tracing::warn!(
                    "seed {}: the draught still changed by {:+.1} % over the last settling \
                     blocks at the longest warm-up ({} m): raise --max-warmup for a steady mean",
                    p.seed,
                    100.0 * r.settle_change,
                    opts.max_warmup_travel_m
                );
            } else {
                // Too short a cap for the test to compare anything: say so, not "NaN %".
                tracing::warn!(
                    "seed {}: the longest warm-up ({} m) ended after {} settling blocks, fewer \
                     than the {} the settling test compares, so the draught was never tested: \
                     raise --max-warmup for a steady mean",
                    p.seed,
                    opts.max_warmup_travel_m,
                    r.warmup_blocks_n.len(),
                    opts.settle_blocks
                );
            }
        }
        runs.push(r);
    }
    let pick = |f: fn(&SteadyResult) -> f64| spread(&runs.iter().map(f).collect::<Vec<_>>());
    Ok(Prediction {
        soil: plant.soil.clone(),
        shovel: plant.shovel.clone(),
        preset: plant.preset.clone(),
        depth_m: plant.depth,
        frequency_hz: frequency,
        speed_kmh: speed,
        draught_n: pick(|r| r.hitch_n),
        vertical_n: pick(|r| r.vertical_n),
        drawbar_kw: pick(|r| r.drawbar_kw),
        translocation_kg_s: pick(|r| r.translocation_kg_s),
        crop_translocation_kg_s: pick(|r| r.crop_translocation_kg_s),
        bulk_density_behind: pick(|r| r.bulk_density_behind),
        wall_s: t0.elapsed().as_secs_f64(),
        runs,
    })
}

/// `twin predict`.
pub fn run(a: PredictArgs) -> Result<()> {
    let opts = steady_options(a.window, a.warmup, a.max_warmup, a.settle_tolerance)?;
    let p = predict(&a.plant, a.frequency, a.speed, a.seeds, &opts)?;
    match a.format.as_str() {
        "json" => println!("{}", serde_json::to_string_pretty(&p)?),
        "text" => {
            let pm = |s: Spread, d: usize| {
                if s.sd.is_nan() {
                    format!("{:.*}", d, s.mean)
                } else {
                    format!("{:.*} ± {:.*}", d, s.mean, d, s.sd)
                }
            };
            println!(
                "{} / {} shovel / {} preset, depth {} m, {} Hz, {} km/h, {} seed(s):",
                p.soil, p.shovel, p.preset, p.depth_m, p.frequency_hz, p.speed_kmh, a.seeds
            );
            println!("  draught         {} N", pm(p.draught_n, 0));
            println!("  vertical force  {} N", pm(p.vertical_n, 0));
            println!("  drawbar power   {} kW", pm(p.drawbar_kw, 2));
            println!("  translocation   {} kg/s", pm(p.translocation_kg_s, 1));
            if a.plant.crop {
                let plants: u64 = p.runs.iter().map(|r| r.plants).sum();
                println!(
                    "  of it crop      {} kg/s ({plants} plants in {} run(s))",
                    pm(p.crop_translocation_kg_s, 2),
                    p.runs.len()
                );
                let taken: f64 = p.runs.iter().map(|r| r.crop_soil_taken_kg).sum();
                let displaced: f64 = p.runs.iter().map(|r| r.crop_soil_displaced_kg).sum();
                if plants > 0 {
                    // Coarse grains around thin roots: far more soil goes than the plant
                    // displaces, which loosens the soil around it.
                    println!(
                        "  soil taken out  {:.2} kg per plant for the {:.2} kg its volume displaces",
                        taken / plants as f64,
                        displaced / plants as f64
                    );
                }
            }
            println!("  density behind  {} kg/m³", pm(p.bulk_density_behind, 0));
            let unsettled = p.runs.iter().filter(|r| !r.settled).count();
            let warm: Vec<String> = p
                .runs
                .iter()
                .map(|r| format!("{:.1}", r.warmup_travel_m))
                .collect();
            println!(
                "  warm-up         {} m{}",
                warm.join(", "),
                if unsettled > 0 {
                    format!(" ({unsettled} run(s) not settled: raise --max-warmup)")
                } else {
                    String::new()
                }
            );
            println!("  ({:.0} s wall)", p.wall_s);
        }
        other => anyhow::bail!("unknown format '{other}': use text or json"),
    }
    Ok(())
}

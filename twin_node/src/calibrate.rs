//! `twin calibrate`: the field study's calibration workflow. An angle-of-repose rig
//! (hollow-cylinder lift) runs over an experimental design of contact parameters, a quadratic
//! response surface is fitted with ANOVA, and the parameters that reach the target angle are
//! found, checked by one more rig run, and written as a material set with a report.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use dem_core::contact::CohesionModel;
use dem_core::material::{PairCoefficients, PairEntry};
use dem_core::repose::{CylinderLift, LiftResult};
use dem_core::rsm::{self, Design, Factor, Goal, Model, OptimalOptions, OptimizeOptions};
use dem_core::soils::MaterialSet;
use indicatif::{ProgressBar, ProgressStyle};
use plotters::prelude::*;
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
enum DesignKind {
    BoxBehnken,
    IOptimal,
    DOptimal,
    FaceCentred,
}

/// Options of `twin calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// Soil material set to calibrate (sandy-loam or clay).
    #[arg(long, default_value = "sandy-loam")]
    soil: String,
    /// Start from this material-set file instead of the shipped `--soil` set (e.g. the
    /// `calibrated_material.toml` of an earlier calibration).
    #[arg(long)]
    material: Option<PathBuf>,
    /// Experimental design (the study: I-optimal for sandy loam, Box–Behnken for clay).
    #[arg(long, value_enum, default_value_t = DesignKind::BoxBehnken)]
    design: DesignKind,
    /// A factor as NAME=LOW:HIGH (repeat). Names: friction, rolling_friction, restitution,
    /// wall_friction (soil–steel μ), wall_cohesion (soil–steel multiple of the law's
    /// cohesion), surface_energy (JKR, J/m²), cohesion_energy_density (linear cohesion, J/m³).
    #[arg(long = "factor", value_parser = parse_factor)]
    factors: Vec<(String, f64, f64)>,
    /// Target angle of repose, degrees (the study measured 29.85°).
    #[arg(long, default_value_t = 29.85)]
    target: f64,
    /// Centre points added to Box–Behnken and face-centred designs.
    #[arg(long, default_value_t = 3)]
    centre_points: usize,
    /// Runs of an optimal design (default: model terms + 5).
    #[arg(long)]
    runs: Option<usize>,
    /// The rig.
    #[command(flatten)]
    rig: RigArgs,
    /// Random seed of the fills and of optimal designs.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output directory (default `out/calibrate-<soil>`).
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// The cylinder-lift rig's size, shared by `twin calibrate` and `twin repose`.
#[derive(Args, Debug, Clone)]
pub struct RigArgs {
    /// Particles in the rig. Heaps of a few hundred grains of 10 mm come out flatter than
    /// large ones (600 grains in a 0.08 m tube: 17.6° where 2000 in 0.15 m give ~26°), and
    /// 300 are too few to measure: calibrate at the default, test the workflow on less.
    #[arg(long, default_value_t = 2000)]
    particles: usize,
    /// Base particle radius, m (radii 0.5–1.5 of it). The default is the grain size of the
    /// soil bins and digging strips: the test must run at the size the soil is used at (at
    /// 3 mm the sandy loam's JKR pull-off is ~24 grain weights and the fill stands as a column).
    #[arg(long, default_value_t = 0.01)]
    base_radius: f64,
    /// Tube radius, m.
    #[arg(long, default_value_t = 0.15)]
    tube_radius: f64,
    /// Lift speed, m/s.
    #[arg(long, default_value_t = 0.05)]
    lift_speed: f64,
}

impl RigArgs {
    fn rig(&self, seed: u64) -> CylinderLift {
        CylinderLift {
            cylinder_radius: self.tube_radius,
            cylinder_height: 4.0 * self.tube_radius,
            lift_speed: self.lift_speed,
            particles: self.particles,
            radius: dem_core::packing::RadiusDistribution::Scaled {
                base: self.base_radius,
                scale: [0.5, 1.5],
            },
            seed,
            ..CylinderLift::default()
        }
    }
}

/// The fill seed of each run. Every run fills the tube alike (common random numbers: the
/// differences between runs are the parameters' doing), except replicates: a repeated point
/// with the same fill would repeat its angle exactly and report zero pure error, so the k-th
/// replicate of a point gets `seed + k`.
fn fill_seeds(runs: &[Vec<f64>], seed: u64) -> Vec<u64> {
    runs.iter()
        .enumerate()
        .map(|(i, x)| seed + runs[..i].iter().filter(|y| *y == x).count() as u64)
        .collect()
}

/// A run's factor values to four decimals, joined by `sep`.
fn natural_list(x: &[f64], sep: &str) -> String {
    x.iter()
        .map(|v| format!("{v:.4}"))
        .collect::<Vec<_>>()
        .join(sep)
}

fn parse_factor(s: &str) -> Result<(String, f64, f64), String> {
    let (name, range) = s.split_once('=').ok_or_else(|| {
        format!("factor '{s}' must look like NAME=LOW:HIGH, e.g. friction=0.3:0.6")
    })?;
    let (lo, hi) = range
        .split_once(':')
        .ok_or_else(|| format!("factor '{s}': range must be LOW:HIGH"))?;
    let (lo, hi) = (number("factor", s, lo)?, number("factor", s, hi)?);
    if hi <= lo {
        return Err(format!("factor '{s}': need LOW < HIGH"));
    }
    Ok((name.trim().to_string(), lo, hi))
}

/// A finite number from `t`, a part of the `what` argument `whole`.
fn number(what: &str, whole: &str, t: &str) -> Result<f64, String> {
    let v: f64 = t
        .trim()
        .parse()
        .map_err(|_| format!("{what} '{whole}': '{t}' is not a number"))?;
    if !v.is_finite() {
        return Err(format!("{what} '{whole}': '{t}' must be finite"));
    }
    Ok(v)
}

/// Sets one named parameter in the material set.
fn apply(set: &mut MaterialSet, name: &str, value: f64) -> Result<()> {
    match (name, &mut set.contact.cohesion) {
        ("surface_energy", CohesionModel::Jkr(j)) => {
            j.surface_energy = value;
            return Ok(());
        }
        ("cohesion_energy_density", CohesionModel::Linear(c)) => {
            c.energy_density = value;
            return Ok(());
        }
        ("wall_cohesion", _) => {
            let mut found = false;
            for e in set.pairs.iter_mut().filter(|e| {
                let m = &e.materials;
                (m[0] == "soil" && m[1] == "steel") || (m[0] == "steel" && m[1] == "soil")
            }) {
                e.coefficients.cohesion_scale = value;
                found = true;
            }
            if !found {
                bail!("material set '{}' has no soil–steel pair entry for wall_cohesion", set.name);
            }
            return Ok(());
        }
        ("surface_energy", _) => bail!("factor surface_energy needs a JKR material set (sandy-loam); '{}' has none", set.name),
        ("cohesion_energy_density", _) => bail!("factor cohesion_energy_density needs a linear-cohesion material set (clay); '{}' has none", set.name),
        _ => {}
    }
    let mut pair = |a: &str, b: &str, f: &dyn Fn(&mut PairCoefficients)| -> Result<()> {
        let entry = set.pairs.iter_mut().find(|e| {
            (e.materials[0] == a && e.materials[1] == b)
                || (e.materials[0] == b && e.materials[1] == a)
        });
        match entry {
            Some(e) => f(&mut e.coefficients),
            None => bail!("material set '{}' has no {a}–{b} pair entry", set.name),
        }
        Ok(())
    };
    match name {
        "friction" => pair("soil", "soil", &|c| c.friction = value),
        "rolling_friction" => pair("soil", "soil", &|c| c.rolling_friction = value),
        "restitution" => pair("soil", "soil", &|c| c.restitution = value),
        "wall_friction" => pair("soil", "steel", &|c| c.friction = value),
        _ => bail!(
            "unknown factor '{name}': use friction, rolling_friction, restitution, wall_friction, wall_cohesion (soil–steel multiple of the law's cohesion), surface_energy (JKR) or cohesion_energy_density (linear cohesion)"
        ),
    }
}

#[derive(Serialize)]
struct RunRecord {
    run: usize,
    natural: Vec<f64>,
    /// Fill seed: the design's seed, plus k for the k-th replicate of a point.
    seed: u64,
    angle_deg: f64,
    spread_deg: f64,
    height_m: f64,
}

/// Entry point of `twin calibrate`.
pub fn run(mut a: CalibrateArgs) -> Result<()> {
    let base = soil_set(&a.soil, a.material.as_deref())?;
    // Outputs are named after the set calibrated, which a --material file names.
    a.soil = base.name.clone();
    let factors_spec = if a.factors.is_empty() {
        vec![
            ("friction".to_string(), 0.3, 0.6),
            ("rolling_friction".to_string(), 0.05, 0.3),
            ("wall_friction".to_string(), 0.3, 0.6),
        ]
    } else {
        a.factors.clone()
    };
    for (n, lo, _) in &factors_spec {
        apply(&mut base.clone(), n, *lo)?;
    }
    let factors: Vec<Factor> = factors_spec
        .iter()
        .map(|(n, lo, hi)| Factor::new(n, *lo, *hi))
        .collect::<rsm::Result<_>>()?;
    let k = factors.len();
    let model = Model::quadratic(k)?;
    let design = match a.design {
        DesignKind::BoxBehnken => Design::box_behnken(factors.clone(), a.centre_points)?,
        DesignKind::FaceCentred => Design::face_centred_ccd(factors.clone(), a.centre_points)?,
        DesignKind::IOptimal | DesignKind::DOptimal => {
            let opts = OptimalOptions {
                criterion: if a.design == DesignKind::IOptimal {
                    rsm::Criterion::I
                } else {
                    rsm::Criterion::D
                },
                seed: a.seed,
                ..OptimalOptions::default()
            };
            Design::optimal(
                factors.clone(),
                &model,
                a.runs.unwrap_or(model.n_terms() + 5),
                &opts,
            )?
            .design
        }
    };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("calibrate-{}", a.soil)));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let rig = a.rig.rig(a.seed);
    let runs = design.natural_runs();
    let seeds = fill_seeds(&runs, a.seed);
    tracing::info!(
        "{} runs of the cylinder-lift rig ({} particles each) over {k} factors",
        runs.len(),
        a.rig.particles
    );
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(runs.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} rig runs, eta {eta}")
            .expect("static template"),
    );
    let t0 = std::time::Instant::now();
    let results: Vec<Result<LiftResult>> = runs
        .par_iter()
        .zip(&seeds)
        .map(|(x, &seed)| {
            let r = run_rig(&base, &factors_spec, x, &a.rig.rig(seed));
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut records = Vec::new();
    let mut kept = Vec::new();
    let mut dropped = Vec::new();
    for (i, (x, r)) in runs.iter().zip(results).enumerate() {
        // A run whose heap cannot be measured (too flat for the rig at low friction) is left
        // out rather than discarding the whole design's rig time.
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                let why = format!("run {} at {}: {e:#}", i + 1, natural_list(x, ", "));
                tracing::warn!("rig {why}; left out of the fit");
                dropped.push(why);
                continue;
            }
        };
        kept.push(design.runs()[i].clone());
        records.push(RunRecord {
            run: i + 1,
            natural: x.clone(),
            seed: seeds[i],
            angle_deg: r.angle.angle_deg,
            spread_deg: r.angle.spread_deg,
            height_m: r.angle.height_m,
        });
    }
    let rig_time = t0.elapsed().as_secs_f64();
    if kept.len() <= model.n_terms() {
        bail!(
            "only {} of {} rig runs could be measured, fewer than the quadratic model's {} terms + 1:\n  {}\nuse a larger rig (--particles, --tube-radius) or narrower factor ranges",
            kept.len(),
            runs.len(),
            model.n_terms(),
            dropped.join("\n  ")
        );
    }
    let design = Design::new(design.factors().to_vec(), kept)?;
    let y: Vec<f64> = records.iter().map(|r| r.angle_deg).collect();
    let fit = rsm::fit(&design, &model, &y)?;
    let optimum = fit
        .surface
        .optimize(Goal::Target(a.target), &OptimizeOptions::default())?;
    let check = run_rig(&base, &factors_spec, &optimum.natural, &rig)?;
    let mut calibrated = base.clone();
    for ((n, _, _), v) in factors_spec.iter().zip(&optimum.natural) {
        apply(&mut calibrated, n, *v)?;
    }
    calibrated.name = format!("{}-calibrated", base.name);
    std::fs::write(out.join("calibrated_material.toml"), format!("# Calibrated by `twin calibrate` toward an angle of repose of {:.2}°; rig check gave {:.2}°.\n{}", a.target, check.angle.angle_deg, calibrated.to_toml()))?;
    let mut csv = csv::Writer::from_path(out.join("design.csv"))?;
    let mut header: Vec<String> = vec!["run".into()];
    header.extend(factors_spec.iter().map(|f| f.0.clone()));
    header.extend([
        "seed".into(),
        "angle_deg".into(),
        "spread_deg".into(),
        "height_m".into(),
    ]);
    csv.write_record(&header)?;
    for r in &records {
        let mut row = vec![r.run.to_string()];
        row.extend(r.natural.iter().map(|v| format!("{v:.6}")));
        row.extend([
            r.seed.to_string(),
            format!("{:.4}", r.angle_deg),
            format!("{:.4}", r.spread_deg),
            format!("{:.5}", r.height_m),
        ]);
        csv.write_record(&row)?;
    }
    csv.flush()?;
    let svg = out.join("response_surface.svg");
    if k >= 2 {
        plot_surface(
            &fit.surface,
            &optimum.natural,
            &factors_spec,
            a.target,
            &svg,
        )?;
    }
    let report = report(
        &a,
        &factors_spec,
        &design,
        &records,
        &fit,
        &optimum,
        &check,
        rig_time,
        k >= 2,
        &dropped,
    );
    std::fs::write(out.join("report.md"), &report)?;
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "soil": a.soil, "design": a.design, "target_deg": a.target, "runs": records,
            "r_squared": fit.stats.r_squared, "adj_r_squared": fit.stats.adj_r_squared, "pred_r_squared": fit.stats.pred_r_squared,
            "optimum": factors_spec.iter().map(|f| f.0.clone()).zip(optimum.natural.iter().copied()).collect::<Vec<_>>(),
            "predicted_deg": optimum.prediction, "check_deg": check.angle.angle_deg, "check_spread_deg": check.angle.spread_deg,
            "rig_seconds": rig_time,
        }))? + "\n",
    )?;
    println!(
        "calibrated {}: {} rig runs in {rig_time:.0} s; R² {:.3}, predicted R² {}",
        a.soil,
        records.len(),
        fit.stats.r_squared.unwrap_or(f64::NAN),
        fit.stats
            .pred_r_squared
            .map_or("n/a".into(), |v| format!("{v:.3}"))
    );
    for ((n, _, _), v) in factors_spec.iter().zip(&optimum.natural) {
        println!("  {n} = {v:.4}");
    }
    println!(
        "  predicted angle {:.2}°, rig check {:.2}° ± {:.2}° (target {:.2}°)",
        optimum.prediction, check.angle.angle_deg, check.angle.spread_deg, a.target
    );
    println!("report: {}", out.join("report.md").display());
    Ok(())
}

/// The shipped set `soil`, or the material-set file `material` when one is given.
fn soil_set(soil: &str, material: Option<&std::path::Path>) -> Result<MaterialSet> {
    let Some(path) = material else {
        return Ok(MaterialSet::builtin(soil)?);
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the material file {}", path.display()))?;
    let set = MaterialSet::from_toml(&text).with_context(|| {
        format!(
            "{} is not a material set (write one with `twin calibrate`, or start from dem_core/materials/)",
            path.display()
        )
    })?;
    set.table()
        .with_context(|| format!("the materials of {}", path.display()))?;
    Ok(set)
}

fn run_rig(
    base: &MaterialSet,
    spec: &[(String, f64, f64)],
    x: &[f64],
    rig: &CylinderLift,
) -> Result<LiftResult> {
    let settings: Vec<(String, f64)> = spec
        .iter()
        .map(|f| f.0.clone())
        .zip(x.iter().copied())
        .collect();
    rig_on(&configured(base, &settings)?, rig)
}

/// A copy of `base` with the named parameters set.
fn configured(base: &MaterialSet, settings: &[(String, f64)]) -> Result<MaterialSet> {
    let mut set = base.clone();
    for (n, v) in settings {
        apply(&mut set, n, *v)?;
    }
    Ok(set)
}

/// The rig run with the soil and steel of `set`.
fn rig_on(set: &MaterialSet, rig: &CylinderLift) -> Result<LiftResult> {
    let soil = set.materials[set.index("soil").context("material set has no 'soil'")?].clone();
    let steel = set.materials[set.index("steel").context("material set has no 'steel'")?].clone();
    let pairs: Vec<PairEntry> = set
        .pairs
        .iter()
        .filter(|p| p.materials.iter().all(|m| m == "soil" || m == "steel"))
        .cloned()
        .collect();
    Ok(rig.run(set.contact, soil, steel, &pairs)?)
}

fn plot_surface(
    surface: &rsm::ResponseSurface,
    held: &[f64],
    spec: &[(String, f64, f64)],
    target: f64,
    path: &std::path::Path,
) -> Result<()> {
    let g = surface.surface_grid(0, 1, Some(held), 41, 41)?;
    let (zmin, zmax) =
        g.z.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
                (a.min(*z), b.max(*z))
            });
    let root = SVGBackend::new(path, (720, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Angle of repose (°), other factors at the optimum; target {target:.2}° (black)"
            ),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(g.x[0]..g.x[g.x.len() - 1], g.y[0]..g.y[g.y.len() - 1])?;
    chart
        .configure_mesh()
        .x_desc(spec[0].0.as_str())
        .y_desc(spec[1].0.as_str())
        .draw()?;
    let (dx, dy) = (g.x[1] - g.x[0], g.y[1] - g.y[0]);
    chart.draw_series(
        (0..g.x.len())
            .flat_map(|i| (0..g.y.len()).map(move |j| (i, j)))
            .map(|(i, j)| {
                let z = g.z[(i, j)];
                let t = if zmax > zmin {
                    (z - zmin) / (zmax - zmin)
                } else {
                    0.5
                };
                let color = ViridisRGB::get_color(t);
                Rectangle::new(
                    [
                        (g.x[i] - dx / 2.0, g.y[j] - dy / 2.0),
                        (g.x[i] + dx / 2.0, g.y[j] + dy / 2.0),
                    ],
                    color.filled(),
                )
            }),
    )?;
    // Cells where the surface crosses the target: the target contour.
    chart.draw_series(
        (0..g.x.len() - 1)
            .flat_map(|i| (0..g.y.len() - 1).map(move |j| (i, j)))
            .filter_map(|(i, j)| {
                let c = [
                    g.z[(i, j)],
                    g.z[(i + 1, j)],
                    g.z[(i, j + 1)],
                    g.z[(i + 1, j + 1)],
                ];
                let (lo, hi) = c
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
                        (a.min(*z), b.max(*z))
                    });
                (lo <= target && hi >= target)
                    .then(|| Circle::new((g.x[i] + dx / 2.0, g.y[j] + dy / 2.0), 2, BLACK.filled()))
            }),
    )?;
    chart.draw_series(std::iter::once(Cross::new(
        (held[0], held[1]),
        8,
        RED.stroke_width(3),
    )))?;
    root.present()?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn report(
    a: &CalibrateArgs,
    spec: &[(String, f64, f64)],
    design: &Design,
    runs: &[RunRecord],
    fit: &rsm::Fit,
    opt: &rsm::Optimum,
    check: &LiftResult,
    secs: f64,
    plot: bool,
    dropped: &[String],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Angle-of-repose calibration: {}\n", a.soil);
    let _ = writeln!(s, "Rig: hollow cylinder r = {} m lifted at {} m/s, {} particles (radius {} m × 0.5–1.5), angle measured in 8 azimuthal sectors (95th-percentile surface, flank fit over 20–80 % of the toe radius).", a.rig.tube_radius, a.rig.lift_speed, a.rig.particles, a.rig.base_radius);
    let _ = writeln!(s, "Design: {:?}, {} runs over {} factors; quadratic model; {:.0} s of rig time on this machine.\n", a.design, design.n_runs(), spec.len(), secs);
    let _ = writeln!(s, "## Runs\n");
    let _ = writeln!(
        s,
        "| run | {} | fill seed | angle (°) | sector spread (°) |",
        spec.iter()
            .map(|f| f.0.as_str())
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(s, "|{}", "---|".repeat(spec.len() + 4));
    for r in runs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.2} | {:.2} |",
            r.run,
            natural_list(&r.natural, " | "),
            r.seed,
            r.angle_deg,
            r.spread_deg
        );
    }
    if !dropped.is_empty() {
        let _ = writeln!(
            s,
            "\nLeft out of the fit (no measurable heap):\n\n- {}",
            dropped.join("\n- ")
        );
    }
    let _ = writeln!(s, "\n## ANOVA (partial sums of squares)\n");
    let _ = writeln!(
        s,
        "| source | SS | df | MS | F | p |\n|---|---|---|---|---|---|"
    );
    let fmt = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.4}"));
    let rows = std::iter::once(&fit.anova.model)
        .chain(fit.anova.terms.iter())
        .chain(std::iter::once(&fit.anova.residual))
        .chain(fit.anova.lack_of_fit.iter())
        .chain(fit.anova.pure_error.iter())
        .chain(std::iter::once(&fit.anova.total));
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {:.4} | {} | {} | {} | {} |",
            r.source,
            r.sum_sq,
            r.df,
            fmt(r.mean_sq),
            fmt(r.f_value),
            fmt(r.p_value)
        );
    }
    let st = &fit.stats;
    let _ = writeln!(s, "\nR² = {}, adjusted R² = {}, predicted R² = {}, adequate precision = {}, std. dev. = {} °\n", fmt(st.r_squared), fmt(st.adj_r_squared), fmt(st.pred_r_squared), fmt(st.adeq_precision), fmt(st.std_dev));
    let _ = writeln!(
        s,
        "## Coefficients (coded units)\n\n| term | estimate | std. error | p |\n|---|---|---|---|"
    );
    for c in &fit.coefficients {
        let _ = writeln!(
            s,
            "| {} | {:.4} | {} | {} |",
            c.label,
            c.estimate,
            fmt(c.std_error),
            fmt(c.p_value)
        );
    }
    let _ = writeln!(s, "\n## Optimum toward {:.2}°\n", a.target);
    for ((n, lo, hi), v) in spec.iter().zip(&opt.natural) {
        let _ = writeln!(s, "- {n} = {v:.4} (range {lo}–{hi})");
    }
    let _ = writeln!(s, "- predicted angle {:.2}°; **rig check at the optimum: {:.2}°** (one run, fill seed {}, sector spread {:.2}°)\n", opt.prediction, check.angle.angle_deg, a.seed, check.angle.spread_deg);
    let _ = writeln!(s, "One fill's angle varies from the next by a few degrees: check the calibrated set over several fills with `twin repose --material calibrated_material.toml --seeds 8`.\n");
    let _ = writeln!(s, "Angle of repose cannot identify restitution and many (μ, μ_r) pairs give the same angle: pair this test with a second one (shear box, penetration) before trusting both values.\n");
    if plot {
        let _ = writeln!(s, "![response surface](response_surface.svg)\n");
    }
    let _ = writeln!(
        s,
        "The calibrated set is `calibrated_material.toml`; the runs are in `design.csv`."
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replicates_fill_the_tube_with_their_own_seed() {
        let runs = vec![
            vec![0.0, 0.1],
            vec![0.5, 0.2],
            vec![0.5, 0.2],
            vec![1.0, 0.3],
            vec![0.5, 0.2],
        ];
        assert_eq!(fill_seeds(&runs, 7), vec![7, 7, 8, 7, 9]);
    }

    #[test]
    fn factors_parse_and_set_the_named_parameter() {
        assert_eq!(
            parse_factor("friction=0.3:0.6").unwrap(),
            ("friction".into(), 0.3, 0.6)
        );
        assert!(parse_factor("friction=0.6:0.3").is_err());
        assert!(parse_factor("friction")
            .unwrap_err()
            .contains("NAME=LOW:HIGH"));
        let mut s = MaterialSet::builtin("sandy-loam").unwrap();
        apply(&mut s, "friction", 0.5).unwrap();
        apply(&mut s, "surface_energy", 4.0).unwrap();
        let t = s.table().unwrap();
        let soil = t.id("soil").unwrap();
        assert_eq!(t.pair(soil, soil).friction, 0.5);
        assert!(matches!(s.contact.cohesion, CohesionModel::Jkr(j) if j.surface_energy == 4.0));
        assert!(apply(&mut s, "cohesion_energy_density", 1.0)
            .unwrap_err()
            .to_string()
            .contains("linear-cohesion"));
        let mut c = MaterialSet::builtin("clay").unwrap();
        apply(&mut c, "cohesion_energy_density", 1.5e4).unwrap();
        assert!(
            matches!(c.contact.cohesion, CohesionModel::Linear(l) if l.energy_density == 1.5e4)
        );
        assert!(apply(&mut c, "nonsense", 1.0)
            .unwrap_err()
            .to_string()
            .contains("unknown factor"));
    }
}

/// Options of `twin repose`.
#[derive(Args, Debug)]
pub struct ReposeArgs {
    /// Soil material set (sandy-loam or clay), at its shipped parameters unless `--set`.
    #[arg(long, default_value = "sandy-loam")]
    soil: String,
    /// A material-set file instead of the shipped `--soil` set, e.g. the
    /// `calibrated_material.toml` that `twin calibrate` wrote, to check it over several fills.
    #[arg(long)]
    material: Option<PathBuf>,
    /// A parameter as NAME=VALUE (repeat), with the factor names of `twin calibrate`.
    #[arg(long = "set", value_parser = parse_setting)]
    settings: Vec<(String, f64)>,
    /// Fills (seeds 1..=N), run in parallel; the angle is their mean.
    #[arg(long, default_value_t = 4)]
    seeds: u64,
    /// The rig.
    #[command(flatten)]
    rig: RigArgs,
    /// Measured angle to compare with, degrees (the study's sandy loam: 29.85°).
    #[arg(long, default_value_t = 29.85)]
    target: f64,
    /// Output: text or one JSON object.
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    format: String,
}

fn parse_setting(s: &str) -> Result<(String, f64), String> {
    let (name, v) = s
        .split_once('=')
        .ok_or_else(|| format!("setting '{s}' must look like NAME=VALUE, e.g. wall_cohesion=0"))?;
    Ok((name.trim().to_string(), number("setting", s, v)?))
}

/// Per-seed and pooled angles of `twin repose`.
#[derive(Serialize)]
struct ReposeReport {
    soil: String,
    settings: Vec<(String, f64)>,
    particles: usize,
    base_radius_m: f64,
    tube_radius_m: f64,
    seeds: Vec<SeedAngle>,
    mean_deg: f64,
    /// Standard deviation over seeds.
    sd_deg: f64,
    /// Standard error of the mean over seeds.
    se_deg: f64,
    target_deg: f64,
    wall_s: f64,
}

#[derive(Serialize)]
struct SeedAngle {
    seed: u64,
    angle_deg: f64,
    sector_spread_deg: f64,
    height_m: f64,
    toe_radius_m: f64,
}

/// Entry point of `twin repose`: the angle-of-repose rig at fixed parameters over several
/// fills, so that one parameter set's angle is known with its seed-to-seed uncertainty.
pub fn repose(a: ReposeArgs) -> Result<()> {
    if a.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let base = soil_set(&a.soil, a.material.as_deref())?;
    // Fail on a bad name or value before minutes of rig time.
    let set = configured(&base, &a.settings)?;
    set.table()?;
    let t0 = std::time::Instant::now();
    let runs: Vec<Result<LiftResult>> = (1..=a.seeds)
        .into_par_iter()
        .map(|seed| rig_on(&set, &a.rig.rig(seed)))
        .collect();
    let mut seeds = Vec::new();
    for (seed, r) in (1..=a.seeds).zip(runs) {
        let r = r.with_context(|| format!("rig run with seed {seed}"))?;
        seeds.push(SeedAngle {
            seed,
            angle_deg: r.angle.angle_deg,
            sector_spread_deg: r.angle.spread_deg,
            height_m: r.angle.height_m,
            toe_radius_m: r.angle.toe_radius_m,
        });
    }
    let n = seeds.len() as f64;
    let mean = seeds.iter().map(|s| s.angle_deg).sum::<f64>() / n;
    let sd = if seeds.len() > 1 {
        (seeds
            .iter()
            .map(|s| (s.angle_deg - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0))
            .sqrt()
    } else {
        f64::NAN
    };
    let rep = ReposeReport {
        soil: base.name.clone(),
        settings: a.settings.clone(),
        particles: a.rig.particles,
        base_radius_m: a.rig.base_radius,
        tube_radius_m: a.rig.tube_radius,
        seeds,
        mean_deg: mean,
        sd_deg: sd,
        se_deg: sd / n.sqrt(),
        target_deg: a.target,
        wall_s: t0.elapsed().as_secs_f64(),
    };
    if a.format == "json" {
        println!("{}", serde_json::to_string(&rep)?);
        return Ok(());
    }
    println!(
        "angle of repose, {} ({}), {} particles of {} m base radius, tube radius {} m:",
        rep.soil,
        if rep.settings.is_empty() {
            "shipped parameters".to_string()
        } else {
            rep.settings
                .iter()
                .map(|(n, v)| format!("{n}={v}"))
                .collect::<Vec<_>>()
                .join(", ")
        },
        rep.particles,
        rep.base_radius_m,
        rep.tube_radius_m
    );
    for s in &rep.seeds {
        println!(
            "  seed {}: {:.2}° (sectors ±{:.2}°), heap height {:.3} m, toe radius {:.3} m",
            s.seed, s.angle_deg, s.sector_spread_deg, s.height_m, s.toe_radius_m
        );
    }
    println!(
        "  mean {:.2}° ± {:.2}° (SE over {} seeds; SD {:.2}°); measured {:.2}°: difference {:+.2}° ({} s)",
        rep.mean_deg,
        rep.se_deg,
        rep.seeds.len(),
        rep.sd_deg,
        rep.target_deg,
        rep.mean_deg - rep.target_deg,
        rep.wall_s.round()
    );
    Ok(())
}

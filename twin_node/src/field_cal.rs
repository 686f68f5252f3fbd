//! `twin calibrate-field`: calibrates the clay twin against steady-state field draught with
//! two free parameters, by a DEM-run emulator (metamodel-based calibration).
//!
//! # Free parameters and why only these
//! * **Vibration amplitude** A at the cutting edge: not reported by the study; it sets the
//!   velocity ratio 2πfA/v and with it how much vibration lowers draught.
//! * **Cohesion scale** s: the coarse-graining rule keeps cohesive *stress* but not the
//!   cohesive Bond number (it falls as 1/k for k-times larger grains, `contact::scaling`),
//!   so a coarse preset's bulk strength is below the fine soil's by a factor that depends on
//!   the preset; s restores it. It is a property of the preset, not of the soil.
//!
//! Everything else is the study's published parameter set (including its hysteretic damping
//! factor 0.5, which carries the speed dependence).
//!
//! # Method
//! 1. DEM runs (`twin predict` physics) on a 2³ × 3 factorial: A × s × frequency at the
//!    corners of the field grid × the field's three speeds (cached as JSON in `--runs`;
//!    `--speed-levels 2` gives the 2⁴ corners of before).
//! 2. Emulator: ln F regressed on A, ln s, f, ln v, their two-factor interactions and, with
//!    three speeds, (ln v)²: at a large amplitude and cohesion scale the settled twin's speed
//!    response is convex (`docs/calibration/warm-up.md`), which two speeds cannot show.
//! 3. Inside the design box (no extrapolation): at each s, the A that fits the shape of the
//!    response (the spread of ln(F_twin/F_field) about its mean, so the level does not count);
//!    then the s whose A fits the level (mean relative error) best; leave-one-frequency-out
//!    and leave-one-speed-out refits.
//! 4. `--verify`: DEM runs at every training point with the calibrated (A, s).

use crate::plant_setup::PlantArgs;
use crate::predict::predict;
use anyhow::{bail, Context, Result};
use nalgebra::{DMatrix, DVector};
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Default amplitude range of the design, m.
const AMPLITUDE_RANGE: &str = "0.006:0.015";
/// Default cohesion-scale range of the design.
const COHESION_SCALE_RANGE: &str = "2:8";

/// Arguments of `twin calibrate-field`.
#[derive(clap::Args, Debug)]
pub struct FieldCalArgs {
    /// Field CSV (frequency_hz, speed_kmh, draught_n, ...; `#` comments).
    #[arg(default_value = "data/field/clay_training.csv")]
    pub field: PathBuf,
    /// Amplitude range of the design, m (LOW:HIGH); the default stays inside what the
    /// harvester spec calls plausible (a few mm to about 15 mm).
    #[arg(long, default_value = AMPLITUDE_RANGE)]
    pub amplitude: String,
    /// Cohesion-scale range of the design (LOW:HIGH).
    #[arg(long, default_value = COHESION_SCALE_RANGE)]
    pub cohesion_scale: String,
    /// Directory caching the DEM runs.
    #[arg(long, default_value = "docs/calibration/runs")]
    pub runs: PathBuf,
    /// Report directory.
    #[arg(long, default_value = "docs/calibration")]
    pub out: PathBuf,
    /// Also run the DEM at every training point with the calibrated parameters.
    #[arg(long)]
    pub verify: bool,
    /// Preset.
    #[arg(long, default_value = "twin")]
    pub preset: String,
    /// Fraction of the grains glued into dimers (see `twin predict --dimers`); cached runs
    /// carry it in their names.
    #[arg(long)]
    pub dimers: Option<f64>,
    /// Fresh-soil tile length, m (see `twin predict --tile-length`).
    #[arg(long)]
    pub tile_length: Option<f64>,
    /// Soil packings (seeds 1..=N) averaged at every design and verifying point; a single
    /// packing's draught is 10–30 % off the mean of many.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=16))]
    pub seeds: u64,
    /// Longest warm-up of each run, m (see `twin predict --max-warmup`); runs settled this
    /// way carry `-settleM` in their names, and 0 reads the fixed-1 m runs of before.
    #[arg(long, default_value_t = dem_core::plant::steady::SteadyOptions::default().max_warmup_travel_m)]
    pub max_warmup: f64,
    /// Travel averaged over per run, m: three fresh-soil tiles, since a settled clay draught
    /// still wanders by about 7 % from one 0.4 m block to the next. `twin predict --window`
    /// with the same value (and `--max-warmup`) reproduces a cached run.
    #[arg(long, default_value_t = CALIBRATION_WINDOW_M)]
    pub window: f64,
    /// Speed levels of the design: 3 (the field's lowest, middle and highest speed, and a
    /// curved speed response in the emulator) or 2 (lowest and highest).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub speed_levels: u8,
    /// Never run the DEM: a run missing from `--runs` is an error naming it (regenerates the
    /// report from the cache).
    #[arg(long)]
    pub cached_only: bool,
}

/// Travel averaged over per run of the fixed-1 m calibrations of before, m: their cache names
/// carry no window.
const FIXED_WARMUP_WINDOW_M: f64 = 0.6;

/// Default travel averaged over per calibration run, m.
pub const CALIBRATION_WINDOW_M: f64 = 1.2;

/// The soil's particle shape and tile: what the design holds fixed besides the preset.
#[derive(Clone, Copy, Debug, Default)]
struct Shape {
    dimers: Option<f64>,
    tile_length: Option<f64>,
}

impl Shape {
    /// Part of a cache file name; empty for the default shape (old caches stay valid).
    fn tag(&self) -> String {
        let mut t = String::new();
        if let Some(d) = self.dimers {
            t += &format!("-d{d:.2}");
        }
        if let Some(l) = self.tile_length {
            t += &format!("-L{l:.2}");
        }
        t
    }
}

#[derive(Clone, Copy, Debug)]
struct FieldPoint {
    f: f64,
    v: f64,
    draught: f64,
}

/// One cached DEM run.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct Run {
    amplitude: f64,
    scale: f64,
    f: f64,
    v: f64,
    draught: f64,
    se: f64,
    /// Travel before the window, m (0 in the fixed-1 m runs of before, which did not record it).
    #[serde(default)]
    warmup_m: f64,
    /// Whether the draught had settled before the window.
    #[serde(default = "settled_by_default")]
    settled: bool,
}

impl Run {
    /// The warm-up for a report: travel, and whether the draught had settled.
    fn warmup_label(&self) -> String {
        match (self.warmup_m > 0.0, self.settled) {
            (false, _) => "1 (fixed)".into(),
            (true, true) => format!("{:.1}", self.warmup_m),
            (true, false) => format!("{:.1} (not settled)", self.warmup_m),
        }
    }
}

/// Runs of a fixed warm-up count as settled: they never tested it.
fn settled_by_default() -> bool {
    true
}

fn range(s: &str, what: &str) -> Result<(f64, f64)> {
    let (a, b) = crate::plant_setup::low_high(s, &format!("{what} range"))?;
    if a == b {
        bail!("{what} range '{s}': LOW must be below HIGH");
    }
    Ok((a, b))
}

fn read_field(path: &Path) -> Result<Vec<FieldPoint>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let h = rdr.headers()?.clone();
    let col = |n: &str| {
        h.iter()
            .position(|c| c.trim() == n)
            .with_context(|| format!("{}: no column '{n}'", path.display()))
    };
    let (cf, cv, cd) = (col("frequency_hz")?, col("speed_kmh")?, col("draught_n")?);
    let mut out = Vec::new();
    for (k, r) in rdr.records().enumerate() {
        let r = r?;
        let num = |c: usize| -> Result<f64> {
            let s = r.get(c).unwrap_or("").trim();
            s.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .with_context(|| format!("{} row {}: '{s}' is not a number", path.display(), k + 1))
        };
        out.push(FieldPoint {
            f: num(cf)?,
            v: num(cv)?,
            draught: num(cd)?,
        });
    }
    if out.len() < 4 {
        bail!("{}: need at least 4 operating points", path.display());
    }
    Ok(out)
}

/// The plant at amplitude `a` and absolute cohesion scale `s` (the design's s replaces the
/// preset's own correction, so a recalibration does not compound on the last one).
fn plant(preset: &str, shape: Shape, a: f64, s: f64, seed: u64) -> PlantArgs {
    let preset_scale = dem_core::plant::Preset::from_name(preset)
        .map(|p| {
            p.digging_spec("clay", dem_core::shovel::ShovelSpec::fork())
                .cohesion_scale
        })
        .unwrap_or(1.0);
    PlantArgs {
        soil: "clay".into(),
        shovel: "fork".into(),
        depth: 0.2,
        preset: preset.into(),
        seed,
        amplitude: Some(a),
        hysteretic_damping: None,
        cohesion_scale: Some(s / preset_scale),
        restitution_floor: None,
        stiffness_scale: None,
        strip_width: None,
        trimers: None,
        dimers: Some(shape.dimers.unwrap_or(0.0)),
        tile_length: Some(
            shape
                .tile_length
                .unwrap_or(dem_core::digging::DiggingSpec::default().tile_length),
        ),
        crop: false,
        base_radius: None,
        radius_spread: None,
        effects: None,
    }
}

/// The cached DEM runs of one design: where they live and what they hold fixed.
struct RunCache<'a> {
    dir: &'a Path,
    preset: &'a str,
    shape: Shape,
    /// How every run warms up and averages (checked once, before any run is read).
    opts: dem_core::plant::steady::SteadyOptions,
    /// A missing run is an error, not a DEM run.
    cached_only: bool,
}

impl RunCache<'_> {
    /// The mean of the runs of seeds 1..=`seeds` at one point; its `se` is the seed-to-seed
    /// standard error (one seed: that run's block SE).
    fn mean(&self, seeds: u64, a: f64, s: f64, f: f64, v: f64) -> Result<Run> {
        let runs = (1..=seeds)
            .map(|seed| self.run(seed, a, s, f, v))
            .collect::<Result<Vec<_>>>()?;
        if runs.len() == 1 {
            return Ok(runs[0]);
        }
        let n = runs.len() as f64;
        let mean = runs.iter().map(|r| r.draught).sum::<f64>() / n;
        let var = runs.iter().map(|r| (r.draught - mean).powi(2)).sum::<f64>() / (n - 1.0);
        Ok(Run {
            draught: mean,
            se: (var / n).sqrt(),
            warmup_m: runs.iter().map(|r| r.warmup_m).sum::<f64>() / n,
            settled: runs.iter().all(|r| r.settled),
            ..runs[0]
        })
    }

    /// One DEM run, read from the cache when it is there (seed 1 keeps the name it had before
    /// seeds were added).
    fn run(&self, seed: u64, a: f64, s: f64, f: f64, v: f64) -> Result<Run> {
        let seed_tag = if seed == 1 {
            String::new()
        } else {
            format!("-seed{seed}")
        };
        let mut settle_tag = if self.opts.settles() {
            format!("-settle{:.0}", self.opts.max_warmup_travel_m)
        } else {
            String::new()
        };
        if self.opts.window_travel_m != FIXED_WARMUP_WINDOW_M {
            settle_tag += &format!("-w{:.2}", self.opts.window_travel_m);
        }
        let name = self.dir.join(format!(
            "{}{}{settle_tag}-A{a:.4}-s{s:.3}-f{f}-v{v}{seed_tag}.json",
            self.preset,
            self.shape.tag()
        ));
        // A cached run that does not parse is refused, not silently recomputed over.
        match std::fs::read_to_string(&name) {
            Ok(t) => {
                // The name matched to its rounding: the design point is the one asked for.
                return serde_json::from_str::<Run>(&t)
                    .map(|r| Run {
                        amplitude: a,
                        scale: s,
                        f,
                        v,
                        ..r
                    })
                    .with_context(|| {
                        format!(
                            "cached run {} is not a run: delete it to run it again",
                            name.display()
                        )
                    });
            }
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("reading cached run {}", name.display()))
            }
            Err(_) if self.cached_only => bail!(
                "--cached-only: run {} is not in the cache; drop --cached-only to run the DEM \
                 (or check --runs, --seeds, --max-warmup and --window)",
                name.display()
            ),
            Err(_) => {}
        }
        tracing::info!("DEM run A = {a} m, s = {s}, {f} Hz, {v} km/h, seed {seed}");
        let p = predict(
            &plant(self.preset, self.shape, a, s, seed),
            f,
            v,
            1,
            &self.opts,
        )?;
        let r = Run {
            amplitude: a,
            scale: s,
            f,
            v,
            draught: p.draught_n.mean,
            se: p.runs[0].draught_se_n,
            warmup_m: p.runs[0].warmup_travel_m,
            settled: p.runs[0].settled,
        };
        std::fs::create_dir_all(self.dir)?;
        std::fs::write(&name, serde_json::to_string_pretty(&r)?)?;
        Ok(r)
    }
}

/// ln F emulator: main effects and two-factor interactions of (A, ln s, f, ln v), and
/// (ln v)² when the design has a middle speed.
struct Emulator {
    beta: DVector<f64>,
    r2: f64,
    rmse_log: f64,
    curved_speed: bool,
}

fn features(a: f64, s: f64, f: f64, v: f64, curved_speed: bool) -> Vec<f64> {
    let x = [a * 1000.0, s.ln(), f, v.ln()];
    let mut out = vec![1.0];
    out.extend_from_slice(&x);
    for i in 0..4 {
        for j in i + 1..4 {
            out.push(x[i] * x[j]);
        }
    }
    if curved_speed {
        out.push(x[3] * x[3]);
    }
    out
}

impl Emulator {
    /// Least-squares fit, with (ln v)² when `runs` hold three speeds or more.
    fn fit(runs: &[Run]) -> Result<Self> {
        let mut speeds: Vec<f64> = runs.iter().map(|r| r.v).collect();
        speeds.sort_by(f64::total_cmp);
        speeds.dedup();
        let curved_speed = speeds.len() > 2;
        let p = features(1.0, 1.0, 1.0, 1.0, curved_speed).len();
        if runs.len() <= p {
            bail!("{} runs cannot fit a {p}-term emulator", runs.len());
        }
        let x = DMatrix::from_fn(runs.len(), p, |i, j| {
            let r = &runs[i];
            features(r.amplitude, r.scale, r.f, r.v, curved_speed)[j]
        });
        let y = DVector::from_iterator(runs.len(), runs.iter().map(|r| r.draught.max(1.0).ln()));
        let beta = x
            .clone()
            .svd(true, true)
            .solve(&y, 1e-12)
            .map_err(|e| anyhow::anyhow!("emulator fit: {e}"))?;
        let res = &y - &x * &beta;
        let mean = y.mean();
        let ss_tot: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
        let ss_res: f64 = res.iter().map(|v| v * v).sum();
        Ok(Self {
            beta,
            r2: 1.0 - ss_res / ss_tot,
            rmse_log: (ss_res / runs.len() as f64).sqrt(),
            curved_speed,
        })
    }

    fn predict(&self, a: f64, s: f64, f: f64, v: f64) -> f64 {
        let x = features(a, s, f, v, self.curved_speed);
        x.iter()
            .zip(self.beta.iter())
            .map(|(x, b)| x * b)
            .sum::<f64>()
            .exp()
    }
}

fn mre(em: &Emulator, a: f64, s: f64, pts: &[FieldPoint]) -> f64 {
    pts.iter()
        .map(|p| ((em.predict(a, s, p.f, p.v) - p.draught) / p.draught).abs())
        .sum::<f64>()
        / pts.len() as f64
}

/// Spread of the log residuals ln(F_twin / F_field) about their mean, i.e. the relative
/// error of the response's shape once its level is removed.
fn shape_error(em: &Emulator, a: f64, s: f64, pts: &[FieldPoint]) -> f64 {
    let r: Vec<f64> = pts
        .iter()
        .map(|p| (em.predict(a, s, p.f, p.v) / p.draught).ln())
        .collect();
    let m = r.iter().sum::<f64>() / r.len() as f64;
    (r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / r.len() as f64).sqrt()
}

/// Two stages on grids inside the design box: at each cohesion scale the amplitude that fits
/// the shape of the response (its level removed), then the cohesion scale whose amplitude fits
/// the level best (mean relative error). The amplitude's physical role is the vibration
/// effect; fitted on the level of a twin that cannot reach the field level, it would only
/// pick whichever value draws most. The amplitude is chosen per cohesion scale because the two
/// interact: an amplitude taken from the shape at another cohesion scale (the global shape
/// optimum) fits the shape at the chosen one worse (in the coarse-grained dashpot trial of
/// docs/calibration/dashpot.md, 10.4 % instead of 6.3 %).
fn calibrate(em: &Emulator, pts: &[FieldPoint], ar: (f64, f64), sr: (f64, f64)) -> (f64, f64) {
    let n = 60;
    let grid = |r: (f64, f64), k: usize, log: bool| {
        let t = k as f64 / n as f64;
        if log {
            (r.0.ln() + (r.1.ln() - r.0.ln()) * t).exp()
        } else {
            r.0 + (r.1 - r.0) * t
        }
    };
    let shape_fit = |s: f64| {
        (0..=n)
            .map(|i| grid(ar, i, false))
            .map(|a| (shape_error(em, a, s, pts), a))
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .map_or(ar.0, |(_, a)| a)
    };
    (0..=n)
        .map(|j| {
            let s = grid(sr, j, true);
            let a = shape_fit(s);
            (mre(em, a, s, pts), a, s)
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .map_or((ar.0, sr.0), |(_, a, s)| (a, s))
}

fn heatmap(
    path: &Path,
    title: &str,
    f: impl Fn(f64, f64) -> f64,
    pts: &[FieldPoint],
) -> Result<()> {
    let root = SVGBackend::new(path, (560, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let (v0, v1, f0, f1) = (1.0, 4.0, 5.0, 14.5);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(v0..v1, f0..f1)?;
    chart
        .configure_mesh()
        .x_desc("speed, km/h")
        .y_desc("frequency, Hz")
        .draw()?;
    let (nx, ny) = (30, 30);
    let mut vals = Vec::new();
    for i in 0..nx {
        for j in 0..ny {
            let v = v0 + (v1 - v0) * (i as f64 + 0.5) / nx as f64;
            let fr = f0 + (f1 - f0) * (j as f64 + 0.5) / ny as f64;
            vals.push((i, j, f(v, fr)));
        }
    }
    let (lo, hi) = (10_000.0, 28_000.0);
    chart.draw_series(vals.iter().map(|&(i, j, z)| {
        let t = ((z - lo) / (hi - lo)).clamp(0.0, 1.0);
        let c = ViridisRGB::get_color(t);
        let x0 = v0 + (v1 - v0) * i as f64 / nx as f64;
        let y0 = f0 + (f1 - f0) * j as f64 / ny as f64;
        Rectangle::new(
            [
                (x0, y0),
                (x0 + (v1 - v0) / nx as f64, y0 + (f1 - f0) / ny as f64),
            ],
            c.filled(),
        )
    }))?;
    chart.draw_series(pts.iter().map(|p| {
        Text::new(
            format!("{:.1}k", f(p.v, p.f) / 1000.0),
            (p.v, p.f),
            ("sans-serif", 13).into_font().color(&WHITE),
        )
    }))?;
    root.present()?;
    Ok(())
}

/// Quadratic response surface in (v, f) of the field draught, for the field contour map.
fn field_surface(pts: &[FieldPoint]) -> Result<impl Fn(f64, f64) -> f64> {
    let feat = |v: f64, f: f64| vec![1.0, v, f, v * f, v * v, f * f];
    let x = DMatrix::from_fn(pts.len(), 6, |i, j| feat(pts[i].v, pts[i].f)[j]);
    let y = DVector::from_iterator(pts.len(), pts.iter().map(|p| p.draught));
    let b = x
        .svd(true, true)
        .solve(&y, 1e-12)
        .map_err(|e| anyhow::anyhow!("field surface: {e}"))?;
    Ok(move |v: f64, f: f64| feat(v, f).iter().zip(b.iter()).map(|(x, c)| x * c).sum())
}

/// `twin calibrate-field`.
pub fn run(a: FieldCalArgs) -> Result<()> {
    let pts = read_field(&a.field)?;
    // The shape the runs actually use (the preset's unless given), so cached runs of one
    // shape are never read for another.
    let preset_spec = dem_core::plant::Preset::from_name(&a.preset)?
        .digging_spec("clay", dem_core::shovel::ShovelSpec::fork());
    let shape = Shape {
        dimers: a.dimers.or(preset_spec.dimer_fraction).filter(|d| *d > 0.0),
        tile_length: Some(a.tile_length.unwrap_or(preset_spec.tile_length))
            .filter(|l| (*l - dem_core::digging::DiggingSpec::default().tile_length).abs() > 1e-12),
    };
    let ar = range(&a.amplitude, "amplitude")?;
    let sr = range(&a.cohesion_scale, "cohesion scale")?;
    let fs: Vec<f64> = {
        let mut v: Vec<f64> = pts.iter().map(|p| p.f).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let vs: Vec<f64> = {
        let mut v: Vec<f64> = pts.iter().map(|p| p.v).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (fmin, fmax) = (fs[0], fs[fs.len() - 1]);
    let (vmin, vmax) = (vs[0], vs[vs.len() - 1]);
    let design_speeds = match a.speed_levels {
        2 => vec![vmin, vmax],
        _ if vs.len() < 3 => bail!(
            "{} has {} speed(s); a 3-level design needs 3: use --speed-levels 2",
            a.field.display(),
            vs.len()
        ),
        // The field speed nearest the design's log-centre.
        _ => {
            let centre = (vmin * vmax).sqrt().ln();
            let mid = vs[1..vs.len() - 1]
                .iter()
                .copied()
                .min_by(|x, y| (x.ln() - centre).abs().total_cmp(&(y.ln() - centre).abs()))
                .unwrap_or(vmin);
            vec![vmin, mid, vmax]
        }
    };
    let o = dem_core::plant::steady::SteadyOptions::default();
    let cache = RunCache {
        dir: &a.runs,
        preset: &a.preset,
        shape,
        opts: crate::predict::steady_options(
            a.window,
            o.warmup_travel_m,
            a.max_warmup,
            o.settle_tolerance,
        )?,
        cached_only: a.cached_only,
    };
    let mut runs = Vec::new();
    for s in [sr.0, sr.1] {
        for am in [ar.0, ar.1] {
            for f in [fmin, fmax] {
                for &v in &design_speeds {
                    runs.push(cache.mean(a.seeds, am, s, f, v)?);
                }
            }
        }
    }
    let em = Emulator::fit(&runs)?;
    let (a_cal, s_cal) = calibrate(&em, &pts, ar, sr);
    let train = mre(&em, a_cal, s_cal, &pts);
    // Blocked holdouts: refit (A, s) without a level, score that level.
    let holdout = |key: fn(&FieldPoint) -> f64, levels: &[f64]| -> Vec<(f64, f64, f64, f64)> {
        levels
            .iter()
            .map(|&l| {
                let fit: Vec<FieldPoint> = pts.iter().copied().filter(|p| key(p) != l).collect();
                let out: Vec<FieldPoint> = pts.iter().copied().filter(|p| key(p) == l).collect();
                let (ah, sh) = calibrate(&em, &fit, ar, sr);
                (l, ah, sh, mre(&em, ah, sh, &out))
            })
            .collect()
    };
    let lofo = holdout(|p| p.f, &fs);
    let loso = holdout(|p| p.v, &vs);
    let mut verified = Vec::new();
    if a.verify {
        for p in &pts {
            verified.push(cache.mean(a.seeds, a_cal, s_cal, p.f, p.v)?);
        }
    }
    std::fs::create_dir_all(&a.out)?;
    let fsurf = field_surface(&pts)?;
    heatmap(
        &a.out.join("clay_field_contour.svg"),
        "Field draught, N (quadratic fit)",
        &fsurf,
        &pts,
    )?;
    heatmap(
        &a.out.join("clay_twin_contour.svg"),
        "Twin draught, N (calibrated emulator)",
        |v, f| em.predict(a_cal, s_cal, f, v),
        &pts,
    )?;
    let mut md = String::new();
    writeln!(
        md,
        "# Clay calibration of the `{}` preset against field draught\n",
        a.preset
    )?;
    let mut flags = String::new();
    if a.verify {
        flags += " --verify";
    }
    if a.amplitude != AMPLITUDE_RANGE {
        flags += &format!(" --amplitude {}", a.amplitude);
    }
    if a.cohesion_scale != COHESION_SCALE_RANGE {
        flags += &format!(" --cohesion-scale {}", a.cohesion_scale);
    }
    if let Some(d) = a.dimers {
        flags += &format!(" --dimers {d}");
    }
    if let Some(l) = a.tile_length {
        flags += &format!(" --tile-length {l}");
    }
    if a.seeds > 1 {
        flags += &format!(" --seeds {}", a.seeds);
    }
    if a.speed_levels != 3 {
        flags += &format!(" --speed-levels {}", a.speed_levels);
    }
    let default_max = dem_core::plant::steady::SteadyOptions::default().max_warmup_travel_m;
    if a.max_warmup != default_max {
        flags += &format!(" --max-warmup {}", a.max_warmup);
    }
    if a.window != CALIBRATION_WINDOW_M {
        flags += &format!(" --window {}", a.window);
    }
    writeln!(md, "Generated by `twin calibrate-field{flags}` from `{}`. Method and the argument for the two free parameters: `twin_node/src/field_cal.rs`.\n", a.field.display())?;
    let speeds = design_speeds
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join("/");
    writeln!(md, "- DEM runs: {} ({} factorial: amplitude {:.1}–{:.1} mm × cohesion scale {}–{} × {}/{} Hz × {speeds} km/h){}, cached in `{}`", runs.len(), if design_speeds.len() > 2 { "2³ × 3" } else { "2⁴" }, ar.0 * 1e3, ar.1 * 1e3, sr.0, sr.1, fmin, fmax,
        if a.seeds > 1 { format!(", each the mean of {} seeds (± is the seed-to-seed SE)", a.seeds) } else { String::new() }, a.runs.display())?;
    let o = &cache.opts;
    if o.settles() {
        let unsettled = runs.iter().chain(&verified).filter(|r| !r.settled).count();
        writeln!(md, "- Warm-up: at least {} m of travel, then on in {} m blocks until the mean draught of the last {} blocks' later half is within {:.0} % of their earlier half's, at most {} m; {unsettled} of {} runs had not settled by then", o.warmup_travel_m, o.settle_block_m, o.settle_blocks, o.settle_tolerance * 100.0, o.max_warmup_travel_m, runs.len() + verified.len())?;
    } else {
        writeln!(md, "- Warm-up: a fixed {} m of travel (short of steady state for the clay twin: `docs/calibration/dashpot.md`)", o.warmup_travel_m)?;
    }
    writeln!(md, "- Emulator (ln F, main effects + two-factor interactions{}): R² = {:.3}, RMS error {:.1} % of F", if em.curved_speed { " + (ln v)²" } else { "" }, em.r2, em.rmse_log * 100.0)?;
    writeln!(
        md,
        "- **Calibrated: amplitude A = {:.2} mm, cohesion scale s = {:.2}**",
        a_cal * 1e3,
        s_cal
    )?;
    writeln!(md, "- Objective: at each s the A that fits the shape of the response (level removed), then the s whose A fits the level best (`twin_node/src/field_cal.rs`)")?;
    writeln!(
        md,
        "- Shape error at the optimum (RMS of ln(F_twin/F_field) about its mean): **{:.1} %**",
        shape_error(&em, a_cal, s_cal, &pts) * 100.0
    )?;
    writeln!(md, "- Mean relative error over the {} training points (emulator): **{:.1} %** (target ≤ 5 %)\n", pts.len(), train * 100.0)?;
    let edge = |x: f64, r: (f64, f64)| (x - r.0).abs() < 1e-9 * r.1 || (x - r.1).abs() < 1e-9 * r.1;
    if train > 0.05 {
        writeln!(md, "**Target not met.** The mean relative error is {:.1} %, above the 5 % the study's EDEM model reached.{}\n", train * 100.0,
            if edge(a_cal, ar) || edge(s_cal, sr) { " The optimum lies on the edge of the design box: within the physically argued ranges the twin cannot reach the field level; widening a range would make that parameter a curve fit." } else { "" })?;
    }
    let ratio = pts
        .iter()
        .map(|p| em.predict(a_cal, s_cal, p.f, p.v) / p.draught)
        .sum::<f64>()
        / pts.len() as f64;
    let trend =
        |f: f64| em.predict(a_cal, s_cal, f, vmax) / em.predict(a_cal, s_cal, f, vmin) - 1.0;
    let ftrend =
        |v: f64| em.predict(a_cal, s_cal, fmax, v) / em.predict(a_cal, s_cal, fmin, v) - 1.0;
    let field_at = |f: f64, v: f64| pts.iter().find(|p| p.f == f && p.v == v).map(|p| p.draught);
    if let (Some(a1), Some(a4), Some(b1), Some(b4)) = (
        field_at(fmin, vmin),
        field_at(fmin, vmax),
        field_at(fmax, vmin),
        field_at(fmax, vmax),
    ) {
        writeln!(md, "Twin / field draught ratio: {ratio:.2} on average. Speed trend {vmin}→{vmax} km/h at {fmin} Hz: twin {:+.0} %, field {:+.0} %. Frequency trend {fmin}→{fmax} Hz at {vmin} km/h: twin {:+.0} %, field {:+.0} %; at {vmax} km/h: twin {:+.0} %, field {:+.0} %.\n",
            trend(fmin) * 100.0, (a4 / a1 - 1.0) * 100.0, ftrend(vmin) * 100.0, (b1 / a1 - 1.0) * 100.0, ftrend(vmax) * 100.0, (b4 / a4 - 1.0) * 100.0)?;
    }
    writeln!(md, "| f (Hz) | v (km/h) | field (N) | twin emulator (N) | rel. error | twin DEM run (N) | rel. error |")?;
    writeln!(md, "|---|---|---|---|---|---|---|")?;
    let mut dem_err = Vec::new();
    for (k, p) in pts.iter().enumerate() {
        let e = em.predict(a_cal, s_cal, p.f, p.v);
        let (dem, de) = match verified.get(k) {
            Some(r) => {
                let de = (r.draught - p.draught) / p.draught;
                dem_err.push(de.abs());
                (
                    format!("{:.0} ± {:.0}", r.draught, r.se),
                    format!("{:+.1} %", de * 100.0),
                )
            }
            None => ("—".into(), "—".into()),
        };
        writeln!(
            md,
            "| {} | {} | {:.0} | {:.0} | {:+.1} % | {dem} | {de} |",
            p.f,
            p.v,
            p.draught,
            e,
            (e - p.draught) / p.draught * 100.0
        )?;
    }
    if !dem_err.is_empty() {
        writeln!(
            md,
            "\nMean relative error of the verifying DEM runs: **{:.1} %**.",
            dem_err.iter().sum::<f64>() / dem_err.len() as f64 * 100.0
        )?;
    }
    // How sharply the data pin the amplitude: a flat shape error over A means A is not
    // identified and its choice should not be read as a measurement.
    writeln!(md, "\n## Amplitude profile at s = {s_cal:.2} (emulator)\n")?;
    writeln!(
        md,
        "| A (mm) | shape error | MRE | twin / field | frequency effect at {vmin} / {vmax} km/h |"
    )?;
    writeln!(md, "|---|---|---|---|---|")?;
    for k in 0..=4 {
        let am = ar.0 + (ar.1 - ar.0) * k as f64 / 4.0;
        let lvl = pts
            .iter()
            .map(|p| em.predict(am, s_cal, p.f, p.v) / p.draught)
            .sum::<f64>()
            / pts.len() as f64;
        let fe = |v: f64| em.predict(am, s_cal, fmax, v) / em.predict(am, s_cal, fmin, v) - 1.0;
        writeln!(
            md,
            "| {:.1} | {:.1} % | {:.1} % | {lvl:.2} | {:+.0} / {:+.0} % |",
            am * 1e3,
            shape_error(&em, am, s_cal, &pts) * 100.0,
            mre(&em, am, s_cal, &pts) * 100.0,
            fe(vmin) * 100.0,
            fe(vmax) * 100.0
        )?;
    }
    writeln!(
        md,
        "\n## Blocked holdouts (refit without the block, scored on it)\n"
    )?;
    writeln!(md, "| left out | A (mm) | s | MRE on the left-out points |")?;
    writeln!(md, "|---|---|---|---|")?;
    for (l, ah, sh, e) in &lofo {
        writeln!(
            md,
            "| {l} Hz | {:.2} | {:.2} | {:.1} % |",
            ah * 1e3,
            sh,
            e * 100.0
        )?;
    }
    for (l, ah, sh, e) in &loso {
        writeln!(
            md,
            "| {l} km/h | {:.2} | {:.2} | {:.1} % |",
            ah * 1e3,
            sh,
            e * 100.0
        )?;
    }
    writeln!(md, "\n## Draught vs speed and frequency\n\n![field](clay_field_contour.svg) ![twin](clay_twin_contour.svg)\n")?;
    writeln!(md, "## Design runs\n\n| A (mm) | s | f (Hz) | v (km/h) | DEM draught (N) | SE (N) | warm-up (m) |\n|---|---|---|---|---|---|---|")?;
    for r in &runs {
        writeln!(
            md,
            "| {:.1} | {} | {} | {} | {:.0} | {:.0} | {} |",
            r.amplitude * 1e3,
            r.scale,
            r.f,
            r.v,
            r.draught,
            r.se,
            r.warmup_label()
        )?;
    }
    let path = a.out.join("clay.md");
    std::fs::write(&path, &md)?;
    println!("{md}");
    println!("report written to {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Noise-free runs of `ln_f` on the full factorial of A 6/18 mm × s 2/8 × 5/12.5 Hz ×
    /// `speeds`.
    fn factorial(ln_f: impl Fn(f64, f64, f64, f64) -> f64, speeds: &[f64]) -> Vec<Run> {
        let mut runs = Vec::new();
        for a in [0.006, 0.018] {
            for s in [2.0, 8.0] {
                for f in [5.0, 12.5] {
                    for &v in speeds {
                        runs.push(Run {
                            amplitude: a,
                            scale: s,
                            f,
                            v,
                            draught: ln_f(a, s, f, v).exp(),
                            se: 0.0,
                            warmup_m: 0.0,
                            settled: true,
                        });
                    }
                }
            }
        }
        runs
    }

    /// A twin whose level-free response shape depends on A and s only through
    /// (A − 10 mm) + c (ln s − ln 4): every point of that valley fits the field's shape
    /// equally, and only the level tells s = 4 apart. Taking A from the global shape optimum
    /// (any point of the valley) and then s from the level gives a wrong pair; the per-s shape
    /// fit recovers (10 mm, 4).
    #[test]
    fn calibration_recovers_a_twin_whose_shape_optimum_moves_with_the_cohesion_scale() {
        let ln_f = |a: f64, s: f64, f: f64, v: f64| {
            // One grid step in s moves the valley by one grid step (0.2 mm) in A.
            let x = (a * 1e3 - 10.0) + 12.0 / 4f64.ln() * (s.ln() - 4f64.ln());
            9.0 + 0.02 * a * 1e3 + 0.3 * s.ln() - 0.02 * f
                + 0.4 * v.ln()
                + 0.01 * f * x
                + 0.05 * v.ln() * x
        };
        let (ar, sr) = ((0.006, 0.018), (2.0, 8.0));
        let em = Emulator::fit(&factorial(ln_f, &[1.0, 4.0])).unwrap();
        let pts: Vec<FieldPoint> = [5.0, 9.75, 12.5]
            .iter()
            .flat_map(|&f| {
                [1.0, 2.0, 4.0].map(|v| FieldPoint {
                    f,
                    v,
                    draught: ln_f(0.010, 4.0, f, v).exp(),
                })
            })
            .collect();
        let (a, s) = calibrate(&em, &pts, ar, sr);
        assert!((a - 0.010).abs() < 1e-4, "A = {a}");
        assert!((s / 4.0).ln().abs() < 0.03, "s = {s}");
        assert!(mre(&em, a, s, &pts) < 0.01, "{}", mre(&em, a, s, &pts));
    }

    /// A response whose ln F is quadratic in ln v: the emulator on three speeds reproduces the
    /// middle speed; the one on the two end speeds, a straight line in ln v, misses it by the
    /// curvature.
    #[test]
    fn a_middle_speed_lets_the_emulator_follow_a_convex_speed_response() {
        let ln_f = |a: f64, s: f64, f: f64, v: f64| {
            9.0 - 0.01 * a * 1e3 + 0.3 * s.ln() - 0.02 * f + 0.2 * v.ln() + 0.3 * v.ln().powi(2)
        };
        let design = |speeds: &[f64]| factorial(ln_f, speeds);
        let truth = ln_f(0.012, 4.0, 9.75, 2.0).exp();
        let curved = Emulator::fit(&design(&[1.0, 2.0, 4.0])).unwrap();
        assert!(curved.curved_speed);
        let rel = |e: &Emulator| (e.predict(0.012, 4.0, 9.75, 2.0) - truth) / truth;
        assert!(rel(&curved).abs() < 1e-9, "{}", rel(&curved));
        // The chord in ln v between 1 and 4 km/h overshoots the convex curve at 2 km/h by
        // 0.3 (ln 2)² in ln F.
        let straight = Emulator::fit(&design(&[1.0, 4.0])).unwrap();
        assert!(!straight.curved_speed);
        assert!((rel(&straight) - (0.3 * 2f64.ln().powi(2)).exp_m1()).abs() < 1e-6);
    }
}

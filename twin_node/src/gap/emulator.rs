//! The twin emulator: per operating point, the baseline PLC draught (mean over packing seeds)
//! and DEM-derived sensitivity columns from perturbed runs, each against the baseline of its
//! own seed (common random numbers, so the difference is the effect and not the packing),
//! averaged over the seeds that have both:
//!
//! * ∂F/∂s: (F(scale s₁) − F₀)/(s₁ − 1), per unit of cohesion scale;
//! * ∂F/∂d: (F(d + δ₁) − F₀)/δ₁, per metre of depth error;
//! * friction: (F(r₁) − F₀)/r₁ per unit of `max_reduction`, exactly 0 where Vr ≤ 1 (the
//!   friction factor is 1 there).
//!
//! The emulated twin is linear in each DEM effect between 0 and the run's level; the error of
//! that is measured by the `check` set ([`check_errors`]). Soil inertia, rolling resistance,
//! gain and offset act after the DEM and are exact; a load-cell lag leaves steady means
//! unchanged.

use super::cache::{velocity_ratio, CachedRun, RunCache, RunKind};
use super::field::{same_point, PointKind};
use super::{GapError, Result};
use serde::Serialize;

/// Effect magnitudes in the library's natural parameters (0 = effect off).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Magnitudes {
    /// Friction `max_reduction`.
    pub friction: f64,
    /// Soil-inertia coefficient c.
    pub inertia: f64,
    /// Rolling-resistance ratio ρ (on the wheel load).
    pub rolling: f64,
    /// Soil strength scale − 1.
    pub strength: f64,
    /// Depth offset, m.
    pub depth: f64,
    /// Extra load-cell lag, s.
    pub lag: f64,
    /// Gain − 1.
    pub gain: f64,
    /// Offset, N.
    pub offset: f64,
}

/// One emulated operating point.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EmPoint {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Velocity ratio 2πfA/v.
    pub velocity_ratio: f64,
    /// Baseline PLC draught (mean over seeds), N.
    pub base_n: f64,
    /// Seeds in the baseline.
    pub seeds: usize,
    /// Sample SD over seeds, N (NaN for one seed).
    pub seed_sd_n: f64,
    /// Block SE of the first seed's window mean, N.
    pub block_se_n: f64,
    /// ∂F/∂(cohesion scale), N.
    pub d_strength: f64,
    /// ∂F/∂depth, N/m.
    pub d_depth: f64,
    /// ∂F/∂(max friction reduction), N.
    pub d_friction: f64,
    /// Fresh bulk density, kg/m³.
    pub bulk_density: f64,
}

/// The emulator of one cached twin configuration.
#[derive(Clone, Debug, Serialize)]
pub struct Emulator {
    /// Set name.
    pub set: String,
    /// Points.
    pub points: Vec<EmPoint>,
    /// Working width, m.
    pub width_m: f64,
    /// Nominal depth, m.
    pub depth_m: f64,
    /// Vibration amplitude, m.
    pub amplitude_m: f64,
    /// Pooled relative seed SD of one run (NaN with one seed).
    pub seed_sd_rel: f64,
    /// Part of the seed spread common to all points (one packing scales the whole map), as
    /// a relative SD of one run; NaN with one seed.
    pub seed_common_rel: f64,
    /// Part independent between points, relative SD of one run; NaN with one seed.
    pub seed_indep_rel: f64,
    /// RMS (relative to baseline) of the raw sensitivity columns about their smoothed
    /// response surface: the packing noise left in one perturbed run.
    pub column_noise_rel: Vec<(String, f64)>,
    /// Columns borrowed from a donor emulator (scaled by the baseline ratio) because the
    /// set's own run is not cached yet: "kind at f Hz v km/h".
    pub borrowed: Vec<String>,
}

/// Load on the harvester's wheels and rollers the rolling-resistance ratio acts on, N
/// (effects.rs default, harvester.md / sim-to-real.md: 30 kN).
pub const WHEEL_LOAD_N: f64 = 30_000.0;

/// Steady PLC reading of an auxiliary row with effects, N: gain × hitch force + offset, with
/// the hitch force 0 at standstill and ρW on tow (shovel lifted: no soil, no soil inertia; a
/// lag leaves the steady mean alone). Exact, no DEM; the twin as is reads 0 N at both.
/// Digging rows go through [`Emulator::plc_draught`].
pub fn aux_plc_draught(kind: PointKind, m: &Magnitudes) -> f64 {
    debug_assert!(kind.is_aux(), "a digging row has no exact reading");
    let hitch = match kind {
        PointKind::Tow => m.rolling * WHEEL_LOAD_N,
        PointKind::Standstill | PointKind::Dig => 0.0,
    };
    (1.0 + m.gain) * hitch + m.offset
}

impl Emulator {
    /// Builds the emulator; every point needs a base run and the three sensitivity runs
    /// (friction only where Vr > 1).
    pub fn from_cache(c: &RunCache) -> Result<Self> {
        Self::from_cache_borrowing(c, None)
    }

    /// As [`Emulator::from_cache`], but a missing sensitivity run is replaced by the donor's
    /// column at the same point scaled by the ratio of the baselines (listed in `borrowed`).
    /// Lets the proof suite start before its truth set is complete.
    pub fn from_cache_borrowing(c: &RunCache, donor: Option<&Emulator>) -> Result<Self> {
        let mut borrowed = Vec::new();
        let width = dem_core::shovel::ShovelSpec::fork().working_width;
        let mut pts: Vec<(f64, f64)> = Vec::new();
        for r in c.runs.iter().filter(|r| r.kind == RunKind::Base) {
            if !pts
                .iter()
                .any(|p| same_point(p.0, p.1, r.frequency_hz, r.speed_kmh))
            {
                pts.push((r.frequency_hz, r.speed_kmh));
            }
        }
        if pts.is_empty() {
            return Err(GapError::Cache(format!(
                "set '{}' has no baseline runs; run `twin gap sweep --set {}`",
                c.set, c.set
            )));
        }
        let mut points = Vec::new();
        let mut rel = Vec::new();
        let mut logratio = Vec::new();
        for (f, v) in pts {
            let base = c.find(RunKind::Base, f, v);
            let b0 = base
                .iter()
                .find(|r| r.seed == c.config.seed)
                .copied()
                .unwrap_or(base[0]);
            let vals: Vec<f64> = base.iter().map(|r| r.plc_draught_n).collect();
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let sd = if vals.len() > 1 {
                let s2 =
                    vals.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (vals.len() - 1) as f64;
                rel.push(s2 / (mean * mean));
                logratio.push((vals[1] / vals[0]).ln());
                s2.sqrt()
            } else {
                f64::NAN
            };
            // The effect is the mean over seeds of (perturbed − same-seed baseline), the
            // first seed's magnitude; a run without its baseline or at another magnitude
            // does not count.
            let diff = |kind: RunKind| -> Result<Option<(f64, f64)>> {
                let runs: Vec<&CachedRun> = c.find(kind, f, v);
                let Some(first) = runs
                    .iter()
                    .find(|r| r.seed == b0.seed)
                    .or_else(|| runs.first())
                else {
                    return Ok(None);
                };
                let diffs: Vec<f64> = runs
                    .iter()
                    .filter(|r| r.magnitude == first.magnitude)
                    .filter_map(|r| {
                        base.iter()
                            .find(|b| b.seed == r.seed)
                            .map(|b| r.plc_draught_n - b.plc_draught_n)
                    })
                    .collect();
                Ok((!diffs.is_empty()).then(|| {
                    (
                        diffs.iter().sum::<f64>() / diffs.len() as f64,
                        first.magnitude,
                    )
                }))
            };
            let missing = |what: &str| {
                GapError::Cache(format!(
                    "set '{}': no {what} run at {f} Hz, {v} km/h; run `twin gap sweep --set {}`",
                    c.set, c.set
                ))
            };
            let dp = donor.and_then(|d| d.index(f, v).map(|j| &d.points[j]));
            let mut column = |kind: RunKind,
                              what: &str,
                              own: fn(f64, f64) -> f64,
                              donor_col: fn(&EmPoint) -> f64|
             -> Result<f64> {
                match (diff(kind)?, dp) {
                    (Some((d, m)), _) => Ok(own(d, m)),
                    (None, Some(p)) => {
                        borrowed.push(format!("{what} at {f} Hz {v} km/h"));
                        Ok(donor_col(p) * b0.plc_draught_n / p.base_n)
                    }
                    (None, None) => Err(missing(what)),
                }
            };
            let d_strength = column(
                RunKind::Strength,
                "strength",
                |d, m| d / (m - 1.0),
                |p| p.d_strength,
            )?;
            let d_depth = column(RunKind::Depth, "depth", |d, m| d / m, |p| p.d_depth)?;
            let vr = velocity_ratio(f, v, c.config.amplitude_m);
            let d_friction = if vr > 1.0 {
                column(
                    RunKind::Friction,
                    "friction",
                    |d, m| d / m,
                    |p| p.d_friction,
                )?
            } else {
                0.0
            };
            points.push(EmPoint {
                frequency_hz: f,
                speed_kmh: v,
                velocity_ratio: vr,
                base_n: mean,
                seeds: vals.len(),
                seed_sd_n: sd,
                block_se_n: b0.draught_se_n,
                d_strength,
                d_depth,
                d_friction,
                bulk_density: b0.bulk_density_fresh,
            });
        }
        // Seed spread split into a common scale and an independent part: with two seeds,
        // d_i = ln(F₂/F₁); mean(d)² / 2 estimates the common variance of one run, var(d) / 2
        // the independent one.
        let (seed_common_rel, seed_indep_rel) = if logratio.len() >= 3 {
            let n = logratio.len() as f64;
            let m = logratio.iter().sum::<f64>() / n;
            let v = logratio.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
            ((m * m / 2.0).sqrt(), (v / 2.0).sqrt())
        } else {
            (f64::NAN, f64::NAN)
        };
        let column_noise_rel = smooth_columns(&mut points);
        let seed_sd_rel = if rel.is_empty() {
            f64::NAN
        } else {
            (rel.iter().sum::<f64>() / rel.len() as f64).sqrt()
        };
        Ok(Self {
            set: c.set.clone(),
            points,
            width_m: width,
            depth_m: c.config.depth_m,
            amplitude_m: c.config.amplitude_m,
            seed_sd_rel,
            seed_common_rel,
            seed_indep_rel,
            column_noise_rel,
            borrowed,
        })
    }

    /// Index of the point at (f, v).
    pub fn index(&self, f: f64, v: f64) -> Option<usize> {
        self.points
            .iter()
            .position(|p| same_point(p.frequency_hz, p.speed_kmh, f, v))
    }

    /// Soil-inertia force per unit coefficient, N: ρ_b w d v².
    pub fn inertia_column(&self, i: usize) -> f64 {
        let p = &self.points[i];
        let v = p.speed_kmh / 3.6;
        p.bulk_density * self.width_m * self.depth_m * v * v
    }

    /// Emulated hitch force before the PLC's gain and offset, N.
    pub fn hitch(&self, i: usize, m: &Magnitudes) -> f64 {
        let p = &self.points[i];
        p.base_n
            + m.friction * p.d_friction
            + m.strength * p.d_strength
            + m.depth * p.d_depth
            + m.inertia * self.inertia_column(i)
            + m.rolling * WHEEL_LOAD_N
    }

    /// Emulated steady PLC draught with effects, N (a lag leaves the steady mean alone).
    pub fn plc_draught(&self, i: usize, m: &Magnitudes) -> f64 {
        (1.0 + m.gain) * self.hitch(i, m) + m.offset
    }

    /// (independent, common) SE of the baseline mean at a point, N: the split seed spread
    /// over √seeds, or (block SE, 0) with one seed only.
    pub fn base_se_split(&self, i: usize) -> (f64, f64) {
        let p = &self.points[i];
        if self.seed_common_rel.is_finite() {
            let k = (p.seeds as f64).sqrt();
            (
                self.seed_indep_rel * p.base_n / k,
                self.seed_common_rel * p.base_n / k,
            )
        } else {
            (self.base_se(i), 0.0)
        }
    }

    /// SE of the baseline mean at a point, N: seed SD (pooled, relative) over √seeds, or the
    /// block SE when there is one seed only.
    pub fn base_se(&self, i: usize) -> f64 {
        let p = &self.points[i];
        if self.seed_sd_rel.is_finite() {
            self.seed_sd_rel * p.base_n / (p.seeds as f64).sqrt()
        } else {
            p.block_se_n.max(0.0)
        }
    }
}

/// Replaces each raw DEM sensitivity column by a response surface over the operating points:
/// the relative sensitivity D/F₀ fitted as a + b (v − v̄) + c (f − f̄) (strength, depth) or
/// k g(Vr) (friction, g = 1 − 1/Vr above 1). Why: one perturbed run carries packing noise of
/// several % even with the baseline's seed; pooling the nine points cuts it while keeping
/// the physical trend. Returns the RMS relative scatter of the raw columns about the surface.
fn smooth_columns(points: &mut [EmPoint]) -> Vec<(String, f64)> {
    let n = points.len();
    if n < 4 {
        return Vec::new();
    }
    let fm = points.iter().map(|p| p.frequency_hz).sum::<f64>() / n as f64;
    let vm = points.iter().map(|p| p.speed_kmh).sum::<f64>() / n as f64;
    let mut out = Vec::new();
    type Get = fn(&EmPoint) -> f64;
    type Set = fn(&mut EmPoint, f64);
    let cols: [(&str, Get, Set); 3] = [
        ("strength", |p| p.d_strength, |p, x| p.d_strength = x),
        ("depth", |p| p.d_depth, |p, x| p.d_depth = x),
        ("friction", |p| p.d_friction, |p, x| p.d_friction = x),
    ];
    for (name, get, set) in cols {
        let y: Vec<f64> = points.iter().map(|p| get(p) / p.base_n).collect();
        let basis: Vec<Vec<f64>> = if name == "friction" {
            let g: Vec<f64> = points
                .iter()
                .map(|p| {
                    if p.velocity_ratio > 1.0 {
                        1.0 - 1.0 / p.velocity_ratio
                    } else {
                        0.0
                    }
                })
                .collect();
            vec![g]
        } else {
            vec![
                vec![1.0; n],
                points.iter().map(|p| p.speed_kmh - vm).collect(),
                points.iter().map(|p| p.frequency_hz - fm).collect(),
            ]
        };
        let b: Vec<(f64, f64)> = basis.iter().map(|_| (-1e9, 1e9)).collect();
        let fit = super::linalg::bounded_lsq(&basis, &y, &vec![1.0; n], &b);
        let mut ss = 0.0;
        let mut cnt = 0usize;
        for (i, p) in points.iter_mut().enumerate() {
            let s: f64 = basis.iter().zip(&fit.theta).map(|(c, t)| c[i] * t).sum();
            if name != "friction" || p.velocity_ratio > 1.0 {
                ss += (y[i] - s).powi(2);
                cnt += 1;
            }
            let base = p.base_n;
            set(p, s * base);
        }
        out.push((name.to_string(), (ss / cnt.max(1) as f64).sqrt()));
    }
    out
}

/// Emulator error against direct DEM runs at other magnitudes (the `check` set).
#[derive(Clone, Debug, Serialize)]
pub struct CheckError {
    /// Effect run.
    pub kind: RunKind,
    /// Magnitude.
    pub magnitude: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Direct DEM PLC draught, N.
    pub dem_n: f64,
    /// Effect the emulator predicts (emulated − baseline), N.
    pub emulated_effect_n: f64,
    /// Effect the DEM produced (direct − same-seed baseline), N.
    pub dem_effect_n: f64,
}

/// Compares the emulator with the check runs (same configuration and seed).
pub fn check_errors(em: &Emulator, twin: &RunCache, check: &RunCache) -> Vec<CheckError> {
    let mut out = Vec::new();
    for r in &check.runs {
        let Some(i) = em.index(r.frequency_hz, r.speed_kmh) else {
            continue;
        };
        let mut m = Magnitudes::default();
        match r.kind {
            RunKind::Strength => m.strength = r.magnitude - 1.0,
            RunKind::Depth => m.depth = r.magnitude,
            RunKind::Friction => m.friction = r.magnitude,
            RunKind::Base => continue,
        }
        // Effects relative to the same-seed baseline: the check is of the emulator's
        // linearity, not of the packing noise.
        let Some(b0) = twin
            .find(RunKind::Base, r.frequency_hz, r.speed_kmh)
            .into_iter()
            .find(|b| b.seed == r.seed)
        else {
            continue;
        };
        out.push(CheckError {
            kind: r.kind,
            magnitude: r.magnitude,
            frequency_hz: r.frequency_hz,
            speed_kmh: r.speed_kmh,
            dem_n: r.plc_draught_n,
            emulated_effect_n: em.hitch(i, &m) - em.points[i].base_n,
            dem_effect_n: r.plc_draught_n - b0.plc_draught_n,
        });
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::gap::cache::{CacheConfig, SCHEMA};

    /// A synthetic cache with a known structure (for unit tests of the whole pipeline).
    pub fn synthetic_cache(set: &str, seed: u64, wobble: f64) -> RunCache {
        let mut runs = Vec::new();
        let mut k = 0u64;
        for &f in &[5.0, 9.75, 12.5] {
            for &v in &[1.0, 2.0, 4.0] {
                k += 1;
                let w = 1.0 + wobble * ((k * 7 % 5) as f64 - 2.0) / 100.0;
                let base = w * (12_000.0 + 2_500.0 * v - 300.0 * f + 40.0 * f * v);
                let run = |kind, magnitude, plc: f64, s| CachedRun {
                    kind,
                    magnitude,
                    seed: s,
                    frequency_hz: f,
                    speed_kmh: v,
                    plc_draught_n: plc,
                    tool_draught_n: plc,
                    draught_se_n: 100.0,
                    vertical_n: 0.0,
                    bulk_density_fresh: 1500.0,
                    sim_time_s: 5.0,
                    wall_s: 1.0,
                };
                runs.push(run(RunKind::Base, 0.0, base, seed));
                runs.push(run(RunKind::Base, 0.0, base * 1.02, seed + 1));
                // Cohesive share falls with speed; depth sensitivity grows with it.
                runs.push(run(
                    RunKind::Strength,
                    1.3,
                    base + 0.3 * (0.7 - 0.05 * v) * base,
                    seed,
                ));
                runs.push(run(
                    RunKind::Depth,
                    0.03,
                    base + 0.03 * base * (6.0 + 0.6 * v),
                    seed,
                ));
                if velocity_ratio(f, v, 0.011) > 1.0 {
                    runs.push(run(
                        RunKind::Friction,
                        0.4,
                        base - 0.4 * 0.35 * base * (1.0 - 1.0 / velocity_ratio(f, v, 0.011)),
                        seed,
                    ));
                }
            }
        }
        RunCache {
            schema: SCHEMA,
            set: set.into(),
            description: "synthetic".into(),
            config: CacheConfig {
                soil: "clay".into(),
                shovel: "fork".into(),
                depth_m: 0.2,
                preset: "twin".into(),
                seed,
                amplitude_m: 0.011,
                hysteretic_damping: None,
                cohesion_scale: None,
                restitution_floor: None,
                base_radius_m: 0.02,
                window_travel_m: 0.8,
                max_warmup_travel_m: 0.0,
                kinematics: crate::gap::cache::KINEMATICS_VERSION,
                soil_shape: "spheres, tile 0.20 m".into(),
            },
            runs,
        }
    }

    #[test]
    fn emulator_columns_from_runs() {
        let c = synthetic_cache("twin", 1, 0.0);
        let em = Emulator::from_cache(&c).unwrap();
        assert_eq!(em.points.len(), 9);
        let i = em.index(5.0, 4.0).unwrap();
        assert_eq!(
            em.points[i].d_friction, 0.0,
            "Vr < 1 → no friction response"
        );
        let j = em.index(12.5, 1.0).unwrap();
        assert!(em.points[j].d_friction < 0.0);
        let m = Magnitudes {
            offset: 500.0,
            ..Magnitudes::default()
        };
        assert!((em.plc_draught(j, &m) - em.points[j].base_n - 500.0).abs() < 1e-9);
        assert!((em.seed_sd_rel - 0.02 / 2f64.sqrt() * 1.0).abs() < 0.003);
        // A second packing's strength run counts against its own baseline: drawing twice
        // the first's effect, it makes the column 1.5 times as large.
        let mut two = c.clone();
        let extra: Vec<CachedRun> = c
            .runs
            .iter()
            .filter(|r| r.kind == RunKind::Strength)
            .map(|r| {
                let b1 = c.find(RunKind::Base, r.frequency_hz, r.speed_kmh);
                let (b_1, b_2) = (b1[0].plc_draught_n, b1[1].plc_draught_n);
                CachedRun {
                    seed: 2,
                    plc_draught_n: b_2 + 2.0 * (r.plc_draught_n - b_1),
                    ..r.clone()
                }
            })
            .collect();
        two.runs.extend(extra);
        let em2 = Emulator::from_cache(&two).unwrap();
        for (p, q) in em.points.iter().zip(&em2.points) {
            assert!(
                (q.d_strength / p.d_strength - 1.5).abs() < 1e-9,
                "{} against {}",
                q.d_strength,
                p.d_strength
            );
            assert_eq!(q.d_depth, p.d_depth);
        }
        let mut bad = c.clone();
        bad.runs.retain(|r| r.kind != RunKind::Depth);
        assert!(Emulator::from_cache(&bad)
            .unwrap_err()
            .to_string()
            .contains("depth"));
    }
}

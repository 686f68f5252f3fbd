//! The diagnosis proper, on steady operating points.
//!
//! 1. **Align**: every field point is matched with the twin's point at the same setpoints;
//!    both are PLC steady means (the twin's through its own PLC measurement model).
//!    Residual r = field − twin, with σ² = (field repeatability × field)² + SE(twin)² +
//!    quantisation²/12.
//! 2. **Where**: per point, per frequency and speed level, bias, drift over run order.
//! 3. **Which**: every library effect and every pair is fitted by bounded weighted least
//!    squares (bounds = priors) on calibration folds and scored on held-out folds (leave one
//!    frequency out, leave one speed out; never random points). A model is *admissible* when
//!    it cuts the held-out RMSE by at least [`MIN_CV_REDUCTION`], beats the twin as is by
//!    ΔBIC > 2 and leaves no significant lack of fit (χ² below its 99 % quantile). The best
//!    admissible single wins; a pair only with strong evidence (Bayes factor > 20 over it).
//!    No significant gap → "none"; a gap no admissible model explains → "unexplained".
//!    Auxiliary rows (standstill, tow: [`PointKind`]) are calibration data in every fold,
//!    never held out; when they show a gap themselves, a model holding an effect they
//!    measure (offset, rolling resistance) may instead pass the held-out test by predicting
//!    the held-out digging points within the noise ([`heldout_within_noise`]): the gap it
//!    explains can sit in the auxiliary rows alone, where no held-out reduction exists.
//! 4. **Confidence**: every model's evidence (the GLS likelihood integrated over the prior
//!    range of its magnitudes) gives posterior probabilities; the equally-good group is the
//!    rest of the 95 % credible set, and an attribution is *confident* only with posterior
//!    ≥ 0.95, no magnitude pinned on a prior bound against the data (prior–data conflict)
//!    and a twin column of physical sign. Held-out error ranks; the posterior says how sure.
//! 5. **Identifiability**: cosines of the columns on the observed design, the condition
//!    number, profile likelihoods, the smallest detectable magnitude of each effect; confounded
//!    pairs with the experiment that separates them.
//! 6. **Generic alternatives**: the library can never be complete for "something adds a
//!    constant force" or "something scales the draught". Each effect of the reported model is
//!    replaced by a generic constant and by a generic scale of the twin's own draught (its
//!    magnitude prior = the effect's prior mapped onto the generic column, so the Bayes factor
//!    weighs shape only); where the replacement stays in the 95 % credible set of the two
//!    (same GLS noise model, same [`CONFIDENT`] level as "equally good"), the effect is not
//!    identifiable against unmodelled effects of that class: reported, never confident.
//! 7. **Shrinkage**: held-out gap before and after the chosen model, fold SEs.

use super::candidates::{separating_experiment_given, AuxRows, Effect, Generic};
use super::emulator::{Emulator, Magnitudes};
use super::field::{levels, FieldPoint, PointKind};
use super::linalg::{bounded_lsq, chi2_quantile, log_evidence, t975};
use super::{GapError, Result};
use serde::Serialize;

/// Smallest held-out RMSE reduction that counts as explaining the gap.
pub const MIN_CV_REDUCTION: f64 = 0.3;
/// Cosine above which two columns are practically indistinguishable on the design.
pub const CONFOUND_COSINE: f64 = 0.95;
/// Posterior probability an attribution needs to be called confident (and the level of
/// the credible set reported as the equally-good group).
pub const CONFIDENT: f64 = 0.95;
/// ln Bayes factor a pair needs over the best single: e³ ≈ 20, "strong" (Kass & Raftery
/// 1995, 2 ln B > 6).
pub const STRONG_LOG_BF: f64 = 3.0;
/// PLC draught resolution, N.
const QUANTUM_N: f64 = 10.0;
/// Noise of an auxiliary (standstill or tow) reading, 1 SD, N, on top of the PLC
/// quantisation: the shovel is lifted, so there is no soil variability and no twin packing
/// spread, only the load cell. 50 N ≈ 0.1 % of a 50 kN strain-gauge cell's full scale, a
/// typical zero-repeatability class (an assumption, not a datasheet figure of this machine).
pub const AUX_SENSOR_SD_N: f64 = 50.0;

/// Held-out blocks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Holdout {
    /// Leave one frequency out.
    Frequency,
    /// Leave one speed out.
    Speed,
    /// Both schemes, every point held out twice.
    Both,
}

impl Holdout {
    /// Parses `frequency`, `speed` or `both`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "frequency" => Ok(Holdout::Frequency),
            "speed" => Ok(Holdout::Speed),
            "both" => Ok(Holdout::Both),
            _ => Err(GapError::Design(format!(
                "unknown holdout '{s}': use frequency, speed or both"
            ))),
        }
    }
}

/// Options of a diagnosis.
#[derive(Clone, Debug, Serialize)]
pub struct Options {
    /// Held-out blocks.
    pub holdout: Holdout,
    /// Assumed repeatability of a field steady mean (fraction, 1 SD).
    pub field_noise_frac: f64,
    /// The library to choose from.
    pub library: Vec<Effect>,
    /// Assumed model-form level discrepancy of the twin, fraction of its draught (1 SD),
    /// common to all points: the coarse twin's level moves with its grain size (a 10 %
    /// larger grain draws about 20 % more), so a level gap within this is noise, not an
    /// effect. 0 = none (the twin's packing spread only).
    pub level_sd_frac: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            holdout: Holdout::Both,
            field_noise_frac: 0.02,
            library: Effect::ALL.to_vec(),
            level_sd_frac: 0.0,
        }
    }
}

/// One aligned operating point.
#[derive(Clone, Debug, Serialize)]
pub struct Obs {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Run order.
    pub order: usize,
    /// Field draught, N.
    pub field_n: f64,
    /// Twin PLC draught, N.
    pub twin_n: f64,
    /// SE of the twin mean, N.
    pub twin_se_n: f64,
    /// 1-SD uncertainty of the residual independent between points, N.
    pub sigma_n: f64,
    /// 1-SD of the twin's packing scale common to all points, N (fully correlated).
    pub common_n: f64,
    /// Field − twin, N.
    pub residual_n: f64,
    /// Index into the emulator (meaningless at an auxiliary row: [`AUX_ROW`]).
    #[serde(skip)]
    pub em: usize,
    /// Digging point or auxiliary row (standstill, tow).
    #[serde(skip_serializing_if = "PointKind::is_dig")]
    pub kind: PointKind,
}

/// Emulator index of an auxiliary row: it has no twin operating point (any use of it as an
/// index is a bug and fails loudly).
pub const AUX_ROW: usize = usize::MAX;

impl Obs {
    /// The effect's residual column here (the emulator's at a digging point, the exact one at
    /// an auxiliary row).
    pub fn column(&self, em: &Emulator, e: Effect) -> f64 {
        e.column_at(em, self.kind, self.em)
    }

    /// The generic signature's column here (0 at auxiliary rows).
    pub fn generic_column(&self, em: &Emulator, g: Generic) -> f64 {
        g.column_at(em, self.kind, self.em)
    }
}

/// Which auxiliary rows the observations hold.
pub fn aux_rows(obs: &[Obs]) -> AuxRows {
    AuxRows {
        standstill: obs.iter().any(|o| o.kind == PointKind::Standstill),
        tow: obs.iter().any(|o| o.kind == PointKind::Tow),
    }
}

/// Aligns field points with the twin's. `level_sd_frac`: see [`Options::level_sd_frac`].
pub fn align(
    field: &[FieldPoint],
    em: &Emulator,
    noise_frac: f64,
    level_sd_frac: f64,
) -> Result<Vec<Obs>> {
    if !(noise_frac.is_finite() && noise_frac >= 0.0) {
        return Err(GapError::Design(format!(
            "field noise {noise_frac} must be >= 0"
        )));
    }
    if !(level_sd_frac.is_finite() && (0.0..=1.0).contains(&level_sd_frac)) {
        return Err(GapError::Design(format!(
            "model-form level SD (`--level-sd`) {level_sd_frac} must be a fraction of the twin's draught in 0..=1 (e.g. 0.15 for 15 %)"
        )));
    }
    field
        .iter()
        .map(|p| {
            if p.kind.is_aux() {
                // Exact: the twin reads 0 N with the shovel lifted, with no packing spread.
                let sigma = (AUX_SENSOR_SD_N.powi(2) + QUANTUM_N.powi(2) / 12.0).sqrt();
                return Ok(Obs {
                    frequency_hz: p.frequency_hz,
                    speed_kmh: p.speed_kmh,
                    order: p.order,
                    field_n: p.draught_n,
                    twin_n: 0.0,
                    twin_se_n: 0.0,
                    sigma_n: sigma,
                    common_n: 0.0,
                    residual_n: p.draught_n,
                    em: AUX_ROW,
                    kind: p.kind,
                });
            }
            let i = em.index(p.frequency_hz, p.speed_kmh).ok_or_else(|| {
                GapError::Cache(format!(
                    "no twin run at {} Hz, {} km/h (set '{}'); run `twin gap sweep --field <this file>`",
                    p.frequency_hz, p.speed_kmh, em.set
                ))
            })?;
            let twin = em.points[i].base_n;
            let (se, packing) = em.base_se_split(i);
            // Both are proportional to the twin's draught, so they add as one common column.
            let common = packing.hypot(level_sd_frac * twin);
            let sigma = ((noise_frac * p.draught_n).powi(2) + se * se + QUANTUM_N.powi(2) / 12.0).sqrt();
            Ok(Obs {
                frequency_hz: p.frequency_hz,
                speed_kmh: p.speed_kmh,
                order: p.order,
                field_n: p.draught_n,
                twin_n: twin,
                twin_se_n: se,
                sigma_n: sigma,
                common_n: common,
                residual_n: p.draught_n - twin,
                em: i,
                kind: PointKind::Dig,
            })
        })
        .collect()
}

/// A held-out block.
#[derive(Clone, Debug, Serialize)]
pub struct Fold {
    /// E.g. "frequency 9.75 Hz".
    pub name: String,
    /// Scheme.
    pub scheme: Holdout,
    /// Held-out observation indices.
    pub held: Vec<usize>,
}

/// The folds of a holdout scheme; needs two levels or more and at least three calibration
/// points in every fold. Only digging points are held out or counted: auxiliary rows are
/// calibration data in every fold (they are not operating points of any level).
pub fn folds(obs: &[Obs], h: Holdout) -> Result<Vec<Fold>> {
    let mut out = Vec::new();
    let dig: Vec<usize> = (0..obs.len()).filter(|&i| !obs[i].kind.is_aux()).collect();
    let schemes: &[Holdout] = match h {
        Holdout::Both => &[Holdout::Frequency, Holdout::Speed],
        Holdout::Frequency => &[Holdout::Frequency],
        Holdout::Speed => &[Holdout::Speed],
    };
    for &s in schemes {
        let key = |o: &Obs| {
            if s == Holdout::Frequency {
                o.frequency_hz
            } else {
                o.speed_kmh
            }
        };
        let lv = levels(dig.iter().map(|&i| key(&obs[i])));
        let (what, unit) = if s == Holdout::Frequency {
            ("frequency", "Hz")
        } else {
            ("speed", "km/h")
        };
        if lv.len() < 2 {
            return Err(GapError::Design(format!(
                "leave-one-{what}-out needs two {what} levels or more; the data has {}",
                lv.len()
            )));
        }
        for l in lv {
            let held: Vec<usize> = dig
                .iter()
                .copied()
                .filter(|&i| (key(&obs[i]) - l).abs() < 1e-6)
                .collect();
            if dig.len() - held.len() < 3 {
                return Err(GapError::Design(format!(
                    "holding out {what} {l} {unit} leaves {} calibration points (3 needed)",
                    dig.len() - held.len()
                )));
            }
            out.push(Fold {
                name: format!("{what} {l} {unit}"),
                scheme: s,
                held,
            });
        }
    }
    Ok(out)
}

/// Fit and held-out score of one model (a set of effects; empty = the twin as is).
#[derive(Clone, Debug, Serialize)]
pub struct ModelScore {
    /// Effects in the model.
    pub effects: Vec<Effect>,
    /// Magnitudes fitted on all points.
    pub theta: Vec<f64>,
    /// Which sit on a prior bound.
    pub at_bound: Vec<bool>,
    /// χ² of the fit on all points.
    pub chi2: f64,
    /// BIC with known σ: χ² + k ln n.
    pub bic: f64,
    /// Log marginal likelihood with the magnitudes uniform on their priors (GLS Gaussian
    /// likelihood, constants common to all models dropped).
    pub log_evidence: f64,
    /// Lack of fit: χ² below its 99 % quantile with n − k degrees of freedom.
    pub fits: bool,
    /// Held-out RMSE, N.
    pub cv_rmse: f64,
    /// Held-out RMSE reduction against the twin as is (fraction).
    pub cv_reduction: f64,
    /// Held-out RMSE per fold, N.
    pub fold_rmse: Vec<f64>,
    /// Held-out predictions of the residual: (fold, observation, prediction).
    #[serde(skip)]
    pub heldout: Vec<(usize, usize, f64)>,
    /// Fold fits (magnitudes per fold).
    #[serde(skip)]
    pub fold_theta: Vec<Vec<f64>>,
    /// Passes every admissibility test.
    pub admissible: bool,
}

/// Whitens vectors over the observations `idx` with the residual covariance
/// Σ = diag(σ²) + c cᵀ (c = the twin's common packing scale): returns L⁻¹ v for Σ = L Lᵀ, so
/// unit-weight least squares on the result is generalised least squares.
pub fn whiten(obs: &[Obs], idx: &[usize], vecs: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let m = idx.len();
    let cov = nalgebra::DMatrix::from_fn(m, m, |a, b| {
        let (oa, ob) = (&obs[idx[a]], &obs[idx[b]]);
        oa.common_n * ob.common_n + if a == b { oa.sigma_n.powi(2) } else { 0.0 }
    });
    let chol = nalgebra::linalg::Cholesky::new(cov).expect("covariance is positive definite");
    let l = chol.l();
    vecs.iter()
        .map(|v| {
            let z = l
                .solve_lower_triangular(&nalgebra::DVector::from_column_slice(v))
                .expect("triangular solve");
            z.iter().copied().collect()
        })
        .collect()
}

fn columns(em: &Emulator, obs: &[Obs], effects: &[Effect], idx: &[usize]) -> Vec<Vec<f64>> {
    effects
        .iter()
        .map(|e| idx.iter().map(|&i| obs[i].column(em, *e)).collect())
        .collect()
}

/// Whitened columns and residual over `idx`.
fn whitened(
    em: &Emulator,
    obs: &[Obs],
    effects: &[Effect],
    idx: &[usize],
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut cols = columns(em, obs, effects, idx);
    cols.push(idx.iter().map(|&i| obs[i].residual_n).collect());
    let mut wv = whiten(obs, idx, &cols);
    let y = wv.pop().expect("residual column");
    (wv, y)
}

fn fit_on(em: &Emulator, obs: &[Obs], effects: &[Effect], idx: &[usize]) -> super::linalg::Bounded {
    let (wv, y) = whitened(em, obs, effects, idx);
    let w = vec![1.0; idx.len()];
    let b: Vec<(f64, f64)> = effects.iter().map(|e| e.bounds()).collect();
    bounded_lsq(&wv, &y, &w, &b)
}

/// Fits a model on all points and scores it on the folds.
pub fn score_model(
    em: &Emulator,
    obs: &[Obs],
    folds: &[Fold],
    effects: &[Effect],
    null_cv: Option<f64>,
) -> ModelScore {
    let n = obs.len();
    let all: Vec<usize> = (0..n).collect();
    let full = fit_on(em, obs, effects, &all);
    let log_evidence = {
        let (wv, y) = whitened(em, obs, effects, &all);
        let b: Vec<(f64, f64)> = effects.iter().map(|e| e.bounds()).collect();
        log_evidence(&wv, &y, &b)
    };
    let k = effects.len();
    let mut heldout = Vec::new();
    let mut fold_rmse = Vec::new();
    let mut fold_theta = Vec::new();
    let mut sse = 0.0;
    let mut cnt = 0usize;
    for (fi, f) in folds.iter().enumerate() {
        let train: Vec<usize> = all
            .iter()
            .copied()
            .filter(|i| !f.held.contains(i))
            .collect();
        let fit = fit_on(em, obs, effects, &train);
        let mut s = 0.0;
        for &i in &f.held {
            let p: f64 = effects
                .iter()
                .zip(&fit.theta)
                .map(|(e, t)| obs[i].column(em, *e) * t)
                .sum();
            let e = obs[i].residual_n - p;
            s += e * e;
            heldout.push((fi, i, p));
        }
        sse += s;
        cnt += f.held.len();
        fold_rmse.push((s / f.held.len() as f64).sqrt());
        fold_theta.push(fit.theta);
    }
    let cv_rmse = (sse / cnt.max(1) as f64).sqrt();
    let dof = n.saturating_sub(k).max(1) as f64;
    let fits = full.chi2 <= chi2_quantile(dof, 0.99);
    ModelScore {
        effects: effects.to_vec(),
        theta: full.theta,
        at_bound: full.at_bound,
        chi2: full.chi2,
        bic: full.chi2 + k as f64 * (n as f64).ln(),
        log_evidence,
        fits,
        cv_rmse,
        cv_reduction: null_cv.map(|c| 1.0 - cv_rmse / c).unwrap_or(0.0),
        fold_rmse,
        heldout,
        fold_theta,
        admissible: false,
    }
}

/// Whether the auxiliary rows alone show a gap: the twin as is (0 N) misfits them, χ² above
/// its 99 % quantile (their noise is independent between rows). Always false without them.
pub fn aux_gap_significant(obs: &[Obs]) -> bool {
    let aux: Vec<&Obs> = obs.iter().filter(|o| o.kind.is_aux()).collect();
    if aux.is_empty() {
        return false;
    }
    let c: f64 = aux.iter().map(|o| (o.residual_n / o.sigma_n).powi(2)).sum();
    c > chi2_quantile(aux.len() as f64, 0.99)
}

/// Whether a model holds an effect whose column is non-zero at an auxiliary row of `obs`
/// (the offset at standstill or tow, rolling resistance on tow): an effect those rows
/// measure directly. Always false without auxiliary rows.
pub fn aux_measured(obs: &[Obs], em: &Emulator, effects: &[Effect]) -> bool {
    obs.iter()
        .filter(|o| o.kind.is_aux())
        .any(|o| effects.iter().any(|&e| o.column(em, e) != 0.0))
}

/// The held-out test for a model whose magnitudes the auxiliary rows fix: its held-out
/// predictions at the digging points stay within the noise, i.e. the GLS χ² of the held-out
/// errors (whitened per fold, summed over each scheme's folds, averaged over the schemes)
/// is below the 99 % quantile for the digging points. Why not the RMSE cut: once a
/// standstill row fixes an offset, the digging points may hold a smaller gap than the
/// offset (a twin error of the other sign, within its packing uncertainty), so removing the
/// offset raises their unweighted RMSE although every row is fitted within the noise.
pub fn heldout_within_noise(obs: &[Obs], folds: &[Fold], m: &ModelScore) -> bool {
    let mut per: Vec<(Holdout, f64)> = Vec::new();
    for (fi, f) in folds.iter().enumerate() {
        let err: Vec<f64> = m
            .heldout
            .iter()
            .filter(|h| h.0 == fi)
            .map(|h| obs[h.1].residual_n - h.2)
            .collect();
        let z = whiten(obs, &f.held, std::slice::from_ref(&err));
        let c: f64 = z[0].iter().map(|x| x * x).sum();
        match per.iter_mut().find(|p| p.0 == f.scheme) {
            Some(p) => p.1 += c,
            None => per.push((f.scheme, c)),
        }
    }
    if per.is_empty() {
        return false;
    }
    let n_dig = obs.iter().filter(|o| !o.kind.is_aux()).count() as f64;
    let mean = per.iter().map(|p| p.1).sum::<f64>() / per.len() as f64;
    mean <= chi2_quantile(n_dig, 0.99)
}

/// Mean with a 95 % interval.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Interval {
    /// Estimate.
    pub mean: f64,
    /// Lower 95 % bound.
    pub lo: f64,
    /// Upper 95 % bound.
    pub hi: f64,
}

/// Residual on one level of a factor.
#[derive(Clone, Debug, Serialize)]
pub struct LevelGap {
    /// Level value.
    pub level: f64,
    /// Mean residual with a 95 % interval (from the σ model), N.
    pub residual: Interval,
    /// Mean relative residual, %.
    pub relative_pct: f64,
}

/// Where the gap lies.
#[derive(Clone, Debug, Serialize)]
pub struct Breakdown {
    /// Mean residual with a t interval from the residuals' spread, N.
    pub bias: Interval,
    /// Mean relative residual, %.
    pub bias_pct: f64,
    /// RMS residual, N.
    pub rms_n: f64,
    /// χ² of the twin as is.
    pub chi2_null: f64,
    /// 99 % quantile it is compared with.
    pub chi2_null_limit: f64,
    /// The gap exceeds the noise.
    pub significant: bool,
    /// By frequency.
    pub by_frequency: Vec<LevelGap>,
    /// By speed.
    pub by_speed: Vec<LevelGap>,
    /// Slope of the relative residual over run order, % per run, with 95 % interval.
    pub drift_pct_per_run: Interval,
    /// Largest |field power − draught × speed| / power (consistency of the field file).
    pub power_consistency: Option<f64>,
}

fn level_gaps(obs: &[Obs], key: impl Fn(&Obs) -> f64) -> Vec<LevelGap> {
    levels(obs.iter().map(&key))
        .into_iter()
        .map(|l| {
            let g: Vec<&Obs> = obs.iter().filter(|o| (key(o) - l).abs() < 1e-6).collect();
            let n = g.len() as f64;
            let m = g.iter().map(|o| o.residual_n).sum::<f64>() / n;
            let se = g.iter().map(|o| o.sigma_n.powi(2)).sum::<f64>().sqrt() / n;
            LevelGap {
                level: l,
                residual: Interval {
                    mean: m,
                    lo: m - 1.96 * se,
                    hi: m + 1.96 * se,
                },
                relative_pct: 100.0 * g.iter().map(|o| o.residual_n / o.twin_n).sum::<f64>() / n,
            }
        })
        .collect()
}

/// Where the gap lies: over the digging points (auxiliary rows are calibration readings with
/// no twin draught to be relative to, and belong to no frequency or speed level); only the
/// significance χ² takes every row, since the twin as is must fit them too.
pub fn breakdown(obs_all: &[Obs], field: &[FieldPoint]) -> Breakdown {
    let all: Vec<usize> = (0..obs_all.len()).collect();
    let r_all: Vec<f64> = obs_all.iter().map(|o| o.residual_n).collect();
    let chi2_null: f64 = whiten(obs_all, &all, std::slice::from_ref(&r_all))[0]
        .iter()
        .map(|z| z * z)
        .sum();
    let lim = chi2_quantile(obs_all.len() as f64, 0.99);
    let obs: Vec<Obs> = obs_all
        .iter()
        .filter(|o| !o.kind.is_aux())
        .cloned()
        .collect();
    let obs = &obs[..];
    let n = obs.len() as f64;
    let r: Vec<f64> = obs.iter().map(|o| o.residual_n).collect();
    let m = r.iter().sum::<f64>() / n;
    let sd = if obs.len() > 1 {
        (r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    let h = t975(obs.len().saturating_sub(1)) * sd / n.sqrt();
    // Drift: least-squares slope of the relative residual on run order.
    let x: Vec<f64> = obs.iter().map(|o| o.order as f64).collect();
    let y: Vec<f64> = obs
        .iter()
        .map(|o| 100.0 * o.residual_n / o.twin_n)
        .collect();
    let (xm, ym) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|a| (a - xm).powi(2)).sum();
    let slope = if sxx > 0.0 {
        x.iter()
            .zip(&y)
            .map(|(a, b)| (a - xm) * (b - ym))
            .sum::<f64>()
            / sxx
    } else {
        0.0
    };
    let res2: f64 = x
        .iter()
        .zip(&y)
        .map(|(a, b)| (b - ym - slope * (a - xm)).powi(2))
        .sum();
    let se_slope = if obs.len() > 2 && sxx > 0.0 {
        (res2 / (n - 2.0) / sxx).sqrt()
    } else {
        f64::NAN
    };
    let ts = t975(obs.len().saturating_sub(2));
    let power = field
        .iter()
        .filter(|p| !p.kind.is_aux())
        .filter_map(|p| {
            p.drawbar_kw
                .map(|kw| ((kw - p.draught_n * p.speed_kmh / 3600.0) / kw).abs())
        })
        .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))));
    Breakdown {
        bias: Interval {
            mean: m,
            lo: m - h,
            hi: m + h,
        },
        bias_pct: 100.0 * obs.iter().map(|o| o.residual_n / o.twin_n).sum::<f64>() / n,
        rms_n: (r.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        chi2_null,
        chi2_null_limit: lim,
        significant: chi2_null > lim,
        by_frequency: level_gaps(obs, |o| o.frequency_hz),
        by_speed: level_gaps(obs, |o| o.speed_kmh),
        drift_pct_per_run: Interval {
            mean: slope,
            lo: slope - ts * se_slope,
            hi: slope + ts * se_slope,
        },
        power_consistency: power,
    }
}

/// A pair the design cannot tell apart.
#[derive(Clone, Debug, Serialize)]
pub struct Confounded {
    /// First effect.
    pub a: Effect,
    /// Second effect.
    pub b: Effect,
    /// Weighted (uncentred) cosine of their columns on the design.
    pub cosine: f64,
    /// The experiment that would separate them.
    pub experiment: String,
}

/// Profile likelihood of one magnitude.
#[derive(Clone, Debug, Serialize)]
pub struct Profile {
    /// Effect profiled.
    pub effect: Effect,
    /// Nuisance effect optimised at each grid value (None: single).
    pub nuisance: Option<Effect>,
    /// Grid of magnitudes.
    pub grid: Vec<f64>,
    /// Δχ² along it.
    pub delta_chi2: Vec<f64>,
    /// 95 % profile interval (Δχ² ≤ 3.84) within the prior.
    pub interval: (f64, f64),
    /// Interval covers more than half of the prior range.
    pub flat: bool,
}

/// Identifiability on the observed design.
#[derive(Clone, Debug, Serialize)]
pub struct Identifiability {
    /// Effects whose columns are non-zero on the design.
    pub effects: Vec<Effect>,
    /// Cosine matrix (same order).
    pub cosine: Vec<Vec<f64>>,
    /// Condition number of the unit-normalised weighted column matrix.
    pub condition_number: f64,
    /// Confounded pairs.
    pub confounded: Vec<Confounded>,
    /// Effects the data cannot see at all, and why.
    pub invisible: Vec<(Effect, String)>,
    /// Single-effect profiles.
    pub profiles: Vec<Profile>,
    /// Profiles of the chosen effect with each confounder free.
    pub pair_profiles: Vec<Profile>,
    /// Per visible effect, the smallest magnitude whose gap alone exceeds the 99 % noise
    /// limit on this design; effects that cannot reach it within their prior are
    /// undetectable here, and a "none" verdict says nothing about them.
    pub detection_limits: Vec<DetectionLimit>,
    /// DEM-derived columns whose sign contradicts the physics at most observed points: the
    /// twin's response to that effect is not trustworthy, so no confident attribution to it.
    pub physics_flags: Vec<(Effect, String)>,
    /// Weighted cosine of every visible effect's column with each generic nuisance signature
    /// (a constant force, a scale of the twin's draught) on the design.
    pub generic_cosines: Vec<GenericCosine>,
    /// What the standstill and tow rows measured directly (absent without such rows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub auxiliary: Option<AuxFindings>,
}

/// What the auxiliary rows measured on their own, straight from the readings (no fit, no
/// emulator): the standstill mean is the load-cell offset, the tow mean less it the rolling
/// resistance (through the load-cell gain, within a few % of it).
#[derive(Clone, Debug, Serialize)]
pub struct AuxFindings {
    /// Which kinds are present.
    pub rows: AuxRows,
    /// Standstill rows.
    pub standstill_rows: usize,
    /// Tow rows.
    pub tow_rows: usize,
    /// Mean standstill reading = the load-cell offset, N, 95 % interval.
    pub offset_n: Option<Interval>,
    /// Mean tow reading = rolling resistance + offset, N, 95 % interval.
    pub tow_reading_n: Option<Interval>,
    /// Tow less standstill = rolling resistance ρW, N, 95 % interval (both kinds needed).
    pub rolling_n: Option<Interval>,
    /// The same in plain words (what the rows established, what is still missing).
    pub sentences: Vec<String>,
}

/// Mean of the readings of one auxiliary kind with its 95 % interval (σ known per row).
fn aux_mean(obs: &[Obs], kind: PointKind) -> Option<(Interval, f64, usize)> {
    let g: Vec<&Obs> = obs.iter().filter(|o| o.kind == kind).collect();
    if g.is_empty() {
        return None;
    }
    let n = g.len() as f64;
    let m = g.iter().map(|o| o.residual_n).sum::<f64>() / n;
    let se = g.iter().map(|o| o.sigma_n.powi(2)).sum::<f64>().sqrt() / n;
    Some((
        Interval {
            mean: m,
            lo: m - 1.96 * se,
            hi: m + 1.96 * se,
        },
        se,
        g.len(),
    ))
}

/// The auxiliary findings of the observations (None without standstill or tow rows).
pub fn aux_findings(obs: &[Obs]) -> Option<AuxFindings> {
    let rows = aux_rows(obs);
    if rows.none() {
        return None;
    }
    let still = aux_mean(obs, PointKind::Standstill);
    let tow = aux_mean(obs, PointKind::Tow);
    let ci = |i: &Interval| format!("95 % CI {:+.0} … {:+.0} N", i.lo, i.hi);
    let excludes_zero = |i: &Interval| i.lo > 0.0 || i.hi < 0.0;
    let mut sentences = Vec::new();
    let rolling = match (&still, &tow) {
        (Some((s, ss, _)), Some((t, st, _))) => {
            let m = t.mean - s.mean;
            let se = (ss * ss + st * st).sqrt();
            Some(Interval {
                mean: m,
                lo: m - 1.96 * se,
                hi: m + 1.96 * se,
            })
        }
        _ => None,
    };
    if let Some((s, _, k)) = &still {
        sentences.push(format!(
            "{k} standstill row(s) read {:+.0} N ({}) with no force on the hitch: {}; this separates the load-cell offset from rolling resistance and from any constant force while digging",
            s.mean,
            ci(s),
            if excludes_zero(s) {
                format!("a load-cell offset of {:+.0} N", s.mean)
            } else {
                "no load-cell offset beyond the sensor noise".to_string()
            }
        ));
    }
    if let Some((t, _, k)) = &tow {
        match &rolling {
            Some(r) => sentences.push(format!(
                "{k} tow row(s) with the shovel lifted read {:+.0} N; less the standstill offset, rolling resistance is {:+.0} N ({}, ρ = {:.3}){}; this separates rolling resistance from any constant force while digging",
                t.mean,
                r.mean,
                ci(r),
                r.mean / super::emulator::WHEEL_LOAD_N,
                if excludes_zero(r) { "" } else { ", none beyond the sensor noise" }
            )),
            None => sentences.push(format!(
                "{k} tow row(s) with the shovel lifted read {:+.0} N ({}): rolling resistance plus the load-cell offset; without a standstill row the two cannot be split (add a row of kind `standstill`: machine at rest, shovel lifted)",
                t.mean,
                ci(t)
            )),
        }
    } else {
        sentences.push("no tow row: rolling resistance cannot be told from a constant force while digging (add a row of kind `tow`: shovel lifted, driven)".to_string());
    }
    Some(AuxFindings {
        rows,
        standstill_rows: still.as_ref().map_or(0, |s| s.2),
        tow_rows: tow.as_ref().map_or(0, |t| t.2),
        offset_n: still.map(|s| s.0),
        tow_reading_n: tow.map(|t| t.0),
        rolling_n: rolling,
        sentences,
    })
}

/// Cosine of an effect's column with a generic signature on the design.
#[derive(Clone, Debug, Serialize)]
pub struct GenericCosine {
    /// Effect.
    pub effect: Effect,
    /// Generic signature.
    pub generic: Generic,
    /// Weighted (uncentred) cosine; |cos| ≥ [`CONFOUND_COSINE`]: aliased on this design.
    pub cosine: f64,
}

/// Smallest detectable magnitude of one effect.
#[derive(Clone, Debug, Serialize)]
pub struct DetectionLimit {
    /// Effect.
    pub effect: Effect,
    /// |magnitude| at which the effect's own gap reaches the 99 % χ² noise limit.
    pub magnitude: f64,
    /// Whether that magnitude lies within the prior.
    pub within_prior: bool,
}

/// Profile of `e` with `nuisance` re-fitted at each grid value.
pub fn profile(em: &Emulator, obs: &[Obs], e: Effect, nuisance: Option<Effect>) -> Profile {
    let (lo, hi) = e.bounds();
    let g = 41;
    let grid: Vec<f64> = (0..g)
        .map(|k| lo + (hi - lo) * k as f64 / (g - 1) as f64)
        .collect();
    let all: Vec<usize> = (0..obs.len()).collect();
    let w = vec![1.0; obs.len()];
    let mut vecs = vec![
        obs.iter().map(|o| o.residual_n).collect::<Vec<f64>>(),
        obs.iter().map(|o| o.column(em, e)).collect(),
    ];
    if let Some(u) = nuisance {
        vecs.push(obs.iter().map(|o| o.column(em, u)).collect());
    }
    let z = whiten(obs, &all, &vecs);
    let chi: Vec<f64> = grid
        .iter()
        .map(|&t| {
            let y: Vec<f64> = z[0].iter().zip(&z[1]).map(|(r, c)| r - t * c).collect();
            match nuisance {
                None => y.iter().map(|a| a * a).sum(),
                Some(u) => bounded_lsq(&[z[2].clone()], &y, &w, &[u.bounds()]).chi2,
            }
        })
        .collect();
    let min = chi.iter().cloned().fold(f64::INFINITY, f64::min);
    let d: Vec<f64> = chi.iter().map(|c| c - min).collect();
    let inside: Vec<f64> = grid
        .iter()
        .zip(&d)
        .filter(|(_, d)| **d <= 3.84)
        .map(|(g, _)| *g)
        .collect();
    let interval = (
        inside.first().copied().unwrap_or(lo),
        inside.last().copied().unwrap_or(hi),
    );
    Profile {
        effect: e,
        nuisance,
        flat: interval.1 - interval.0 > 0.5 * (hi - lo),
        grid,
        delta_chi2: d,
        interval,
    }
}

/// Column geometry and profiles.
pub fn identifiability(
    em: &Emulator,
    obs: &[Obs],
    library: &[Effect],
    chosen: &[Effect],
) -> Identifiability {
    let all: Vec<usize> = (0..obs.len()).collect();
    let aux = aux_rows(obs);
    let mut effects = Vec::new();
    let mut invisible = Vec::new();
    let mut cols = Vec::new();
    let mut detection_limits = Vec::new();
    let mut physics_flags = Vec::new();
    let q99 = chi2_quantile(obs.len() as f64, 0.99);
    for &e in library {
        let raw: Vec<f64> = obs.iter().map(|o| o.column(em, e)).collect();
        if let Some(sign) = e.expected_sign() {
            let nz: Vec<f64> = raw.iter().copied().filter(|x| x.abs() > 1e-9).collect();
            let wrong = nz.iter().filter(|x| **x * sign < 0.0).count();
            if !nz.is_empty() && 2 * wrong > nz.len() {
                physics_flags.push((
                    e,
                    format!(
                        "the twin's DEM response has the unphysical sign at {wrong} of {} points (expected {}): its fitted sign and size are not meaningful",
                        nz.len(),
                        if sign > 0.0 { "draught rising with the magnitude" } else { "draught falling with the magnitude" }
                    ),
                ));
            }
        }
        let c = whiten(obs, &all, std::slice::from_ref(&raw))
            .pop()
            .expect("one column");
        let norm = c.iter().map(|x| x * x).sum::<f64>().sqrt();
        if e.steady_identifiable() && norm >= 1e-9 {
            let (lo, hi) = e.bounds();
            let m = q99.sqrt() / norm;
            detection_limits.push(DetectionLimit {
                effect: e,
                magnitude: m,
                within_prior: m <= lo.abs().max(hi.abs()),
            });
        }
        if !e.steady_identifiable() {
            invisible.push((e, "a linear load-cell filter leaves steady means unchanged: identifiable only from setpoint steps (time series)".to_string()));
        } else if norm < 1e-9 {
            invisible.push((
                e,
                "its column is zero at every observed point (e.g. velocity ratio ≤ 1 everywhere)"
                    .to_string(),
            ));
        } else {
            effects.push(e);
            cols.push(c.iter().map(|x| x / norm).collect::<Vec<f64>>());
        }
    }
    let generic_cols: Vec<(Generic, Vec<f64>)> = Generic::ALL
        .iter()
        .map(|&g| {
            let raw: Vec<f64> = obs.iter().map(|o| o.generic_column(em, g)).collect();
            let c = whiten(obs, &all, std::slice::from_ref(&raw))
                .pop()
                .expect("one column");
            let norm = c.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
            (g, c.iter().map(|x| x / norm).collect())
        })
        .collect();
    let generic_cosines = effects
        .iter()
        .zip(&cols)
        .flat_map(|(&e, c)| {
            generic_cols.iter().map(move |(g, gc)| GenericCosine {
                effect: e,
                generic: *g,
                cosine: c.iter().zip(gc).map(|(x, y)| x * y).sum(),
            })
        })
        .collect();
    let k = effects.len();
    let cosine: Vec<Vec<f64>> = (0..k)
        .map(|a| {
            (0..k)
                .map(|b| cols[a].iter().zip(&cols[b]).map(|(x, y)| x * y).sum())
                .collect()
        })
        .collect();
    let mut confounded = Vec::new();
    for a in 0..k {
        for b in a + 1..k {
            if cosine[a][b].abs() >= CONFOUND_COSINE {
                confounded.push(Confounded {
                    a: effects[a],
                    b: effects[b],
                    cosine: cosine[a][b],
                    experiment: separating_experiment_given(effects[a], effects[b], aux),
                });
            }
        }
    }
    let condition_number = if k > 0 {
        let m = nalgebra::DMatrix::from_fn(obs.len(), k, |i, j| cols[j][i]);
        let sv = m.singular_values();
        let (mx, mn) = sv
            .iter()
            .fold((0.0f64, f64::INFINITY), |(a, b), &s| (a.max(s), b.min(s)));
        if mn > 0.0 {
            mx / mn
        } else {
            f64::INFINITY
        }
    } else {
        f64::NAN
    };
    let profiles = effects.iter().map(|&e| profile(em, obs, e, None)).collect();
    let mut pair_profiles = Vec::new();
    for &c in chosen {
        for &u in &effects {
            if u != c && chosen.len() == 1 {
                let ia = effects.iter().position(|x| *x == c);
                let ib = effects.iter().position(|x| *x == u);
                if let (Some(ia), Some(ib)) = (ia, ib) {
                    if cosine[ia][ib].abs() >= 0.9 {
                        pair_profiles.push(profile(em, obs, c, Some(u)));
                    }
                }
            }
        }
    }
    Identifiability {
        effects,
        cosine,
        condition_number,
        confounded,
        invisible,
        profiles,
        pair_profiles,
        detection_limits,
        physics_flags,
        generic_cosines,
        auxiliary: aux_findings(obs),
    }
}

/// One effect of a model checked against a generic nuisance signature.
#[derive(Clone, Debug, Serialize)]
pub struct GenericCheck {
    /// The model checked (the reported model, or an equally-good single).
    pub model: Vec<Effect>,
    /// Its member replaced by the generic signature.
    pub effect: Effect,
    /// The generic signature.
    pub generic: Generic,
    /// Weighted cosine of the effect's and the generic's columns on the design.
    pub cosine: f64,
    /// Generic magnitude in the replacement model, fitted on all points (N for a constant,
    /// fraction of the twin's draught for a scale).
    pub magnitude: f64,
    /// Prior range of the generic magnitude: the effect's prior mapped onto the generic
    /// column by the GLS projection, so both carry the same prior on the size of the gap
    /// they can explain and the Bayes factor weighs the shape of the columns only.
    pub prior: (f64, f64),
    /// ln Bayes factor of the model against the model with the effect replaced.
    pub log_bayes_factor: f64,
    /// Posterior probability of the model against the replacement (equal prior odds).
    pub probability: f64,
    /// The replacement stays in the [`CONFIDENT`] credible set of the two (probability <
    /// [`CONFIDENT`]): the data cannot tell the effect from unmodelled effects of the
    /// generic class, so it is never a confident attribution.
    pub indistinguishable: bool,
}

/// Replaces `e` in `model` by the generic signature `g` and compares the evidence (same
/// whitening and evidence integral as the ranking). `None` when the columns are orthogonal on
/// the design (the generic cannot mimic the effect at all).
pub fn generic_check(
    em: &Emulator,
    obs: &[Obs],
    model: &[Effect],
    e: Effect,
    g: Generic,
) -> Option<GenericCheck> {
    let pos = model.iter().position(|x| *x == e)?;
    let all: Vec<usize> = (0..obs.len()).collect();
    let raw = vec![
        obs.iter()
            .map(|o| o.generic_column(em, g))
            .collect::<Vec<f64>>(),
        obs.iter().map(|o| o.column(em, e)).collect(),
    ];
    let w = whiten(obs, &all, &raw);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let (gg, ge, ee) = (dot(&w[0], &w[0]), dot(&w[0], &w[1]), dot(&w[1], &w[1]));
    if gg <= 1e-300 || ee <= 1e-300 {
        return None;
    }
    let cosine = ge / (gg * ee).sqrt();
    if cosine.abs() < 1e-6 {
        return None;
    }
    // GLS projection of the effect's column on the generic one: θ·col ≈ (kθ)·generic.
    let k = ge / gg;
    let (lo, hi) = e.bounds();
    let prior = if k > 0.0 {
        (k * lo, k * hi)
    } else {
        (k * hi, k * lo)
    };
    let (wv, y) = whitened(em, obs, model, &all);
    let bounds: Vec<(f64, f64)> = model.iter().map(|x| x.bounds()).collect();
    let le_model = log_evidence(&wv, &y, &bounds);
    let mut wr = wv;
    wr[pos] = w[0].clone();
    let mut br = bounds;
    br[pos] = prior;
    let le_rep = log_evidence(&wr, &y, &br);
    let fit = bounded_lsq(&wr, &y, &vec![1.0; obs.len()], &br);
    let lbf = le_model - le_rep;
    let probability = 1.0 / (1.0 + (-lbf).exp());
    Some(GenericCheck {
        model: model.to_vec(),
        effect: e,
        generic: g,
        cosine,
        magnitude: fit.theta[pos],
        prior,
        log_bayes_factor: lbf,
        probability,
        indistinguishable: probability < CONFIDENT,
    })
}

/// Plain-words sentences for the generic classes that `model`'s effects cannot be told from:
/// "a constant force of +X N explains the data as well; A and B cannot be told apart from
/// each other or from any constant effect on these data; to separate them: …". The group
/// holds the model's indistinguishable members and the equally-good singles `eq` that the
/// same class mimics as well. The experiments named are those still missing from the data
/// (`aux`: the standstill and tow rows it holds).
pub fn generic_sentences(
    checks: &[GenericCheck],
    model: &[Effect],
    eq: &[Effect],
    aux: AuxRows,
) -> Vec<String> {
    let mut out = Vec::new();
    for g in Generic::ALL {
        let hit: Vec<&GenericCheck> = checks
            .iter()
            .filter(|c| c.generic == g && c.model == model && c.indistinguishable)
            .collect();
        let Some(first) = hit.first() else {
            continue;
        };
        let mut group: Vec<Effect> = hit.iter().map(|c| c.effect).collect();
        for c in checks.iter().filter(|c| {
            c.generic == g
                && c.indistinguishable
                && c.model.len() == 1
                && c.model != model
                && eq.contains(&c.effect)
        }) {
            if !group.contains(&c.effect) {
                group.push(c.effect);
            }
        }
        let join = |v: Vec<&str>, last: &str| -> String {
            match v.len() {
                0 => String::new(),
                1 => v[0].to_string(),
                n => format!("{}{last}{}", v[..n - 1].join(", "), v[n - 1]),
            }
        };
        let list = join(group.iter().map(|e| e.label()).collect(), " and ");
        let experiments: Vec<String> = group
            .iter()
            .map(|e| e.isolating_experiment_given(aux))
            .collect();
        let experiments = join(experiments.iter().map(|x| x.as_str()).collect(), " and ");
        out.push(format!(
            "{} explains the data {}; {list} cannot be told apart {}from {} on these data; to separate them: {experiments}",
            g.describe(first.magnitude),
            if first.probability < 1.0 - CONFIDENT {
                "better"
            } else {
                "as well"
            },
            if group.len() > 1 {
                "from each other or "
            } else {
                ""
            },
            g.class()
        ));
    }
    out
}

/// Posterior probability of one model.
#[derive(Clone, Debug, Serialize)]
pub struct ModelProbability {
    /// Effects (empty: the twin as is).
    pub effects: Vec<Effect>,
    /// Posterior probability.
    pub probability: f64,
}

fn normalise(terms: Vec<(Vec<Effect>, f64)>) -> Vec<ModelProbability> {
    let mx = terms.iter().map(|t| t.1).fold(f64::NEG_INFINITY, f64::max);
    let z: f64 = terms.iter().map(|t| (t.1 - mx).exp()).sum();
    let mut out: Vec<ModelProbability> = terms
        .into_iter()
        .map(|(effects, l)| ModelProbability {
            effects,
            probability: (l - mx).exp() / z,
        })
        .collect();
    out.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    out
}

/// Posterior over "the twin as is" and the single effects: evidence × prior, the prior
/// uniform over model sizes (½ on the twin as is, ½ shared by the K effects), so a longer
/// library does not by itself crowd out "nothing acts".
pub fn posterior_singles(null: &ModelScore, ranking: &[ModelScore]) -> Vec<ModelProbability> {
    let singles: Vec<&ModelScore> = ranking.iter().filter(|m| m.effects.len() == 1).collect();
    let k = singles.len().max(1) as f64;
    let mut terms = vec![(Vec::new(), 0.5f64.ln() + null.log_evidence)];
    terms.extend(
        singles
            .iter()
            .map(|m| (m.effects.clone(), (0.5 / k).ln() + m.log_evidence)),
    );
    normalise(terms)
}

/// Posterior over the twin as is, singles and pairs (⅓ of the prior on each size).
pub fn posterior_all(null: &ModelScore, ranking: &[ModelScore]) -> Vec<ModelProbability> {
    let count = |k: usize| {
        ranking
            .iter()
            .filter(|m| m.effects.len() == k)
            .count()
            .max(1) as f64
    };
    let (k1, k2) = (count(1), count(2));
    let third = (1.0f64 / 3.0).ln();
    let mut terms = vec![(Vec::new(), third + null.log_evidence)];
    terms.extend(ranking.iter().map(|m| {
        let prior = third - if m.effects.len() == 1 { k1 } else { k2 }.ln();
        (m.effects.clone(), prior + m.log_evidence)
    }));
    normalise(terms)
}

/// Smallest set of models, most probable first, holding at least `level` of the posterior.
pub fn credible_set(post: &[ModelProbability], level: f64) -> Vec<ModelProbability> {
    let mut acc = 0.0;
    let mut out = Vec::new();
    for p in post {
        out.push(p.clone());
        acc += p.probability;
        if acc >= level {
            break;
        }
    }
    out
}

/// Prior–data conflict of a fitted model: a magnitude held at a prior bound while the
/// unbounded fit is better by more than the 95 % χ² quantile (as many degrees of freedom
/// as magnitudes at a bound). The data then ask for a magnitude the physics rules out: a
/// larger or another cause, not this effect at the edge of its range.
pub fn prior_conflicts(em: &Emulator, obs: &[Obs], m: &ModelScore) -> Vec<String> {
    let nb = m.at_bound.iter().filter(|b| **b).count();
    if nb == 0 {
        return Vec::new();
    }
    let all: Vec<usize> = (0..obs.len()).collect();
    let (wv, y) = whitened(em, obs, &m.effects, &all);
    let free: Vec<(f64, f64)> = m.effects.iter().map(|_| (-1e12, 1e12)).collect();
    let unb = bounded_lsq(&wv, &y, &vec![1.0; obs.len()], &free);
    let d = m.chi2 - unb.chi2;
    if d <= chi2_quantile(nb as f64, 0.95) {
        return Vec::new();
    }
    m.effects
        .iter()
        .zip(&m.theta)
        .zip(&m.at_bound)
        .filter(|(_, b)| **b)
        .map(|((e, t), _)| {
            format!(
                "{} held at its prior bound ({}); unbounded, the fit improves by Δχ² = {:.1}: the data ask for a magnitude outside the physical range",
                e.name(),
                fmt_magnitude(*e, *t),
                d
            )
        })
        .collect()
}

/// The outcome.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The gap is within the noise: nothing to attribute.
    None,
    /// Attributed to library effect(s).
    Attributed,
    /// A significant gap that no admissible model explains (structured residual).
    Unexplained,
}

/// Held-out gap before and after the chosen model.
#[derive(Clone, Debug, Serialize)]
pub struct Shrinkage {
    /// Source: "emulator" or "DEM re-run".
    pub source: String,
    /// Held-out RMS gap before, N, and its fold SE.
    pub before_rmse: (f64, f64),
    /// After, N, and its fold SE.
    pub after_rmse: (f64, f64),
    /// Fraction of the held-out RMS gap removed, with a fold-jackknife SE.
    pub fraction_removed: (f64, f64),
    /// Per held-out prediction: (fold, observation, gap before, gap after), N.
    pub per_point: Vec<(usize, usize, f64, f64)>,
}

/// Shrinkage from held-out (before, after) pairs with fold labels.
pub fn shrinkage(
    source: &str,
    per_point: Vec<(usize, usize, f64, f64)>,
    nfolds: usize,
) -> Shrinkage {
    let rms = |v: &[(usize, usize, f64, f64)], after: bool| -> f64 {
        (v.iter()
            .map(|p| if after { p.3 * p.3 } else { p.2 * p.2 })
            .sum::<f64>()
            / v.len().max(1) as f64)
            .sqrt()
    };
    let fold_rms = |after: bool| -> Vec<f64> {
        (0..nfolds)
            .map(|f| {
                let s: Vec<_> = per_point.iter().copied().filter(|p| p.0 == f).collect();
                rms(&s, after)
            })
            .collect()
    };
    let se = |v: &[f64]| -> f64 {
        let n = v.len() as f64;
        if v.len() < 2 {
            return f64::NAN;
        }
        let m = v.iter().sum::<f64>() / n;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
    };
    let b = rms(&per_point, false);
    let a = rms(&per_point, true);
    let frac = if b > 0.0 { 1.0 - a / b } else { 0.0 };
    // Jackknife over folds for the fraction.
    let jk: Vec<f64> = (0..nfolds)
        .map(|f| {
            let s: Vec<_> = per_point.iter().copied().filter(|p| p.0 != f).collect();
            let (bb, aa) = (rms(&s, false), rms(&s, true));
            if bb > 0.0 {
                1.0 - aa / bb
            } else {
                0.0
            }
        })
        .collect();
    let nj = jk.len() as f64;
    let jm = jk.iter().sum::<f64>() / nj.max(1.0);
    let jse = if jk.len() > 1 {
        ((nj - 1.0) / nj * jk.iter().map(|x| (x - jm).powi(2)).sum::<f64>()).sqrt()
    } else {
        f64::NAN
    };
    Shrinkage {
        source: source.into(),
        before_rmse: (b, se(&fold_rms(false))),
        after_rmse: (a, se(&fold_rms(true))),
        fraction_removed: (frac, jse),
        per_point,
    }
}

/// A complete diagnosis.
#[derive(Clone, Debug, Serialize)]
pub struct Diagnosis {
    /// Options used.
    pub options: Options,
    /// Aligned points.
    pub points: Vec<Obs>,
    /// Where.
    pub breakdown: Breakdown,
    /// Folds.
    pub folds: Vec<Fold>,
    /// The twin as is.
    pub null: ModelScore,
    /// All models, best held-out RMSE first.
    pub ranking: Vec<ModelScore>,
    /// Outcome.
    pub verdict: Verdict,
    /// Chosen effects (attributed) or the best partial model (unexplained).
    pub chosen: Vec<Effect>,
    /// Their magnitudes (fit on all points).
    pub magnitudes: Magnitudes,
    /// Effects the data cannot rule out against the chosen one: the other members of the
    /// 95 % credible set of [`Diagnosis::posterior`].
    pub equally_good: Vec<Effect>,
    /// Posterior probabilities of "the twin as is" and of each single effect (magnitudes
    /// uniform on their priors; prior ½ on the twin as is, ½ shared by the effects), most
    /// probable first.
    pub posterior: Vec<ModelProbability>,
    /// The attribution is confident: the chosen model holds at least [`CONFIDENT`] of the
    /// posterior, no fitted magnitude conflicts with its prior, no chosen effect's twin
    /// column contradicts its physical sign and no chosen effect is indistinguishable from a
    /// generic constant or scale ([`GenericCheck`]). Anything else is reported as a group.
    pub confident: bool,
    /// Why the attribution is not confident (empty when it is or when nothing is attributed).
    pub caveats: Vec<String>,
    /// Each effect of the reported model (and each equally-good single) against a generic
    /// constant force and a generic scale of the twin's draught.
    pub generic: Vec<GenericCheck>,
    /// The same in plain words, one sentence per generic class the reported model's effects
    /// cannot be told from (empty when none).
    pub generic_summary: Vec<String>,
    /// Identifiability report.
    pub identifiability: Identifiability,
    /// Held-out shrinkage of the chosen (or best partial) model.
    pub shrinkage: Option<Shrinkage>,
    /// One-paragraph conclusion.
    pub summary: String,
}

/// Runs the diagnosis.
pub fn diagnose(field: &[FieldPoint], em: &Emulator, opt: &Options) -> Result<Diagnosis> {
    let obs = align(field, em, opt.field_noise_frac, opt.level_sd_frac)?;
    let folds = folds(&obs, opt.holdout)?;
    let bd = breakdown(&obs, field);
    let null = score_model(em, &obs, &folds, &[], None);
    let lib: Vec<Effect> = opt
        .library
        .iter()
        .copied()
        .filter(|e| e.steady_identifiable() && obs.iter().any(|o| o.column(em, *e).abs() > 1e-9))
        .collect();
    let mut models = Vec::new();
    for (a, &ea) in lib.iter().enumerate() {
        models.push(vec![ea]);
        for &eb in &lib[a + 1..] {
            models.push(vec![ea, eb]);
        }
    }
    let aux_gap = aux_gap_significant(&obs);
    let mut ranking: Vec<ModelScore> = models
        .iter()
        .map(|m| {
            let mut s = score_model(em, &obs, &folds, m, Some(null.cv_rmse));
            let heldout_ok = s.cv_reduction >= MIN_CV_REDUCTION
                || (aux_gap && aux_measured(&obs, em, m) && heldout_within_noise(&obs, &folds, &s));
            s.admissible = heldout_ok && s.bic < null.bic - 2.0 && s.fits;
            s
        })
        .collect();
    // Best held-out RMSE first; models whose held-out errors agree to the µN (exactly
    // aliased columns, e.g. rolling resistance and an offset: both constant) are not told
    // apart by cross-validation, so the evidence (prior ranges) orders them, not rounding.
    ranking.sort_by(|a, b| {
        let q = |m: &ModelScore| (m.cv_rmse * 1e6).round();
        q(a).total_cmp(&q(b))
            .then(b.log_evidence.total_cmp(&a.log_evidence))
    });
    let best_single = ranking
        .iter()
        .find(|m| m.effects.len() == 1 && m.admissible)
        .cloned();
    let best_pair = ranking
        .iter()
        .find(|m| m.effects.len() == 2 && m.admissible)
        .cloned();
    // A pair only with strong evidence over the best single: Bayes factor > e³ ≈ 20 (2 ln B
    // > 6, "strong" on the Kass–Raftery scale) and a held-out RMSE 20 % lower.
    let chosen_model: Option<ModelScore> = match (&best_single, &best_pair) {
        _ if !bd.significant => None,
        (Some(s), Some(p))
            if p.log_evidence > s.log_evidence + STRONG_LOG_BF && p.cv_rmse < 0.8 * s.cv_rmse =>
        {
            Some(p.clone())
        }
        (Some(s), _) => Some(s.clone()),
        (None, Some(p)) => Some(p.clone()),
        (None, None) => None,
    };
    let verdict = if !bd.significant {
        Verdict::None
    } else if chosen_model.is_some() {
        Verdict::Attributed
    } else {
        Verdict::Unexplained
    };
    // The model reported: the chosen one, or the best partial one for "unexplained".
    let shown = chosen_model.clone().or_else(|| {
        (verdict == Verdict::Unexplained)
            .then(|| ranking.iter().find(|m| m.effects.len() == 1).cloned())
            .flatten()
    });
    let posterior = posterior_singles(&null, &ranking);
    let p_of = |e: Effect| {
        posterior
            .iter()
            .find(|p| p.effects == [e])
            .map_or(0.0, |p| p.probability)
    };
    let mut magnitudes = Magnitudes::default();
    let mut chosen = shown
        .as_ref()
        .map(|m| m.effects.clone())
        .unwrap_or_default();
    // Members of a pair in order of their single-effect posterior: the dominant one first.
    chosen.sort_by(|a, b| p_of(*b).total_cmp(&p_of(*a)));
    if let Some(m) = &shown {
        for (e, t) in m.effects.iter().zip(&m.theta) {
            e.set(&mut magnitudes, *t);
        }
    }
    let ident = identifiability(em, &obs, &opt.library, &chosen);
    let mut equally_good = Vec::new();
    let mut confident = false;
    let mut caveats = Vec::new();
    if let (Some(m), Verdict::Attributed) = (&chosen_model, verdict) {
        let p_chosen = if m.effects.len() == 1 {
            let cs = credible_set(&posterior, CONFIDENT);
            equally_good = cs
                .iter()
                .flat_map(|p| p.effects.iter().copied())
                .filter(|e| !m.effects.contains(e))
                .collect();
            if cs.iter().any(|p| p.effects.is_empty()) {
                caveats.push(format!(
                    "the twin as is stays within the {:.0} % credible set",
                    100.0 * CONFIDENT
                ));
            }
            p_of(m.effects[0])
        } else {
            let pp = posterior_all(&null, &ranking);
            let cs = credible_set(&pp, CONFIDENT);
            equally_good = cs
                .iter()
                .flat_map(|p| p.effects.iter().copied())
                .filter(|e| !m.effects.contains(e))
                .collect();
            equally_good.sort();
            equally_good.dedup();
            pp.iter()
                .find(|p| p.effects == m.effects)
                .map_or(0.0, |p| p.probability)
        };
        if p_chosen < CONFIDENT {
            caveats.push(format!(
                "posterior probability {:.2} < {:.2}",
                p_chosen, CONFIDENT
            ));
        }
        for c in prior_conflicts(em, &obs, m) {
            caveats.push(c);
        }
        for (e, why) in &ident.physics_flags {
            if m.effects.contains(e) {
                caveats.push(format!("{}: {why}", e.name()));
            }
        }
    }
    let mut generic = Vec::new();
    if let Some(m) = &shown {
        for &e in &m.effects {
            generic.extend(
                Generic::ALL
                    .iter()
                    .filter_map(|&g| generic_check(em, &obs, &m.effects, e, g)),
            );
        }
    }
    for &e in &equally_good {
        generic.extend(
            Generic::ALL
                .iter()
                .filter_map(|&g| generic_check(em, &obs, &[e], e, g)),
        );
    }
    if let (Some(m), Verdict::Attributed) = (&chosen_model, verdict) {
        for c in generic
            .iter()
            .filter(|c| c.model == m.effects && c.indistinguishable)
        {
            caveats.push(format!(
                "{}: {} explains the data {} (posterior {:.2} against it, < {:.2}): not identifiable against unmodelled effects of that class",
                c.effect.name(),
                c.generic.describe(c.magnitude),
                if c.probability < 1.0 - CONFIDENT { "better" } else { "as well" },
                c.probability,
                CONFIDENT
            ));
        }
        confident = caveats.is_empty();
    }
    let shrink = shown.as_ref().map(|m| {
        let pp = m
            .heldout
            .iter()
            .map(|&(f, i, p)| (f, i, obs[i].residual_n, obs[i].residual_n - p))
            .collect();
        shrinkage("emulator", pp, folds.len())
    });
    let generic_said = shown
        .as_ref()
        .map(|m| generic_sentences(&generic, &m.effects, &equally_good, aux_rows(&obs)))
        .unwrap_or_default();
    let summary = summarise(
        &bd,
        verdict,
        &chosen,
        &magnitudes,
        &equally_good,
        confident,
        &generic_said,
        &ident,
        shrink.as_ref(),
        obs.iter().filter(|o| !o.kind.is_aux()).count(),
        obs.iter().filter(|o| o.kind.is_aux()).count(),
    );
    Ok(Diagnosis {
        options: opt.clone(),
        points: obs,
        breakdown: bd,
        folds,
        null,
        ranking,
        verdict,
        chosen,
        magnitudes,
        equally_good,
        posterior,
        confident,
        caveats,
        generic,
        generic_summary: generic_said,
        identifiability: ident,
        shrinkage: shrink,
        summary,
    })
}

/// Human-readable magnitude.
pub fn fmt_magnitude(e: Effect, v: f64) -> String {
    match e {
        Effect::FrictionReduction => format!("r = {v:.2}"),
        Effect::SoilInertia => format!("c = {v:.1}"),
        Effect::RollingResistance => {
            format!("ρ = {v:.3} ({:.0} N)", v * super::emulator::WHEEL_LOAD_N)
        }
        Effect::SoilStrength => format!("cohesion × {:.2}", 1.0 + v),
        Effect::DepthOffset => format!("{:+.1} mm", v * 1000.0),
        Effect::MeasurementLag => format!("{v:.2} s"),
        Effect::SensorGain => format!("gain {:.3}", 1.0 + v),
        Effect::SensorOffset => format!("{v:+.0} N"),
    }
}

#[allow(clippy::too_many_arguments)]
fn summarise(
    bd: &Breakdown,
    verdict: Verdict,
    chosen: &[Effect],
    m: &Magnitudes,
    eq: &[Effect],
    confident: bool,
    generic: &[String],
    id: &Identifiability,
    sh: Option<&Shrinkage>,
    n: usize,
    n_aux: usize,
) -> String {
    let mut s = if n_aux == 0 {
        format!(
            "Field − twin: mean {:+.0} N ({:+.1} %, 95 % CI {:+.0} to {:+.0} N), RMS {:.0} N over {} points; χ² {:.1} against a 99 % noise limit of {:.1}. ",
            bd.bias.mean, bd.bias_pct, bd.bias.lo, bd.bias.hi, bd.rms_n, n, bd.chi2_null, bd.chi2_null_limit
        )
    } else {
        format!(
            "Field − twin: mean {:+.0} N ({:+.1} %, 95 % CI {:+.0} to {:+.0} N), RMS {:.0} N over {} digging points; χ² {:.1} over these and {} auxiliary row(s) against a 99 % noise limit of {:.1}. ",
            bd.bias.mean, bd.bias_pct, bd.bias.lo, bd.bias.hi, bd.rms_n, n, bd.chi2_null, n_aux, bd.chi2_null_limit
        )
    };
    let names = |v: &[Effect]| v.iter().map(|e| e.name()).collect::<Vec<_>>().join(" + ");
    match verdict {
        Verdict::None => s += "The gap is within the noise: no effect is attributed.",
        Verdict::Attributed => {
            s += &format!(
                "Attributed to {} ({}).",
                names(chosen),
                chosen
                    .iter()
                    .map(|e| fmt_magnitude(*e, e.get(m)))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            if !eq.is_empty() {
                s += &format!(" The data cannot tell it apart from {}.", names(eq));
            }
            if !confident {
                if generic.is_empty() {
                    s += " Not a confident attribution (see the caveats).";
                } else {
                    s += &format!(
                        " Not a confident attribution: {} (see the caveats).",
                        generic.join(". ")
                    );
                }
            }
        }
        Verdict::Unexplained => {
            s += "No library effect or pair explains it on held-out blocks without leaving structure: unexplained";
            if !chosen.is_empty() {
                s += &format!(" (best partial: {}", names(chosen));
                for g in generic {
                    s += &format!("; {g}");
                }
                s += ")";
            }
            s += ".";
        }
    }
    match &id.auxiliary {
        Some(a) => {
            s += &format!(" Auxiliary rows: {}.", a.sentences.join("; "));
        }
        None => {
            // The offset / rolling-resistance pair is the one steady digging means can never
            // split; the rows that do are cheap, so say how to record them.
            use Effect::{RollingResistance as Rr, SensorOffset as Off};
            let pair = |a: Effect, b: Effect| chosen.first() == Some(&a) && eq.contains(&b);
            if verdict == Verdict::Attributed && (pair(Rr, Off) || pair(Off, Rr)) {
                s += " Adding a `standstill` row (machine at rest, shovel lifted: the load-cell offset alone) and a `tow` row (shovel lifted, driven: rolling resistance plus the offset) to the field CSV (column `kind`) separates them.";
            }
        }
    }
    if let Some(sh) = sh {
        s += &format!(
            " Held-out gap {:.0} → {:.0} N ({:.0} ± {:.0} % removed, {}).",
            sh.before_rmse.0,
            sh.after_rmse.0,
            100.0 * sh.fraction_removed.0,
            100.0 * sh.fraction_removed.1,
            sh.source
        );
    }
    if !id.confounded.is_empty() {
        s += &format!(
            " {} confounded pair(s) on this design.",
            id.confounded.len()
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gap::cache::RunKind;
    use crate::gap::emulator::tests::synthetic_cache;

    fn field_from(em: &Emulator, m: &Magnitudes, scale: f64) -> Vec<FieldPoint> {
        em.points
            .iter()
            .enumerate()
            .map(|(i, p)| FieldPoint {
                frequency_hz: p.frequency_hz,
                speed_kmh: p.speed_kmh,
                draught_n: scale * em.plc_draught(i, m),
                drawbar_kw: None,
                order: i,
                kind: PointKind::Dig,
            })
            .collect()
    }

    /// `f` plus exact auxiliary rows of the given kinds (tow at 2 km/h, vibration off).
    fn with_aux(mut f: Vec<FieldPoint>, m: &Magnitudes, kinds: &[PointKind]) -> Vec<FieldPoint> {
        for &kind in kinds {
            f.push(FieldPoint {
                frequency_hz: 0.0,
                speed_kmh: if kind == PointKind::Tow { 2.0 } else { 0.0 },
                draught_n: crate::gap::emulator::aux_plc_draught(kind, m),
                drawbar_kw: None,
                order: f.len(),
                kind,
            });
        }
        f
    }

    #[test]
    fn aux_rows_separate_offset_and_rolling_resistance() {
        use PointKind::{Standstill, Tow};
        let em = Emulator::from_cache(&synthetic_cache("twin", 1, 0.0)).unwrap();
        let opt = Options::default();
        let (rr, off) = (Effect::RollingResistance, Effect::SensorOffset);
        let prob = |d: &Diagnosis, e: Effect| {
            d.posterior
                .iter()
                .find(|p| p.effects == [e])
                .map_or(0.0, |p| p.probability)
        };
        let offset = Magnitudes {
            offset: 2000.0,
            ..Magnitudes::default()
        };
        let rolling = Magnitudes {
            rolling: 0.08,
            ..Magnitudes::default()
        };
        for (m, truth, other) in [(offset, off, rr), (rolling, rr, off)] {
            // Digging points only: the two are one constant column, a group, not confident,
            // and the report says which rows would split them.
            let d = diagnose(&field_from(&em, &m, 1.0), &em, &opt).unwrap();
            assert_eq!(d.verdict, Verdict::Attributed);
            assert!(!d.confident, "{truth:?}: {:?}", d.caveats);
            assert!(
                d.chosen == [truth] && d.equally_good.contains(&other)
                    || d.chosen == [other] && d.equally_good.contains(&truth),
                "{truth:?}: {:?} {:?}",
                d.chosen,
                d.equally_good
            );
            assert!(d.identifiability.auxiliary.is_none());
            assert!(
                d.summary.contains("a `standstill` row") && d.summary.contains("a `tow` row"),
                "{}",
                d.summary
            );
            // With a standstill and a tow row: the injected one, confidently, at its size.
            let f = with_aux(field_from(&em, &m, 1.0), &m, &[Standstill, Tow]);
            let d = diagnose(&f, &em, &opt).unwrap();
            assert_eq!(d.verdict, Verdict::Attributed);
            assert_eq!(d.chosen, [truth], "{:?}", d.posterior);
            assert!(d.confident, "{truth:?}: {:?}", d.caveats);
            assert!(d.equally_good.is_empty(), "{:?}", d.equally_good);
            assert!(prob(&d, truth) >= CONFIDENT && prob(&d, other) < 0.01);
            assert!((truth.get(&d.magnitudes) - truth.get(&m)).abs() <= 0.01 * truth.get(&m));
            assert!(!d
                .identifiability
                .confounded
                .iter()
                .any(|p| [p.a, p.b].contains(&rr) && [p.a, p.b].contains(&off)));
            // Calibration in every fold: the same 2 × 3 folds, none holding an auxiliary row,
            // and no auxiliary level in the breakdown.
            assert_eq!(d.folds.len(), 6);
            assert!(d
                .folds
                .iter()
                .all(|fo| fo.held.iter().all(|&i| !d.points[i].kind.is_aux())));
            assert!(d.breakdown.by_speed.iter().all(|l| l.level > 0.0));
            assert_eq!(d.breakdown.by_frequency.len(), 3);
            assert!(
                d.breakdown.bias_pct.is_finite() && d.breakdown.drift_pct_per_run.mean.is_finite()
            );
            let a = d.identifiability.auxiliary.as_ref().unwrap();
            assert_eq!((a.standstill_rows, a.tow_rows), (1, 1));
            assert!((a.offset_n.unwrap().mean - m.offset).abs() < 1e-9);
            assert!((a.rolling_n.unwrap().mean - m.rolling * 30_000.0).abs() < 1e-9);
            // What the rows established, not a recommendation to record them.
            assert!(d.summary.contains("Auxiliary rows:"), "{}", d.summary);
            assert!(!d.summary.contains("a `standstill` row"), "{}", d.summary);
            assert!(
                !d.summary.contains("a zero reading at standstill"),
                "{}",
                d.summary
            );
        }
        // A tow row alone reads rolling resistance plus the offset: still one column, and the
        // experiment named is the missing standstill reading.
        let f = with_aux(field_from(&em, &offset, 1.0), &offset, &[Tow]);
        let d = diagnose(&f, &em, &opt).unwrap();
        assert!(!d.confident);
        let pair = d
            .identifiability
            .confounded
            .iter()
            .find(|p| p.a == rr && p.b == off)
            .expect("rolling resistance ~ offset with a tow row only");
        assert!(
            pair.experiment.starts_with("a zero reading at standstill"),
            "{}",
            pair.experiment
        );
        let a = d.identifiability.auxiliary.as_ref().unwrap();
        assert!(
            a.sentences[0].contains("cannot be split"),
            "{:?}",
            a.sentences
        );
        // A standstill row alone fixes the offset: an injected offset is confident.
        let f = with_aux(field_from(&em, &offset, 1.0), &offset, &[Standstill]);
        let d = diagnose(&f, &em, &opt).unwrap();
        assert_eq!(d.chosen, [off]);
        assert!(d.confident, "{:?}", d.caveats);
    }

    #[test]
    fn null_gives_none_and_offset_is_attributed() {
        let em = Emulator::from_cache(&synthetic_cache("twin", 1, 0.0)).unwrap();
        let d = diagnose(
            &field_from(&em, &Magnitudes::default(), 1.0),
            &em,
            &Options::default(),
        )
        .unwrap();
        assert_eq!(d.verdict, Verdict::None);
        assert!(d.chosen.is_empty());
        let m = Magnitudes {
            offset: 2500.0,
            ..Magnitudes::default()
        };
        let d = diagnose(&field_from(&em, &m, 1.0), &em, &Options::default()).unwrap();
        assert_eq!(d.verdict, Verdict::Attributed);
        // A constant offset and a speed-independent rolling resistance are the same column.
        let c = &d.chosen;
        assert!(
            c == &[Effect::SensorOffset] || c == &[Effect::RollingResistance],
            "{c:?}"
        );
        assert!(d
            .identifiability
            .confounded
            .iter()
            .any(|p| p.a == Effect::RollingResistance
                && p.b == Effect::SensorOffset
                && p.experiment.contains("lifted")));
        let sh = d.shrinkage.unwrap();
        assert!(sh.fraction_removed.0 > 0.9, "{sh:?}");
        assert!(d
            .identifiability
            .invisible
            .iter()
            .any(|(e, _)| *e == Effect::MeasurementLag));
    }

    #[test]
    fn model_form_level_sd_absorbs_a_level_gap_but_not_an_offset() {
        let em = Emulator::from_cache(&synthetic_cache("twin", 1, 0.0)).unwrap();
        // The field 12 % above the twin everywhere: a pure level gap, as coarser grains give.
        let level = field_from(&em, &Magnitudes::default(), 1.12);
        let plain = diagnose(&level, &em, &Options::default()).unwrap();
        assert_ne!(plain.verdict, Verdict::None, "{:?}", plain.summary);
        let opt = Options {
            level_sd_frac: 0.15,
            ..Options::default()
        };
        let d = diagnose(&level, &em, &opt).unwrap();
        assert_eq!(d.verdict, Verdict::None, "{:?}", d.summary);
        // A constant offset is not a level: it is still found, and sized.
        let m = Magnitudes {
            offset: 2500.0,
            ..Magnitudes::default()
        };
        let d = diagnose(&field_from(&em, &m, 1.0), &em, &opt).unwrap();
        assert_eq!(d.verdict, Verdict::Attributed, "{:?}", d.summary);
        assert!(
            d.chosen == [Effect::SensorOffset] || d.chosen == [Effect::RollingResistance],
            "{:?}",
            d.chosen
        );
        for bad in [-0.1, 1.5, f64::NAN] {
            let opt = Options {
                level_sd_frac: bad,
                ..Options::default()
            };
            let e = diagnose(&level, &em, &opt).unwrap_err().to_string();
            assert!(e.contains("model-form level SD"), "{e}");
        }
    }

    #[test]
    fn aliases_share_the_posterior_and_priors_break_ties() {
        let em = Emulator::from_cache(&synthetic_cache("twin", 1, 0.0)).unwrap();
        let opt = Options::default();
        // +2000 N: a constant, equally an offset or a rolling resistance (both priors hold
        // it with the same density): a group, not a confident attribution.
        let m = Magnitudes {
            offset: 2000.0,
            ..Magnitudes::default()
        };
        let d = diagnose(&field_from(&em, &m, 1.0), &em, &opt).unwrap();
        assert_eq!(d.verdict, Verdict::Attributed);
        assert!(!d.confident, "{:?}", d.caveats);
        let p = |d: &Diagnosis, e: Effect| {
            d.posterior
                .iter()
                .find(|p| p.effects == [e])
                .unwrap()
                .probability
        };
        let (pr, po) = (
            p(&d, Effect::RollingResistance),
            p(&d, Effect::SensorOffset),
        );
        assert!((pr - po).abs() < 0.1 && pr + po > 0.95, "{pr} {po}");
        let other = if d.chosen == [Effect::SensorOffset] {
            Effect::RollingResistance
        } else {
            Effect::SensorOffset
        };
        assert!(d.equally_good.contains(&other), "{:?}", d.equally_good);
        // −2500 N: rolling resistance cannot be negative, so the library favours the offset
        // (but a constant is never confident: see generic_constant_is_never_confident).
        let m = Magnitudes {
            offset: -2500.0,
            ..Magnitudes::default()
        };
        let d = diagnose(&field_from(&em, &m, 1.0), &em, &opt).unwrap();
        assert_eq!(d.chosen, [Effect::SensorOffset]);
        assert!(p(&d, Effect::SensorOffset) > 0.99);
        // Beyond the offset prior (±3000 N) with rolling resistance left out: the fit sits on
        // the bound and the data ask for more, a prior–data conflict.
        let m = Magnitudes {
            offset: 3600.0,
            ..Magnitudes::default()
        };
        let obs = align(&field_from(&em, &m, 1.0), &em, 0.02, 0.0).unwrap();
        let f = folds(&obs, Holdout::Both).unwrap();
        let s = score_model(&em, &obs, &f, &[Effect::SensorOffset], None);
        assert!(s.at_bound[0]);
        let c = prior_conflicts(&em, &obs, &s);
        assert!(c.len() == 1 && c[0].contains("prior bound"), "{c:?}");
        // Inside the prior there is no conflict.
        let m = Magnitudes {
            offset: 1500.0,
            ..Magnitudes::default()
        };
        let obs = align(&field_from(&em, &m, 1.0), &em, 0.02, 0.0).unwrap();
        let s = score_model(&em, &obs, &f, &[Effect::SensorOffset], None);
        assert!(prior_conflicts(&em, &obs, &s).is_empty());
    }

    #[test]
    fn generic_constant_is_never_confident() {
        let em = Emulator::from_cache(&synthetic_cache("twin", 1, 0.0)).unwrap();
        let opt = Options::default();
        // An offset-only residual: attributed to the offset (named first, the library holds
        // no other negative constant), but a generic constant force explains it as well, so
        // not confident.
        let m = Magnitudes {
            offset: -2500.0,
            ..Magnitudes::default()
        };
        let d = diagnose(&field_from(&em, &m, 1.0), &em, &opt).unwrap();
        assert_eq!(d.verdict, Verdict::Attributed);
        assert_eq!(d.chosen, [Effect::SensorOffset]);
        assert!(!d.confident);
        let c = d
            .generic
            .iter()
            .find(|c| c.generic == Generic::Constant && c.model == [Effect::SensorOffset])
            .unwrap();
        assert!(
            c.indistinguishable && (c.probability - 0.5).abs() < 1e-6,
            "{c:?}"
        );
        assert!((c.magnitude + 2500.0).abs() < 50.0, "{c:?}");
        assert!(
            d.caveats.iter().any(|c| c.contains("constant force")),
            "{:?}",
            d.caveats
        );
        assert!(
            d.summary.contains("a constant force of -25")
                && d.summary
                    .contains("cannot be told apart from any constant effect")
                && d.summary.contains("standstill"),
            "{}",
            d.summary
        );
        // +2000 N: rolling resistance and offset, a group, both aliased with a constant.
        let m = Magnitudes {
            offset: 2000.0,
            ..Magnitudes::default()
        };
        let d = diagnose(&field_from(&em, &m, 1.0), &em, &opt).unwrap();
        assert!(!d.confident);
        assert!(
            d.summary.contains("rolling resistance and load-cell offset cannot be told apart from each other or from any constant effect")
                || d.summary.contains("load-cell offset and rolling resistance cannot be told apart from each other or from any constant effect"),
            "{}",
            d.summary
        );
        assert!(d.summary.contains("lifted"), "{}", d.summary);
        // A v²-shaped soil-inertia residual is not a constant or a scale: still confident.
        let m = Magnitudes {
            inertia: 10.0,
            ..Magnitudes::default()
        };
        let d = diagnose(&field_from(&em, &m, 1.0), &em, &opt).unwrap();
        assert_eq!(d.chosen, [Effect::SoilInertia]);
        assert!(d.confident, "{:?}", d.caveats);
        assert!(d.generic_summary.is_empty());
        assert!(d
            .generic
            .iter()
            .filter(|c| c.effect == Effect::SoilInertia)
            .all(|c| !c.indistinguishable && c.probability >= CONFIDENT));
        // The design-level aliases: the offset is the constant, the gain is the scale.
        let gc = |e: Effect, g: Generic| {
            d.identifiability
                .generic_cosines
                .iter()
                .find(|c| c.effect == e && c.generic == g)
                .unwrap()
                .cosine
        };
        assert!((gc(Effect::SensorOffset, Generic::Constant) - 1.0).abs() < 1e-9);
        assert!((gc(Effect::RollingResistance, Generic::Constant) - 1.0).abs() < 1e-9);
        assert!((gc(Effect::SensorGain, Generic::Scale) - 1.0).abs() < 1e-9);
        assert!(gc(Effect::SoilInertia, Generic::Constant) < CONFOUND_COSINE);
    }

    #[test]
    fn detection_limits_and_physics_flags() {
        let mut c = synthetic_cache("twin", 1, 0.0);
        let em = Emulator::from_cache(&c).unwrap();
        let d = diagnose(
            &field_from(&em, &Magnitudes::default(), 1.0),
            &em,
            &Options::default(),
        )
        .unwrap();
        let id = &d.identifiability;
        let lim = |e: Effect| {
            id.detection_limits
                .iter()
                .find(|l| l.effect == e)
                .unwrap()
                .clone()
        };
        // An offset of the limit gives exactly the 99 % χ² of the design.
        let l = lim(Effect::SensorOffset);
        let m = Magnitudes {
            offset: l.magnitude,
            ..Magnitudes::default()
        };
        let obs = align(&field_from(&em, &m, 1.0), &em, 0.02, 0.0).unwrap();
        let b = breakdown(&obs, &field_from(&em, &m, 1.0));
        assert!((b.chi2_null - b.chi2_null_limit).abs() < 0.05 * b.chi2_null_limit);
        assert!(id.physics_flags.is_empty(), "{:?}", id.physics_flags);
        // A depth response of the wrong sign (draught falling with depth) is flagged.
        for r in c.runs.iter_mut().filter(|r| r.kind == RunKind::Depth) {
            let base = r.plc_draught_n / (1.0 + 0.03 * (6.0 + 0.6 * r.speed_kmh));
            r.plc_draught_n = base * 0.95;
        }
        let em = Emulator::from_cache(&c).unwrap();
        let d = diagnose(
            &field_from(&em, &Magnitudes::default(), 1.0),
            &em,
            &Options::default(),
        )
        .unwrap();
        assert!(d
            .identifiability
            .physics_flags
            .iter()
            .any(|(e, _)| *e == Effect::DepthOffset));
    }

    #[test]
    fn holdout_needs_levels() {
        let em = Emulator::from_cache(&synthetic_cache("twin", 1, 0.0)).unwrap();
        let f: Vec<FieldPoint> = field_from(&em, &Magnitudes::default(), 1.0)
            .into_iter()
            .filter(|p| p.speed_kmh == 2.0)
            .collect();
        let opt = Options {
            holdout: Holdout::Speed,
            ..Options::default()
        };
        let e = diagnose(&f, &em, &opt).unwrap_err().to_string();
        assert!(e.contains("two speed levels"), "{e}");
        let opt = Options {
            holdout: Holdout::Frequency,
            ..Options::default()
        };
        let e = diagnose(&f[..2], &em, &opt).unwrap_err().to_string();
        assert!(e.contains("calibration points"), "{e}");
        assert!(Holdout::parse("random").is_err());
    }
}

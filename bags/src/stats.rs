//! The study's statistics for one response (draught or drawbar power) over the operating
//! points: linear, two-factor-interaction and quadratic models in speed and frequency, each
//! with its ANOVA (model F and p, per-term F and p), R², adjusted R² and predicted R² (PRESS).
//!
//! The fitting is `dem_core::rsm` (QR least squares, Type III ANOVA, PRESS from the hat
//! matrix); this module only picks the numbers the comparison reports and keeps going when a
//! model cannot be estimated from the points at hand.

use dem_core::rsm::{self, Design, Factor, Model, ModelOrder};
use serde::Serialize;

use crate::error::{BagError, Result};

/// One ANOVA term row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TermTest {
    /// Term in factor names, e.g. `speed_kmh·frequency_hz`.
    pub term: String,
    /// Coded-unit coefficient.
    pub coefficient: f64,
    /// Partial F value.
    pub f_value: Option<f64>,
    /// p value of F.
    pub p_value: Option<f64>,
}

/// One fitted model of one response.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelStats {
    /// "Linear", "2FI" or "Quadratic".
    pub model: String,
    /// Terms, intercept included.
    pub n_terms: usize,
    /// Residual degrees of freedom.
    pub df_resid: usize,
    /// Model F against the residual.
    pub f_value: Option<f64>,
    /// p value of the model F.
    pub p_value: Option<f64>,
    /// R².
    pub r_squared: Option<f64>,
    /// Adjusted R².
    pub adj_r_squared: Option<f64>,
    /// Predicted R² = 1 − PRESS/SS_total.
    pub pred_r_squared: Option<f64>,
    /// PRESS.
    pub press: Option<f64>,
    /// Residual standard deviation.
    pub std_dev: Option<f64>,
    /// Per-term tests.
    pub terms: Vec<TermTest>,
    /// The equation in natural units, e.g. `y = 1.2e4 + 3.4e3·speed_kmh + …`.
    pub equation: String,
    /// Why the model could not be fitted (too few points, aliased), when it was not.
    pub not_estimable: Option<String>,
}

/// All models of one response, plus the rsm fit-summary suggestion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResponseStats {
    /// Response name.
    pub response: String,
    /// Number of operating points used.
    pub n_points: usize,
    /// Linear, 2FI, Quadratic.
    pub models: Vec<ModelStats>,
    /// Order suggested by sequential F tests at α = 0.05 (`None` if the summary failed).
    pub suggested: Option<String>,
}

/// Factor names of the two-factor models, in model order (A, B).
pub const FACTORS: [&str; 2] = ["speed_kmh", "frequency_hz"];

/// The two factors spanning the points' (speed, frequency) ranges.
pub fn factors_of(points: &[(f64, f64)]) -> Result<Vec<Factor>> {
    let range = |i: usize| {
        points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                let v = if i == 0 { p.0 } else { p.1 };
                (a.min(v), b.max(v))
            })
    };
    let mut out = Vec::new();
    for (i, name) in FACTORS.iter().enumerate() {
        let (lo, hi) = range(i);
        // Also false for NaN bounds (no points).
        if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
            return Err(BagError::Compare(format!(
                "{name} takes a single value ({lo}) over the operating points: a model in speed and frequency needs both to vary"
            )));
        }
        out.push(Factor::new(*name, lo, hi)?);
    }
    Ok(out)
}

/// The design of the (speed, frequency) points.
pub fn design_of(points: &[(f64, f64)]) -> Result<Design> {
    let factors = factors_of(points)?;
    Ok(Design::from_natural(
        factors,
        points.iter().map(|p| vec![p.0, p.1]).collect(),
    )?)
}

/// Fits the linear, 2FI and quadratic models of `response` (one value per point).
pub fn response_stats(
    name: &str,
    points: &[(f64, f64)],
    response: &[f64],
) -> Result<ResponseStats> {
    if points.len() != response.len() {
        return Err(BagError::Compare(format!(
            "{name}: {} points but {} values",
            points.len(),
            response.len()
        )));
    }
    let design = design_of(points)?;
    let mut models = Vec::new();
    for order in [
        ModelOrder::Linear,
        ModelOrder::TwoFactorInteraction,
        ModelOrder::Quadratic,
    ] {
        let model = Model::of_order(2, order)?;
        models.push(match rsm::fit(&design, &model, response) {
            Ok(fit) => model_stats(order, &fit),
            Err(e) => ModelStats {
                model: order.name().to_string(),
                n_terms: model.n_terms(),
                df_resid: 0,
                f_value: None,
                p_value: None,
                r_squared: None,
                adj_r_squared: None,
                pred_r_squared: None,
                press: None,
                std_dev: None,
                terms: Vec::new(),
                equation: String::new(),
                not_estimable: Some(e.to_string()),
            },
        });
    }
    let suggested = rsm::fit_summary(&design, response, 0.05)
        .ok()
        .map(|s| s.suggested.name().to_string());
    Ok(ResponseStats {
        response: name.to_string(),
        n_points: points.len(),
        models,
        suggested,
    })
}

/// Fits one model order and returns the rsm fit (for predictions and plots).
pub fn fit_order(points: &[(f64, f64)], response: &[f64], order: ModelOrder) -> Result<rsm::Fit> {
    let design = design_of(points)?;
    let model = Model::of_order(2, order)?;
    Ok(rsm::fit(&design, &model, response)?)
}

fn model_stats(order: ModelOrder, fit: &rsm::Fit) -> ModelStats {
    let terms = fit
        .anova
        .terms
        .iter()
        .zip(fit.coefficients.iter().skip(1))
        .map(|(row, c)| TermTest {
            term: c.label.clone(),
            coefficient: c.estimate,
            f_value: row.f_value,
            p_value: row.p_value,
        })
        .collect();
    let equation = fit
        .natural_coefficients()
        .iter()
        .map(|c| {
            if c.term.is_intercept() {
                format!("{:.6}", c.value)
            } else {
                format!("{:+.6}·{}", c.value, c.label)
            }
        })
        .collect::<Vec<_>>()
        .join(" ");
    ModelStats {
        model: order.name().to_string(),
        n_terms: fit.stats.n_terms,
        df_resid: fit.df_resid,
        f_value: fit.anova.model.f_value,
        p_value: fit.anova.model.p_value,
        r_squared: fit.stats.r_squared,
        adj_r_squared: fit.stats.adj_r_squared,
        pred_r_squared: fit.stats.pred_r_squared,
        press: fit.stats.press,
        std_dev: fit.stats.std_dev,
        terms,
        equation: format!("y = {equation}"),
        not_estimable: None,
    }
}

/// Relative error (twin − field)/field; `None` when either is missing or field is zero.
pub fn relative_error(field: f64, twin: f64) -> Option<f64> {
    (field.is_finite() && twin.is_finite() && field != 0.0).then(|| (twin - field) / field)
}

/// Mean of |e| over the defined errors; `None` when there are none.
pub fn mean_abs(errors: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = errors.into_iter().flatten().map(f64::abs).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 3×3 grid in coded units (speed −1, 0, 1 × frequency −1, 0, 1) mapped to natural units.
    fn grid() -> Vec<(f64, f64)> {
        let mut p = Vec::new();
        for f in [5.0, 10.0, 15.0] {
            for v in [1.0, 2.0, 3.0] {
                p.push((v, f));
            }
        }
        p
    }

    #[test]
    fn linear_fit_matches_the_hand_computation() {
        // y = 100 + 20·A − 30·B (coded) plus +6 at the centre and −3 at two corners: the
        // perturbation is orthogonal to A and B and has zero mean, so the coefficients stay
        // exact and SS_resid = 6² + 2·3² + 6·0 = 54 minus what the mean absorbs (zero).
        let pts = grid();
        let coded = |p: &(f64, f64)| (p.0 - 2.0, (p.1 - 10.0) / 5.0);
        let y: Vec<f64> = pts
            .iter()
            .map(|p| {
                let (a, b) = coded(p);
                let bump = if a == 0.0 && b == 0.0 {
                    6.0
                } else if (a, b) == (-1.0, -1.0) || (a, b) == (1.0, 1.0) {
                    -3.0
                } else {
                    0.0
                };
                100.0 + 20.0 * a - 30.0 * b + bump
            })
            .collect();
        let s = response_stats("y", &pts, &y).expect("fit");
        let lin = &s.models[0];
        assert_eq!(lin.model, "Linear");
        assert_eq!(lin.df_resid, 6);
        // Hand values: ΣA² = ΣB² = 6, so SS_model = 6·20² + 6·30² = 7800. The bump is
        // orthogonal to A and B with zero sum, so SS_resid = 36 + 9 + 9 = 54.
        let (ss_model, ss_resid) = (7800.0, 54.0);
        let f = (ss_model / 2.0) / (ss_resid / 6.0);
        assert!((lin.f_value.expect("F") - f).abs() < 1e-9 * f);
        let r2 = ss_model / (ss_model + ss_resid);
        assert!((lin.r_squared.expect("R2") - r2).abs() < 1e-12);
        let adj = 1.0 - (ss_resid / 6.0) / ((ss_model + ss_resid) / 8.0);
        assert!((lin.adj_r_squared.expect("adj") - adj).abs() < 1e-12);
        assert!(lin.p_value.expect("p") < 1e-4);
        assert!((lin.terms[0].coefficient - 20.0).abs() < 1e-9);
        assert!((lin.terms[1].coefficient + 30.0).abs() < 1e-9);
        // PRESS for the linear model: h_ii = 1/9 + A²/6 + B²/6.
        let press: f64 = pts
            .iter()
            .zip(&y)
            .map(|(p, yi)| {
                let (a, b) = coded(p);
                let e = yi - (100.0 + 20.0 * a - 30.0 * b + 0.0);
                let h = 1.0 / 9.0 + a * a / 6.0 + b * b / 6.0;
                (e / (1.0 - h)).powi(2)
            })
            .sum();
        assert!((lin.press.expect("PRESS") - press).abs() < 1e-9 * press);
        assert!(s.models.iter().all(|m| m.not_estimable.is_none()));
        assert_eq!(s.models[2].n_terms, 6);
    }

    #[test]
    fn too_few_points_is_reported_not_fatal() {
        let pts = vec![(1.0, 5.0), (2.0, 5.0), (1.0, 10.0), (2.0, 10.0)];
        let s = response_stats("y", &pts, &[1.0, 2.0, 3.0, 4.5]).expect("linear fits");
        assert!(s.models[0].not_estimable.is_none());
        assert!(s.models[2].not_estimable.is_some());
        let e = response_stats("y", &[(1.0, 5.0), (1.0, 6.0)], &[1.0, 2.0]).expect_err("no range");
        assert!(
            e.to_string().contains("speed_kmh takes a single value"),
            "{e}"
        );
    }

    #[test]
    fn relative_errors() {
        assert_eq!(relative_error(100.0, 110.0), Some(0.1));
        assert_eq!(relative_error(0.0, 1.0), None);
        assert_eq!(relative_error(f64::NAN, 1.0), None);
        assert_eq!(mean_abs([Some(0.1), Some(-0.3), None]), Some(0.2));
    }
}

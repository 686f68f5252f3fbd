//! Response-surface methodology (RSM): the designs, polynomial models, least-squares fits,
//! ANOVA and optimisation that the field study used to calibrate DEM parameters, and that the
//! sim-vs-field comparison reuses.
//!
//! Everything works in *coded* units: each [`Factor`] maps its natural range `[low, high]` onto
//! `[-1, 1]`, which keeps model matrices well conditioned and makes coefficients comparable.
//! Natural units appear only at the edges (design tables, natural-unit equation, optimum).
//!
//! - Designs ([`Design`]): full factorial 2^k, central composite (face-centred or any axial
//!   distance), Box–Behnken, and D- or I-optimal designs picked from a candidate set by a
//!   modified Fedorov exchange ([`Design::optimal`]).
//! - Models ([`Model`]): linear, two-factor interaction (2FI), quadratic, cubic or any term
//!   list; terms are named Design-Expert style (`A`, `AB`, `A^2`; letter `I` is skipped).
//! - Fits ([`fit`]): QR least squares, coefficient table, ANOVA with **partial (Type III)**
//!   sums of squares per term, lack of fit against pure error, R², adjusted and predicted R²
//!   (PRESS from the hat matrix), adequate precision, residual diagnostics.
//! - Model choice ([`fit_summary`]): sequential sums of squares Linear → 2FI → Quadratic →
//!   Cubic with a suggestion, like Design-Expert's "Fit Summary".
//! - Use of a fitted surface ([`ResponseSurface`]): prediction, natural-unit equation,
//!   optimisation toward a target or a maximum/minimum inside the coded box, and grids for
//!   plotting.
//!
//! Nothing here panics on bad input: every public function returns [`RsmError`].

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::BTreeMap;

/// Relative tolerance below which a model-matrix column counts as a combination of earlier
/// columns (aliased). Coded units keep columns O(1), so a fixed relative threshold is safe.
const ALIAS_TOL: f64 = 1e-9;

/// Two runs closer than this (max-abs, coded units) are replicates for pure error.
const REPLICATE_TOL: f64 = 1e-9;

/// Largest k for the full 2^k factorial (65,536 runs) and for the 3^k candidate grid.
const MAX_FACTORIAL_K: usize = 16;
const MAX_GRID_K: usize = 10;

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// Errors of the RSM module: bad input is reported, never panicked on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RsmError {
    /// The design or model has no factors.
    #[error("no factors: a design or model needs at least one factor")]
    NoFactors,
    /// A factor's range is not a finite interval with low < high.
    #[error("factor '{name}': low ({low}) and high ({high}) must be finite with low < high")]
    BadFactor {
        /// Factor name.
        name: String,
        /// Given low level.
        low: f64,
        /// Given high level.
        high: f64,
    },
    /// An input contains NaN or infinity.
    #[error("{what} contains a NaN or infinite value at index {index}; clean the data first")]
    NonFinite {
        /// Which input.
        what: String,
        /// Flat index of the first bad value.
        index: usize,
    },
    /// Sizes of inputs do not agree.
    #[error("{what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// What was measured.
        what: String,
        /// Expected size.
        expected: usize,
        /// Actual size.
        got: usize,
    },
    /// Fewer runs than model terms.
    #[error(
        "too few runs: the {model} model has {terms} terms but there are only {runs} runs; \
         add runs or drop terms"
    )]
    TooFewRuns {
        /// Model name.
        model: String,
        /// Number of runs.
        runs: usize,
        /// Number of model terms (intercept included).
        terms: usize,
    },
    /// The model matrix does not have full column rank.
    #[error(
        "rank-deficient design: the model matrix has rank {rank} < {terms} terms; \
         aliased terms (combinations of earlier ones): {}",
        aliased.join(", ")
    )]
    RankDeficient {
        /// Numerical rank found.
        rank: usize,
        /// Number of model terms.
        terms: usize,
        /// Names of the terms that are combinations of earlier terms.
        aliased: Vec<String>,
    },
    /// A design type does not exist for this number of factors.
    #[error("{design} needs {min} to {max} factors, got {k}")]
    UnsupportedFactorCount {
        /// Design type.
        design: &'static str,
        /// Requested factor count.
        k: usize,
        /// Smallest supported count.
        min: usize,
        /// Largest supported count.
        max: usize,
    },
    /// Any other invalid argument, with the reason.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
}

/// Result type of this module.
pub type Result<T> = std::result::Result<T, RsmError>;

fn check_finite(what: &str, values: impl IntoIterator<Item = f64>) -> Result<()> {
    match values.into_iter().position(|v| !v.is_finite()) {
        Some(index) => Err(RsmError::NonFinite {
            what: what.to_string(),
            index,
        }),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------------------------------------
// Factors
// ---------------------------------------------------------------------------------------------

/// A design factor with its natural range; `low` maps to coded −1 and `high` to +1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Factor {
    /// Name used in labels (e.g. "rolling friction").
    pub name: String,
    /// Natural value at coded −1.
    pub low: f64,
    /// Natural value at coded +1.
    pub high: f64,
}

impl Factor {
    /// Creates a factor, checking that the range is finite and increasing.
    pub fn new(name: impl Into<String>, low: f64, high: f64) -> Result<Self> {
        let f = Factor {
            name: name.into(),
            low,
            high,
        };
        f.validate()?;
        Ok(f)
    }

    fn validate(&self) -> Result<()> {
        if self.low.is_finite() && self.high.is_finite() && self.low < self.high {
            Ok(())
        } else {
            Err(RsmError::BadFactor {
                name: self.name.clone(),
                low: self.low,
                high: self.high,
            })
        }
    }

    /// Natural value at coded 0.
    pub fn centre(&self) -> f64 {
        0.5 * (self.low + self.high)
    }

    /// Half the range: natural units per coded unit.
    pub fn half_range(&self) -> f64 {
        0.5 * (self.high - self.low)
    }

    /// Natural → coded.
    pub fn to_coded(&self, natural: f64) -> f64 {
        (natural - self.centre()) / self.half_range()
    }

    /// Coded → natural.
    pub fn to_natural(&self, coded: f64) -> f64 {
        self.centre() + coded * self.half_range()
    }
}

fn validate_factors(factors: &[Factor]) -> Result<()> {
    if factors.is_empty() {
        return Err(RsmError::NoFactors);
    }
    factors.iter().try_for_each(Factor::validate)
}

/// Design-Expert letter of factor `i`: A, B, …, H, J, … (no `I`, which reads as a one), then
/// `x26`, `x27`, … past the alphabet.
pub fn factor_letter(i: usize) -> String {
    const LETTERS: &[u8] = b"ABCDEFGHJKLMNOPQRSTUVWXYZ";
    match LETTERS.get(i) {
        Some(&c) => (c as char).to_string(),
        None => format!("x{}", i + 1),
    }
}

// ---------------------------------------------------------------------------------------------
// Terms and models
// ---------------------------------------------------------------------------------------------

/// A monomial term: the power of each factor (all zero = intercept).
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Term {
    /// Exponent of each factor, in factor order.
    pub powers: Vec<u8>,
}

impl Term {
    /// The intercept over `k` factors.
    pub fn intercept(k: usize) -> Self {
        Term { powers: vec![0; k] }
    }

    fn from_pairs(k: usize, pairs: &[(usize, u8)]) -> Self {
        let mut powers = vec![0; k];
        for &(i, p) in pairs {
            powers[i] += p;
        }
        Term { powers }
    }

    /// True for the constant term.
    pub fn is_intercept(&self) -> bool {
        self.powers.iter().all(|&p| p == 0)
    }

    /// Total degree (sum of powers).
    pub fn degree(&self) -> u32 {
        self.powers.iter().map(|&p| u32::from(p)).sum()
    }

    /// Letter name: "Intercept", "A", "AB", "A^2", "A^2B".
    pub fn name(&self) -> String {
        if self.is_intercept() {
            return "Intercept".into();
        }
        let mut s = String::new();
        for (i, &p) in self.powers.iter().enumerate() {
            if p > 0 {
                s.push_str(&factor_letter(i));
                if p > 1 {
                    s.push_str(&format!("^{p}"));
                }
            }
        }
        s
    }

    /// Name with factor names: "speed", "speed*depth", "speed^2"; letters where `names` is short.
    pub fn label(&self, names: &[String]) -> String {
        if self.is_intercept() {
            return "Intercept".into();
        }
        let parts: Vec<String> = self
            .powers
            .iter()
            .enumerate()
            .filter(|(_, &p)| p > 0)
            .map(|(i, &p)| {
                let n = names.get(i).cloned().unwrap_or_else(|| factor_letter(i));
                if p > 1 {
                    format!("{n}^{p}")
                } else {
                    n
                }
            })
            .collect();
        parts.join("*")
    }

    /// Parses a letter name ("AB", "A^2", "A^2B", "Intercept") for `k` factors.
    pub fn parse(name: &str, k: usize) -> Result<Self> {
        let bad = |why: &str| RsmError::InvalidArgument(format!("term '{name}': {why}"));
        let s = name.trim();
        if s.eq_ignore_ascii_case("intercept") || s == "1" {
            return Ok(Term::intercept(k));
        }
        let chars: Vec<char> = s.chars().collect();
        let mut powers = vec![0u8; k];
        let mut pos = 0;
        if chars.is_empty() {
            return Err(bad("empty name"));
        }
        while pos < chars.len() {
            let c = chars[pos];
            let index = if c == 'x' {
                pos += 1;
                let start = pos;
                while pos < chars.len() && chars[pos].is_ascii_digit() {
                    pos += 1;
                }
                let digits: String = chars[start..pos].iter().collect();
                let n: usize = digits
                    .parse()
                    .map_err(|_| bad("expected digits after 'x'"))?;
                n.checked_sub(1)
                    .ok_or_else(|| bad("factor numbers start at 1"))?
            } else {
                pos += 1;
                (0..25)
                    .find(|&i| factor_letter(i) == c.to_string())
                    .ok_or_else(|| bad(&format!("'{c}' is not a factor letter")))?
            };
            if index >= k {
                return Err(bad(&format!(
                    "factor {} does not exist (k = {k})",
                    index + 1
                )));
            }
            let mut power = 1u8;
            if pos < chars.len() && chars[pos] == '^' {
                pos += 1;
                let start = pos;
                while pos < chars.len() && chars[pos].is_ascii_digit() {
                    pos += 1;
                }
                let digits: String = chars[start..pos].iter().collect();
                power = digits
                    .parse()
                    .ok()
                    .filter(|&p| p > 0)
                    .ok_or_else(|| bad("expected a positive power after '^'"))?;
            }
            powers[index] = powers[index]
                .checked_add(power)
                .ok_or_else(|| bad("power too large"))?;
        }
        Ok(Term { powers })
    }

    /// Value of the monomial at point `x` (length k; no check, a short `x` ignores powers).
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.powers
            .iter()
            .zip(x)
            .filter(|(&p, _)| p > 0)
            .map(|(&p, &v)| v.powi(i32::from(p)))
            .product()
    }

    /// Partial derivative with respect to factor `i` at `x`.
    fn derivative(&self, i: usize, x: &[f64]) -> f64 {
        // `get`: a deserialised model may disagree with its factors; that must not panic.
        let p = self.powers.get(i).copied().unwrap_or(0);
        if p == 0 {
            return 0.0;
        }
        let mut v = f64::from(p) * x[i].powi(i32::from(p) - 1);
        for (j, (&q, &xj)) in self.powers.iter().zip(x).enumerate() {
            if j != i && q > 0 {
                v *= xj.powi(i32::from(q));
            }
        }
        v
    }
}

/// Standard polynomial model orders.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum ModelOrder {
    /// Intercept only.
    Mean,
    /// Intercept + main effects.
    Linear,
    /// Linear + all two-factor interactions.
    TwoFactorInteraction,
    /// 2FI + pure quadratics.
    Quadratic,
    /// All monomials of total degree ≤ 3.
    Cubic,
}

impl ModelOrder {
    /// Design-Expert name: "Mean", "Linear", "2FI", "Quadratic", "Cubic".
    pub fn name(self) -> &'static str {
        match self {
            ModelOrder::Mean => "Mean",
            ModelOrder::Linear => "Linear",
            ModelOrder::TwoFactorInteraction => "2FI",
            ModelOrder::Quadratic => "Quadratic",
            ModelOrder::Cubic => "Cubic",
        }
    }
}

/// A polynomial model in k coded factors: an ordered term list that always starts with the
/// intercept (R² and the ANOVA are defined about the mean).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Model {
    name: String,
    k: usize,
    terms: Vec<Term>,
}

impl Model {
    /// Standard model of the given order in `k` factors, terms in Design-Expert order
    /// (A, B, …, AB, AC, …, A^2, B^2, …, then cubic terms).
    pub fn of_order(k: usize, order: ModelOrder) -> Result<Self> {
        if k == 0 {
            return Err(RsmError::NoFactors);
        }
        let mut terms = vec![Term::intercept(k)];
        if order >= ModelOrder::Linear {
            terms.extend((0..k).map(|i| Term::from_pairs(k, &[(i, 1)])));
        }
        if order >= ModelOrder::TwoFactorInteraction {
            for i in 0..k {
                for j in i + 1..k {
                    terms.push(Term::from_pairs(k, &[(i, 1), (j, 1)]));
                }
            }
        }
        if order >= ModelOrder::Quadratic {
            terms.extend((0..k).map(|i| Term::from_pairs(k, &[(i, 2)])));
        }
        if order >= ModelOrder::Cubic {
            for i in 0..k {
                for j in i + 1..k {
                    for l in j + 1..k {
                        terms.push(Term::from_pairs(k, &[(i, 1), (j, 1), (l, 1)]));
                    }
                }
            }
            for i in 0..k {
                for j in i + 1..k {
                    terms.push(Term::from_pairs(k, &[(i, 2), (j, 1)]));
                    terms.push(Term::from_pairs(k, &[(i, 1), (j, 2)]));
                }
            }
            terms.extend((0..k).map(|i| Term::from_pairs(k, &[(i, 3)])));
        }
        Ok(Model {
            name: order.name().to_string(),
            k,
            terms,
        })
    }

    /// Linear model in `k` factors.
    pub fn linear(k: usize) -> Result<Self> {
        Self::of_order(k, ModelOrder::Linear)
    }

    /// Two-factor-interaction model in `k` factors.
    pub fn two_fi(k: usize) -> Result<Self> {
        Self::of_order(k, ModelOrder::TwoFactorInteraction)
    }

    /// Full quadratic model in `k` factors.
    pub fn quadratic(k: usize) -> Result<Self> {
        Self::of_order(k, ModelOrder::Quadratic)
    }

    /// Model from an explicit term list; the intercept is added first if missing.
    pub fn from_terms(k: usize, terms: Vec<Term>) -> Result<Self> {
        if k == 0 {
            return Err(RsmError::NoFactors);
        }
        let mut out = vec![Term::intercept(k)];
        for t in terms {
            if t.powers.len() != k {
                return Err(RsmError::DimensionMismatch {
                    what: format!("powers of term '{}'", t.name()),
                    expected: k,
                    got: t.powers.len(),
                });
            }
            if t.is_intercept() {
                continue;
            }
            if out.contains(&t) {
                return Err(RsmError::InvalidArgument(format!(
                    "term '{}' listed twice",
                    t.name()
                )));
            }
            out.push(t);
        }
        Ok(Model {
            name: "Custom".into(),
            k,
            terms: out,
        })
    }

    /// Model from letter names, e.g. `["A", "B", "AB", "A^2"]`.
    pub fn from_names(k: usize, names: &[&str]) -> Result<Self> {
        let terms = names
            .iter()
            .map(|n| Term::parse(n, k))
            .collect::<Result<Vec<_>>>()?;
        Self::from_terms(k, terms)
    }

    /// The same model without the named terms (a "reduced" model); the intercept stays.
    pub fn without(&self, names: &[&str]) -> Result<Self> {
        let drop = names
            .iter()
            .map(|n| Term::parse(n, self.k))
            .collect::<Result<Vec<_>>>()?;
        for d in &drop {
            if d.is_intercept() {
                return Err(RsmError::InvalidArgument(
                    "the intercept cannot be removed".into(),
                ));
            }
            if !self.terms.contains(d) {
                return Err(RsmError::InvalidArgument(format!(
                    "term '{}' is not in the model",
                    d.name()
                )));
            }
        }
        Ok(Model {
            name: format!("Reduced {}", self.name),
            k: self.k,
            terms: self
                .terms
                .iter()
                .filter(|t| !drop.contains(t))
                .cloned()
                .collect(),
        })
    }

    /// Model name ("Linear", "2FI", "Quadratic", "Cubic", "Custom", "Reduced …").
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of factors.
    pub fn n_factors(&self) -> usize {
        self.k
    }

    /// Number of terms, intercept included.
    pub fn n_terms(&self) -> usize {
        self.terms.len()
    }

    /// Terms in order; the first is the intercept.
    pub fn terms(&self) -> &[Term] {
        &self.terms
    }

    /// Letter names of the terms.
    pub fn term_names(&self) -> Vec<String> {
        self.terms.iter().map(Term::name).collect()
    }

    /// Model-matrix row f(x) at one coded point.
    pub fn row(&self, coded: &[f64]) -> Result<DVector<f64>> {
        if coded.len() != self.k {
            return Err(RsmError::DimensionMismatch {
                what: "coordinates of a point".into(),
                expected: self.k,
                got: coded.len(),
            });
        }
        check_finite("point", coded.iter().copied())?;
        Ok(self.row_unchecked(coded))
    }

    fn row_unchecked(&self, coded: &[f64]) -> DVector<f64> {
        DVector::from_iterator(self.terms.len(), self.terms.iter().map(|t| t.eval(coded)))
    }

    /// Model matrix X (runs × terms) for coded points given one per row.
    pub fn matrix(&self, coded_runs: &[Vec<f64>]) -> Result<DMatrix<f64>> {
        let mut x = DMatrix::zeros(coded_runs.len(), self.terms.len());
        for (r, run) in coded_runs.iter().enumerate() {
            let row = self.row(run)?;
            x.set_row(r, &row.transpose());
        }
        Ok(x)
    }
}

// ---------------------------------------------------------------------------------------------
// Designs
// ---------------------------------------------------------------------------------------------

/// An experimental design: factors and runs in coded units (one row per run).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Design {
    factors: Vec<Factor>,
    runs: Vec<Vec<f64>>,
}

/// Optimality criterion for [`Design::optimal`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Criterion {
    /// Maximise det(X'X): smallest joint confidence region of the coefficients.
    D,
    /// Minimise the average prediction variance over the region, trace((X'X)⁻¹ W).
    I,
}

/// Candidate points for [`Design::optimal`] (and the region the I-criterion averages over).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Candidates {
    /// The 3^k grid of levels −1, 0, +1; the I-criterion averages over the continuous cube.
    Grid3,
    /// Given coded points (e.g. a constrained region); the I-criterion averages over them.
    Points(Vec<Vec<f64>>),
}

/// Settings of the exchange algorithm of [`Design::optimal`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimalOptions {
    /// D or I.
    pub criterion: Criterion,
    /// Where the points come from.
    pub candidates: Candidates,
    /// Seed of the random starts: the same seed gives the same design.
    pub seed: u64,
    /// Independent random starts; the best result is kept.
    pub n_starts: usize,
    /// Cap on exchange passes over the design per start.
    pub max_passes: usize,
}

impl Default for OptimalOptions {
    fn default() -> Self {
        OptimalOptions {
            criterion: Criterion::D,
            candidates: Candidates::Grid3,
            seed: 0,
            n_starts: 10,
            max_passes: 100,
        }
    }
}

/// An optimal design and its criterion values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimalDesign {
    /// The chosen runs (replicated candidates allowed), sorted by candidate index.
    pub design: Design,
    /// Criterion that was optimised.
    pub criterion: Criterion,
    /// ln det(X'X) of the result.
    pub log_det: f64,
    /// Average prediction variance / σ², trace((X'X)⁻¹ W), over the candidates' region.
    pub average_prediction_variance: f64,
}

impl Design {
    /// Design from coded runs (one `Vec` of length k per run); coded values may lie outside
    /// [−1, 1] (e.g. rotatable axial points).
    pub fn new(factors: Vec<Factor>, coded_runs: Vec<Vec<f64>>) -> Result<Self> {
        validate_factors(&factors)?;
        let k = factors.len();
        for (r, run) in coded_runs.iter().enumerate() {
            if run.len() != k {
                return Err(RsmError::DimensionMismatch {
                    what: format!("factor values in run {}", r + 1),
                    expected: k,
                    got: run.len(),
                });
            }
        }
        check_finite("coded design", coded_runs.iter().flatten().copied())?;
        Ok(Design {
            factors,
            runs: coded_runs,
        })
    }

    /// Design from runs in natural units.
    pub fn from_natural(factors: Vec<Factor>, natural_runs: Vec<Vec<f64>>) -> Result<Self> {
        validate_factors(&factors)?;
        check_finite("natural design", natural_runs.iter().flatten().copied())?;
        // Check lengths first: the zip below would silently truncate a long run.
        for (r, run) in natural_runs.iter().enumerate() {
            if run.len() != factors.len() {
                return Err(RsmError::DimensionMismatch {
                    what: format!("factor values in run {}", r + 1),
                    expected: factors.len(),
                    got: run.len(),
                });
            }
        }
        let coded = natural_runs
            .iter()
            .map(|run| {
                run.iter()
                    .zip(&factors)
                    .map(|(&v, f)| f.to_coded(v))
                    .collect()
            })
            .collect::<Vec<Vec<f64>>>();
        Self::new(factors, coded)
    }

    /// Full two-level factorial 2^k in standard (Yates) order: factor A changes fastest.
    pub fn full_factorial(factors: Vec<Factor>) -> Result<Self> {
        validate_factors(&factors)?;
        let k = factors.len();
        if k > MAX_FACTORIAL_K {
            return Err(RsmError::UnsupportedFactorCount {
                design: "full factorial",
                k,
                min: 1,
                max: MAX_FACTORIAL_K,
            });
        }
        let runs = factorial_points(k);
        Self::new(factors, runs)
    }

    /// Central composite design: 2^k factorial, 2k axial points at ±`alpha`, then
    /// `centre_points` centre runs. `alpha` = 1 is face-centred; (2^k)^¼ is rotatable.
    pub fn central_composite(
        factors: Vec<Factor>,
        alpha: f64,
        centre_points: usize,
    ) -> Result<Self> {
        validate_factors(&factors)?;
        let k = factors.len();
        if !(2..=MAX_FACTORIAL_K).contains(&k) {
            return Err(RsmError::UnsupportedFactorCount {
                design: "central composite design",
                k,
                min: 2,
                max: MAX_FACTORIAL_K,
            });
        }
        if !(alpha.is_finite() && alpha > 0.0) {
            return Err(RsmError::InvalidArgument(format!(
                "axial distance alpha = {alpha} must be finite and positive"
            )));
        }
        let mut runs = factorial_points(k);
        for i in 0..k {
            for s in [-alpha, alpha] {
                let mut p = vec![0.0; k];
                p[i] = s;
                runs.push(p);
            }
        }
        runs.extend(vec![vec![0.0; k]; centre_points]);
        Self::new(factors, runs)
    }

    /// Face-centred central composite design (alpha = 1): 2^k + 2k + `centre_points` runs.
    pub fn face_centred_ccd(factors: Vec<Factor>, centre_points: usize) -> Result<Self> {
        Self::central_composite(factors, 1.0, centre_points)
    }

    /// Box–Behnken design for k = 3..7 by the pairs construction (as Design-Expert and pyDOE
    /// build it): every pair of factors at (±1, ±1) with the others at 0, then
    /// `centre_points` centre runs; 4·k(k−1)/2 + c runs (k=3: 12 + c, k=4: 24 + c).
    /// Box and Behnken's own tables for k = 6, 7 use three-factor blocks (48, 56 runs) instead.
    pub fn box_behnken(factors: Vec<Factor>, centre_points: usize) -> Result<Self> {
        validate_factors(&factors)?;
        let k = factors.len();
        if !(3..=7).contains(&k) {
            return Err(RsmError::UnsupportedFactorCount {
                design: "Box-Behnken design",
                k,
                min: 3,
                max: 7,
            });
        }
        let mut runs = Vec::new();
        for i in 0..k {
            for j in i + 1..k {
                for (si, sj) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                    let mut p = vec![0.0; k];
                    p[i] = si;
                    p[j] = sj;
                    runs.push(p);
                }
            }
        }
        runs.extend(vec![vec![0.0; k]; centre_points]);
        Self::new(factors, runs)
    }

    /// D- or I-optimal design of `n_runs` runs for `model`, chosen from a candidate set by a
    /// modified Fedorov exchange from several seeded random starts (deterministic per seed).
    pub fn optimal(
        factors: Vec<Factor>,
        model: &Model,
        n_runs: usize,
        options: &OptimalOptions,
    ) -> Result<OptimalDesign> {
        validate_factors(&factors)?;
        let k = factors.len();
        if model.n_factors() != k {
            return Err(RsmError::DimensionMismatch {
                what: "model factors vs design factors".into(),
                expected: k,
                got: model.n_factors(),
            });
        }
        let p = model.n_terms();
        if n_runs < p {
            return Err(RsmError::TooFewRuns {
                model: model.name().to_string(),
                runs: n_runs,
                terms: p,
            });
        }
        if options.n_starts == 0 {
            return Err(RsmError::InvalidArgument(
                "n_starts must be at least 1".into(),
            ));
        }
        let points = candidate_points(k, &options.candidates)?;
        let cand = model.matrix(&points)?;
        let aliased = aliased_columns(&cand);
        if !aliased.is_empty() {
            return Err(RsmError::RankDeficient {
                rank: p - aliased.len(),
                terms: p,
                aliased: aliased.iter().map(|&j| model.terms[j].name()).collect(),
            });
        }
        let w = moment_matrix(model, &options.candidates)?;
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        let mut best: Option<(Vec<usize>, f64)> = None;
        for _ in 0..options.n_starts {
            let Some(start) = greedy_start(&cand, n_runs, &mut rng) else {
                continue;
            };
            let Some((idx, value)) =
                fedorov_exchange(&cand, &w, start, options.criterion, options.max_passes)
            else {
                continue;
            };
            if best.as_ref().is_none() || best.as_ref().is_some_and(|(_, b)| value < *b) {
                best = Some((idx, value));
            }
        }
        let (mut idx, _) = best.ok_or_else(|| {
            RsmError::InvalidArgument(
                "the exchange found no non-singular design; widen the candidate set".into(),
            )
        })?;
        idx.sort_unstable();
        let runs: Vec<Vec<f64>> = idx.iter().map(|&i| points[i].clone()).collect();
        let design = Design::new(factors, runs)?;
        let x = model.matrix(&design.runs)?;
        let m = x.transpose() * &x;
        let (log_det, apv) = information_criteria(&m, &w).ok_or_else(|| {
            RsmError::InvalidArgument("optimal design is singular (should not happen)".into())
        })?;
        Ok(OptimalDesign {
            design,
            criterion: options.criterion,
            log_det,
            average_prediction_variance: apv,
        })
    }

    /// Appends `n` centre runs.
    pub fn with_centre_points(mut self, n: usize) -> Self {
        let k = self.factors.len();
        self.runs.extend(vec![vec![0.0; k]; n]);
        self
    }

    /// The factors.
    pub fn factors(&self) -> &[Factor] {
        &self.factors
    }

    /// Runs in coded units.
    pub fn runs(&self) -> &[Vec<f64>] {
        &self.runs
    }

    /// Number of runs.
    pub fn n_runs(&self) -> usize {
        self.runs.len()
    }

    /// Number of factors.
    pub fn n_factors(&self) -> usize {
        self.factors.len()
    }

    /// Runs in natural units.
    pub fn natural_runs(&self) -> Vec<Vec<f64>> {
        self.runs
            .iter()
            .map(|run| {
                run.iter()
                    .zip(&self.factors)
                    .map(|(&c, f)| f.to_natural(c))
                    .collect()
            })
            .collect()
    }

    /// Model matrix X of this design for `model`.
    pub fn model_matrix(&self, model: &Model) -> Result<DMatrix<f64>> {
        if model.n_factors() != self.n_factors() {
            return Err(RsmError::DimensionMismatch {
                what: "model factors vs design factors".into(),
                expected: self.n_factors(),
                got: model.n_factors(),
            });
        }
        model.matrix(&self.runs)
    }

    /// ln det(X'X) for `model`, the D-criterion (−∞ when X'X is singular).
    pub fn log_det_information(&self, model: &Model) -> Result<f64> {
        let x = self.model_matrix(model)?;
        let m = x.transpose() * &x;
        Ok(log_det_spd(&m).unwrap_or(f64::NEG_INFINITY))
    }

    /// Average prediction variance / σ² over `region`, the I-criterion (∞ when singular).
    pub fn average_prediction_variance(&self, model: &Model, region: &Candidates) -> Result<f64> {
        let x = self.model_matrix(model)?;
        let w = moment_matrix(model, region)?;
        let m = x.transpose() * &x;
        Ok(information_criteria(&m, &w).map_or(f64::INFINITY, |(_, a)| a))
    }
}

fn factorial_points(k: usize) -> Vec<Vec<f64>> {
    (0..1usize << k)
        .map(|r| {
            (0..k)
                .map(|j| if (r >> j) & 1 == 0 { -1.0 } else { 1.0 })
                .collect()
        })
        .collect()
}

fn candidate_points(k: usize, candidates: &Candidates) -> Result<Vec<Vec<f64>>> {
    match candidates {
        Candidates::Grid3 => {
            if k > MAX_GRID_K {
                return Err(RsmError::UnsupportedFactorCount {
                    design: "3^k candidate grid",
                    k,
                    min: 1,
                    max: MAX_GRID_K,
                });
            }
            let n = 3usize.pow(k as u32);
            Ok((0..n)
                .map(|mut r| {
                    (0..k)
                        .map(|_| {
                            let level = (r % 3) as f64 - 1.0;
                            r /= 3;
                            level
                        })
                        .collect()
                })
                .collect())
        }
        Candidates::Points(pts) => {
            if pts.is_empty() {
                return Err(RsmError::InvalidArgument("candidate list is empty".into()));
            }
            for (r, p) in pts.iter().enumerate() {
                if p.len() != k {
                    return Err(RsmError::DimensionMismatch {
                        what: format!("coordinates of candidate {}", r + 1),
                        expected: k,
                        got: p.len(),
                    });
                }
            }
            check_finite("candidate points", pts.iter().flatten().copied())?;
            Ok(pts.clone())
        }
    }
}

/// W = mean of f(x) f(x)' over the region: exact uniform moments of the cube [−1, 1]^k for the
/// grid (so the I-criterion is the true average over the box), the candidate average otherwise.
fn moment_matrix(model: &Model, region: &Candidates) -> Result<DMatrix<f64>> {
    let p = model.n_terms();
    match region {
        Candidates::Grid3 => {
            // E[x^e] for x ~ U(−1, 1) is 1/(e+1) for even e and 0 for odd e.
            let moment = |e: u32| {
                if e & 1 == 0 {
                    1.0 / f64::from(e + 1)
                } else {
                    0.0
                }
            };
            Ok(DMatrix::from_fn(p, p, |a, b| {
                model.terms[a]
                    .powers
                    .iter()
                    .zip(&model.terms[b].powers)
                    .map(|(&x, &y)| moment(u32::from(x) + u32::from(y)))
                    .product()
            }))
        }
        Candidates::Points(pts) => {
            let cand = model.matrix(&candidate_points(model.n_factors(), region)?)?;
            Ok(cand.transpose() * &cand / pts.len() as f64)
        }
    }
}

fn log_det_spd(m: &DMatrix<f64>) -> Option<f64> {
    let chol = m.clone().cholesky()?;
    let l = chol.l_dirty();
    let mut s = 0.0;
    for i in 0..m.nrows() {
        let d = l[(i, i)];
        if d <= 0.0 || !d.is_finite() {
            return None;
        }
        s += 2.0 * d.ln();
    }
    Some(s)
}

/// (ln det M, trace(M⁻¹ W)), or `None` when M is numerically singular.
fn information_criteria(m: &DMatrix<f64>, w: &DMatrix<f64>) -> Option<(f64, f64)> {
    let minv = spd_inverse(m)?;
    Some((log_det_spd(m)?, (minv * w).trace()))
}

/// Inverse of a symmetric positive definite matrix by Cholesky, rejecting near-singular ones
/// (a tiny pivot relative to the largest diagonal means the design cannot estimate the model).
fn spd_inverse(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let scale = m.diagonal().max();
    let chol = m.clone().cholesky()?;
    let l = chol.l_dirty();
    let min_pivot = (0..m.nrows())
        .map(|i| l[(i, i)])
        .fold(f64::INFINITY, f64::min);
    if min_pivot.is_nan() || min_pivot * min_pivot <= 1e-12 * scale {
        return None;
    }
    Some(chol.inverse())
}

/// Initial design: a random first point, then greedily the candidate of largest regularised
/// prediction variance until the model is estimable (p points), then random points. Greedy
/// filling guarantees a non-singular start where a purely random one often is singular.
fn greedy_start(cand: &DMatrix<f64>, n: usize, rng: &mut ChaCha8Rng) -> Option<Vec<usize>> {
    let (nc, p) = cand.shape();
    let mut idx = vec![rng.random_range(0..nc)];
    let mut m = DMatrix::<f64>::identity(p, p) * 1e-6;
    let add = |m: &mut DMatrix<f64>, i: usize| {
        let r = cand.row(i);
        *m += r.transpose() * r;
    };
    add(&mut m, idx[0]);
    while idx.len() < p.min(n) {
        let minv = m.clone().cholesky()?.inverse();
        let v = cand * &minv;
        let d: Vec<f64> = (0..nc).map(|j| v.row(j).dot(&cand.row(j))).collect();
        let dmax = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // Random choice among near-ties gives the starts their diversity on symmetric grids.
        let ties: Vec<usize> = (0..nc).filter(|&j| d[j] >= dmax * (1.0 - 1e-9)).collect();
        if ties.is_empty() {
            return None; // NaN variances: give up on this start
        }
        let j = ties[rng.random_range(0..ties.len())];
        idx.push(j);
        add(&mut m, j);
    }
    while idx.len() < n {
        let j = rng.random_range(0..nc);
        idx.push(j);
    }
    Some(idx)
}

/// Modified Fedorov exchange: for each design point in turn, swap it for the candidate that
/// improves the criterion most, until a full pass makes no swap. Swap effects use the rank-2
/// update formulas, so one pass costs O(n·N·p) plus one re-inversion per accepted swap.
/// Returns the indices and the value to minimise (−ln det or trace(M⁻¹W)).
fn fedorov_exchange(
    cand: &DMatrix<f64>,
    w: &DMatrix<f64>,
    mut idx: Vec<usize>,
    criterion: Criterion,
    max_passes: usize,
) -> Option<(Vec<usize>, f64)> {
    let nc = cand.nrows();
    let info = |idx: &[usize]| {
        let mut m = DMatrix::<f64>::zeros(cand.ncols(), cand.ncols());
        for &i in idx {
            let r = cand.row(i);
            m += r.transpose() * r;
        }
        m
    };
    let mut m = info(&idx);
    let mut minv = spd_inverse(&m)?;
    // Per-candidate products with the current inverse; refreshed only after a swap.
    let refresh = |minv: &DMatrix<f64>| {
        let v = cand * minv; // row j: (M⁻¹ x_j)'
        match criterion {
            Criterion::D => (v, None, 0.0),
            Criterion::I => {
                let a = minv * w * minv;
                (v, Some(cand * &a), (minv * w).trace())
            }
        }
    };
    let (mut v, mut a_mat, mut base) = refresh(&minv);
    for _ in 0..max_passes {
        let mut swapped = false;
        for slot in idx.iter_mut() {
            let i = *slot;
            let d_ii = v.row(i).dot(&cand.row(i));
            let a_ii = a_mat.as_ref().map_or(0.0, |u| u.row(i).dot(&cand.row(i)));
            let mut best_j = None;
            // D: best det ratio > 1; I: best new trace < current.
            let mut best_gain = 0.0;
            for j in 0..nc {
                if j == i {
                    continue;
                }
                let d_jj = v.row(j).dot(&cand.row(j));
                let d_ij = v.row(i).dot(&cand.row(j));
                // det(M')/det(M) after swapping x_i out and x_j in.
                let ratio = (1.0 + d_jj) * (1.0 - d_ii) + d_ij * d_ij;
                let gain = match &a_mat {
                    None => ratio - 1.0,
                    Some(u) => {
                        if ratio <= 1e-8 {
                            continue;
                        }
                        let a_jj = u.row(j).dot(&cand.row(j));
                        let a_ij = u.row(i).dot(&cand.row(j));
                        // trace(G⁻¹H) of the Woodbury update, with det G = −ratio.
                        let reduction = ((d_ii - 1.0) * a_jj - 2.0 * d_ij * a_ij
                            + (1.0 + d_jj) * a_ii)
                            / (-ratio);
                        reduction / base.max(f64::MIN_POSITIVE)
                    }
                };
                if gain > best_gain {
                    best_gain = gain;
                    best_j = Some(j);
                }
            }
            if let Some(j) = best_j.filter(|_| best_gain > 1e-10) {
                let ri = cand.row(i);
                let rj = cand.row(j);
                let m_new = &m - ri.transpose() * ri + rj.transpose() * rj;
                // Recompute the inverse from scratch: repeated rank-2 updates drift.
                if let Some(inv) = spd_inverse(&m_new) {
                    m = m_new;
                    minv = inv;
                    (v, a_mat, base) = refresh(&minv);
                    *slot = j;
                    swapped = true;
                }
            }
        }
        if !swapped {
            break;
        }
    }
    // Recompute from the final index set so rounding from the updates cannot leak in.
    let m = info(&idx);
    let (ld, apv) = information_criteria(&m, w)?;
    let value = match criterion {
        Criterion::D => -ld,
        Criterion::I => apv,
    };
    Some((idx, value))
}

/// Indices of columns that are (numerically) linear combinations of earlier columns, found by
/// modified Gram–Schmidt with re-orthogonalisation in column order, so the later of two
/// aliased terms is the one reported.
fn aliased_columns(x: &DMatrix<f64>) -> Vec<usize> {
    let mut basis: Vec<DVector<f64>> = Vec::new();
    let mut aliased = Vec::new();
    for j in 0..x.ncols() {
        let col = x.column(j).into_owned();
        let norm0 = col.norm();
        let mut r = col;
        for _ in 0..2 {
            for q in &basis {
                let c = q.dot(&r);
                r.axpy(-c, q, 1.0);
            }
        }
        let nr = r.norm();
        if norm0 == 0.0 || nr <= ALIAS_TOL * norm0 {
            aliased.push(j);
        } else {
            basis.push(r / nr);
        }
    }
    aliased
}

// ---------------------------------------------------------------------------------------------
// Distributions (F and t tail probabilities via statrs' regularised incomplete beta)
// ---------------------------------------------------------------------------------------------

/// P(F > f) for F(d1, d2); written with the complementary beta argument d2/(d2 + d1 f) so tiny
/// p-values keep their digits.
fn f_sf(f: f64, d1: f64, d2: f64) -> Option<f64> {
    if f.is_nan() || d1 <= 0.0 || d2 <= 0.0 {
        return None;
    }
    if f.is_infinite() {
        return Some(0.0);
    }
    if f <= 0.0 {
        return Some(1.0);
    }
    let x = (d2 / (d2 + d1 * f)).clamp(0.0, 1.0);
    statrs::function::beta::checked_beta_reg(d2 / 2.0, d1 / 2.0, x).ok()
}

/// Two-sided P(|T| > |t|) for Student's t with `df` degrees of freedom.
fn t_two_sided(t: f64, df: f64) -> Option<f64> {
    if t.is_nan() || df <= 0.0 {
        return None;
    }
    if t.is_infinite() {
        return Some(0.0);
    }
    let x = (df / (df + t * t)).clamp(0.0, 1.0);
    statrs::function::beta::checked_beta_reg(df / 2.0, 0.5, x).ok()
}

/// num/den as a test statistic: infinite when only the noise is zero, undefined when both are.
fn stat_ratio(num: f64, den: f64) -> Option<f64> {
    if den > 0.0 {
        Some(num / den)
    } else if num > 0.0 {
        Some(f64::INFINITY)
    } else {
        None
    }
}

// ---------------------------------------------------------------------------------------------
// Response surfaces
// ---------------------------------------------------------------------------------------------

/// A polynomial in coded units with its factors: a fitted model, or one rebuilt from
/// published coded coefficients.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResponseSurface {
    factors: Vec<Factor>,
    model: Model,
    coefficients: Vec<f64>,
}

/// A term of the natural-unit equation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NaturalCoefficient {
    /// The monomial in natural factor values.
    pub term: Term,
    /// Letter name ("A", "AB", "A^2").
    pub name: String,
    /// Name with factor names.
    pub label: String,
    /// Coefficient in natural units.
    pub value: f64,
}

/// What [`ResponseSurface::optimize`] aims for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Goal {
    /// Bring the prediction to this value (e.g. an angle of repose of 29.85°).
    Target(f64),
    /// Largest prediction in the box.
    Maximize,
    /// Smallest prediction in the box.
    Minimize,
}

/// Settings of [`ResponseSurface::optimize`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimizeOptions {
    /// Uniform random starts in the box, on top of the centre, face centres and corners.
    pub n_random_starts: usize,
    /// Seed of the random starts.
    pub seed: u64,
    /// Iteration cap of each local search.
    pub max_iter: usize,
}

impl Default for OptimizeOptions {
    fn default() -> Self {
        OptimizeOptions {
            n_random_starts: 32,
            seed: 0,
            max_iter: 2000,
        }
    }
}

/// The best point found by [`ResponseSurface::optimize`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    /// Point in coded units (inside [−1, 1]^k).
    pub coded: Vec<f64>,
    /// Point in natural units.
    pub natural: Vec<f64>,
    /// Predicted response there.
    pub prediction: f64,
    /// Euclidean distance from the design centre in coded units (the tie-breaker).
    pub distance_from_centre: f64,
}

/// Predictions over a two-factor grid for a response-surface or contour plot.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceGrid {
    /// Index of the factor along the rows of `z`.
    pub x_factor: usize,
    /// Index of the factor along the columns of `z`.
    pub y_factor: usize,
    /// Natural values of the x factor (low → high).
    pub x: Vec<f64>,
    /// Natural values of the y factor (low → high).
    pub y: Vec<f64>,
    /// Natural values of all factors at which the others are held.
    pub held: Vec<f64>,
    /// `z[(i, j)]` = prediction at `x[i]`, `y[j]`.
    pub z: DMatrix<f64>,
}

impl ResponseSurface {
    /// Surface from coded coefficients (one per model term, in model order).
    pub fn new(factors: Vec<Factor>, model: Model, coefficients: Vec<f64>) -> Result<Self> {
        validate_factors(&factors)?;
        if model.n_factors() != factors.len() {
            return Err(RsmError::DimensionMismatch {
                what: "model factors vs surface factors".into(),
                expected: factors.len(),
                got: model.n_factors(),
            });
        }
        if coefficients.len() != model.n_terms() {
            return Err(RsmError::DimensionMismatch {
                what: "coefficients".into(),
                expected: model.n_terms(),
                got: coefficients.len(),
            });
        }
        check_finite("coefficients", coefficients.iter().copied())?;
        Ok(ResponseSurface {
            factors,
            model,
            coefficients,
        })
    }

    /// The factors.
    pub fn factors(&self) -> &[Factor] {
        &self.factors
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Coded coefficients in model order.
    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    fn check_point(&self, x: &[f64], what: &str) -> Result<()> {
        if x.len() != self.factors.len() {
            return Err(RsmError::DimensionMismatch {
                what: what.into(),
                expected: self.factors.len(),
                got: x.len(),
            });
        }
        check_finite(what, x.iter().copied())
    }

    fn eval(&self, x: &[f64]) -> f64 {
        self.model
            .terms
            .iter()
            .zip(&self.coefficients)
            .map(|(t, b)| b * t.eval(x))
            .sum()
    }

    fn grad(&self, x: &[f64]) -> Vec<f64> {
        (0..x.len())
            .map(|i| {
                self.model
                    .terms
                    .iter()
                    .zip(&self.coefficients)
                    .map(|(t, b)| b * t.derivative(i, x))
                    .sum()
            })
            .collect()
    }

    /// Prediction at a coded point.
    pub fn predict_coded(&self, coded: &[f64]) -> Result<f64> {
        self.check_point(coded, "coded point")?;
        Ok(self.eval(coded))
    }

    /// Prediction at a natural-unit point.
    pub fn predict(&self, natural: &[f64]) -> Result<f64> {
        self.check_point(natural, "natural point")?;
        Ok(self.eval(&self.to_coded(natural)))
    }

    /// Gradient of the prediction with respect to the coded factors.
    pub fn gradient_coded(&self, coded: &[f64]) -> Result<Vec<f64>> {
        self.check_point(coded, "coded point")?;
        Ok(self.grad(coded))
    }

    fn to_coded(&self, natural: &[f64]) -> Vec<f64> {
        natural
            .iter()
            .zip(&self.factors)
            .map(|(&v, f)| f.to_coded(v))
            .collect()
    }

    fn to_natural(&self, coded: &[f64]) -> Vec<f64> {
        coded
            .iter()
            .zip(&self.factors)
            .map(|(&c, f)| f.to_natural(c))
            .collect()
    }

    /// The equation in natural units, by expanding each coded term with
    /// x_coded = (x − centre)/half_range. For a hierarchical model the terms are the model's
    /// own; otherwise lower-order terms appear too (listed after the model's terms).
    pub fn natural_coefficients(&self) -> Vec<NaturalCoefficient> {
        let k = self.factors.len();
        let mut acc: BTreeMap<Vec<u8>, f64> = BTreeMap::new();
        for (t, &b) in self.model.terms.iter().zip(&self.coefficients) {
            // Expand ∏_i ((x_i − m_i)/h_i)^{a_i} factor by factor into natural monomials.
            let mut poly: Vec<(Vec<u8>, f64)> = vec![(vec![0; k], b)];
            for (i, &a) in t.powers.iter().enumerate() {
                if a == 0 {
                    continue;
                }
                let m = self.factors[i].centre();
                let h = self.factors[i].half_range();
                let mut next = Vec::new();
                for (pw, c) in &poly {
                    for j in 0..=a {
                        let binom = binomial(a, j);
                        let coef = c * binom * (-m).powi(i32::from(a - j)) / h.powi(i32::from(a));
                        let mut q = pw.clone();
                        q[i] = j;
                        next.push((q, coef));
                    }
                }
                poly = next;
            }
            for (pw, c) in poly {
                *acc.entry(pw).or_insert(0.0) += c;
            }
        }
        let names: Vec<String> = self.factors.iter().map(|f| f.name.clone()).collect();
        let mut out = Vec::new();
        for t in &self.model.terms {
            if let Some(v) = acc.remove(&t.powers) {
                out.push((t.clone(), v));
            }
        }
        let mut extra: Vec<(Term, f64)> = acc
            .into_iter()
            .map(|(powers, v)| (Term { powers }, v))
            .collect();
        extra.sort_by_key(|(t, _)| (t.degree(), std::cmp::Reverse(t.powers.clone())));
        out.extend(extra);
        out.into_iter()
            .map(|(term, value)| NaturalCoefficient {
                name: term.name(),
                label: term.label(&names),
                term,
                value,
            })
            .collect()
    }

    /// Best point in the coded box [−1, 1]^k for `goal`, from multiple starts (centre, face
    /// centres, corners for k ≤ 8, seeded random points) by projected gradient descent.
    /// A reachable target is met to 1e-10 relative, and each such point is first slid along
    /// the level set toward the centre; among equally good points the one nearest the design
    /// centre wins.
    pub fn optimize(&self, goal: Goal, options: &OptimizeOptions) -> Result<Optimum> {
        if let Goal::Target(t) = goal {
            check_finite("target", [t])?;
        }
        let k = self.factors.len();
        // Response scale, so tolerances and step sizes do not depend on the response's units.
        let scale = self
            .coefficients
            .iter()
            .skip(1)
            .fold(0.0f64, |m, b| m.max(b.abs()));
        // A flat surface has no scale of its own; any positive value will do.
        let scale = if scale > 0.0 { scale } else { 1.0 };
        let objective = |x: &[f64]| -> (f64, Vec<f64>) {
            let y = self.eval(x);
            let g = self.grad(x);
            match goal {
                Goal::Target(t) => {
                    let r = (y - t) / scale;
                    (r * r, g.iter().map(|gi| 2.0 * r * gi / scale).collect())
                }
                Goal::Maximize => (-y / scale, g.iter().map(|gi| -gi / scale).collect()),
                Goal::Minimize => (y / scale, g.iter().map(|gi| gi / scale).collect()),
            }
        };
        let mut starts = vec![vec![0.0; k]];
        for i in 0..k {
            for s in [-1.0, 1.0] {
                let mut p = vec![0.0; k];
                p[i] = s;
                starts.push(p);
            }
        }
        if k <= 8 {
            starts.extend(factorial_points(k));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        for _ in 0..options.n_random_starts {
            starts.push((0..k).map(|_| rng.random_range(-1.0..=1.0)).collect());
        }
        let mut results: Vec<Vec<f64>> = starts
            .iter()
            .map(|x0| projected_descent(&objective, x0, options.max_iter).0)
            .collect();
        // Rank by the goal's own measure, then by distance from the centre among ties. For a
        // target the tie tolerance is the one the level-set slide holds the target to.
        let (measure_tol, target) = match goal {
            Goal::Target(t) => (1e-10 * scale.max(t.abs()).max(1.0), Some(t)),
            _ => (0.0, None),
        };
        if let Some(t) = target {
            for x in results.iter_mut() {
                if (self.eval(x) - t).abs() <= 1e-6 * scale {
                    *x = self.slide_toward_centre(x.clone(), t, measure_tol);
                }
            }
        }
        let measure = |x: &[f64]| match goal {
            Goal::Target(t) => (self.eval(x) - t).abs(),
            Goal::Maximize => -self.eval(x),
            Goal::Minimize => self.eval(x),
        };
        let best_m = results
            .iter()
            .map(|x| measure(x))
            .fold(f64::INFINITY, f64::min);
        let tie = measure_tol.max(1e-9 * (scale + best_m.abs()));
        let winner = results
            .iter()
            .filter(|x| measure(x) <= best_m + tie)
            .min_by(|a, b| norm(a).total_cmp(&norm(b)))
            .cloned()
            .ok_or_else(|| RsmError::InvalidArgument("optimisation produced no point".into()))?;
        Ok(Optimum {
            natural: self.to_natural(&winner),
            prediction: self.eval(&winner),
            distance_from_centre: norm(&winner),
            coded: winner,
        })
    }

    /// Moves a point with ŷ = target toward the centre while keeping ŷ = target: each step
    /// takes the minimum-norm point of the linearised level set inside the box (found by
    /// bisection on the multiplier), then Newton-projects back onto the true level set.
    fn slide_toward_centre(&self, mut x: Vec<f64>, target: f64, tol: f64) -> Vec<f64> {
        x = self.restore_level(x, target, tol);
        if (self.eval(&x) - target).abs() > tol {
            return x;
        }
        for _ in 0..200 {
            let a = self.grad(&x);
            if norm(&a) == 0.0 {
                break;
            }
            let b = target - self.eval(&x) + dot(&a, &x);
            let z = min_norm_on_hyperplane_in_box(&a, b);
            let mut accepted = false;
            let mut alpha = 1.0;
            while alpha > 1e-6 {
                let trial: Vec<f64> = x
                    .iter()
                    .zip(&z)
                    .map(|(xi, zi)| xi + alpha * (zi - xi))
                    .collect();
                let trial = self.restore_level(trial, target, tol);
                if (self.eval(&trial) - target).abs() <= tol && norm(&trial) < norm(&x) - 1e-13 {
                    x = trial;
                    accepted = true;
                    break;
                }
                alpha *= 0.5;
            }
            if !accepted {
                break;
            }
        }
        x
    }

    /// Newton projection onto ŷ = target along the gradient of the free coordinates (those
    /// not pinned at a bound in the direction of the step), clipped to the box.
    fn restore_level(&self, mut x: Vec<f64>, target: f64, tol: f64) -> Vec<f64> {
        for _ in 0..50 {
            let c = self.eval(&x) - target;
            if c.abs() <= tol * 0.1 {
                break;
            }
            let g = self.grad(&x);
            let free: Vec<f64> = g
                .iter()
                .zip(&x)
                .map(|(&gi, &xi)| {
                    let step = -c * gi;
                    if (xi >= 1.0 && step > 0.0) || (xi <= -1.0 && step < 0.0) {
                        0.0
                    } else {
                        gi
                    }
                })
                .collect();
            let gg = dot(&free, &free);
            if gg == 0.0 {
                break;
            }
            for (xi, gi) in x.iter_mut().zip(&free) {
                *xi = (*xi - c * gi / gg).clamp(-1.0, 1.0);
            }
        }
        x
    }

    /// Predictions on an `nx` × `ny` grid over the natural ranges of two factors, the others
    /// held at `held` (natural units, all k values; the varied entries are ignored) or at their
    /// centres when `None`.
    pub fn surface_grid(
        &self,
        x_factor: usize,
        y_factor: usize,
        held: Option<&[f64]>,
        nx: usize,
        ny: usize,
    ) -> Result<SurfaceGrid> {
        let k = self.factors.len();
        if x_factor >= k || y_factor >= k || x_factor == y_factor {
            return Err(RsmError::InvalidArgument(format!(
                "grid factors {x_factor} and {y_factor} must be distinct indices below {k}"
            )));
        }
        if nx < 2 || ny < 2 {
            return Err(RsmError::InvalidArgument(format!(
                "grid needs at least 2 points per axis, got {nx} x {ny}"
            )));
        }
        let held: Vec<f64> = match held {
            Some(h) => {
                self.check_point(h, "held factor values")?;
                h.to_vec()
            }
            None => self.factors.iter().map(Factor::centre).collect(),
        };
        let axis = |f: &Factor, n: usize| -> Vec<f64> {
            (0..n)
                .map(|i| f.low + (f.high - f.low) * i as f64 / (n - 1) as f64)
                .collect()
        };
        let xs = axis(&self.factors[x_factor], nx);
        let ys = axis(&self.factors[y_factor], ny);
        let mut point = held.clone();
        let mut z = DMatrix::zeros(nx, ny);
        for (i, &xv) in xs.iter().enumerate() {
            for (j, &yv) in ys.iter().enumerate() {
                point[x_factor] = xv;
                point[y_factor] = yv;
                z[(i, j)] = self.eval(&self.to_coded(&point));
            }
        }
        Ok(SurfaceGrid {
            x_factor,
            y_factor,
            x: xs,
            y: ys,
            held,
            z,
        })
    }
}

fn binomial(n: u8, k: u8) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * f64::from(n - i) / f64::from(i + 1))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// argmin |z| subject to a·z = b and z ∈ [−1, 1]^k. The KKT point is z = clip(λa), and
/// a·clip(λa) is non-decreasing in λ, so bisection on λ finds it; an unreachable b gives the
/// box corner closest to the hyperplane.
fn min_norm_on_hyperplane_in_box(a: &[f64], b: f64) -> Vec<f64> {
    let z_of = |lam: f64| -> Vec<f64> { a.iter().map(|&ai| (lam * ai).clamp(-1.0, 1.0)).collect() };
    let amin = a
        .iter()
        .filter(|v| **v != 0.0)
        .fold(f64::INFINITY, |m, v| m.min(v.abs()));
    if !amin.is_finite() {
        return vec![0.0; a.len()];
    }
    // Beyond |λ| = 1/min|a_i| every coordinate is clipped.
    let lam_max = 1.0 / amin;
    let (mut lo, mut hi) = (-lam_max, lam_max);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if dot(a, &z_of(mid)) < b {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    z_of(0.5 * (lo + hi))
}

/// Projected gradient descent with Armijo backtracking on the projection arc, inside [−1, 1]^k.
fn projected_descent<F: Fn(&[f64]) -> (f64, Vec<f64>)>(
    f: &F,
    x0: &[f64],
    max_iter: usize,
) -> (Vec<f64>, f64) {
    let mut x: Vec<f64> = x0.iter().map(|v| v.clamp(-1.0, 1.0)).collect();
    let (mut fx, mut gx) = f(&x);
    let mut step = 1.0;
    for _ in 0..max_iter {
        let mut t = step;
        let mut moved = false;
        while t > 1e-16 {
            let xn: Vec<f64> = x
                .iter()
                .zip(&gx)
                .map(|(xi, gi)| (xi - t * gi).clamp(-1.0, 1.0))
                .collect();
            let d: Vec<f64> = xn.iter().zip(&x).map(|(a, b)| a - b).collect();
            if norm(&d) < 1e-15 {
                break;
            }
            let (fn_, gn) = f(&xn);
            if fn_ <= fx + 1e-4 * dot(&gx, &d) {
                let small = norm(&d) < 1e-13 && (fx - fn_).abs() <= 1e-15 * (1.0 + fx.abs());
                x = xn;
                fx = fn_;
                gx = gn;
                moved = !small;
                break;
            }
            t *= 0.5;
        }
        if !moved {
            break;
        }
        // Let the step grow again after a success so flat regions are crossed quickly.
        step = (t * 2.0).min(1e6);
    }
    (x, fx)
}

// ---------------------------------------------------------------------------------------------
// Fitting
// ---------------------------------------------------------------------------------------------

/// One coefficient of a fit in coded units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Coefficient {
    /// Letter name ("A", "AB", "A^2").
    pub name: String,
    /// Name with factor names.
    pub label: String,
    /// Estimate in coded units.
    pub estimate: f64,
    /// Standard error (`None` without residual degrees of freedom).
    pub std_error: Option<f64>,
    /// t = estimate / standard error.
    pub t_value: Option<f64>,
    /// Two-sided p-value of t.
    pub p_value: Option<f64>,
    /// Variance inflation factor (`None` for the intercept).
    pub vif: Option<f64>,
}

/// One ANOVA line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnovaRow {
    /// Source of variation ("Model", "A", "Residual", "Lack of Fit", …).
    pub source: String,
    /// Sum of squares.
    pub sum_sq: f64,
    /// Degrees of freedom.
    pub df: usize,
    /// Mean square SS/df (`None` for df = 0).
    pub mean_sq: Option<f64>,
    /// F value against the residual (or pure-error) mean square.
    pub f_value: Option<f64>,
    /// P(F > f).
    pub p_value: Option<f64>,
}

impl AnovaRow {
    fn new(source: &str, sum_sq: f64, df: usize) -> Self {
        AnovaRow {
            source: source.to_string(),
            sum_sq,
            df,
            mean_sq: (df > 0).then(|| sum_sq / df as f64),
            f_value: None,
            p_value: None,
        }
    }

    fn tested(mut self, denom_ms: Option<f64>, denom_df: usize) -> Self {
        if let (Some(ms), Some(dms)) = (self.mean_sq, denom_ms) {
            if denom_df > 0 {
                self.f_value = stat_ratio(ms, dms);
                self.p_value = self
                    .f_value
                    .and_then(|f| f_sf(f, self.df as f64, denom_df as f64));
            }
        }
        self
    }
}

/// ANOVA of a fit. Term rows use **partial (Type III)** sums of squares: each term's SS is the
/// rise in residual SS when that term alone is dropped (as Design-Expert reports for RSM), so
/// they add up to the model SS only for orthogonal designs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Anova {
    /// The model against the mean.
    pub model: AnovaRow,
    /// One row per non-intercept term (partial SS, 1 df each).
    pub terms: Vec<AnovaRow>,
    /// Residual.
    pub residual: AnovaRow,
    /// Lack of fit (residual minus pure error), when replicates leave it df > 0.
    pub lack_of_fit: Option<AnovaRow>,
    /// Pure error from replicated runs, when there are any.
    pub pure_error: Option<AnovaRow>,
    /// Corrected total.
    pub total: AnovaRow,
}

/// Summary statistics of a fit (`None` where undefined, e.g. without residual df).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitStats {
    /// Number of runs.
    pub n_runs: usize,
    /// Number of terms, intercept included.
    pub n_terms: usize,
    /// Residual standard deviation √MS_resid.
    pub std_dev: Option<f64>,
    /// Mean response.
    pub mean: f64,
    /// Coefficient of variation, 100·std_dev/|mean| %.
    pub cv_percent: Option<f64>,
    /// R² = 1 − SS_resid/SS_total.
    pub r_squared: Option<f64>,
    /// R² adjusted for degrees of freedom.
    pub adj_r_squared: Option<f64>,
    /// 1 − PRESS/SS_total.
    pub pred_r_squared: Option<f64>,
    /// Σ (e_i/(1 − h_ii))²: leave-one-out prediction error sum of squares.
    pub press: Option<f64>,
    /// (max ŷ − min ŷ)/√(p·MS_resid/n) over the runs; above 4 is adequate signal.
    pub adeq_precision: Option<f64>,
}

/// A least-squares fit of a model to a design's responses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// The fitted surface (coded coefficients), for prediction and optimisation.
    pub surface: ResponseSurface,
    /// Coefficient table in model order.
    pub coefficients: Vec<Coefficient>,
    /// ANOVA (partial SS per term).
    pub anova: Anova,
    /// R² family and friends.
    pub stats: FitStats,
    /// Observed responses.
    pub response: Vec<f64>,
    /// Fitted values at the runs.
    pub fitted: Vec<f64>,
    /// Residuals y − ŷ.
    pub residuals: Vec<f64>,
    /// Leverages h_ii (diagonal of the hat matrix).
    pub leverages: Vec<f64>,
    /// Internally studentised residuals e_i/(σ√(1 − h_ii)).
    pub studentized_residuals: Vec<Option<f64>>,
    /// (X'X)⁻¹ in coded units; times MS_resid it is the coefficient covariance.
    pub cov_unscaled: Vec<Vec<f64>>,
    /// Residual degrees of freedom n − p.
    pub df_resid: usize,
}

/// Fits `model` to `response` (one value per run of `design`) by Householder QR least squares
/// and computes the coefficient table, ANOVA and statistics.
pub fn fit(design: &Design, model: &Model, response: &[f64]) -> Result<Fit> {
    validate_factors(&design.factors)?;
    if model.n_factors() != design.n_factors() {
        return Err(RsmError::DimensionMismatch {
            what: "model factors vs design factors".into(),
            expected: design.n_factors(),
            got: model.n_factors(),
        });
    }
    let n = design.n_runs();
    let p = model.n_terms();
    if response.len() != n {
        return Err(RsmError::DimensionMismatch {
            what: "responses (one per run)".into(),
            expected: n,
            got: response.len(),
        });
    }
    check_finite("response", response.iter().copied())?;
    check_finite("coded design", design.runs.iter().flatten().copied())?;
    if n < p {
        return Err(RsmError::TooFewRuns {
            model: model.name().to_string(),
            runs: n,
            terms: p,
        });
    }
    let x = design.model_matrix(model)?;
    let aliased = aliased_columns(&x);
    if !aliased.is_empty() {
        return Err(RsmError::RankDeficient {
            rank: p - aliased.len(),
            terms: p,
            aliased: aliased.iter().map(|&j| model.terms[j].name()).collect(),
        });
    }
    let y = DVector::from_column_slice(response);
    let qr = x.clone().qr();
    let q = qr.q();
    let r = qr.r();
    let qty = q.transpose() * &y;
    let beta = r
        .solve_upper_triangular(&qty)
        .ok_or_else(|| RsmError::RankDeficient {
            rank: p - 1,
            terms: p,
            aliased: vec![],
        })?;
    let r_inv = r
        .solve_upper_triangular(&DMatrix::identity(p, p))
        .ok_or_else(|| RsmError::RankDeficient {
            rank: p - 1,
            terms: p,
            aliased: vec![],
        })?;
    let cov = &r_inv * r_inv.transpose();
    let fitted = &x * &beta;
    let resid = &y - &fitted;
    let leverages: Vec<f64> = (0..n).map(|i| q.row(i).norm_squared()).collect();

    let mean = y.mean();
    // Sums of squares below the rounding level of the data are exactly zero: otherwise a
    // noise-free or constant response gives F ratios of rounding noise.
    let floor = (1e-12 * y.norm()).powi(2);
    let snap = |ss: f64| if ss <= floor { 0.0 } else { ss };
    let ss_total = snap(y.iter().map(|v| (v - mean).powi(2)).sum());
    let ss_resid = snap(resid.norm_squared());
    let ss_model = snap(fitted.iter().map(|v| (v - mean).powi(2)).sum());
    let df_resid = n - p;
    let df_model = p - 1;
    let ms_resid = (df_resid > 0).then(|| ss_resid / df_resid as f64);
    let sigma = ms_resid.map(f64::sqrt);

    let names: Vec<String> = design.factors.iter().map(|f| f.name.clone()).collect();
    let coefficients: Vec<Coefficient> = (0..p)
        .map(|j| {
            let term = &model.terms[j];
            let se = sigma.map(|s| s * cov[(j, j)].sqrt());
            let t = se.and_then(|s| stat_ratio(beta[j].abs(), s).map(|t| t * beta[j].signum()));
            let vif = (!term.is_intercept()).then(|| {
                let col = x.column(j);
                let m = col.mean();
                cov[(j, j)] * col.iter().map(|v| (v - m).powi(2)).sum::<f64>()
            });
            Coefficient {
                name: term.name(),
                label: term.label(&names),
                estimate: beta[j],
                std_error: se,
                t_value: t,
                p_value: t.and_then(|t| t_two_sided(t, df_resid as f64)),
                vif,
            }
        })
        .collect();

    let terms: Vec<AnovaRow> = (1..p)
        .map(|j| {
            // Partial SS of a single column: β_j² / [(X'X)⁻¹]_jj.
            let ss = snap(beta[j] * beta[j] / cov[(j, j)]);
            AnovaRow::new(&model.terms[j].name(), ss, 1).tested(ms_resid, df_resid)
        })
        .collect();
    let model_row = AnovaRow::new("Model", ss_model, df_model).tested(ms_resid, df_resid);
    let residual = AnovaRow::new("Residual", ss_resid, df_resid);
    let total = AnovaRow::new("Cor Total", ss_total, n - 1);
    let (lack_of_fit, pure_error) =
        lack_of_fit_rows(&design.runs, response, ss_resid, df_resid, floor);

    let r_squared = (ss_total > 0.0).then(|| 1.0 - ss_resid / ss_total);
    let adj_r_squared = (ss_total > 0.0 && df_resid > 0 && n > 1)
        .then(|| 1.0 - (ss_resid / df_resid as f64) / (ss_total / (n - 1) as f64));
    // A leverage of 1 means the run determines its own prediction: no leave-one-out value.
    let press = leverages.iter().all(|&h| h < 1.0 - 1e-10).then(|| {
        resid
            .iter()
            .zip(&leverages)
            .map(|(e, h)| (e / (1.0 - h)).powi(2))
            .sum::<f64>()
    });
    let pred_r_squared = press
        .filter(|_| ss_total > 0.0)
        .map(|pr| 1.0 - pr / ss_total);
    let adeq_precision = ms_resid.and_then(|ms| {
        let spread = fitted.max() - fitted.min();
        stat_ratio(spread, (p as f64 * ms / n as f64).sqrt())
    });
    let studentized_residuals = resid
        .iter()
        .zip(&leverages)
        .map(|(e, h)| {
            sigma.and_then(|s| {
                stat_ratio(e.abs(), s * (1.0 - h).max(0.0).sqrt()).map(|v| v * e.signum())
            })
        })
        .collect();

    let stats = FitStats {
        n_runs: n,
        n_terms: p,
        std_dev: sigma,
        mean,
        cv_percent: sigma.and_then(|s| (mean != 0.0).then(|| 100.0 * s / mean.abs())),
        r_squared,
        adj_r_squared,
        pred_r_squared,
        press,
        adeq_precision,
    };
    let surface = ResponseSurface::new(
        design.factors.clone(),
        model.clone(),
        beta.iter().copied().collect(),
    )?;
    Ok(Fit {
        surface,
        coefficients,
        anova: Anova {
            model: model_row,
            terms,
            residual,
            lack_of_fit,
            pure_error,
            total,
        },
        stats,
        response: response.to_vec(),
        fitted: fitted.iter().copied().collect(),
        residuals: resid.iter().copied().collect(),
        leverages,
        studentized_residuals,
        cov_unscaled: (0..p)
            .map(|i| cov.row(i).iter().copied().collect())
            .collect(),
        df_resid,
    })
}

/// Pure error from groups of replicated runs and lack of fit = residual − pure error.
fn lack_of_fit_rows(
    runs: &[Vec<f64>],
    y: &[f64],
    ss_resid: f64,
    df_resid: usize,
    floor: f64,
) -> (Option<AnovaRow>, Option<AnovaRow>) {
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let same = |g: &Vec<usize>| {
            runs[g[0]]
                .iter()
                .zip(run)
                .all(|(a, b)| (a - b).abs() <= REPLICATE_TOL)
        };
        match groups.iter_mut().find(|g| same(g)) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    let mut ss_pe = 0.0;
    let mut df_pe = 0;
    for g in groups.iter().filter(|g| g.len() > 1) {
        let m = g.iter().map(|&i| y[i]).sum::<f64>() / g.len() as f64;
        ss_pe += g.iter().map(|&i| (y[i] - m).powi(2)).sum::<f64>();
        df_pe += g.len() - 1;
    }
    if df_pe == 0 {
        return (None, None);
    }
    if ss_pe <= floor {
        ss_pe = 0.0;
    }
    // Pure error cannot exceed the residual except by rounding.
    let df_lof = df_resid.saturating_sub(df_pe);
    let pe = AnovaRow::new("Pure Error", ss_pe, df_pe);
    let lof = (df_lof > 0).then(|| {
        let ss_lof = (ss_resid - ss_pe).max(0.0);
        let ss_lof = if ss_lof <= floor { 0.0 } else { ss_lof };
        AnovaRow::new("Lack of Fit", ss_lof, df_lof).tested(pe.mean_sq, df_pe)
    });
    (lof, Some(pe))
}

impl Fit {
    /// Prediction at a natural-unit point.
    pub fn predict(&self, natural: &[f64]) -> Result<f64> {
        self.surface.predict(natural)
    }

    /// Prediction at a coded point.
    pub fn predict_coded(&self, coded: &[f64]) -> Result<f64> {
        self.surface.predict_coded(coded)
    }

    /// Standard error of the mean prediction at a coded point, σ√(f'(X'X)⁻¹f).
    pub fn prediction_std_error_coded(&self, coded: &[f64]) -> Result<Option<f64>> {
        let f = self.surface.model.row(coded)?;
        let p = f.len();
        let cov = DMatrix::from_fn(p, p, |i, j| self.cov_unscaled[i][j]);
        let v = (f.transpose() * cov * &f)[(0, 0)];
        Ok(self.stats.std_dev.map(|s| s * v.max(0.0).sqrt()))
    }

    /// Two-sided confidence intervals (level e.g. 0.95) of the coded coefficients.
    pub fn confidence_intervals(&self, level: f64) -> Result<Vec<(f64, f64)>> {
        if !(level > 0.0 && level < 1.0) {
            return Err(RsmError::InvalidArgument(format!(
                "confidence level {level} must lie strictly between 0 and 1"
            )));
        }
        if self.df_resid == 0 {
            return Err(RsmError::InvalidArgument(
                "no residual degrees of freedom: the model is saturated".into(),
            ));
        }
        let t = StudentsT::new(0.0, 1.0, self.df_resid as f64)
            .map_err(|e| RsmError::InvalidArgument(e.to_string()))?
            .inverse_cdf(0.5 + level / 2.0);
        Ok(self
            .coefficients
            .iter()
            .map(|c| {
                let half = t * c.std_error.unwrap_or(0.0);
                (c.estimate - half, c.estimate + half)
            })
            .collect())
    }

    /// Natural-unit equation of the fit.
    pub fn natural_coefficients(&self) -> Vec<NaturalCoefficient> {
        self.surface.natural_coefficients()
    }
}

// ---------------------------------------------------------------------------------------------
// Fit summary (model selection)
// ---------------------------------------------------------------------------------------------

/// One model of a [`FitSummary`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitSummaryRow {
    /// Model order.
    pub order: ModelOrder,
    /// Number of terms, intercept included.
    pub n_terms: usize,
    /// True when the design cannot estimate the model (rank deficient or too few runs).
    pub aliased: bool,
    /// Sequential SS of the added terms, e.g. "Quadratic vs 2FI", F against this model's
    /// residual.
    pub sequential: Option<AnovaRow>,
    /// Lack-of-fit test of this model (when replicates exist).
    pub lack_of_fit: Option<AnovaRow>,
    /// Summary statistics (`None` when aliased).
    pub stats: Option<FitStats>,
}

/// Design-Expert-style "fit summary": Linear, 2FI, Quadratic, Cubic compared by sequential F
/// tests, lack of fit and R² statistics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    /// One row per model order that adds terms (2FI is skipped for one factor).
    pub rows: Vec<FitSummaryRow>,
    /// Highest-order model that is not aliased and whose added terms are significant at
    /// `alpha`; `Mean` when none is.
    pub suggested: ModelOrder,
    /// Significance level used for the suggestion.
    pub alpha: f64,
}

/// Fits the standard model orders and suggests one (see [`FitSummary::suggested`]).
pub fn fit_summary(design: &Design, response: &[f64], alpha: f64) -> Result<FitSummary> {
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(RsmError::InvalidArgument(format!(
            "significance level {alpha} must lie strictly between 0 and 1"
        )));
    }
    validate_factors(&design.factors)?;
    let n = design.n_runs();
    if response.len() != n {
        return Err(RsmError::DimensionMismatch {
            what: "responses (one per run)".into(),
            expected: n,
            got: response.len(),
        });
    }
    check_finite("response", response.iter().copied())?;
    let k = design.n_factors();
    let mean = response.iter().sum::<f64>() / n.max(1) as f64;
    let mut prev_name = "Mean";
    let mut prev_ss_resid = response.iter().map(|v| (v - mean).powi(2)).sum::<f64>();
    let mut prev_terms = 1;
    let mut prev_aliased = false;
    let mut rows = Vec::new();
    let mut suggested = ModelOrder::Mean;
    for order in [
        ModelOrder::Linear,
        ModelOrder::TwoFactorInteraction,
        ModelOrder::Quadratic,
        ModelOrder::Cubic,
    ] {
        let model = Model::of_order(k, order)?;
        if model.n_terms() == prev_terms {
            continue; // 2FI of one factor is the linear model again
        }
        let aliased_row = FitSummaryRow {
            order,
            n_terms: model.n_terms(),
            aliased: true,
            sequential: None,
            lack_of_fit: None,
            stats: None,
        };
        if prev_aliased {
            // Terms only get added, so every model above an aliased one is aliased too.
            rows.push(aliased_row);
            continue;
        }
        match fit(design, &model, response) {
            Ok(f) => {
                let df_add = model.n_terms() - prev_terms;
                let ss_add = (prev_ss_resid - f.anova.residual.sum_sq).max(0.0);
                let seq = AnovaRow::new(
                    &format!("{} vs {}", order.name(), prev_name),
                    ss_add,
                    df_add,
                )
                .tested(f.anova.residual.mean_sq, f.df_resid);
                if seq.p_value.is_some_and(|pv| pv < alpha) {
                    suggested = order;
                }
                prev_ss_resid = f.anova.residual.sum_sq;
                rows.push(FitSummaryRow {
                    order,
                    n_terms: model.n_terms(),
                    aliased: false,
                    sequential: Some(seq),
                    lack_of_fit: f.anova.lack_of_fit.clone(),
                    stats: Some(f.stats),
                });
            }
            Err(RsmError::TooFewRuns { .. }) | Err(RsmError::RankDeficient { .. }) => {
                prev_aliased = true;
                rows.push(aliased_row);
            }
            Err(e) => return Err(e),
        }
        prev_name = order.name();
        prev_terms = model.n_terms();
    }
    Ok(FitSummary {
        rows,
        suggested,
        alpha,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn factors(k: usize) -> Vec<Factor> {
        (0..k)
            .map(|i| Factor::new(format!("f{i}"), 10.0 * i as f64, 10.0 * i as f64 + 4.0).unwrap())
            .collect()
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    /// Standard normal deviates by Box–Muller from the seeded stream.
    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = rng.random::<f64>().max(1e-300);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    #[test]
    fn factor_coding_round_trips() {
        let f = Factor::new("speed", 0.5, 1.5).unwrap();
        assert_eq!(f.to_coded(0.5), -1.0);
        assert_eq!(f.to_coded(1.5), 1.0);
        assert_eq!(f.to_natural(0.0), 1.0);
        assert!(close(f.to_natural(f.to_coded(0.73)), 0.73, 1e-15));
        assert!(matches!(
            Factor::new("x", 1.0, 1.0),
            Err(RsmError::BadFactor { .. })
        ));
        assert!(matches!(
            Factor::new("x", f64::NAN, 1.0),
            Err(RsmError::BadFactor { .. })
        ));
    }

    #[test]
    fn letters_skip_i() {
        let l: Vec<String> = (0..10).map(factor_letter).collect();
        assert_eq!(l, ["A", "B", "C", "D", "E", "F", "G", "H", "J", "K"]);
        assert_eq!(factor_letter(25), "x26");
    }

    #[test]
    fn model_terms_are_named_and_ordered() {
        let m = Model::quadratic(3).unwrap();
        assert_eq!(
            m.term_names(),
            [
                "Intercept",
                "A",
                "B",
                "C",
                "AB",
                "AC",
                "BC",
                "A^2",
                "B^2",
                "C^2"
            ]
        );
        assert_eq!(Model::linear(4).unwrap().n_terms(), 5);
        assert_eq!(Model::two_fi(4).unwrap().n_terms(), 11);
        assert_eq!(Model::quadratic(4).unwrap().n_terms(), 15);
        // Cubic in k factors has C(k+3, 3) terms.
        assert_eq!(Model::of_order(3, ModelOrder::Cubic).unwrap().n_terms(), 20);
        let names: Vec<String> = ["speed", "depth"].iter().map(|s| s.to_string()).collect();
        let t = Term::parse("AB", 2).unwrap();
        assert_eq!(t.label(&names), "speed*depth");
        assert_eq!(Term::parse("B^2", 2).unwrap().label(&names), "depth^2");
        assert_eq!(Term::parse("A^2B", 2).unwrap().powers, vec![2, 1]);
        for t in Model::of_order(4, ModelOrder::Cubic).unwrap().terms() {
            assert_eq!(&Term::parse(&t.name(), 4).unwrap(), t, "{}", t.name());
        }
        assert!(Term::parse("C", 2).is_err());
        assert!(Term::parse("I", 9).is_err());
        assert!(Term::parse("A^", 2).is_err());
        assert!(Term::parse("", 2).is_err());
    }

    #[test]
    fn model_matrix_rows_evaluate_terms() {
        let m = Model::quadratic(2).unwrap();
        let row = m.row(&[2.0, -3.0]).unwrap();
        assert_eq!(row.as_slice(), &[1.0, 2.0, -3.0, -6.0, 4.0, 9.0]);
        let x = m.matrix(&[vec![1.0, 1.0], vec![0.0, 0.5]]).unwrap();
        assert_eq!(x.shape(), (2, 6));
        assert_eq!(x[(1, 5)], 0.25);
        assert!(matches!(
            m.row(&[1.0]),
            Err(RsmError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            m.row(&[1.0, f64::NAN]),
            Err(RsmError::NonFinite { .. })
        ));
    }

    #[test]
    fn reduced_and_custom_models() {
        let m = Model::quadratic(2).unwrap().without(&["AB"]).unwrap();
        assert_eq!(m.term_names(), ["Intercept", "A", "B", "A^2", "B^2"]);
        assert!(m.without(&["AB"]).is_err());
        assert!(m.without(&["Intercept"]).is_err());
        let c = Model::from_names(3, &["A", "C", "AC"]).unwrap();
        assert_eq!(c.term_names(), ["Intercept", "A", "C", "AC"]);
        assert!(Model::from_names(2, &["A", "A"]).is_err());
        assert!(matches!(Model::linear(0), Err(RsmError::NoFactors)));
    }

    #[test]
    fn full_factorial_is_standard_order_and_orthogonal() {
        let d = Design::full_factorial(factors(3)).unwrap();
        assert_eq!(d.n_runs(), 8);
        assert_eq!(d.runs()[1], vec![1.0, -1.0, -1.0]);
        assert_eq!(d.runs()[2], vec![-1.0, 1.0, -1.0]);
        let x = d.model_matrix(&Model::two_fi(3).unwrap()).unwrap();
        let xtx = x.transpose() * &x;
        assert_eq!(xtx, DMatrix::identity(7, 7) * 8.0);
        assert_eq!(d.natural_runs()[0], vec![0.0, 10.0, 20.0]);
    }

    #[test]
    fn face_centred_ccd_has_expected_runs() {
        let d = Design::face_centred_ccd(factors(3), 6).unwrap();
        assert_eq!(d.n_runs(), 8 + 6 + 6);
        assert!(d
            .runs()
            .iter()
            .flatten()
            .all(|v| [-1.0, 0.0, 1.0].contains(v)));
        let centres = d
            .runs()
            .iter()
            .filter(|r| r.iter().all(|v| *v == 0.0))
            .count();
        assert_eq!(centres, 6);
        assert!(fit(&d, &Model::quadratic(3).unwrap(), &[1.0; 20]).is_ok());
        let r = Design::central_composite(factors(2), 2f64.sqrt(), 5).unwrap();
        assert_eq!(r.runs()[5], vec![2f64.sqrt(), 0.0]);
        assert!(Design::central_composite(factors(2), 0.0, 1).is_err());
        assert!(Design::face_centred_ccd(factors(1), 1).is_err());
    }

    #[test]
    fn box_behnken_counts_and_balance() {
        for k in 3..=7 {
            let c = 3;
            let d = Design::box_behnken(factors(k), c).unwrap();
            assert_eq!(d.n_runs(), 2 * k * (k - 1) + c, "k = {k}");
            for j in 0..k {
                let col: Vec<f64> = d.runs().iter().map(|r| r[j]).collect();
                let plus = col.iter().filter(|v| **v == 1.0).count();
                let minus = col.iter().filter(|v| **v == -1.0).count();
                assert_eq!(plus, 2 * (k - 1));
                assert_eq!(minus, plus);
                assert_eq!(col.iter().sum::<f64>(), 0.0);
            }
            for r in &d.runs()[..d.n_runs() - c] {
                assert_eq!(r.iter().filter(|v| **v != 0.0).count(), 2);
            }
            // The full quadratic is estimable with centre points.
            let x = d.model_matrix(&Model::quadratic(k).unwrap()).unwrap();
            assert!(aliased_columns(&x).is_empty(), "k = {k}");
        }
        assert_eq!(Design::box_behnken(factors(3), 0).unwrap().n_runs(), 12);
        assert_eq!(Design::box_behnken(factors(4), 0).unwrap().n_runs(), 24);
        assert!(matches!(
            Design::box_behnken(factors(2), 1),
            Err(RsmError::UnsupportedFactorCount { k: 2, .. })
        ));
        assert!(Design::box_behnken(factors(8), 1).is_err());
    }

    #[test]
    fn box_behnken_without_centre_points_cannot_fit_a_quadratic() {
        // Every non-centre BBD run has exactly two factors at ±1, so A²+B²+C² = 2 on every
        // run: the pure quadratics are aliased with the intercept.
        let d = Design::box_behnken(factors(3), 0).unwrap();
        let err = fit(&d, &Model::quadratic(3).unwrap(), &[0.0; 12]).unwrap_err();
        match err {
            RsmError::RankDeficient {
                rank,
                terms,
                aliased,
            } => {
                assert_eq!((rank, terms), (9, 10));
                assert_eq!(aliased, vec!["C^2".to_string()]);
            }
            e => panic!("unexpected {e}"),
        }
        assert!(err_message_is_clear(&fit(
            &d,
            &Model::quadratic(3).unwrap(),
            &[0.0; 12]
        )));
    }

    fn err_message_is_clear<T>(r: &Result<T>) -> bool {
        match r {
            Err(e) => e.to_string().contains("aliased") && e.to_string().contains("C^2"),
            Ok(_) => false,
        }
    }

    fn random_subset(rng: &mut ChaCha8Rng, n_cand: usize, n: usize) -> Vec<usize> {
        let mut all: Vec<usize> = (0..n_cand).collect();
        for i in 0..n {
            let j = rng.random_range(i..n_cand);
            all.swap(i, j);
        }
        all.truncate(n);
        all
    }

    #[test]
    fn d_optimal_beats_random_subsets_of_the_grid() {
        let model = Model::quadratic(2).unwrap();
        let grid = candidate_points(2, &Candidates::Grid3).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in 6..=9 {
            let opt = Design::optimal(factors(2), &model, n, &OptimalOptions::default()).unwrap();
            assert_eq!(opt.design.n_runs(), n);
            let ld = opt.design.log_det_information(&model).unwrap();
            assert!(close(ld, opt.log_det, 1e-12));
            let mut best_random = f64::NEG_INFINITY;
            for _ in 0..300 {
                let idx = random_subset(&mut rng, grid.len(), n);
                let runs = idx.iter().map(|&i| grid[i].clone()).collect();
                let d = Design::new(factors(2), runs).unwrap();
                best_random = best_random.max(d.log_det_information(&model).unwrap());
            }
            assert!(ld >= best_random - 1e-9, "n = {n}: {ld} < {best_random}");
        }
    }

    #[test]
    fn optimal_design_is_deterministic_per_seed() {
        let model = Model::quadratic(3).unwrap();
        let opts = OptimalOptions {
            seed: 42,
            ..OptimalOptions::default()
        };
        let a = Design::optimal(factors(3), &model, 14, &opts).unwrap();
        let b = Design::optimal(factors(3), &model, 14, &opts).unwrap();
        assert_eq!(a, b);
        // No single exchange improves the result: it is a Fedorov fixed point.
        let grid = candidate_points(3, &Candidates::Grid3).unwrap();
        for slot in 0..a.design.n_runs() {
            for c in &grid {
                let mut runs = a.design.runs().to_vec();
                runs[slot] = c.clone();
                let d = Design::new(factors(3), runs).unwrap();
                assert!(d.log_det_information(&model).unwrap() <= a.log_det + 1e-9);
            }
        }
    }

    #[test]
    fn i_optimal_has_lower_average_variance_than_random_and_d_optimal() {
        let model = Model::quadratic(2).unwrap();
        let i_opts = OptimalOptions {
            criterion: Criterion::I,
            ..OptimalOptions::default()
        };
        let grid = candidate_points(2, &Candidates::Grid3).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in [7, 10, 12] {
            let i_opt = Design::optimal(factors(2), &model, n, &i_opts).unwrap();
            let d_opt = Design::optimal(factors(2), &model, n, &OptimalOptions::default()).unwrap();
            let apv = i_opt
                .design
                .average_prediction_variance(&model, &Candidates::Grid3)
                .unwrap();
            assert!(close(apv, i_opt.average_prediction_variance, 1e-10));
            assert!(apv <= d_opt.average_prediction_variance + 1e-12, "n = {n}");
            for _ in 0..200 {
                let runs = (0..n)
                    .map(|_| grid[rng.random_range(0..9)].clone())
                    .collect();
                let d = Design::new(factors(2), runs).unwrap();
                let r = d
                    .average_prediction_variance(&model, &Candidates::Grid3)
                    .unwrap();
                assert!(apv <= r + 1e-12);
            }
        }
    }

    #[test]
    fn cube_moment_matrix_matches_numerical_average() {
        // Independent check of the I-criterion region: midpoint rule on a fine grid.
        let model = Model::quadratic(2).unwrap();
        let d = Design::face_centred_ccd(factors(2), 2).unwrap();
        let x = d.model_matrix(&model).unwrap();
        let minv = (x.transpose() * &x).try_inverse().unwrap();
        let m = 200;
        let mut acc = 0.0;
        for i in 0..m {
            for j in 0..m {
                let a = -1.0 + (2.0 * i as f64 + 1.0) / m as f64;
                let b = -1.0 + (2.0 * j as f64 + 1.0) / m as f64;
                let f = model.row(&[a, b]).unwrap();
                acc += (f.transpose() * &minv * &f)[(0, 0)];
            }
        }
        let numeric = acc / (m * m) as f64;
        let exact = d
            .average_prediction_variance(&model, &Candidates::Grid3)
            .unwrap();
        assert!(close(exact, numeric, 1e-4), "{exact} vs {numeric}");
    }

    #[test]
    fn optimal_design_errors() {
        let model = Model::quadratic(2).unwrap();
        assert!(matches!(
            Design::optimal(factors(2), &model, 5, &OptimalOptions::default()),
            Err(RsmError::TooFewRuns {
                runs: 5,
                terms: 6,
                ..
            })
        ));
        // Two-level candidates cannot estimate pure quadratics.
        let opts = OptimalOptions {
            candidates: Candidates::Points(factorial_points(2)),
            ..OptimalOptions::default()
        };
        match Design::optimal(factors(2), &model, 8, &opts) {
            Err(RsmError::RankDeficient { aliased, .. }) => {
                assert_eq!(aliased, vec!["A^2".to_string(), "B^2".to_string()]);
            }
            other => panic!("unexpected {other:?}"),
        }
        let bad = OptimalOptions {
            candidates: Candidates::Points(vec![vec![0.0, f64::NAN]]),
            ..OptimalOptions::default()
        };
        assert!(matches!(
            Design::optimal(factors(2), &model, 8, &bad),
            Err(RsmError::NonFinite { .. })
        ));
        assert!(Design::optimal(
            factors(2),
            &Model::quadratic(3).unwrap(),
            12,
            &OptimalOptions::default()
        )
        .is_err());
    }

    #[test]
    fn optimal_design_from_a_given_candidate_list() {
        // A constrained region: the corner (+1, +1) is cut off.
        let pts: Vec<Vec<f64>> = candidate_points(2, &Candidates::Grid3)
            .unwrap()
            .into_iter()
            .filter(|p| p[0] + p[1] < 1.5)
            .chain([vec![1.0, 0.5], vec![0.5, 1.0]])
            .collect();
        let opts = OptimalOptions {
            candidates: Candidates::Points(pts.clone()),
            ..OptimalOptions::default()
        };
        let model = Model::quadratic(2).unwrap();
        let d = Design::optimal(factors(2), &model, 8, &opts).unwrap();
        assert!(d.design.runs().iter().all(|r| pts.contains(r)));
        assert!(d.log_det.is_finite());
    }

    /// A known quadratic in coded units: 30 + 2A − 1.5B + 0.5C + 0.8AB − 0.3AC + 0.2BC
    /// − 1.2A² + 0.7B² − 0.4C².
    const TRUE_Q3: [f64; 10] = [30.0, 2.0, -1.5, 0.5, 0.8, -0.3, 0.2, -1.2, 0.7, -0.4];

    fn truth(model: &Model, beta: &[f64], x: &[f64]) -> f64 {
        model
            .row(x)
            .unwrap()
            .iter()
            .zip(beta)
            .map(|(f, b)| f * b)
            .sum()
    }

    #[test]
    fn noise_free_quadratic_is_recovered_exactly() {
        let model = Model::quadratic(3).unwrap();
        for d in [
            Design::box_behnken(factors(3), 3).unwrap(),
            Design::face_centred_ccd(factors(3), 2).unwrap(),
        ] {
            let y: Vec<f64> = d
                .runs()
                .iter()
                .map(|r| truth(&model, &TRUE_Q3, r))
                .collect();
            let f = fit(&d, &model, &y).unwrap();
            for (c, b) in f.coefficients.iter().zip(TRUE_Q3) {
                assert!(
                    (c.estimate - b).abs() < 1e-10,
                    "{} {} {}",
                    c.name,
                    c.estimate,
                    b
                );
            }
            assert!((f.stats.r_squared.unwrap() - 1.0).abs() < 1e-12);
            assert!(f.residuals.iter().all(|e| e.abs() < 1e-10));
            // Natural-unit equation predicts the same as the coded one.
            let nat = f.natural_coefficients();
            assert_eq!(nat.len(), 10);
            for p in [[1.0, 11.0, 21.0], [3.9, 10.2, 23.7], [2.0, 12.0, 22.0]] {
                let by_nat: f64 = nat.iter().map(|c| c.value * c.term.eval(&p)).sum();
                assert!(close(by_nat, f.predict(&p).unwrap(), 1e-10));
            }
        }
    }

    #[test]
    fn confidence_intervals_cover_the_truth_at_the_nominal_rate() {
        let model = Model::quadratic(3).unwrap();
        let d = Design::box_behnken(factors(3), 5).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut covered, mut total) = (0, 0);
        for _ in 0..300 {
            let y: Vec<f64> = d
                .runs()
                .iter()
                .map(|r| truth(&model, &TRUE_Q3, r) + 0.5 * normal(&mut rng))
                .collect();
            let f = fit(&d, &model, &y).unwrap();
            for ((lo, hi), b) in f.confidence_intervals(0.95).unwrap().iter().zip(TRUE_Q3) {
                covered += usize::from(*lo <= b && b <= *hi);
                total += 1;
            }
        }
        let rate = covered as f64 / total as f64;
        // 3000 intervals: the binomial standard deviation of the rate is 0.004.
        assert!((0.935..=0.965).contains(&rate), "coverage {rate}");
    }

    #[test]
    fn anova_sums_of_squares_add_up_and_partial_ss_match_refits() {
        let model = Model::quadratic(2).unwrap();
        // A deliberately non-orthogonal design so partial and sequential SS differ.
        let runs = vec![
            vec![-1.0, -1.0],
            vec![1.0, -1.0],
            vec![-1.0, 1.0],
            vec![0.6, 0.9],
            vec![0.0, 0.0],
            vec![0.0, 0.0],
            vec![-0.3, 0.4],
            vec![1.0, 0.0],
            vec![0.0, -1.0],
            vec![0.8, -0.2],
        ];
        let d = Design::new(factors(2), runs).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let y: Vec<f64> = d
            .runs()
            .iter()
            .map(|r| 5.0 + r[0] - 2.0 * r[1] * r[1] + 0.3 * normal(&mut rng))
            .collect();
        let f = fit(&d, &model, &y).unwrap();
        let a = &f.anova;
        assert!(close(
            a.model.sum_sq + a.residual.sum_sq,
            a.total.sum_sq,
            1e-12
        ));
        assert_eq!(a.model.df + a.residual.df, a.total.df);
        let pe = a.pure_error.as_ref().unwrap();
        let lof = a.lack_of_fit.as_ref().unwrap();
        assert!(close(pe.sum_sq + lof.sum_sq, a.residual.sum_sq, 1e-12));
        assert_eq!((pe.df, lof.df), (1, 3));
        // Pure error by hand: the two centre runs.
        assert!(close(pe.sum_sq, 0.5 * (y[4] - y[5]).powi(2), 1e-12));
        // Partial SS = residual SS of the model without that term minus the full residual SS.
        for (row, name) in a.terms.iter().zip(["A", "B", "AB", "A^2", "B^2"]) {
            let reduced = fit(&d, &model.without(&[name]).unwrap(), &y).unwrap();
            let expect = reduced.anova.residual.sum_sq - a.residual.sum_sq;
            assert!(
                close(row.sum_sq, expect, 1e-9),
                "{name}: {} vs {expect}",
                row.sum_sq
            );
            // For a 1-df term, F equals t².
            let c = f.coefficients.iter().find(|c| c.name == name).unwrap();
            assert!(close(
                row.f_value.unwrap(),
                c.t_value.unwrap().powi(2),
                1e-9
            ));
            assert!(close(row.p_value.unwrap(), c.p_value.unwrap(), 1e-9));
        }
        // Standard errors against an independent normal-equations inverse.
        let x = d.model_matrix(&model).unwrap();
        let inv = (x.transpose() * &x).try_inverse().unwrap();
        let ms = a.residual.mean_sq.unwrap();
        for (j, c) in f.coefficients.iter().enumerate() {
            assert!(close(c.std_error.unwrap(), (ms * inv[(j, j)]).sqrt(), 1e-9));
        }
    }

    #[test]
    fn predicted_r_squared_matches_hand_computed_press() {
        // y = 0, 1, 3 at x = −1, 0, 1 with a straight line. Leaving each point out:
        // through (0,1),(1,3) predicts −1 at x=−1 (error 1); through (−1,0),(1,3) predicts
        // 1.5 at 0 (error −0.5); through (−1,0),(0,1) predicts 2 at 1 (error 1).
        // PRESS = 2.25; SS_total = 42/9; predicted R² = 1 − 2.25·9/42.
        let d = Design::new(factors(1), vec![vec![-1.0], vec![0.0], vec![1.0]]).unwrap();
        let f = fit(&d, &Model::linear(1).unwrap(), &[0.0, 1.0, 3.0]).unwrap();
        assert!(close(f.stats.press.unwrap(), 2.25, 1e-12));
        assert!(close(
            f.stats.pred_r_squared.unwrap(),
            1.0 - 2.25 * 9.0 / 42.0,
            1e-12
        ));
        assert!(close(
            f.stats.r_squared.unwrap(),
            1.0 - (1.0 / 6.0) / (42.0 / 9.0),
            1e-12
        ));
    }

    #[test]
    fn press_matches_brute_force_leave_one_out() {
        let model = Model::quadratic(2).unwrap();
        let d = Design::face_centred_ccd(factors(2), 3).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let y: Vec<f64> = d
            .runs()
            .iter()
            .map(|r| r[0] - r[1] * r[1] + normal(&mut rng))
            .collect();
        let f = fit(&d, &model, &y).unwrap();
        let mut press = 0.0;
        for i in 0..d.n_runs() {
            let runs: Vec<Vec<f64>> = (0..d.n_runs())
                .filter(|&j| j != i)
                .map(|j| d.runs()[j].clone())
                .collect();
            let ys: Vec<f64> = (0..d.n_runs()).filter(|&j| j != i).map(|j| y[j]).collect();
            let g = fit(&Design::new(factors(2), runs).unwrap(), &model, &ys).unwrap();
            press += (y[i] - g.predict_coded(&d.runs()[i]).unwrap()).powi(2);
        }
        assert!(close(f.stats.press.unwrap(), press, 1e-9));
    }

    /// Montgomery, Design and Analysis of Experiments, Example 11.2: chemical-process yield
    /// on a rotatable CCD in time (80–90 min) and temperature (170–180 °F), Design-Expert
    /// ANOVA as printed in the book.
    fn montgomery_ccd() -> (Design, Vec<f64>) {
        let a = 2f64.sqrt();
        let runs = vec![
            vec![-1.0, -1.0],
            vec![-1.0, 1.0],
            vec![1.0, -1.0],
            vec![1.0, 1.0],
            vec![0.0, 0.0],
            vec![0.0, 0.0],
            vec![0.0, 0.0],
            vec![0.0, 0.0],
            vec![0.0, 0.0],
            vec![a, 0.0],
            vec![-a, 0.0],
            vec![0.0, a],
            vec![0.0, -a],
        ];
        let y = vec![
            76.5, 77.0, 78.0, 79.5, 79.9, 80.3, 80.0, 79.7, 79.8, 78.4, 75.6, 78.5, 77.0,
        ];
        let f = vec![
            Factor::new("time", 80.0, 90.0).unwrap(),
            Factor::new("temperature", 170.0, 180.0).unwrap(),
        ];
        (Design::new(f, runs).unwrap(), y)
    }

    #[test]
    fn reproduces_montgomery_example_11_2() {
        let (d, y) = montgomery_ccd();
        let f = fit(&d, &Model::quadratic(2).unwrap(), &y).unwrap();
        let est: Vec<f64> = f.coefficients.iter().map(|c| c.estimate).collect();
        // ŷ = 79.94 + 0.99 x1 + 0.52 x2 + 0.25 x1x2 − 1.38 x1² − 1.00 x2².
        for (e, b) in est.iter().zip([79.94, 0.99, 0.52, 0.25, -1.38, -1.00]) {
            assert!((e - b).abs() < 0.006, "{e} vs {b}");
        }
        let a = &f.anova;
        let r2 = |v: f64| (v * 100.0).round() / 100.0;
        assert_eq!(r2(a.model.sum_sq), 28.25);
        assert_eq!(a.model.df, 5);
        assert!((a.model.f_value.unwrap() - 79.85).abs() < 0.005);
        let ss: Vec<f64> = a.terms.iter().map(|t| r2(t.sum_sq)).collect();
        assert_eq!(ss, vec![7.92, 2.12, 0.25, 13.18, 6.97]);
        assert_eq!(r2(a.residual.sum_sq), 0.50);
        assert_eq!(a.residual.df, 7);
        let lof = a.lack_of_fit.as_ref().unwrap();
        assert_eq!((r2(lof.sum_sq), lof.df), (0.28, 3));
        assert!((lof.f_value.unwrap() - 1.78).abs() < 0.005);
        assert!((lof.p_value.unwrap() - 0.2897).abs() < 5e-5);
        let pe = a.pure_error.as_ref().unwrap();
        assert_eq!((r2(pe.sum_sq), pe.df), (0.21, 4));
        assert_eq!((r2(a.total.sum_sq), a.total.df), (28.74, 12));
        let s = &f.stats;
        assert!((s.r_squared.unwrap() - 0.9828).abs() < 5e-5);
        assert!((s.adj_r_squared.unwrap() - 0.9705).abs() < 5e-5);
        assert!((s.pred_r_squared.unwrap() - 0.9184).abs() < 5e-5);
        assert!((s.adeq_precision.unwrap() - 23.018).abs() < 5e-4);
        // Stationary point (the maximum): x1 = 0.389, x2 = 0.306, ŷ = 80.21, i.e. about
        // 86.9 min and 176.5 °F.
        let opt = f
            .surface
            .optimize(Goal::Maximize, &OptimizeOptions::default())
            .unwrap();
        assert!((opt.coded[0] - 0.389).abs() < 5e-4 && (opt.coded[1] - 0.306).abs() < 5e-4);
        assert!((opt.prediction - 80.21).abs() < 5e-3);
        assert!((opt.natural[0] - 86.95).abs() < 0.01 && (opt.natural[1] - 176.53).abs() < 0.01);
    }

    #[test]
    fn reproduces_montgomery_example_11_1_first_order_model() {
        // 2² factorial + 5 centre points; ŷ = 40.44 + 0.775 x1 + 0.325 x2, residual SS 0.1772
        // of which pure error 0.1720 (4 df), F of the model 47.8.
        let runs = vec![
            vec![-1.0, -1.0],
            vec![-1.0, 1.0],
            vec![1.0, -1.0],
            vec![1.0, 1.0],
        ];
        let d = Design::new(factors(2), runs).unwrap().with_centre_points(5);
        let y = [39.3, 40.0, 40.9, 41.5, 40.3, 40.5, 40.7, 40.2, 40.6];
        let f = fit(&d, &Model::linear(2).unwrap(), &y).unwrap();
        let e: Vec<f64> = f.coefficients.iter().map(|c| c.estimate).collect();
        assert!(close(e[0], 364.0 / 9.0, 1e-12));
        assert!(close(e[1], 0.775, 1e-12) && close(e[2], 0.325, 1e-12));
        assert!(close(f.anova.model.sum_sq, 2.825, 1e-12));
        assert!((f.anova.residual.sum_sq - 0.1772).abs() < 5e-5);
        assert!(close(
            f.anova.pure_error.as_ref().unwrap().sum_sq,
            0.172,
            1e-10
        ));
        assert!((f.anova.model.f_value.unwrap() - 47.8).abs() < 0.05);
        // Lack of fit = interaction (0.0025) + pure quadratic (0.0027), 2 df: not significant.
        let lof = f.anova.lack_of_fit.as_ref().unwrap();
        assert_eq!(lof.df, 2);
        assert!((lof.sum_sq - 0.0052).abs() < 5e-5);
        assert!(lof.p_value.unwrap() > 0.9);
    }

    #[test]
    fn lack_of_fit_flags_a_linear_model_of_a_curved_response() {
        let d = Design::face_centred_ccd(factors(2), 5).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let y: Vec<f64> = d
            .runs()
            .iter()
            .map(|r| {
                10.0 + r[0] + 0.5 * r[1] - 2.0 * r[0] * r[0] - 1.5 * r[1] * r[1]
                    + 0.1 * normal(&mut rng)
            })
            .collect();
        let lin = fit(&d, &Model::linear(2).unwrap(), &y).unwrap();
        let lof = lin.anova.lack_of_fit.as_ref().unwrap();
        assert!(lof.p_value.unwrap() < 1e-3, "{lof:?}");
        let quad = fit(&d, &Model::quadratic(2).unwrap(), &y).unwrap();
        assert!(quad.anova.lack_of_fit.as_ref().unwrap().p_value.unwrap() > 0.05);
        // Without replicates there is no pure error and so no test.
        let d1 = Design::face_centred_ccd(factors(2), 1).unwrap();
        let f1 = fit(&d1, &Model::linear(2).unwrap(), &y[..9]).unwrap();
        assert!(f1.anova.lack_of_fit.is_none() && f1.anova.pure_error.is_none());
    }

    #[test]
    fn fit_summary_suggests_the_right_order() {
        let (d, y) = montgomery_ccd();
        let s = fit_summary(&d, &y, 0.05).unwrap();
        assert_eq!(s.suggested, ModelOrder::Quadratic);
        let orders: Vec<ModelOrder> = s.rows.iter().map(|r| r.order).collect();
        assert_eq!(
            orders,
            [
                ModelOrder::Linear,
                ModelOrder::TwoFactorInteraction,
                ModelOrder::Quadratic,
                ModelOrder::Cubic
            ]
        );
        assert!(s.rows[3].aliased && !s.rows[2].aliased);
        let q = s.rows[2].sequential.as_ref().unwrap();
        assert_eq!(q.source, "Quadratic vs 2FI");
        assert_eq!(q.df, 2);
        // Sequential SS add up to the quadratic model's SS.
        let seq_sum: f64 = s.rows[..3]
            .iter()
            .map(|r| r.sequential.as_ref().unwrap().sum_sq)
            .sum();
        let full = fit(&d, &Model::quadratic(2).unwrap(), &y).unwrap();
        assert!(close(seq_sum, full.anova.model.sum_sq, 1e-10));

        // A planar response: Linear is suggested, 2FI and quadratic terms add nothing.
        let d2 = Design::face_centred_ccd(factors(3), 4).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let y2: Vec<f64> = d2
            .runs()
            .iter()
            .map(|r| 3.0 + 2.0 * r[0] - r[1] + 0.5 * r[2] + 0.2 * normal(&mut rng))
            .collect();
        let s2 = fit_summary(&d2, &y2, 0.05).unwrap();
        assert_eq!(s2.suggested, ModelOrder::Linear);
        assert!(fit_summary(&d2, &y2, 1.5).is_err());
    }

    #[test]
    fn optimisation_hits_a_target_nearest_the_centre() {
        // Known quadratic in three factors (e.g. angle of repose against friction
        // coefficients), target 29.85.
        let model = Model::quadratic(3).unwrap();
        let s = ResponseSurface::new(factors(3), model.clone(), TRUE_Q3.to_vec()).unwrap();
        let opt = s
            .optimize(Goal::Target(29.85), &OptimizeOptions::default())
            .unwrap();
        assert!((opt.prediction - 29.85).abs() < 1e-8, "{opt:?}");
        assert!(opt.coded.iter().all(|c| c.abs() <= 1.0));
        for (n, (c, f)) in opt.natural.iter().zip(opt.coded.iter().zip(s.factors())) {
            assert!(close(*n, f.to_natural(*c), 1e-14));
        }
        // Independent check of the tie-break: since ŷ(0) = 30 > 29.85, the point of the level
        // set nearest the centre is also the point of {ŷ ≤ 29.85} nearest the centre, which a
        // fine grid (spacing 0.01, so within 0.009) finds by brute force.
        let m = 200;
        let mut best = f64::INFINITY;
        for i in 0..=m {
            for j in 0..=m {
                for l in 0..=m {
                    let x = [i, j, l].map(|v| -1.0 + 2.0 * v as f64 / m as f64);
                    if s.eval(&x) <= 29.85 {
                        best = best.min(norm(&x));
                    }
                }
            }
        }
        let d = opt.distance_from_centre;
        assert!(d <= best + 1e-9 && d >= best - 0.009, "{d} vs {best}");
    }

    #[test]
    fn target_on_a_plane_lands_on_the_projection_of_the_centre() {
        let s = ResponseSurface::new(factors(2), Model::linear(2).unwrap(), vec![0.0, 1.0, 1.0])
            .unwrap();
        let opt = s
            .optimize(Goal::Target(0.5), &OptimizeOptions::default())
            .unwrap();
        assert!(
            (opt.coded[0] - 0.25).abs() < 1e-8 && (opt.coded[1] - 0.25).abs() < 1e-8,
            "{opt:?}"
        );
        // Unreachable target: the closest value, with the free factor at the centre.
        let s = ResponseSurface::new(factors(2), Model::linear(2).unwrap(), vec![0.0, 1.0, 0.0])
            .unwrap();
        let opt = s
            .optimize(Goal::Target(5.0), &OptimizeOptions::default())
            .unwrap();
        assert_eq!(opt.coded, vec![1.0, 0.0]);
        assert!(s
            .optimize(Goal::Target(f64::NAN), &OptimizeOptions::default())
            .is_err());
    }

    #[test]
    fn maximise_and_minimise() {
        let model = Model::quadratic(2).unwrap();
        // −(A − 0.3)² − (B + 0.2)² + 4 = 4 − 0.13 + 0.6A − 0.4B − A² − B².
        let s = ResponseSurface::new(
            factors(2),
            model.clone(),
            vec![3.87, 0.6, -0.4, 0.0, -1.0, -1.0],
        )
        .unwrap();
        let mx = s
            .optimize(Goal::Maximize, &OptimizeOptions::default())
            .unwrap();
        assert!((mx.coded[0] - 0.3).abs() < 1e-6 && (mx.coded[1] + 0.2).abs() < 1e-6);
        assert!((mx.prediction - 4.0).abs() < 1e-10);
        let mn = s
            .optimize(Goal::Minimize, &OptimizeOptions::default())
            .unwrap();
        assert_eq!(mn.coded, vec![-1.0, 1.0]);
        let plane =
            ResponseSurface::new(factors(2), Model::linear(2).unwrap(), vec![1.0, 1.0, 2.0])
                .unwrap();
        let mx = plane
            .optimize(Goal::Maximize, &OptimizeOptions::default())
            .unwrap();
        assert_eq!(mx.coded, vec![1.0, 1.0]);
        assert_eq!(mx.prediction, 4.0);
    }

    #[test]
    fn surface_grid_evaluates_the_model() {
        let model = Model::quadratic(3).unwrap();
        let s = ResponseSurface::new(factors(3), model, TRUE_Q3.to_vec()).unwrap();
        let g = s.surface_grid(0, 2, None, 5, 7).unwrap();
        assert_eq!(g.z.shape(), (5, 7));
        assert_eq!((g.x[0], g.x[4]), (0.0, 4.0));
        assert_eq!((g.y[0], g.y[6]), (20.0, 24.0));
        assert_eq!(g.held, vec![2.0, 12.0, 22.0]);
        // Corner (A = −1, C = +1) with B at its centre.
        assert!(close(
            g.z[(0, 6)],
            s.predict_coded(&[-1.0, 0.0, 1.0]).unwrap(),
            1e-14
        ));
        // Factor 1 along rows, factor 0 along columns, factor 2 held at its high level.
        let held = [0.0, 14.0, 24.0];
        let g = s.surface_grid(1, 0, Some(&held), 3, 3).unwrap();
        assert_eq!(g.x, vec![10.0, 12.0, 14.0]);
        assert!(close(
            g.z[(1, 2)],
            s.predict_coded(&[1.0, 0.0, 1.0]).unwrap(),
            1e-14
        ));
        assert!(s.surface_grid(0, 0, None, 5, 5).is_err());
        assert!(s.surface_grid(0, 3, None, 5, 5).is_err());
        assert!(s.surface_grid(0, 1, None, 1, 5).is_err());
        assert!(s.surface_grid(0, 1, Some(&[1.0]), 5, 5).is_err());
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let d = Design::face_centred_ccd(factors(2), 1).unwrap();
        let m = Model::quadratic(2).unwrap();
        let mut y = vec![1.0; 9];
        y[3] = f64::NAN;
        assert!(matches!(
            fit(&d, &m, &y),
            Err(RsmError::NonFinite { index: 3, .. })
        ));
        assert!(matches!(
            fit(&d, &m, &[1.0; 8]),
            Err(RsmError::DimensionMismatch { .. })
        ));
        let small = Design::full_factorial(factors(2)).unwrap();
        let e = fit(&small, &m, &[1.0; 4]).unwrap_err();
        assert!(matches!(
            e,
            RsmError::TooFewRuns {
                runs: 4,
                terms: 6,
                ..
            }
        ));
        assert!(e.to_string().contains("too few runs"));
        assert!(matches!(
            fit(&d, &Model::quadratic(3).unwrap(), &[1.0; 9]),
            Err(RsmError::DimensionMismatch { .. })
        ));
        assert!(Design::new(factors(2), vec![vec![0.0, f64::INFINITY]]).is_err());
        assert!(Design::new(factors(2), vec![vec![0.0]]).is_err());
        assert!(Design::new(vec![], vec![]).is_err());
        assert!(Design::from_natural(factors(2), vec![vec![0.0, 10.0, 3.0]]).is_err());
        assert!(ResponseSurface::new(factors(2), m.clone(), vec![0.0; 5]).is_err());
        // Constant response: R² undefined rather than NaN.
        let f = fit(&d, &m, &[2.0; 9]).unwrap();
        assert_eq!(f.stats.r_squared, None);
        assert_eq!(f.anova.model.f_value, None);
        let _ = f.confidence_intervals(0.95).unwrap();
        assert!(f.confidence_intervals(1.0).is_err());
    }

    #[test]
    fn saturated_fit_reports_undefined_statistics() {
        let d = Design::new(factors(1), vec![vec![-1.0], vec![0.0], vec![1.0]]).unwrap();
        let f = fit(&d, &Model::quadratic(1).unwrap(), &[1.0, 0.0, 3.0]).unwrap();
        assert_eq!(f.df_resid, 0);
        assert_eq!(f.stats.adj_r_squared, None);
        assert_eq!(f.stats.press, None);
        assert_eq!(f.coefficients[1].std_error, None);
        assert!(f.confidence_intervals(0.95).is_err());
        assert!(close(f.coefficients[2].estimate, 2.0, 1e-12));
    }

    #[test]
    fn prediction_standard_error_matches_leverage() {
        // At a design point, SE(ŷ) = σ√h_ii.
        let d = Design::face_centred_ccd(factors(2), 3).unwrap();
        let y: Vec<f64> = (0..d.n_runs()).map(|i| (i as f64 * 0.7).sin()).collect();
        let f = fit(&d, &Model::quadratic(2).unwrap(), &y).unwrap();
        for (r, h) in d.runs().iter().zip(&f.leverages) {
            let se = f.prediction_std_error_coded(r).unwrap().unwrap();
            assert!(close(se, f.stats.std_dev.unwrap() * h.sqrt(), 1e-10));
        }
        assert!(close(f.leverages.iter().sum::<f64>(), 6.0, 1e-10));
    }
}

//! Small numerics for the diagnosis: bounded weighted least squares for a few coefficients
//! (exact, by enumerating active bounds), a χ² quantile and a seeded random source, so the
//! module needs no extra crates.

/// Solution of a bounded weighted least-squares problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounded {
    /// Coefficients.
    pub theta: Vec<f64>,
    /// Weighted residual sum of squares (χ² when the weights are 1/σ²).
    pub chi2: f64,
    /// Which coefficients sit on a bound.
    pub at_bound: Vec<bool>,
}

/// Minimises Σ w_i (y_i − Σ_k X_ik θ_k)² subject to lo_k ≤ θ_k ≤ hi_k. `cols[k][i]` is X_ik.
/// Exact for the few coefficients used here: every pattern of free / lower / upper bound is
/// solved and the best feasible one kept (3^k solves, k ≤ 3 in practice).
pub fn bounded_lsq(cols: &[Vec<f64>], y: &[f64], w: &[f64], bounds: &[(f64, f64)]) -> Bounded {
    let k = cols.len();
    let n = y.len();
    let chi2_of = |th: &[f64]| -> f64 {
        (0..n)
            .map(|i| {
                let p: f64 = (0..k).map(|j| cols[j][i] * th[j]).sum();
                w[i] * (y[i] - p).powi(2)
            })
            .sum()
    };
    if k == 0 {
        return Bounded {
            theta: vec![],
            chi2: chi2_of(&[]),
            at_bound: vec![],
        };
    }
    let mut best: Option<Bounded> = None;
    let patterns = 3usize.pow(k as u32);
    for pat in 0..patterns {
        // state per coefficient: 0 free, 1 at lo, 2 at hi
        let mut st = vec![0u8; k];
        let mut p = pat;
        for s in st.iter_mut() {
            *s = (p % 3) as u8;
            p /= 3;
        }
        let mut th = vec![0.0; k];
        for j in 0..k {
            th[j] = match st[j] {
                1 => bounds[j].0,
                2 => bounds[j].1,
                _ => 0.0,
            };
        }
        let free: Vec<usize> = (0..k).filter(|&j| st[j] == 0).collect();
        if !free.is_empty() {
            // Residual after the fixed coefficients, then normal equations of the free ones.
            let r: Vec<f64> = (0..n)
                .map(|i| {
                    y[i] - (0..k)
                        .filter(|j| st[*j] != 0)
                        .map(|j| cols[j][i] * th[j])
                        .sum::<f64>()
                })
                .collect();
            let m = free.len();
            let mut a = nalgebra::DMatrix::<f64>::zeros(m, m);
            let mut b = nalgebra::DVector::<f64>::zeros(m);
            for (p, &jp) in free.iter().enumerate() {
                for i in 0..n {
                    b[p] += w[i] * cols[jp][i] * r[i];
                }
                for (q, &jq) in free.iter().enumerate() {
                    for i in 0..n {
                        a[(p, q)] += w[i] * cols[jp][i] * cols[jq][i];
                    }
                }
            }
            // A column that is zero on this design (e.g. a lag on steady means) stays at 0.
            let Some(sol) = a
                .clone()
                .lu()
                .solve(&b)
                .filter(|s| s.iter().all(|x| x.is_finite()))
            else {
                continue;
            };
            let mut ok = true;
            for (p, &j) in free.iter().enumerate() {
                if sol[p] < bounds[j].0 - 1e-12 || sol[p] > bounds[j].1 + 1e-12 {
                    ok = false;
                }
                th[j] = sol[p];
            }
            if !ok {
                continue;
            }
        }
        let c = chi2_of(&th);
        if best.as_ref().is_none_or(|b| c < b.chi2 - 1e-12) {
            best = Some(Bounded {
                theta: th,
                chi2: c,
                at_bound: st.iter().map(|s| *s != 0).collect(),
            });
        }
    }
    best.unwrap_or(Bounded {
        theta: vec![0.0; k],
        chi2: chi2_of(&vec![0.0; k]),
        at_bound: vec![false; k],
    })
}

/// Upper quantile of χ² with `df` degrees of freedom (Wilson–Hilferty; within ~1 % for
/// df ≥ 3, enough for a decision threshold).
pub fn chi2_quantile(df: f64, p: f64) -> f64 {
    if df <= 0.0 {
        return 0.0;
    }
    let z = normal_quantile(p);
    let a = 2.0 / (9.0 * df);
    df * (1.0 - a + z * a.sqrt()).powi(3).max(0.0)
}

/// Standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9).
#[allow(clippy::excessive_precision)] // Acklam's published coefficients, kept verbatim.
pub fn normal_quantile(p: f64) -> f64 {
    let p = p.clamp(1e-12, 1.0 - 1e-12);
    let a = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    let b = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    let c = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    let d = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let pl = 0.02425;
    if p < pl {
        let q = (-2.0 * p.ln()).sqrt();
        (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    } else if p <= 1.0 - pl {
        let q = p - 0.5;
        let r = q * q;
        (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// ln erfc(x) for x ≥ 0 (Numerical Recipes' Chebyshev fit, fractional error < 1.2e-7,
/// evaluated in logs so that far tails do not underflow).
fn ln_erfc_pos(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.5 * x);
    let p = -1.26551223
        + t * (1.00002368
            + t * (0.37409196
                + t * (0.09678418
                    + t * (-0.18628806
                        + t * (0.27886807
                            + t * (-1.13520398
                                + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))));
    t.ln() - x * x + p
}

/// ln Q(x), Q the standard normal upper tail, for x ≥ 0.
fn ln_upper_tail(x: f64) -> f64 {
    ln_erfc_pos(x / std::f64::consts::SQRT_2) - std::f64::consts::LN_2
}

/// ln(Φ(b) − Φ(a)) for a < b, accurate in both tails.
pub fn ln_normal_mass(a: f64, b: f64) -> f64 {
    if b <= a {
        return f64::NEG_INFINITY;
    }
    if a >= 0.0 {
        // Q(a) − Q(b)
        let (qa, qb) = (ln_upper_tail(a), ln_upper_tail(b.min(1e6)));
        qa + (-(qb - qa).exp()).ln_1p()
    } else if b <= 0.0 {
        ln_normal_mass(-b, -a)
    } else {
        let (qa, qb) = (ln_upper_tail(-a).exp(), ln_upper_tail(b).exp());
        (1.0 - qa - qb).max(f64::MIN_POSITIVE).ln()
    }
}

/// Log marginal likelihood of y = X θ + ε, ε ~ N(0, I) (already whitened), with θ uniform
/// on the box `bounds` (the priors): ln ∫ exp(−χ²(θ)/2) dθ / vol, without the constant
/// −n/2 ln 2π common to every model. Exact for one coefficient (Gaussian mass in the
/// interval); for two, exact in the second and a fine trapezoid over the first. The Occam
/// factor of the prior range is what a BIC penalty only approximates.
pub fn log_evidence(cols: &[Vec<f64>], y: &[f64], bounds: &[(f64, f64)]) -> f64 {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, z)| x * z).sum::<f64>();
    let yy = dot(y, y);
    let ln_sqrt_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
    // ∫_lo^hi exp(−(h θ² − 2 g θ)/2) dθ in logs, h > 0.
    let ln_int_1d = |h: f64, g: f64, lo: f64, hi: f64| -> f64 {
        let m = g / h;
        let s = 1.0 / h.sqrt();
        0.5 * g * g / h + s.ln() + ln_sqrt_2pi + ln_normal_mass((lo - m) / s, (hi - m) / s)
    };
    match cols.len() {
        0 => -0.5 * yy,
        1 => {
            let (lo, hi) = bounds[0];
            let h = dot(&cols[0], &cols[0]);
            if h <= 1e-300 {
                return -0.5 * yy;
            }
            let g = dot(&cols[0], y);
            -0.5 * yy + ln_int_1d(h, g, lo, hi) - (hi - lo).ln()
        }
        2 => {
            let (h11, h12, h22) = (
                dot(&cols[0], &cols[0]),
                dot(&cols[0], &cols[1]),
                dot(&cols[1], &cols[1]),
            );
            let (g1, g2) = (dot(&cols[0], y), dot(&cols[1], y));
            let ((lo1, hi1), (lo2, hi2)) = (bounds[0], bounds[1]);
            if h11 <= 1e-300 || h22 <= 1e-300 {
                // A zero column leaves its prior untouched: the other one's evidence.
                let c = usize::from(h11 <= h22);
                return log_evidence(&cols[c..=c], y, &bounds[c..=c]);
            }
            const N: usize = 4000;
            let d = (hi1 - lo1) / N as f64;
            let vals: Vec<f64> = (0..=N)
                .map(|k| {
                    let t = lo1 + d * k as f64;
                    // exponent −(h11 t² − 2 g1 t)/2 plus the θ2 integral with g2 − h12 t.
                    -0.5 * (h11 * t * t - 2.0 * g1 * t) + ln_int_1d(h22, g2 - h12 * t, lo2, hi2)
                })
                .collect();
            let mx = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let sum: f64 = vals
                .iter()
                .enumerate()
                .map(|(k, v)| if k == 0 || k == N { 0.5 } else { 1.0 } * (v - mx).exp())
                .sum();
            -0.5 * yy + mx + (sum * d).ln() - (hi1 - lo1).ln() - (hi2 - lo2).ln()
        }
        _ => f64::NAN,
    }
}

/// Student-t 97.5 % quantile for small samples (table; normal beyond 30).
pub fn t975(df: usize) -> f64 {
    const T: [f64; 10] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    ];
    match df {
        0 => f64::INFINITY,
        1..=10 => T[df - 1],
        11..=20 => 2.228 - (df as f64 - 10.0) * (2.228 - 2.086) / 10.0,
        21..=30 => 2.086 - (df as f64 - 20.0) * (2.086 - 2.042) / 10.0,
        _ => 1.96,
    }
}

/// SplitMix64 with Box–Muller normals: a small, seeded, platform-independent source.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// Seeded source.
    pub fn new(seed: u64) -> Self {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
    /// ±1.
    pub fn sign(&mut self) -> f64 {
        if self.uniform() < 0.5 {
            -1.0
        } else {
            1.0
        }
    }
}

/// Rounds to a multiple of `step` (the PLC's quantisation).
pub fn quantise_n(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounded_fit_recovers_and_respects_bounds() {
        let x1: Vec<f64> = (0..9).map(|i| 1.0 + i as f64).collect();
        let x2: Vec<f64> = (0..9).map(|i| ((i * i) % 5) as f64).collect();
        let y: Vec<f64> = (0..9).map(|i| 2.0 * x1[i] - 0.5 * x2[i]).collect();
        let w = vec![1.0; 9];
        let f = bounded_lsq(
            &[x1.clone(), x2.clone()],
            &y,
            &w,
            &[(-10.0, 10.0), (-10.0, 10.0)],
        );
        assert!((f.theta[0] - 2.0).abs() < 1e-9 && (f.theta[1] + 0.5).abs() < 1e-9);
        assert!(f.chi2 < 1e-12);
        // With θ2 ≥ 0 the fit must sit on that bound.
        let g = bounded_lsq(&[x1, x2], &y, &w, &[(-10.0, 10.0), (0.0, 10.0)]);
        assert_eq!(g.theta[1], 0.0);
        assert!(g.at_bound[1] && g.chi2 > 0.0);
        // A zero column is left at zero, not NaN.
        let z = bounded_lsq(&[vec![0.0; 9]], &y, &w, &[(-1.0, 1.0)]);
        assert!(z.theta[0].is_finite());
    }

    #[test]
    fn evidence_matches_brute_force() {
        let x1: Vec<f64> = (0..9).map(|i| 1.0 + 0.3 * i as f64).collect();
        let x2: Vec<f64> = (0..9).map(|i| ((i * i) % 5) as f64 * 0.4 - 0.7).collect();
        let y: Vec<f64> = (0..9)
            .map(|i| 1.5 * x1[i] - 0.8 * x2[i] + 0.3 * ((i as f64) * 1.7).sin())
            .collect();
        let brute = |cols: &[Vec<f64>], b: &[(f64, f64)]| -> f64 {
            let n = 600;
            let chi = |t: &[f64]| -> f64 {
                (0..9)
                    .map(|i| {
                        let p: f64 = cols.iter().zip(t).map(|(c, t)| c[i] * t).sum();
                        (y[i] - p).powi(2)
                    })
                    .sum()
            };
            let mut acc = 0.0;
            if cols.len() == 1 {
                let d = (b[0].1 - b[0].0) / n as f64;
                for k in 0..n {
                    acc += (-0.5 * chi(&[b[0].0 + d * (k as f64 + 0.5)])).exp() * d;
                }
                (acc / (b[0].1 - b[0].0)).ln()
            } else {
                let (d1, d2) = ((b[0].1 - b[0].0) / n as f64, (b[1].1 - b[1].0) / n as f64);
                for k in 0..n {
                    for l in 0..n {
                        let t = [
                            b[0].0 + d1 * (k as f64 + 0.5),
                            b[1].0 + d2 * (l as f64 + 0.5),
                        ];
                        acc += (-0.5 * chi(&t)).exp() * d1 * d2;
                    }
                }
                (acc / ((b[0].1 - b[0].0) * (b[1].1 - b[1].0))).ln()
            }
        };
        // Interior optimum, optimum outside the prior (mass in a far tail), and a pair.
        for b in [(-5.0, 5.0), (0.0, 1.0)] {
            let e = log_evidence(std::slice::from_ref(&x1), &y, &[b]);
            let f = brute(std::slice::from_ref(&x1), &[b]);
            assert!((e - f).abs() < 1e-3, "{b:?}: {e} vs {f}");
        }
        let cols = [x1.clone(), x2.clone()];
        for b in [[(-5.0, 5.0), (-5.0, 5.0)], [(0.0, 1.2), (0.0, 2.0)]] {
            let e = log_evidence(&cols, &y, &b);
            let f = brute(&cols, &b);
            assert!((e - f).abs() < 1e-2, "{b:?}: {e} vs {f}");
        }
        assert!((ln_normal_mass(-1.96, 1.96) - 0.95f64.ln()).abs() < 1e-5);
        assert!((ln_normal_mass(10.0, f64::INFINITY) - (-53.23)).abs() < 0.01);
    }

    #[test]
    fn quantiles_match_tables() {
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-5);
        // χ²(9) 99 % = 21.666, χ²(7) 99 % = 18.475.
        assert!((chi2_quantile(9.0, 0.99) - 21.666).abs() < 0.3);
        assert!((chi2_quantile(7.0, 0.99) - 18.475).abs() < 0.3);
        let mut r = Rng::new(3);
        let m: f64 = (0..20_000).map(|_| r.normal()).sum::<f64>() / 20_000.0;
        assert!(m.abs() < 0.03);
    }
}

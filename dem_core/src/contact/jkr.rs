//! JKR cohesion part (EDEM "Hertz–Mindlin with JKR", reference §6).
//!
//! The curve is evaluated in the scaled variables x = a/u, δ̂ = δ R*/u², F̂ = F/(π γ R*) with
//! u = (π γ R*²/E*)^{1/3}, in which it has no parameters:
//! F̂ = −4 x^{3/2} + (4/3) x³ and δ̂ = x² − 2 √x. δ̂(x) has its minimum δ̂_min = −1.1906 at
//! x_m = 2^{−2/3}; the stable branch is x ≥ x_m, where δ̂ increases and is convex, so a
//! Newton iteration safeguarded by a bracket always converges.
//!
//! Note: the documented cut-off radius a_c (x_c = 0.5779) lies on the *unstable* branch; its
//! overlap δ̂_c = −1.1864 is just above δ̂_min, so on the stable branch the contact still exists
//! at δ_c, with x ≈ 0.68 and F ≈ −1.83 π γ R*. The −1.5 π γ R* "pull-out force" is F(a_c) on the
//! curve, not the force at which a displacement-controlled contact snaps off here.

use super::{ContactHistory, ContactKinematics, LawError, NormalResponse};
use crate::material::PairParams;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// x_m = 2^{−2/3}: start of the stable branch (minimum of δ̂).
const X_MIN: f64 = 0.629_960_524_947_436_6;

/// δ̂_min = x_m² − 2 √x_m.
const DH_MIN: f64 = -1.190_550_788_976_149_7;

/// x_c = [(9/2)(3/4 − 1/√2)]^{1/3}: the documented cut-off radius.
const X_CUT: f64 = 0.577_919_103_492_279_9;

/// δ̂_c = x_c² − 2 √x_c.
const DH_CUT: f64 = -1.186_429_324_859_617_4;

/// What normal load the friction and rolling limits use with JKR.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum JkrFrictionLoad {
    /// The positive repulsive (Hertzian) part of the JKR force, 4 E* a³/(3 R*): EDEM's
    /// documented wording ("positive repulsive part"; verified). The default.
    #[default]
    Repulsive,
    /// F_JKR + 2 |F_pullout| = F_JKR + 3 π γ R* (Thornton-style offset; unverified for EDEM),
    /// ≥ 0 on the whole stable branch.
    PullOffOffset,
}

/// JKR: the elastic normal force is F(a) = −4 √(π γ E*) a^{3/2} + 4 E* a³/(3 R*) with
/// δ = a²/R* − 2 √(π γ a/E*), on the same curve loading and unloading, acting across a gap
/// for an established contact down to the cut-off δ_c. The Hertz–Mindlin dashpot
/// −2 √(5/6) β √(S_n m*) v_n uses S_n = 2 E* a, and the tangential/rolling parts use the JKR
/// contact radius a. History: `ContactHistory.normal[0]` = a of the last step (warm start).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JkrCohesion {
    /// Surface energy γ, J/m² (EDEM's; the work of adhesion is w = 2γ).
    pub surface_energy: f64,
    /// Friction/rolling load rule (default: repulsive part).
    #[serde(default)]
    pub friction_load: JkrFrictionLoad,
}

impl JkrCohesion {
    /// This pair's surface energy γ, J/m² (the law's, times the pair's cohesion scale).
    #[inline(always)]
    pub fn gamma(&self, p: &PairParams) -> f64 {
        self.surface_energy * p.cohesion_scale
    }

    /// Length scale u = (π γ R*²/E*)^{1/3} of the contact radius (0 without adhesion).
    #[inline(always)]
    fn scale(&self, r_eff: f64, p: &PairParams) -> f64 {
        self.scale_cubed(r_eff, p).cbrt()
    }

    /// u³ = π γ R*²/E*: what the per-step paths use, so they take no cube root.
    #[inline(always)]
    fn scale_cubed(&self, r_eff: f64, p: &PairParams) -> f64 {
        PI * self.gamma(p) * r_eff * r_eff / p.youngs_eff
    }

    /// Contact radius a (m) on the stable branch at overlap `delta` (≥ the cut-off).
    pub fn contact_radius(&self, delta: f64, r_eff: f64, p: &PairParams) -> f64 {
        self.radius_from(delta, r_eff, p, 0.0)
    }

    /// The stable-branch radius from a guess (0: none): from a warm start, Newton in the
    /// radius itself ([`radius_near`]), which needs no cube root; else, or where that declines,
    /// the bracketed scaled solver.
    #[inline(always)]
    fn radius_from(&self, delta: f64, r_eff: f64, p: &PairParams, guess: f64) -> f64 {
        let g = self.gamma(p);
        if g <= 0.0 {
            return (r_eff * delta.max(0.0)).sqrt();
        }
        if guess > 0.0 {
            if let Some(a) = radius_near(delta, r_eff, PI * g / p.youngs_eff, guess) {
                return a;
            }
        }
        let u = self.scale(r_eff, p);
        u * solve_stable(delta * r_eff / (u * u), guess / u)
    }

    /// F(a) (N, positive repulsive) on the JKR curve at contact radius `a`.
    pub fn force_at_radius(&self, a: f64, r_eff: f64, p: &PairParams) -> f64 {
        -4.0 * (PI * self.gamma(p) * p.youngs_eff).sqrt() * a.powf(1.5)
            + 4.0 * p.youngs_eff * a * a * a / (3.0 * r_eff)
    }

    /// δ(a) (m) on the JKR curve at contact radius `a`.
    pub fn overlap_at_radius(&self, a: f64, r_eff: f64, p: &PairParams) -> f64 {
        a * a / r_eff - 2.0 * (PI * self.gamma(p) * a / p.youngs_eff).sqrt()
    }

    /// Documented cut-off radius a_c = [(9 π γ R*²/(2E*)) (3/4 − 1/√2)]^{1/3}.
    pub fn cutoff_radius(&self, r_eff: f64, p: &PairParams) -> f64 {
        self.scale(r_eff, p) * X_CUT
    }

    /// Cut-off overlap δ_c = δ(a_c) ≤ 0: an established contact ends below it.
    #[inline(always)]
    pub fn cutoff_overlap(&self, r_eff: f64, p: &PairParams) -> f64 {
        if self.gamma(p) <= 0.0 {
            return 0.0;
        }
        let u = self.scale(r_eff, p);
        DH_CUT * u * u / r_eff
    }

    /// Documented pull-out force −(3/2) π γ R* (N), = F(a_c).
    pub fn pull_out_force(&self, r_eff: f64, p: &PairParams) -> f64 {
        -1.5 * PI * self.gamma(p) * r_eff
    }

    /// Active while overlapping, and after a first touch (history steps > 0) down to δ_c.
    #[inline(always)]
    pub fn is_active(&self, overlap: f64, h: &ContactHistory, p: &PairParams, r_eff: f64) -> bool {
        // δ > δ̂_c u²/R* with u³ = π γ R*²/E*, compared in cubes (no cube root per pair):
        // (−δ R*/|δ̂_c|)³ < u⁶.
        overlap > 0.0 || {
            let u3 = self.scale_cubed(r_eff, p);
            let t = overlap * r_eff / DH_CUT;
            h.steps > 0 && t * t * t < u3 * u3
        }
    }

    /// |δ_c| (m) for effective radius `r_eff` (grows like R*^{1/3}).
    pub fn max_gap(&self, p: &PairParams, r_eff: f64) -> f64 {
        -self.cutoff_overlap(r_eff, p)
    }

    /// The whole normal response (the Hertz normal part is not evaluated with JKR).
    #[inline(always)]
    pub fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse {
        let r = k.r_eff;
        let g = self.gamma(p);
        let a = self.radius_from(k.overlap, r, p, h.normal[0]);
        h.normal[0] = a;
        let hertz = 4.0 * p.youngs_eff * a * a * a / (3.0 * r);
        let (elastic, tangent) = if g > 0.0 {
            let ps = (PI * g * p.youngs_eff).sqrt();
            let sa = a.sqrt();
            let f = hertz - 4.0 * ps * a * sa;
            // dF/dδ = (dF/da)/(dδ/da); dδ/da → 0 only at the end of the stable branch.
            let dfda = 4.0 * p.youngs_eff * a * a / r - 6.0 * ps * sa;
            let ddda = 2.0 * a / r - (PI * g / (p.youngs_eff * a)).sqrt();
            let s = if ddda > 1e-12 * a / r {
                dfda / ddda
            } else {
                2.0 * p.youngs_eff * a
            };
            (f, s)
        } else {
            (hertz, 2.0 * p.youngs_eff * a)
        };
        let sn = 2.0 * p.youngs_eff * a;
        let damping = -2.0 * (5.0f64 / 6.0).sqrt() * p.beta * (sn * k.m_eff).sqrt();
        let force = elastic - damping * k.vn;
        let load = match self.friction_load {
            JkrFrictionLoad::Repulsive => hertz,
            JkrFrictionLoad::PullOffOffset => (elastic + 3.0 * PI * g * r).max(0.0),
        };
        NormalResponse {
            force,
            load,
            stiffness: tangent,
            contact_radius: a,
            tangential_stiffness: None,
        }
    }

    /// Energy (J) of the contact relative to separated surfaces, along the curve:
    /// U = π γ u² [(8/15) x⁵ − (8/3) x^{7/2} + 2 x²], so dU/dδ = F (Hertz's (8/15) E* √R* δ^{5/2}
    /// for γ = 0); zero for an inactive pair.
    pub fn energy(&self, overlap: f64, r_eff: f64, p: &PairParams, h: &ContactHistory) -> f64 {
        if !self.is_active(overlap, h, p, r_eff) {
            return 0.0;
        }
        if self.gamma(p) <= 0.0 {
            return 8.0 / 15.0 * p.youngs_eff * r_eff.sqrt() * overlap.max(0.0).powf(2.5);
        }
        let u = self.scale(r_eff, p);
        let x = solve_stable(overlap * r_eff / (u * u), 0.0);
        PI * self.gamma(p)
            * u
            * u
            * (8.0 / 15.0 * x.powi(5) - 8.0 / 3.0 * x.powf(3.5) + 2.0 * x * x)
    }

    /// Range check.
    pub fn validate(&self) -> Result<(), LawError> {
        if !(self.surface_energy.is_finite() && self.surface_energy >= 0.0) {
            return Err(LawError(format!(
                "JKR surface_energy = {} must be >= 0 J/m²",
                self.surface_energy
            )));
        }
        Ok(())
    }
}

/// Contact radius a on the stable branch where a²/R − 2√(c a) = δ (c = π γ/E*), by Newton
/// in a from `a0` (the last step's radius) with [`solve_stable`]'s stop rule. On the stable
/// branch (x > x_m) the curve is convex and increasing, so from any start there Newton lands
/// above the root and descends to it; near x_m (g' → 0), or for an overlap below the
/// branch's minimum (no root), it returns `None`. The cube root of u³ = c R² is never taken.
#[inline(always)]
fn radius_near(delta: f64, r: f64, c: f64, a0: f64) -> Option<f64> {
    let u3 = c * r * r;
    // δ R/u² ≤ δ̂_min, in cubes.
    let t = delta * r / DH_MIN;
    if delta < 0.0 && t * t * t >= u3 * u3 {
        return None;
    }
    let sc = c.sqrt();
    let mut a = a0;
    for _ in 0..8 {
        // 4 a³ = u³ at x_m; stay clear of it (x > 0.67).
        if 4.0 * a * a * a <= 1.2 * u3 {
            return None;
        }
        let sa = a.sqrt();
        let g = a * a / r - 2.0 * sc * sa - delta;
        let dg = 2.0 * a / r - sc / sa;
        let step = g / dg;
        let next = a - step;
        if newton_reached(2.0 / r + 0.5 * sc / (a * sa), dg, step, a) {
            return Some(next);
        }
        a = next;
    }
    None
}

/// Whether the Newton step `step` from `x` (g' = `dg`, g'' = `curvature`) reaches the root:
/// Newton's next error is about g''/(2 g') step², and once that is below the rounding of x
/// another step would only confirm it (so a warm start, the common case, takes one step).
#[inline(always)]
fn newton_reached(curvature: f64, dg: f64, step: f64, x: f64) -> bool {
    curvature * step * step <= f64::EPSILON * dg * (x - step)
        || step.abs() <= 4.0 * f64::EPSILON * x
}

/// Root x ≥ x_m of x² − 2√x = `dh` (clamped to x_m below δ̂_min): Newton from `guess` (or the
/// upper bracket end), falling back to bisection whenever a step would leave the bracket.
#[inline(always)]
fn solve_stable(dh: f64, guess: f64) -> f64 {
    solve_stable_counted(dh, guess).0
}

/// [`solve_stable`] with the number of Newton or bisection steps it took.
#[inline(always)]
fn solve_stable_counted(dh: f64, guess: f64) -> (f64, u32) {
    if dh <= DH_MIN {
        return (X_MIN, 0);
    }
    let mut lo = X_MIN;
    // For x ≥ 1, x² − 2√x ≥ x² − 2x, so this end has g ≥ 0.
    let mut hi = 1.0 + (1.0 + dh.max(0.0)).sqrt();
    let mut x = if guess > lo && guess < hi { guess } else { hi };
    for n in 0..100 {
        let sx = x.sqrt();
        let g = x * x - 2.0 * sx - dh;
        if g > 0.0 {
            hi = x;
        } else if g < 0.0 {
            lo = x;
        } else {
            return (x, n);
        }
        let dg = 2.0 * x - 1.0 / sx;
        let step = g / dg;
        let mut next = x - step;
        // At the root itself the step is rounding noise and may land on a bracket end: that
        // is the root too, not a reason to bisect.
        if newton_reached(2.0 + 0.5 / (x * sx), dg, step, x) && next >= lo && next <= hi {
            return (next, n + 1);
        }
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
            if (next - x).abs() <= 4.0 * f64::EPSILON * x {
                return (next, n + 1);
            }
        }
        x = next;
    }
    (x, 100)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaled_constants_match_their_formulas() {
        let xm = 0.5f64.powf(2.0 / 3.0);
        assert!((X_MIN - xm).abs() <= 2.0 * f64::EPSILON);
        assert!((DH_MIN - (xm * xm - 2.0 * xm.sqrt())).abs() <= 4.0 * f64::EPSILON);
        let xc = (4.5 * (0.75 - std::f64::consts::FRAC_1_SQRT_2)).cbrt();
        assert!((X_CUT - xc).abs() <= 2.0 * f64::EPSILON);
        assert!((DH_CUT - (xc * xc - 2.0 * xc.sqrt())).abs() <= 4.0 * f64::EPSILON);
        // The cut-off lies above the end of the stable branch.
        const { assert!(DH_CUT > DH_MIN) };
    }

    #[test]
    fn solver_stops_at_the_root_to_rounding() {
        // The root by bisection to the last bit, against the solver from cold and warm starts.
        let bisect = |dh: f64| {
            let (mut lo, mut hi) = (X_MIN, 1.0 + (1.0 + dh.max(0.0)).sqrt());
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if mid * mid - 2.0 * mid.sqrt() - dh > 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            0.5 * (lo + hi)
        };
        // In units of how well f64 defines the root: the rounding of g over |g'|, and x's own.
        let mut worst = 0.0f64;
        for k in 0..2000 {
            let dh = DH_CUT + (k as f64 / 40.0).powi(3);
            let root = bisect(dh);
            let defined = f64::EPSILON
                * ((root * root + 2.0 * root.sqrt() + dh.abs()) / (2.0 * root - 1.0 / root.sqrt())
                    + root);
            for guess in [0.0, root * (1.0 - 1e-3), root * (1.0 + 1e-6), root * 1.05] {
                let x = solve_stable(dh, guess);
                worst = worst.max((x - root).abs() / defined);
            }
        }
        assert!(
            worst <= 3.0,
            "{worst} times the root's rounding away from it"
        );
    }

    #[test]
    fn a_warm_start_near_the_root_takes_one_newton_step() {
        // The pair kernel warm-starts from the last step's contact radius, which in a slowly
        // moving bed is close to the new root: one step from 1e-9 off, where the old stop rule
        // (the step itself below rounding) took a second to confirm it. From further off, a
        // final step of rounding noise could land on the bracket end and restart a bisection
        // from x_m (30 steps at δ̂ = −0.99 from 1e-4 off).
        let mut cold = 0;
        for k in 0..2000 {
            let dh = DH_CUT + 0.05 + (k as f64 / 40.0).powi(3);
            let (root, n) = solve_stable_counted(dh, 0.0);
            cold = cold.max(n);
            for (rel, most) in [
                (-1e-9, 1),
                (1e-9, 1),
                (-1e-4, 3),
                (1e-4, 3),
                (-1e-2, 4),
                (1e-2, 4),
            ] {
                let (x, n) = solve_stable_counted(dh, root * (1.0 + rel));
                assert!(n <= most, "δ̂ = {dh}, guess {rel:e} off: {n} steps");
                assert!((x - root).abs() <= 4.0 * f64::EPSILON * root, "δ̂ = {dh}");
            }
        }
        // The count is real: a cold start from the bracket end takes several steps.
        assert!(cold > 3, "cold starts took at most {cold} steps");
    }

    #[test]
    fn the_warm_radius_solver_agrees_with_the_scaled_one_or_declines() {
        // Sandy loam's γ and E* on 10-30 mm grains; overlaps over the active range.
        let (gamma, e) = (10.0, 3.7e7);
        let c = PI * gamma / e;
        let (mut warm, mut declined) = (0, 0);
        for r in [0.005, 0.01, 0.02] {
            let u = (c * r * r).cbrt();
            for k in 0..3000 {
                let dh = DH_MIN + 1e-9 + (k as f64 / 60.0).powi(3);
                let delta = dh * u * u / r;
                let x = solve_stable(dh, 0.0);
                let root = u * x;
                // How well f64 defines the root (see `solver_stops_at_the_root_to_rounding`).
                let defined = u
                    * f64::EPSILON
                    * ((x * x + 2.0 * x.sqrt() + dh.abs()) / (2.0 * x - 1.0 / x.sqrt()) + x);
                for rel in [-1e-2, -1e-6, 1e-9, 1e-4, 0.3] {
                    match radius_near(delta, r, c, root * (1.0 + rel)) {
                        Some(a) => {
                            warm += 1;
                            assert!(
                                (a - root).abs() <= 4.0 * defined,
                                "R* {r}, δ̂ {dh}, start {rel:e} off: {a} against {root}"
                            );
                        }
                        None => {
                            declined += 1;
                            // Only near the end of the branch (x < 0.7) or from far below it.
                            assert!(root / u < 0.7 || root * (1.0 + rel) / u < 0.7, "δ̂ {dh}");
                        }
                    }
                }
            }
        }
        assert!(warm > 40 * declined, "{warm} warm, {declined} declined");
        // Past the end of the branch there is no root to find.
        let r = 0.01;
        let u = (c * r * r).cbrt();
        assert_eq!(radius_near((DH_MIN - 1e-6) * u * u / r, r, c, u), None);
    }

    #[test]
    fn is_active_in_cubes_matches_the_cut_off_overlap() {
        let law = JkrCohesion {
            surface_energy: 10.0,
            friction_load: JkrFrictionLoad::Repulsive,
        };
        let p = PairParams {
            youngs_eff: 3.7e7,
            shear_eff: 1.4e7,
            restitution: 0.6,
            beta: -0.16,
            friction: 0.45,
            rolling_friction: 0.18,
            yield_strength: 0.0,
            cohesion_scale: 1.0,
        };
        let h = ContactHistory {
            steps: 3,
            ..ContactHistory::default()
        };
        for r in [0.004, 0.01, 0.03] {
            let cut = law.cutoff_overlap(r, &p);
            assert!(law.is_active(cut * (1.0 - 1e-12), &h, &p, r));
            assert!(!law.is_active(cut * (1.0 + 1e-12), &h, &p, r));
            let fresh = ContactHistory::default();
            assert!(
                !law.is_active(cut * 0.5, &fresh, &p, r),
                "a new pair needs to touch"
            );
        }
    }

    #[test]
    fn solver_converges_near_the_end_of_the_branch_and_far_out() {
        for dh in [DH_MIN + 1e-14, DH_CUT, -0.5, 0.0, 1.0, 1e3, 1e12] {
            let x = solve_stable(dh, 0.0);
            let g = x * x - 2.0 * x.sqrt() - dh;
            assert!(
                x >= X_MIN && g.abs() <= 1e-12 * dh.abs().max(1.0),
                "δ̂ = {dh}: g = {g}"
            );
            // Warm starts from either side reach the same root (in the active range δ̂ ≥ δ̂_c;
            // at the double root δ̂_min the root itself is only defined to √ε).
            for guess in [0.9 * x, 1.1 * x] {
                let y = solve_stable(dh, guess);
                let gy = y * y - 2.0 * y.sqrt() - dh;
                assert!(
                    gy.abs() <= 1e-12 * dh.abs().max(1.0),
                    "δ̂ = {dh}, guess {guess}"
                );
                assert!(
                    dh < DH_CUT || (y - x).abs() <= 1e-12 * x,
                    "δ̂ = {dh}, guess {guess}"
                );
            }
        }
    }
}

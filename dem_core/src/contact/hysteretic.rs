//! Hysteretic normal part: the EDEM Hysteretic Spring Contact Model (HSCM, Walton–Braun).

use super::{ContactHistory, ContactKinematics, LawError, NormalResponse};
use crate::material::PairParams;
use serde::{Deserialize, Serialize};

/// Walton–Braun hysteretic spring (reference §4). Loading on K1 = 5 R* Y (Y the smaller yield
/// strength of the pair), unloading and reloading on K2 = K1/e² from the residual overlap
/// δ0 = δ_max (1 − K1/K2), F = 0 once δ ≤ δ0; a reload follows K2 until it meets the K1 line
/// and then continues along K1. The restitution of a load–unload cycle is e = √(K1/K2).
/// History: `ContactHistory.normal = [δ_max, δ0]`, forgotten when the contact ends.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HystereticNormal {
    /// Tangential spring stiffness as a multiple of the loading stiffness,
    /// k_t = `stiffness_factor` · K1 (also the base of the rolling stiffness k_t R*²). K1 rather
    /// than the current branch, so k_t does not jump by 1/e² at the start of unloading.
    /// `None`: Mindlin's 8 G* √(R* δ).
    #[serde(default)]
    pub stiffness_factor: Option<f64>,
    /// Damping ratio ζ of an optional normal dashpot −2 ζ √(m* K) v_n, with K the stiffness of
    /// the current branch (K1 loading, K2 unloading); 0 (the default) switches it off. The
    /// total normal force is kept ≥ 0, so the dashpot cannot pull.
    #[serde(default)]
    pub damping_factor: f64,
}

impl HystereticNormal {
    /// Loading and unloading stiffness (K1, K2) in N/m for effective radius `r_eff`.
    #[inline(always)]
    pub fn stiffnesses(&self, r_eff: f64, p: &PairParams) -> (f64, f64) {
        let k1 = 5.0 * r_eff * p.yield_strength;
        (k1, k1 / (p.restitution * p.restitution))
    }

    /// Force, branch stiffness and tangential-stiffness suggestion; updates [δ_max, δ0].
    #[inline(always)]
    pub fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse {
        let (k1, k2) = self.stiffnesses(k.r_eff, p);
        let delta = k.overlap;
        let dmax = h.normal[0].max(delta);
        let d0 = dmax * (1.0 - k1 / k2);
        h.normal = [dmax, d0];
        // At δ = δ_max both lines give K1 δ; picking the branch explicitly avoids rounding.
        let (spring, kc) = if delta >= dmax {
            (k1 * delta, k1)
        } else if delta > d0 {
            (k2 * (delta - d0), k2)
        } else {
            (0.0, 0.0)
        };
        let damping = if self.damping_factor > 0.0 && kc > 0.0 {
            -2.0 * self.damping_factor * (k.m_eff * kc).sqrt() * k.vn
        } else {
            0.0
        };
        let f = (spring + damping).max(0.0);
        NormalResponse {
            force: f,
            load: f,
            stiffness: kc,
            contact_radius: (k.r_eff * delta.max(0.0)).sqrt(),
            tangential_stiffness: self.stiffness_factor.map(|s| s * k1),
        }
    }

    /// Recoverable energy ½ K2 (δ − δ0)² at overlap `delta` after the history `h` (a fresh
    /// history means a first loading to `delta`).
    pub fn stored_energy(&self, delta: f64, r_eff: f64, p: &PairParams, h: &ContactHistory) -> f64 {
        let (k1, k2) = self.stiffnesses(r_eff, p);
        let dmax = h.normal[0].max(delta);
        let d0 = dmax * (1.0 - k1 / k2);
        if delta > d0 {
            0.5 * k2 * (delta - d0) * (delta - d0)
        } else {
            0.0
        }
    }

    /// 0.2 · 2π √(m*/K2): the linear-spring analogue of the bond rule of reference §10, on the
    /// stiffest branch (K2 = K1/e² is 400 K1 for soil–steel e = 0.05). It is a stability bound:
    /// at it velocity Verlet returns e within ≈ 10 %, at half of it within ≈ 1 %.
    pub fn critical_time_step(&self, p: &PairParams, r_eff: f64, m_eff: f64) -> f64 {
        let (_, k2) = self.stiffnesses(r_eff, p);
        if k2 > 0.0 {
            0.2 * std::f64::consts::TAU * (m_eff / k2).sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// Range checks of the factors.
    pub fn validate(&self) -> Result<(), LawError> {
        if !(self.damping_factor.is_finite() && self.damping_factor >= 0.0) {
            return Err(LawError(format!(
                "hysteretic damping_factor = {} must be >= 0",
                self.damping_factor
            )));
        }
        if let Some(s) = self.stiffness_factor {
            if !(s.is_finite() && s > 0.0) {
                return Err(LawError(format!(
                    "hysteretic stiffness_factor = {s} must be > 0 (omit it for Mindlin)"
                )));
            }
        }
        Ok(())
    }

    /// The pair needs a yield strength, else K1 = 0 and the particles pass through each other.
    pub fn validate_pair(&self, p: &PairParams) -> Result<(), LawError> {
        if !(p.yield_strength.is_finite() && p.yield_strength > 0.0) {
            return Err(LawError(
                "the hysteretic normal part needs yield_strength > 0 Pa on a material of every \
                 pair that can meet"
                    .into(),
            ));
        }
        Ok(())
    }
}

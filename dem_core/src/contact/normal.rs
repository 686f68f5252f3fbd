//! Normal parts.

use super::{ContactHistory, ContactKinematics, HystereticNormal, LawError, NormalResponse};
use crate::material::PairParams;
use serde::{Deserialize, Serialize};

/// The available normal parts.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum NormalModel {
    /// Hertz spring with the EDEM/LIGGGHTS viscous damping.
    Hertz(HertzNormal),
    /// EDEM Hysteretic Spring (Walton–Braun): linear loading K1, unloading K2 = K1/e².
    Hysteretic(HystereticNormal),
}

impl NormalModel {
    /// Normal force and stiffness for this contact.
    #[inline(always)]
    pub fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse {
        match self {
            NormalModel::Hertz(m) => m.response(k, p, h),
            NormalModel::Hysteretic(m) => m.response(k, p, h),
        }
    }

    /// Elastic energy stored at overlap `delta` on a first loading (no history); for the
    /// hysteretic part that is the recoverable ½ K2 (δ − δ0)² = ½ e² K1 δ².
    pub fn elastic_energy(&self, delta: f64, r_eff: f64, p: &PairParams) -> f64 {
        match self {
            NormalModel::Hertz(_) => {
                if delta <= 0.0 {
                    0.0
                } else {
                    8.0 / 15.0 * p.youngs_eff * r_eff.sqrt() * delta.powf(2.5)
                }
            }
            NormalModel::Hysteretic(m) => {
                m.stored_energy(delta, r_eff, p, &ContactHistory::default())
            }
        }
    }

    /// Recoverable elastic energy at overlap `delta` given the contact's history (the
    /// hysteretic part unloads on K2 from its residual overlap; Hertz has no history).
    pub fn stored_energy(&self, delta: f64, r_eff: f64, p: &PairParams, h: &ContactHistory) -> f64 {
        match self {
            NormalModel::Hertz(_) => self.elastic_energy(delta, r_eff, p),
            NormalModel::Hysteretic(m) => m.stored_energy(delta, r_eff, p, h),
        }
    }

    /// Normal stiffness scale used for the time-step estimate of a contact at overlap `delta`:
    /// the Hertz tangent stiffness, or the hysteretic unloading stiffness K2 (its stiffest
    /// branch, whatever the overlap).
    pub fn stiffness_at(&self, delta: f64, r_eff: f64, p: &PairParams) -> f64 {
        match self {
            NormalModel::Hertz(_) => 2.0 * p.youngs_eff * (r_eff * delta.max(0.0)).sqrt(),
            NormalModel::Hysteretic(m) => m.stiffnesses(r_eff, p).1,
        }
    }

    /// Time-step bound of this part (see [`super::ContactLaw::critical_time_step`]).
    pub fn critical_time_step(&self, p: &PairParams, r_eff: f64, m_eff: f64) -> f64 {
        match self {
            NormalModel::Hertz(_) => f64::INFINITY,
            NormalModel::Hysteretic(m) => m.critical_time_step(p, r_eff, m_eff),
        }
    }

    /// Range checks of the part's own parameters.
    pub fn validate(&self) -> Result<(), LawError> {
        match self {
            NormalModel::Hertz(_) => Ok(()),
            NormalModel::Hysteretic(m) => m.validate(),
        }
    }

    /// Checks the pair constants the part needs.
    pub fn validate_pair(&self, p: &PairParams) -> Result<(), LawError> {
        match self {
            NormalModel::Hertz(_) => Ok(()),
            NormalModel::Hysteretic(m) => m.validate_pair(p),
        }
    }
}

/// Hertz: F = (4/3) Y* √R* δ^{3/2} − γ_n v_n with γ_n = −2 √(5/6) β √(S_n m*),
/// S_n = 2 Y* √(R* δ). `clipped` forbids a net attractive force at the end of the contact
/// (LIGGGHTS `limitForce on`), which raises the effective restitution (reference table §2.2).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HertzNormal {
    /// Clip the total normal force at zero.
    #[serde(default)]
    pub clipped: bool,
}

impl HertzNormal {
    /// Force and tangent stiffness.
    #[inline(always)]
    pub fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        _h: &mut ContactHistory,
    ) -> NormalResponse {
        let a = (k.r_eff * k.overlap).sqrt();
        let sn = 2.0 * p.youngs_eff * a;
        let kn = 2.0 / 3.0 * sn;
        let gamma = -2.0 * (5.0f64 / 6.0).sqrt() * p.beta * (sn * k.m_eff).sqrt();
        let mut f = kn * k.overlap - gamma * k.vn;
        if self.clipped && f < 0.0 {
            f = 0.0;
        }
        NormalResponse {
            force: f,
            load: f.abs(),
            stiffness: sn,
            contact_radius: a,
            tangential_stiffness: None,
        }
    }
}

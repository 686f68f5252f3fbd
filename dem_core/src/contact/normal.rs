//! Normal parts.

use super::{ContactHistory, ContactKinematics, NormalResponse};
use crate::material::PairParams;
use serde::{Deserialize, Serialize};

/// The available normal parts.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum NormalModel {
    /// Hertz spring with the EDEM/LIGGGHTS viscous damping.
    Hertz(HertzNormal),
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
        }
    }

    /// Elastic energy stored at overlap `delta`.
    pub fn elastic_energy(&self, delta: f64, r_eff: f64, p: &PairParams) -> f64 {
        match self {
            NormalModel::Hertz(_) => {
                if delta <= 0.0 {
                    0.0
                } else {
                    8.0 / 15.0 * p.youngs_eff * r_eff.sqrt() * delta.powf(2.5)
                }
            }
        }
    }

    /// Normal stiffness scale used for the time-step estimate of a contact at overlap `delta`.
    pub fn stiffness_at(&self, delta: f64, r_eff: f64, p: &PairParams) -> f64 {
        match self {
            NormalModel::Hertz(_) => 2.0 * p.youngs_eff * (r_eff * delta.max(0.0)).sqrt(),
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
        }
    }
}

//! Rolling-resistance parts.

use super::{tangential_part, ContactHistory, ContactKinematics, NormalResponse, RollingSide};
use crate::material::PairParams;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The available rolling parts.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum RollingModel {
    /// No rolling resistance.
    #[default]
    None,
    /// Constant directional torque ("type A", LIGGGHTS `cdt`).
    ConstantTorque(ConstantTorqueRolling),
    /// Elastic–plastic spring ("type C", LIGGGHTS `epsd2`).
    ElasticPlastic(ElasticPlasticRolling),
}

impl RollingModel {
    /// Rolling torque on i (the partner gets the opposite).
    #[inline(always)]
    pub fn torque(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        match self {
            RollingModel::None => Vector3::zeros(),
            RollingModel::ConstantTorque(m) => m.torque(k, p, n),
            RollingModel::ElasticPlastic(m) => m.torque(k, p, n, h, dt),
        }
    }

    /// Parses the names used by the benchmark (`cdt`, `epsd2`, `none`).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "none" => Some(RollingModel::None),
            "cdt" | "constant-torque" => {
                Some(RollingModel::ConstantTorque(ConstantTorqueRolling {}))
            }
            "epsd2" | "elastic-plastic" => {
                Some(RollingModel::ElasticPlastic(ElasticPlasticRolling {}))
            }
            _ => None,
        }
    }

    /// Short name (`none`, `cdt`, `epsd2`).
    pub fn name(&self) -> &'static str {
        match self {
            RollingModel::None => "none",
            RollingModel::ConstantTorque(_) => "cdt",
            RollingModel::ElasticPlastic(_) => "epsd2",
        }
    }
}

/// M_r = −μ_r R* |F_n| ω̂ with ω̂ the unit tangential relative angular velocity; stateless.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConstantTorqueRolling {}

impl ConstantTorqueRolling {
    /// Torque on i.
    #[inline(always)]
    pub fn torque(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
    ) -> Vector3<f64> {
        let w = tangential_part(k.omega_rel, k.normal);
        let wn = w.norm();
        if wn <= 1e-300 {
            return Vector3::zeros();
        }
        -w * (p.rolling_friction * k.r_eff * n.load / wn)
    }
}

/// Spring torque ΔM = k_r ω_rel,t dt with k_r = S_t R*² (S_t as the tangential part's), capped at μ_r R* |F_n|; no dashpot
/// (LIGGGHTS `epsd2`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ElasticPlasticRolling {}

impl ElasticPlasticRolling {
    /// Torque on i; updates the accumulated spring torque.
    #[inline(always)]
    pub fn torque(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        let st = n.shear_stiffness(p);
        let kr = st * k.r_eff * k.r_eff;
        let w = tangential_part(k.omega_rel, k.normal);
        let mut m = tangential_part(h.rolling, k.normal) + w * (kr * dt);
        let limit = p.rolling_friction * k.r_eff * n.load;
        let m2 = m.norm_squared();
        if m2 > limit * limit {
            m *= limit / m2.sqrt();
        }
        h.rolling = m;
        -m
    }
}

/// No rolling resistance, as a type of its own for the contact loops.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct NoRolling;

impl RollingSide for NoRolling {
    const SPRING: bool = false;
    #[inline(always)]
    fn torque(
        &self,
        _: &ContactKinematics,
        _: &PairParams,
        _: &NormalResponse,
        _: &mut ContactHistory,
        _: f64,
    ) -> Vector3<f64> {
        Vector3::zeros()
    }
}

impl RollingSide for ConstantTorqueRolling {
    const SPRING: bool = false;
    #[inline(always)]
    fn torque(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        _: &mut ContactHistory,
        _: f64,
    ) -> Vector3<f64> {
        ConstantTorqueRolling::torque(self, k, p, n)
    }
}

impl RollingSide for ElasticPlasticRolling {
    const SPRING: bool = true;
    #[inline(always)]
    fn torque(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        ElasticPlasticRolling::torque(self, k, p, n, h, dt)
    }
}

impl RollingSide for RollingModel {
    const SPRING: bool = true;
    #[inline(always)]
    fn torque(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        RollingModel::torque(self, k, p, n, h, dt)
    }
}

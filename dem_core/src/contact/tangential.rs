//! Tangential parts.

use super::{tangential_part, ContactHistory, ContactKinematics, NormalResponse, TangentialSide};
use crate::material::PairParams;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The available tangential parts.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum TangentialModel {
    /// No tangential force (frictionless).
    None,
    /// Mindlin spring with viscous damping and a Coulomb limit.
    Mindlin(MindlinTangential),
}

impl Default for TangentialModel {
    fn default() -> Self {
        TangentialModel::Mindlin(MindlinTangential::default())
    }
}

impl TangentialModel {
    /// Tangential force on i.
    #[inline(always)]
    pub fn force(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        match self {
            TangentialModel::None => Vector3::zeros(),
            TangentialModel::Mindlin(m) => m.force(k, p, n, h, dt),
        }
    }
}

/// How the Mindlin spring accumulates (reference §2.3).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum TangentialForm {
    /// Incremental force: ΔF = −S_t Δξ, the stored force rescaled by S_t/S_t,prev when the
    /// contact unloads (Thornton et al. 2013, LAMMPS `mindlin_rescale`). Energy-consistent.
    #[default]
    Incremental,
    /// Total shear displacement ξ with F = −S_t(δ) ξ, as LIGGGHTS' `tangential history`.
    /// Path-dependent (may create energy), needed to match LIGGGHTS numbers.
    Total,
}

/// Mindlin no-slip spring: S_t = 8 G* a (a = √(R* δ) for Hertz, the JKR radius for JKR) unless
/// the normal part imposes S_t (hysteretic `stiffness_factor`), damping
/// γ_t = −2 √(5/6) β √(S_t m*), Coulomb limit μ × the normal part's load. While sliding the
/// damping is off and the spring sits on the limit.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MindlinTangential {
    /// Accumulation form.
    #[serde(default)]
    pub form: TangentialForm,
}

impl MindlinTangential {
    /// Tangential force on i; updates the spring history.
    #[inline(always)]
    pub fn force(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        match self.form {
            TangentialForm::Total => MindlinTotal.force(k, p, n, h, dt),
            TangentialForm::Incremental => MindlinIncremental.force(k, p, n, h, dt),
        }
    }
}

/// Damping coefficient γ_t = −2 √(5/6) β √(S_t m*) and Coulomb limit μ |F_n| of a Mindlin spring.
#[inline(always)]
fn mindlin_constants(
    st: f64,
    k: &ContactKinematics,
    p: &PairParams,
    n: &NormalResponse,
) -> (f64, f64) {
    let gamma = -2.0 * (5.0f64 / 6.0).sqrt() * p.beta * (st * k.m_eff).sqrt();
    (gamma, p.friction * n.load)
}

/// [`MindlinTangential`] in the total form, as a type of its own for the contact loops.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct MindlinTotal;

impl TangentialSide for MindlinTotal {
    const SPRING: bool = true;
    const STIFFNESS: bool = false;
    #[inline(always)]
    fn force(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        let st = n.shear_stiffness(p);
        let (gamma, limit) = mindlin_constants(st, k, p, n);
        let xi = tangential_part(h.tangential, k.normal) + k.vt * dt;
        let spring = -st * xi;
        let s2 = spring.norm_squared();
        if s2 > limit * limit {
            let ft = spring * (limit / s2.sqrt());
            h.tangential = if st > 0.0 { -ft / st } else { Vector3::zeros() };
            ft
        } else {
            h.tangential = xi;
            spring - gamma * k.vt
        }
    }
}

/// [`MindlinTangential`] in the incremental form, as a type of its own for the contact loops.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct MindlinIncremental;

impl TangentialSide for MindlinIncremental {
    const SPRING: bool = true;
    const STIFFNESS: bool = true;
    #[inline(always)]
    fn force(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        let st = n.shear_stiffness(p);
        let (gamma, limit) = mindlin_constants(st, k, p, n);
        let mut fe = tangential_part(h.tangential, k.normal);
        if h.tangential_stiffness > st && h.tangential_stiffness > 0.0 {
            fe *= st / h.tangential_stiffness;
        }
        h.tangential_stiffness = st;
        fe -= st * k.vt * dt;
        let s2 = fe.norm_squared();
        if s2 > limit * limit {
            fe *= limit / s2.sqrt();
            h.tangential = fe;
            fe
        } else {
            h.tangential = fe;
            fe - gamma * k.vt
        }
    }
}

impl TangentialSide for TangentialModel {
    const SPRING: bool = true;
    const STIFFNESS: bool = true;
    #[inline(always)]
    fn force(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vector3<f64> {
        TangentialModel::force(self, k, p, n, h, dt)
    }
}

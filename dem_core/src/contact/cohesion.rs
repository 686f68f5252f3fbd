//! Cohesion parts: the slot of [`super::ContactLaw`] that adds attraction to the normal part.

use super::{
    ContactHistory, ContactKinematics, JkrCohesion, LawError, NormalModel, NormalResponse,
};
use crate::material::PairParams;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The available cohesion parts.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum CohesionModel {
    /// No cohesion.
    #[default]
    None,
    /// EDEM Linear Cohesion: extra attraction k·A while overlapping (reference §5).
    Linear(LinearCohesion),
    /// EDEM Hertz–Mindlin with JKR: replaces the Hertz normal force (reference §6).
    Jkr(JkrCohesion),
}

impl CohesionModel {
    /// Normal response of the normal part combined with this cohesion part. Linear cohesion
    /// adds its attraction to the normal part's force (the friction load stays the normal
    /// part's); JKR computes the whole normal response itself and skips the normal part.
    #[inline(always)]
    pub fn response(
        &self,
        normal: &NormalModel,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse {
        match self {
            CohesionModel::None => normal.response(k, p, h),
            CohesionModel::Linear(c) => {
                let mut n = normal.response(k, p, h);
                c.apply(k, p, &mut n);
                n
            }
            CohesionModel::Jkr(j) => j.response(k, p, h),
        }
    }

    /// Potential energy of the cohesive force alone (J, ≤ 0) at overlap `delta`; JKR's energy
    /// includes its elastic part, see [`JkrCohesion::energy`].
    pub fn energy(&self, delta: f64, r_eff: f64, p: &PairParams) -> f64 {
        match self {
            CohesionModel::None | CohesionModel::Jkr(_) => 0.0,
            CohesionModel::Linear(c) => p.cohesion_scale * c.energy(delta, r_eff),
        }
    }

    /// Range checks of the part's parameters.
    pub fn validate(&self) -> Result<(), LawError> {
        match self {
            CohesionModel::None => Ok(()),
            CohesionModel::Linear(c) => c.validate(),
            CohesionModel::Jkr(j) => j.validate(),
        }
    }
}

/// Which contact-area rule linear cohesion uses (EDEM's V1/V2 differ only there; their r_c²
/// formulas are not readable in the EDEM help, reference §5, so these are reconstructions).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum CohesionArea {
    /// A = 2π R* δ: the sphere–sphere (and sphere–plane) intersection-circle area to first
    /// order in δ/R, i.e. LIGGGHTS `sjkr` (exact area, see [`intersection_area`]) up to
    /// O(δ²). The exact form needs both radii, which the kinematics do not carry; the relative
    /// error is ≈ δ/(8R*) for equal spheres (0.25 % at δ = 1 % R) and δ/(2R) against a plane.
    #[default]
    V2,
    /// A = 8π R* δ = 4× V2: reproduces EDEM's "V2 = ¼ V1 for a monodisperse pair" exactly.
    /// EDEM's "V2 = ½ V1 against geometry" is *not* reproduced (this rule gives 4× there, so
    /// V1 adhesion to a tool is twice EDEM's), because the law sees only R*, not which partner
    /// is a wall; use V2 when soil–tool adhesion matters.
    V1,
}

impl CohesionArea {
    /// dA/dδ / R*: the constant c of A = c R* δ.
    #[inline(always)]
    pub fn factor(self) -> f64 {
        match self {
            CohesionArea::V2 => 2.0 * PI,
            CohesionArea::V1 => 8.0 * PI,
        }
    }

    /// Contact area (m²) at overlap `delta` (0 when apart).
    #[inline(always)]
    pub fn area(self, delta: f64, r_eff: f64) -> f64 {
        self.factor() * r_eff * delta.max(0.0)
    }
}

/// Exact area (m²) of the intersection circle of two spheres of radii `r_i`, `r_j` at overlap
/// `delta` (LIGGGHTS `sjkr`); `r_j = f64::INFINITY` gives the sphere–plane value π δ (2R − δ).
pub fn intersection_area(r_i: f64, r_j: f64, delta: f64) -> f64 {
    if delta <= 0.0 {
        return 0.0;
    }
    if r_j.is_infinite() {
        return PI * delta * (2.0 * r_i - delta);
    }
    let s = r_i + r_j;
    let d = s - delta;
    PI * delta * (2.0 * r_i - delta) * (2.0 * r_j - delta) * (2.0 * s - delta) / (4.0 * d * d)
}

/// Linear cohesion F = −k A (attractive) with k the cohesion energy density, only while the
/// particles overlap (no force across a gap). The friction and rolling limits keep the
/// normal part's repulsive load.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinearCohesion {
    /// Cohesion energy density k, J/m³.
    pub energy_density: f64,
    /// Area rule (default V2).
    #[serde(default)]
    pub area: CohesionArea,
}

impl LinearCohesion {
    /// Adds −k·A (k scaled by the pair's cohesion scale) to the force and −k·dA/dδ to the tangent stiffness.
    #[inline(always)]
    pub fn apply(&self, k: &ContactKinematics, p: &PairParams, n: &mut NormalResponse) {
        if k.overlap > 0.0 {
            let density = self.energy_density * p.cohesion_scale;
            n.force -= density * self.area.area(k.overlap, k.r_eff);
            n.stiffness -= density * self.area.factor() * k.r_eff;
        }
    }

    /// Cohesive force magnitude k·A (N) at overlap `delta`.
    pub fn force(&self, delta: f64, r_eff: f64) -> f64 {
        self.energy_density * self.area.area(delta, r_eff)
    }

    /// Potential −½ k c R* δ² (J) of the cohesive force.
    pub fn energy(&self, delta: f64, r_eff: f64) -> f64 {
        let d = delta.max(0.0);
        -0.5 * self.energy_density * self.area.factor() * r_eff * d * d
    }

    /// Range check.
    pub fn validate(&self) -> Result<(), LawError> {
        if !(self.energy_density.is_finite() && self.energy_density >= 0.0) {
            return Err(LawError(format!(
                "linear cohesion energy_density = {} must be >= 0 J/m³",
                self.energy_density
            )));
        }
        Ok(())
    }
}

//! Contact laws composed from independent parts, as in LIGGGHTS and MercuryDPM.
//!
//! A [`ContactLaw`] is a normal part, a tangential part, a rolling part and a cohesion part
//! (bonds are separate elements, see `crate::bond`). Each part is a small struct in its own
//! module; adding a law means adding a part and one enum variant, nothing else changes. Parts
//! communicate through [`ContactKinematics`] (the geometry and relative motion, read-only),
//! [`NormalResponse`] (what the normal and cohesion parts tell the others: force, friction load,
//! stiffness, contact radius) and [`ContactHistory`] (the per-contact state each part owns a
//! slice of).
//!
//! Composition of the cohesion part with the normal part (see [`CohesionModel`]):
//! - linear cohesion *adds* an attractive force −k·A to the normal part's force; the friction
//!   and rolling limits keep using the normal part's repulsive load, so cohesion never lowers
//!   friction (the repulsive force already carries the cohesive pull);
//! - JKR *replaces* the Hertz normal force by the JKR curve (EDEM "Hertz–Mindlin with JKR"); the
//!   normal part is not evaluated then, and [`ContactLaw::validate`] requires it to be Hertz.
//!
//! Sign conventions: `normal` points from the partner (particle j or the wall) towards particle
//! i; forces and torques are those acting on i. The relative velocity is that of i's surface
//! relative to j's at the contact point (Chung & Ooi test 7 checks this sign).

pub mod cohesion;
pub mod hysteretic;
pub mod jkr;
pub mod normal;
pub mod rolling;
pub mod scaling;
pub mod tangential;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub use cohesion::{CohesionArea, CohesionModel, LinearCohesion};
pub use hysteretic::HystereticNormal;
pub use jkr::{JkrCohesion, JkrFrictionLoad};
pub use normal::{HertzNormal, NormalModel};
pub use rolling::{ConstantTorqueRolling, ElasticPlasticRolling, RollingModel};
pub use tangential::{MindlinTangential, TangentialForm, TangentialModel};

use crate::material::PairParams;

type Vec3 = Vector3<f64>;

/// Geometry and relative motion at one contact.
#[derive(Clone, Copy, Debug)]
pub struct ContactKinematics {
    /// Unit normal from the partner towards particle i.
    pub normal: Vec3,
    /// Overlap δ_n (positive when the surfaces interpenetrate).
    pub overlap: f64,
    /// Effective radius R*.
    pub r_eff: f64,
    /// Effective mass m*.
    pub m_eff: f64,
    /// Normal relative velocity v_rel · n (negative while approaching).
    pub vn: f64,
    /// Tangential relative velocity at the contact point.
    pub vt: Vec3,
    /// Relative angular velocity ω_i − ω_j.
    pub omega_rel: Vec3,
}

/// Per-contact state; each part owns its fields. Zero means "fresh contact".
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactHistory {
    /// Tangential part: shear displacement (total form) or elastic force (incremental form).
    pub tangential: Vec3,
    /// Tangential part: stiffness of the previous step (incremental form rescaling).
    pub tangential_stiffness: f64,
    /// Rolling part: accumulated spring torque.
    pub rolling: Vec3,
    /// Normal part state: hysteretic [δ_max, δ0], or JKR [contact radius a] (warm start).
    pub normal: [f64; 2],
    /// Steps this contact has lasted.
    pub steps: u32,
}

impl ContactHistory {
    /// The state as seen from the other body (i and j swapped): vectors change sign.
    pub fn swapped(&self) -> Self {
        Self {
            tangential: -self.tangential,
            rolling: -self.rolling,
            ..*self
        }
    }
}

/// What the normal part hands to the other parts.
#[derive(Clone, Copy, Debug, Default)]
pub struct NormalResponse {
    /// Total normal force on i along `normal` (positive = repulsive).
    pub force: f64,
    /// Normal load the friction and rolling limits use (|F_n| of the repulsive force).
    pub load: f64,
    /// Tangent normal stiffness S_n = dF/dδ (N/m).
    pub stiffness: f64,
    /// Contact radius used by the Mindlin stiffness: √(R* δ_n) for Hertz, a for JKR.
    pub contact_radius: f64,
    /// Tangential stiffness (N/m) imposed by the normal part (hysteretic `stiffness_factor`);
    /// `None` lets the tangential and rolling parts use Mindlin's 8 G* `contact_radius`.
    pub tangential_stiffness: Option<f64>,
}

impl NormalResponse {
    /// Tangential spring stiffness S_t (N/m): the normal part's suggestion if it made one,
    /// else Mindlin's 8 G* a.
    #[inline(always)]
    pub fn shear_stiffness(&self, p: &PairParams) -> f64 {
        match self.tangential_stiffness {
            Some(st) => st,
            None => 8.0 * p.shear_eff * self.contact_radius,
        }
    }
}

/// Force and torques produced by a contact law.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactForce {
    /// Normal force magnitude along the normal (positive repulsive).
    pub normal: f64,
    /// Tangential force on i.
    pub tangential: Vec3,
    /// Rolling-resistance torque on i (−this on j).
    pub rolling_torque: Vec3,
}

/// A complete contact law: one part of each kind.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ContactLaw {
    /// Normal part.
    pub normal: NormalModel,
    /// Tangential part.
    #[serde(default)]
    pub tangential: TangentialModel,
    /// Rolling part.
    #[serde(default)]
    pub rolling: RollingModel,
    /// Cohesion part (default none: older scene files stay valid).
    #[serde(default)]
    pub cohesion: CohesionModel,
}

impl Default for ContactLaw {
    fn default() -> Self {
        Self {
            normal: NormalModel::Hertz(HertzNormal { clipped: false }),
            tangential: TangentialModel::default(),
            rolling: RollingModel::None,
            cohesion: CohesionModel::None,
        }
    }
}

/// A contact law whose parts do not fit together or whose parameters are out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("contact law: {0}")]
pub struct LawError(pub String);

impl ContactLaw {
    /// Hertz–Mindlin with LIGGGHTS' shear-displacement history and epsd2 rolling: the law of
    /// the `bench-case.md` benchmark.
    pub fn liggghts_bench(rolling: RollingModel) -> Self {
        Self {
            normal: NormalModel::Hertz(HertzNormal { clipped: false }),
            tangential: TangentialModel::Mindlin(MindlinTangential {
                form: TangentialForm::Total,
            }),
            rolling,
            cohesion: CohesionModel::None,
        }
    }

    /// Checks that the parts fit together and their own parameters are in range (call once
    /// when a scene is built; the hot path assumes a valid law).
    pub fn validate(&self) -> Result<(), LawError> {
        self.normal.validate()?;
        self.cohesion.validate()?;
        if matches!(self.cohesion, CohesionModel::Jkr(_))
            && !matches!(self.normal, NormalModel::Hertz(_))
        {
            return Err(LawError(
                "JKR cohesion replaces the Hertz normal force: use normal = { model = \"hertz\" } \
                 with cohesion = { model = \"jkr\", ... }"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Checks the pair constants this law needs (e.g. the hysteretic part needs a yield
    /// strength); call for every material pair that can meet.
    pub fn validate_pair(&self, p: &PairParams) -> Result<(), LawError> {
        self.normal.validate_pair(p)
    }

    /// Whether a pair at this overlap (negative = gap) interacts, and so keeps its history.
    /// Parts that pull across a gap (JKR) keep an established contact alive until their cut-off.
    #[inline(always)]
    pub fn is_active(
        &self,
        overlap: f64,
        history: &ContactHistory,
        p: &PairParams,
        r_eff: f64,
    ) -> bool {
        match &self.cohesion {
            CohesionModel::Jkr(j) => j.is_active(overlap, history, p, r_eff),
            _ => overlap > 0.0,
        }
    }

    /// True if some part can act while the surfaces are apart (the engine then evaluates
    /// near-touching pairs instead of skipping them).
    #[inline(always)]
    pub fn acts_at_gap(&self) -> bool {
        matches!(self.cohesion, CohesionModel::Jkr(_))
    }

    /// Largest gap (m) across which an established contact can still act for these pair
    /// parameters and effective radius; the neighbour cut-off grows by it. The gap grows with
    /// R*, so pass the largest effective radius (for walls R* is the particle radius).
    pub fn max_gap(&self, p: &PairParams, r_eff: f64) -> f64 {
        match &self.cohesion {
            CohesionModel::Jkr(j) => j.max_gap(p, r_eff),
            _ => 0.0,
        }
    }

    /// Stability bound on the time step (s) that the normal part adds to the Rayleigh step
    /// for a contact of effective radius `r_eff` and mass `m_eff`: 0.2·2π √(m*/K) for a
    /// linear spring of stiffest branch K (hysteretic K2); infinite for Hertz and JKR, whose
    /// step the Rayleigh estimate already covers.
    pub fn critical_time_step(&self, p: &PairParams, r_eff: f64, m_eff: f64) -> f64 {
        self.normal.critical_time_step(p, r_eff, m_eff)
    }

    /// Evaluates all parts for one active contact, updating its history.
    #[inline(always)]
    pub fn evaluate(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
        dt: f64,
    ) -> ContactForce {
        let n = self.cohesion.response(&self.normal, k, p, h);
        let tangential = self.tangential.force(k, p, &n, h, dt);
        let rolling_torque = self.rolling.torque(k, p, &n, h, dt);
        h.steps = h.steps.saturating_add(1);
        ContactForce {
            normal: n.force,
            tangential,
            rolling_torque,
        }
    }

    /// Elastic energy stored in the normal spring at this overlap (energy checks).
    pub fn normal_energy(&self, k: &ContactKinematics, p: &PairParams) -> f64 {
        self.normal.elastic_energy(k.overlap, k.r_eff, p)
    }

    /// Potential energy of the normal interaction (J), zero for separated surfaces:
    /// recoverable spring energy (history-aware for the hysteretic part) plus the cohesion
    /// potential (negative). Its derivative in the overlap is the elastic normal force.
    pub fn potential_energy(
        &self,
        overlap: f64,
        r_eff: f64,
        p: &PairParams,
        h: &ContactHistory,
    ) -> f64 {
        match &self.cohesion {
            CohesionModel::Jkr(j) => j.energy(overlap, r_eff, p, h),
            c => self.normal.stored_energy(overlap, r_eff, p, h) + c.energy(overlap, r_eff),
        }
    }
}

/// Removes the component of `v` along the unit vector `n`.
#[inline]
pub(crate) fn tangential_part(v: Vec3, n: Vec3) -> Vec3 {
    v - n * v.dot(&n)
}

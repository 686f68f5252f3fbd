//! Contact laws composed from independent parts, as in LIGGGHTS and MercuryDPM.
//!
//! A [`ContactLaw`] is a normal part, a tangential part and a rolling part (later issues add
//! cohesion and bonds as further parts). Each part is a small struct in its own module; adding a
//! law means adding a part and one enum variant, nothing else changes. Parts communicate through
//! [`ContactKinematics`] (the geometry and relative motion, read-only), [`NormalResponse`] (what
//! the normal part tells the others: force and stiffness) and [`ContactHistory`] (the per-contact
//! state each part owns a slice of).
//!
//! Sign conventions: `normal` points from the partner (particle j or the wall) towards particle
//! i; forces and torques are those acting on i. The relative velocity is that of i's surface
//! relative to j's at the contact point (Chung & Ooi test 7 checks this sign).

pub mod normal;
pub mod rolling;
pub mod tangential;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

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
    /// Normal part state (e.g. hysteretic maximum overlap and residual overlap).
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
    /// sqrt(R* δ_n): Hertz/Mindlin contact radius used by the tangential stiffness.
    pub contact_radius: f64,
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
}

impl Default for ContactLaw {
    fn default() -> Self {
        Self {
            normal: NormalModel::Hertz(HertzNormal { clipped: false }),
            tangential: TangentialModel::default(),
            rolling: RollingModel::None,
        }
    }
}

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
        }
    }

    /// Whether a pair at this overlap (negative = gap) interacts, and so keeps its history.
    /// Parts that pull across a gap (JKR) keep an established contact alive until their cut-off.
    #[inline(always)]
    pub fn is_active(
        &self,
        overlap: f64,
        _history: &ContactHistory,
        _p: &PairParams,
        _r_eff: f64,
    ) -> bool {
        overlap > 0.0
    }

    /// True if some part can act while the surfaces are apart (the engine then evaluates
    /// near-touching pairs instead of skipping them).
    #[inline(always)]
    pub fn acts_at_gap(&self) -> bool {
        false
    }

    /// Largest gap (m) across which an established contact can still act for these pair
    /// parameters and effective radius; the neighbour cut-off grows by it.
    pub fn max_gap(&self, _p: &PairParams, _r_eff: f64) -> f64 {
        0.0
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
        let n = self.normal.response(k, p, h);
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
}

/// Removes the component of `v` along the unit vector `n`.
#[inline]
pub(crate) fn tangential_part(v: Vec3, n: Vec3) -> Vec3 {
    v - n * v.dot(&n)
}

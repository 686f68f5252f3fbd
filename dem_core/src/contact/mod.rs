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
//!
//! Hot loops do not match on the law's enums per contact: `ContactLaw::dispatch` resolves
//! the law once into a `Kernel` of concrete part types (the generic kernel, which dispatches
//! per call, covers uncommon combinations), and the benchmark's Hertz–Mindlin laws and the
//! clay's law also have a SIMD form on several contacts at a time (`lanes`: two or four).
//! All forms perform the same floating-point operations,
//! so a law gives the same bits whichever form runs it.

pub mod cohesion;
pub mod hysteretic;
pub mod jkr;
pub(crate) mod lanes;
pub mod normal;
pub mod rolling;
pub mod scaling;
pub mod tangential;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub use cohesion::{CohesionArea, CohesionModel, LinearCohesion};
pub use hysteretic::HystereticNormal;
pub use jkr::{JkrCohesion, JkrFrictionLoad};
pub(crate) use lanes::LaneLaw;
pub use normal::{HertzNormal, NormalModel};
pub(crate) use rolling::NoRolling;
pub use rolling::{ConstantTorqueRolling, ElasticPlasticRolling, RollingModel};
pub(crate) use tangential::{MindlinIncremental, MindlinTotal};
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
        self.generic_kernel().evaluate(k, p, h, dt)
    }

    /// This law as a kernel that dispatches on every part at every call.
    #[inline(always)]
    pub(crate) fn generic_kernel(&self) -> Kernel<DynNormal, TangentialModel, RollingModel> {
        Kernel {
            normal: DynNormal {
                normal: self.normal,
                cohesion: self.cohesion,
            },
            tangential: self.tangential,
            rolling: self.rolling,
        }
    }

    /// Calls `user` with this law resolved to concrete parts, so that a hot loop over contacts
    /// is compiled once per combination without a branch on the law inside it. The common
    /// combinations (the benchmark's Hertz–Mindlin laws, the clay and sandy-loam sets) get
    /// their own instance; any other law runs the generic kernel. Both compute exactly the
    /// same floating-point operations (`kernel_tests` checks bit equality).
    pub(crate) fn dispatch<U: KernelUser>(&self, user: U) -> U::Output {
        use TangentialForm::{Incremental, Total};
        let mindlin = |f: TangentialForm| TangentialModel::Mindlin(MindlinTangential { form: f });
        match (self.normal, self.cohesion) {
            (NormalModel::Hertz(hz), CohesionModel::None) => {
                match (self.tangential, self.rolling) {
                    (t, r) if t == mindlin(Total) => match r {
                        RollingModel::None => {
                            user.run_lanes(Kernel::new(hz, MindlinTotal, NoRolling))
                        }
                        RollingModel::ConstantTorque(c) => {
                            user.run_lanes(Kernel::new(hz, MindlinTotal, c))
                        }
                        RollingModel::ElasticPlastic(e) => {
                            user.run_lanes(Kernel::new(hz, MindlinTotal, e))
                        }
                    },
                    (t, r) if t == mindlin(Incremental) => match r {
                        RollingModel::None => {
                            user.run(Kernel::new(hz, MindlinIncremental, NoRolling))
                        }
                        RollingModel::ConstantTorque(c) => {
                            user.run(Kernel::new(hz, MindlinIncremental, c))
                        }
                        RollingModel::ElasticPlastic(e) => {
                            user.run(Kernel::new(hz, MindlinIncremental, e))
                        }
                    },
                    _ => user.run(self.generic_kernel()),
                }
            }
            (NormalModel::Hysteretic(hy), CohesionModel::Linear(c))
                if self.tangential == mindlin(Incremental)
                    && matches!(self.rolling, RollingModel::ElasticPlastic(_)) =>
            {
                user.run_lanes(Kernel::new(
                    HystereticLinear(hy, c),
                    MindlinIncremental,
                    ElasticPlasticRolling {},
                ))
            }
            (NormalModel::Hertz(_), CohesionModel::Jkr(j))
                if self.tangential == mindlin(Incremental)
                    && matches!(self.rolling, RollingModel::ElasticPlastic(_)) =>
            {
                user.run(Kernel::new(
                    JkrNormal(j),
                    MindlinIncremental,
                    ElasticPlasticRolling {},
                ))
            }
            _ => user.run(self.generic_kernel()),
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
            c => self.normal.stored_energy(overlap, r_eff, p, h) + c.energy(overlap, r_eff, p),
        }
    }
}

/// The normal side of a law resolved for a contact loop: the normal part together with the
/// cohesion part (see [`CohesionModel::response`] for how they combine).
pub(crate) trait NormalSide: Copy + Send + Sync {
    /// Whether it reads or writes `ContactHistory::normal`.
    const STATE: bool;
    /// See [`ContactLaw::acts_at_gap`].
    fn acts_at_gap(&self) -> bool;
    /// See [`ContactLaw::is_active`].
    fn is_active(&self, overlap: f64, h: &ContactHistory, p: &PairParams, r_eff: f64) -> bool;
    /// The combined normal response.
    fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse;
}

/// A tangential part resolved for a contact loop.
pub(crate) trait TangentialSide: Copy + Send + Sync {
    /// Whether it reads or writes `ContactHistory::tangential`.
    const SPRING: bool;
    /// Whether it reads or writes `ContactHistory::tangential_stiffness`.
    const STIFFNESS: bool;
    /// Tangential force on i; updates the history.
    fn force(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vec3;
}

/// A rolling part resolved for a contact loop.
pub(crate) trait RollingSide: Copy + Send + Sync {
    /// Whether it reads or writes `ContactHistory::rolling`.
    const SPRING: bool;
    /// Rolling torque on i; updates the history.
    fn torque(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        n: &NormalResponse,
        h: &mut ContactHistory,
        dt: f64,
    ) -> Vec3;
}

/// A contact law with each part a concrete type (or the dispatching enum, for the generic
/// kernel): what hot loops evaluate.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Kernel<N, T, R> {
    normal: N,
    tangential: T,
    rolling: R,
}

impl<N: NormalSide, T: TangentialSide, R: RollingSide> Kernel<N, T, R> {
    fn new(normal: N, tangential: T, rolling: R) -> Self {
        Self {
            normal,
            tangential,
            rolling,
        }
    }

    /// See [`ContactLaw::acts_at_gap`].
    #[inline(always)]
    pub fn acts_at_gap(&self) -> bool {
        self.normal.acts_at_gap()
    }

    /// History of contact `k` as the parts see it: the fields no part of this kernel uses are
    /// not read (they are zero), so a contact loop streams only the columns it needs.
    #[inline(always)]
    pub fn load(&self, c: &HistorySlice, k: usize) -> ContactHistory {
        ContactHistory {
            tangential: if T::SPRING {
                c.tangential[k]
            } else {
                Vec3::zeros()
            },
            tangential_stiffness: if T::STIFFNESS {
                c.tangential_stiffness[k]
            } else {
                0.0
            },
            rolling: if R::SPRING {
                c.rolling[k]
            } else {
                Vec3::zeros()
            },
            normal: if N::STATE { c.normal[k] } else { [0.0; 2] },
            steps: c.steps[k],
        }
    }

    /// Writes back the fields this kernel's parts use (see [`Kernel::load`]).
    #[inline(always)]
    pub fn store(&self, c: &mut HistorySlice, k: usize, h: &ContactHistory) {
        if T::SPRING {
            c.tangential[k] = h.tangential;
        }
        if T::STIFFNESS {
            c.tangential_stiffness[k] = h.tangential_stiffness;
        }
        if R::SPRING {
            c.rolling[k] = h.rolling;
        }
        if N::STATE {
            c.normal[k] = h.normal;
        }
        c.steps[k] = h.steps;
    }

    /// See [`ContactLaw::is_active`].
    #[inline(always)]
    pub fn is_active(&self, overlap: f64, h: &ContactHistory, p: &PairParams, r_eff: f64) -> bool {
        self.normal.is_active(overlap, h, p, r_eff)
    }

    /// See [`ContactLaw::evaluate`].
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
}

/// Contact histories stored field by field (structure of arrays), so that a loop whose law
/// uses only some fields streams only those.
#[derive(Clone, Debug, Default)]
pub(crate) struct HistoryColumns {
    tangential: Vec<Vec3>,
    tangential_stiffness: Vec<f64>,
    rolling: Vec<Vec3>,
    normal: Vec<[f64; 2]>,
    steps: Vec<u32>,
}

impl HistoryColumns {
    /// New columns whose entry k is entry `from[k].0` of these (its vectors negated, i.e.
    /// seen from the other body, where `from[k].1`), or a fresh history for `u32::MAX`.
    /// Built column by column in parallel.
    pub fn gather(&self, from: &[(u32, bool)]) -> Self {
        use rayon::prelude::*;
        fn column<T: Copy + Send + Sync>(
            src: &[T],
            from: &[(u32, bool)],
            fresh: T,
            flip: impl Fn(T) -> T + Sync,
        ) -> Vec<T> {
            from.par_iter()
                .with_min_len(4096)
                .map(|&(k, swap)| match (k, swap) {
                    (u32::MAX, _) => fresh,
                    (k, false) => src[k as usize],
                    (k, true) => flip(src[k as usize]),
                })
                .collect()
        }
        let neg = |v: Vec3| -v;
        let ((tangential, rolling), ((tangential_stiffness, normal), steps)) = rayon::join(
            || {
                rayon::join(
                    || column(&self.tangential, from, Vec3::zeros(), neg),
                    || column(&self.rolling, from, Vec3::zeros(), neg),
                )
            },
            || {
                rayon::join(
                    || {
                        rayon::join(
                            || column(&self.tangential_stiffness, from, 0.0, |x| x),
                            || column(&self.normal, from, [0.0; 2], |x| x),
                        )
                    },
                    || column(&self.steps, from, 0, |x| x),
                )
            },
        );
        Self {
            tangential,
            tangential_stiffness,
            rolling,
            normal,
            steps,
        }
    }

    /// Appends one.
    pub fn push(&mut self, h: ContactHistory) {
        self.tangential.push(h.tangential);
        self.tangential_stiffness.push(h.tangential_stiffness);
        self.rolling.push(h.rolling);
        self.normal.push(h.normal);
        self.steps.push(h.steps);
    }

    /// History `k`, every field.
    pub fn get(&self, k: usize) -> ContactHistory {
        ContactHistory {
            tangential: self.tangential[k],
            tangential_stiffness: self.tangential_stiffness[k],
            rolling: self.rolling[k],
            normal: self.normal[k],
            steps: self.steps[k],
        }
    }

    /// Steps contact `k` has lasted (0: not touching).
    #[inline(always)]
    pub fn steps(&self, k: usize) -> u32 {
        self.steps[k]
    }

    /// A mutable view of all of them.
    pub fn slice_mut(&mut self) -> HistorySlice<'_> {
        HistorySlice {
            tangential: &mut self.tangential,
            tangential_stiffness: &mut self.tangential_stiffness,
            rolling: &mut self.rolling,
            normal: &mut self.normal,
            steps: &mut self.steps,
        }
    }
}

/// A mutable range of [`HistoryColumns`].
#[derive(Debug)]
pub(crate) struct HistorySlice<'a> {
    tangential: &'a mut [Vec3],
    tangential_stiffness: &'a mut [f64],
    rolling: &'a mut [Vec3],
    normal: &'a mut [[f64; 2]],
    steps: &'a mut [u32],
}

impl<'a> HistorySlice<'a> {
    /// Splits off the first `mid` histories (like `slice::split_at_mut`).
    pub fn split_at(self, mid: usize) -> (HistorySlice<'a>, HistorySlice<'a>) {
        let (t0, t1) = self.tangential.split_at_mut(mid);
        let (s0, s1) = self.tangential_stiffness.split_at_mut(mid);
        let (r0, r1) = self.rolling.split_at_mut(mid);
        let (n0, n1) = self.normal.split_at_mut(mid);
        let (c0, c1) = self.steps.split_at_mut(mid);
        (
            HistorySlice {
                tangential: t0,
                tangential_stiffness: s0,
                rolling: r0,
                normal: n0,
                steps: c0,
            },
            HistorySlice {
                tangential: t1,
                tangential_stiffness: s1,
                rolling: r1,
                normal: n1,
                steps: c1,
            },
        )
    }

    /// The first `m` histories, every column cut to the same visible length (lets the
    /// compiler check an index once for all columns).
    #[inline(always)]
    pub fn trimmed(self, m: usize) -> Self {
        HistorySlice {
            tangential: &mut self.tangential[..m],
            tangential_stiffness: &mut self.tangential_stiffness[..m],
            rolling: &mut self.rolling[..m],
            normal: &mut self.normal[..m],
            steps: &mut self.steps[..m],
        }
    }

    /// Steps contact `k` has lasted (0: not touching).
    #[inline(always)]
    pub fn steps(&self, k: usize) -> u32 {
        self.steps[k]
    }

    /// Tangential spring of contact `k`.
    #[inline(always)]
    pub fn tangential(&self, k: usize) -> Vec3 {
        self.tangential[k]
    }

    /// Rolling spring of contact `k`.
    #[inline(always)]
    pub fn rolling(&self, k: usize) -> Vec3 {
        self.rolling[k]
    }

    /// Tangential stiffness of the last step of contact `k`.
    #[inline(always)]
    pub fn tangential_stiffness(&self, k: usize) -> f64 {
        self.tangential_stiffness[k]
    }

    /// Normal part state of contact `k`.
    #[inline(always)]
    pub fn normal(&self, k: usize) -> [f64; 2] {
        self.normal[k]
    }

    /// Sets the tangential stiffness of contact `k`.
    #[inline(always)]
    pub fn set_tangential_stiffness(&mut self, k: usize, v: f64) {
        self.tangential_stiffness[k] = v;
    }

    /// Sets the normal part state of contact `k`.
    #[inline(always)]
    pub fn set_normal(&mut self, k: usize, v: [f64; 2]) {
        self.normal[k] = v;
    }

    /// Sets the tangential spring of contact `k`.
    #[inline(always)]
    pub fn set_tangential(&mut self, k: usize, v: Vec3) {
        self.tangential[k] = v;
    }

    /// Sets the rolling spring of contact `k`.
    #[inline(always)]
    pub fn set_rolling(&mut self, k: usize, v: Vec3) {
        self.rolling[k] = v;
    }

    /// Counts one more step of contact `k` (as [`Kernel::evaluate`] does).
    #[inline(always)]
    pub fn count_step(&mut self, k: usize) {
        self.steps[k] = self.steps[k].saturating_add(1);
    }

    /// Resets contact `k` to a fresh history (every field, whatever the law uses).
    #[inline]
    pub fn reset(&mut self, k: usize) {
        self.tangential[k] = Vec3::zeros();
        self.tangential_stiffness[k] = 0.0;
        self.rolling[k] = Vec3::zeros();
        self.normal[k] = [0.0; 2];
        self.steps[k] = 0;
    }
}

/// Receives a law resolved to a [`Kernel`] (see [`ContactLaw::dispatch`]).
pub(crate) trait KernelUser {
    /// What the user returns.
    type Output;
    /// Runs with the resolved kernel.
    fn run<N: NormalSide, T: TangentialSide, R: RollingSide>(
        self,
        kernel: Kernel<N, T, R>,
    ) -> Self::Output;

    /// Runs with a kernel that also has a form on several contacts ([`LaneLaw`]); by default as
    /// [`KernelUser::run`] on its scalar form.
    fn run_lanes<L: LaneLaw>(self, kernel: L) -> Self::Output
    where
        Self: Sized,
    {
        self.run(kernel.scalar())
    }
}

/// Normal side that dispatches on the normal and cohesion enums at each call.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DynNormal {
    normal: NormalModel,
    cohesion: CohesionModel,
}

impl NormalSide for DynNormal {
    const STATE: bool = true;
    #[inline(always)]
    fn acts_at_gap(&self) -> bool {
        matches!(self.cohesion, CohesionModel::Jkr(_))
    }
    #[inline(always)]
    fn is_active(&self, overlap: f64, h: &ContactHistory, p: &PairParams, r_eff: f64) -> bool {
        match &self.cohesion {
            CohesionModel::Jkr(j) => j.is_active(overlap, h, p, r_eff),
            _ => overlap > 0.0,
        }
    }
    #[inline(always)]
    fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse {
        self.cohesion.response(&self.normal, k, p, h)
    }
}

impl NormalSide for HertzNormal {
    const STATE: bool = false;
    #[inline(always)]
    fn acts_at_gap(&self) -> bool {
        false
    }
    #[inline(always)]
    fn is_active(&self, overlap: f64, _: &ContactHistory, _: &PairParams, _: f64) -> bool {
        overlap > 0.0
    }
    #[inline(always)]
    fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse {
        HertzNormal::response(self, k, p, h)
    }
}

/// Hysteretic normal part with linear cohesion (the clay set).
#[derive(Clone, Copy, Debug)]
pub(crate) struct HystereticLinear(HystereticNormal, LinearCohesion);

impl NormalSide for HystereticLinear {
    const STATE: bool = true;
    #[inline(always)]
    fn acts_at_gap(&self) -> bool {
        false
    }
    #[inline(always)]
    fn is_active(&self, overlap: f64, _: &ContactHistory, _: &PairParams, _: f64) -> bool {
        overlap > 0.0
    }
    #[inline(always)]
    fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse {
        let mut n = self.0.response(k, p, h);
        self.1.apply(k, p, &mut n);
        n
    }
}

/// JKR in place of the Hertz normal part (the sandy-loam set).
#[derive(Clone, Copy, Debug)]
pub(crate) struct JkrNormal(JkrCohesion);

impl NormalSide for JkrNormal {
    const STATE: bool = true;
    #[inline(always)]
    fn acts_at_gap(&self) -> bool {
        true
    }
    #[inline(always)]
    fn is_active(&self, overlap: f64, h: &ContactHistory, p: &PairParams, r_eff: f64) -> bool {
        self.0.is_active(overlap, h, p, r_eff)
    }
    #[inline(always)]
    fn response(
        &self,
        k: &ContactKinematics,
        p: &PairParams,
        h: &mut ContactHistory,
    ) -> NormalResponse {
        self.0.response(k, p, h)
    }
}

/// Removes the component of `v` along the unit vector `n`.
#[inline]
pub(crate) fn tangential_part(v: Vec3, n: Vec3) -> Vec3 {
    v - n * v.dot(&n)
}

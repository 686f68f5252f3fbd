//! The simulation: state, neighbour bookkeeping and the velocity-Verlet step.
//!
//! # Determinism
//! Results are bit-for-bit identical for any number of rayon threads, given the same input.
//! Every parallel loop writes to its own slot (a pair's partner share, a particle's force),
//! and every sum over contacts runs sequentially in an order fixed by the particle order and
//! the pair list, never by thread scheduling. Only order-independent reductions (maximum,
//! integer counts) are reduced across threads. Changing the input order, the skin, or the
//! build (compiler, CPU with other FMA behaviour) may change the last bits.
//!
//! # Step layout (for speed)
//! [`Simulation::step`] is four parallel passes: the half kick and drift; the wall
//! contacts; the pair contacts; the per-particle sums with the closing half kick, next to
//! the walls' loads. The pair pass runs the contact law resolved once per step to concrete parts
//! (`ContactLaw::dispatch`), and for the Hertz–Mindlin laws of the benchmark and the clay's
//! hysteretic law several contacts at a time in SIMD lanes (`contact::lanes`, same
//! operations, same bits). Each pair's owner
//! (its lower index) sums its force in place; the partner's share goes to a slot in the
//! partner's order, so the sum pass reads it contiguously. Pair histories are stored field
//! by field and a law streams only the fields it uses. The lane pass takes every candidate
//! pair into its batch without a branch (keeping those within touching distance or touching
//! in the last step) and computes the kinematics' square roots and divisions on all lanes at
//! once: two (SSE2), or four on x86-64 CPUs with AVX2, where the pair and sum passes run a
//! copy compiled for AVX2. The same operations in 128- or 256-bit VEX form (no fused
//! multiply-adds) give the same bits on any x86-64 CPU.
//! [`Simulation::run_with`] (and `run`) take a one-pass step (without bonds, on one thread
//! or with at least 20,000 particles per thread; smaller beds fit in cache and share work
//! better in the two-pass form): the wall
//! contacts, then blocks of particles in parallel, each swept chunk by chunk: the chunk's
//! pair forces, then the sums, closing half kick, and the next step's opening half kick and
//! drift of every particle whose pairs are all done, while its data is in cache. A partner's
//! share goes to a small per-thread ring when the partner is summed within the block, so
//! most shares never reach memory; particles with a pair owned by another block (or far
//! back) are summed after all blocks. Positions and velocities are advanced in place, each
//! once no pair still to be computed reads it. Particles are ordered by cell with the
//! longest axis slowest, which keeps a particle's partners within a slab of about 10^3
//! particles. From 20,000 to 160,000 particles this holds the cost per particle-step where
//! a two-pass step loses a third to memory traffic.

use crate::bond::{BondForce, BondKinematics, BondState, ParallelBond};
use crate::contact::lanes::{Kin, Lane, MAX_LANES, V3};
use crate::contact::{
    ContactHistory, ContactKinematics, ContactLaw, HistoryColumns, HistorySlice, Kernel,
    KernelUser, LaneLaw, NormalSide, RollingSide, TangentialSide,
};
use crate::domain::{Domain, NO_SHIFT};
use crate::material::{MaterialError, MaterialTable};
use crate::mesh::MeshContact;
use crate::neighbor::{build_pairs, CellGrid, NeighborError};
use crate::particles::{ParticleInit, Particles};
use crate::timestep::{hertz_contact_time, rayleigh_time};
use crate::wall::{Wall, WallLoad, WallShape};
use nalgebra::Vector3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

type Vec3 = Vector3<f64>;

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeStep {
    /// A fraction of the Rayleigh time of the smallest particle (EDEM's auto step uses 0.2).
    RayleighFraction(f64),
    /// A fixed step, s.
    Fixed(f64),
}

impl Default for TimeStep {
    fn default() -> Self {
        TimeStep::RayleighFraction(0.2)
    }
}

/// Errors building or running a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Bad material data.
    #[error(transparent)]
    Material(#[from] MaterialError),
    /// Neighbour search failure.
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
    /// A particle refers to a material that does not exist.
    #[error(
        "particle {id} uses material index {material}, but only {count} materials are defined"
    )]
    UnknownMaterial {
        /// Particle id.
        id: u64,
        /// Material index.
        material: u16,
        /// Number of materials.
        count: usize,
    },
    /// A particle has a bad radius or state.
    #[error("particle {id}: {why}")]
    BadParticle {
        /// Particle id.
        id: u64,
        /// What is wrong.
        why: String,
    },
    /// Any other bad setting.
    #[error("{0}")]
    Config(String),
}

/// Counters of what the engine did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Full neighbour-list builds.
    pub rebuilds: u64,
    /// Wall-candidate rebuilds without a pair rebuild (a moving mesh).
    pub wall_rebuilds: u64,
    /// Contacts that ended after fewer than 10 steps.
    pub short_contacts: u64,
    /// Pair candidates in the current list.
    pub pair_candidates: usize,
    /// Pair contacts active in the last step.
    pub pair_contacts: usize,
    /// Wall contacts active in the last step.
    pub wall_contacts: usize,
}

/// What [`Simulation::run_with`] shows after each step: the time, the counters and the
/// walls, not the particles (their positions may already be a drift ahead).
#[derive(Debug)]
pub struct StepView<'a> {
    sim: &'a Simulation,
}

impl StepView<'_> {
    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.sim.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.sim.step
    }

    /// Load on wall `k` during the step.
    pub fn wall_load(&self, k: usize) -> WallLoad {
        self.sim.walls[k].load
    }

    /// Engine counters.
    pub fn stats(&self) -> Stats {
        self.sim.stats()
    }
}

/// Energy budget of the system.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// Translational kinetic energy, J.
    pub translational: f64,
    /// Rotational kinetic energy, J.
    pub rotational: f64,
    /// Gravitational potential energy relative to the origin, J.
    pub gravitational: f64,
    /// Elastic energy in normal springs, J.
    pub elastic: f64,
}

impl Energy {
    /// Sum of all terms.
    pub fn total(&self) -> f64 {
        self.translational + self.rotational + self.gravitational + self.elastic
    }
}

/// Builder of a [`Simulation`].
#[derive(Debug)]
pub struct SimulationBuilder {
    materials: MaterialTable,
    law: ContactLaw,
    domain: Domain,
    gravity: Vec3,
    particles: Vec<ParticleInit>,
    walls: Vec<Wall>,
    time_step: TimeStep,
    skin: Option<f64>,
    impact_velocity: Option<f64>,
    bond_params: Vec<ParallelBond>,
    bonds: Vec<(u64, u64, u16)>,
}

impl SimulationBuilder {
    /// Starts a simulation with these materials, law and box; gravity −9.81 m/s² along z.
    pub fn new(materials: MaterialTable, law: ContactLaw, domain: Domain) -> Self {
        Self {
            materials,
            law,
            domain,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            particles: Vec::new(),
            walls: Vec::new(),
            time_step: TimeStep::default(),
            skin: None,
            impact_velocity: None,
            bond_params: Vec::new(),
            bonds: Vec::new(),
        }
    }

    /// Bonds the given particle pairs (by id) with parallel bonds of these parameters.
    pub fn bonds(
        mut self,
        params: ParallelBond,
        pairs: impl IntoIterator<Item = (u64, u64)>,
    ) -> Self {
        let k = self.bond_params.len() as u16;
        self.bond_params.push(params);
        self.bonds.extend(pairs.into_iter().map(|(a, b)| (a, b, k)));
        self
    }

    /// Gravity vector, m/s².
    pub fn gravity(mut self, g: Vec3) -> Self {
        self.gravity = g;
        self
    }

    /// Adds particles.
    pub fn particles(mut self, p: impl IntoIterator<Item = ParticleInit>) -> Self {
        self.particles.extend(p);
        self
    }

    /// Adds a wall.
    pub fn wall(mut self, w: Wall) -> Self {
        self.walls.push(w);
        self
    }

    /// Time-step rule.
    pub fn time_step(mut self, t: TimeStep) -> Self {
        self.time_step = t;
        self
    }

    /// Verlet skin, m (default half the smallest radius).
    pub fn skin(mut self, s: f64) -> Self {
        self.skin = Some(s);
        self
    }

    /// Largest impact speed expected, m/s, for the contact-resolution check (default: from
    /// the initial velocities, the walls' speeds and a free fall across the box).
    pub fn impact_velocity(mut self, v: f64) -> Self {
        self.impact_velocity = Some(v);
        self
    }

    /// Validates everything and builds the first neighbour lists.
    pub fn build(self) -> Result<Simulation, SimError> {
        self.domain.validate().map_err(SimError::Config)?;
        let nmat = self.materials.len();
        let mut particles = Particles::default();
        for p in &self.particles {
            if p.material as usize >= nmat {
                return Err(SimError::UnknownMaterial {
                    id: p.id,
                    material: p.material,
                    count: nmat,
                });
            }
            if !(p.radius.is_finite() && p.radius > 0.0) {
                return Err(SimError::BadParticle {
                    id: p.id,
                    why: format!("radius {} must be a positive number of metres", p.radius),
                });
            }
            let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
            if !(finite(&p.pos) && finite(&p.vel) && finite(&p.omega)) {
                return Err(SimError::BadParticle {
                    id: p.id,
                    why: "position, velocity or spin is NaN or infinite".into(),
                });
            }
            let density = self.materials.materials()[p.material as usize].density;
            particles.push(*p, density);
        }
        for w in &self.walls {
            if w.material as usize >= nmat {
                return Err(SimError::Config(format!(
                    "wall '{}' uses material index {} but only {nmat} materials exist",
                    w.name, w.material
                )));
            }
            for m in 0..nmat as u16 {
                if particles.material.contains(&m) {
                    self.materials.check_not_both_rigid(m, w.material)?;
                }
            }
        }
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return Err(SimError::Config("gravity must be finite".into()));
        }
        let r_min = particles.min_radius();
        let skin = self
            .skin
            .unwrap_or(if r_min.is_finite() { 0.5 * r_min } else { 1e-3 });
        if !(skin.is_finite() && skin > 0.0) {
            return Err(SimError::Config(format!(
                "skin {skin} must be a positive length"
            )));
        }
        let rayleigh = rayleigh_time(&particles, &self.materials);
        let mut bonds = Vec::with_capacity(self.bonds.len());
        // The bonded network's stiffest mode: ω_max² is at most the largest row sum of the
        // mass-normalised axial stiffness matrix (Gershgorin), Σ_j S_n A (1/m_i + 1/√(m_i m_j)).
        // The reference's bound 0.2·2π√(m_min/(S_n A)) is this for a single spring on a fixed
        // base; a free pair is √2 stiffer and a chain (a stem, a root) 2× stiffer, and at the
        // single-spring step a bonded stem chain blew up (tests/digging.rs, crop).
        let mut stiffness_row = vec![
            0.0f64;
            if self.bonds.is_empty() {
                0
            } else {
                particles.len()
            }
        ];
        let mut bond_dt = f64::INFINITY;
        if !self.bonds.is_empty() {
            let index: std::collections::HashMap<u64, u32> = particles
                .id
                .iter()
                .enumerate()
                .map(|(k, &id)| (id, k as u32))
                .collect();
            for p in &self.bond_params {
                p.validate().map_err(SimError::Config)?;
            }
            for &(a, b, k) in &self.bonds {
                let (Some(&i), Some(&j)) = (index.get(&a), index.get(&b)) else {
                    return Err(SimError::Config(format!(
                        "bond between particles {a} and {b}: no particle has one of these ids"
                    )));
                };
                if i == j {
                    return Err(SimError::Config(format!(
                        "bond of particle {a} with itself"
                    )));
                }
                let bp = &self.bond_params[k as usize];
                let (iu, ju) = (i as usize, j as usize);
                let r_b = bp.radius(particles.radius[iu], particles.radius[ju]);
                let ks = bp.normal_stiffness_per_area * ParallelBond::area(r_b);
                let (mi, mj) = (particles.mass[iu], particles.mass[ju]);
                let cross = ks / (mi * mj).sqrt();
                stiffness_row[iu] += ks / mi + cross;
                stiffness_row[ju] += ks / mj + cross;
                bonds.push(BondEntry {
                    i,
                    j,
                    params: k,
                    state: BondState::default(),
                });
            }
            let w2 = stiffness_row.iter().copied().fold(0.0, f64::max);
            if w2 > 0.0 {
                bond_dt = 0.2 * std::f64::consts::TAU / w2.sqrt();
            }
        }
        self.law
            .validate()
            .map_err(|e| SimError::Config(e.to_string()))?;
        // The law's own stability limit (e.g. the hysteretic unloading stiffness), for the
        // smallest particle of each material against every material it can meet.
        let mut law_dt = f64::INFINITY;
        let nmat16 = nmat as u16;
        for a in 0..nmat16 {
            let Some(k) = (0..particles.len())
                .filter(|&k| particles.material[k] == a)
                .min_by(|&x, &y| particles.radius[x].total_cmp(&particles.radius[y]))
            else {
                continue;
            };
            let (r, m) = (particles.radius[k], particles.mass[k]);
            let mut partners: Vec<u16> = (0..nmat16)
                .filter(|b| particles.material.contains(b))
                .collect();
            partners.extend(self.walls.iter().map(|w| w.material));
            for b in partners {
                let pp = self.materials.pair(a, b);
                self.law.validate_pair(pp).map_err(|e| {
                    SimError::Config(format!(
                        "materials '{}' and '{}': {e}",
                        self.materials.materials()[a as usize].name,
                        self.materials.materials()[b as usize].name
                    ))
                })?;
                law_dt = law_dt.min(self.law.critical_time_step(pp, r, m));
            }
        }
        let dt = match self.time_step {
            TimeStep::Fixed(dt) => dt,
            TimeStep::RayleighFraction(f) => {
                if !(f > 0.0 && f <= 1.0) {
                    return Err(SimError::Config(format!(
                        "Rayleigh fraction {f} must lie in (0, 1] (EDEM's auto step is 0.2)"
                    )));
                }
                // Bonds add stiff springs: their own limit applies too (reference §10).
                (f * rayleigh).min(bond_dt).min(law_dt)
            }
        };
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SimError::Config(format!(
                "time step {dt} s is not positive: give a fixed step or particles with finite stiffness"
            )));
        }
        let mut sim = Simulation {
            particles,
            materials: self.materials,
            law: self.law,
            domain: self.domain,
            gravity: self.gravity,
            walls: self.walls,
            dt,
            rayleigh_time: rayleigh,
            time: 0.0,
            step: 0,
            skin,
            pairs: PairList::default(),
            candidates: Vec::new(),
            candidate_tris: Vec::new(),
            candidate_dist_bound: Vec::new(),
            wall_moved: Vec::new(),
            wall_contacts: Vec::new(),
            wall_results: Vec::new(),
            wall_bufs: Vec::new(),
            ref_pos: Vec::new(),
            grid: None,
            shift_table: std::array::from_fn(|c| self.domain.image_shift(c as u8)),
            max_gap: 0.0,
            bond_params: self.bond_params,
            bonds,
            bond_out: Vec::new(),
            bonds_broken: 0,
            stats: Stats::default(),
            short_contacts: AtomicU64::new(0),
            warnings: Vec::new(),
            sweep: None,
            one_pass: None,
            simd: SimdLimit::Best,
            shares_stale: true,
        };
        let r_max = sim.particles.max_radius().max(0.0);
        let nm = sim.materials.len() as u16;
        for a in 0..nm {
            for b in 0..nm {
                let g = sim.law.max_gap(sim.materials.pair(a, b), r_max);
                sim.max_gap = sim.max_gap.max(g);
            }
        }
        sim.check_resolution(self.impact_velocity);
        sim.rebuild()?;
        sim.compute_forces(None, false);
        Ok(sim)
    }
}

/// The partner's share of a pair's force and torque (the owner's is summed in place), stored
/// as f64 bits in the partner's order, so the gather reads each particle's shares
/// contiguously. Relaxed atomics only because the pair loop writes slots that are not its own
/// chunk's; every slot has exactly one writer per step, so they compile to plain moves and
/// the values are the same whatever the thread count.
type PartnerShare = [AtomicU64; 6];

/// Forgets pair `k`'s history when its contact ends, counting it if it was too short to
/// resolve.
#[inline]
fn end_contact(h: &mut HistorySlice, k: usize, short: &AtomicU64) {
    let steps = h.steps(k);
    if steps > 0 && steps < 10 {
        short.fetch_add(1, Ordering::Relaxed);
    }
    h.reset(k);
}

/// Marks a share slot that lives in the block's ring ([`SweepPlan::dest`]).
const RING_SLOT: u32 = 1 << 31;

/// Where pair slot `slot` is written: the shared array, or (flagged [`RING_SLOT`], in the
/// one-pass step) the block's ring.
#[inline(always)]
fn share_at<'a>(
    shares: &'a [PartnerShare],
    ring: &'a [PartnerShare],
    slot: u32,
) -> &'a PartnerShare {
    if slot & RING_SLOT != 0 {
        &ring[slot as usize & (ring.len() - 1)]
    } else {
        &shares[slot as usize]
    }
}

#[inline(always)]
fn store_share(slot: &PartnerShare, f: Vec3, t: Vec3) {
    for (a, v) in slot.iter().zip([f.x, f.y, f.z, t.x, t.y, t.z]) {
        a.store(v.to_bits(), Ordering::Relaxed);
    }
}

#[derive(Debug, Default)]
struct PairList {
    start: Vec<u32>,
    owner: Vec<u32>,
    j: Vec<u32>,
    shift: Vec<u8>,
    /// Pair histories; `steps > 0` while the pair touches.
    hist: HistoryColumns,
    /// Partner-ordered CSR: particle j's shares are `shares[rev_start[j]..rev_start[j + 1]]`,
    /// in increasing pair index; pair k writes slot `rev_slot[k]`, zero while it does not touch.
    rev_start: Vec<u32>,
    rev_slot: Vec<u32>,
    shares: Vec<PartnerShare>,
}

/// Particle–wall candidate found at the last build: the triangles within reach (meshes).
#[derive(Clone, Copy, Debug)]
struct WallCandidate {
    particle: u32,
    wall: u32,
    shift: u8,
    tri_start: u32,
    tri_end: u32,
}

/// A parallel bond between two particles (current indices) and its state.
#[derive(Clone, Copy, Debug)]
struct BondEntry {
    i: u32,
    j: u32,
    params: u16,
    state: BondState,
}

/// A live particle–wall contact and its history.
#[derive(Clone, Copy, Debug)]
struct WallContact {
    particle: u32,
    wall: u32,
    shift: u8,
    normal: Vec3,
    point: Vec3,
    overlap: f64,
    hist: ContactHistory,
    force: Vec3,
    torque: Vec3,
}

/// Runs `f` on a worker thread of rayon's global pool (on the calling thread when it is one
/// already) and returns its result. Run a stepping loop through this: a loop on a thread
/// outside the pool hands every parallel pass of every step to the pool and sleeps on a
/// futex for the answer, which for the twin's 2 000-particle strip on 2 cores costs about
/// a tenth of its step; from inside the pool a pass starts on the caller's own worker.
/// The loop holds that worker until it returns: other rayon work of the process meanwhile
/// runs on the other workers (and a pass of the loop may take a piece of it while it waits).
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}

/// A running DEM simulation.
#[derive(Debug)]
pub struct Simulation {
    /// Particle state (reordered by cell at neighbour builds; use `id` to follow one).
    pub particles: Particles,
    materials: MaterialTable,
    law: ContactLaw,
    domain: Domain,
    gravity: Vec3,
    walls: Vec<Wall>,
    dt: f64,
    rayleigh_time: f64,
    time: f64,
    step: u64,
    skin: f64,
    pairs: PairList,
    candidates: Vec<WallCandidate>,
    candidate_tris: Vec<u32>,
    /// Per candidate triangle, a lower bound on its distance from the particle's centre at
    /// the reference positions (`ref_pos`, the walls at their last build), m.
    candidate_dist_bound: Vec<f64>,
    /// Per wall, the largest displacement of any of its points since its last build (this
    /// step's, set by `advance`).
    wall_moved: Vec<f64>,
    wall_contacts: Vec<WallContact>,
    wall_results: Vec<WallContact>,
    /// Per chunk of wall candidates, its new contacts and mesh hits (kept between steps, so
    /// no step allocates).
    wall_bufs: Vec<WallBuf>,
    ref_pos: Vec<Vec3>,
    grid: Option<CellGrid>,
    /// Image shift vectors by image code.
    shift_table: [Vec3; 27],
    /// Largest gap across which any contact part acts (0 for purely repulsive laws), m.
    max_gap: f64,
    bond_params: Vec<ParallelBond>,
    bonds: Vec<BondEntry>,
    /// Each bond's output of this step (kept between steps, so no step allocates).
    bond_out: Vec<Option<BondForce>>,
    bonds_broken: u64,
    stats: Stats,
    short_contacts: AtomicU64,
    warnings: Vec<String>,
    /// The blocks of the one-pass step ([`Simulation::sweep_step`]) for the current pair
    /// lists and thread count; made again after each neighbour build.
    sweep: Option<SweepPlan>,
    /// Forces (`Some`) or leaves to the size rule (`None`) the one-pass step in `run`.
    one_pass: Option<bool>,
    /// The widest SIMD path the pair loop may take.
    simd: SimdLimit,
    /// The two-pass step has run since the shared share array was last cleared of the ring
    /// pairs' slots.
    shares_stale: bool,
}

/// The widest SIMD path the pair loop may take (where the CPU has it). Every path gives the
/// same bits: the lanes run the scalar operations, and no path fuses a multiply and an add.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdLimit {
    /// Two lanes in SSE2 registers (any x86-64 CPU; other CPUs take this path always).
    Sse2,
    /// Four lanes in AVX registers, with AVX2.
    Avx2,
    /// The widest there is: four lanes with AVX-512 VL's 32 registers, else as `Avx2`.
    Best,
}

/// What [`Simulation::settle`] counts as motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RestMeasure {
    /// Translational and rotational kinetic energy.
    Kinetic,
    /// Translational kinetic energy only. No contact part resists twisting (spin about the
    /// contact normal), so a grain held by adhesion to one partner can spin on for seconds
    /// without moving: where only positions matter, judge rest by translation.
    Translational,
}

impl Simulation {
    /// Time step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Rayleigh time of the smallest particle, s.
    pub fn rayleigh_time(&self) -> f64 {
        self.rayleigh_time
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Verlet skin, m.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// The contact law.
    pub fn law(&self) -> &ContactLaw {
        &self.law
    }

    /// The material table.
    pub fn materials(&self) -> &MaterialTable {
        &self.materials
    }

    /// The box.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The walls.
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// Index of the wall with this name.
    pub fn wall_index(&self, name: &str) -> Option<usize> {
        self.walls.iter().position(|w| w.name == name)
    }

    /// Replaces wall `k`'s motion from now on. The new kinematics should continue from the
    /// wall's current pose (see [`crate::motion::LinearSegment`]); a jump is applied as is.
    pub fn set_wall_kinematics(
        &mut self,
        k: usize,
        kinematics: Option<Box<dyn crate::motion::Kinematics>>,
    ) {
        let w = &mut self.walls[k];
        w.kinematics = kinematics;
        w.update(self.time);
    }

    /// Changes the friction coefficient of a material pair from the next step on.
    pub fn set_pair_friction(&mut self, a: u16, b: u16, friction: f64) -> Result<(), SimError> {
        if !(friction.is_finite() && friction >= 0.0) {
            return Err(SimError::Config(format!(
                "friction {friction} must be a finite number >= 0"
            )));
        }
        if a as usize >= self.materials.len() || b as usize >= self.materials.len() {
            return Err(SimError::Config(format!(
                "material pair ({a}, {b}) does not exist: {} materials",
                self.materials.len()
            )));
        }
        self.materials.set_pair_friction(a, b, friction);
        Ok(())
    }

    /// Replaces the contact law from the next step on (e.g. a cohesion scaled for a wetter
    /// soil). The new law must be valid and act over no longer a gap than the old one, so the
    /// neighbour lists stay complete; contact histories are kept.
    pub fn set_law(&mut self, law: ContactLaw) -> Result<(), SimError> {
        law.validate()
            .map_err(|e| SimError::Config(e.to_string()))?;
        let r_max = self.particles.max_radius().max(0.0);
        let nm = self.materials.len() as u16;
        let mut gap: f64 = 0.0;
        for a in 0..nm {
            for b in 0..nm {
                gap = gap.max(law.max_gap(self.materials.pair(a, b), r_max));
            }
        }
        if gap > self.max_gap * (1.0 + 1e-12) {
            return Err(SimError::Config(format!(
                "the new contact law acts across a gap of {gap:.3e} m, more than the {:.3e} m the neighbour lists were built for; build a new simulation",
                self.max_gap
            )));
        }
        self.law = law;
        Ok(())
    }

    /// Removes the particles for which `remove(particles, index)` is true and adds `add`
    /// (with `bonds` between particles by id, any of them new), between two steps. Kept
    /// particles keep their contacts, histories and bonds; bonds and wall contacts of
    /// removed particles go. New particles start with gravity as their only force, so their
    /// first half-kick misses their contact forces (an error of half a step, once). Returns
    /// (removed, added).
    pub fn exchange_particles(
        &mut self,
        remove: impl Fn(&Particles, usize) -> bool,
        add: &[ParticleInit],
        bonds: &[(u64, u64, u16)],
    ) -> Result<(usize, usize), SimError> {
        let n = self.particles.len();
        let keep: Vec<bool> = (0..n).map(|i| !remove(&self.particles, i)).collect();
        let removed = keep.iter().filter(|&&k| !k).count();
        if removed == 0 && add.is_empty() {
            return Ok((0, 0));
        }
        let nmat = self.materials.len();
        for p in add {
            if p.material as usize >= nmat {
                return Err(SimError::UnknownMaterial {
                    id: p.id,
                    material: p.material,
                    count: nmat,
                });
            }
            let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
            if !(p.radius.is_finite() && p.radius > 0.0 && finite(&p.pos) && finite(&p.vel)) {
                return Err(SimError::BadParticle {
                    id: p.id,
                    why: "radius, position or velocity is not a finite (positive) number".into(),
                });
            }
        }
        for &(a, b, k) in bonds {
            if k as usize >= self.bond_params.len() {
                return Err(SimError::Config(format!(
                    "bond {a}-{b} uses bond parameter set {k}, but only {} exist",
                    self.bond_params.len()
                )));
            }
        }
        // Compact the kept particles to the front, remembering where each went.
        const GONE: u32 = u32::MAX;
        let order: Vec<u32> = (0..n as u32).filter(|&i| keep[i as usize]).collect();
        let mut new_index = vec![GONE; n];
        for (new, &old) in order.iter().enumerate() {
            new_index[old as usize] = new as u32;
        }
        self.particles.permute(&order);
        // Keep only pair histories between kept particles, in the form `rebuild` reads.
        let pl = std::mem::take(&mut self.pairs);
        let mut kept = PairList::default();
        for k in 0..pl.j.len() {
            let (a, b) = (new_index[pl.owner[k] as usize], new_index[pl.j[k] as usize]);
            if a != GONE && b != GONE && pl.hist.steps(k) > 0 {
                kept.owner.push(a);
                kept.j.push(b);
                kept.hist.push(pl.hist.get(k));
            }
        }
        self.pairs = kept;
        self.wall_contacts.retain_mut(|c| {
            let a = new_index[c.particle as usize];
            c.particle = a;
            a != GONE
        });
        self.bonds.retain_mut(|b| {
            let (i, j) = (new_index[b.i as usize], new_index[b.j as usize]);
            b.i = i;
            b.j = j;
            i != GONE && j != GONE
        });
        let mats = self.materials.materials();
        for p in add {
            let density = mats[p.material as usize].density;
            self.particles.push(*p, density);
        }
        let base = self.particles.len() - add.len();
        for k in base..self.particles.len() {
            self.particles.force[k] = self.gravity * self.particles.mass[k];
        }
        if !bonds.is_empty() {
            let index: std::collections::HashMap<u64, u32> = self
                .particles
                .id
                .iter()
                .enumerate()
                .map(|(k, &id)| (id, k as u32))
                .collect();
            for &(a, b, k) in bonds {
                let (Some(&i), Some(&j)) = (index.get(&a), index.get(&b)) else {
                    return Err(SimError::Config(format!(
                        "bond between particles {a} and {b}: no particle has one of these ids"
                    )));
                };
                self.bonds.push(BondEntry {
                    i,
                    j,
                    params: k,
                    state: BondState::default(),
                });
            }
        }
        // The kept histories now refer to current indices, as `rebuild` expects.
        self.rebuild()?;
        Ok((removed, add.len()))
    }

    /// Shrinks particles: `(index, new centre, new radius)`, each new sphere inside the old
    /// one (|c' − c| + r' ≤ r). Mass and inertia follow at the particle's density; velocities,
    /// contacts and bonds are kept. A sphere inside the old one cannot overlap anything the
    /// old one did not, so, unlike an insertion, this puts no energy in. Returns the mass
    /// taken out, kg.
    pub fn shrink_particles(&mut self, to: &[(usize, Vec3, f64)]) -> Result<f64, SimError> {
        let p = &mut self.particles;
        // All checked before any is applied: a refused list leaves the particles as they were.
        for &(i, c, r) in to {
            let id = *p.id.get(i).ok_or_else(|| {
                SimError::Config(format!("shrink: no particle at index {i} of {}", p.len()))
            })?;
            let inside = (c - p.pos[i]).norm() + r <= p.radius[i] * (1.0 + 1e-12);
            if !(r.is_finite() && r > 0.0 && c.iter().all(|x| x.is_finite()) && inside) {
                return Err(SimError::BadParticle {
                    id,
                    why: format!(
                        "the shrunk sphere (radius {r} m, moved {} m) must lie inside the \
                         current one (radius {} m)",
                        (c - p.pos[i]).norm(),
                        p.radius[i]
                    ),
                });
            }
        }
        let mut taken = 0.0;
        for &(i, c, r) in to {
            let m = p.mass[i] * (r / p.radius[i]).powi(3);
            taken += p.mass[i] - m;
            // The next half-kick uses the stored force: keep the accelerations it gives.
            let (fm, ft) = (
                m / p.mass[i],
                (m * r * r) / (p.mass[i] * p.radius[i] * p.radius[i]),
            );
            p.force[i] *= fm;
            p.torque[i] *= ft;
            p.pos[i] = c;
            p.radius[i] = r;
            p.mass[i] = m;
            p.inv_mass[i] = 1.0 / m;
            p.inv_inertia[i] = 1.0 / (0.4 * m * r * r);
        }
        self.rebuild()?;
        Ok(taken)
    }

    /// Load on wall `k` during the last step.
    pub fn wall_load(&self, k: usize) -> WallLoad {
        self.walls[k].load
    }

    /// Engine counters.
    pub fn stats(&self) -> Stats {
        let mut s = self.stats;
        s.short_contacts = self.short_contacts.load(Ordering::Relaxed);
        s
    }

    /// Warnings raised so far (also logged through `tracing`).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    fn warn(&mut self, msg: String) {
        tracing::warn!("{msg}");
        self.warnings.push(msg);
    }

    /// Warns when the fastest expected impact would be resolved by fewer than 10 steps.
    fn check_resolution(&mut self, impact: Option<f64>) {
        let p = &self.particles;
        if p.is_empty() {
            return;
        }
        let v = impact.unwrap_or_else(|| {
            let vmax = p.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
            let wall_v = self
                .walls
                .iter()
                .filter_map(|w| w.kinematics.as_ref())
                .map(|k| {
                    (0..20)
                        .map(|s| k.state(s as f64 * 0.01).linear_velocity.norm())
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            let h = self.domain.lengths().norm();
            let fall = (2.0 * self.gravity.norm() * h).sqrt();
            vmax.max(wall_v).max(fall)
        });
        if v <= 0.0 {
            return;
        }
        let tc = hertz_contact_time(p, &self.materials, v);
        let steps = tc / self.dt;
        if steps < 10.0 {
            self.warn(format!(
                "a contact at {v:.3} m/s lasts {tc:.3e} s = {steps:.1} steps of {:.3e} s; fewer than 10 steps per contact is inaccurate: lower the Rayleigh fraction or the fixed time step",
                self.dt
            ));
        }
    }

    /// Which step `run` and `run_with` take between their first and last step: `Some(true)`
    /// the one-pass step always (without bonds), `Some(false)` never, `None` by size (the
    /// default: one thread, or at least 20,000 particles per thread). Results are the same
    /// bits either way; this is for tests and benchmarks.
    pub fn set_one_pass(&mut self, one_pass: Option<bool>) {
        self.one_pass = one_pass;
    }

    /// Caps the SIMD path of the pair loop (default [`SimdLimit::Best`]: the widest the CPU
    /// has). Results are the same bits on every path; this is for tests and benchmarks.
    pub fn set_simd_limit(&mut self, limit: SimdLimit) {
        self.simd = limit;
    }

    /// Runs until the `measure`d energy per particle is below `tol` · m g r of the mean grain,
    /// judged every 0.01 s after a first 0.05 s, or until `max_s` more seconds have passed.
    /// Returns whether the particles came to rest.
    pub fn settle(&mut self, measure: RestMeasure, tol: f64, max_s: f64) -> Result<bool, SimError> {
        let p = &self.particles;
        let n = p.len().max(1) as f64;
        let m = p.mass.iter().sum::<f64>() / n;
        let r = p.radius.iter().sum::<f64>() / n;
        let limit = tol * m * self.gravity.norm().max(1e-9) * r * n;
        let t_end = self.time + max_s;
        let chunk = ((0.01 / self.dt).ceil() as u64).max(1);
        // Let motion start before judging rest.
        self.run(chunk * 5)?;
        while self.time < t_end {
            self.run(chunk)?;
            let e = self.energy();
            let moving = match measure {
                RestMeasure::Kinetic => e.translational + e.rotational,
                RestMeasure::Translational => e.translational,
            };
            if moving < limit {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Takes `n` steps.
    pub fn run(&mut self, n: u64) -> Result<(), SimError> {
        self.run_with(n, |_| {})
    }

    /// Takes `n` steps, calling `each` after every one with a view of what the step did to
    /// the walls. Between two of these steps the particle state is not shown: the closing
    /// half kick of one step and the opening half kick and drift of the next run in one pass
    /// over the particles (the same operations in the same order as [`Simulation::step`],
    /// so the same results), and the particles are synchronised again when `run_with`
    /// returns.
    pub fn run_with(
        &mut self,
        n: u64,
        mut each: impl FnMut(&StepView<'_>),
    ) -> Result<(), SimError> {
        let mut drifted = None;
        for s in 0..n {
            let max_d2 = match drifted.take() {
                Some(d) => d,
                None => self.kick_drift(),
            };
            drifted = self.advance(max_d2, s + 1 < n)?;
            each(&StepView { sim: self });
        }
        Ok(())
    }

    /// One velocity-Verlet step.
    pub fn step(&mut self) -> Result<(), SimError> {
        let max_d2 = self.kick_drift();
        self.advance(max_d2, false)?;
        Ok(())
    }

    /// The opening half kick and the drift; returns the largest squared displacement since
    /// the last neighbour build.
    fn kick_drift(&mut self) -> f64 {
        let dt = self.dt;
        let half = 0.5 * dt;
        let p = &mut self.particles;
        let ref_pos = &self.ref_pos;
        p.pos
            .par_iter_mut()
            .zip(p.vel.par_iter_mut())
            .zip(p.omega.par_iter_mut())
            .zip(p.force.par_iter())
            .zip(p.torque.par_iter())
            .zip(p.inv_mass.par_iter())
            .zip(p.inv_inertia.par_iter())
            .zip(ref_pos.par_iter())
            .with_min_len(1024)
            .map(|(((((((x, v), w), f), t), im), ii), x0)| {
                *v += f * (im * half);
                *w += t * (ii * half);
                *x += *v * dt;
                (*x - x0).norm_squared()
            })
            .reduce(|| 0.0, f64::max)
    }

    /// The rest of a step after the drift: walls, neighbour lists, forces and the closing
    /// half kick. With `fuse`, the next step's opening half kick and drift too; then returns
    /// its largest squared displacement.
    fn advance(&mut self, max_d2: f64, fuse: bool) -> Result<Option<f64>, SimError> {
        let dt = self.dt;
        let half = 0.5 * dt;
        self.time = (self.step + 1) as f64 * dt;
        self.step += 1;
        for w in &mut self.walls {
            if w.kinematics.is_some() {
                w.update(self.time);
            }
        }
        self.wall_moved.clear();
        self.wall_moved
            .extend(self.walls.iter().map(|w| w.displacement_since_build()));
        let wall_d = self.wall_moved.iter().copied().fold(0.0, f64::max);
        let limit = 0.5 * self.skin;
        if !max_d2.is_finite() {
            return Err(SimError::Neighbor(self.non_finite_particle()));
        }
        if max_d2 > limit * limit {
            self.rebuild()?;
        } else if wall_d > limit {
            self.rebuild_wall_candidates();
            self.stats.wall_rebuilds += 1;
        }
        Ok(self.compute_forces(Some(half), fuse))
    }

    fn non_finite_particle(&self) -> NeighborError {
        let p = &self.particles;
        let k = p
            .pos
            .iter()
            .position(|x| !x.iter().all(|c| c.is_finite()))
            .unwrap_or(0);
        NeighborError::NonFinite {
            id: p.id[k],
            pos: [p.pos[k].x, p.pos[k].y, p.pos[k].z],
        }
    }

    /// Rebuilds cells, reorders particles by cell, rebuilds pair and wall candidates, and
    /// carries every live contact's history over.
    fn rebuild(&mut self) -> Result<(), SimError> {
        self.stats.rebuilds += 1;
        self.sweep = None;
        let n = self.particles.len();
        for x in self.particles.pos.iter_mut() {
            self.domain.wrap(x);
        }
        let cutoff = 2.0 * self.particles.max_radius() + self.skin + self.max_gap;
        let (mut grid, cells) = CellGrid::new(&self.particles, &self.domain, cutoff)?;
        let order = grid.sort_by_cell(&cells);
        let sorted_cells: Vec<u32> = order.iter().map(|&k| cells[k as usize]).collect();
        let mut new_index = vec![0u32; n];
        for (new, &old) in order.iter().enumerate() {
            new_index[old as usize] = new as u32;
        }
        self.particles.permute(&order);

        // Old live pair histories bucketed by their new lower index (a counting sort, so
        // no comparison sort of 80-byte records), oriented from it.
        let pl = &self.pairs;
        let mut old_start = vec![0u32; n + 1];
        let live = |k: usize| pl.hist.steps(k) != 0;
        let lower = |k: usize| {
            let (a, b) = (new_index[pl.owner[k] as usize], new_index[pl.j[k] as usize]);
            (a.min(b), a.max(b), a > b)
        };
        for k in (0..pl.j.len()).filter(|&k| live(k)) {
            old_start[lower(k).0 as usize + 1] += 1;
        }
        for a in 0..n {
            old_start[a + 1] += old_start[a];
        }
        let mut fill = old_start.clone();
        let mut old: Vec<(u32, u32, bool)> = vec![(0, 0, false); old_start[n] as usize];
        for k in (0..pl.j.len()).filter(|&k| live(k)) {
            let (a, b, swap) = lower(k);
            old[fill[a as usize] as usize] = (b, k as u32, swap);
            fill[a as usize] += 1;
        }

        let cand = build_pairs(
            &self.particles,
            &grid,
            &sorted_cells,
            &self.domain,
            self.skin,
        );
        let m = cand.j.len();
        let mut owner = Vec::with_capacity(m);
        for i in 0..n {
            let c = (cand.start[i + 1] - cand.start[i]) as usize;
            owner.extend(std::iter::repeat_n(i as u32, c));
        }
        // Where each new pair's history comes from: an old pair (seen from the other side if
        // flagged), or none.
        let from: Vec<(u32, bool)> = owner
            .par_iter()
            .zip(cand.j.par_iter())
            .with_min_len(4096)
            .map(|(&i, &j)| {
                let bucket =
                    &old[old_start[i as usize] as usize..old_start[i as usize + 1] as usize];
                bucket
                    .iter()
                    .find(|e| e.0 == j)
                    .map_or((u32::MAX, false), |&(_, ko, swap)| (ko, swap))
            })
            .collect();
        let hist = pl.hist.gather(&from);
        // Partner-ordered CSR: for each particle, the pairs in which it is the second member.
        let mut rev_start = vec![0u32; n + 1];
        for &j in &cand.j {
            rev_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            rev_start[k + 1] += rev_start[k];
        }
        let mut fill = rev_start.clone();
        let mut rev_slot = vec![0u32; m];
        for (slot, &j) in rev_slot.iter_mut().zip(&cand.j) {
            *slot = fill[j as usize];
            fill[j as usize] += 1;
        }
        let mut shares = std::mem::take(&mut self.pairs.shares);
        shares.clear();
        shares.resize_with(m, Default::default);
        self.pairs = PairList {
            start: cand.start,
            owner,
            j: cand.j,
            shift: cand.shift,
            hist,
            rev_start,
            rev_slot,
            shares,
        };
        self.stats.pair_candidates = m;
        for c in &mut self.wall_contacts {
            c.particle = new_index[c.particle as usize];
        }
        for b in &mut self.bonds {
            b.i = new_index[b.i as usize];
            b.j = new_index[b.j as usize];
        }
        self.wall_contacts
            .sort_by_key(|c| (c.particle, c.wall, c.shift));
        self.ref_pos.clone_from(&self.particles.pos);
        self.grid = Some(grid);
        self.rebuild_wall_candidates();
        Ok(())
    }

    /// Finds, for every particle, the walls (and mesh triangles) within its radius plus skin.
    fn rebuild_wall_candidates(&mut self) {
        let p = &self.particles;
        let skin = self.skin + self.max_gap;
        let r_max = p.max_radius();
        // Per wall: (particle, image, range in that wall's triangle list); merged below into
        // particle-major order.
        let mut per_wall: Vec<MeshCandidates> = Vec::new();
        for w in self.walls.iter() {
            let found = match &w.shape {
                WallShape::Plane { .. } => {
                    let (pt, nrm) = w.current_plane().expect("plane");
                    let near: Vec<(u32, u8, u32, u32)> = (0..p.len() as u32)
                        .into_par_iter()
                        .filter_map(|i| {
                            let d = (p.pos[i as usize] - pt).dot(&nrm);
                            (d < p.radius[i as usize] + skin).then_some((i, NO_SHIFT, 0, 0))
                        })
                        .collect();
                    (near, Vec::new(), Vec::new())
                }
                WallShape::Mesh(mesh) => mesh_candidates(
                    mesh,
                    &w.positions,
                    p,
                    &self.ref_pos,
                    &self.domain,
                    r_max,
                    skin,
                ),
            };
            per_wall.push(found);
        }
        // Merge into (particle, wall, shift) order, the order wall contacts are kept in.
        let mut all: Vec<(u32, u32, u8, u32, u32)> = per_wall
            .iter()
            .enumerate()
            .flat_map(|(wi, (v, _, _))| v.iter().map(move |&(i, s, a, b)| (i, wi as u32, s, a, b)))
            .collect();
        all.sort_unstable_by_key(|e| (e.0, e.1, e.2));
        let mut cands = Vec::with_capacity(all.len());
        let total = per_wall.iter().map(|w| w.1.len()).sum();
        let (mut tris, mut bound) = (Vec::with_capacity(total), Vec::with_capacity(total));
        for (i, wi, s, a, b) in all {
            let start = tris.len() as u32;
            let w = &per_wall[wi as usize];
            tris.extend_from_slice(&w.1[a as usize..b as usize]);
            bound.extend_from_slice(&w.2[a as usize..b as usize]);
            cands.push(WallCandidate {
                particle: i,
                wall: wi,
                shift: s,
                tri_start: start,
                tri_end: tris.len() as u32,
            });
        }
        for w in &mut self.walls {
            w.positions_at_build.clone_from(&w.positions);
        }
        self.wall_moved.clear();
        self.wall_moved.resize(self.walls.len(), 0.0);
        self.candidates = cands;
        self.candidate_tris = tris;
        self.candidate_dist_bound = bound;
    }

    /// Forces and torques of the current configuration; with `kick`, also the closing
    /// half-step velocity update (fused into the same pass over the particles), and with
    /// `drift` as well the next step's opening half kick and drift, returning the largest
    /// squared displacement since the last neighbour build.
    ///
    /// Without bonds and with `drift`, the one-pass step ([`Simulation::sweep_step`]).
    /// Otherwise the wall contacts, then the pair contacts, then a pass that sums each
    /// particle's forces (its own pairs, its wall contacts, its partners'
    /// shares, gravity; in that order) next to the walls' loads.
    fn compute_forces(&mut self, kick: Option<f64>, drift: bool) -> Option<f64> {
        if let (Some(half), true, true) = (kick, drift, self.bonds.is_empty()) {
            let threads = rayon::current_num_threads();
            let big = self.particles.len() >= SWEEP_MIN_PER_THREAD * threads;
            if self.one_pass.unwrap_or(threads == 1 || big) {
                return Some(self.sweep_step(half));
            }
        }
        self.shares_stale = true;
        let law = self.law;
        // Wall contacts, pair contacts and bonds read the same state and write apart, so
        // they run in one parallel region (one wait between threads instead of three). What
        // they write is moved out of `self` meanwhile, so the rest can be read shared.
        let nwall = self.wall_buf_count();
        let mut pl = std::mem::take(&mut self.pairs);
        let mut bufs = std::mem::take(&mut self.wall_bufs);
        let mut bonds = std::mem::take(&mut self.bonds);
        let mut bond_out = std::mem::take(&mut self.bond_out);
        let mut force = std::mem::take(&mut self.particles.force);
        let mut torque = std::mem::take(&mut self.particles.torque);
        let this = &*self;
        let p = &this.particles;
        let ctx = PairContext {
            pos: Shared::from_ref(&p.pos),
            vel: Shared::from_ref(&p.vel),
            omega: Shared::from_ref(&p.omega),
            radius: &p.radius,
            mass: &p.mass,
            material: &p.material,
            mats: &this.materials,
            shift_table: &this.shift_table,
            dt: this.dt,
            simd: this.simd,
            short: &this.short_contacts,
            start: &pl.start,
            js: &pl.j,
            shifts: &pl.shift,
            rev_slot: &pl.rev_slot,
            shares: &pl.shares,
        };
        // The whole range as one job; `split_jobs` cuts it into PAIR_CHUNK pieces in parallel.
        let all = PairJob {
            i0: 0,
            hist: pl.hist.slice_mut(),
            force: &mut force[..],
            torque: &mut torque[..],
            ring: &[],
        };
        let wctx = this.wall_context();
        let (pair_contacts, ()) = rayon::join(
            || law.dispatch(PairLoop { ctx: &ctx, all }),
            || {
                rayon::join(
                    || {
                        law.dispatch(WallLoop {
                            ctx: &wctx,
                            bufs: &mut bufs[..nwall],
                        })
                    },
                    || this.bond_compute(&mut bonds, &mut bond_out),
                );
            },
        );
        self.pairs = pl;
        self.wall_bufs = bufs;
        self.bonds = bonds;
        self.bond_out = bond_out;
        self.particles.force = force;
        self.particles.torque = torque;
        self.stats.pair_contacts = pair_contacts;
        self.collect_wall_contacts(nwall);

        // Bonds add to particles in bond order, after the wall contacts: apply both here.
        let with_bonds = !self.bonds.is_empty();
        if with_bonds {
            let p = &mut self.particles;
            for c in &self.wall_contacts {
                let i = c.particle as usize;
                p.force[i] += c.force;
                p.torque[i] += c.torque;
            }
            self.bond_apply();
        }
        let wall_contacts: &[WallContact] = if with_bonds { &[] } else { &self.wall_contacts };
        let p = &mut self.particles;
        let pl = &self.pairs;
        let g = self.gravity;
        let half = kick.unwrap_or(0.0);
        let dt = self.dt;
        let drift = drift && kick.is_some();
        let ref_pos = &self.ref_pos[..];
        let (walls, shift_table, all_contacts) =
            (&mut self.walls, &self.shift_table, &self.wall_contacts);
        const GATHER: usize = 256;
        let gctx = GatherContext {
            wall_contacts,
            rev_start: &pl.rev_start,
            shares: &pl.shares,
            ref_pos,
            g,
            half,
            dt,
            kick: kick.is_some(),
            drift,
        };
        let gather = || {
            p.force
                .par_chunks_mut(GATHER)
                .zip(p.torque.par_chunks_mut(GATHER))
                .zip(p.vel.par_chunks_mut(GATHER))
                .zip(p.omega.par_chunks_mut(GATHER))
                .zip(p.pos.par_chunks_mut(GATHER))
                .zip(p.mass.par_chunks(GATHER))
                .zip(p.inv_mass.par_chunks(GATHER))
                .zip(p.inv_inertia.par_chunks(GATHER))
                .enumerate()
                .map(|(chunk, (((((((f, t), v), w), x), m), im), ii))| {
                    let job = GatherJob {
                        i0: chunk * GATHER,
                        f,
                        t,
                        v,
                        w,
                        x,
                        m,
                        im,
                        ii,
                    };
                    #[cfg(target_arch = "x86_64")]
                    if std::arch::is_x86_feature_detected!("avx2") {
                        // SAFETY: the CPU has AVX2, checked just above.
                        return unsafe { gather_chunk_avx2(&gctx, job) };
                    }
                    gather_chunk(&gctx, job)
                })
                .reduce(|| 0.0, f64::max)
        };
        let loads = || sum_wall_loads(walls, all_contacts, shift_table);
        let (max_d2, ()) = rayon::join(gather, loads);
        drift.then_some(max_d2)
    }

    /// The particle–wall contacts of this step (in parallel over the candidates), which
    /// become the wall contacts the sums read; the last step's give their histories.
    fn wall_pass(&mut self) {
        let nwall = self.wall_buf_count();
        let mut bufs = std::mem::take(&mut self.wall_bufs);
        self.law.dispatch(WallLoop {
            ctx: &self.wall_context(),
            bufs: &mut bufs[..nwall],
        });
        self.wall_bufs = bufs;
        self.collect_wall_contacts(nwall);
    }

    /// How many chunks the wall candidates make, with a buffer ready for each.
    fn wall_buf_count(&mut self) -> usize {
        let nwall = self.candidates.len().div_ceil(WALL_CHUNK);
        if self.wall_bufs.len() < nwall {
            self.wall_bufs.resize_with(nwall, Default::default);
        }
        nwall
    }

    /// What the wall-contact loop reads.
    fn wall_context(&self) -> WallContext<'_> {
        let p = &self.particles;
        WallContext {
            pos: &p.pos,
            vel: &p.vel,
            omega: &p.omega,
            radius: &p.radius,
            mass: &p.mass,
            material: &p.material,
            mats: &self.materials,
            shift_table: &self.shift_table,
            dt: self.dt,
            short: &self.short_contacts,
            walls: &self.walls,
            max_gap: self.max_gap,
            old: &self.wall_contacts,
            tris: &self.candidate_tris,
            dist_bound: &self.candidate_dist_bound,
            ref_pos: &self.ref_pos,
            wall_moved: &self.wall_moved,
            candidates: &self.candidates,
        }
    }

    /// The wall loop's chunks' contacts, in order, become the wall contacts (the old ones are
    /// kept for their buffer).
    fn collect_wall_contacts(&mut self, nwall: usize) {
        let mut results = std::mem::take(&mut self.wall_results);
        results.clear();
        for b in &self.wall_bufs[..nwall] {
            results.extend_from_slice(&b.out);
        }
        self.wall_results = std::mem::replace(&mut self.wall_contacts, results);
        self.stats.wall_contacts = self.wall_contacts.len();
    }

    /// A step's forces, closing half kick and the next step's opening half kick and drift in
    /// one pass over the particles (no bonds): the wall contacts first, then per block of
    /// particles the pair forces chunk by chunk, each particle summed, kicked and drifted as
    /// soon as its last pair is done, while its data is still in cache; particles with a
    /// pair owned by an earlier block are done after all blocks. The same operations in the
    /// same order as `compute_forces`, so the same bits; returns the largest squared
    /// displacement since the last build.
    fn sweep_step(&mut self, half: f64) -> f64 {
        let law = self.law;
        let n = self.particles.len();
        let threads = rayon::current_num_threads();
        let m = self.pairs.j.len();
        if !self
            .sweep
            .as_ref()
            .is_some_and(|s| s.threads == threads && s.ready.len() == n && s.pairs == m)
        {
            self.sweep = Some(SweepPlan::new(&self.pairs, n, threads));
            self.shares_stale = true;
        }
        if std::mem::take(&mut self.shares_stale) {
            // Ring pairs do not write the shared array, so it must hold their zero (apart)
            // for the two-pass step; touching pairs are written before they are read.
            let (plan, pl) = (self.sweep.as_ref().expect("made above"), &self.pairs);
            plan.dest.par_iter().with_min_len(4096).for_each(|&d| {
                if d & RING_SLOT != 0 {
                    store_share(
                        &pl.shares[(d & !RING_SLOT) as usize],
                        Vec3::zeros(),
                        Vec3::zeros(),
                    );
                }
            });
        }
        self.wall_pass();

        let Particles {
            pos,
            vel,
            omega,
            force,
            torque,
            radius,
            mass,
            inv_mass,
            inv_inertia,
            material,
            ..
        } = &mut self.particles;
        let pl = &mut self.pairs;
        let plan = self.sweep.as_ref().expect("made above");
        // Written in place by the sweep, once no pair still to come reads them.
        let (pos, vel, omega) = (
            Shared::from_mut(pos),
            Shared::from_mut(vel),
            Shared::from_mut(omega),
        );
        let ctx = PairContext {
            pos,
            vel,
            omega,
            radius,
            mass,
            material,
            mats: &self.materials,
            shift_table: &self.shift_table,
            dt: self.dt,
            simd: self.simd,
            short: &self.short_contacts,
            start: &pl.start,
            js: &pl.j,
            shifts: &pl.shift,
            rev_slot: &plan.dest,
            shares: &pl.shares,
        };
        let gctx = GatherContext {
            wall_contacts: &self.wall_contacts,
            rev_start: &pl.rev_start,
            shares: &pl.shares,
            ref_pos: &self.ref_pos,
            g: self.gravity,
            half,
            dt: self.dt,
            kick: true,
            drift: true,
        };
        let sweep = Sweep {
            ctx: &ctx,
            gather: &gctx,
            state: SweptState {
                pos,
                vel,
                omega,
                mass,
                inv_mass,
                inv_inertia,
            },
            plan,
            hist: pl.hist.slice_mut(),
            force,
            torque,
        };
        let (walls, shift_table, contacts) =
            (&mut self.walls, &self.shift_table, &self.wall_contacts);
        let ((active, max_d2), ()) = rayon::join(
            || law.dispatch(sweep),
            || sum_wall_loads(walls, contacts, shift_table),
        );
        self.stats.pair_contacts = active;
        max_d2
    }

    /// Bonds per parallel job: enough to pay for a job (a bond update is a few hundred ns).
    const BOND_CHUNK: usize = 128;

    /// Parallel bonds: each bond's update in parallel (a bond owns its state) into `out`;
    /// [`Simulation::bond_apply`] adds them in bond order, so the sums, and the bits, do not
    /// depend on the threads.
    fn bond_compute(&self, bonds: &mut [BondEntry], out: &mut Vec<Option<BondForce>>) {
        use rayon::prelude::*;
        if bonds.is_empty() {
            return;
        }
        let dt = self.dt;
        let l = self.domain.lengths();
        let periodic = self.domain.periodic;
        let p = &self.particles;
        let params = &self.bond_params;
        out.resize(bonds.len(), None);
        bonds
            .par_iter_mut()
            .zip(out.par_iter_mut())
            .with_min_len(Self::BOND_CHUNK)
            .for_each(|(b, o)| {
                *o = None;
                if b.state.broken {
                    return;
                }
                let (i, j) = (b.i as usize, b.j as usize);
                let mut d = p.pos[i] - p.pos[j];
                for a in 0..3 {
                    if periodic[a] {
                        // Bonded grains are far closer than half a box: skip the libm call
                        // (below one half it rounds to a zero of d's sign, and d − that = d
                        // for d ≠ 0).
                        let q = d[a] / l[a];
                        if q.abs() >= 0.5 || q.is_nan() || d[a] == 0.0 {
                            d[a] -= q.round() * l[a];
                        }
                    }
                }
                let dist = d.norm();
                if dist.is_nan() || dist <= 0.0 {
                    return;
                }
                let n = d / dist;
                let (ri, rj) = (p.radius[i], p.radius[j]);
                let overlap = ri + rj - dist;
                let (li, lj) = (ri - 0.5 * overlap, rj - 0.5 * overlap);
                let (wi, wj) = (p.omega[i], p.omega[j]);
                let k = BondKinematics {
                    normal: n,
                    distance: dist,
                    radius_i: ri,
                    radius_j: rj,
                    v_rel: p.vel[i] - p.vel[j] - (wi * li + wj * lj).cross(&n),
                    omega_rel: wi - wj,
                    spin: (wi + wj) * 0.5,
                };
                *o = Some(params[b.params as usize].update(&mut b.state, &k, dt));
            });
    }

    /// Adds the bonds' forces of [`Simulation::bond_compute`] to their particles, in bond order.
    fn bond_apply(&mut self) {
        let p = &mut self.particles;
        let mut broke = 0;
        for (b, f) in self.bonds.iter().zip(&self.bond_out) {
            let Some(f) = f else { continue };
            let (i, j) = (b.i as usize, b.j as usize);
            broke += u64::from(f.broke);
            p.force[i] += f.force_i;
            p.force[j] -= f.force_i;
            p.torque[i] += f.torque_i;
            p.torque[j] += f.torque_j;
        }
        self.bonds_broken += broke;
    }

    /// Intact and broken bond counts.
    pub fn bond_counts(&self) -> (usize, usize) {
        let broken = self.bonds.iter().filter(|b| b.state.broken).count();
        (self.bonds.len() - broken, broken)
    }

    /// Kinetic, gravitational and normal-spring elastic energy.
    pub fn energy(&self) -> Energy {
        let p = &self.particles;
        let mut e = Energy::default();
        for i in 0..p.len() {
            e.translational += 0.5 * p.mass[i] * p.vel[i].norm_squared();
            e.rotational += 0.5 * p.omega[i].norm_squared() / p.inv_inertia[i];
            e.gravitational -= p.mass[i] * self.gravity.dot(&p.pos[i]);
        }
        let pl = &self.pairs;
        for k in 0..pl.j.len() {
            if pl.hist.steps(k) == 0 {
                continue;
            }
            let (i, j) = (pl.owner[k] as usize, pl.j[k] as usize);
            let xj = p.pos[j] + self.shift_table[pl.shift[k] as usize];
            let overlap = p.radius[i] + p.radius[j] - (p.pos[i] - xj).norm();
            let r_eff = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
            let pp = self.materials.pair(p.material[i], p.material[j]);
            e.elastic += self
                .law
                .potential_energy(overlap, r_eff, pp, &pl.hist.get(k));
        }
        for c in &self.wall_contacts {
            let i = c.particle as usize;
            let pp = self
                .materials
                .pair(p.material[i], self.walls[c.wall as usize].material);
            e.elastic += self
                .law
                .potential_energy(c.overlap, p.radius[i], pp, &c.hist);
        }
        for b in &self.bonds {
            let bp = &self.bond_params[b.params as usize];
            let r_b = bp.radius(p.radius[b.i as usize], p.radius[b.j as usize]);
            e.elastic += bp.stored_energy(&b.state, r_b);
        }
        e
    }
}

/// What the per-particle sums read.
struct GatherContext<'a> {
    wall_contacts: &'a [WallContact],
    rev_start: &'a [u32],
    shares: &'a [PartnerShare],
    ref_pos: &'a [Vec3],
    g: Vec3,
    half: f64,
    dt: f64,
    kick: bool,
    drift: bool,
}

/// One chunk of particles for the sums, from particle `i0` on.
struct GatherJob<'a> {
    i0: usize,
    f: &'a mut [Vec3],
    t: &'a mut [Vec3],
    v: &'a mut [Vec3],
    w: &'a mut [Vec3],
    x: &'a mut [Vec3],
    m: &'a [f64],
    im: &'a [f64],
    ii: &'a [f64],
}

/// [`gather_chunk`] compiled for AVX2 (VEX forms of the same operations, same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gather_chunk_avx2(c: &GatherContext, job: GatherJob) -> f64 {
    gather_chunk(c, job)
}

/// Each particle's sum (its own pairs, its wall contacts, its partners' shares, gravity; in
/// that order), the closing half kick, and with `drift` the next step's opening half kick
/// and drift; returns the chunk's largest squared displacement since the last build.
#[inline(always)]
fn gather_chunk(c: &GatherContext, job: GatherJob) -> f64 {
    let GatherJob {
        i0,
        f,
        t,
        v,
        w,
        x,
        m,
        im,
        ii,
    } = job;
    let (wall_contacts, half, dt) = (c.wall_contacts, c.half, c.dt);
    let mut wk = wall_contacts.partition_point(|c| (c.particle as usize) < i0);
    let mut max_d2 = 0.0f64;
    for l in 0..f.len() {
        let i = i0 + l;
        let mut fs = f[l];
        let mut ts = t[l];
        while wk < wall_contacts.len() && wall_contacts[wk].particle as usize == i {
            fs += wall_contacts[wk].force;
            ts += wall_contacts[wk].torque;
            wk += 1;
        }
        let shares = &c.shares[c.rev_start[i] as usize..c.rev_start[i + 1] as usize];
        for o in shares {
            let v = |c: usize| f64::from_bits(o[c].load(Ordering::Relaxed));
            fs += Vec3::new(v(0), v(1), v(2));
            ts += Vec3::new(v(3), v(4), v(5));
        }
        fs += c.g * m[l];
        f[l] = fs;
        t[l] = ts;
        if c.kick {
            v[l] += fs * (half / m[l]);
            w[l] += ts * (ii[l] * half);
        }
        if c.drift {
            // The next step's `kick_drift`, operation for operation.
            v[l] += fs * (im[l] * half);
            w[l] += ts * (ii[l] * half);
            x[l] += v[l] * dt;
            max_d2 = max_d2.max((x[l] - c.ref_pos[i]).norm_squared());
        }
    }
    max_d2
}

/// Each wall's load: the sum of its contacts' reactions, seen at its own location.
fn sum_wall_loads(walls: &mut [Wall], contacts: &[WallContact], shift_table: &[Vec3; 27]) {
    for w in walls.iter_mut() {
        w.load = WallLoad::default();
    }
    for c in contacts {
        let w = &mut walls[c.wall as usize];
        // The wall sees the contact at its own (unshifted) location.
        let r = c.point - shift_table[c.shift as usize] - w.state.origin;
        w.load.force -= c.force;
        w.load.torque += r.cross(&(-c.force));
        w.load.contacts += 1;
    }
}

/// Wall candidates per parallel job.
const WALL_CHUNK: usize = 64;

/// A wall job's output buffers.
#[derive(Debug, Default)]
struct WallBuf {
    out: Vec<WallContact>,
    hits: Vec<MeshContact>,
    /// The candidate triangles that can touch this step.
    near: Vec<u32>,
}

/// What the wall-contact loop reads.
struct WallContext<'a> {
    pos: &'a [Vec3],
    vel: &'a [Vec3],
    omega: &'a [Vec3],
    radius: &'a [f64],
    mass: &'a [f64],
    material: &'a [u16],
    mats: &'a MaterialTable,
    shift_table: &'a [Vec3; 27],
    dt: f64,
    short: &'a AtomicU64,
    walls: &'a [Wall],
    max_gap: f64,
    /// Last step's contacts, sorted by (particle, wall, image), for their histories.
    old: &'a [WallContact],
    tris: &'a [u32],
    /// Per candidate triangle, the lower bound on its distance at the reference positions.
    dist_bound: &'a [f64],
    ref_pos: &'a [Vec3],
    /// Per wall, how far it has moved since its last build.
    wall_moved: &'a [f64],
    candidates: &'a [WallCandidate],
}

/// The wall-contact loop over all candidates, with the resolved kernel.
struct WallLoop<'a, 'b> {
    ctx: &'a WallContext<'a>,
    bufs: &'b mut [WallBuf],
}

impl KernelUser for WallLoop<'_, '_> {
    type Output = ();

    fn run<N: NormalSide, T: TangentialSide, R: RollingSide>(self, kernel: Kernel<N, T, R>) {
        let ctx = self.ctx;
        ctx.candidates
            .par_chunks(WALL_CHUNK)
            .zip(self.bufs.par_iter_mut())
            .for_each(|(chunk, buf)| wall_chunk(&kernel, ctx, chunk, buf));
    }
}

/// The contacts of one chunk of wall candidates, in candidate order, into `buf.out`.
fn wall_chunk<N: NormalSide, T: TangentialSide, R: RollingSide>(
    law: &Kernel<N, T, R>,
    x: &WallContext,
    chunk: &[WallCandidate],
    buf: &mut WallBuf,
) {
    let (out, mesh_hits, near) = (&mut buf.out, &mut buf.hits, &mut buf.near);
    out.clear();
    let old = x.old;
    // Candidates and old contacts are both sorted by (particle, wall, image): a cursor walks
    // the old ones along (one search per chunk, not per candidate).
    let mut lo = chunk.first().map_or(0, |c| {
        let key = (c.particle, c.wall, c.shift);
        old.partition_point(|o| (o.particle, o.wall, o.shift) < key)
    });
    for c in chunk {
        let i = c.particle as usize;
        let w = &x.walls[c.wall as usize];
        let shift = x.shift_table[c.shift as usize];
        let centre = x.pos[i] + shift;
        let r = x.radius[i];
        mesh_hits.clear();
        match &w.shape {
            WallShape::Plane { .. } => {
                let (pt, nrm) = w.current_plane().expect("plane");
                let d = (centre - pt).dot(&nrm);
                if d < r + x.max_gap {
                    mesh_hits.push(MeshContact {
                        point: centre - nrm * d,
                        normal: nrm,
                        distance: d,
                        feature: crate::mesh::Feature::Face(0),
                        triangle: 0,
                    });
                }
            }
            WallShape::Mesh(mesh) => {
                let (a, b) = (c.tri_start as usize, c.tri_end as usize);
                // A triangle at distance d from the reference position is at least d less
                // both displacements away now: those beyond touching reach are skipped, and
                // so are only triangles that `sphere_contacts` would reject (a NaN keeps all).
                let moved = x
                    .ref_pos
                    .get(i)
                    .map_or(f64::INFINITY, |x0| (x.pos[i] - x0).norm())
                    + x.wall_moved
                        .get(c.wall as usize)
                        .copied()
                        .unwrap_or(f64::INFINITY);
                let reach = r + x.max_gap + BOX_TEST_SLACK_M + moved;
                near.clear();
                near.extend(
                    x.tris[a..b]
                        .iter()
                        .zip(&x.dist_bound[a..b])
                        .filter(|&(_, &d)| reach.is_nan() || d < reach)
                        .map(|(&t, _)| t),
                );
                mesh.sphere_contacts(&w.positions, centre, r + x.max_gap, near, mesh_hits);
            }
        }
        // Old contacts of this (particle, wall, image), for history matching.
        let key = (c.particle, c.wall, c.shift);
        while lo < old.len() && (old[lo].particle, old[lo].wall, old[lo].shift) < key {
            lo += 1;
        }
        let mut hi = lo;
        while hi < old.len() && (old[hi].particle, old[hi].wall, old[hi].shift) == key {
            hi += 1;
        }
        let mut used = [false; 8];
        for hit in mesh_hits.iter() {
            let overlap = r - hit.distance;
            let pp = x.mats.pair(x.material[i], w.material);
            let fresh = ContactHistory::default();
            let prior = old[lo..hi]
                .iter()
                .find(|o| o.normal.dot(&hit.normal) > 0.5)
                .map_or(&fresh, |o| &o.hist);
            if !law.is_active(overlap, prior, pp, r) {
                continue;
            }
            // Carry the history of the old contact whose normal is closest (within 60°): a
            // sphere rolling from a face onto an edge keeps its springs.
            let mut best: Option<(usize, f64)> = None;
            for (slot, o) in old[lo..hi].iter().enumerate() {
                let cos = o.normal.dot(&hit.normal);
                if cos > 0.5
                    && !used.get(slot).copied().unwrap_or(false)
                    && best.is_none_or(|b| cos > b.1)
                {
                    best = Some((slot, cos));
                }
            }
            let mut h = match best {
                Some((slot, _)) => {
                    if slot < used.len() {
                        used[slot] = true;
                    }
                    old[lo + slot].hist
                }
                None => ContactHistory::default(),
            };
            let n = hit.normal;
            let lever = r - overlap;
            let wi = x.omega[i];
            let vwall = w.state.velocity_at(&(hit.point - shift));
            let vrel = x.vel[i] - (wi * lever).cross(&n) - vwall;
            let vn = vrel.dot(&n);
            let k_in = ContactKinematics {
                normal: n,
                overlap,
                r_eff: r,
                m_eff: x.mass[i],
                vn,
                vt: vrel - n * vn,
                omega_rel: wi - w.state.angular_velocity,
            };
            let cf = law.evaluate(&k_in, pp, &mut h, x.dt);
            let arm = n.cross(&cf.tangential);
            out.push(WallContact {
                particle: c.particle,
                wall: c.wall,
                shift: c.shift,
                normal: n,
                point: hit.point,
                overlap,
                hist: h,
                force: n * cf.normal + cf.tangential,
                torque: -arm * lever + cf.rolling_torque,
            });
        }
        let ended = (hi - lo).saturating_sub(used.iter().filter(|u| **u).count());
        if ended > 0 {
            for o in &old[lo..hi] {
                if o.hist.steps < 10
                    && !mesh_hits
                        .iter()
                        .any(|m| m.normal.dot(&o.normal) > 0.5 && r > m.distance)
                {
                    x.short.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
}

/// A particle's state as the pair loop reads it: shared between threads, and written in
/// place by the one-pass step once no pair still to be computed reads it (see `gather_swept`).
#[repr(transparent)]
struct Shared<T>(std::cell::UnsafeCell<T>);

// SAFETY: every write goes through `Shared::set`, whose callers guarantee that no other
// thread reads or writes that slot meanwhile.
unsafe impl<T: Send> Sync for Shared<T> {}

impl<T: Copy> Shared<T> {
    /// A view that may be written (through `set`) while it is shared.
    fn from_mut(s: &mut [T]) -> &[Shared<T>] {
        // SAFETY: `Shared<T>` is a transparent `UnsafeCell<T>`, laid out as `T`, and the
        // exclusive borrow is held for the view's lifetime.
        unsafe { &*(s as *mut [T] as *const [Shared<T>]) }
    }

    /// A read-only view (`set` must never be called on it).
    fn from_ref(s: &[T]) -> &[Shared<T>] {
        // SAFETY: as `from_mut`; nothing writes through this view.
        unsafe { &*(s as *const [T] as *const [Shared<T>]) }
    }

    #[inline(always)]
    fn get(&self) -> T {
        // SAFETY: no write to this slot runs meanwhile (the contract of `set`).
        unsafe { *self.0.get() }
    }

    /// Writes the slot.
    ///
    /// # Safety
    /// No other thread may read or write this slot until the writing thread synchronises
    /// with it (a rayon join or the end of a parallel loop).
    #[inline(always)]
    unsafe fn set(&self, v: T) {
        // SAFETY: the caller's contract.
        unsafe { *self.0.get() = v }
    }
}

/// What the pair loop reads: particle state, pair lists and the law's constants.
struct PairContext<'a> {
    pos: &'a [Shared<Vec3>],
    vel: &'a [Shared<Vec3>],
    omega: &'a [Shared<Vec3>],
    radius: &'a [f64],
    mass: &'a [f64],
    material: &'a [u16],
    mats: &'a MaterialTable,
    shift_table: &'a [Vec3; 27],
    dt: f64,
    simd: SimdLimit,
    short: &'a AtomicU64,
    start: &'a [u32],
    js: &'a [u32],
    shifts: &'a [u8],
    rev_slot: &'a [u32],
    shares: &'a [PartnerShare],
}

/// One chunk of owners and the pair and particle slices it writes.
struct PairJob<'a> {
    i0: usize,
    hist: HistorySlice<'a>,
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    /// The block's share ring (one-pass step), else empty.
    ring: &'a [PartnerShare],
}

/// The pair loop over all chunks, run with the resolved kernel; returns the active contacts.
struct PairLoop<'a, 'b> {
    ctx: &'a PairContext<'a>,
    all: PairJob<'b>,
}

/// Owners per pair job.
const PAIR_CHUNK: usize = 128;

/// Runs `leaf` on `job` cut into pieces of `PAIR_CHUNK` owners (the last one shorter), by
/// recursive halving with `rayon::join` (no list of jobs to allocate); returns the sum.
fn split_jobs(c: &PairContext, job: PairJob, leaf: &(impl Fn(PairJob) -> usize + Sync)) -> usize {
    let owners = job.force.len();
    if owners <= PAIR_CHUNK {
        return leaf(job);
    }
    let mid = (owners / PAIR_CHUNK).div_ceil(2) * PAIR_CHUNK;
    let PairJob {
        i0,
        hist,
        force,
        torque,
        ring,
    } = job;
    let len = (c.start[i0 + mid] - c.start[i0]) as usize;
    let (h0, h1) = hist.split_at(len);
    let (f0, f1) = force.split_at_mut(mid);
    let (t0, t1) = torque.split_at_mut(mid);
    let (a, b) = rayon::join(
        || {
            let job = PairJob {
                i0,
                hist: h0,
                force: f0,
                torque: t0,
                ring,
            };
            split_jobs(c, job, leaf)
        },
        || {
            let job = PairJob {
                i0: i0 + mid,
                hist: h1,
                force: f1,
                torque: t1,
                ring,
            };
            split_jobs(c, job, leaf)
        },
    );
    a + b
}

impl KernelUser for PairLoop<'_, '_> {
    type Output = usize;

    fn run<N: NormalSide, T: TangentialSide, R: RollingSide>(
        self,
        kernel: Kernel<N, T, R>,
    ) -> usize {
        let ctx = self.ctx;
        split_jobs(ctx, self.all, &|job| pair_chunk(&kernel, ctx, job))
    }

    fn run_lanes<L: LaneLaw>(self, kernel: L) -> usize {
        let ctx = self.ctx;
        split_jobs(ctx, self.all, &|job| pair_chunk_lanes(&kernel, ctx, job))
    }
}

/// Contacts gathered for the lane kernels, at most this many at a time.
const BATCH: usize = 64;

/// Entries of a batch column: the batch and room for a short last lane group's padding.
const BATCH_PADDED: usize = BATCH + MAX_LANES - 1;

/// One f64 field of the batched contacts.
type Column = [f64; BATCH_PADDED];

/// Pairs of a chunk within touching distance (`|d|² < (ri + rj)²`) or touching in the last
/// step, with what their kinematics need, gathered by the scalar pass for the lane pass (which
/// takes the square roots and divisions on all lanes at once).
struct Batch {
    len: usize,
    // The lane pass loads the f64 columns a lane group at a time (component by component
    // for vectors), so they are stored column by column, padded for a short last group.
    d: [Column; 3],
    dist2: Column,
    ri: Column,
    rj: Column,
    mi: Column,
    mj: Column,
    dv: [Column; 3],
    wi: [Column; 3],
    wj: [Column; 3],
    pair: [(u16, u16); BATCH],
    kl: [u32; BATCH],
    slot: [u32; BATCH],
    owner: [u32; BATCH],
}

impl Batch {
    /// Repeats the last contact in the `lanes - 1` entries after it, so that a short last
    /// lane group loads finite values of a real contact (its extra lanes are not kept).
    #[inline(always)]
    fn pad(&mut self, lanes: usize) {
        let Some(last) = self.len.checked_sub(1) else {
            return;
        };
        let end = self.len + lanes - 1;
        for col in [
            &mut self.dist2,
            &mut self.ri,
            &mut self.rj,
            &mut self.mi,
            &mut self.mj,
        ]
        .into_iter()
        .chain(&mut self.d)
        .chain(&mut self.dv)
        .chain(&mut self.wi)
        .chain(&mut self.wj)
        {
            let v = col[last];
            col[self.len..end].fill(v);
        }
    }

    fn new() -> Box<Self> {
        Box::new(Batch {
            len: 0,
            d: [[0.0; BATCH_PADDED]; 3],
            dist2: [0.0; BATCH_PADDED],
            ri: [0.0; BATCH_PADDED],
            rj: [0.0; BATCH_PADDED],
            mi: [0.0; BATCH_PADDED],
            mj: [0.0; BATCH_PADDED],
            dv: [[0.0; BATCH_PADDED]; 3],
            wi: [[0.0; BATCH_PADDED]; 3],
            wj: [[0.0; BATCH_PADDED]; 3],
            pair: [(0, 0); BATCH],
            kl: [0; BATCH],
            slot: [0; BATCH],
            owner: [0; BATCH],
        })
    }
}

thread_local! {
    /// Each thread's batch, allocated once (no chunk allocates or clears one).
    static BATCHES: std::cell::RefCell<Box<Batch>> = std::cell::RefCell::new(Batch::new());
}

/// [`pair_chunk`] for kernels with a lane form: the scalar pass finds the pairs within
/// touching distance, the lane pass computes their kinematics (the same operations as
/// `pair_chunk`) and the law on several contacts at a time (four with AVX2, else two), and
/// the sums are taken in pair order, so the results are those of `pair_chunk` bit for bit.
fn pair_chunk_lanes<L: LaneLaw>(law: &L, c: &PairContext, job: PairJob) -> usize {
    BATCHES.with(|cell| {
        let b = &mut cell.borrow_mut();
        #[cfg(target_arch = "x86_64")]
        if c.simd >= SimdLimit::Best
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the CPU has AVX-512 F and VL, checked just above.
            return unsafe { pair_chunk_batched_avx512(law, c, job, b) };
        }
        #[cfg(target_arch = "x86_64")]
        if c.simd >= SimdLimit::Avx2 && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { pair_chunk_batched_avx2(law, c, job, b) };
        }
        // Elsewhere there is one path, two lanes, whatever the limit.
        #[cfg(not(target_arch = "x86_64"))]
        let _ = c.simd;
        pair_chunk_batched::<L, wide::f64x2>(law, c, job, b)
    })
}

/// [`pair_chunk_batched`] compiled for AVX2, on four lanes (the 256-bit and three-operand
/// VEX forms of the same SSE2 operations: no fused multiply-adds, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pair_chunk_batched_avx2<L: LaneLaw>(
    law: &L,
    c: &PairContext,
    job: PairJob,
    b: &mut Batch,
) -> usize {
    pair_chunk_batched::<L, crate::contact::lanes::F4>(law, c, job, b)
}

/// [`pair_chunk_batched_avx2`] with AVX-512 VL's 32 vector registers for the same 256-bit
/// operations (EVEX forms; fewer spills of the four-lane kernel's many live values). Eight
/// lanes in 512-bit registers measured slower on the twin (one thread, RTF 0.37-0.49 against
/// 0.42-0.57, interleaved), perhaps because a group's sliding and rolling-cap branches are
/// taken more often and a chunk's last group is mostly padding.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
fn pair_chunk_batched_avx512<L: LaneLaw>(
    law: &L,
    c: &PairContext,
    job: PairJob,
    b: &mut Batch,
) -> usize {
    pair_chunk_batched::<L, crate::contact::lanes::F4>(law, c, job, b)
}

#[inline(always)]
fn pair_chunk_batched<L: LaneLaw, F: Lane>(
    law: &L,
    c: &PairContext,
    job: PairJob,
    b: &mut Batch,
) -> usize {
    let PairJob {
        i0,
        hist,
        force,
        torque,
        ring,
    } = job;
    let k0 = c.start[i0] as usize;
    let i1 = i0 + force.len();
    let k1 = c.start[i1] as usize;
    let n = c.pos.len();
    let (pos, vel, omega) = (&c.pos[..n], &c.vel[..n], &c.omega[..n]);
    let (radius, mass, material) = (&c.radius[..n], &c.mass[..n], &c.material[..n]);
    let m = k1 - k0;
    let mut hist = hist.trimmed(m);
    let (js, shifts, slots) = (&c.js[k0..k1], &c.shifts[k0..k1], &c.rev_slot[k0..k1]);
    let start = &c.start[i0..=i1];
    force.fill(Vec3::zeros());
    torque.fill(Vec3::zeros());
    b.len = 0;
    let mut count = 0usize;
    for li in 0..force.len() {
        let i = i0 + li;
        let (xi, ri, vi, wi, mi, mati) = (
            pos[i].get(),
            radius[i],
            vel[i].get(),
            omega[i].get(),
            mass[i],
            material[i],
        );
        let (ks, ke) = (
            start[li] as usize - k0,
            (start[li + 1] as usize - k0).min(m),
        );
        for kl in ks..ke {
            let (j, shift, slot) = (js[kl] as usize, shifts[kl], slots[kl] as usize);
            let xj = if shift == NO_SHIFT {
                pos[j].get()
            } else {
                pos[j].get() + c.shift_table[shift as usize]
            };
            let d = xi - xj;
            let rj = radius[j];
            let dist2 = d.norm_squared();
            let rs = ri + rj;
            // Every candidate is written to the next free entry, which a pair keeps when it
            // is within touching distance or touched in the last step (the lane pass ends
            // such a contact): no hard-to-predict branch. (There is always a free entry: the
            // batch is flushed when it fills.)
            let keep = (dist2 < rs * rs) as usize | (hist.steps(kl) != 0) as usize;
            let e = b.len;
            let dv = vi - vel[j].get();
            let wj = omega[j].get();
            for a in 0..3 {
                b.d[a][e] = d[a];
                b.dv[a][e] = dv[a];
                b.wi[a][e] = wi[a];
                b.wj[a][e] = wj[a];
            }
            b.dist2[e] = dist2;
            b.ri[e] = ri;
            b.rj[e] = rj;
            b.mi[e] = mi;
            b.mj[e] = mass[j];
            b.pair[e] = (mati, material[j]);
            b.kl[e] = kl as u32;
            b.slot[e] = slot as u32;
            b.owner[e] = li as u32;
            b.len = e + keep;
            if b.len == BATCH {
                count += flush_lanes::<L, F>(law, c, b, &mut hist, force, torque, ring);
            }
        }
    }
    count += flush_lanes::<L, F>(law, c, b, &mut hist, force, torque, ring);
    count
}

/// Evaluates the batched pairs `F::N` at a time, then adds up the touching ones in batch
/// (= pair) order; a pair whose overlap is zero or less ends its contact, as in
/// `pair_chunk`. Returns the touching pairs.
#[inline(always)]
fn flush_lanes<L: LaneLaw, F: Lane>(
    law: &L,
    c: &PairContext,
    b: &mut Batch,
    hist: &mut HistorySlice,
    force: &mut [Vec3],
    torque: &mut [Vec3],
    ring: &[PartnerShare],
) -> usize {
    let dt = F::splat(c.dt);
    let half = F::splat(0.5);
    let mut count = 0;
    let mut e = 0;
    b.pad(F::N);
    while e < b.len {
        // The last group may be short: its missing lanes repeat its last contact, and only
        // the first `live` lanes are kept.
        let live = F::N.min(b.len - e);
        // (Plain loops: `std::array::from_fn` is not always inlined.)
        let mut q = [e; MAX_LANES];
        for (l, ql) in q.iter_mut().enumerate().take(F::N) {
            *ql = e + l.min(live - 1);
        }
        let each = |x: &Column| F::load(&x[e..]);
        let each3 = |x: &[Column; 3]| V3 {
            x: each(&x[0]),
            y: each(&x[1]),
            z: each(&x[2]),
        };
        // The kinematics of `pair_chunk`, operation for operation.
        let (ri, rj) = (each(&b.ri), each(&b.rj));
        let dist2 = each(&b.dist2);
        let dist = dist2.sqrt();
        let rs = ri + rj;
        let overlap = rs - dist;
        // `pair_chunk`'s two tests: within touching distance, and a positive overlap.
        let touching = ((rs * rs).cmp_gt(dist2) & overlap.cmp_gt(F::zero())).move_mask();
        let nrm = each3(&b.d).scale(F::splat(1.0) / dist);
        let r_eff = ri * rj / rs;
        let li = ri - half * overlap;
        let lj = rj - half * overlap;
        let (wi, wj) = (each3(&b.wi), each3(&b.wj));
        let vrel = each3(&b.dv).sub(wi.scale(li).add(wj.scale(lj)).cross(nrm));
        let vn = vrel.dot(nrm);
        let (mi, mj) = (each(&b.mi), each(&b.mj));
        let k = Kin {
            normal: nrm,
            overlap,
            r_eff,
            m_eff: mi * mj / (mi + mj),
            vn,
            vt: vrel.sub(nrm.scale(vn)),
            omega_rel: wi.sub(wj),
        };
        let pair = |q: usize| c.mats.pair(b.pair[q].0, b.pair[q].1);
        let mut pairs = [pair(e); MAX_LANES];
        let mut ks = [b.kl[e] as usize; MAX_LANES];
        for l in 1..F::N {
            pairs[l] = pair(q[l]);
            ks[l] = b.kl[q[l]] as usize;
        }
        let mut h = law.load::<F>(hist, &ks);
        let out = law.lanes(&k, li, lj, &pairs, &mut h, dt);
        for (lane, &q) in q.iter().enumerate().take(live) {
            let kl = b.kl[q] as usize;
            if touching & (1 << lane) == 0 {
                // Apart, or the overlap rounds to zero or less: as in `pair_chunk`.
                if hist.steps(kl) != 0 {
                    end_contact(hist, kl, c.short);
                    let slot = share_at(c.shares, ring, b.slot[q]);
                    store_share(slot, Vec3::zeros(), Vec3::zeros());
                }
                continue;
            }
            count += 1;
            law.store_lane(hist, kl, &h, lane);
            hist.count_step(kl);
            let f = Vec3::from(out.force.lane(lane));
            let o = b.owner[q] as usize;
            force[o] += f;
            torque[o] += Vec3::from(out.torque_i.lane(lane));
            store_share(
                share_at(c.shares, ring, b.slot[q]),
                -f,
                Vec3::from(out.torque_j.lane(lane)),
            );
        }
        e += F::N;
    }
    b.len = 0;
    count
}

/// Forces of the pairs owned by one chunk of particles.
#[inline(always)]
fn pair_chunk<N: NormalSide, T: TangentialSide, R: RollingSide>(
    law: &Kernel<N, T, R>,
    c: &PairContext,
    job: PairJob,
) -> usize {
    let PairJob {
        i0,
        hist,
        force,
        torque,
        ring,
    } = job;
    let k0 = c.start[i0] as usize;
    let i1 = i0 + force.len();
    let k1 = c.start[i1] as usize;
    // Slices of equal, known length let the compiler drop repeated bounds checks.
    let n = c.pos.len();
    let (pos, vel, omega) = (&c.pos[..n], &c.vel[..n], &c.omega[..n]);
    let (radius, mass, material) = (&c.radius[..n], &c.mass[..n], &c.material[..n]);
    let m = k1 - k0;
    let mut hist = hist.trimmed(m);
    let (js, shifts, slots) = (&c.js[k0..k1], &c.shifts[k0..k1], &c.rev_slot[k0..k1]);
    let start = &c.start[i0..=i1];
    let mut count = 0usize;
    for (li, (fi, ti)) in force.iter_mut().zip(torque.iter_mut()).enumerate() {
        let i = i0 + li;
        let (xi, ri, vi, wi, mi, mati) = (
            pos[i].get(),
            radius[i],
            vel[i].get(),
            omega[i].get(),
            mass[i],
            material[i],
        );
        let mut fsum = Vec3::zeros();
        let mut tsum = Vec3::zeros();
        let (ks, ke) = (
            start[li] as usize - k0,
            (start[li + 1] as usize - k0).min(m),
        );
        for kl in ks..ke {
            let (j, shift, slot) = (js[kl] as usize, shifts[kl], slots[kl]);
            let xj = if shift == NO_SHIFT {
                pos[j].get()
            } else {
                pos[j].get() + c.shift_table[shift as usize]
            };
            let d = xi - xj;
            let rj = radius[j];
            let dist2 = d.norm_squared();
            let rs = ri + rj;
            let slot = share_at(c.shares, ring, slot);
            let was = hist.steps(kl) != 0;
            if dist2 >= rs * rs && !law.acts_at_gap() {
                if was {
                    end_contact(&mut hist, kl, c.short);
                    store_share(slot, Vec3::zeros(), Vec3::zeros());
                }
                continue;
            }
            let dist = dist2.sqrt();
            let nrm = d * (1.0 / dist);
            let overlap = rs - dist;
            let pp = c.mats.pair(mati, material[j]);
            let r_eff = ri * rj / rs;
            let mut h = law.load(&hist, kl);
            if !law.is_active(overlap, &h, pp, r_eff) {
                if was {
                    end_contact(&mut hist, kl, c.short);
                    store_share(slot, Vec3::zeros(), Vec3::zeros());
                }
                continue;
            }
            let li_ = ri - 0.5 * overlap;
            let lj = rj - 0.5 * overlap;
            let wj = omega[j].get();
            let vrel = vi - vel[j].get() - (wi * li_ + wj * lj).cross(&nrm);
            let vn = vrel.dot(&nrm);
            let mj = mass[j];
            let k_in = ContactKinematics {
                normal: nrm,
                overlap,
                r_eff,
                m_eff: mi * mj / (mi + mj),
                vn,
                vt: vrel - nrm * vn,
                omega_rel: wi - wj,
            };
            let cf = law.evaluate(&k_in, pp, &mut h, c.dt);
            law.store(&mut hist, kl, &h);
            let arm = nrm.cross(&cf.tangential);
            let f = nrm * cf.normal + cf.tangential;
            fsum += f;
            tsum += -arm * li_ + cf.rolling_torque;
            store_share(slot, -f, -arm * lj - cf.rolling_torque);
            count += 1;
        }
        *fi = fsum;
        *ti = tsum;
    }
    count
}

/// Particles per thread from which `run` takes the one-pass step on several threads: below,
/// the bed fits in cache and the two-pass step's finer work sharing wins (case A, 2
/// threads, quiet machine: 20,000 particles 75-81 ns per particle-step two-pass against
/// 106-114 one-pass; 160,000 particles 131 against 105). The 40,000 bed no longer fits:
/// two-pass 200 and 211 ns against one-pass 173 and 199 (medians of interleaved rounds in
/// two runs of `examples/step_paths.rs`, loaded machine). On one thread the one-pass step is
/// never slower.
const SWEEP_MIN_PER_THREAD: usize = 20_000;

/// Particles per block of the one-pass step, about: enough that the particles deferred to
/// after all blocks (those with a pair owned by an earlier block, about one slab of cells)
/// are few.
const SWEEP_BLOCK: usize = 16_384;

/// A particle whose lowest pair owner lies more than this many places before it is done
/// after all blocks too, so that the slots in a block's ring stay few (in cache): pairs
/// across an x-periodic seam, say.
const SWEEP_REACH: usize = 4096;

/// How the one-pass step cuts the particles into blocks.
#[derive(Debug)]
struct SweepPlan {
    /// Thread count it was made for.
    threads: usize,
    /// Pair count it was made for.
    pairs: usize,
    /// Block b is particles `starts[b]..starts[b + 1]`.
    starts: Vec<u32>,
    /// Whether a particle's pairs are all owned within its own block (and near it), so its
    /// sum is complete when the block's sweep has passed it.
    ready: Vec<bool>,
    /// Per pair, where its partner's share goes: `RING_SLOT | slot` (the block's ring, in
    /// cache: the partner is summed within the block) or the slot in the shared array.
    dest: Vec<u32>,
    /// Ring length, a power of two above the most partner slots in flight at a time.
    ring: usize,
}

impl SweepPlan {
    /// Blocks of about equal work (pairs plus particles), a few per thread (one for one
    /// thread: nothing is deferred).
    fn new(pl: &PairList, n: usize, threads: usize) -> Self {
        let nb = if threads <= 1 {
            1
        } else {
            threads * n.div_ceil(threads * SWEEP_BLOCK).max(2)
        };
        let cost = |i: usize| pl.start[i] as usize + i;
        let total = cost(n);
        let mut starts = vec![0u32];
        for b in 1..nb {
            let target = total * b / nb;
            let (mut lo, mut hi) = (*starts.last().unwrap_or(&0) as usize, n);
            while lo < hi {
                let mid = (lo + hi) / 2;
                if cost(mid) < target {
                    lo = mid + 1;
                } else {
                    hi = mid;
                }
            }
            starts.push(lo as u32);
        }
        starts.push(n as u32);
        // A pair's owner is its lower index, so the first owner seen is the lowest.
        let mut min_owner = vec![u32::MAX; n];
        for i in 0..n {
            for &j in &pl.j[pl.start[i] as usize..pl.start[i + 1] as usize] {
                let o = &mut min_owner[j as usize];
                if *o == u32::MAX {
                    *o = i as u32;
                }
            }
        }
        let mut ready = vec![true; n];
        for w in starts.windows(2) {
            for j in w[0] as usize..w[1] as usize {
                let o = min_owner[j];
                ready[j] = o == u32::MAX || (o >= w[0] && j - o as usize <= SWEEP_REACH);
            }
        }
        // The pairs fit the flag bit: 2^31 pairs would take some 200 GB.
        let ringable = pl.j.len() < RING_SLOT as usize;
        let dest: Vec<u32> =
            pl.j.iter()
                .zip(&pl.rev_slot)
                .map(|(&j, &slot)| {
                    if ringable && ready[j as usize] {
                        slot | RING_SLOT
                    } else {
                        slot
                    }
                })
                .collect();
        // Ring slots in flight while a chunk a..e runs: those of ready partners not yet
        // summed, all at or after a and at most the highest ready partner seen so far.
        let mut span = 1usize;
        for w in starts.windows(2) {
            let (lo, hi) = (w[0] as usize, w[1] as usize);
            let mut top = 0usize;
            let mut a = lo;
            while a < hi {
                let e = (a + PAIR_CHUNK).min(hi);
                for i in a..e {
                    let (k0, k1) = (pl.start[i] as usize, pl.start[i + 1] as usize);
                    for &j in &pl.j[k0..k1] {
                        if ready[j as usize] {
                            top = top.max(j as usize + 1);
                        }
                    }
                }
                let live = pl.rev_start[top.max(a)] as usize - pl.rev_start[a] as usize;
                span = span.max(live);
                a = e;
            }
        }
        Self {
            threads,
            pairs: pl.j.len(),
            starts,
            ready,
            dest,
            ring: span.next_power_of_two(),
        }
    }
}

/// The particle state the one-pass step advances in place.
#[derive(Clone, Copy)]
struct SweptState<'a> {
    pos: &'a [Shared<Vec3>],
    vel: &'a [Shared<Vec3>],
    omega: &'a [Shared<Vec3>],
    mass: &'a [f64],
    inv_mass: &'a [f64],
    inv_inertia: &'a [f64],
}

/// The one-pass step over all blocks, run with the resolved kernel; returns the active
/// contacts and the largest squared displacement.
struct Sweep<'a> {
    ctx: &'a PairContext<'a>,
    gather: &'a GatherContext<'a>,
    state: SweptState<'a>,
    plan: &'a SweepPlan,
    hist: HistorySlice<'a>,
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
}

/// One block's share of a [`Sweep`]: its pair histories and the slices of its particles.
struct SweepBlock<'a> {
    lo: usize,
    hist: Option<HistorySlice<'a>>,
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
}

impl KernelUser for Sweep<'_> {
    type Output = (usize, f64);

    fn run<N: NormalSide, T: TangentialSide, R: RollingSide>(
        self,
        kernel: Kernel<N, T, R>,
    ) -> (usize, f64) {
        let ctx = self.ctx;
        self.execute(&|job| pair_chunk(&kernel, ctx, job))
    }

    fn run_lanes<L: LaneLaw>(self, kernel: L) -> (usize, f64) {
        let ctx = self.ctx;
        self.execute(&|job| pair_chunk_lanes(&kernel, ctx, job))
    }
}

impl Sweep<'_> {
    fn execute(self, leaf: &(impl Fn(PairJob) -> usize + Sync)) -> (usize, f64) {
        let Sweep {
            ctx,
            gather,
            state,
            plan,
            mut hist,
            mut force,
            mut torque,
        } = self;
        let mut blocks = Vec::with_capacity(plan.starts.len() - 1);
        for w in plan.starts.windows(2) {
            let (lo, hi) = (w[0] as usize, w[1] as usize);
            let len = hi - lo;
            let (h0, h1) = hist.split_at((ctx.start[hi] - ctx.start[lo]) as usize);
            hist = h1;
            fn cut<'a>(s: &mut &'a mut [Vec3], len: usize) -> &'a mut [Vec3] {
                let (a, b) = std::mem::take(s).split_at_mut(len);
                *s = b;
                a
            }
            blocks.push(SweepBlock {
                lo,
                hist: Some(h0),
                force: cut(&mut force, len),
                torque: cut(&mut torque, len),
            });
        }
        let (active, swept) = blocks
            .par_iter_mut()
            .map(|b| {
                RINGS.with(|cell| {
                    let ring = &mut cell.borrow_mut();
                    if ring.len() < plan.ring {
                        ring.resize_with(plan.ring, Default::default);
                    }
                    sweep_block(ctx, gather, state, plan, b, &ring[..plan.ring], leaf)
                })
            })
            .reduce(|| (0, 0.0), |x, y| (x.0 + y.0, x.1.max(y.1)));
        let deferred = blocks
            .par_iter_mut()
            .map(|b| {
                let hi = b.lo + b.force.len();
                gather_swept_dispatch(gather, state, plan, b, b.lo, hi, None)
            })
            .reduce(|| 0.0, f64::max);
        (active, swept.max(deferred))
    }
}

thread_local! {
    /// Each thread's share ring for the one-pass step: all zero between blocks (every slot
    /// written in a block is read and cleared in it).
    static RINGS: std::cell::RefCell<Vec<PartnerShare>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// One block of the one-pass step: per chunk of owners, the pair forces (the owners' sums
/// into a chunk buffer, ready partners' shares into the ring), then the ready particles'
/// sums, kicks and drifts; deferred particles' own sums are kept in the force array.
fn sweep_block(
    ctx: &PairContext,
    gather: &GatherContext,
    state: SweptState,
    plan: &SweepPlan,
    b: &mut SweepBlock,
    ring: &[PartnerShare],
    leaf: &impl Fn(PairJob) -> usize,
) -> (usize, f64) {
    let mut hist = b.hist.take().expect("one sweep per block");
    let hi = b.lo + b.force.len();
    let (mut active, mut d2) = (0, 0.0f64);
    let mut own_f = [Vec3::zeros(); PAIR_CHUNK];
    let mut own_t = [Vec3::zeros(); PAIR_CHUNK];
    let mut a = b.lo;
    while a < hi {
        let e = (a + PAIR_CHUNK).min(hi);
        let (h0, h1) = hist.split_at((ctx.start[e] - ctx.start[a]) as usize);
        hist = h1;
        active += leaf(PairJob {
            i0: a,
            hist: h0,
            force: &mut own_f[..e - a],
            torque: &mut own_t[..e - a],
            ring,
        });
        let own = (&own_f[..e - a], &own_t[..e - a]);
        d2 = d2.max(gather_swept_dispatch(
            gather,
            state,
            plan,
            b,
            a,
            e,
            Some((own, ring)),
        ));
        a = e;
    }
    (active, d2)
}

/// The owners' sums of a chunk and the block's ring, for the ready particles' sums.
type ChunkSums<'a> = Option<((&'a [Vec3], &'a [Vec3]), &'a [PartnerShare])>;

/// [`gather_swept`] in its AVX2 build where the CPU has it.
fn gather_swept_dispatch(
    c: &GatherContext,
    s: SweptState,
    plan: &SweepPlan,
    b: &mut SweepBlock,
    lo: usize,
    hi: usize,
    chunk: ChunkSums,
) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { gather_swept_avx2(c, s, plan, b, lo, hi, chunk) };
    }
    gather_swept(c, s, plan, b, lo, hi, chunk)
}

/// [`gather_swept`] compiled for AVX2 (VEX forms of the same operations, same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gather_swept_avx2(
    c: &GatherContext,
    s: SweptState,
    plan: &SweepPlan,
    b: &mut SweepBlock,
    lo: usize,
    hi: usize,
    chunk: ChunkSums,
) -> f64 {
    gather_swept(c, s, plan, b, lo, hi, chunk)
}

/// [`gather_chunk`] with kick and drift, advancing the particles in place (the same
/// operations in the same order). With `chunk` (the owners'
/// sums of `lo..hi` and the ring), for the ready particles of the chunk, the deferred ones'
/// sums being kept for later; without, for the deferred particles of `lo..hi`. Returns the
/// largest squared displacement.
#[inline(always)]
fn gather_swept(
    c: &GatherContext,
    s: SweptState,
    plan: &SweepPlan,
    b: &mut SweepBlock,
    lo: usize,
    hi: usize,
    chunk: ChunkSums,
) -> f64 {
    let (wall_contacts, half, dt) = (c.wall_contacts, c.half, c.dt);
    let mut wk = wall_contacts.partition_point(|c| (c.particle as usize) < lo);
    let mut max_d2 = 0.0f64;
    for i in lo..hi {
        let l = i - b.lo;
        let (mut fs, mut ts) = match chunk {
            Some(((f, t), _)) => (f[i - lo], t[i - lo]),
            None => (b.force[l], b.torque[l]),
        };
        if plan.ready[i] != chunk.is_some() {
            if chunk.is_some() {
                // Deferred: its own sum waits in the force array.
                b.force[l] = fs;
                b.torque[l] = ts;
            }
            while wk < wall_contacts.len() && wall_contacts[wk].particle as usize == i {
                wk += 1;
            }
            continue;
        }
        while wk < wall_contacts.len() && wall_contacts[wk].particle as usize == i {
            fs += wall_contacts[wk].force;
            ts += wall_contacts[wk].torque;
            wk += 1;
        }
        let (r0, r1) = (c.rev_start[i] as usize, c.rev_start[i + 1] as usize);
        match chunk {
            Some((_, ring)) => {
                let mask = ring.len() - 1;
                for slot in r0..r1 {
                    let o = &ring[slot & mask];
                    let v = |c: usize| f64::from_bits(o[c].load(Ordering::Relaxed));
                    fs += Vec3::new(v(0), v(1), v(2));
                    ts += Vec3::new(v(3), v(4), v(5));
                    // Cleared for the slot's next user.
                    store_share(o, Vec3::zeros(), Vec3::zeros());
                }
            }
            None => {
                for o in &c.shares[r0..r1] {
                    let v = |c: usize| f64::from_bits(o[c].load(Ordering::Relaxed));
                    fs += Vec3::new(v(0), v(1), v(2));
                    ts += Vec3::new(v(3), v(4), v(5));
                }
            }
        }
        let m = s.mass[i];
        fs += c.g * m;
        let (im, ii) = (s.inv_mass[i], s.inv_inertia[i]);
        let mut v = s.vel[i].get();
        let mut w = s.omega[i].get();
        v += fs * (half / m);
        w += ts * (ii * half);
        // The next step's `kick_drift`, operation for operation.
        v += fs * (im * half);
        w += ts * (ii * half);
        let x = s.pos[i].get() + v * dt;
        max_d2 = max_d2.max((x - c.ref_pos[i]).norm_squared());
        // SAFETY: no pair still to be computed in this step reads particle i, and no other
        // thread touches it until the sweep's parallel loop ends: a ready particle's pairs
        // are all owned within its block at or before its chunk (the block's thread computed
        // them already), and no other block has a pair with it; a deferred particle is
        // written only after every block's pairs are done. The sums of the phase after the
        // blocks read and write their own particle only.
        unsafe {
            s.vel[i].set(v);
            s.omega[i].set(w);
            s.pos[i].set(x);
        }
    }
    max_d2
}

/// Periodic images of a particle that can reach a region: (code, shift vector).
fn image_shifts(domain: &Domain, lo: Vec3, hi: Vec3) -> Vec<(u8, Vec3)> {
    let l = domain.lengths();
    let mut ranges = [[0i32; 2]; 3];
    for a in 0..3 {
        if domain.periodic[a] {
            // A particle inside the box reaches the region through image s when the shifted
            // box overlaps it.
            let s_lo = if lo[a] < domain.lo[a] { -1 } else { 0 };
            let s_hi = if hi[a] > domain.hi[a] { 1 } else { 0 };
            ranges[a] = [s_lo, s_hi];
        }
    }
    let mut out = Vec::new();
    for sz in ranges[2][0]..=ranges[2][1] {
        for sy in ranges[1][0]..=ranges[1][1] {
            for sx in ranges[0][0]..=ranges[0][1] {
                let code = crate::domain::image_code(sx, sy, sz);
                out.push((
                    code,
                    Vec3::new(sx as f64 * l.x, sy as f64 * l.y, sz as f64 * l.z),
                ));
            }
        }
    }
    out
}

/// Triangles binned on a uniform grid by their bounding box grown by the particle reach.
struct TriangleBins {
    lo: Vec3,
    size: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
    /// Each triangle's own bounding box (min, max), not grown.
    boxes: Vec<(Vec3, Vec3)>,
}

/// Slack on the bounding-box test of [`mesh_candidates`], m: far above the rounding of a
/// computed closest point, so the test never drops a triangle the exact test would keep.
const BOX_TEST_SLACK_M: f64 = 1e-9;

/// Whether `c` lies farther than `margin` outside the box (lo, hi) on some axis.
#[inline(always)]
fn outside_box(c: Vec3, lo: Vec3, hi: Vec3, margin: f64) -> bool {
    c.x < lo.x - margin
        || c.y < lo.y - margin
        || c.z < lo.z - margin
        || c.x > hi.x + margin
        || c.y > hi.y + margin
        || c.z > hi.z + margin
}

/// A wall's candidates: per particle and image the range in the two lists that follow, the
/// triangles (ascending) and a lower bound on each one's distance from the particle at its
/// reference position.
type MeshCandidates = (Vec<(u32, u8, u32, u32)>, Vec<u32>, Vec<f64>);

/// A mesh's candidate triangles for every particle (and periodic image) within its radius
/// plus `skin`. The cheap bounding-box test only skips triangles that the closest-point test
/// would reject, so the lists are those of the closest-point test alone. The distance bound
/// is the distance found less how far the particle is from its reference position.
fn mesh_candidates(
    mesh: &crate::mesh::TriMesh,
    pos: &[Vec3],
    p: &Particles,
    ref_pos: &[Vec3],
    domain: &Domain,
    r_max: f64,
    skin: f64,
) -> MeshCandidates {
    let reach = r_max + skin;
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    for v in pos {
        lo = lo.inf(v);
        hi = hi.sup(v);
    }
    lo -= Vec3::repeat(reach);
    hi += Vec3::repeat(reach);
    let bins = TriangleBins::new(mesh, pos, lo, hi, reach);
    let images = image_shifts(domain, lo, hi);
    const CHUNK: usize = 256;
    let n = p.len();
    let parts: Vec<MeshCandidates> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|chunk| {
            let (mut found, mut tris, mut bound) = (Vec::new(), Vec::new(), Vec::new());
            for i in chunk * CHUNK..((chunk + 1) * CHUNK).min(n) {
                let x = p.pos[i];
                let off = ref_pos.get(i).map_or(f64::INFINITY, |x0| (x - x0).norm());
                let r = p.radius[i] + skin;
                let rb = r + BOX_TEST_SLACK_M;
                for &(code, shift) in &images {
                    let c = x + shift;
                    if outside_box(c, lo, hi, 0.0) {
                        continue;
                    }
                    let start = tris.len() as u32;
                    for &t in bins.near(&c) {
                        let (bl, bh) = bins.boxes[t as usize];
                        if outside_box(c, bl, bh, rb) {
                            continue;
                        }
                        let [a, b, cc] = mesh.triangles()[t as usize];
                        let (q, _) = crate::mesh::closest_point_on_triangle(
                            c,
                            pos[a as usize],
                            pos[b as usize],
                            pos[cc as usize],
                        );
                        let d2 = (q - c).norm_squared();
                        if d2 < r * r {
                            tris.push(t);
                            bound.push(d2.sqrt() - off);
                        }
                    }
                    if tris.len() as u32 > start {
                        found.push((i as u32, code, start, tris.len() as u32));
                    }
                }
            }
            (found, tris, bound)
        })
        .collect();
    let mut found = Vec::with_capacity(parts.iter().map(|q| q.0.len()).sum());
    let mut tris = Vec::with_capacity(parts.iter().map(|q| q.1.len()).sum());
    let mut bound = Vec::with_capacity(tris.capacity());
    for (f, t, d) in parts {
        let off = tris.len() as u32;
        found.extend(
            f.into_iter()
                .map(|(i, code, a, b)| (i, code, a + off, b + off)),
        );
        tris.extend(t);
        bound.extend(d);
    }
    (found, tris, bound)
}

impl TriangleBins {
    fn new(mesh: &crate::mesh::TriMesh, pos: &[Vec3], lo: Vec3, hi: Vec3, reach: f64) -> Self {
        let ext = hi - lo;
        let mut size = (2.0 * reach).max(1e-9);
        // Keep the bin count bounded for large meshes relative to the particles.
        while (ext.x / size).ceil() * (ext.y / size).ceil() * (ext.z / size).ceil() > 2.0e6 {
            size *= 1.5;
        }
        let dims = [
            ((ext.x / size).ceil() as usize).max(1),
            ((ext.y / size).ceil() as usize).max(1),
            ((ext.z / size).ceil() as usize).max(1),
        ];
        let nb = dims[0] * dims[1] * dims[2];
        let clampi = |v: f64, d: usize| (v.floor().max(0.0) as usize).min(d - 1);
        let boxes: Vec<(Vec3, Vec3)> = (0..mesh.num_triangles() as u32)
            .map(|t| mesh.triangle_aabb(pos, t))
            .collect();
        // The bin ranges of each triangle's grown box, walked twice: a counting sort into
        // one flat list (triangles ascending in every bin), no list per bin.
        let ranges: Vec<[usize; 6]> = boxes
            .iter()
            .map(|&(a, b)| {
                let a = a - Vec3::repeat(reach) - lo;
                let b = b + Vec3::repeat(reach) - lo;
                [
                    clampi(a.x / size, dims[0]),
                    clampi(b.x / size, dims[0]),
                    clampi(a.y / size, dims[1]),
                    clampi(b.y / size, dims[1]),
                    clampi(a.z / size, dims[2]),
                    clampi(b.z / size, dims[2]),
                ]
            })
            .collect();
        let each_bin = |r: &[usize; 6], f: &mut dyn FnMut(usize)| {
            for z in r[4]..=r[5] {
                for y in r[2]..=r[3] {
                    for x in r[0]..=r[1] {
                        f((z * dims[1] + y) * dims[0] + x);
                    }
                }
            }
        };
        let mut start = vec![0u32; nb + 1];
        for r in &ranges {
            each_bin(r, &mut |k| start[k + 1] += 1);
        }
        for k in 0..nb {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; start[nb] as usize];
        for (t, r) in ranges.iter().enumerate() {
            each_bin(r, &mut |k| {
                items[fill[k] as usize] = t as u32;
                fill[k] += 1;
            });
        }
        Self {
            lo,
            size,
            dims,
            start,
            items,
            boxes,
        }
    }

    fn near(&self, x: &Vec3) -> &[u32] {
        let r = (x - self.lo) / self.size;
        let idx = |v: f64, d: usize| (v.floor().max(0.0) as usize).min(d - 1);
        let b = (idx(r.z, self.dims[2]) * self.dims[1] + idx(r.y, self.dims[1])) * self.dims[0]
            + idx(r.x, self.dims[0]);
        &self.items[self.start[b] as usize..self.start[b + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::closest_point_on_triangle;
    use crate::particles::ParticleInit;

    /// Particles scattered over the fork strip's box, a few of them right on its surface.
    fn particles_around(mesh: &crate::mesh::TriMesh, n: usize) -> Particles {
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        for v in mesh.vertices() {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        let mut f = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut p = Particles::default();
        for k in 0..n {
            let x = if k % 4 == 0 {
                // On a vertex of the mesh, so the closest point is at distance zero.
                mesh.vertices()[(f() * mesh.num_vertices() as f64) as usize]
            } else {
                Vec3::new(
                    lo.x - 0.05 + f() * (hi.x - lo.x + 0.1),
                    lo.y + f() * (hi.y - lo.y),
                    lo.z - 0.05 + f() * (hi.z - lo.z + 0.1),
                )
            };
            p.push(
                ParticleInit::at_rest(k as u64, x, 0.016 + 0.008 * f(), 0),
                1500.0,
            );
        }
        p
    }

    #[test]
    fn mesh_candidates_are_exactly_the_triangles_within_reach() {
        let strip = crate::shovel::ShovelSpec::fork().strip(0.2).unwrap();
        let mesh = &strip.mesh;
        let pos = mesh.vertices().to_vec();
        let p = particles_around(mesh, 600);
        let domain = Domain {
            lo: [-2.0, -0.1, -1.0],
            hi: [2.0, 0.1, 1.0],
            periodic: [false, true, false],
        };
        let skin = 0.008;
        // Half the particles away from their reference positions (a wall-only build).
        let ref_pos: Vec<Vec3> = (0..p.len())
            .map(|i| p.pos[i] + Vec3::new(0.0, 0.0, if i % 2 == 0 { 0.0 } else { 0.003 }))
            .collect();
        let (found, tris, bound) =
            mesh_candidates(mesh, &pos, &p, &ref_pos, &domain, p.max_radius(), skin);
        let images = image_shifts(&domain, Vec3::repeat(-3.0), Vec3::repeat(3.0));
        let mut expected = Vec::new();
        for i in 0..p.len() {
            let r = p.radius[i] + skin;
            for &(code, shift) in &images {
                let c = p.pos[i] + shift;
                let near: Vec<u32> = (0..mesh.num_triangles() as u32)
                    .filter(|&t| {
                        let [a, b, cc] = mesh.triangles()[t as usize];
                        let (q, _) = closest_point_on_triangle(
                            c,
                            pos[a as usize],
                            pos[b as usize],
                            pos[cc as usize],
                        );
                        (q - c).norm_squared() < r * r
                    })
                    .collect();
                if !near.is_empty() {
                    expected.push((i as u32, code, near));
                }
            }
        }
        let got: Vec<(u32, u8, Vec<u32>)> = found
            .iter()
            .map(|&(i, code, a, b)| (i, code, tris[a as usize..b as usize].to_vec()))
            .collect();
        assert!(
            expected.len() > 100,
            "too few particles near the mesh: {}",
            expected.len()
        );
        assert_eq!(got, expected);
        for &(i, code, a, b) in &found {
            let off = (p.pos[i as usize] - ref_pos[i as usize]).norm();
            let c = ref_pos[i as usize] + domain.image_shift(code);
            for k in a as usize..b as usize {
                let [ta, tb, tc] = mesh.triangles()[tris[k] as usize];
                let (q, _) = closest_point_on_triangle(
                    c,
                    pos[ta as usize],
                    pos[tb as usize],
                    pos[tc as usize],
                );
                // A lower bound on the distance from the reference position, and a tight one.
                let d = (q - c).norm();
                assert!(
                    bound[k] <= d + 1e-12,
                    "bound {} above distance {d}",
                    bound[k]
                );
                assert!(bound[k] >= d - 2.0 * off - 1e-12);
            }
        }
    }
}

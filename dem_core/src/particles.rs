//! Particle storage: a structure of arrays, one `Vec` per quantity, so the hot loops stream
//! through contiguous memory and the neighbour rebuild can reorder everything by cell.

use nalgebra::Vector3;

type Vec3 = Vector3<f64>;

/// All spheres of a simulation.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    /// User-visible identifier (stable across the reordering done by neighbour rebuilds).
    pub id: Vec<u64>,
    /// Centre position, m.
    pub pos: Vec<Vec3>,
    /// Velocity, m/s.
    pub vel: Vec<Vec3>,
    /// Angular velocity, rad/s.
    pub omega: Vec<Vec3>,
    /// Force of the current step, N.
    pub force: Vec<Vec3>,
    /// Torque of the current step, N m.
    pub torque: Vec<Vec3>,
    /// Radius, m.
    pub radius: Vec<f64>,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// 1/mass.
    pub inv_mass: Vec<f64>,
    /// 1/(moment of inertia), spheres: I = 0.4 m r².
    pub inv_inertia: Vec<f64>,
    /// Material index into the simulation's material table.
    pub material: Vec<u16>,
}

/// One sphere's initial state, for building [`Particles`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleInit {
    /// Identifier.
    pub id: u64,
    /// Centre.
    pub pos: Vec3,
    /// Radius.
    pub radius: f64,
    /// Material index.
    pub material: u16,
    /// Initial velocity.
    pub vel: Vec3,
    /// Initial angular velocity.
    pub omega: Vec3,
}

impl ParticleInit {
    /// A sphere at rest.
    pub fn at_rest(id: u64, pos: Vec3, radius: f64, material: u16) -> Self {
        Self {
            id,
            pos,
            radius,
            material,
            vel: Vec3::zeros(),
            omega: Vec3::zeros(),
        }
    }
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Appends a solid sphere of the given density.
    pub fn push(&mut self, p: ParticleInit, density: f64) {
        let m = density * 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3);
        self.id.push(p.id);
        self.pos.push(p.pos);
        self.vel.push(p.vel);
        self.omega.push(p.omega);
        self.force.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        self.radius.push(p.radius);
        self.mass.push(m);
        self.inv_mass.push(1.0 / m);
        self.inv_inertia.push(1.0 / (0.4 * m * p.radius * p.radius));
        self.material.push(p.material);
    }

    /// Index of the particle with this id (linear search; for tests and tools).
    pub fn index_of(&self, id: u64) -> Option<usize> {
        self.id.iter().position(|&x| x == id)
    }

    /// Reorders every array so that new index k holds old index `order[k]`.
    pub(crate) fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32]) {
            use rayon::prelude::*;
            let old = std::mem::take(v);
            order
                .par_iter()
                .with_min_len(4096)
                .map(|&k| old[k as usize])
                .collect_into_vec(v);
        }
        let Particles {
            id,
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
        } = self;
        // The arrays are independent: reorder them side by side.
        rayon::scope(|s| {
            s.spawn(|_| apply(id, order));
            s.spawn(|_| apply(pos, order));
            s.spawn(|_| apply(vel, order));
            s.spawn(|_| apply(omega, order));
            s.spawn(|_| apply(force, order));
            s.spawn(|_| apply(torque, order));
            s.spawn(|_| apply(radius, order));
            s.spawn(|_| apply(mass, order));
            s.spawn(|_| apply(inv_mass, order));
            s.spawn(|_| apply(inv_inertia, order));
            s.spawn(|_| apply(material, order));
        });
    }

    /// Smallest radius (∞ when empty).
    pub fn min_radius(&self) -> f64 {
        self.radius.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Largest radius (0 when empty).
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    /// Total kinetic energy, translational plus rotational, J.
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                0.5 * self.mass[i] * self.vel[i].norm_squared()
                    + 0.5 * self.omega[i].norm_squared() / self.inv_inertia[i]
            })
            .sum()
    }
}

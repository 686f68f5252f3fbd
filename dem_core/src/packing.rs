//! Random particle generation: non-overlapping random sequential insertion in a box, with a
//! radius distribution and a seeded, portable random stream (ChaCha8), so the same seed gives
//! the same packing on every machine.

use crate::particles::ParticleInit;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// How radii are drawn.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum RadiusDistribution {
    /// Every particle the same radius, m.
    Constant(f64),
    /// Uniform between two radii, m.
    Uniform([f64; 2]),
    /// A base radius times a factor uniform in [lo, hi] (EDEM's "random scale", e.g. 0.5–1.5).
    Scaled {
        /// Base radius, m.
        base: f64,
        /// Factor range.
        scale: [f64; 2],
    },
    /// Discrete classes in equal numbers (cycled), m.
    Classes(Vec<f64>),
}

impl RadiusDistribution {
    /// Smallest and largest radius it can produce.
    pub fn bounds(&self) -> (f64, f64) {
        match self {
            RadiusDistribution::Constant(r) => (*r, *r),
            RadiusDistribution::Uniform([a, b]) => (*a, *b),
            RadiusDistribution::Scaled { base, scale } => (base * scale[0], base * scale[1]),
            RadiusDistribution::Classes(c) => (
                c.iter().copied().fold(f64::INFINITY, f64::min),
                c.iter().copied().fold(0.0, f64::max),
            ),
        }
    }

    fn draw(&self, k: usize, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            RadiusDistribution::Constant(r) => *r,
            RadiusDistribution::Uniform([a, b]) => a + (b - a) * rng.random::<f64>(),
            RadiusDistribution::Scaled { base, scale } => {
                base * (scale[0] + (scale[1] - scale[0]) * rng.random::<f64>())
            }
            RadiusDistribution::Classes(c) => c[k % c.len()],
        }
    }

    /// Checks the distribution is usable.
    pub fn validate(&self) -> Result<(), String> {
        let (a, b) = self.bounds();
        if let RadiusDistribution::Classes(c) = self {
            if c.is_empty() {
                return Err("radius classes must not be empty".into());
            }
        }
        if !(a.is_finite() && b.is_finite() && a > 0.0 && b >= a) {
            return Err(format!(
                "radius distribution {self:?} must give positive finite radii with min <= max"
            ));
        }
        Ok(())
    }
}

/// Errors of the generator.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PackingError {
    /// The box cannot hold the requested particles.
    #[error("placed only {placed} of {requested} particles in the box after {attempts} attempts: enlarge the box, request fewer particles (random insertion reaches a solid fraction of about 0.3), or let them settle from a taller box")]
    TooDense {
        /// Placed.
        placed: usize,
        /// Requested.
        requested: usize,
        /// Attempts made.
        attempts: usize,
    },
    /// Bad parameters.
    #[error("{0}")]
    Invalid(String),
}

/// Places `count` non-overlapping spheres fully inside the box [lo, hi], ids from `first_id`.
pub fn random_box(
    lo: Vec3,
    hi: Vec3,
    count: usize,
    radii: &RadiusDistribution,
    material: u16,
    seed: u64,
    first_id: u64,
) -> Result<Vec<ParticleInit>, PackingError> {
    radii.validate().map_err(PackingError::Invalid)?;
    let (_, r_max) = radii.bounds();
    let ext = hi - lo;
    if !(ext.iter().all(|e| e.is_finite() && *e > 2.0 * r_max)) {
        return Err(PackingError::Invalid(format!(
            "box {lo:?}..{hi:?} must be larger than a particle diameter ({}) on every axis",
            2.0 * r_max
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cell = 2.0 * r_max;
    let dims = [
        (ext.x / cell).ceil() as usize,
        (ext.y / cell).ceil() as usize,
        (ext.z / cell).ceil() as usize,
    ];
    let total_cells = dims[0].saturating_mul(dims[1]).saturating_mul(dims[2]);
    if total_cells > 50_000_000 {
        return Err(PackingError::Invalid(
            "box too large for the particle size".into(),
        ));
    }
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); total_cells];
    let idx = |p: &Vec3| {
        let c = |a: usize| (((p[a] - lo[a]) / cell) as usize).min(dims[a] - 1);
        (c(2) * dims[1] + c(1)) * dims[0] + c(0)
    };
    let mut out: Vec<ParticleInit> = Vec::with_capacity(count);
    let max_attempts = 200 * count + 1000;
    let mut attempts = 0;
    // A radius is kept until it is placed: redrawing after a failed try would favour small
    // particles and bias the size distribution.
    let mut r = radii.draw(0, &mut rng);
    while out.len() < count && attempts < max_attempts {
        attempts += 1;
        let p = Vec3::new(
            lo.x + r + (ext.x - 2.0 * r) * rng.random::<f64>(),
            lo.y + r + (ext.y - 2.0 * r) * rng.random::<f64>(),
            lo.z + r + (ext.z - 2.0 * r) * rng.random::<f64>(),
        );
        let c = idx(&p);
        let (cx, cy, cz) = (
            c % dims[0],
            (c / dims[0]) % dims[1],
            c / (dims[0] * dims[1]),
        );
        let mut free = true;
        'scan: for z in cz.saturating_sub(1)..=(cz + 1).min(dims[2] - 1) {
            for y in cy.saturating_sub(1)..=(cy + 1).min(dims[1] - 1) {
                for x in cx.saturating_sub(1)..=(cx + 1).min(dims[0] - 1) {
                    for &k in &grid[(z * dims[1] + y) * dims[0] + x] {
                        let q = &out[k as usize];
                        if (q.pos - p).norm_squared() < (q.radius + r) * (q.radius + r) {
                            free = false;
                            break 'scan;
                        }
                    }
                }
            }
        }
        if free {
            grid[c].push(out.len() as u32);
            out.push(ParticleInit::at_rest(
                first_id + out.len() as u64,
                p,
                r,
                material,
            ));
            r = radii.draw(out.len(), &mut rng);
        }
    }
    if out.len() < count {
        return Err(PackingError::TooDense {
            placed: out.len(),
            requested: count,
            attempts,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packing_is_reproducible_inside_the_box_and_overlap_free() {
        let d = RadiusDistribution::Scaled {
            base: 0.004,
            scale: [0.5, 1.5],
        };
        let lo = Vec3::zeros();
        let hi = Vec3::new(0.1, 0.1, 0.1);
        let a = random_box(lo, hi, 300, &d, 0, 7, 0).unwrap();
        let b = random_box(lo, hi, 300, &d, 0, 7, 0).unwrap();
        assert_eq!(a.len(), 300);
        for (p, q) in a.iter().zip(&b) {
            assert_eq!(p.pos, q.pos);
            assert!(p.radius >= 0.002 && p.radius <= 0.006);
            for k in 0..3 {
                assert!(p.pos[k] - p.radius >= 0.0 && p.pos[k] + p.radius <= 0.1);
            }
        }
        for i in 0..a.len() {
            for j in 0..i {
                assert!((a[i].pos - a[j].pos).norm() >= a[i].radius + a[j].radius);
            }
        }
        let mean_r3 = a.iter().map(|p| p.radius.powi(3)).sum::<f64>() / a.len() as f64;
        let expect = 0.004f64.powi(3) * (1.5f64.powi(4) - 0.5f64.powi(4)) / 4.0;
        assert!(
            (mean_r3 / expect - 1.0).abs() < 0.1,
            "size distribution biased: {mean_r3} vs {expect}"
        );
        let c = random_box(lo, hi, 300, &d, 0, 8, 0).unwrap();
        assert_ne!(a[0].pos, c[0].pos);
        let err = random_box(lo, hi, 5_000, &d, 0, 7, 0).unwrap_err();
        assert!(matches!(err, PackingError::TooDense { .. }));
    }
}

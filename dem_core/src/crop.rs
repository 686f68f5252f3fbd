//! The Jerusalem-artichoke plant as bonded spheres: a tuber (a small irregular cluster of
//! spheres), roots (bonded chains of 5.5 mm diameter) and a stem, assembled into one plant,
//! and plants placed on the field's grid (reference: `harvester.md`, "Crop").
//!
//! Geometry (documented choices; the study's scanned shape is not published): the tuber is
//! seven touching spheres — a 3-sphere spine along its long axis (radii 13, 15, 12 mm) and
//! four knobs (radii 8–10 mm) on the middle one at staggered angles — about 80 mm long and
//! 50 mm across, close to a typical tuber; roots are four chains leaving the lower half of the
//! tuber outwards and downwards at 35° below horizontal, 100 mm long; the stem is a chain of
//! 9 mm-radius spheres from the tuber's top to `stem_top` above it. Neighbouring members of a
//! chain touch; every pair of members closer than 1.05 (ri + rj) is bonded.

use crate::particles::ParticleInit;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// Material indices of the plant's parts.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct CropMaterials {
    /// Tuber material.
    pub tuber: u16,
    /// Root material.
    pub root: u16,
    /// Stem material.
    pub stem: u16,
}

/// Plant dimensions.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Root diameter, m (measured: 5.5 mm).
    pub root_diameter: f64,
    /// Root length, m.
    pub root_length: f64,
    /// Number of roots.
    pub roots: usize,
    /// Stem sphere radius, m.
    pub stem_radius: f64,
    /// Stem length from the tuber's top, m.
    pub stem_length: f64,
    /// Size factor applied to the tuber (1 = the documented ~70 mm tuber).
    pub tuber_scale: f64,
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            root_diameter: 5.5e-3,
            root_length: 0.10,
            roots: 4,
            stem_radius: 9e-3,
            stem_length: 0.16,
            tuber_scale: 1.0,
        }
    }
}

/// One assembled plant: its spheres and the bonds between them (indices into `particles`).
#[derive(Clone, Debug, PartialEq)]
pub struct Plant {
    /// Member spheres.
    pub particles: Vec<ParticleInit>,
    /// Bonded member pairs.
    pub bonds: Vec<(usize, usize)>,
}

impl PlantSpec {
    /// Builds a plant with its tuber centre at `tuber_centre`, rotated by `yaw` about z.
    pub fn build(&self, tuber_centre: Vec3, yaw: f64, mats: CropMaterials, first_id: u64) -> Plant {
        let (c, s) = (yaw.cos(), yaw.sin());
        let rot = |v: Vec3| Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z);
        let k = self.tuber_scale;
        let mut spheres: Vec<(Vec3, f64, u16)> = Vec::new();
        // Tuber: a spine of three touching spheres along x and four knobs touching the middle one.
        for (x, r) in [(-0.028, 0.013), (0.0, 0.015), (0.027, 0.012)] {
            spheres.push((Vec3::new(x * k, 0.0, 0.0), r * k, mats.tuber));
        }
        for (ang, x, r) in [
            (0.5f64, -0.008f64, 0.010f64),
            (2.1, 0.006, 0.009),
            (3.6, -0.002, 0.010),
            (5.0, 0.010, 0.008),
        ] {
            let radial = ((0.015 + r) * (0.015 + r) - x * x).sqrt() * k;
            spheres.push((
                Vec3::new(x * k, radial * ang.cos(), radial * ang.sin()),
                r * k,
                mats.tuber,
            ));
        }
        let tuber_top = spheres
            .iter()
            .map(|(p, r, _)| p.z + r)
            .fold(f64::MIN, f64::max);
        // Roots: chains of touching spheres leaving the lower tuber outward and down.
        let rr = 0.5 * self.root_diameter;
        let per_root = (self.root_length / self.root_diameter).round().max(1.0) as usize;
        for q in 0..self.roots {
            let a = 2.0 * std::f64::consts::PI * (q as f64 + 0.25) / self.roots as f64;
            let dir = Vec3::new(
                a.cos() * 35f64.to_radians().cos(),
                a.sin() * 35f64.to_radians().cos(),
                -35f64.to_radians().sin(),
            );
            // First root sphere: the nearest place along `dir` from the tuber's centre where it
            // touches nothing of the tuber.
            let clear = |p: Vec3| {
                spheres
                    .iter()
                    .take(7)
                    .all(|(q, r, _)| (p - q).norm() >= r + rr - 1e-12)
            };
            let mut p = dir * (0.015 * k + rr);
            while !clear(p) {
                p += dir * (0.1 * rr);
            }
            for _ in 0..per_root {
                spheres.push((p, rr, mats.root));
                p += dir * (2.0 * rr);
            }
        }
        // Stem: a vertical chain from the tuber top.
        let sr = self.stem_radius;
        let per_stem = (self.stem_length / (2.0 * sr)).round().max(1.0) as usize;
        let mut z = tuber_top + sr;
        for _ in 0..per_stem {
            spheres.push((Vec3::new(0.0, 0.0, z), sr, mats.stem));
            z += 2.0 * sr;
        }
        let particles: Vec<ParticleInit> = spheres
            .iter()
            .enumerate()
            .map(|(n, (p, r, m))| {
                ParticleInit::at_rest(first_id + n as u64, tuber_centre + rot(*p), *r, *m)
            })
            .collect();
        let mut bonds = Vec::new();
        // Each root and the stem are anchored to the nearest tuber sphere even across a
        // small gap, so the plant is one body.
        let n_tuber = 7;
        let mut anchors = Vec::new();
        for q in 0..self.roots {
            anchors.push(n_tuber + q * per_root);
        }
        anchors.push(n_tuber + self.roots * per_root);
        for &a in &anchors {
            let nearest = (0..n_tuber)
                .min_by(|&x, &y| {
                    let dx = (particles[x].pos - particles[a].pos).norm() - particles[x].radius;
                    let dy = (particles[y].pos - particles[a].pos).norm() - particles[y].radius;
                    dx.total_cmp(&dy)
                })
                .expect("tuber has spheres");
            let (pa, pn) = (&particles[a], &particles[nearest]);
            if (pa.pos - pn.pos).norm() >= 1.05 * (pa.radius + pn.radius) {
                bonds.push((nearest, a));
            }
        }
        for i in 0..particles.len() {
            for j in 0..i {
                let (a, b) = (&particles[i], &particles[j]);
                if (a.pos - b.pos).norm() < 1.05 * (a.radius + b.radius) {
                    bonds.push((j, i));
                }
            }
        }
        Plant { particles, bonds }
    }
}

/// Where plants go: a grid over [0, length] × [0, width], `spacing[0]` along x (829 mm in
/// the field) and `spacing[1]` along y (425 mm), from half a spacing in, tuber centres at
/// `tuber_z`; each plant is turned by a deterministic pseudo-random yaw from `seed`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct PlantGrid {
    /// Area length along x, m.
    pub length: f64,
    /// Area width along y, m.
    pub width: f64,
    /// Plant spacing along x and y, m.
    pub spacing: [f64; 2],
    /// Height of the tuber centres, m.
    pub tuber_z: f64,
    /// Yaw seed.
    pub seed: u64,
}

/// Builds every plant of the grid, ids from `first_id`.
pub fn plant_grid(
    spec: &PlantSpec,
    grid: &PlantGrid,
    mats: CropMaterials,
    first_id: u64,
) -> Vec<Plant> {
    let PlantGrid {
        length,
        width,
        spacing,
        tuber_z,
        seed,
    } = *grid;
    let nx = ((length / spacing[0]).floor() as usize).max(1);
    let ny = ((width / spacing[1]).floor() as usize).max(1);
    let mut plants = Vec::new();
    let mut id = first_id;
    for i in 0..nx {
        for j in 0..ny {
            let h = ((seed ^ ((i as u64) << 32) ^ j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                >> 11) as f64
                / (1u64 << 53) as f64;
            let centre = Vec3::new(
                (i as f64 + 0.5) * spacing[0],
                (j as f64 + 0.5) * spacing[1],
                tuber_z,
            );
            let p = spec.build(centre, 2.0 * std::f64::consts::PI * h, mats, id);
            id += p.particles.len() as u64;
            plants.push(p);
        }
    }
    plants
}

#[cfg(test)]
mod tests {
    use super::*;

    const M: CropMaterials = CropMaterials {
        tuber: 0,
        root: 1,
        stem: 2,
    };

    #[test]
    fn a_plant_is_one_connected_bonded_body_without_deep_overlaps() {
        let p = PlantSpec::default().build(Vec3::new(0.0, 0.0, -0.15), 0.3, M, 100);
        // Connected through bonds.
        let n = p.particles.len();
        let mut seen = vec![false; n];
        let mut stack = vec![0];
        while let Some(k) = stack.pop() {
            if std::mem::replace(&mut seen[k], true) {
                continue;
            }
            for &(a, b) in &p.bonds {
                if a == k && !seen[b] {
                    stack.push(b);
                }
                if b == k && !seen[a] {
                    stack.push(a);
                }
            }
        }
        assert!(seen.iter().all(|s| *s), "plant is not one bonded body");
        // Roots have the measured diameter, the tuber is ~70 mm long.
        assert!(p
            .particles
            .iter()
            .filter(|q| q.material == 1)
            .all(|q| (q.radius - 2.75e-3).abs() < 1e-12));
        let xs: Vec<f64> = p
            .particles
            .iter()
            .filter(|q| q.material == 0)
            .map(|q| (q.pos.x, q.radius))
            .map(|(x, r)| x.abs() + r)
            .collect();
        assert!(xs.iter().cloned().fold(0.0, f64::max) > 0.025);
        assert_eq!(p.particles[0].id, 100);
        // Members touch at most: a bonded cluster built with overlaps would start pre-stressed.
        for i in 0..n {
            for j in 0..i {
                let (a, b) = (&p.particles[i], &p.particles[j]);
                assert!(
                    (a.pos - b.pos).norm() >= a.radius + b.radius - 1e-9,
                    "members {i} and {j} overlap"
                );
            }
        }
    }

    #[test]
    fn grid_places_plants_at_the_field_spacing() {
        let grid = PlantGrid {
            length: 2.5,
            width: 2.5,
            spacing: [0.829, 0.425],
            tuber_z: -0.15,
            seed: 1,
        };
        let plants = plant_grid(&PlantSpec::default(), &grid, M, 0);
        assert_eq!(plants.len(), 3 * 5);
        let c: Vec<Vec3> = plants.iter().map(|p| p.particles[1].pos).collect();
        assert!((c[5].x - c[0].x - 0.829).abs() < 1e-9);
        assert!((c[1].y - c[0].y - 0.425).abs() < 1e-9);
        let ids: std::collections::HashSet<u64> = plants
            .iter()
            .flat_map(|p| p.particles.iter().map(|q| q.id))
            .collect();
        assert_eq!(
            ids.len(),
            plants.iter().map(|p| p.particles.len()).sum::<usize>()
        );
    }
}

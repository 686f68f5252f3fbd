//! Time-step estimates: Rayleigh time and Hertz contact duration (reference §10).

use crate::material::MaterialTable;
use crate::particles::Particles;

/// Rayleigh time of the smallest particle of each material, minimised:
/// T_R = π R √(ρ/G) / (0.1631 ν + 0.8766).
pub fn rayleigh_time(p: &Particles, mats: &MaterialTable) -> f64 {
    let mut t = f64::INFINITY;
    let mut r_min = vec![f64::INFINITY; mats.len()];
    for (r, &m) in p.radius.iter().zip(&p.material) {
        r_min[m as usize] = r_min[m as usize].min(*r);
    }
    for (m, mat) in mats.materials().iter().enumerate() {
        if r_min[m].is_finite() && !mat.rigid {
            let g = mat.shear_modulus();
            let tr = std::f64::consts::PI * r_min[m] * (mat.density / g).sqrt()
                / (0.1631 * mat.poisson_ratio + 0.8766);
            t = t.min(tr);
        }
    }
    t
}

/// Shortest Hertz contact duration T_H = 2.87 (m*² / (R* E*² v))^{1/5} among equal-sized
/// pairs of the smallest particle of each material, at impact speed `v`.
pub fn hertz_contact_time(p: &Particles, mats: &MaterialTable, v: f64) -> f64 {
    let mut t = f64::INFINITY;
    let mut smallest: Vec<Option<usize>> = vec![None; mats.len()];
    for (k, &m) in p.material.iter().enumerate() {
        let s = &mut smallest[m as usize];
        if s.is_none_or(|q| p.radius[k] < p.radius[q]) {
            *s = Some(k);
        }
    }
    for (m, s) in smallest.iter().enumerate() {
        if let Some(k) = *s {
            let e = mats.pair(m as u16, m as u16).youngs_eff;
            let r = 0.5 * p.radius[k];
            let mm = 0.5 * p.mass[k];
            t = t.min(2.87 * (mm * mm / (r * e * e * v)).powf(0.2));
        }
    }
    t
}

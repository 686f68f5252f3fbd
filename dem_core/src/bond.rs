//! Parallel bonds: EDEM Bonding V2 / Potyondy & Cundall (2004), reference §7.
//!
//! A bond is a pure, stateful element between two particles, evaluated in addition to the
//! contact law (after breakage only the contact law acts). It is a cylinder of radius
//! R_B = `disk_scale` · min(R_i, R_j) whose force and moments grow incrementally from zero at
//! creation:
//! ΔF_n = S_n A Δu_n (Δu_n the approach, so `normal_force` is compression positive),
//! ΔF_t = −S_t A Δu_t, ΔM_n = −S_t J Δθ_n (twist), ΔM_t = −S_n I Δθ_t (bending),
//! with A = π R_B², J = π R_B⁴/2, I = J/2. Each step the stored vectors are first carried onto
//! the current contact frame (the rotation taking the old normal to the new one, then the
//! pair's mean spin about the normal), so a rigid rotation of the pair loads nothing.
//! It breaks when the maximum tensile stress σ = −F_n/A + |M_t| R_B/I exceeds σ_max or the
//! maximum shear stress τ = |F_t|/A + |M_n| R_B/J exceeds τ_max (EDEM's 2 M_t R_B/J is the
//! same as M_t R_B/I). Sign conventions follow `crate::contact`: `normal` points from j to i,
//! velocities are those of i relative to j, forces and torques are those on i.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

type Vec3 = Vector3<f64>;

fn one() -> f64 {
    1.0
}

/// Parameters of a parallel bond (one set per bond type).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParallelBond {
    /// Normal stiffness per unit area S_n, N/m³.
    pub normal_stiffness_per_area: f64,
    /// Shear stiffness per unit area S_t, N/m³.
    pub shear_stiffness_per_area: f64,
    /// Critical normal (tensile) strength σ_max, Pa.
    pub normal_strength: f64,
    /// Critical shear strength τ_max, Pa.
    pub shear_strength: f64,
    /// Bonded disk scale λ: R_B = λ min(R_i, R_j) (default 1).
    #[serde(default = "one")]
    pub disk_scale: f64,
}

/// The evolving state of one bond; `Default` is a fresh, unloaded bond.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BondState {
    /// Axial force (N), compression positive: the force on i along `normal` (tension < 0).
    pub normal_force: f64,
    /// Shear force on i (N), perpendicular to `normal`.
    pub shear_force: Vec3,
    /// Twisting moment on i (N m), along `normal`.
    pub twist_torque: Vec3,
    /// Bending moment on i (N m), perpendicular to `normal`.
    pub bend_torque: Vec3,
    /// Normal of the frame the vectors above are expressed in (zero before the first update).
    pub normal: Vec3,
    /// Set once a strength is exceeded; a broken bond gives no force again.
    pub broken: bool,
}

/// Relative kinematics of the bonded pair, computed as for a contact.
#[derive(Clone, Copy, Debug)]
pub struct BondKinematics {
    /// Unit vector from j's centre to i's.
    pub normal: Vec3,
    /// Centre distance (m).
    pub distance: f64,
    /// Radius of i (m).
    pub radius_i: f64,
    /// Radius of j (m).
    pub radius_j: f64,
    /// Velocity of i's surface relative to j's at the bond point,
    /// v_i − v_j − (ω_i l_i + ω_j l_j) × n with l = R − (R_i + R_j − d)/2.
    pub v_rel: Vec3,
    /// Relative angular velocity ω_i − ω_j.
    pub omega_rel: Vec3,
    /// Mean angular velocity (ω_i + ω_j)/2; its component along the normal turns the stored
    /// shear force and bending moment with the pair.
    pub spin: Vec3,
}

/// What a bond applies this step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BondForce {
    /// Force on i (j gets −this).
    pub force_i: Vec3,
    /// Torque on i about its centre (includes the shear force's lever arm).
    pub torque_i: Vec3,
    /// Torque on j about its centre.
    pub torque_j: Vec3,
    /// True on the step the bond broke (it then applies nothing).
    pub broke: bool,
}

impl ParallelBond {
    /// Bond radius R_B = λ min(R_i, R_j).
    #[inline(always)]
    pub fn radius(&self, radius_i: f64, radius_j: f64) -> f64 {
        self.disk_scale * radius_i.min(radius_j)
    }

    /// Cross-section area A = π R_B².
    #[inline(always)]
    pub fn area(r_b: f64) -> f64 {
        PI * r_b * r_b
    }

    /// Polar moment J = π R_B⁴/2 (the bending moment of area is I = J/2).
    #[inline(always)]
    pub fn polar_moment(r_b: f64) -> f64 {
        0.5 * PI * r_b.powi(4)
    }

    /// Maximum tensile and shear stresses (σ, τ) in Pa of a bond of radius `r_b` in state `s`.
    #[inline(always)]
    pub fn stresses(s: &BondState, r_b: f64) -> (f64, f64) {
        let a = Self::area(r_b);
        let j = Self::polar_moment(r_b);
        let i = 0.5 * j;
        let sigma = -s.normal_force / a + s.bend_torque.norm() * r_b / i;
        let tau = s.shear_force.norm() / a + s.twist_torque.norm() * r_b / j;
        (sigma, tau)
    }

    /// Advances the bond by one step `dt` and returns what it applies to i and j.
    #[inline(always)]
    pub fn update(&self, s: &mut BondState, k: &BondKinematics, dt: f64) -> BondForce {
        if s.broken {
            return BondForce::default();
        }
        let n = k.normal;
        if s.normal != Vec3::zeros() {
            let (old, fs, mt, mn) = (s.normal, s.shear_force, s.bend_torque, s.twist_torque);
            s.shear_force = rotate_onto(fs, old, n);
            s.bend_torque = rotate_onto(mt, old, n);
            s.twist_torque = rotate_onto(mn, old, n);
        }
        let phi = k.spin.dot(&n) * dt;
        let (sp, cp) = phi.sin_cos();
        let spin = |v: Vec3| {
            let t = v - n * v.dot(&n);
            t * cp + n.cross(&t) * sp
        };
        s.shear_force = spin(s.shear_force);
        s.bend_torque = spin(s.bend_torque);
        s.twist_torque = n * s.twist_torque.dot(&n);
        s.normal = n;

        let r_b = self.radius(k.radius_i, k.radius_j);
        let a = Self::area(r_b);
        let j = Self::polar_moment(r_b);
        let (sn, st) = (
            self.normal_stiffness_per_area,
            self.shear_stiffness_per_area,
        );
        let vn = k.v_rel.dot(&n);
        let vt = k.v_rel - n * vn;
        let wn = k.omega_rel.dot(&n);
        let wt = k.omega_rel - n * wn;
        s.normal_force -= sn * a * vn * dt;
        s.shear_force -= vt * (st * a * dt);
        s.twist_torque -= n * (st * j * wn * dt);
        s.bend_torque -= wt * (sn * 0.5 * j * dt);

        let (sigma, tau) = Self::stresses(s, r_b);
        if sigma > self.normal_strength || tau > self.shear_strength {
            *s = BondState {
                broken: true,
                normal: n,
                ..BondState::default()
            };
            return BondForce {
                broke: true,
                ..BondForce::default()
            };
        }
        let overlap = k.radius_i + k.radius_j - k.distance;
        let li = k.radius_i - 0.5 * overlap;
        let lj = k.radius_j - 0.5 * overlap;
        let arm = n.cross(&s.shear_force);
        let moment = s.twist_torque + s.bend_torque;
        BondForce {
            force_i: n * s.normal_force + s.shear_force,
            torque_i: -arm * li + moment,
            torque_j: -arm * lj - moment,
            broke: false,
        }
    }

    /// Elastic energy (J) stored in a bond of radius `r_b`:
    /// F_n²/(2 S_n A) + |F_t|²/(2 S_t A) + |M_n|²/(2 S_t J) + |M_t|²/(2 S_n I).
    pub fn stored_energy(&self, s: &BondState, r_b: f64) -> f64 {
        if s.broken {
            return 0.0;
        }
        let a = Self::area(r_b);
        let j = Self::polar_moment(r_b);
        let (sn, st) = (
            self.normal_stiffness_per_area,
            self.shear_stiffness_per_area,
        );
        0.5 * (s.normal_force * s.normal_force / (sn * a)
            + s.shear_force.norm_squared() / (st * a)
            + s.twist_torque.norm_squared() / (st * j)
            + s.bend_torque.norm_squared() / (sn * 0.5 * j))
    }

    /// Time-step bound 0.2 · 2π √(m_min/(S_n A)) of the bond's axial spring (reference §10),
    /// `m_min` the smallest bonded mass, `r_b` the largest bond radius. The bending and twist
    /// springs are softer relative to a sphere's inertia for λ ≤ 1, so the axial one governs.
    /// This is a spring on a fixed base; the engine bounds the whole bonded network (a chain's
    /// highest mode is 2× stiffer), see `SimulationBuilder::build`.
    pub fn critical_time_step(&self, m_min: f64, r_b: f64) -> f64 {
        0.2 * std::f64::consts::TAU
            * (m_min / (self.normal_stiffness_per_area * Self::area(r_b))).sqrt()
    }

    /// Parameters for particles `factor` times larger (reference §9): stiffness per area
    /// ∝ 1/k so that S·A·Δu ∝ k² like every other force; strengths and disk scale unchanged.
    pub fn coarse_grained(&self, factor: f64) -> ParallelBond {
        ParallelBond {
            normal_stiffness_per_area: self.normal_stiffness_per_area / factor,
            shear_stiffness_per_area: self.shear_stiffness_per_area / factor,
            ..*self
        }
    }

    /// Range checks; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("normal_stiffness_per_area", self.normal_stiffness_per_area),
            ("shear_stiffness_per_area", self.shear_stiffness_per_area),
            ("normal_strength", self.normal_strength),
            ("shear_strength", self.shear_strength),
            ("disk_scale", self.disk_scale),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "parallel bond {name} = {v} must be a positive number"
                ));
            }
        }
        Ok(())
    }
}

/// Rotates `v` by the smallest rotation taking unit vector `from` onto unit vector `to`
/// (Rodrigues, written without normalising the axis so it is exact as `to` → `from`).
#[inline(always)]
fn rotate_onto(v: Vec3, from: Vec3, to: Vec3) -> Vec3 {
    let c = from.dot(&to);
    if c <= -1.0 + 1e-12 {
        // A half turn in one step cannot come from a physical bond; keep the vector.
        return v;
    }
    let axis = from.cross(&to);
    v * c + axis.cross(&v) + axis * (axis.dot(&v) / (1.0 + c))
}

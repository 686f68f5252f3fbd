//! Prescribed rigid-body kinematics for walls and meshes.
//!
//! A motion is a translation plus a rotation about a pivot that travels with the translation,
//! each built from time functions that give displacement and its exact derivative, so the
//! velocity a particle feels at a moving surface is consistent with the surface's positions.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// Position and velocity field of a rigid body at one instant.
#[derive(Clone, Copy, Debug)]
pub struct RigidState {
    /// Maps reference coordinates to current ones.
    pub transform: Isometry3<f64>,
    /// Current position of the reference point (the pivot).
    pub origin: Vec3,
    /// Velocity of the reference point.
    pub linear_velocity: Vec3,
    /// Angular velocity.
    pub angular_velocity: Vec3,
}

impl RigidState {
    /// At rest at the reference configuration, with reference point `origin`.
    pub fn identity(origin: Vec3) -> Self {
        Self {
            transform: Isometry3::identity(),
            origin,
            linear_velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
        }
    }

    /// Velocity of the body's material point currently at `x`.
    #[inline]
    pub fn velocity_at(&self, x: &Vec3) -> Vec3 {
        self.linear_velocity + self.angular_velocity.cross(&(x - self.origin))
    }
}

/// Anything that can say where a rigid body is at simulated time t.
pub trait Kinematics: Send + Sync + std::fmt::Debug {
    /// State at time `t`, s.
    fn state(&self, t: f64) -> RigidState;
}

/// Straight-line motion at a constant velocity from a given place and time: the building
/// block of controllers that change a wall's velocity while running without a jump in
/// position (start the new segment where the old one is now).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearSegment {
    /// Time the segment starts, s.
    pub t0: f64,
    /// Displacement from the reference configuration at t0, m.
    pub offset: Vec3,
    /// Velocity, m/s.
    pub velocity: Vec3,
}

impl Kinematics for LinearSegment {
    fn state(&self, t: f64) -> RigidState {
        let d = self.offset + self.velocity * (t - self.t0);
        RigidState {
            transform: Isometry3::translation(d.x, d.y, d.z),
            origin: d,
            linear_velocity: self.velocity,
            angular_velocity: Vec3::zeros(),
        }
    }
}

/// A scalar function of time with its derivative: displacement (m) or angle (rad).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TimeFunction {
    /// Constant rate: value = rate · t.
    Constant {
        /// m/s or rad/s.
        rate: f64,
    },
    /// Rate ramps linearly from `from` to `to` between `t_start` and `t_end`, constant outside.
    Ramp {
        /// Ramp start, s.
        t_start: f64,
        /// Ramp end, s.
        t_end: f64,
        /// Rate before the ramp.
        from: f64,
        /// Rate after the ramp.
        to: f64,
    },
    /// value = amplitude · sin(2π f t + phase).
    Sine {
        /// m or rad.
        amplitude: f64,
        /// Hz.
        frequency: f64,
        /// rad.
        #[serde(default)]
        phase: f64,
    },
}

impl TimeFunction {
    /// Value and time derivative at t.
    pub fn eval(&self, t: f64) -> (f64, f64) {
        match *self {
            TimeFunction::Constant { rate } => (rate * t, rate),
            TimeFunction::Ramp {
                t_start,
                t_end,
                from,
                to,
            } => {
                if t <= t_start {
                    (from * t, from)
                } else if t >= t_end {
                    let x_end = from * t_start + 0.5 * (from + to) * (t_end - t_start);
                    (x_end + to * (t - t_end), to)
                } else {
                    let s = t - t_start;
                    let a = (to - from) / (t_end - t_start);
                    (from * t_start + from * s + 0.5 * a * s * s, from + a * s)
                }
            }
            TimeFunction::Sine {
                amplitude,
                frequency,
                phase,
            } => {
                let w = 2.0 * std::f64::consts::PI * frequency;
                let arg = w * t + phase;
                (amplitude * arg.sin(), amplitude * w * arg.cos())
            }
        }
    }

    fn validate(&self) -> Result<(), String> {
        let ok = match *self {
            TimeFunction::Constant { rate } => rate.is_finite(),
            TimeFunction::Ramp {
                t_start,
                t_end,
                from,
                to,
            } => t_start.is_finite() && t_end > t_start && from.is_finite() && to.is_finite(),
            TimeFunction::Sine {
                amplitude,
                frequency,
                phase,
            } => {
                amplitude.is_finite()
                    && frequency.is_finite()
                    && frequency >= 0.0
                    && phase.is_finite()
            }
        };
        if ok {
            Ok(())
        } else {
            Err(format!("invalid time function {self:?}: values must be finite, t_end > t_start, frequency >= 0"))
        }
    }
}

/// One translational component: displacement along `direction` by the sum of `functions`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Translation {
    /// Direction (normalised on use).
    pub direction: [f64; 3],
    /// Displacement along it.
    pub functions: Vec<TimeFunction>,
}

/// Rotation about an axis through the (travelling) pivot.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rotation {
    /// Rotation axis (normalised on use).
    pub axis: [f64; 3],
    /// Angle about it, rad.
    pub functions: Vec<TimeFunction>,
}

/// Translation and rotation composed: x(t) = p + T(t) + R(θ(t)) (x₀ − p).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PrescribedMotion {
    /// Pivot in reference coordinates (also the torque reference point).
    #[serde(default)]
    pub pivot: [f64; 3],
    /// Translational components.
    #[serde(default)]
    pub translation: Vec<Translation>,
    /// Optional rotation.
    #[serde(default)]
    pub rotation: Option<Rotation>,
}

fn unit(v: [f64; 3], what: &str) -> Result<Vec3, String> {
    let v = Vec3::from(v);
    let n = v.norm();
    if !(n.is_finite() && n > 0.0) {
        return Err(format!("{what} {v:?} must be a non-zero finite vector"));
    }
    Ok(v / n)
}

impl PrescribedMotion {
    /// Checks directions and functions.
    pub fn validate(&self) -> Result<(), String> {
        for t in &self.translation {
            unit(t.direction, "translation direction")?;
            t.functions.iter().try_for_each(TimeFunction::validate)?;
        }
        if let Some(r) = &self.rotation {
            unit(r.axis, "rotation axis")?;
            r.functions.iter().try_for_each(TimeFunction::validate)?;
        }
        Ok(())
    }
}

impl Kinematics for PrescribedMotion {
    fn state(&self, t: f64) -> RigidState {
        let pivot = Vec3::from(self.pivot);
        let mut disp = Vec3::zeros();
        let mut vel = Vec3::zeros();
        for tr in &self.translation {
            let d = unit(tr.direction, "").unwrap_or_else(|_| Vec3::zeros());
            for f in &tr.functions {
                let (x, v) = f.eval(t);
                disp += d * x;
                vel += d * v;
            }
        }
        let (rot, omega) = match &self.rotation {
            Some(r) => {
                let axis = unit(r.axis, "").unwrap_or_else(|_| Vec3::z());
                let (mut th, mut dth) = (0.0, 0.0);
                for f in &r.functions {
                    let (x, v) = f.eval(t);
                    th += x;
                    dth += v;
                }
                (
                    UnitQuaternion::from_axis_angle(&Unit::new_unchecked(axis), th),
                    axis * dth,
                )
            }
            None => (UnitQuaternion::identity(), Vec3::zeros()),
        };
        let origin = pivot + disp;
        let transform = Isometry3::from_parts(Translation3::from(origin), rot)
            * Isometry3::translation(-pivot.x, -pivot.y, -pivot.z);
        RigidState {
            transform,
            origin,
            linear_velocity: vel,
            angular_velocity: omega,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    fn numeric_velocity(m: &PrescribedMotion, x0: Vec3, t: f64) -> Vec3 {
        let h = 1e-6;
        let p = |t| (m.state(t).transform * Point3::from(x0)).coords;
        (p(t + h) - p(t - h)) / (2.0 * h)
    }

    #[test]
    fn velocity_field_matches_positions_for_composed_motion() {
        let m = PrescribedMotion {
            pivot: [0.1, 0.0, 0.2],
            translation: vec![Translation {
                direction: [1.0, 0.0, 0.0],
                functions: vec![
                    TimeFunction::Constant { rate: 0.5 },
                    TimeFunction::Sine {
                        amplitude: 0.005,
                        frequency: 10.0,
                        phase: 0.0,
                    },
                ],
            }],
            rotation: Some(Rotation {
                axis: [0.0, 1.0, 0.0],
                functions: vec![TimeFunction::Sine {
                    amplitude: 0.05,
                    frequency: 7.0,
                    phase: 0.3,
                }],
            }),
        };
        let x0 = Vec3::new(0.3, 0.05, 0.1);
        for &t in &[0.0, 0.013, 0.21, 0.377] {
            let s = m.state(t);
            let x = (s.transform * Point3::from(x0)).coords;
            let v = s.velocity_at(&x);
            let vn = numeric_velocity(&m, x0, t);
            assert!((v - vn).norm() < 1e-6, "t={t}: {v:?} vs {vn:?}");
        }
    }

    #[test]
    fn ramp_is_continuous_in_position_and_rate() {
        let f = TimeFunction::Ramp {
            t_start: 1.0,
            t_end: 3.0,
            from: 1.0,
            to: 2.0,
        };
        for &tc in &[1.0, 3.0] {
            let (a, va) = f.eval(tc - 1e-9);
            let (b, vb) = f.eval(tc + 1e-9);
            assert!((a - b).abs() < 1e-8 && (va - vb).abs() < 1e-6);
        }
        assert!((f.eval(3.0).0 - (1.0 + 3.0)).abs() < 1e-12);
    }
}

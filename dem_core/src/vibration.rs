//! The shovel's motion: forward travel plus a vibration made of a rotation about the pin and a
//! translational strike, driven by frequency and speed setpoints through first-order actuator
//! lags (hydraulic motor for the frequency, tractor for the speed).
//!
//! The motion is a closed-form function of time: with a lag of time constant τ from value a
//! towards target b, the rate is b + (a − b) e^{−s/τ} (s = t − t₀) and its integral is
//! b s + (a − b) τ (1 − e^{−s/τ}), so travel distance and vibration phase stay exact and
//! continuous. A new setpoint starts a new segment from the current distance, phase, speed and
//! frequency: positions never jump, and rates change smoothly.

use crate::motion::{Kinematics, RigidState};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// Fixed parameters of the vibration mechanism.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VibrationMechanism {
    /// Pin position in the tool's reference frame, m.
    pub pivot: [f64; 3],
    /// Rotation amplitude about the pin (y axis), rad.
    pub rotation_amplitude: f64,
    /// Strike amplitude (half stroke) of the translation, m.
    pub strike_amplitude: f64,
    /// Strike direction in the x–z plane, angle above the travel direction, rad (the strike
    /// pushes forward and up into the soil face).
    pub strike_angle: f64,
    /// Phase of the rotation relative to the strike, rad. A positive rotation about +y swings
    /// a cutting edge below and ahead of the pin backwards and down, so π makes the swing and
    /// the strike add up at the edge (both drive it forward and up); 0 makes them cancel.
    pub rotation_phase: f64,
    /// Time constant of the hydraulic motor's frequency response, s.
    pub frequency_lag_s: f64,
    /// Time constant of the tractor's speed response, s.
    pub speed_lag_s: f64,
}

impl Default for VibrationMechanism {
    fn default() -> Self {
        Self {
            pivot: [0.0, 0.0, 0.35],
            rotation_amplitude: 0.01,
            strike_amplitude: 0.006,
            strike_angle: 20f64.to_radians(),
            rotation_phase: std::f64::consts::PI,
            frequency_lag_s: 0.4,
            speed_lag_s: 1.5,
        }
    }
}

impl VibrationMechanism {
    /// Displacement of a tool point `x` (tool frame, m) from its mean position at vibration
    /// phase `phase`: the strike plus the swing about the pin.
    pub fn displacement(&self, x: &Vec3, phase: f64) -> Vec3 {
        let dir = Vec3::new(self.strike_angle.cos(), 0.0, self.strike_angle.sin());
        let th = self.rotation_amplitude * (phase + self.rotation_phase).sin();
        let rot = UnitQuaternion::from_axis_angle(&Unit::new_unchecked(Vec3::y()), th);
        let pivot = Vec3::from(self.pivot);
        let r = x - pivot;
        dir * (self.strike_amplitude * phase.sin()) + rot * r - r
    }

    /// Vibration amplitude at a tool point `x` (tool frame, m): the largest distance from its
    /// mean position over a cycle, i.e. half the stroke along the path's long axis.
    pub fn amplitude_at(&self, x: &Vec3) -> f64 {
        (0..720)
            .map(|k| {
                let ph = k as f64 * std::f64::consts::PI / 360.0;
                self.displacement(x, ph).norm()
            })
            .fold(0.0, f64::max)
    }

    /// The same mechanism with strike and rotation scaled together so that the amplitude at
    /// the point `x` (the cutting edge) is `amplitude`, m. Returns `None` for a negative or
    /// non-finite amplitude or a mechanism that does not move `x`.
    pub fn scaled_to(&self, x: &Vec3, amplitude: f64) -> Option<Self> {
        if !(amplitude.is_finite() && amplitude >= 0.0) {
            return None;
        }
        let mut m = *self;
        // The swing is nonlinear in its angle only at second order: a few fixed-point steps
        // bring the amplitude to 1e-12 relative.
        for _ in 0..4 {
            let now = m.amplitude_at(x);
            if now <= 0.0 {
                return (amplitude == 0.0).then_some(Self {
                    strike_amplitude: 0.0,
                    rotation_amplitude: 0.0,
                    ..m
                });
            }
            let k = amplitude / now;
            m.strike_amplitude *= k;
            m.rotation_amplitude *= k;
        }
        Some(m)
    }
}

/// One segment of the motion, valid from `t0` until the next setpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShovelMotion {
    /// Mechanism.
    pub mechanism: VibrationMechanism,
    /// Segment start, s.
    pub t0: f64,
    /// Travel distance at t0, m.
    pub distance0: f64,
    /// Vibration phase at t0, rad.
    pub phase0: f64,
    /// Speed at t0, m/s.
    pub speed0: f64,
    /// Frequency at t0, Hz.
    pub frequency0: f64,
    /// Speed target, m/s.
    pub speed_target: f64,
    /// Frequency target, Hz.
    pub frequency_target: f64,
}

fn lag(a: f64, b: f64, tau: f64, s: f64) -> (f64, f64) {
    if tau <= 0.0 {
        return (b * s, b);
    }
    let e = (-s / tau).exp();
    (b * s + (a - b) * tau * (1.0 - e), b + (a - b) * e)
}

impl ShovelMotion {
    /// At rest at t = 0 with these targets already reached (a run that starts in steady state).
    pub fn steady(mechanism: VibrationMechanism, speed: f64, frequency: f64) -> Self {
        Self {
            mechanism,
            t0: 0.0,
            distance0: 0.0,
            phase0: 0.0,
            speed0: speed,
            frequency0: frequency,
            speed_target: speed,
            frequency_target: frequency,
        }
    }

    /// Travel distance, speed, phase and frequency at t.
    pub fn at(&self, t: f64) -> (f64, f64, f64, f64) {
        let s = (t - self.t0).max(0.0);
        let (dx, v) = lag(
            self.speed0,
            self.speed_target,
            self.mechanism.speed_lag_s,
            s,
        );
        let (dc, f) = lag(
            self.frequency0,
            self.frequency_target,
            self.mechanism.frequency_lag_s,
            s,
        );
        (
            self.distance0 + dx,
            v,
            self.phase0 + 2.0 * std::f64::consts::PI * dc,
            f,
        )
    }

    /// A new segment from time t towards new targets, continuous with this one.
    pub fn retarget(&self, t: f64, speed_target: f64, frequency_target: f64) -> Self {
        let (d, v, ph, f) = self.at(t);
        Self {
            t0: t,
            distance0: d,
            phase0: ph.rem_euclid(2.0 * std::f64::consts::PI),
            speed0: v,
            frequency0: f,
            speed_target,
            frequency_target,
            ..*self
        }
    }
}

impl Kinematics for ShovelMotion {
    fn state(&self, t: f64) -> RigidState {
        let m = &self.mechanism;
        let (d, v, ph, f) = self.at(t);
        let w = 2.0 * std::f64::consts::PI * f;
        let dir = Vec3::new(m.strike_angle.cos(), 0.0, m.strike_angle.sin());
        let strike = dir * (m.strike_amplitude * ph.sin());
        let strike_v = dir * (m.strike_amplitude * w * ph.cos());
        let th = m.rotation_amplitude * (ph + m.rotation_phase).sin();
        let dth = m.rotation_amplitude * w * (ph + m.rotation_phase).cos();
        let pivot = Vec3::from(m.pivot);
        let origin = pivot + Vec3::new(d, 0.0, 0.0) + strike;
        let rot = UnitQuaternion::from_axis_angle(&Unit::new_unchecked(Vec3::y()), th);
        let transform = Isometry3::from_parts(Translation3::from(origin), rot)
            * Isometry3::translation(-pivot.x, -pivot.y, -pivot.z);
        RigidState {
            transform,
            origin,
            linear_velocity: Vec3::new(v, 0.0, 0.0) + strike_v,
            angular_velocity: Vec3::y() * dth,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    #[test]
    fn swing_and_strike_add_up_at_the_cutting_edge() {
        // The default shovel: pin 0.45 m behind and 0.5 m above the edge.
        let m = VibrationMechanism {
            pivot: [-0.45, 0.0, 0.30],
            ..VibrationMechanism::default()
        };
        let edge = Vec3::new(0.0, 0.0, -0.2);
        let swing = m.rotation_amplitude * 0.5f64.hypot(0.45);
        let a = m.amplitude_at(&edge);
        // In phase at the edge: nearly the sum (the two directions are 22° apart), never
        // the difference that a zero rotation phase gives.
        assert!(a > 0.97 * (m.strike_amplitude + swing), "{a}");
        let cancel = VibrationMechanism {
            rotation_phase: 0.0,
            ..m
        };
        assert!(cancel.amplitude_at(&edge) < 0.5 * a);
        // At the forward end of the stroke the edge is ahead of and above its mean position.
        let d = m.displacement(&edge, std::f64::consts::FRAC_PI_2);
        assert!(d.x > 0.0 && d.z > 0.0, "{d:?}");
        // Scaling hits the requested amplitude and keeps the split.
        let s = m.scaled_to(&edge, 0.018).unwrap();
        assert!((s.amplitude_at(&edge) - 0.018).abs() < 1e-9);
        let ratio = |m: &VibrationMechanism| m.strike_amplitude / m.rotation_amplitude;
        assert!((ratio(&s) - ratio(&m)).abs() < 1e-9 * ratio(&m));
        assert_eq!(m.scaled_to(&edge, 0.0).unwrap().amplitude_at(&edge), 0.0);
        assert!(m.scaled_to(&edge, f64::NAN).is_none());
    }

    #[test]
    fn velocity_matches_position_and_retargeting_is_continuous() {
        let m = ShovelMotion::steady(VibrationMechanism::default(), 1.0, 10.0);
        let x0 = Vec3::new(0.2, 0.1, -0.2);
        let pos = |k: &ShovelMotion, t: f64| (k.state(t).transform * Point3::from(x0)).coords;
        let k2 = m.retarget(0.3, 2.0, 14.5);
        for k in [&m, &k2] {
            for &t in &[0.31, 0.5, 1.7] {
                let h = 1e-6;
                let vn = (pos(k, t + h) - pos(k, t - h)) / (2.0 * h);
                let s = k.state(t);
                let v = s.velocity_at(&pos(k, t));
                assert!(
                    (v - vn).norm() < 1e-5 * vn.norm().max(1.0),
                    "t={t}: {v:?} vs {vn:?}"
                );
            }
        }
        // Continuous at the switch, in position and velocity.
        assert!((pos(&m, 0.3) - pos(&k2, 0.3)).norm() < 1e-12);
        assert!((m.state(0.3).linear_velocity - k2.state(0.3).linear_velocity).norm() < 1e-9);
        // The lags reach their targets.
        let (_, v, _, f) = k2.at(0.3 + 20.0);
        assert!((v - 2.0).abs() < 1e-4 && (f - 14.5).abs() < 1e-9);
        let (_, v, _, f) = k2.at(0.3 + 0.4);
        assert!(v < 1.5 && f > 14.5 - 4.5 * (-1.0f64).exp() - 1e-9);
    }
}

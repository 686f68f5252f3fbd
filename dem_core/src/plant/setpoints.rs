//! Operator setpoints (vibration frequency, forward speed) and the PLC's validation of them.
//!
//! One rule for every source (ROS 2 topics, CAN command frames, bag replay): a setpoint is
//! accepted only when finite and inside the range the harvester's drives can follow; anything
//! else is rejected with an error that names the value, the range and the fix, and the plant
//! keeps running on the last accepted value.

use serde::{Deserialize, Serialize};

/// Lowest vibration frequency the hydraulic motor runs at steadily, Hz (below it the drive is
/// either off, 0 Hz, or stalls). The field study used 5–14.5 Hz.
pub const MIN_FREQUENCY_HZ: f64 = 2.0;
/// Highest vibration frequency of the drive, Hz (vibratory diggers use ≤ 20–25 Hz).
pub const MAX_FREQUENCY_HZ: f64 = 20.0;
/// Highest forward working speed, km/h (field tests: 1–4 km/h; harvesting is below 6).
pub const MAX_SPEED_KMH: f64 = 8.0;

/// One setpoint, in the PLC's units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Setpoint {
    /// Vibration frequency, Hz; 0 = vibration off.
    VibrationHz(f64),
    /// Forward speed, km/h; 0 = stop.
    SpeedKmh(f64),
}

/// Why a setpoint was rejected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SetpointError {
    /// NaN or infinite.
    #[error("{what} setpoint {value} is not a finite number; send a finite value in {unit}")]
    NotFinite {
        /// "vibration" or "speed".
        what: &'static str,
        /// The value received.
        value: f64,
        /// Unit of the setpoint.
        unit: &'static str,
    },
    /// Outside the range the drive can follow.
    #[error("{what} setpoint {value} {unit} is out of range: allowed {allowed}")]
    OutOfRange {
        /// "vibration" or "speed".
        what: &'static str,
        /// The value received.
        value: f64,
        /// Unit of the setpoint.
        unit: &'static str,
        /// Human-readable allowed range.
        allowed: &'static str,
    },
}

impl Setpoint {
    /// The value in its unit.
    pub fn value(&self) -> f64 {
        match *self {
            Setpoint::VibrationHz(v) | Setpoint::SpeedKmh(v) => v,
        }
    }

    /// Checks the setpoint against the drive ranges.
    pub fn validate(&self) -> Result<Self, SetpointError> {
        match *self {
            Setpoint::VibrationHz(f) => {
                if !f.is_finite() {
                    return Err(SetpointError::NotFinite {
                        what: "vibration",
                        value: f,
                        unit: "Hz",
                    });
                }
                if f == 0.0 || (MIN_FREQUENCY_HZ..=MAX_FREQUENCY_HZ).contains(&f) {
                    Ok(*self)
                } else {
                    Err(SetpointError::OutOfRange {
                        what: "vibration",
                        value: f,
                        unit: "Hz",
                        allowed: "0 (off) or 2.0 to 20.0 Hz",
                    })
                }
            }
            Setpoint::SpeedKmh(v) => {
                if !v.is_finite() {
                    return Err(SetpointError::NotFinite {
                        what: "speed",
                        value: v,
                        unit: "km/h",
                    });
                }
                if (0.0..=MAX_SPEED_KMH).contains(&v) {
                    Ok(*self)
                } else {
                    Err(SetpointError::OutOfRange {
                        what: "speed",
                        value: v,
                        unit: "km/h",
                        allowed: "0 to 8.0 km/h, forward only",
                    })
                }
            }
        }
    }
}

/// The pair of setpoints the PLC holds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Setpoints {
    /// Vibration frequency, Hz (0 = off).
    pub frequency_hz: f64,
    /// Forward speed, km/h.
    pub speed_kmh: f64,
}

impl Setpoints {
    /// Validates both values.
    pub fn validate(&self) -> Result<Self, SetpointError> {
        Setpoint::VibrationHz(self.frequency_hz).validate()?;
        Setpoint::SpeedKmh(self.speed_kmh).validate()?;
        Ok(*self)
    }

    /// With one setpoint applied (validated first).
    pub fn with(&self, s: Setpoint) -> Result<Self, SetpointError> {
        let mut out = *self;
        match s.validate()? {
            Setpoint::VibrationHz(f) => out.frequency_hz = f,
            Setpoint::SpeedKmh(v) => out.speed_kmh = v,
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_rejections() {
        assert!(Setpoint::VibrationHz(0.0).validate().is_ok());
        assert!(Setpoint::VibrationHz(14.5).validate().is_ok());
        assert!(Setpoint::VibrationHz(1.0).validate().is_err());
        assert!(Setpoint::VibrationHz(-3.0).validate().is_err());
        assert!(Setpoint::VibrationHz(20.5).validate().is_err());
        let e = Setpoint::SpeedKmh(f64::NAN).validate().unwrap_err();
        assert!(e.to_string().contains("not a finite"), "{e}");
        let e = Setpoint::SpeedKmh(-1.0).validate().unwrap_err();
        assert!(e.to_string().contains("0 to 8.0 km/h"), "{e}");
        let s = Setpoints {
            frequency_hz: 10.0,
            speed_kmh: 2.0,
        };
        assert_eq!(s.with(Setpoint::SpeedKmh(4.0)).unwrap().speed_kmh, 4.0);
        assert!(s.with(Setpoint::SpeedKmh(40.0)).is_err());
    }
}

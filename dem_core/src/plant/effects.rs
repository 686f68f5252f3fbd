//! The optional "unmodelled effects": physical parts the calibrated twin leaves out, each
//! switchable and parameterised with a meaning, a unit and a prior range, so that the gap
//! diagnosis adds one by re-running the plant with it (never by fitting a curve to the
//! residual). Where each acts:
//!
//! | effect | part of the plant | parameter(s) |
//! |---|---|---|
//! | friction reduction by vibration | DEM soil–steel friction | `max_reduction` (–) |
//! | soil inertia ∝ v² | harvester body (hitch) | `coefficient` (–) |
//! | wheel / depth-roller rolling resistance | harvester body (hitch) | `coefficient` (–), `wheel_load_n` |
//! | soil strength scale | DEM cohesion and friction of soil | `scale` (–) |
//! | depth error | DEM tool placement | `offset_m` |
//! | load-cell lag | PLC measurement | `extra_lag_s` |
//! | sensor gain and offset | PLC measurement | `gain`, `offset_n` |

use serde::{Deserialize, Serialize};

/// Vibration-dependent reduction of soil–steel friction (Vasilenko et al.: μ 0.61 → 0.5 at
/// 22–24 Hz). With the velocity ratio Vr = 2π f A / v, the friction coefficient becomes
/// μ (1 − r g(Vr)), g = 0 for Vr ≤ 1 and 1 − 1/Vr above: the tool only separates from the
/// soil, and so only breaks the friction contact, when its vibration velocity exceeds the
/// forward speed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionReduction {
    /// Largest fractional reduction r of μ (Vr → ∞); prior 0–0.5.
    pub max_reduction: f64,
}

impl FrictionReduction {
    /// Friction multiplier at a velocity ratio.
    pub fn factor(&self, velocity_ratio: f64) -> f64 {
        let g = if velocity_ratio > 1.0 {
            1.0 - 1.0 / velocity_ratio
        } else {
            0.0
        };
        (1.0 - self.max_reduction * g).clamp(0.0, 1.0)
    }
}

/// Soil acceleration force the DEM under-resolves (Söhne; ASABE D497's S² term):
/// F = c ρ_b w d v², ρ_b bulk density, w working width, d depth, v speed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilInertia {
    /// Dimensionless coefficient c; prior 0–20 (c ≈ 1 is the momentum flux of the cut layer).
    pub coefficient: f64,
}

impl SoilInertia {
    /// Force, N.
    pub fn force(&self, bulk_density: f64, width: f64, depth: f64, speed_ms: f64) -> f64 {
        self.coefficient * bulk_density * width * depth * speed_ms * speed_ms
    }
}

/// Motion resistance of the harvester's wheels and depth rollers, which the hitch load cell
/// sees and a shovel-only DEM does not: F = ρ W (ASABE D497 motion-resistance ratio ρ).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollingResistance {
    /// Motion-resistance ratio ρ; prior 0.02–0.2.
    pub coefficient: f64,
    /// Load carried by wheels and rollers, N; default 30 kN (harvester.md / sim-to-real.md).
    pub wheel_load_n: f64,
}

impl RollingResistance {
    /// Force, N; zero when the harvester stands still.
    pub fn force(&self, speed_ms: f64) -> f64 {
        if speed_ms > 1e-3 {
            self.coefficient * self.wheel_load_n
        } else {
            0.0
        }
    }
}

/// Soil strength different from the calibrated one (moisture, compaction): scales the soil's
/// cohesion energy density (and, for non-cohesive soils, the soil–soil friction).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilStrength {
    /// Multiplier on cohesion; prior 0.5–2.
    pub scale: f64,
}

/// Actual digging depth different from the nominal one (depth-roller setting, undulation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthOffset {
    /// Depth error, m (positive = deeper); prior ±0.05 m.
    pub offset_m: f64,
}

/// Load-cell and PLC measurement effects.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeasurementEffects {
    /// Extra first-order lag of the load cell, s; prior 0–2 s.
    pub extra_lag_s: f64,
    /// Gain error of the load cell (1 = exact); prior 0.9–1.1.
    pub gain: f64,
    /// Offset of the load cell, N; prior ±3 kN.
    pub offset_n: f64,
}

impl Default for MeasurementEffects {
    fn default() -> Self {
        Self {
            extra_lag_s: 0.0,
            gain: 1.0,
            offset_n: 0.0,
        }
    }
}

/// All optional effects; the default is none (the calibrated twin).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Effects {
    /// Friction reduction by vibration (DEM).
    pub friction_reduction: Option<FrictionReduction>,
    /// Soil inertia ∝ v² (body).
    pub soil_inertia: Option<SoilInertia>,
    /// Rolling resistance of wheels and rollers (body).
    pub rolling_resistance: Option<RollingResistance>,
    /// Soil strength scale (DEM).
    pub soil_strength: Option<SoilStrength>,
    /// Depth error (DEM).
    pub depth_offset: Option<DepthOffset>,
    /// Measurement lag, gain and offset (PLC).
    pub measurement: MeasurementEffects,
}

impl Effects {
    /// Checks every parameter against its physical range (wider than the prior).
    pub fn validate(&self) -> Result<(), String> {
        let chk = |name: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!("effect {name} = {v} must lie in [{lo}, {hi}]"))
            }
        };
        if let Some(f) = self.friction_reduction {
            chk(
                "friction_reduction.max_reduction",
                f.max_reduction,
                0.0,
                1.0,
            )?;
        }
        if let Some(s) = self.soil_inertia {
            chk("soil_inertia.coefficient", s.coefficient, 0.0, 100.0)?;
        }
        if let Some(r) = self.rolling_resistance {
            chk("rolling_resistance.coefficient", r.coefficient, 0.0, 1.0)?;
            chk("rolling_resistance.wheel_load_n", r.wheel_load_n, 0.0, 1e6)?;
        }
        if let Some(s) = self.soil_strength {
            chk("soil_strength.scale", s.scale, 0.05, 20.0)?;
        }
        if let Some(d) = self.depth_offset {
            chk("depth_offset.offset_m", d.offset_m, -0.15, 0.15)?;
        }
        let m = self.measurement;
        chk("measurement.extra_lag_s", m.extra_lag_s, 0.0, 60.0)?;
        chk("measurement.gain", m.gain, 0.1, 10.0)?;
        chk("measurement.offset_n", m.offset_n, -1e5, 1e5)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn effect_formulas() {
        let f = FrictionReduction { max_reduction: 0.2 };
        assert_eq!(f.factor(0.5), 1.0);
        assert!((f.factor(2.0) - 0.9).abs() < 1e-12);
        let s = SoilInertia { coefficient: 1.0 };
        assert!((s.force(1500.0, 1.6, 0.2, 1.0) - 480.0).abs() < 1e-9);
        let r = RollingResistance {
            coefficient: 0.1,
            wheel_load_n: 30_000.0,
        };
        assert_eq!(r.force(1.0), 3000.0);
        assert_eq!(r.force(0.0), 0.0);
        assert!(Effects::default().validate().is_ok());
        let bad = Effects {
            depth_offset: Some(DepthOffset { offset_m: f64::NAN }),
            ..Effects::default()
        };
        assert!(bad.validate().unwrap_err().contains("depth_offset"));
    }
}

//! The candidate library: each unmodelled effect of `dem_core::plant::effects` as a column of
//! the steady-draught residual, with its physical parameter, unit, prior (fit bounds) and the
//! experiment that isolates it. Adding an effect means adding a variant here (and its part in
//! the plant); the diagnosis iterates over [`Effect::ALL`].

use super::emulator::{Emulator, Magnitudes};
use super::field::PointKind;
use dem_core::plant::effects::{
    DepthOffset, Effects, FrictionReduction, MeasurementEffects, RollingResistance, SoilInertia,
    SoilStrength,
};
use serde::{Deserialize, Serialize};

/// One candidate effect.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Effect {
    /// E1 vibration-dependent soil–steel friction reduction (DEM).
    FrictionReduction,
    /// E2 soil inertia ∝ v² (body).
    SoilInertia,
    /// E3 wheel and depth-roller rolling resistance (body).
    RollingResistance,
    /// E4 soil strength scale (DEM).
    SoilStrength,
    /// E5 digging-depth error (DEM).
    DepthOffset,
    /// E6 extra load-cell / PLC lag (measurement).
    MeasurementLag,
    /// E7a load-cell gain error (measurement).
    SensorGain,
    /// E7b load-cell offset (measurement).
    SensorOffset,
}

impl Effect {
    /// The whole library.
    pub const ALL: [Effect; 8] = [
        Effect::FrictionReduction,
        Effect::SoilInertia,
        Effect::RollingResistance,
        Effect::SoilStrength,
        Effect::DepthOffset,
        Effect::MeasurementLag,
        Effect::SensorGain,
        Effect::SensorOffset,
    ];

    /// Short name (as in JSON).
    pub fn name(self) -> &'static str {
        match self {
            Effect::FrictionReduction => "friction_reduction",
            Effect::SoilInertia => "soil_inertia",
            Effect::RollingResistance => "rolling_resistance",
            Effect::SoilStrength => "soil_strength",
            Effect::DepthOffset => "depth_offset",
            Effect::MeasurementLag => "measurement_lag",
            Effect::SensorGain => "sensor_gain",
            Effect::SensorOffset => "sensor_offset",
        }
    }

    /// Plain-words name (for report sentences).
    pub fn label(self) -> &'static str {
        match self {
            Effect::FrictionReduction => "vibration friction reduction",
            Effect::SoilInertia => "soil inertia",
            Effect::RollingResistance => "rolling resistance",
            Effect::SoilStrength => "soil strength",
            Effect::DepthOffset => "digging-depth error",
            Effect::MeasurementLag => "load-cell lag",
            Effect::SensorGain => "load-cell gain",
            Effect::SensorOffset => "load-cell offset",
        }
    }

    /// The experiment that measures this effect on its own (what separates it from any
    /// unmodelled effect of the same shape on steady means).
    pub fn isolating_experiment(self) -> &'static str {
        match self {
            Effect::FrictionReduction => {
                "vibration on/off and amplitude steps at fixed speed (friction reduction follows the velocity ratio)"
            }
            Effect::SoilInertia => {
                "constant-depth speed steps within one pass, over a wider speed range (soil inertia grows with v²)"
            }
            Effect::RollingResistance => "tow with the shovel lifted (rolling resistance alone)",
            Effect::SoilStrength => "cone-index and moisture logs along the passes (soil strength)",
            Effect::DepthOffset => "the digging depth measured (hitch position / depth roller)",
            Effect::MeasurementLag => {
                "setpoint steps logged as time series (a lag shows in the step response)"
            }
            Effect::SensorGain => "a load-cell check with a known pull (reference dynamometer)",
            Effect::SensorOffset => "a zero reading at standstill (offset)",
        }
    }

    /// Parses a short name.
    #[cfg(test)]
    pub fn from_name(s: &str) -> Option<Effect> {
        Effect::ALL.iter().copied().find(|e| e.name() == s)
    }

    /// Where the effect acts.
    pub fn part(self) -> &'static str {
        match self {
            Effect::FrictionReduction | Effect::SoilStrength | Effect::DepthOffset => "DEM",
            Effect::SoilInertia | Effect::RollingResistance => "harvester body",
            _ => "PLC measurement",
        }
    }

    /// Fit bounds: the prior ranges of `effects.rs`, with sign priors where physics fixes
    /// the sign (friction can only fall, inertia and rolling resistance only add).
    pub fn bounds(self) -> (f64, f64) {
        match self {
            Effect::FrictionReduction => (0.0, 0.5),
            Effect::SoilInertia => (0.0, 20.0),
            Effect::RollingResistance => (0.0, 0.2),
            Effect::SoilStrength => (-0.5, 1.0),
            Effect::DepthOffset => (-0.05, 0.05),
            Effect::MeasurementLag => (0.0, 2.0),
            Effect::SensorGain => (-0.1, 0.1),
            Effect::SensorOffset => (-3000.0, 3000.0),
        }
    }

    /// Physical sign of the DEM-derived column (∂ draught / ∂ magnitude), for the effects
    /// whose column comes from DEM runs: digging deeper and stronger soil raise draught
    /// (Reece / McKyes: between linear and quadratic in depth, linear in cohesion), less
    /// soil–steel friction lowers it. `None`: the column is analytic and right by
    /// construction.
    pub fn expected_sign(self) -> Option<f64> {
        match self {
            Effect::DepthOffset | Effect::SoilStrength => Some(1.0),
            Effect::FrictionReduction => Some(-1.0),
            _ => None,
        }
    }

    /// Whether steady means carry any information on it (a linear filter keeps the mean).
    pub fn steady_identifiable(self) -> bool {
        self != Effect::MeasurementLag
    }

    /// The residual column at point `i`: ∂(PLC draught)/∂θ at θ = 0, N per unit.
    pub fn column(self, em: &Emulator, i: usize) -> f64 {
        let p = &em.points[i];
        match self {
            Effect::FrictionReduction => p.d_friction,
            Effect::SoilInertia => em.inertia_column(i),
            Effect::RollingResistance => super::emulator::WHEEL_LOAD_N,
            Effect::SoilStrength => p.d_strength,
            Effect::DepthOffset => p.d_depth,
            Effect::MeasurementLag => 0.0,
            Effect::SensorGain => p.base_n,
            Effect::SensorOffset => 1.0,
        }
    }

    /// The column at an auxiliary row, exact (no DEM: the shovel is lifted). The reading is
    /// gain × hitch force + offset with hitch force 0 at standstill and ρW on tow, so: offset
    /// 1 at both; rolling resistance W on tow; gain the baseline hitch force, 0 at both (the
    /// twin as is has no rolling resistance); soil, inertia and lag effects 0.
    pub fn aux_column(self, kind: PointKind) -> f64 {
        match (self, kind) {
            (Effect::SensorOffset, PointKind::Standstill | PointKind::Tow) => 1.0,
            (Effect::RollingResistance, PointKind::Tow) => super::emulator::WHEEL_LOAD_N,
            _ => 0.0,
        }
    }

    /// The column at an observation: the emulator's at a digging point `i`, the exact
    /// [`Effect::aux_column`] at a standstill or tow row (`i` unused).
    pub fn column_at(self, em: &Emulator, kind: PointKind, i: usize) -> f64 {
        if kind.is_aux() {
            self.aux_column(kind)
        } else {
            self.column(em, i)
        }
    }

    /// As [`Effect::isolating_experiment`], but aware of the auxiliary rows the data hold:
    /// an experiment already in the data is not recommended again as if it were missing.
    pub fn isolating_experiment_given(self, aux: AuxRows) -> String {
        match self {
            Effect::RollingResistance if aux.tow => {
                "more tow rows with the shovel lifted (the data's tow rows already measure rolling resistance; repeats narrow it)".into()
            }
            Effect::SensorOffset if aux.standstill => {
                "more zero readings at standstill (the data's standstill rows already measure the offset; repeats narrow it)".into()
            }
            _ => self.isolating_experiment().into(),
        }
    }

    /// Sets this effect's magnitude.
    pub fn set(self, m: &mut Magnitudes, value: f64) {
        match self {
            Effect::FrictionReduction => m.friction = value,
            Effect::SoilInertia => m.inertia = value,
            Effect::RollingResistance => m.rolling = value,
            Effect::SoilStrength => m.strength = value,
            Effect::DepthOffset => m.depth = value,
            Effect::MeasurementLag => m.lag = value,
            Effect::SensorGain => m.gain = value,
            Effect::SensorOffset => m.offset = value,
        }
    }

    /// Gets this effect's magnitude.
    pub fn get(self, m: &Magnitudes) -> f64 {
        match self {
            Effect::FrictionReduction => m.friction,
            Effect::SoilInertia => m.inertia,
            Effect::RollingResistance => m.rolling,
            Effect::SoilStrength => m.strength,
            Effect::DepthOffset => m.depth,
            Effect::MeasurementLag => m.lag,
            Effect::SensorGain => m.gain,
            Effect::SensorOffset => m.offset,
        }
    }

    /// Range the proof suite draws injected magnitudes from: the prior, without the part
    /// too small to matter against field noise (sign drawn at random where both exist).
    pub fn injection_range(self) -> (f64, f64, bool) {
        match self {
            Effect::FrictionReduction => (0.2, 0.5, false),
            Effect::SoilInertia => (4.0, 15.0, false),
            Effect::RollingResistance => (0.05, 0.15, false),
            Effect::SoilStrength => (0.2, 0.5, true),
            Effect::DepthOffset => (0.015, 0.04, true),
            Effect::MeasurementLag => (0.2, 2.0, false),
            Effect::SensorGain => (0.05, 0.1, true),
            Effect::SensorOffset => (1000.0, 3000.0, true),
        }
    }

    /// The twin's effects for a set of magnitudes (for a DEM re-run or an effects file).
    pub fn to_effects(m: &Magnitudes) -> Effects {
        let some = |x: f64| x != 0.0;
        Effects {
            friction_reduction: some(m.friction).then_some(FrictionReduction {
                max_reduction: m.friction,
            }),
            soil_inertia: some(m.inertia).then_some(SoilInertia {
                coefficient: m.inertia,
            }),
            rolling_resistance: some(m.rolling).then_some(RollingResistance {
                coefficient: m.rolling,
                wheel_load_n: super::emulator::WHEEL_LOAD_N,
            }),
            soil_strength: some(m.strength).then_some(SoilStrength {
                scale: 1.0 + m.strength,
            }),
            depth_offset: some(m.depth).then_some(DepthOffset { offset_m: m.depth }),
            measurement: MeasurementEffects {
                extra_lag_s: m.lag,
                gain: 1.0 + m.gain,
                offset_n: m.offset,
            },
        }
    }
}

/// A generic nuisance signature: the shape any unmodelled effect of a whole class leaves on
/// steady means. The library can never be complete for these classes ("something adds a
/// constant force", "something scales the draught"), so a library effect whose column the
/// data cannot tell from one of them is not identifiable against unmodelled effects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Generic {
    /// A constant additive force, N (column 1).
    Constant,
    /// A proportional scale of the twin's own draught profile (column = twin draught).
    Scale,
}

impl Generic {
    /// Both classes.
    pub const ALL: [Generic; 2] = [Generic::Constant, Generic::Scale];

    /// Short name (as in JSON).
    pub fn name(self) -> &'static str {
        match self {
            Generic::Constant => "constant",
            Generic::Scale => "scale",
        }
    }

    /// The column at emulator point `i`, N per unit (N; fraction of the twin's draught).
    pub fn column(self, em: &Emulator, i: usize) -> f64 {
        match self {
            Generic::Constant => 1.0,
            Generic::Scale => em.points[i].base_n,
        }
    }

    /// The column at an observation: 0 at standstill and tow rows, because both classes are
    /// forces *while digging* (a constant soil or body force that also acts with the shovel
    /// lifted is what rolling resistance and the offset already describe).
    pub fn column_at(self, em: &Emulator, kind: PointKind, i: usize) -> f64 {
        if kind.is_aux() {
            0.0
        } else {
            self.column(em, i)
        }
    }

    /// "a constant force of +2000 N" / "a scale of ×1.050 on the twin's draught".
    pub fn describe(self, v: f64) -> String {
        match self {
            Generic::Constant => format!("a constant force of {v:+.0} N"),
            Generic::Scale => format!("a scale of ×{:.3} on the twin's draught", 1.0 + v),
        }
    }

    /// "any constant effect" / "any effect proportional to the twin's draught".
    pub fn class(self) -> &'static str {
        match self {
            Generic::Constant => "any constant effect",
            Generic::Scale => "any effect proportional to the twin's draught",
        }
    }
}

/// Which auxiliary rows (standstill, tow) the field data hold: they decide which separating
/// experiments are already done.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct AuxRows {
    /// At least one standstill row.
    pub standstill: bool,
    /// At least one tow row.
    pub tow: bool,
}

impl AuxRows {
    /// Neither kind.
    pub fn none(self) -> bool {
        !self.standstill && !self.tow
    }
}

/// As [`separating_experiment`], but aware of the auxiliary rows the data hold (without any,
/// exactly [`separating_experiment`]).
pub fn separating_experiment_given(a: Effect, b: Effect, aux: AuxRows) -> String {
    use Effect::*;
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    match (a, b, aux.standstill, aux.tow) {
        (_, _, false, false) => separating_experiment(a, b).into(),
        (RollingResistance, SensorOffset, false, true) => {
            "a zero reading at standstill (offset): the data's tow rows read rolling resistance plus the offset, so alone they cannot split the two".into()
        }
        (RollingResistance, SensorOffset, true, false) => {
            "tow with the shovel lifted (rolling resistance alone); the data's standstill rows already fix the offset".into()
        }
        (RollingResistance, SensorOffset, true, true) => {
            "more standstill and tow rows (the data's rows separate them in principle; repeats narrow the estimates)".into()
        }
        (RollingResistance, _, _, true) | (_, RollingResistance, _, true) => format!(
            "{} (the data's tow rows already measure rolling resistance; repeats narrow it)",
            separating_experiment(a, b)
        ),
        (SensorOffset, _, true, _) | (_, SensorOffset, true, _) => format!(
            "{} (the data's standstill rows already measure the offset; repeats narrow it)",
            separating_experiment(a, b)
        ),
        _ => separating_experiment(a, b).into(),
    }
}

/// The experiment that separates two effects (sim-to-real.md §2 step 4).
pub fn separating_experiment(a: Effect, b: Effect) -> &'static str {
    use Effect::*;
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    match (a, b) {
        (RollingResistance, SensorOffset) => {
            "tow with the shovel lifted (rolling resistance alone) and a zero reading at standstill (offset)"
        }
        (SoilInertia, SoilStrength) | (SoilInertia, SensorGain) | (SoilInertia, DepthOffset) => {
            "constant-depth speed steps within one pass, over a wider speed range (a v² term cannot hide in a drift or a scale)"
        }
        (SoilStrength, DepthOffset) => {
            "depth steps at fixed frequency and speed, with the depth measured (hitch position / depth roller)"
        }
        (SoilStrength, SensorGain) | (DepthOffset, SensorGain) => {
            "a load-cell check with a known pull (reference dynamometer); cone-index and moisture logs for strength; measured depth"
        }
        (FrictionReduction, _) | (_, FrictionReduction) => {
            "vibration on/off and amplitude steps at fixed speed (friction reduction follows the velocity ratio)"
        }
        (MeasurementLag, _) | (_, MeasurementLag) => {
            "setpoint steps logged as time series (a lag shows in the step response, not in steady means)"
        }
        (RollingResistance, _) | (_, RollingResistance) => {
            "tow with the shovel lifted: rolling resistance remains, the shovel's draught vanishes"
        }
        (SensorOffset, _) | (_, SensorOffset) => {
            "a zero reading with the harvester at standstill (offset) and a known pull"
        }
        _ => "vary frequency, speed and depth independently, with repeats",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_effects_map() {
        for e in Effect::ALL {
            assert_eq!(Effect::from_name(e.name()), Some(e));
            let (lo, hi) = e.bounds();
            assert!(lo < hi);
            let (a, b, _) = e.injection_range();
            assert!(a >= 0.0 && b <= hi.max(-lo) + 1e-12, "{e:?}");
        }
        let mut m = Magnitudes::default();
        Effect::SoilStrength.set(&mut m, 0.3);
        Effect::SensorOffset.set(&mut m, -200.0);
        let fx = Effect::to_effects(&m);
        assert_eq!(fx.soil_strength.unwrap().scale, 1.3);
        assert_eq!(fx.measurement.offset_n, -200.0);
        assert!(fx.friction_reduction.is_none());
        assert!(fx.validate().is_ok());
        assert!(
            separating_experiment(Effect::SensorOffset, Effect::RollingResistance)
                .contains("lifted")
        );
    }

    #[test]
    fn auxiliary_columns_and_experiments() {
        use PointKind::*;
        let em = Emulator::from_cache(&super::super::emulator::tests::synthetic_cache(
            "twin", 1, 0.0,
        ))
        .unwrap();
        let w = super::super::emulator::WHEEL_LOAD_N;
        for e in Effect::ALL {
            let (s, t) = (e.column_at(&em, Standstill, 0), e.column_at(&em, Tow, 0));
            let want = match e {
                Effect::SensorOffset => (1.0, 1.0),
                Effect::RollingResistance => (0.0, w),
                _ => (0.0, 0.0),
            };
            assert_eq!((s, t), want, "{e:?}");
            assert_eq!(e.column_at(&em, Dig, 3), e.column(&em, 3));
        }
        for g in Generic::ALL {
            assert_eq!(g.column_at(&em, Standstill, 0), 0.0);
            assert_eq!(g.column_at(&em, Tow, 0), 0.0);
            assert_eq!(g.column_at(&em, Dig, 2), g.column(&em, 2));
        }
        let (rr, off) = (Effect::RollingResistance, Effect::SensorOffset);
        let none = AuxRows::default();
        assert_eq!(
            separating_experiment_given(rr, off, none),
            separating_experiment(rr, off)
        );
        let tow_only = AuxRows {
            standstill: false,
            tow: true,
        };
        let s = separating_experiment_given(off, rr, tow_only);
        assert!(s.starts_with("a zero reading at standstill"), "{s}");
        let still_only = AuxRows {
            standstill: true,
            tow: false,
        };
        let s = separating_experiment_given(rr, off, still_only);
        assert!(
            s.starts_with("tow with the shovel lifted") && s.contains("already fix the offset"),
            "{s}"
        );
        assert!(!off
            .isolating_experiment_given(still_only)
            .starts_with("a zero reading"));
        assert_eq!(
            rr.isolating_experiment_given(still_only),
            rr.isolating_experiment()
        );
    }
}

//! The plant: what the twin simulates below every adapter (ROS 2 node, CAN bridge, bag
//! replay, gap diagnosis), so they all run one and the same model.
//!
//! ```text
//! setpoints ──► actuators (motor, tractor lags) ──► DEM shovel strip ──► tool load
//!                                                      │                    │
//!                           harvester body (effects) ──┴──► hitch force ──► PLC measurement ──► PlcSample
//! ```
//!
//! * [`setpoints`]: validation shared by every source.
//! * Actuators: first-order lags of the hydraulic vibration motor and the tractor speed, in
//!   closed form ([`crate::vibration::ShovelMotion`]); time constants in
//!   [`crate::vibration::VibrationMechanism`] (0.4 s and 1.5 s by default).
//! * DEM: [`crate::digging::DiggingStrip`], fidelity chosen by a [`Preset`].
//! * Harvester body and optional unmodelled effects: [`effects`].
//! * PLC: [`plc`] (load-cell filter, cycle sampling, quantisation).
//!
//! A plant is advanced one DEM step at a time ([`Plant::step`]); a PLC sample comes out at
//! every cycle boundary. Setpoints act at the simulated time they are applied.

pub mod effects;
pub mod plc;
pub mod setpoints;
pub mod steady;

pub use effects::Effects;
pub use plc::{PlcConfig, PlcMeasurement, PlcSample, VibrationState};
pub use setpoints::{Setpoint, SetpointError, Setpoints};

use crate::crop::PlantSpec;
use crate::digging::{DiggingError, DiggingSpec, DiggingStrip, FreshSoil, StripCrop, ToolLoad};
use crate::shovel::ShovelSpec;
use crate::vibration::ShovelMotion;
use serde::{Deserialize, Serialize};

/// km/h per m/s.
const KMH: f64 = 3.6;

/// Errors building or running the plant.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    /// Bad configuration.
    #[error("plant configuration: {0}")]
    Config(String),
    /// The DEM failed.
    #[error(transparent)]
    Digging(#[from] DiggingError),
    /// A rejected setpoint.
    #[error(transparent)]
    Setpoint(#[from] SetpointError),
}

/// Fidelity presets of the DEM shovel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Coarse particles for the live node (real-time on 2 cores is the target).
    Twin,
    /// Fine particles at the calibration radius, for offline validation.
    Reference,
}

impl Preset {
    /// All presets.
    pub const ALL: [Preset; 2] = [Preset::Twin, Preset::Reference];

    /// Name as used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Preset::Twin => "twin",
            Preset::Reference => "reference",
        }
    }

    /// Parses a preset name.
    pub fn from_name(s: &str) -> Result<Self, PlantError> {
        match s {
            "twin" => Ok(Preset::Twin),
            "reference" => Ok(Preset::Reference),
            _ => Err(PlantError::Config(format!(
                "unknown preset '{s}': use 'twin' or 'reference'"
            ))),
        }
    }

    /// The crop of this preset (for [`DiggingSpec::crop`]): the field's plant for
    /// `reference`; for `twin` the plant coarse-grained 2× like its soil: roots of twice the
    /// field's 5.5 mm diameter, a stem of twice its 9 mm radius, bonds by the coarse-graining
    /// rule, and the plant tissue's stiffness for the stem (see
    /// [`StripCrop::max_shear_modulus`]). That keeps the twin's step 3× shorter than its
    /// soil's alone (sandy loam, 6.9e-5 against 2.0e-4 s) instead of 23× (the field plant's
    /// stem: light, stiff, 9 mm). Plants are about 0.1 kg in some 270 kg/s of soil at
    /// 2 km/h; the fork drew 9.5 % less with them (2 seeds), likely from the grains removed
    /// to make room for each plant, not from the plants: when every 20 mm grain touching a
    /// member went, that was 1.8–2.4 kg of soil per plant where its volume displaces 0.25 kg;
    /// shrinking the grains in the way instead takes 1.2–1.5 kg
    /// ([`crate::digging::DiggingStrip::crop_cavity_kg`]).
    pub fn crop(&self) -> StripCrop {
        match self {
            Preset::Twin => StripCrop {
                plant: PlantSpec {
                    root_diameter: 0.011,
                    stem_radius: 0.018,
                    ..PlantSpec::default()
                },
                max_shear_modulus: Some(5e6),
                bond_coarse_graining: 2.0,
                ..StripCrop::default()
            },
            Preset::Reference => StripCrop::default(),
        }
    }

    /// The DEM strip of this preset for a soil, shovel and depth.
    ///
    /// | preset | base radius | radii | window (ahead / behind) | Rayleigh fraction |
    /// |---|---|---|---|---|
    /// | twin | 20 mm (clay: 80 % in dimers, 0.4 m tile) | 0.8–1.2 × base | 0.25 / 0.15 m | 0.30, restitution ≥ 0.3 |
    /// | reference | 10 mm | 0.5–1.5 × base (the study's spread) | 0.35 / 0.20 m | 0.20 |
    ///
    /// Both use the coarse-graining rule of [`crate::contact::ContactLaw::coarse_grained`]
    /// relative to the 10 mm calibration radius. The twin's narrow radius spread keeps its
    /// smallest grain, which sets the time step, large.
    pub fn digging_spec(&self, soil: &str, shovel: ShovelSpec) -> DiggingSpec {
        // The study's EDEM damping factor of the clay's hysteretic contacts: its dashpot makes
        // the draught rise with speed. It is not coarse-grained. Dividing it by the grain-size
        // ratio (0.25 at 20 mm) matched the field after a 1 m warm-up, but after 10–30 m of
        // travel it drew 1.75–2.2 × the field, against 0.64–0.92 at 0.5
        // (docs/calibration/dashpot.md).
        let damping = (soil == "clay").then_some(0.5);
        // Calibrated cohesion correction of the coarse twin preset in clay, with its dimers
        // (`docs/calibration/clay.md`); the reference preset is at the calibration radius.
        let twin_cohesion = if soil == "clay" { 8.0 } else { 1.0 };
        // The clay twin's grains: 80 % glued into dimers. Single spheres roll where the
        // study's multi-sphere clay particles interlock; on spheres the twin drew 37 % of the
        // field draught and showed no frequency effect at 1 km/h, with dimers 76 % and −15 %
        // (field −23 %). The sandy loam and the reference preset are not recalibrated yet.
        let twin_dimers = (soil == "clay").then_some(0.8);
        let base = DiggingSpec {
            soil: soil.to_string(),
            hysteretic_damping: damping,
            bed_depth: shovel.depth + 0.1,
            shovel,
            ..DiggingSpec::default()
        };
        match self {
            Preset::Twin => DiggingSpec {
                base_radius: 0.02,
                radius_scale: [0.8, 1.2],
                ahead: 0.25,
                behind: 0.15,
                rayleigh_fraction: 0.3,
                min_restitution: Some(0.3),
                cohesion_scale: twin_cohesion,
                dimer_fraction: twin_dimers,
                // A tile twice the strip's pitch: its packing, and its dimers, repeat less
                // often along the travel (seed spread 12 % instead of 15 % with dimers).
                tile_length: if twin_dimers.is_some() {
                    0.4
                } else {
                    base.tile_length
                },
                ..base
            },
            Preset::Reference => DiggingSpec {
                base_radius: 0.01,
                radius_scale: [0.5, 1.5],
                ahead: 0.35,
                behind: 0.2,
                rayleigh_fraction: 0.2,
                ..base
            },
        }
    }
}

/// Everything that defines a plant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// The DEM strip.
    pub digging: DiggingSpec,
    /// PLC measurement model.
    #[serde(default)]
    pub plc: PlcConfig,
    /// Optional unmodelled effects (default none).
    #[serde(default)]
    pub effects: Effects,
    /// Setpoints at t = 0 (the run starts in steady motion at these).
    pub initial: Setpoints,
}

impl PlantConfig {
    /// Checks everything before the (slow) build.
    pub fn validate(&self) -> Result<(), PlantError> {
        self.digging.validate()?;
        self.plc.validate().map_err(PlantError::Config)?;
        self.effects.validate().map_err(PlantError::Config)?;
        self.initial.validate()?;
        Ok(())
    }

    /// The DEM spec with the depth effect applied.
    pub fn effective_digging(&self) -> DiggingSpec {
        let mut d = self.digging.clone();
        if let Some(o) = self.effects.depth_offset {
            d.shovel.depth += o.offset_m;
            d.bed_depth = d.bed_depth.max(d.shovel.depth + 0.1);
        }
        d
    }
}

/// The running plant.
#[derive(Debug)]
pub struct Plant {
    config: PlantConfig,
    strip: DiggingStrip,
    plc: PlcMeasurement,
    setpoints: Setpoints,
    /// Cutting edge (on y = 0) in the tool frame, m.
    tip: nalgebra::Vector3<f64>,
    hitch_n: f64,
    last_friction_factor: f64,
    /// Sum and count of the tool load over the running PLC cycle, and the last cycle's mean.
    load_sum: ToolLoad,
    load_n: usize,
    cycle_load: ToolLoad,
}

impl Plant {
    /// Builds the plant on a fresh-soil tile of its (effective) digging spec; generate one
    /// with [`FreshSoil::generate`] or load a saved one.
    pub fn new(config: PlantConfig, tile: FreshSoil) -> Result<Self, PlantError> {
        config.validate()?;
        let spec = config.effective_digging();
        let init = config.initial;
        let motion = ShovelMotion::steady(spec.mechanism, init.speed_kmh / KMH, init.frequency_hz);
        let mut strip = DiggingStrip::new(&spec, tile, motion)?;
        if let Some(s) = config.effects.soil_strength {
            strip.set_cohesion_scale(s.scale)?;
        }
        let sh = strip.shovel();
        let tip = nalgebra::Vector3::new(sh.cutting_edge_x, 0.0, sh.lowest_z);
        let plc = PlcMeasurement::new(config.plc, config.effects.measurement.extra_lag_s, 0.0);
        let mut plant = Self {
            setpoints: init,
            strip,
            plc,
            tip,
            hitch_n: 0.0,
            last_friction_factor: 1.0,
            load_sum: ToolLoad::default(),
            load_n: 0,
            cycle_load: ToolLoad::default(),
            config,
        };
        plant.update_friction()?;
        Ok(plant)
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The DEM strip (particles, sensors).
    pub fn strip(&self) -> &DiggingStrip {
        &self.strip
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.strip.time()
    }

    /// DEM time step, s.
    pub fn dt(&self) -> f64 {
        self.strip.dt()
    }

    /// Setpoints being held.
    pub fn setpoints(&self) -> Setpoints {
        self.setpoints
    }

    /// Applies a setpoint at the current simulated time (after validation); the drives then
    /// follow through their lags. Returns the setpoints now held.
    pub fn apply(&mut self, s: Setpoint) -> Result<Setpoints, SetpointError> {
        let new = self.setpoints.with(s)?;
        if new != self.setpoints {
            self.setpoints = new;
            self.strip.retarget(new.speed_kmh / KMH, new.frequency_hz);
        }
        Ok(new)
    }

    /// Actual speed (km/h) and frequency (Hz) of the drives now.
    pub fn actual(&self) -> (f64, f64) {
        let (_, v, _, f) = self.strip.motion().at(self.time());
        (v * KMH, f)
    }

    /// Vibration amplitude at the cutting edge, m (strike and swing about the pin combined).
    pub fn tip_amplitude(&self) -> f64 {
        self.strip.motion().mechanism.amplitude_at(&self.tip)
    }

    /// Velocity ratio Vr = 2π f A / v of the drives now (∞ at standstill with vibration).
    pub fn velocity_ratio(&self) -> f64 {
        let (v, f) = self.actual();
        2.0 * std::f64::consts::PI * f * self.tip_amplitude() / (v / KMH)
    }

    /// Tool load of the last step (instantaneous, full width).
    pub fn tool_load(&self) -> ToolLoad {
        self.strip.load()
    }

    /// Mean tool load over the last completed PLC cycle (full width): the tool force without
    /// the vibration ripple that one instant of it carries (what `tool/wrench` reports).
    pub fn cycle_load(&self) -> ToolLoad {
        self.cycle_load
    }

    /// Hitch force of the last step: tool draught plus the body's resistances, N.
    pub fn hitch_force(&self) -> f64 {
        self.hitch_n
    }

    /// Drawbar power of the last step from the actual speed, kW.
    pub fn drawbar_power_kw(&self) -> f64 {
        self.hitch_n * self.actual().0 / KMH / 1000.0
    }

    /// The harvester body's resistances at the current speed, N (effects 2 and 3).
    fn body_force(&self) -> f64 {
        let (v, _) = self.actual();
        let v = v / KMH;
        let e = &self.config.effects;
        let d = self.strip.spec();
        let mut f = 0.0;
        if let Some(s) = e.soil_inertia {
            f += s.force(
                self.strip.fresh_bulk_density(),
                d.shovel.working_width,
                d.shovel.depth,
                v,
            );
        }
        if let Some(r) = e.rolling_resistance {
            f += r.force(v);
        }
        f
    }

    fn update_friction(&mut self) -> Result<(), PlantError> {
        if let Some(fr) = self.config.effects.friction_reduction {
            let factor = fr.factor(self.velocity_ratio());
            if (factor - self.last_friction_factor).abs() > 1e-4 {
                self.strip.set_soil_steel_friction_factor(factor)?;
                self.last_friction_factor = factor;
            }
        }
        Ok(())
    }

    /// One DEM step; returns the PLC sample when a PLC cycle ended in it.
    pub fn step(&mut self) -> Result<Option<PlcSample>, PlantError> {
        let dt = self.strip.dt();
        self.strip.step()?;
        let load = self.strip.load();
        self.hitch_n = load.draught_n + self.body_force();
        self.plc.feed(self.hitch_n, dt);
        self.load_sum.draught_n += load.draught_n;
        self.load_sum.vertical_n += load.vertical_n;
        self.load_sum.lateral_n += load.lateral_n;
        self.load_sum.torque_nm += load.torque_nm;
        self.load_n += 1;
        if self.time() + 0.5 * dt >= self.plc.next_cycle() {
            let n = self.load_n.max(1) as f64;
            let s = self.load_sum;
            self.cycle_load = ToolLoad {
                draught_n: s.draught_n / n,
                vertical_n: s.vertical_n / n,
                lateral_n: s.lateral_n / n,
                torque_nm: s.torque_nm / n,
            };
            self.load_sum = ToolLoad::default();
            self.load_n = 0;
            let (v, f) = self.actual();
            let m = self.config.effects.measurement;
            let s = self.plc.sample(
                m.gain,
                m.offset_n,
                f,
                if f > 0.0 { self.tip_amplitude() } else { 0.0 },
                v,
                self.strip.spec().shovel.depth,
                self.setpoints,
            );
            self.update_friction()?;
            return Ok(Some(s));
        }
        Ok(None)
    }

    /// Steps until simulated time `t` (or just past it), collecting the PLC samples.
    pub fn advance_to(&mut self, t: f64) -> Result<Vec<PlcSample>, PlantError> {
        let mut out = Vec::new();
        while self.time() + 0.5 * self.dt() < t {
            if let Some(s) = self.step()? {
                out.push(s);
            }
        }
        Ok(out)
    }
}

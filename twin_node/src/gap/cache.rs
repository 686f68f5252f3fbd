//! The DEM run cache: steady twin runs at the field's operating points, baseline and
//! perturbed (strength, depth, friction reduction), from which [`super::emulator`] builds its
//! columns. Written by `twin gap sweep` to `data/gap/<set>.json`, one file per twin
//! configuration, saved after every run so that an interrupted sweep resumes; a change of
//! configuration (e.g. a recalibrated amplitude) starts the file afresh.

use super::{GapError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which perturbation a run carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum RunKind {
    /// The configuration as calibrated.
    Base,
    /// `soil_strength.scale` = magnitude.
    Strength,
    /// `depth_offset.offset_m` = magnitude.
    Depth,
    /// `friction_reduction.max_reduction` = magnitude.
    Friction,
}

/// The twin configuration a cache belongs to (what `PlantArgs` and the preset resolve to).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CacheConfig {
    /// Soil.
    pub soil: String,
    /// Shovel.
    pub shovel: String,
    /// Nominal depth, m.
    pub depth_m: f64,
    /// Preset.
    pub preset: String,
    /// First packing seed.
    pub seed: u64,
    /// Vibration amplitude at the cutting edge, m.
    pub amplitude_m: f64,
    /// Hysteretic damping override.
    pub hysteretic_damping: Option<f64>,
    /// Cohesion multiplier on top of the preset's (calibration).
    #[serde(default)]
    pub cohesion_scale: Option<f64>,
    /// Restitution floor override (`--restitution-floor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restitution_floor: Option<f64>,
    /// Base particle radius, m (the preset's unless overridden).
    pub base_radius_m: f64,
    /// Averaging window, m of travel.
    pub window_travel_m: f64,
    /// Longest warm-up, m of travel (`SteadyOptions::max_warmup_travel_m`); 0, as in the
    /// caches from before the settling test, is a fixed 1 m.
    #[serde(default)]
    pub max_warmup_travel_m: f64,
    /// Version of the vibration kinematics the runs used: 1 had the swing about the pin
    /// cancel the strike at the cutting edge, 2 (current) has them add up
    /// ([`KINEMATICS_VERSION`]).
    #[serde(default = "kinematics_v1")]
    pub kinematics: u32,
    /// Particle shape and fresh-soil tile of the runs ([`soil_shape`]); caches from before
    /// the dimers have single spheres on a 0.2 m tile.
    #[serde(default = "shape_before_dimers")]
    pub soil_shape: String,
}

/// The soil shape a twin's arguments give, as the cache records it.
pub fn soil_shape_of(plant: &crate::plant_setup::PlantArgs) -> anyhow::Result<String> {
    let sp = dem_core::plant::Setpoints {
        frequency_hz: 0.0,
        speed_kmh: 1.0,
    };
    Ok(soil_shape(
        &plant
            .config(sp, dem_core::plant::PlcConfig::default())?
            .digging,
    ))
}

/// The soil shape of a strip as the cache records it, e.g. `dimers 0.80, tile 0.40 m`.
pub fn soil_shape(d: &dem_core::digging::DiggingSpec) -> String {
    match d.dimer_fraction {
        Some(f) if f > 0.0 => match d.trimer_share.filter(|t| *t > 0.0) {
            Some(t) => format!(
                "dimers {f:.2}, {t:.2} of them trimers, tile {:.2} m",
                d.tile_length
            ),
            None => format!("dimers {f:.2}, tile {:.2} m", d.tile_length),
        },
        _ => format!("spheres, tile {:.2} m", d.tile_length),
    }
}

fn shape_before_dimers() -> String {
    "spheres, tile 0.20 m".into()
}

/// Version of the vibration kinematics of this build (see [`CacheConfig::kinematics`]).
pub const KINEMATICS_VERSION: u32 = 2;

fn kinematics_v1() -> u32 {
    1
}

/// One cached steady run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CachedRun {
    /// Perturbation.
    pub kind: RunKind,
    /// Its magnitude (1 / 0 for the base run).
    pub magnitude: f64,
    /// Packing seed.
    pub seed: u64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Mean PLC draught (measurement model included), N.
    pub plc_draught_n: f64,
    /// Mean tool draught, N.
    pub tool_draught_n: f64,
    /// Standard error of the tool-draught mean (window blocks), N.
    pub draught_se_n: f64,
    /// Mean vertical tool force, N.
    pub vertical_n: f64,
    /// Fresh-soil bulk density, kg/m³.
    pub bulk_density_fresh: f64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
}

impl CachedRun {
    /// True when this run is the one planned by `spec`.
    pub fn matches(&self, spec: &RunSpec) -> bool {
        self.kind == spec.kind
            && (self.magnitude - spec.magnitude).abs() < 1e-9
            && self.seed == spec.seed
            && super::field::same_point(
                self.frequency_hz,
                self.speed_kmh,
                spec.frequency_hz,
                spec.speed_kmh,
            )
    }
}

/// A planned run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSpec {
    /// Perturbation.
    pub kind: RunKind,
    /// Magnitude.
    pub magnitude: f64,
    /// Seed.
    pub seed: u64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Speed, km/h.
    pub speed_kmh: f64,
}

/// A cache file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunCache {
    /// Format version.
    pub schema: u32,
    /// Name of the set (`twin`, `truth`, ...).
    pub set: String,
    /// What the set is for.
    pub description: String,
    /// The configuration.
    pub config: CacheConfig,
    /// Runs in the order they were made.
    pub runs: Vec<CachedRun>,
}

/// Current cache format.
pub const SCHEMA: u32 = 1;

impl RunCache {
    /// Loads a cache file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| GapError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let c: RunCache = serde_json::from_str(&text)
            .map_err(|e| GapError::Cache(format!("{}: {e}", path.display())))?;
        if c.schema != SCHEMA {
            return Err(GapError::Cache(format!(
                "{}: schema {} (expected {SCHEMA}); regenerate with `twin gap sweep`",
                path.display(),
                c.schema
            )));
        }
        Ok(c)
    }

    /// Saves atomically (write then rename), so an interrupted sweep leaves a valid file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let io = |e| GapError::Io {
            path: path.display().to_string(),
            source: e,
        };
        if let Some(d) = path.parent() {
            std::fs::create_dir_all(d).map_err(io)?;
        }
        let tmp = path.with_extension("json.tmp");
        let text = serde_json::to_string_pretty(self).expect("cache serialises");
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Runs of one kind and magnitude at a point (any seed).
    pub fn find(&self, kind: RunKind, f: f64, v: f64) -> Vec<&CachedRun> {
        self.runs
            .iter()
            .filter(|r| {
                r.kind == kind && super::field::same_point(r.frequency_hz, r.speed_kmh, f, v)
            })
            .collect()
    }
}

/// Perturbation levels of a sweep.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Levels {
    /// Cohesion scale of the strength run.
    pub strength_scale: f64,
    /// Depth offset of the depth run, m.
    pub depth_offset_m: f64,
    /// Friction reduction of the friction run.
    pub friction_reduction: f64,
    /// Extra packing seeds of the baseline (seed spread).
    pub extra_seeds: u64,
    /// Extra packing seeds of each sensitivity run (at most `extra_seeds`): a settled run
    /// forgets its packing, so a same-seed difference carries two runs' noise, and the
    /// emulator averages it over the seeds that have both runs.
    pub extra_sensitivity_seeds: u64,
}

/// The run plan for a set of points: baseline first (what the real-data diagnosis needs
/// most), then the sensitivity runs, then the extra seeds of the baseline and of the
/// sensitivity runs. Friction runs only where the
/// velocity ratio exceeds 1: below it the friction factor is exactly 1 and the run would
/// repeat the baseline bit for bit.
pub fn plan(points: &[(f64, f64)], seed: u64, amplitude_m: f64, lv: &Levels) -> Vec<RunSpec> {
    let mut out = Vec::new();
    let mk = |kind, magnitude, seed, (f, v): (f64, f64)| RunSpec {
        kind,
        magnitude,
        seed,
        frequency_hz: f,
        speed_kmh: v,
    };
    for &p in points {
        out.push(mk(RunKind::Base, 0.0, seed, p));
    }
    // Every packing's sensitivity runs in one order: strength, depth, friction.
    let sensitivity = |out: &mut Vec<RunSpec>, s: u64| {
        for (kind, magnitude) in [
            (RunKind::Strength, lv.strength_scale),
            (RunKind::Depth, lv.depth_offset_m),
            (RunKind::Friction, lv.friction_reduction),
        ] {
            for &p in points {
                if kind != RunKind::Friction || velocity_ratio(p.0, p.1, amplitude_m) > 1.0 {
                    out.push(mk(kind, magnitude, s, p));
                }
            }
        }
    };
    sensitivity(&mut out, seed);
    for k in 1..=lv.extra_seeds {
        for &p in points {
            out.push(mk(RunKind::Base, 0.0, seed + k, p));
        }
    }
    for k in 1..=lv.extra_sensitivity_seeds.min(lv.extra_seeds) {
        sensitivity(&mut out, seed + k);
    }
    out
}

/// Velocity ratio 2π f A / v (v in km/h).
pub fn velocity_ratio(frequency_hz: f64, speed_kmh: f64, amplitude_m: f64) -> f64 {
    2.0 * std::f64::consts::PI * frequency_hz * amplitude_m / (speed_kmh / 3.6).max(1e-6)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_skips_friction_below_unit_velocity_ratio() {
        let pts = [(5.0, 1.0), (5.0, 4.0), (12.5, 2.0)];
        let lv = Levels {
            strength_scale: 1.3,
            depth_offset_m: 0.03,
            friction_reduction: 0.4,
            extra_seeds: 1,
            extra_sensitivity_seeds: 0,
        };
        let p = plan(&pts, 1, 0.011, &lv);
        let fr: Vec<_> = p.iter().filter(|r| r.kind == RunKind::Friction).collect();
        // Vr(5, 1) = 1.24, Vr(5, 4) = 0.31, Vr(12.5, 2) = 1.56.
        assert_eq!(fr.len(), 2);
        assert_eq!(p.len(), 3 * 3 + 2 + 3);
        assert_eq!(p.iter().filter(|r| r.seed == 2).count(), 3);
        // A second packing of every sensitivity run, only where its baseline exists.
        let both = plan(
            &pts,
            1,
            0.011,
            &Levels {
                extra_sensitivity_seeds: 3,
                ..lv
            },
        );
        assert_eq!(both.len(), p.len() + 3 * 2 + 2);
        assert!(both.iter().all(|r| r.seed <= 2));
        assert_eq!(both[..p.len()], p[..], "the plan of before comes first");
    }
}

//! Command-line selection of the plant (soil, shovel, depth, preset, effects), shared by
//! `twin run`, `twin predict`, `twin replay --drive` and `twin gap`, so they all build the
//! same plant from the same arguments.

use anyhow::{Context, Result};
use dem_core::digging::FreshSoil;
use dem_core::plant::{Effects, Plant, PlantConfig, PlcConfig, Preset, Setpoints};
use dem_core::shovel::ShovelSpec;
use std::path::PathBuf;

/// Which plant to simulate.
#[derive(clap::Args, Debug, Clone)]
pub struct PlantArgs {
    /// Soil: clay or sandy-loam.
    #[arg(long, default_value = "clay")]
    pub soil: String,
    /// Shovel: fork or s-shaped.
    #[arg(long, default_value = "fork")]
    pub shovel: String,
    /// Digging depth, m.
    #[arg(long, default_value_t = 0.2)]
    pub depth: f64,
    /// Fidelity preset: twin (coarse, live) or reference (fine, offline).
    #[arg(long, default_value = "twin")]
    pub preset: String,
    /// Seed of the soil packing.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Vibration amplitude at the cutting edge, m (default: the calibrated value).
    #[arg(long)]
    pub amplitude: Option<f64>,
    /// Damping factor of the clay's hysteretic contacts (the study's EDEM value is 0.5).
    #[arg(long)]
    pub hysteretic_damping: Option<f64>,
    /// Width of the periodic DEM strip, m (default: two tine pitches, 0.2 m); forces scale to
    /// the 1.6 m working width.
    #[arg(long)]
    pub strip_width: Option<f64>,
    /// Cohesion multiplier on top of the preset's calibrated value.
    #[arg(long)]
    pub cohesion_scale: Option<f64>,
    /// Softer contacts for a longer time step: multiplies every Young's modulus and yield
    /// strength, 0 to 1 (default 1, the study's). The step grows as 1/√scale. With the clay's
    /// linear cohesion pass the same `--cohesion-scale` to keep cohesion per contact load.
    /// Not calibrated (`docs/calibration/real-time.md`).
    #[arg(long)]
    pub stiffness_scale: Option<f64>,
    /// Lowest restitution of any contact (the `twin` preset uses 0.3 to keep its time step;
    /// 0 runs the study's restitutions, soil–steel 0.05, at a time step about 20× smaller).
    #[arg(long)]
    pub restitution_floor: Option<f64>,
    /// Fraction of the soil grains glued pairwise into rigid dimers, 0–1 (default: the
    /// preset's, 0.8 for the clay twin as calibrated, else single spheres). The study's soil
    /// mixed 1-, 2- and 3-sphere particles.
    #[arg(long)]
    pub dimers: Option<f64>,
    /// Share of the dimers grown into rigid 3-sphere chains, 0–1 (default none; needs
    /// dimers, which the clay twin has): the study's 1-, 2- and 3-sphere mix. Not calibrated.
    #[arg(long)]
    pub trimers: Option<f64>,
    /// Length of the settled fresh-soil tile that is copied ahead of the tool, m (default
    /// 0.2); a longer tile repeats its packing less often along the travel.
    #[arg(long)]
    pub tile_length: Option<f64>,
    /// Plant the field's Jerusalem artichoke in the soil, at the field's 0.829 × 0.425 m
    /// grid (sandy loam, the soil with crop materials). Without `--strip-width` the strip
    /// widens to hold a plant (0.3 m for the fork), and the plants shorten the time step (the
    /// twin's coarse plant 3×, the reference preset's field plant more).
    #[arg(long)]
    pub crop: bool,
    /// TOML file with unmodelled effects to switch on (`[friction_reduction]`, ...).
    #[arg(long)]
    pub effects: Option<PathBuf>,
    /// Base grain radius, m (default: the preset's, 0.02 twin, 0.01 reference). The contact
    /// law coarse-grains to it from the 10 mm calibration radius; for grain-size studies.
    #[arg(long)]
    pub base_radius: Option<f64>,
    /// Grain radii as LOW:HIGH multiples of the base radius, drawn uniformly (default: the
    /// preset's, 0.8:1.2 twin, 0.5:1.5 reference).
    #[arg(long)]
    pub radius_spread: Option<String>,
}

/// Vibration amplitude at the cutting edge, m. The clay calibration fits it to the shape of the
/// field response, which hardly depends on it (`docs/calibration/warm-up.md`): the fixed-warm-up
/// fit gave 6 mm, the settled one on 4 seeds 7.35 mm and on 6 seeds 6 mm again.
pub const CALIBRATED_AMPLITUDE_M: f64 = 0.006;

impl PlantArgs {
    /// The shovel spec.
    pub fn shovel_spec(&self) -> Result<ShovelSpec> {
        let mut s = match self.shovel.as_str() {
            "fork" => ShovelSpec::fork(),
            "s-shaped" | "s" | "s_shaped" => ShovelSpec::s_shaped(),
            other => anyhow::bail!("unknown shovel '{other}': use 'fork' or 's-shaped'"),
        };
        if !(self.depth.is_finite() && self.depth > 0.02 && self.depth <= 0.35) {
            anyhow::bail!(
                "depth {} m is out of range: the harvester digs 0.02 to 0.35 m deep",
                self.depth
            );
        }
        s.depth = self.depth;
        Ok(s)
    }

    /// The plant configuration starting at these setpoints.
    pub fn config(&self, initial: Setpoints, plc: PlcConfig) -> Result<PlantConfig> {
        let preset = Preset::from_name(&self.preset)?;
        let mut digging = preset.digging_spec(&self.soil, self.shovel_spec()?);
        digging.seed = self.seed;
        if self.strip_width.is_some() {
            digging.strip_width = self.strip_width;
        }
        if let Some(c) = self.cohesion_scale {
            digging.cohesion_scale *= c;
        }
        if let Some(k) = self.stiffness_scale {
            if !(k.is_finite() && k > 0.0 && k <= 1.0) {
                anyhow::bail!(
                    "--stiffness-scale {k} is out of range: above 0 and at most 1 (the study's stiffness); 0.25 gives a step twice as long"
                );
            }
            digging.stiffness_scale = k;
        }
        if self.hysteretic_damping.is_some() {
            digging.hysteretic_damping = self.hysteretic_damping;
        }
        if let Some(e) = self.restitution_floor {
            if !(e.is_finite() && (0.0..1.0).contains(&e)) {
                anyhow::bail!("restitution floor {e} is out of range: 0 (none) to below 1");
            }
            digging.min_restitution = (e > 0.0).then_some(e);
        }
        if let Some(f) = self.dimers {
            if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
                anyhow::bail!("--dimers {f} is out of range: a fraction of the grains, 0 to 1");
            }
            digging.dimer_fraction = (f > 0.0).then_some(f);
        }
        if let Some(t) = self.trimers {
            if !(t.is_finite() && (0.0..=1.0).contains(&t)) {
                anyhow::bail!(
                    "--trimers {t} is out of range: the share of the dimers grown to trimers, 0 to 1"
                );
            }
            if t > 0.0 && !digging.dimer_fraction.is_some_and(|f| f > 0.0) {
                anyhow::bail!(
                    "--trimers {t} grows dimers into trimers, but this soil has none: add --dimers (e.g. --dimers 0.8)"
                );
            }
            digging.trimer_share = (t > 0.0).then_some(t);
        }
        if self.crop {
            digging.crop = Some(preset.crop());
        }
        if let Some(l) = self.tile_length {
            digging.tile_length = l;
        }
        if let Some(r) = self.base_radius {
            if !(r.is_finite() && (0.002..=0.05).contains(&r)) {
                anyhow::bail!(
                    "--base-radius {r} m is out of range: 0.002 to 0.05 m (the twin's is 0.02)"
                );
            }
            digging.base_radius = r;
        }
        if let Some(text) = &self.radius_spread {
            digging.radius_scale = parse_spread(text)?;
        }
        let a = self.amplitude.unwrap_or(CALIBRATED_AMPLITUDE_M);
        if !(a.is_finite() && (0.0..=0.03).contains(&a)) {
            anyhow::bail!("amplitude {a} m is out of range: 0 to 0.03 m");
        }
        digging.set_edge_amplitude(a)?;
        let effects = match &self.effects {
            None => Effects::default(),
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading effects file {}", p.display()))?;
                toml::from_str(&text)
                    .with_context(|| format!("parsing effects file {}", p.display()))?
            }
        };
        let cfg = PlantConfig {
            digging,
            plc,
            effects,
            initial,
        };
        cfg.validate()?;
        Ok(cfg)
    }

    /// Builds the plant (generating its soil tile).
    pub fn build(&self, initial: Setpoints, plc: PlcConfig) -> Result<Plant> {
        let cfg = self.config(initial, plc)?;
        build_plant(cfg)
    }
}

/// Parses a `LOW:HIGH` argument: two finite numbers, LOW ≤ HIGH; errors name `what`.
pub fn low_high(text: &str, what: &str) -> Result<(f64, f64)> {
    let bad = || anyhow::anyhow!("{what} '{text}': give LOW:HIGH, two numbers with LOW <= HIGH");
    let (lo, hi) = text.split_once(':').ok_or_else(bad)?;
    let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
    let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(bad());
    }
    Ok((lo, hi))
}

/// Parses `--radius-spread LOW:HIGH`: multiples of the base radius, 0 < LOW ≤ HIGH ≤ 3.
fn parse_spread(text: &str) -> Result<[f64; 2]> {
    let (lo, hi) = low_high(text, "--radius-spread")?;
    if !(lo > 0.0 && hi <= 3.0) {
        anyhow::bail!(
            "--radius-spread '{text}': multiples of the base radius must lie in (0, 3], e.g. 0.8:1.2"
        );
    }
    Ok([lo, hi])
}

/// Generates the fresh-soil tile of a configuration.
pub fn build_tile(cfg: &PlantConfig) -> Result<FreshSoil> {
    let t0 = std::time::Instant::now();
    let tile = FreshSoil::generate(&cfg.effective_digging()).context("generating the soil tile")?;
    let (singles, dimers, trimers) = tile.clumps();
    let shape = if dimers + trimers > 0 {
        format!(" ({singles} single grains, {dimers} dimers, {trimers} trimers)")
    } else {
        String::new()
    };
    tracing::info!(
        "soil tile: {} particles{shape}, {:.0} kg/m³, {:.1} s",
        tile.particles.len(),
        tile.bulk_density,
        t0.elapsed().as_secs_f64()
    );
    Ok(tile)
}

/// Builds a plant from a configuration, generating the fresh-soil tile.
pub fn build_plant(cfg: PlantConfig) -> Result<Plant> {
    let tile = build_tile(&cfg)?;
    Ok(Plant::new(cfg, tile)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use dem_core::contact::CohesionModel;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        plant: PlantArgs,
    }

    fn config(args: &[&str]) -> Result<PlantConfig> {
        let cli = Cli::try_parse_from(std::iter::once("twin").chain(args.iter().copied()))?;
        let sp = Setpoints {
            frequency_hz: 10.0,
            speed_kmh: 2.0,
        };
        cli.plant.config(sp, PlcConfig::default())
    }

    #[test]
    fn grain_size_flags_replace_the_presets_grains_and_coarse_grain_the_law_to_them() {
        let twin = config(&[]).unwrap().digging;
        assert_eq!((twin.base_radius, twin.radius_scale), (0.02, [0.8, 1.2]));
        let fine = config(&["--base-radius", "0.014", "--radius-spread", "0.5:1.5"])
            .unwrap()
            .digging;
        assert_eq!((fine.base_radius, fine.radius_scale), (0.014, [0.5, 1.5]));
        // The coarse-graining factor follows the grains: the sandy loam's JKR surface energy
        // scales with base / 10 mm (the clay's linear cohesion keeps its stress unscaled).
        let sandy = |r: &str| {
            let d = config(&["--soil", "sandy-loam", "--base-radius", r])
                .unwrap()
                .digging;
            let (set, law) = d.materials().unwrap();
            match (law.cohesion, set.contact.cohesion) {
                (CohesionModel::Jkr(scaled), CohesionModel::Jkr(study)) => {
                    scaled.surface_energy / study.surface_energy
                }
                other => panic!("sandy loam without JKR: {other:?}"),
            }
        };
        assert_eq!(
            sandy("0.01"),
            1.0,
            "at the 10 mm calibration radius nothing is scaled"
        );
        assert!((sandy("0.014") - 1.4).abs() < 1e-12);
        assert!((sandy("0.025") - 2.5).abs() < 1e-12);
    }

    #[test]
    fn trimers_flag_needs_dimers_and_a_share() {
        let clay = config(&["--trimers", "0.5"]).unwrap().digging;
        assert_eq!(
            (clay.dimer_fraction, clay.trimer_share),
            (Some(0.8), Some(0.5))
        );
        assert_eq!(
            config(&["--trimers", "0"]).unwrap().digging.trimer_share,
            None
        );
        for args in [
            &["--trimers", "1.5"][..],
            &["--trimers", "NaN"][..],
            &["--soil", "sandy-loam", "--trimers", "0.5"][..],
            &["--dimers", "0", "--trimers", "0.5"][..],
        ] {
            let e = config(args).unwrap_err().to_string();
            assert!(e.contains("--trimers"), "{args:?}: {e}");
        }
    }

    #[test]
    fn bad_grain_sizes_are_refused_naming_the_flag() {
        for (args, flag) in [
            (&["--base-radius", "0.2"][..], "--base-radius"),
            (&["--base-radius", "NaN"][..], "--base-radius"),
            (&["--radius-spread", "1.2:0.8"][..], "--radius-spread"),
            (&["--radius-spread", "0:1"][..], "--radius-spread"),
            (&["--radius-spread", "0.8"][..], "--radius-spread"),
            (&["--radius-spread", "a:b"][..], "--radius-spread"),
        ] {
            let e = config(args).unwrap_err().to_string();
            assert!(e.contains(flag), "{args:?}: {e}");
        }
    }
}

//! The vibrating shovel digging through a soil that never ends: a periodic strip of the
//! full-width tool in a window of soil that travels with the harvester.
//!
//! # How the soil never ends
//! Fresh soil is a settled **tile** ([`FreshSoil`]): a bin of the strip's width, periodic in x
//! and y, generated once (layered, compacted, settled; [`crate::soil_bin`]). The simulation is
//! in the ground frame: the soil lies still and the tool moves forward. Whenever the cutting
//! edge comes within `ahead` of the front of the soil, another copy of the tile is laid at the
//! front; because the tile is periodic in x, each copy continues the previous one grain for
//! grain. In the same exchange the soil more than `behind` behind the rear lip (dug, lifted,
//! dropped) is taken out. The soil face at the front is held by an end wall (as a soil bin's
//! end wall) that moves to the new front with each tile, so the face cannot slump into the
//! space of the next copy. The window therefore holds between `ahead + tool + behind` and one
//! tile more, at any speed and for any duration, and the forces are statistically steady.
//!
//! # Strip and scaling
//! The strip is periodic across y with a width that is a whole number of the tool's periods
//! (two tine pitches for the fork); forces and torques are scaled to the working width by
//! `working_width / strip_width`. The error of that scaling against a wider strip is measured
//! by `twin predict --strip-width`.
//!
//! # Frame
//! As [`crate::shovel`]: x travel, y across, z up, undisturbed surface at z = 0. At t = 0 the
//! cutting edge is at x = 0; soil overlapping the tool there is removed (the tool starts
//! embedded, and the first `warmup` seconds of a run are a transient).

use crate::bond::ParallelBond;
use crate::contact::{CohesionModel, ContactLaw};
use crate::crop::{CropMaterials, Plant, PlantSpec};
use crate::domain::Domain;
use crate::material::MaterialTable;
use crate::particles::{ParticleInit, Particles};
use crate::shovel::{ShovelError, ShovelMesh, ShovelSpec};
use crate::simulation::{SimError, Simulation, SimulationBuilder, TimeStep};
use crate::soil_bin::{BinError, Layer, SoilBin, SoilBinSpec};
use crate::soils::{MaterialSet, MaterialSetError};
use crate::vibration::{ShovelMotion, VibrationMechanism};
use crate::wall::Wall;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// Radius at which the shipped material sets are calibrated, m; larger base radii use the
/// coarse-graining rule of [`ContactLaw::coarse_grained`] with k = base / this.
pub const CALIBRATION_RADIUS: f64 = 0.01;

/// Errors setting up or running a digging strip.
#[derive(Debug, thiserror::Error)]
pub enum DiggingError {
    /// Bad parameter.
    #[error("digging strip: {0}")]
    Invalid(String),
    /// Unknown soil or bad material set.
    #[error(transparent)]
    Soil(#[from] MaterialSetError),
    /// Bad material table.
    #[error(transparent)]
    Material(#[from] crate::material::MaterialError),
    /// Bad shovel.
    #[error(transparent)]
    Shovel(#[from] ShovelError),
    /// Soil tile generation failed.
    #[error(transparent)]
    Bin(#[from] BinError),
    /// The engine failed.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// Everything that defines a digging strip.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DiggingSpec {
    /// Shipped soil: `clay` or `sandy-loam`.
    pub soil: String,
    /// The shovel (full-width spec; the strip is cut from it).
    pub shovel: ShovelSpec,
    /// Strip width, m (`None`: two periods of the tool, or 0.2 m for a tool uniform in y).
    pub strip_width: Option<f64>,
    /// Base particle radius, m; radii are base × U(radius_scale).
    pub base_radius: f64,
    /// Radius scale range.
    pub radius_scale: [f64; 2],
    /// Soil thickness above the floor, m (must exceed the digging depth).
    pub bed_depth: f64,
    /// Length of the fresh-soil tile, m.
    pub tile_length: f64,
    /// Soil kept ahead of the cutting edge, m.
    pub ahead: f64,
    /// Soil kept behind the rear lip, m (at least the 0.1 m over which the bulk density
    /// behind the tool is measured, plus a margin).
    pub behind: f64,
    /// Target bulk density of the fresh soil, kg/m³ (`None`: as settled).
    pub bulk_density: Option<f64>,
    /// Time step as a fraction of the Rayleigh time.
    pub rayleigh_fraction: f64,
    /// Longest settling phase of the tile generation, s.
    pub max_settle_s: f64,
    /// Seed of the tile's packing.
    pub seed: u64,
    /// Lowest restitution of any pair (`None`: as the material set). With the hysteretic
    /// law the unloading stiffness is K1/e², so the soil–steel e = 0.05 makes it 400 K1 and
    /// the time step 20 × smaller than the loading branch needs; a floor of 0.3 (K2 ≤ 11 K1)
    /// keeps the contact mostly plastic (91 % instead of 99.75 % of the impact energy lost)
    /// at a 6 × larger step. The twin preset uses it; the reference preset does not.
    pub min_restitution: Option<f64>,
    /// Damping factor of the hysteretic normal part (`None`: as the material set). The
    /// study's EDEM setting is 0.5; its dashpot is what makes the draught rate-dependent.
    pub hysteretic_damping: Option<f64>,
    /// Multiplier on the soil's cohesion (linear energy density or JKR surface energy) on
    /// top of the coarse-graining rule: the calibrated bulk-strength correction of a preset.
    pub cohesion_scale: f64,
    /// Multiplier on every material's Young's modulus and yield strength, and on the dimers'
    /// glue: softer contacts for a longer time step (it grows as 1/√scale, Rayleigh and
    /// hysteretic bounds alike). 1 is the study's stiffness. With the clay's linear cohesion
    /// on hysteretic contacts the cohesive force per unit of contact load goes as
    /// `cohesion_scale / stiffness_scale` (overlap ∝ load / K1, area ∝ overlap), so scale both
    /// to keep it. The crop's parallel bonds are not softened, so with crop they may keep the
    /// step short. Not calibrated: `docs/calibration/real-time.md`.
    #[serde(default = "unit", skip_serializing_if = "is_unit")]
    pub stiffness_scale: f64,
    /// Vibration mechanism (its pivot is set from the shovel's pin).
    pub mechanism: VibrationMechanism,
    /// Fraction of the soil grains glued pairwise into rigid dimers, 0–1 (`None`: single
    /// spheres). The study's soil was a mix of 1-, 2- and 3-sphere particles; a dimer
    /// resists rolling as a sphere cannot. See [`DIMER_BOND_STIFFNESS`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dimer_fraction: Option<f64>,
    /// Share of the dimers grown into rigid 3-sphere chains, 0–1 (`None`: none), each by
    /// gluing the closest free touching grain to one of its ends, as far as free grains are
    /// left. Needs `dimer_fraction`; with it the soil holds the study's 1-, 2- and 3-sphere
    /// mix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trimer_share: Option<f64>,
    /// Plants in the soil (`None`: no crop). Needs a soil whose material set has tuber,
    /// root and stem materials and bond parameters (the sandy loam).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crop: Option<StripCrop>,
}

/// The crop of a strip: the field's Jerusalem-artichoke plants ([`crate::crop`]) at the
/// field's plants per area. The strip holds one plant per `spacing[0] · spacing[1]` m² of
/// ground: plant k sits at x = (k + ½) · `spacing[0] · spacing[1]` / strip width (ground
/// frame), at a pseudo-random y and yaw from the spec's seed, with its tuber centre
/// `tuber_depth` below the surface. A plant goes in once the soil front has passed its
/// farthest member; the soil grains in its way shrink to clear it, or are removed when they
/// would get too small for the time step (the plants placed with the strip are only removed).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct StripCrop {
    /// Plant geometry (field: 5.5 mm roots, 100 mm long; a 70 mm tuber).
    pub plant: PlantSpec,
    /// Field grid along and across the travel, m (0.829 × 0.425).
    pub spacing: [f64; 2],
    /// Tuber depth below the surface, m (0.15).
    pub tuber_depth: f64,
    /// Cap on the plant materials' shear modulus, Pa (`None`: the study's). The stem's
    /// 2.72e8 Pa on a light 250 kg/m³ stem gives the shortest Rayleigh time of the model,
    /// 23× shorter than the twin's sandy-loam grains'; the twin caps it at the plant
    /// tissue's measured stiffness (tuber 4.23e6, root 4.78e6 Pa).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_shear_modulus: Option<f64>,
    /// Factor k of the bonds' coarse-graining rule ([`ParallelBond::coarse_grained`]: the
    /// stiffness per area ÷ k) for a plant built k× coarser than the field's (1: the study's
    /// bonds).
    pub bond_coarse_graining: f64,
}

impl Default for StripCrop {
    fn default() -> Self {
        Self {
            plant: PlantSpec::default(),
            spacing: [0.829, 0.425],
            tuber_depth: 0.15,
            max_shear_modulus: None,
            bond_coarse_graining: 1.0,
        }
    }
}

/// Names of the plant materials in a material set.
const CROP_MATERIALS: [&str; 3] = ["tuber", "root", "stem"];

impl StripCrop {
    /// Distance between plants along the strip, m, for a strip `width` m wide.
    pub fn row_spacing(&self, width: f64) -> f64 {
        self.spacing[0] * self.spacing[1] / width
    }

    /// Plant `k` (ids from `first_id`), y wrapped into the strip `[−width/2, width/2)`.
    fn plant(&self, k: i64, width: f64, seed: u64, mats: CropMaterials, first_id: u64) -> Plant {
        let h = |salt: u64| {
            let z = (seed ^ salt ^ (k as u64).wrapping_mul(0xD1B5_4A32_D192_ED03))
                .wrapping_mul(0x9E37_79B9_7F4A_7C15);
            ((z ^ (z >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9) >> 11) as f64 / (1u64 << 53) as f64
        };
        let centre = Vec3::new(
            (k as f64 + 0.5) * self.row_spacing(width),
            (h(0x5EED_0001) - 0.5) * width,
            -self.tuber_depth,
        );
        let mut p = self.plant.build(
            centre,
            2.0 * std::f64::consts::PI * h(0x5EED_0002),
            mats,
            first_id,
        );
        for m in &mut p.particles {
            m.pos.y = wrap(m.pos.y, width);
        }
        p
    }

    /// Largest horizontal distance of a member's surface from the tuber centre, m.
    pub fn reach(&self) -> f64 {
        let mats = CropMaterials {
            tuber: 0,
            root: 0,
            stem: 0,
        };
        let p = self.plant.build(Vec3::zeros(), 0.0, mats, 0);
        p.particles
            .iter()
            .map(|m| (m.pos.x * m.pos.x + m.pos.y * m.pos.y).sqrt() + m.radius)
            .fold(0.0, f64::max)
    }

    fn validate(&self, width: f64) -> Result<(), DiggingError> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if let Some(g) = self.max_shear_modulus.filter(|g| !ok(*g)) {
            return Err(DiggingError::Invalid(format!(
                "crop: max_shear_modulus {g} must be a positive modulus in Pa (e.g. 5e6)"
            )));
        }
        if !(self.bond_coarse_graining.is_finite() && self.bond_coarse_graining >= 1.0) {
            return Err(DiggingError::Invalid(format!(
                "crop: bond_coarse_graining {} must be a factor ≥ 1 (1: the study's bonds)",
                self.bond_coarse_graining
            )));
        }
        if !(ok(self.spacing[0]) && ok(self.spacing[1]) && ok(self.tuber_depth)) {
            return Err(DiggingError::Invalid(format!(
                "crop: spacing {:?} and tuber_depth {} must be positive lengths (field: [0.829, 0.425] and 0.15)",
                self.spacing, self.tuber_depth
            )));
        }
        let across = 2.0 * self.reach();
        if width < across + 0.02 {
            return Err(DiggingError::Invalid(format!(
                "crop: a plant is {across:.3} m across, so the {width} m strip would hold it \
                 next to its own periodic image: use a strip at least {:.2} m wide \
                 (--strip-width, a whole number of the tool's periods)",
                across + 0.02
            )));
        }
        Ok(())
    }
}

/// y wrapped into `[−width/2, width/2)`.
fn wrap(y: f64, width: f64) -> f64 {
    y - width * ((y + 0.5 * width) / width).floor()
}

/// Normal stiffness per bond area of the glue of a dimer at 20 mm grains, N/m³ (shear: half).
/// It gives an axial stiffness of about 1.3e5 N/m at a 20 mm bond radius, near the clay's
/// loading stiffness K1: stiff enough that the largest contact forces (~10 N) stretch the pair
/// by under 0.1 mm, soft enough not to shorten the time step. It scales as 1/radius so the
/// ratio to the contact stiffness holds at other grain sizes; the glue never breaks.
pub const DIMER_BOND_STIFFNESS: f64 = 1e8;

impl Default for DiggingSpec {
    fn default() -> Self {
        Self {
            soil: "clay".into(),
            shovel: ShovelSpec::fork(),
            strip_width: None,
            base_radius: 0.02,
            radius_scale: [0.8, 1.2],
            bed_depth: 0.3,
            tile_length: 0.2,
            ahead: 0.15,
            behind: 0.1,
            bulk_density: Some(1500.0),
            rayleigh_fraction: 0.25,
            max_settle_s: 1.0,
            seed: 1,
            min_restitution: None,
            hysteretic_damping: None,
            cohesion_scale: 1.0,
            stiffness_scale: 1.0,
            mechanism: VibrationMechanism::default(),
            dimer_fraction: None,
            trimer_share: None,
            crop: None,
        }
    }
}

impl DiggingSpec {
    /// Scales strike and swing together (keeping their split) so that the cutting edge
    /// vibrates with `amplitude` (m), and places the mechanism's pin at the shovel's.
    pub fn set_edge_amplitude(&mut self, amplitude: f64) -> Result<(), DiggingError> {
        let sh = &self.shovel;
        let pivot = [sh.edge_x - sh.pivot_behind_edge, 0.0, sh.pivot_height];
        let edge = nalgebra::Vector3::new(sh.edge_x, 0.0, -sh.depth);
        let m = VibrationMechanism {
            pivot,
            ..self.mechanism
        };
        self.mechanism = m.scaled_to(&edge, amplitude).ok_or_else(|| {
            DiggingError::Invalid(format!(
                "vibration amplitude {amplitude} m: use a finite value ≥ 0 and a mechanism \
                 that moves the cutting edge"
            ))
        })?;
        Ok(())
    }

    /// Strip width actually used, m: as given, else two periods of the tool (0.2 m for a tool
    /// uniform in y), widened with a crop to the fewest whole periods (5 cm steps) that hold
    /// a plant clear of its periodic image.
    pub fn strip_width(&self) -> f64 {
        if let Some(w) = self.strip_width {
            return w;
        }
        let period = self.shovel.y_period();
        let base = period.map_or(0.2, |p| 2.0 * p);
        match &self.crop {
            None => base,
            Some(c) => {
                let need = 2.0 * c.reach() + 0.02;
                let step = period.unwrap_or(0.05);
                if base >= need {
                    base
                } else {
                    (need / step).ceil() * step
                }
            }
        }
    }

    /// Soil kept ahead of the cutting edge, m: `ahead`, and with a crop at least two plant
    /// reaches and 5 cm more, so that a plant (placed once the soil front has passed its
    /// farthest member) goes in wholly ahead of the edge.
    pub fn soil_ahead(&self) -> f64 {
        match &self.crop {
            None => self.ahead,
            Some(c) => self.ahead.max(2.0 * c.reach() + 0.05),
        }
    }

    /// Checks the parameters, naming the first bad one.
    pub fn validate(&self) -> Result<(), DiggingError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(DiggingError::Invalid(format!(
                    "{name} = {v} must be a positive number"
                )))
            }
        };
        pos("base_radius", self.base_radius)?;
        let [lo, hi] = self.radius_scale;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Err(DiggingError::Invalid(format!(
                "radius_scale = [{lo}, {hi}] must be two multiples of the base radius with 0 < low <= high, e.g. [0.8, 1.2]"
            )));
        }
        pos("bed_depth", self.bed_depth)?;
        pos("tile_length", self.tile_length)?;
        pos("ahead", self.ahead)?;
        pos("behind", self.behind)?;
        pos("rayleigh_fraction", self.rayleigh_fraction)?;
        pos("cohesion_scale", self.cohesion_scale)?;
        if !(self.stiffness_scale.is_finite()
            && self.stiffness_scale > 0.0
            && self.stiffness_scale <= 1.0)
        {
            return Err(DiggingError::Invalid(format!(
                "stiffness_scale = {} must be in (0, 1]: it softens the study's contacts (1 = as published, 0.25 = a quarter, for a step twice as long)",
                self.stiffness_scale
            )));
        }
        pos("strip_width", self.strip_width())?;
        if let Some(f) = self.dimer_fraction {
            if !(0.0..=1.0).contains(&f) {
                return Err(DiggingError::Invalid(format!(
                    "dimer_fraction = {f} must be between 0 (single spheres) and 1 (all grains in dimers)"
                )));
            }
        }
        if let Some(t) = self.trimer_share {
            if !(0.0..=1.0).contains(&t) {
                return Err(DiggingError::Invalid(format!(
                    "trimer_share = {t} must be between 0 (no trimers) and 1 (every dimer grown to a trimer)"
                )));
            }
            if t > 0.0 && !self.dimer_fraction.is_some_and(|f| f > 0.0) {
                return Err(DiggingError::Invalid(format!(
                    "trimer_share = {t} grows dimers into trimers, but the soil has no dimers: set dimer_fraction too"
                )));
            }
        }
        let r_max = self.base_radius * self.radius_scale[1];
        if self.bed_depth < self.shovel.depth + 2.0 * r_max {
            return Err(DiggingError::Invalid(format!(
                "bed_depth {} m must exceed the digging depth {} m by two particle radii ({:.3} m)",
                self.bed_depth,
                self.shovel.depth,
                2.0 * r_max
            )));
        }
        if self.strip_width() < 4.0 * r_max {
            return Err(DiggingError::Invalid(format!(
                "strip width {} m is under four particle radii ({:.3} m): widen the strip or use smaller particles",
                self.strip_width(),
                4.0 * r_max
            )));
        }
        if self.tile_length < 4.0 * r_max {
            return Err(DiggingError::Invalid(format!(
                "tile_length {} m is under four particle radii",
                self.tile_length
            )));
        }
        if let Some(c) = &self.crop {
            let set = MaterialSet::builtin(&self.soil)?;
            for n in CROP_MATERIALS {
                if !set.materials.iter().any(|m| m.name == n) {
                    return Err(DiggingError::Invalid(format!(
                        "soil '{}' has no '{n}' material for the crop: plants grow in the sandy loam (--soil sandy-loam)",
                        self.soil
                    )));
                }
            }
            if set.bonds.is_none() {
                return Err(DiggingError::Invalid(format!(
                    "soil '{}' has no bond parameters for the crop",
                    self.soil
                )));
            }
            c.validate(self.strip_width())?;
            if c.tuber_depth + 0.05 >= self.bed_depth {
                return Err(DiggingError::Invalid(format!(
                    "crop: tubers at {} m need a bed deeper than {} m (bed_depth {})",
                    c.tuber_depth,
                    c.tuber_depth + 0.05,
                    self.bed_depth
                )));
            }
        }
        self.shovel.validate()?;
        Ok(())
    }

    /// The material set, with the contact law coarse-grained to this base radius.
    pub fn materials(&self) -> Result<(MaterialSet, ContactLaw), DiggingError> {
        let mut set = MaterialSet::builtin(&self.soil)?;
        if let Some(e) = self.min_restitution {
            for m in &mut set.materials {
                m.defaults.restitution = m.defaults.restitution.max(e);
            }
            for p in &mut set.pairs {
                p.coefficients.restitution = p.coefficients.restitution.max(e);
            }
        }
        if let (Some(z), crate::contact::NormalModel::Hysteretic(h)) =
            (self.hysteretic_damping, &mut set.contact.normal)
        {
            h.damping_factor = z;
        }
        if let Some(cap) = self.crop.as_ref().and_then(|c| c.max_shear_modulus) {
            for m in &mut set.materials {
                if CROP_MATERIALS.contains(&m.name.as_str()) {
                    m.youngs_modulus = m.youngs_modulus.min(2.0 * (1.0 + m.poisson_ratio) * cap);
                }
            }
        }
        for m in &mut set.materials {
            m.youngs_modulus *= self.stiffness_scale;
            m.yield_strength *= self.stiffness_scale;
        }
        match &mut set.contact.cohesion {
            CohesionModel::None => {}
            CohesionModel::Linear(c) => c.energy_density *= self.cohesion_scale,
            CohesionModel::Jkr(j) => j.surface_energy *= self.cohesion_scale,
        }
        let k = (self.base_radius / CALIBRATION_RADIUS).max(1.0);
        let law = set.contact.coarse_grained(k);
        Ok((set, law))
    }
}

fn unit() -> f64 {
    1.0
}

fn is_unit(x: &f64) -> bool {
    *x == 1.0
}

/// A settled soil tile, periodic in x and y, surface at z = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct FreshSoil {
    /// Length along x, m (the tile repeats with this period).
    pub length: f64,
    /// Width along y, m.
    pub width: f64,
    /// z of the floor, m (negative).
    pub floor_z: f64,
    /// Particles at rest, x in [0, length), y in [−width/2, width/2).
    pub particles: Vec<ParticleInit>,
    /// Bonded pairs (plants), by id.
    pub bonds: Vec<(u64, u64)>,
    /// Bulk density of the settled tile, kg/m³.
    pub bulk_density: f64,
}

/// Largest surface gap, as a fraction of the smaller radius, of two grains glued into a
/// clump (dimer or trimer): they must touch in the settled tile.
const GLUE_GAP: f64 = 0.05;

impl FreshSoil {
    /// Generates the tile of a spec (layered rain, compaction, settling).
    pub fn generate(spec: &DiggingSpec) -> Result<Self, DiggingError> {
        let (bin, law, table) = Self::bin_spec(spec)?;
        let bin = crate::simulation::on_pool(|| bin.generate(law, &table))?;
        let mut tile = Self::from_bin(&bin);
        if let Some(f) = spec.dimer_fraction.filter(|f| *f > 0.0) {
            tile.glue_dimers(f, spec.seed);
            if let Some(t) = spec.trimer_share.filter(|t| *t > 0.0) {
                tile.grow_trimers(t, spec.seed);
            }
        }
        Ok(tile)
    }

    /// The soil bin that [`FreshSoil::generate`] settles for a spec (before any dimers are
    /// glued), with its contact law and materials.
    pub fn bin_spec(
        spec: &DiggingSpec,
    ) -> Result<(SoilBinSpec, ContactLaw, MaterialTable), DiggingError> {
        spec.validate()?;
        let (set, law) = spec.materials()?;
        let table = set.table()?;
        let soil = table.id("soil").ok_or_else(|| {
            DiggingError::Invalid(format!("soil '{}' has no 'soil' material", spec.soil))
        })?;
        let bin = SoilBinSpec {
            length: spec.tile_length,
            width: spec.strip_width(),
            layers: vec![Layer {
                material: soil,
                thickness: spec.bed_depth,
            }],
            base_radius: spec.base_radius,
            scale: spec.radius_scale,
            target_bulk_density: spec.bulk_density,
            periodic: [true, true],
            seed: spec.seed,
            rest_tolerance: 1e-3,
            max_settle_s: spec.max_settle_s,
            crop: None,
            // The clay twin is calibrated on tiles packed by the full-friction loop.
            compaction: crate::soil_bin::Compaction::FullFriction,
        };
        Ok((bin, law, table))
    }

    /// Glues touching grains pairwise (in a seeded random order, each to its closest free
    /// neighbour) until `fraction` of the grains are in dimers or no touching pair is left.
    /// Pairs across the tile's periodic edges are skipped, so every copy of the tile holds
    /// whole dimers.
    pub fn glue_dimers(&mut self, fraction: f64, seed: u64) {
        use rand::seq::SliceRandom;
        use rand::SeedableRng;
        let n = self.particles.len();
        let pairs_wanted = (fraction * n as f64 / 2.0).round() as usize;
        let mut taken = vec![false; n];
        let index = self.index_by_id();
        for (a, b) in &self.bonds {
            for id in [a, b] {
                if let Some(&k) = index.get(id) {
                    taken[k] = true;
                }
            }
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(
            seed ^ 0xd1_3e55,
        ));
        let mut made = 0;
        for &i in &order {
            if made == pairs_wanted {
                break;
            }
            if taken[i] {
                continue;
            }
            let pi = &self.particles[i];
            let best = (0..n)
                .filter(|&j| j != i && !taken[j])
                .map(|j| {
                    let pj = &self.particles[j];
                    (j, (pi.pos - pj.pos).norm() - pi.radius - pj.radius)
                })
                .filter(|&(j, gap)| gap < GLUE_GAP * pi.radius.min(self.particles[j].radius))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((j, _)) = best {
                taken[i] = true;
                taken[j] = true;
                self.bonds.push((pi.id, self.particles[j].id));
                made += 1;
            }
        }
    }

    /// Grows `share` of the tile's dimers (its bonds, each gluing two grains) into 3-sphere
    /// chains, in a seeded random order: each takes the closest free grain touching either
    /// end (gap under 5 % of the smaller radius, as for dimers), until the share is reached
    /// or no free grain touches a dimer still to grow. Returns the trimers made.
    pub fn grow_trimers(&mut self, share: f64, seed: u64) -> usize {
        use rand::seq::SliceRandom;
        use rand::SeedableRng;
        let n = self.particles.len();
        let index = self.index_by_id();
        let mut taken = vec![false; n];
        let mut dimers = Vec::new();
        for (a, b) in &self.bonds {
            if let (Some(&i), Some(&j)) = (index.get(a), index.get(b)) {
                taken[i] = true;
                taken[j] = true;
                dimers.push((i, j));
            }
        }
        dimers.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(
            seed ^ 0x7e1_3e55,
        ));
        let wanted = (share * dimers.len() as f64).round() as usize;
        let mut made = 0;
        for &(i, j) in &dimers {
            if made == wanted {
                break;
            }
            let ps = &self.particles;
            let best = [i, j]
                .into_iter()
                .flat_map(|end| (0..n).filter(|&k| !taken[k]).map(move |k| (end, k)))
                .map(|(end, k)| {
                    let gap = (ps[end].pos - ps[k].pos).norm() - ps[end].radius - ps[k].radius;
                    (end, k, gap)
                })
                .filter(|&(end, k, gap)| gap < GLUE_GAP * ps[end].radius.min(ps[k].radius))
                .min_by(|a, b| a.2.total_cmp(&b.2));
            if let Some((end, k, _)) = best {
                taken[k] = true;
                self.bonds.push((ps[end].id, ps[k].id));
                made += 1;
            }
        }
        made
    }

    /// Particle index by id.
    fn index_by_id(&self) -> std::collections::HashMap<u64, usize> {
        self.particles
            .iter()
            .enumerate()
            .map(|(k, p)| (p.id, k))
            .collect()
    }

    /// Grains on their own, in dimers and in trimers (clumps of the tile's bonds; a clump of
    /// more than three grains counts as a trimer).
    pub fn clumps(&self) -> (usize, usize, usize) {
        let index = self.index_by_id();
        let mut root: Vec<usize> = (0..self.particles.len()).collect();
        fn find(root: &mut [usize], mut i: usize) -> usize {
            while root[i] != i {
                root[i] = root[root[i]];
                i = root[i];
            }
            i
        }
        for (a, b) in &self.bonds {
            if let (Some(&i), Some(&j)) = (index.get(a), index.get(b)) {
                let (ri, rj) = (find(&mut root, i), find(&mut root, j));
                root[ri] = rj;
            }
        }
        let mut size = std::collections::HashMap::new();
        for i in 0..self.particles.len() {
            *size.entry(find(&mut root, i)).or_insert(0usize) += 1;
        }
        size.values().fold((0, 0, 0), |(s, d, t), &k| match k {
            1 => (s + 1, d, t),
            2 => (s, d + 1, t),
            _ => (s, d, t + 1),
        })
    }

    /// A tile from a generated periodic bin: surface moved to z = 0, centred on y = 0.
    pub fn from_bin(bin: &SoilBin) -> Self {
        let shift = Vec3::new(0.0, -0.5 * bin.width, -bin.surface);
        let particles = bin
            .particles
            .iter()
            .map(|p| ParticleInit {
                pos: p.pos + shift,
                vel: Vec3::zeros(),
                omega: Vec3::zeros(),
                ..*p
            })
            .collect();
        Self {
            length: bin.length,
            width: bin.width,
            floor_z: -bin.surface,
            particles,
            bonds: bin.bonds.clone(),
            bulk_density: bin.bulk_density,
        }
    }

    /// Saves the tile (the soil-bin text format).
    pub fn to_text(&self) -> String {
        SoilBin {
            length: self.length,
            width: self.width,
            periodic: [true, true],
            surface: -self.floor_z,
            bulk_density: self.bulk_density,
            particles: self
                .particles
                .iter()
                .map(|p| ParticleInit {
                    pos: p.pos - Vec3::new(0.0, -0.5 * self.width, self.floor_z),
                    ..*p
                })
                .collect(),
            bonds: self.bonds.clone(),
            lid_load_at_release_n: 0.0,
        }
        .to_text()
    }

    /// Reads a saved tile.
    pub fn from_text(text: &str) -> Result<Self, DiggingError> {
        let bin = SoilBin::from_text(text)?;
        if bin.periodic != [true, true] {
            return Err(DiggingError::Invalid(
                "a fresh-soil tile must be periodic in x and y".into(),
            ));
        }
        Ok(Self::from_bin(&bin))
    }
}

/// Force and torque on the tool, scaled to the full working width.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ToolLoad {
    /// Draught: horizontal force resisting forward motion, N (= −F_x).
    pub draught_n: f64,
    /// Vertical force on the tool, N (+ up).
    pub vertical_n: f64,
    /// Lateral force, N (+y).
    pub lateral_n: f64,
    /// Torque about the pin, y component, N m (+ lifts the tip... right-handed about +y).
    pub torque_nm: f64,
}

/// A grid over the x–z section behind (or around) the tool, full strip width.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SectionGrid {
    /// x of the first cell's lower edge, tool frame (cutting edge at 0), m.
    pub x0: f64,
    /// z of the first cell's lower edge, m.
    pub z0: f64,
    /// Cell size, m.
    pub cell: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along z.
    pub nz: usize,
    /// Values, x fastest.
    pub values: Vec<f64>,
    /// Second component (velocity fields: v_z), empty otherwise.
    pub values_z: Vec<f64>,
}

/// The digging strip: engine, tool and the travelling soil window.
#[derive(Debug)]
pub struct DiggingStrip {
    sim: Simulation,
    tool: usize,
    front: usize,
    motion: ShovelMotion,
    tile: FreshSoil,
    shovel: ShovelMesh,
    spec: DiggingSpec,
    law: ContactLaw,
    /// x where the next tile copy starts, m.
    front_x: f64,
    next_id: u64,
    scale: f64,
    soil: u16,
    steel: u16,
    soil_steel_friction: f64,
    exchanges: u64,
    removed: u64,
    crop: Option<CropState>,
    /// [`DiggingSpec::soil_ahead`], m.
    ahead: f64,
    /// How far the tile's grains reach past its end, m: the end wall's clearance.
    overhang: f64,
}

/// The crop of a running strip: what it is made of and the next plant to place.
#[derive(Clone, Debug)]
struct CropState {
    spec: StripCrop,
    mats: CropMaterials,
    /// Index of the plants' bond parameter set in the engine.
    bond_set: u16,
    /// Index k of the next plant (x = (k + ½) · row spacing).
    next: i64,
    reach: f64,
    width: f64,
    seed: u64,
    placed: u64,
    /// Solid mass of the soil grains taken out to make room for the plants placed, kg.
    soil_taken_kg: f64,
    /// Bulk soil mass the placed plants' own volume displaces, kg (members summed as
    /// spheres, so bonded overlaps count twice: an upper bound).
    soil_displaced_kg: f64,
    /// Smallest radius a grain in a plant's way may be shrunk to, m (see [`fitted_grain`]).
    shrink_floor: f64,
}

impl CropState {
    /// Books the soil taken out for `members` (kg) and the bulk soil their volume displaces.
    fn record_placement(&mut self, members: &[ParticleInit], taken_kg: f64, bulk_density: f64) {
        self.soil_taken_kg += taken_kg;
        self.soil_displaced_kg += members
            .iter()
            .map(|m| bulk_density * sphere_volume(m.radius))
            .sum::<f64>();
    }

    fn x_of(&self, k: i64) -> f64 {
        (k as f64 + 0.5) * self.spec.row_spacing(self.width)
    }

    /// The plants not placed yet whose members all lie before `front`, ids from `next_id`.
    fn due(&mut self, front: f64, next_id: &mut u64) -> Vec<Plant> {
        let mut out = Vec::new();
        while self.x_of(self.next) + self.reach <= front {
            let p = self
                .spec
                .plant(self.next, self.width, self.seed, self.mats, *next_id);
            *next_id += p.particles.len() as u64;
            self.next += 1;
            self.placed += 1;
            out.push(p);
        }
        out
    }
}

/// Ids of the grains of `add` that overlap a particle of `p` by more than 0.5 % of the two
/// radii (y periodic with `width`).
fn seam_clashes(p: &Particles, add: &[ParticleInit], width: f64) -> std::collections::HashSet<u64> {
    let Some(lo) = add.iter().map(|q| q.pos.x - q.radius).reduce(f64::min) else {
        return Default::default();
    };
    let r_max = add.iter().map(|q| q.radius).fold(0.0, f64::max);
    let old: Vec<usize> = (0..p.len())
        .filter(|&i| p.pos[i].x + p.radius[i] > lo)
        .collect();
    add.iter()
        .filter(|q| q.pos.x - q.radius < lo + 2.0 * r_max)
        .filter(|q| {
            old.iter().any(|&i| {
                let reach = 0.995 * (p.radius[i] + q.radius);
                dist2_periodic_y(p.pos[i] - q.pos, width) < reach * reach
            })
        })
        .map(|q| q.id)
        .collect()
}

fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
}

/// Solid mass of a grain to be inserted, kg.
fn solid_mass(table: &MaterialTable, q: &ParticleInit) -> f64 {
    table.materials()[q.material as usize].density * sphere_volume(q.radius)
}

/// Where and how large a grain (c, r) can stay beside plant `members`: shrunk towards its far
/// side from each member it overlaps (the new sphere touches the old one there, a hair clear
/// of the member), unchanged when it overlaps none, `None` when it would fall below `floor`.
/// The new sphere lies inside the old one, so it cannot press into another grain: no energy
/// goes in, where moving a whole grain would, and less soil goes than when shrinking in place.
fn fitted_grain(
    members: &[ParticleInit],
    c: Vec3,
    r: f64,
    width: f64,
    floor: f64,
) -> Option<(Vec3, f64)> {
    let (mut c, mut r) = (c, r);
    for _ in 0..4 {
        let mut clear = true;
        for m in members {
            let d = periodic_y(c - m.pos, width);
            let dist = d.norm();
            if dist >= m.radius + r {
                continue;
            }
            clear = false;
            if dist < 1e-9 {
                return None;
            }
            let shrunk = 0.999 * 0.5 * (dist + r - m.radius);
            if shrunk < floor {
                return None;
            }
            c += d * ((r - shrunk) / dist);
            r = shrunk;
        }
        if clear {
            return Some((c, r));
        }
    }
    None
}

/// Whether a sphere (c, r) overlaps a plant member, y periodic with `width`.
fn overlaps_members(members: &[ParticleInit], c: &Vec3, r: f64, width: f64) -> bool {
    members
        .iter()
        .any(|m| dist2_periodic_y(m.pos - c, width) < (m.radius + r) * (m.radius + r))
}

/// `d` with its y taken to the nearest periodic image (period `width`).
fn periodic_y(mut d: Vec3, width: f64) -> Vec3 {
    d.y -= width * (d.y / width).round();
    d
}

/// Squared length of `d` with its y taken to the nearest periodic image (period `width`).
fn dist2_periodic_y(d: Vec3, width: f64) -> f64 {
    periodic_y(d, width).norm_squared()
}

/// The members and bonds (ids, bond set `set`) of plants.
fn plant_parts(plants: &[Plant], set: u16) -> (Vec<ParticleInit>, Vec<(u64, u64, u16)>) {
    let mut members = Vec::new();
    let mut bonds = Vec::new();
    for p in plants {
        bonds.extend(
            p.bonds
                .iter()
                .map(|&(a, b)| (p.particles[a].id, p.particles[b].id, set)),
        );
        members.extend_from_slice(&p.particles);
    }
    (members, bonds)
}

impl DiggingStrip {
    /// Builds the strip on a tile, with the tool moving as `motion` (its mechanism's pivot is
    /// replaced by the shovel's pin).
    pub fn new(
        spec: &DiggingSpec,
        tile: FreshSoil,
        mut motion: ShovelMotion,
    ) -> Result<Self, DiggingError> {
        spec.validate()?;
        let width = spec.strip_width();
        if (tile.width - width).abs() > 1e-9 {
            return Err(DiggingError::Invalid(format!(
                "the soil tile is {} m wide but the strip is {width} m: generate a tile for this strip",
                tile.width
            )));
        }
        let (set, law) = spec.materials()?;
        let mut table: MaterialTable = set.table()?;
        if spec.crop.is_some() {
            // A plant holds together by its bonds; JKR adhesion between its own touching
            // members would add a stiff attraction in parallel with every bond. Soil still
            // sticks to the plant.
            let crop: Vec<u16> = CROP_MATERIALS.iter().filter_map(|n| table.id(n)).collect();
            for &a in &crop {
                for &b in &crop {
                    table.set_pair_cohesion_scale(a, b, 0.0);
                }
            }
        }
        let soil = table.id("soil").ok_or_else(|| {
            DiggingError::Invalid(format!("soil '{}' has no 'soil' material", spec.soil))
        })?;
        let steel = table.id("steel").ok_or_else(|| {
            DiggingError::Invalid(format!("soil '{}' has no 'steel' material", spec.soil))
        })?;
        let mut shovel_spec = spec.shovel.clone();
        shovel_spec.edge_x = 0.0;
        let shovel = shovel_spec.strip(width)?;
        motion.mechanism.pivot = [shovel.pivot.x, shovel.pivot.y, shovel.pivot.z];
        let soil_steel_friction = table.pair(soil, steel).friction;
        let x_back = shovel.rear_x - spec.behind;
        let ahead = spec.soil_ahead();
        let front_target = ahead;
        // Grains near the tile's end reach past it (the tile is periodic in x): the end wall
        // stands clear of them, or it would push each new copy's last grains out at metres
        // per second (it did: 6–8 m/s in the sandy loam, a rebuild every 3 steps).
        let overhang = tile
            .particles
            .iter()
            .map(|p| p.pos.x + p.radius - tile.length)
            .fold(0.0, f64::max);
        // Tile copies from behind the tool to `ahead` in front of the edge.
        let mut particles = Vec::new();
        let mut bonds = Vec::new();
        let mut next_id = 0u64;
        let mut x = (x_back / tile.length).floor() * tile.length;
        while x < front_target {
            let (p, b) = tile_copy(&tile, x, &mut next_id);
            particles.extend(p);
            bonds.extend(b);
            x += tile.length;
        }
        // Carve out the tool's starting position, with clearance.
        let tool_mesh = &shovel.mesh;
        particles.retain(|p: &ParticleInit| {
            p.pos.x >= x_back && !touches_mesh(tool_mesh, &p.pos, p.radius * 1.05)
        });
        let mut crop = match &spec.crop {
            None => None,
            Some(c) => {
                let id = |n: &str| {
                    table.id(n).ok_or_else(|| {
                        DiggingError::Invalid(format!(
                            "soil '{}' has no '{n}' material for the crop: plants grow in the sandy loam",
                            spec.soil
                        ))
                    })
                };
                let mats = CropMaterials {
                    tuber: id(CROP_MATERIALS[0])?,
                    root: id(CROP_MATERIALS[1])?,
                    stem: id(CROP_MATERIALS[2])?,
                };
                let mut st = CropState {
                    reach: c.reach(),
                    spec: c.clone(),
                    mats,
                    bond_set: 0,
                    next: 0,
                    width,
                    seed: spec.seed,
                    placed: 0,
                    soil_taken_kg: 0.0,
                    soil_displaced_kg: 0.0,
                    // Set once the strip's step is known; the first plants only remove.
                    shrink_floor: f64::INFINITY,
                };
                st.next = ((x_back + st.reach) / c.row_spacing(width) - 0.5).ceil() as i64;
                Some(st)
            }
        };
        let mut plant_bonds = Vec::new();
        if let Some(c) = crop.as_mut() {
            // A plant in the tool's starting position is left out (the carving's rule).
            let plants: Vec<Plant> = c
                .due(x, &mut next_id)
                .into_iter()
                .filter(|p| {
                    !p.particles
                        .iter()
                        .any(|m| touches_mesh(tool_mesh, &m.pos, m.radius * 1.05))
                })
                .collect();
            let (members, b) = plant_parts(&plants, 0);
            let mut taken_kg = 0.0;
            particles.retain(|q| {
                let clash = overlaps_members(&members, &q.pos, q.radius, width);
                if clash {
                    taken_kg += solid_mass(&table, q);
                }
                !clash
            });
            c.record_placement(&members, taken_kg, tile.bulk_density);
            particles.extend(members);
            plant_bonds = b.into_iter().map(|(a, b, _)| (a, b)).collect();
        }
        // Glue of the grains carved out (tool, plants) goes with them.
        let kept: std::collections::HashSet<u64> = particles.iter().map(|p| p.id).collect();
        bonds.retain(|(a, b)| kept.contains(a) && kept.contains(b));
        let domain = Domain {
            lo: [x_back - 0.5, -0.5 * width, tile.floor_z - 0.1],
            hi: [front_target + tile.length + 0.5, 0.5 * width, 1.0],
            periodic: [false, true, false],
        };
        let soil_bonds = if bonds.is_empty() {
            None
        } else {
            // A tile's bonds are its dimers' glue when the spec asks for dimers, else the
            // soil's own bonds.
            Some(if spec.dimer_fraction.is_some_and(|f| f > 0.0) {
                let s_n = DIMER_BOND_STIFFNESS * 0.02 / spec.base_radius * spec.stiffness_scale;
                ParallelBond {
                    normal_stiffness_per_area: s_n,
                    shear_stiffness_per_area: 0.5 * s_n,
                    normal_strength: f64::MAX,
                    shear_strength: f64::MAX,
                    disk_scale: 1.0,
                }
            } else {
                let bp: ParallelBond = set.bonds.ok_or_else(|| {
                    DiggingError::Invalid(
                        "tile has bonds but the soil has no bond parameters".into(),
                    )
                })?;
                bp.coarse_grained((spec.base_radius / CALIBRATION_RADIUS).max(1.0))
            })
        };
        let crop_bonds = match &crop {
            None => None,
            Some(c) => Some(
                set.bonds
                    .ok_or_else(|| {
                        DiggingError::Invalid(format!(
                            "soil '{}' has no bond parameters for the crop",
                            spec.soil
                        ))
                    })?
                    .coarse_grained(c.spec.bond_coarse_graining),
            ),
        };
        if let Some(c) = crop.as_mut() {
            c.bond_set = u16::from(soil_bonds.is_some());
        }
        let builder = |step: TimeStep| {
            let mut b = SimulationBuilder::new(table.clone(), law, domain)
                .particles(particles.clone())
                .time_step(step)
                // Fastest impacts: the tool's forward plus vibration speed (≤ 8 km/h + 2π·20 Hz·
                // 15 mm ≈ 4 m/s), not a free fall across the (tall, mostly empty) box.
                .impact_velocity(4.0)
                .wall(Wall::plane(
                    "floor",
                    Vec3::new(0.0, 0.0, tile.floor_z),
                    Vec3::z(),
                    steel,
                ))
                .wall(Wall::new(
                    "front",
                    crate::wall::WallShape::Plane {
                        point: Vec3::zeros(),
                        normal: -Vec3::x(),
                    },
                    steel,
                    Some(Box::new(front_at(x + overhang))),
                ))
                .wall(Wall::mesh(
                    "shovel",
                    shovel.mesh.clone(),
                    steel,
                    Some(Box::new(motion)),
                ));
            if let Some(bp) = soil_bonds {
                b = b.bonds(bp, bonds.iter().copied());
            }
            if let Some(bp) = crop_bonds {
                b = b.bonds(bp, plant_bonds.iter().copied());
            }
            b
        };
        let mut sim = builder(TimeStep::RayleighFraction(spec.rayleigh_fraction)).build()?;
        let soil_dt = sim.dt();
        if let (Some(c), Some(bp)) = (&crop, crop_bonds) {
            // Plants enter later: the step must resolve them from the start.
            let dt = crop_time_step(c, bp, &table, law, spec, steel, soil)?;
            if dt < sim.dt() {
                sim = builder(TimeStep::Fixed(dt)).build()?;
            }
        }
        if let Some(c) = crop.as_mut() {
            // A grain's critical step is proportional to its radius (Hertz and hysteretic
            // alike), so the plants' shorter step resolves grains down to r_min · dt/dt_soil;
            // 20 % margin, and never below half the smallest grain.
            let r_min = spec.base_radius * spec.radius_scale[0];
            c.shrink_floor = r_min * (1.2 * sim.dt() / soil_dt).clamp(0.5, 1.0);
        }
        let tool = sim.wall_index("shovel").expect("shovel wall");
        let front = sim.wall_index("front").expect("front wall");
        Ok(Self {
            sim,
            tool,
            front,
            motion,
            tile,
            scale: spec.shovel.working_width / width,
            shovel,
            spec: spec.clone(),
            law,
            front_x: x,
            next_id,
            soil,
            steel,
            soil_steel_friction,
            exchanges: 0,
            removed: 0,
            crop,
            ahead,
            overhang,
        })
    }

    /// The engine (read-only: particles, stats, energy).
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// The tool's built strip mesh and reference points (tool frame at t = 0).
    pub fn shovel(&self) -> &ShovelMesh {
        &self.shovel
    }

    /// The spec this strip was built from.
    pub fn spec(&self) -> &DiggingSpec {
        &self.spec
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.sim.time()
    }

    /// Time step, s.
    pub fn dt(&self) -> f64 {
        self.sim.dt()
    }

    /// The tool's current motion segment.
    pub fn motion(&self) -> &ShovelMotion {
        &self.motion
    }

    /// Force scale from strip to working width.
    pub fn width_scale(&self) -> f64 {
        self.scale
    }

    /// Soil-window exchanges so far and particles removed by them.
    pub fn exchanges(&self) -> (u64, u64) {
        (self.exchanges, self.removed)
    }

    /// New speed (m/s) and frequency (Hz) targets from now on; the motion stays continuous.
    pub fn retarget(&mut self, speed_ms: f64, frequency_hz: f64) {
        let t = self.sim.time();
        self.motion = self.motion.retarget(t, speed_ms, frequency_hz);
        self.sim
            .set_wall_kinematics(self.tool, Some(Box::new(self.motion)));
    }

    /// Scales the soil–steel friction of the material set by `factor` from the next step.
    pub fn set_soil_steel_friction_factor(&mut self, factor: f64) -> Result<(), DiggingError> {
        let mu = self.soil_steel_friction * factor;
        self.sim.set_pair_friction(self.soil, self.steel, mu)?;
        Ok(())
    }

    /// Scales the soil's cohesion (energy density or surface energy) by `scale`.
    pub fn set_cohesion_scale(&mut self, scale: f64) -> Result<(), DiggingError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(DiggingError::Invalid(format!(
                "cohesion scale {scale} must be positive"
            )));
        }
        let mut law = self.law;
        match &mut law.cohesion {
            CohesionModel::None => {}
            CohesionModel::Linear(c) => c.energy_density *= scale,
            CohesionModel::Jkr(j) => j.surface_energy *= scale,
        }
        self.sim.set_law(law)?;
        Ok(())
    }

    /// x of the cutting edge now (ground frame), m.
    pub fn edge_x(&self) -> f64 {
        self.motion.at(self.sim.time()).0
    }

    /// One engine step, then the soil exchange when it is due.
    pub fn step(&mut self) -> Result<(), DiggingError> {
        self.sim.step()?;
        let edge = self.edge_x();
        if edge + self.ahead > self.front_x {
            self.exchange(edge)?;
        }
        Ok(())
    }

    fn exchange(&mut self, edge: f64) -> Result<(), DiggingError> {
        let mut add = Vec::new();
        let mut bonds = Vec::new();
        while edge + self.ahead > self.front_x {
            let (p, b) = tile_copy(&self.tile, self.front_x, &mut self.next_id);
            add.extend(p);
            bonds.extend(b.into_iter().map(|(a, b)| (a, b, 0u16)));
            self.front_x += self.tile.length;
        }
        // The end wall that holds the soil face moves to the new front with the new tile.
        self.sim.set_wall_kinematics(
            self.front,
            Some(Box::new(front_at(self.front_x + self.overhang))),
        );
        let width = self.tile.width;
        // The soil face relaxed since the tile was settled: a new grain that overlaps the old
        // soil by more than a resting contact (0.5 % of the radii; 0.4 % under 0.3 m of soil)
        // is left out, or the pair would fly apart (it did: grains at the seam shot back at
        // 8–16 m/s; 2 % still let one go at 5 m/s).
        let seam = seam_clashes(&self.sim.particles, &add, width);
        add.retain(|q| !seam.contains(&q.id));
        let x_back = edge + self.shovel.rear_x - self.spec.behind;
        let floor = self.tile.floor_z - 0.05;
        let x_far = self.front_x + 0.5;
        let mut members = Vec::new();
        let mut taken_kg = 0.0;
        let mut shrink_floor = f64::INFINITY;
        if let Some(c) = self.crop.as_mut() {
            let plants = c.due(self.front_x, &mut self.next_id);
            let (m, b) = plant_parts(&plants, c.bond_set);
            let table = self.sim.materials();
            shrink_floor = c.shrink_floor;
            // A grain in a plant's way is shrunk to clear it, or left out when that would make
            // it too small for the step: taking out every grain that touches a member took
            // 7-10x the soil the plant displaces.
            add.retain_mut(|q| {
                let fit = fitted_grain(&m, q.pos, q.radius, width, shrink_floor);
                let before = solid_mass(table, q);
                match fit {
                    Some((c, r)) => {
                        q.pos = c;
                        q.radius = r;
                        taken_kg += before - solid_mass(table, q);
                        true
                    }
                    None => {
                        taken_kg += before;
                        false
                    }
                }
            });
            bonds.extend(b);
            members = m;
        }
        let (lo, hi) = members.iter().fold((f64::MAX, f64::MIN), |(lo, hi), m| {
            (lo.min(m.pos.x - m.radius), hi.max(m.pos.x + m.radius))
        });
        let near = |p: &Particles, i: usize| {
            p.pos[i].x + p.radius[i] > lo && p.pos[i].x - p.radius[i] < hi
        };
        let in_way = |p: &Particles, i: usize| {
            near(p, i) && overlaps_members(&members, &p.pos[i], p.radius[i], width)
        };
        if !members.is_empty() {
            let p = &self.sim.particles;
            // Soil only: a member of an earlier plant keeps its size (and goes if in the way).
            let shrink: Vec<(usize, Vec3, f64)> = (0..p.len())
                .filter(|&i| near(p, i) && p.material[i] == self.soil)
                .filter_map(|i| {
                    fitted_grain(&members, p.pos[i], p.radius[i], width, shrink_floor)
                        .filter(|&(_, r)| r < p.radius[i])
                        .map(|(c, r)| (i, c, r))
                })
                .collect();
            taken_kg += self.sim.shrink_particles(&shrink)?;
            // What is still in the way goes (by the `remove` rule below).
            let p = &self.sim.particles;
            taken_kg += (0..p.len())
                .filter(|&i| in_way(p, i))
                .map(|i| p.mass[i])
                .sum::<f64>();
        }
        if let Some(c) = self.crop.as_mut() {
            c.record_placement(&members, taken_kg, self.tile.bulk_density);
        }
        let remove = |p: &Particles, i: usize| {
            let x = p.pos[i];
            x.x < x_back || x.z < floor || x.x > x_far || x.z > 2.0 || in_way(p, i)
        };
        add.extend_from_slice(&members);
        // Glue of the grains left out (seam, plants) goes with them.
        let kept: std::collections::HashSet<u64> = add.iter().map(|q| q.id).collect();
        bonds.retain(|(a, b, _)| kept.contains(a) && kept.contains(b));
        let (r, _) = self.sim.exchange_particles(remove, &add, &bonds)?;
        self.exchanges += 1;
        self.removed += r as u64;
        Ok(())
    }

    /// Force and torque on the tool in the last step, scaled to the working width.
    pub fn load(&self) -> ToolLoad {
        let l = self.sim.wall_load(self.tool);
        ToolLoad {
            draught_n: -l.force.x * self.scale,
            vertical_n: l.force.z * self.scale,
            lateral_n: l.force.y * self.scale,
            torque_nm: l.torque.y * self.scale,
        }
    }

    /// Soil carried over the rear lip towards the conveyor, kg/s over the working width: the
    /// mass flux through the plane of the rear lip (moving with the tool) of the soil above
    /// the lip's height, Σ m (v_tool − v_x) / Δx over a slab of Δx = 0.1 m behind the lip.
    pub fn translocation_rate(&self) -> f64 {
        self.flux_over_lip(|_| true)
    }

    /// [`DiggingStrip::translocation_rate`] of the particles whose material passes `of`.
    fn flux_over_lip(&self, of: impl Fn(u16) -> bool) -> f64 {
        let t = self.sim.time();
        let (edge, v_tool, _, _) = self.motion.at(t);
        let rear = edge + self.shovel.rear_x;
        let lip = self.shovel.rear_lip_z;
        let slab = 0.1;
        let p = &self.sim.particles;
        let mut flux = 0.0;
        for i in 0..p.len() {
            let x = p.pos[i];
            if x.x <= rear && x.x > rear - slab && x.z > lip && of(p.material[i]) {
                flux += p.mass[i] * (v_tool - p.vel[i].x);
            }
        }
        (flux / slab * self.scale).max(0.0)
    }

    /// Bulk density on an x–z grid behind the rear lip (`nx` cells of `cell` m rearward,
    /// from the floor to the surface), kg/m³; x in the tool frame.
    pub fn bulk_density_behind(&self, cell: f64, nx: usize) -> SectionGrid {
        let edge = self.edge_x();
        let x0 = self.shovel.rear_x - cell * nx as f64;
        let z0 = self.tile.floor_z;
        let nz = ((-z0) / cell).ceil().max(1.0) as usize;
        let mut v = vec![0.0; nx * nz];
        let p = &self.sim.particles;
        for i in 0..p.len() {
            if let Some(k) = section_cell(p.pos[i].x - edge, p.pos[i].z, x0, z0, cell, nx, nz) {
                v[k] += p.mass[i];
            }
        }
        let vol = cell * cell * self.tile.width;
        v.iter_mut().for_each(|m| *m /= vol);
        SectionGrid {
            x0,
            z0,
            cell,
            nx,
            nz,
            values: v,
            values_z: Vec::new(),
        }
    }

    /// Mean bulk density behind the tool over the dug layer (from the cutting-edge depth to
    /// the surface), between `from` and `to` m behind the rear lip, kg/m³. Soil falling off
    /// the lip lands some 0.1–0.3 m behind it (further at higher speed), so the zone right
    /// behind the lip is the void under the falling stream; measure further back.
    pub fn mean_bulk_density_behind(&self, from: f64, to: f64) -> f64 {
        let edge = self.edge_x();
        let (x1, x0) = (
            edge + self.shovel.rear_x - from,
            edge + self.shovel.rear_x - to.min(self.spec.behind),
        );
        if x1 <= x0 {
            return f64::NAN;
        }
        let (z0, z1) = (self.shovel.lowest_z, 0.0);
        let p = &self.sim.particles;
        let mut m = 0.0;
        for i in 0..p.len() {
            let x = p.pos[i];
            if x.x > x0 && x.x <= x1 && x.z > z0 && x.z <= z1 {
                m += p.mass[i];
            }
        }
        m / ((x1 - x0) * (z1 - z0) * self.tile.width)
    }

    /// Mean soil velocity (ground frame) on an x–z grid around the tool, m/s (v_x in
    /// `values`, v_z in `values_z`; empty cells 0); x in the tool frame.
    pub fn velocity_field(&self, cell: f64) -> SectionGrid {
        let edge = self.edge_x();
        let x0 = self.shovel.rear_x - self.spec.behind;
        let x1 = self.ahead;
        let z0 = self.tile.floor_z;
        let z1 = 0.3;
        let nx = ((x1 - x0) / cell).ceil().max(1.0) as usize;
        let nz = ((z1 - z0) / cell).ceil().max(1.0) as usize;
        let mut vx = vec![0.0; nx * nz];
        let mut vz = vec![0.0; nx * nz];
        let mut m = vec![0.0; nx * nz];
        let p = &self.sim.particles;
        for i in 0..p.len() {
            if let Some(k) = section_cell(p.pos[i].x - edge, p.pos[i].z, x0, z0, cell, nx, nz) {
                vx[k] += p.mass[i] * p.vel[i].x;
                vz[k] += p.mass[i] * p.vel[i].z;
                m[k] += p.mass[i];
            }
        }
        for k in 0..m.len() {
            if m[k] > 0.0 {
                vx[k] /= m[k];
                vz[k] /= m[k];
            }
        }
        SectionGrid {
            x0,
            z0,
            cell,
            nx,
            nz,
            values: vx,
            values_z: vz,
        }
    }

    /// Bulk density of the fresh soil, kg/m³.
    pub fn fresh_bulk_density(&self) -> f64 {
        self.tile.bulk_density
    }

    /// Plants placed in the soil so far (0 without crop).
    pub fn plants_placed(&self) -> u64 {
        self.crop.as_ref().map_or(0, |c| c.placed)
    }

    /// Soil taken out to place the plants so far against the soil their volume displaces,
    /// both kg over the strip's width: `(taken, displaced)`. A grain in a member's way shrinks
    /// to clear it, or goes when it would get too small for the step, so with grains much
    /// larger than the roots `taken` still exceeds `displaced` (twin: 5–7×): the plant sits in
    /// looser soil than in the field. (0, 0) without crop.
    pub fn crop_cavity_kg(&self) -> (f64, f64) {
        self.crop
            .as_ref()
            .map_or((0.0, 0.0), |c| (c.soil_taken_kg, c.soil_displaced_kg))
    }

    /// The crop's share of [`DiggingStrip::translocation_rate`], kg/s over the working width
    /// (0 without crop).
    pub fn crop_translocation_rate(&self) -> f64 {
        match &self.crop {
            None => 0.0,
            Some(c) => {
                let m = c.mats;
                self.flux_over_lip(|mat| mat == m.tuber || mat == m.root || mat == m.stem)
            }
        }
    }
}

/// Index (x fastest) of the x–z section cell holding (x, z), if inside the grid.
fn section_cell(
    x: f64,
    z: f64,
    x0: f64,
    z0: f64,
    cell: f64,
    nx: usize,
    nz: usize,
) -> Option<usize> {
    let (cx, cz) = (((x - x0) / cell).floor(), ((z - z0) / cell).floor());
    (cx >= 0.0 && cz >= 0.0 && (cx as usize) < nx && (cz as usize) < nz)
        .then(|| cz as usize * nx + cx as usize)
}

/// The time step that resolves a plant next to the smallest soil grain and the steel: the
/// strip's rule (Rayleigh fraction, bonds, the law's own limits) applied to a plant alone.
fn crop_time_step(
    c: &CropState,
    bond: ParallelBond,
    table: &MaterialTable,
    law: ContactLaw,
    spec: &DiggingSpec,
    steel: u16,
    soil: u16,
) -> Result<f64, DiggingError> {
    let plant = c.spec.plant.build(Vec3::zeros(), 0.0, c.mats, 0);
    let mut particles = plant.particles.clone();
    let grain = spec.base_radius * spec.radius_scale[0];
    particles.push(ParticleInit::at_rest(
        particles.len() as u64,
        Vec3::new(0.8, 0.8, 0.8),
        grain,
        soil,
    ));
    let ids = |(a, b): (usize, usize)| (plant.particles[a].id, plant.particles[b].id);
    let sim = SimulationBuilder::new(
        table.clone(),
        law,
        Domain {
            lo: [-1.0; 3],
            hi: [1.0; 3],
            periodic: [false; 3],
        },
    )
    .particles(particles)
    .time_step(TimeStep::RayleighFraction(spec.rayleigh_fraction))
    .impact_velocity(4.0)
    .wall(Wall::plane(
        "floor",
        Vec3::new(0.0, 0.0, -0.9),
        Vec3::z(),
        steel,
    ))
    .bonds(bond, plant.bonds.iter().map(|&p| ids(p)))
    .build()?;
    Ok(sim.dt())
}

/// Placement of the front end wall at x.
fn front_at(x: f64) -> crate::motion::LinearSegment {
    crate::motion::LinearSegment {
        t0: 0.0,
        offset: Vec3::new(x, 0.0, 0.0),
        velocity: Vec3::zeros(),
    }
}

/// A copy of the tile starting at x, with fresh ids.
fn tile_copy(tile: &FreshSoil, x: f64, next_id: &mut u64) -> (Vec<ParticleInit>, Vec<(u64, u64)>) {
    let base = *next_id;
    let mut map = std::collections::HashMap::with_capacity(tile.particles.len());
    let p: Vec<ParticleInit> = tile
        .particles
        .iter()
        .enumerate()
        .map(|(k, q)| {
            let id = base + k as u64;
            map.insert(q.id, id);
            ParticleInit {
                id,
                pos: q.pos + Vec3::new(x, 0.0, 0.0),
                ..*q
            }
        })
        .collect();
    *next_id = base + tile.particles.len() as u64;
    let b = tile
        .bonds
        .iter()
        .filter_map(|(a, b)| Some((*map.get(a)?, *map.get(b)?)))
        .collect();
    (p, b)
}

/// Whether a sphere at `c` of radius `r` touches the mesh (periodic images ignored: used for
/// the initial carving only).
fn touches_mesh(mesh: &crate::mesh::TriMesh, c: &Vec3, r: f64) -> bool {
    let v = mesh.vertices();
    mesh.triangles().iter().any(|t| {
        let (q, _) = crate::mesh::closest_point_on_triangle(
            *c,
            v[t[0] as usize],
            v[t[1] as usize],
            v[t[2] as usize],
        );
        (q - c).norm_squared() < r * r
    })
}

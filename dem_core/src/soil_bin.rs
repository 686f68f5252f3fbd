//! Virtual soil bins: layered creation, compaction to a target bulk density, settling until
//! the kinetic energy is negligible, and a text format to save and reload a generated bin so
//! a run does not regenerate its soil.
//!
//! Procedure (as the field study's EDEM bins): each layer is rained into the box above the
//! current surface at a loose random packing and settled under gravity; after the last layer a
//! lid descends until the bulk density under it reaches the target, with the friction lowered
//! meanwhile so that the grains rearrange instead of springing back, then holds at full
//! friction and lifts away; the bed then settles. A press that ends short is repeated with an
//! overshoot. Pressing cannot loosen a bed: one that settles above its target stays there (with
//! a warning). Bulk density is measured in a core region (full bin area, from 10 % to 80 % of
//! the surface height, particles counted by their centres), away from the floor's wall effect
//! and the rough surface.

use crate::bond::ParallelBond;
use crate::contact::ContactLaw;
use crate::crop::{plant_grid, CropMaterials, PlantGrid, PlantSpec};
use crate::domain::Domain;
use crate::material::MaterialTable;
use crate::motion::LinearSegment;
use crate::packing::{random_box, RadiusDistribution};
use crate::particles::ParticleInit;
use crate::simulation::{RestMeasure, SimError, Simulation, SimulationBuilder, TimeStep};
use crate::wall::Wall;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// Most lid presses of the compaction (each ends with a settle, so each costs time).
const COMPACTION_PRESSES: usize = 10;

/// A bed this close under its target (as a fraction) needs no further press.
const DENSITY_TOLERANCE: f64 = 0.005;

/// Default friction during the lid presses, as a fraction of each pair's coefficient.
///
/// At full friction (and rolling resistance) a frictional soil under the lid compresses
/// elastically instead of rearranging, and springs back when the lid lifts: the 10 mm sandy
/// loam gained 2–25 kg/m³ a press and stopped 2 % short after ten. At 0.2 the grains slide
/// into the pressed volume and stay there (two presses, within 1 %).
pub const DEFAULT_PRESS_FRICTION: f64 = 0.2;

/// How the lid compacts a bed to its target density.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Compaction {
    /// The lid descends with every pair's sliding friction at `friction` × its own (restored
    /// when it stops), aiming at the core's target; stops within 0.5 %.
    LowFriction {
        /// Fraction of each pair's friction while the lid descends, in (0, 1].
        friction: f64,
    },
    /// The earlier loop: full friction, the whole column aimed at the target with a 1 %
    /// overshoot, stopping within 1 %. The digging strips keep it: the clay twin's cohesion
    /// and dimers are calibrated on tiles packed this way (`docs/calibration/clay.md`).
    FullFriction,
}

/// The press loop's settings that follow from a [`Compaction`].
struct PressRule {
    /// Fraction of each pair's friction while the lid descends.
    friction: f64,
    /// Aim the lid at the core's target (else the whole column's).
    aim_core: bool,
    /// Overshoot of the first press, as a fraction of the target height.
    first_overshoot: f64,
    /// A bed this close under its target needs no further press.
    tolerance: f64,
}

impl Compaction {
    fn rule(self) -> Result<PressRule, BinError> {
        Ok(match self {
            Compaction::LowFriction { friction } => {
                if !(friction > 0.0 && friction <= 1.0) {
                    return Err(BinError::Invalid(format!(
                        "press friction {friction} must be a fraction of the soil's friction in (0, 1]"
                    )));
                }
                PressRule {
                    friction,
                    aim_core: true,
                    first_overshoot: 0.0,
                    tolerance: DENSITY_TOLERANCE,
                }
            }
            Compaction::FullFriction => PressRule {
                friction: 1.0,
                aim_core: false,
                first_overshoot: 0.01,
                tolerance: 0.01,
            },
        })
    }
}

impl Default for Compaction {
    fn default() -> Self {
        Compaction::LowFriction {
            friction: DEFAULT_PRESS_FRICTION,
        }
    }
}

/// One layer of a bin.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// Material index of the layer's particles.
    pub material: u16,
    /// Settled thickness this layer should reach, m.
    pub thickness: f64,
}

/// What bin to make.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SoilBinSpec {
    /// Length along x (travel direction), m.
    pub length: f64,
    /// Width along y, m.
    pub width: f64,
    /// Layers from the bottom up.
    pub layers: Vec<Layer>,
    /// Base radius; radii are base × U(`scale[0]`, `scale[1]`).
    pub base_radius: f64,
    /// Radius scale range (the study: 0.5–1.5).
    pub scale: [f64; 2],
    /// Target bulk density, kg/m³ (None: as settled under gravity).
    pub target_bulk_density: Option<f64>,
    /// Periodic in x and y (else side walls).
    pub periodic: [bool; 2],
    /// Random seed.
    pub seed: u64,
    /// Settled when kinetic energy per particle falls below this fraction of m g r.
    pub rest_tolerance: f64,
    /// Longest time any settling phase may take, s.
    pub max_settle_s: f64,
    /// Plants inserted after one of the layers (the study: subsoil, plants, topsoil).
    #[serde(default)]
    pub crop: Option<CropLayer>,
    /// How the lid compacts the bed.
    #[serde(default)]
    pub compaction: Compaction,
}

/// Bonded plants placed on the field grid between two layers.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CropLayer {
    /// Index of the layer after which the plants go in.
    pub after_layer: usize,
    /// Plant geometry.
    pub plant: PlantSpec,
    /// Grid spacing along x and y, m (the field: 0.829 × 0.425).
    pub spacing: [f64; 2],
    /// Tuber depth below the planned surface, m (the field: 0.15).
    pub tuber_depth: f64,
    /// Materials of tuber, root and stem.
    pub materials: CropMaterials,
    /// Parallel-bond parameters of the plants.
    pub bond: ParallelBond,
    /// Seed of the plants' yaw.
    pub seed: u64,
}

impl Default for SoilBinSpec {
    fn default() -> Self {
        Self {
            length: 2.5,
            width: 2.5,
            layers: vec![Layer {
                material: 0,
                thickness: 0.4,
            }],
            base_radius: 0.01,
            scale: [0.5, 1.5],
            target_bulk_density: Some(1536.0),
            periodic: [true, true],
            seed: 1,
            rest_tolerance: 1e-3,
            max_settle_s: 1.5,
            crop: None,
            compaction: Compaction::default(),
        }
    }
}

/// A generated, settled bin.
#[derive(Clone, Debug, PartialEq)]
pub struct SoilBin {
    /// Length along x, m.
    pub length: f64,
    /// Width along y, m.
    pub width: f64,
    /// Periodic in x and y.
    pub periodic: [bool; 2],
    /// Mean surface height, m.
    pub surface: f64,
    /// Bulk density in the core region, kg/m³.
    pub bulk_density: f64,
    /// The particles at rest.
    pub particles: Vec<ParticleInit>,
    /// Bonded particle pairs (by id): the plants.
    pub bonds: Vec<(u64, u64)>,
    /// Largest load (N) the compaction lid still carried when it was taken away: 0 when
    /// every press let go of the bed first (and for bins read from a file).
    pub lid_load_at_release_n: f64,
}

/// Errors generating or reading bins.
#[derive(Debug, thiserror::Error)]
pub enum BinError {
    /// Bad specification.
    #[error("soil bin: {0}")]
    Invalid(String),
    /// Simulation failure.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Unreadable bin file.
    #[error("soil bin file, line {line}: {why}")]
    Parse {
        /// 1-based line.
        line: usize,
        /// Problem.
        why: String,
    },
}

/// Bulk density (kg/m³) of the particles whose centres lie in z ∈ [z0, z1] over the area.
pub fn core_density(sim: &Simulation, area: f64, z0: f64, z1: f64) -> f64 {
    let p = &sim.particles;
    let m: f64 = (0..p.len())
        .filter(|&k| p.pos[k].z >= z0 && p.pos[k].z < z1)
        .map(|k| p.mass[k])
        .sum();
    m / (area * (z1 - z0))
}

/// Mean surface height: the mean over columns (two mean diameters wide) of the highest top.
pub fn surface_height(sim: &Simulation, lo: [f64; 2], size: [f64; 2], d: f64) -> f64 {
    let p = &sim.particles;
    let nx = ((size[0] / (2.0 * d)) as usize).max(1);
    let ny = ((size[1] / (2.0 * d)) as usize).max(1);
    let mut top = vec![f64::NEG_INFINITY; nx * ny];
    for k in 0..p.len() {
        let ix = (((p.pos[k].x - lo[0]) / size[0] * nx as f64)
            .floor()
            .max(0.0) as usize)
            .min(nx - 1);
        let iy = (((p.pos[k].y - lo[1]) / size[1] * ny as f64)
            .floor()
            .max(0.0) as usize)
            .min(ny - 1);
        let t = &mut top[iy * nx + ix];
        *t = t.max(p.pos[k].z + p.radius[k]);
    }
    let filled: Vec<f64> = top.into_iter().filter(|t| t.is_finite()).collect();
    filled.iter().sum::<f64>() / filled.len().max(1) as f64
}

/// Every material pair (a ≤ b) with its friction coefficient.
fn pair_frictions(t: &MaterialTable) -> Vec<(u16, u16, f64)> {
    let n = t.len() as u16;
    (0..n)
        .flat_map(|a| (a..n).map(move |b| (a, b, t.pair(a, b).friction)))
        .collect()
}

impl SoilBinSpec {
    /// Generates the bin with this contact law and materials.
    pub fn generate(
        &self,
        law: ContactLaw,
        materials: &MaterialTable,
    ) -> Result<SoilBin, BinError> {
        if !(self.length > 0.0 && self.width > 0.0 && self.base_radius > 0.0)
            || self.layers.is_empty()
        {
            return Err(BinError::Invalid(
                "length, width and base radius must be positive and there must be a layer".into(),
            ));
        }
        if let Some(rho) = self
            .target_bulk_density
            .filter(|r| !(r.is_finite() && *r > 0.0))
        {
            return Err(BinError::Invalid(format!(
                "target bulk density {rho} must be a positive density in kg/m³ (or none: as settled)"
            )));
        }
        let rule = self.compaction.rule()?;
        let dist = RadiusDistribution::Scaled {
            base: self.base_radius,
            scale: self.scale,
        };
        dist.validate().map_err(BinError::Invalid)?;
        let total: f64 = self.layers.iter().map(|l| l.thickness).sum();
        let rho_b = self.target_bulk_density.unwrap_or(0.0);
        let area = self.length * self.width;
        let mean_vol = 4.0 / 3.0 * std::f64::consts::PI * self.base_radius.powi(3) * {
            let (a, b) = (self.scale[0], self.scale[1]);
            (b.powi(4) - a.powi(4)) / (4.0 * (b - a))
        };
        let height = total * 6.0 + 0.2;
        let domain = Domain {
            lo: [0.0, 0.0, -0.1],
            hi: [self.length, self.width, height],
            periodic: [self.periodic[0], self.periodic[1], false],
        };
        let mut particles: Vec<ParticleInit> = Vec::new();
        let mut surface = 0.0;
        let mut bulk;
        let mut sim: Option<Simulation> = None;
        let mut bonds: Vec<(u64, u64)> = Vec::new();
        let r_max = self.base_radius * self.scale[1];
        for (li, layer) in self.layers.iter().enumerate() {
            let mat = materials
                .materials()
                .get(layer.material as usize)
                .ok_or_else(|| {
                    BinError::Invalid(format!(
                        "layer {li}: material index {} does not exist",
                        layer.material
                    ))
                })?;
            // Solid fraction ~0.6 once settled; rain in loosely (~0.18) above the surface.
            let solid = if rho_b > 0.0 {
                rho_b / mat.density
            } else {
                0.58
            };
            let count = (solid * area * layer.thickness / mean_vol).round() as usize;
            let fill_h = layer.thickness * solid / 0.18 + 4.0 * r_max;
            let margin = if self.periodic[0] { 0.0 } else { r_max };
            let lo = Vec3::new(
                margin,
                if self.periodic[1] { 0.0 } else { r_max },
                surface + r_max,
            );
            let hi = Vec3::new(
                self.length - margin,
                self.width - if self.periodic[1] { 0.0 } else { r_max },
                surface + r_max + fill_h,
            );
            if let Some(s) = &sim {
                particles = snapshot(s);
            }
            let first = particles.iter().map(|p| p.id + 1).max().unwrap_or(0);
            let new = random_box(
                lo,
                hi,
                count,
                &dist,
                layer.material,
                self.seed.wrapping_add(li as u64),
                first,
            )
            .map_err(|e| BinError::Invalid(format!("layer {li}: {e}")))?;
            particles.extend(new);
            let mut s = self
                .builder(law, materials, domain, height, &bonds)
                .particles(particles.clone())
                .build()?;
            s.settle(RestMeasure::Kinetic, self.rest_tolerance, self.max_settle_s)?;
            surface = surface_height(
                &s,
                [0.0, 0.0],
                [self.length, self.width],
                2.0 * self.base_radius,
            );
            if let Some(crop) = self.crop.as_ref().filter(|c| c.after_layer == li) {
                s = self.plant(crop, &s, law, materials, domain, height, total, &mut bonds)?;
            }
            sim = Some(s);
        }
        let mut s = sim.expect("at least one layer");
        let mut lid_load: f64 = 0.0;
        if let Some(target) = self.target_bulk_density {
            // No overshoot at first: at press friction the grains stay about where the lid
            // leaves them. If the bed still springs back, the overshoot grows by each
            // attempt's remaining shortfall.
            let mut overshoot = rule.first_overshoot;
            let full_friction = pair_frictions(s.materials());
            for attempt in 0..COMPACTION_PRESSES {
                bulk = core_density(&s, area, 0.1 * surface, 0.8 * surface);
                if bulk >= target * (1.0 - rule.tolerance) {
                    break;
                }
                if attempt > 0 {
                    // Capped: pressing far past the target overlaps grains so much that they
                    // burst out when the lid lifts.
                    overshoot = (overshoot + (target - bulk) / target).min(0.05);
                }
                for &(a, b, mu) in &full_friction {
                    s.set_pair_friction(a, b, mu * rule.friction)?;
                }
                // Press to the height at which the core would have the target density, less
                // the overshoot, then release. The core is denser than the whole column (floor
                // and surface layers pack loosely), by a ratio read from the bed as it is.
                let mass: f64 = s.particles.mass.iter().sum();
                let core_to_column = if rule.aim_core {
                    (bulk * area * surface / mass).clamp(1.0, 1.2)
                } else {
                    1.0
                };
                let goal_h = mass * core_to_column / (target * area) * (1.0 - overshoot);
                let lid = s.walls().len() - 1;
                let z_lid = surface + 2.0 * r_max;
                let t = s.time();
                let v = -0.2;
                s.set_wall_kinematics(
                    lid,
                    Some(Box::new(LinearSegment {
                        t0: t,
                        offset: Vec3::new(0.0, 0.0, z_lid - height),
                        velocity: Vec3::new(0.0, 0.0, v),
                    })),
                );
                let press_time = (z_lid - goal_h) / -v;
                s.run((press_time.max(0.0) / s.dt()).ceil() as u64)?;
                // Full friction again while the lid holds: grains that slid far enough stay,
                // and a loose bed cannot go on collapsing past the target at low friction.
                for &(a, b, mu) in &full_friction {
                    s.set_pair_friction(a, b, mu)?;
                }
                let t = s.time();
                let z_now = s.walls()[lid].state().origin.z;
                s.set_wall_kinematics(
                    lid,
                    Some(Box::new(LinearSegment {
                        t0: t,
                        offset: Vec3::new(0.0, 0.0, z_now),
                        velocity: Vec3::zeros(),
                    })),
                );
                s.run((0.05 / s.dt()).ceil() as u64)?;
                let t = s.time();
                s.set_wall_kinematics(
                    lid,
                    Some(Box::new(LinearSegment {
                        t0: t,
                        offset: Vec3::new(0.0, 0.0, z_now),
                        velocity: Vec3::new(0.0, 0.0, 0.5),
                    })),
                );
                s.run((0.05 / s.dt()).ceil() as u64)?;
                // The bed springs back as the lid lifts. Parked while still pressed, the lid
                // would hand that energy to the top grains at once (the sandy loam's lid still
                // carried 3-17x the bed's weight after 0.05 s; top grains flew off at 4 m/s and
                // one tile blew up): it lifts on until the bed lets go, 0.5 s at most.
                let chunk = (0.005 / s.dt()).ceil() as u64;
                let mut lifted = 0.0;
                while s.wall_load(lid).force != Vec3::zeros() && lifted < 0.5 {
                    s.run(chunk)?;
                    lifted += chunk as f64 * s.dt();
                }
                lid_load = lid_load.max(s.wall_load(lid).force.norm());
                let t = s.time();
                s.set_wall_kinematics(
                    lid,
                    Some(Box::new(LinearSegment {
                        t0: t,
                        offset: Vec3::new(0.0, 0.0, 0.0),
                        velocity: Vec3::zeros(),
                    })),
                );
                s.settle(RestMeasure::Kinetic, self.rest_tolerance, self.max_settle_s)?;
                surface = surface_height(
                    &s,
                    [0.0, 0.0],
                    [self.length, self.width],
                    2.0 * self.base_radius,
                );
                tracing::debug!(
                    attempt,
                    overshoot,
                    bulk = core_density(&s, area, 0.1 * surface, 0.8 * surface),
                    "soil bin: compaction press"
                );
            }
        }
        bulk = core_density(&s, area, 0.1 * surface, 0.8 * surface);
        if let Some(target) = self.target_bulk_density.filter(|t| bulk > 1.01 * t) {
            tracing::warn!(
                "soil bin settled at {bulk:.0} kg/m³ under gravity, {:.1} % above its target \
                 {target:.0} kg/m³: pressing cannot loosen a bed (generate it without a target to \
                 use the settled density)",
                100.0 * (bulk / target - 1.0)
            );
        }
        Ok(SoilBin {
            length: self.length,
            width: self.width,
            periodic: self.periodic,
            surface,
            bulk_density: bulk,
            particles: snapshot(&s),
            bonds,
            lid_load_at_release_n: lid_load,
        })
    }

    /// Places the plants into the settled layers of `s` (soil grains in their way are
    /// removed), settles them, and returns the new simulation; their bonds go to `bonds`.
    #[allow(clippy::too_many_arguments)]
    fn plant(
        &self,
        crop: &CropLayer,
        s: &Simulation,
        law: ContactLaw,
        materials: &MaterialTable,
        domain: Domain,
        height: f64,
        total: f64,
        bonds: &mut Vec<(u64, u64)>,
    ) -> Result<Simulation, BinError> {
        crop.bond.validate().map_err(BinError::Invalid)?;
        let grid = PlantGrid {
            length: self.length,
            width: self.width,
            spacing: crop.spacing,
            tuber_z: total - crop.tuber_depth,
            seed: crop.seed,
        };
        let existing = snapshot(s);
        let first = existing.iter().map(|p| p.id + 1).max().unwrap_or(0);
        let plants = plant_grid(&crop.plant, &grid, crop.materials, first);
        let members: Vec<ParticleInit> = plants
            .iter()
            .flat_map(|p| p.particles.iter().copied())
            .collect();
        let mut kept: Vec<ParticleInit> = existing
            .into_iter()
            .filter(|q| {
                members
                    .iter()
                    .all(|m| (m.pos - q.pos).norm() >= m.radius + q.radius)
            })
            .collect();
        for p in &plants {
            bonds.extend(
                p.bonds
                    .iter()
                    .map(|&(a, b)| (p.particles[a].id, p.particles[b].id)),
            );
        }
        kept.extend(members);
        let mut next = self
            .builder(law, materials, domain, height, bonds)
            .particles(kept)
            .build()?;
        next.settle(RestMeasure::Kinetic, self.rest_tolerance, self.max_settle_s)?;
        Ok(next)
    }

    fn builder(
        &self,
        law: ContactLaw,
        materials: &MaterialTable,
        domain: Domain,
        height: f64,
        bonds: &[(u64, u64)],
    ) -> SimulationBuilder {
        let steel = (materials.len() - 1) as u16;
        // Floor, sides and lid are a virtual box, not a tool: soil must not stick to them (a
        // JKR soil pulled up by the lifting lid ends below its target density).
        let mut table = materials.clone();
        for m in 0..table.len() as u16 {
            table.set_pair_cohesion_scale(m, steel, 0.0);
        }
        let mut b = SimulationBuilder::new(table, law, domain)
            .time_step(TimeStep::RayleighFraction(0.2))
            .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), steel));
        if !self.periodic[0] {
            b = b
                .wall(Wall::plane("x0", Vec3::zeros(), Vec3::x(), steel))
                .wall(Wall::plane(
                    "x1",
                    Vec3::new(self.length, 0.0, 0.0),
                    -Vec3::x(),
                    steel,
                ));
        }
        if !self.periodic[1] {
            b = b
                .wall(Wall::plane("y0", Vec3::zeros(), Vec3::y(), steel))
                .wall(Wall::plane(
                    "y1",
                    Vec3::new(0.0, self.width, 0.0),
                    -Vec3::y(),
                    steel,
                ));
        }
        if let (Some(c), false) = (&self.crop, bonds.is_empty()) {
            b = b.bonds(c.bond, bonds.iter().copied());
        }
        // The lid waits above the box until compaction moves it (always the last wall).
        b.wall(Wall::new(
            "lid",
            crate::wall::WallShape::Plane {
                point: Vec3::new(0.0, 0.0, height),
                normal: -Vec3::z(),
            },
            steel,
            Some(Box::new(LinearSegment {
                t0: 0.0,
                offset: Vec3::zeros(),
                velocity: Vec3::zeros(),
            })),
        ))
    }
}

fn snapshot(s: &Simulation) -> Vec<ParticleInit> {
    let p = &s.particles;
    (0..p.len())
        .map(|k| ParticleInit::at_rest(p.id[k], p.pos[k], p.radius[k], p.material[k]))
        .collect()
}

impl SoilBin {
    /// Writes the bin as text: a header of `# key = value` lines, then `id x y z radius material`.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "# harvester-twin soil bin v1\n# length = {}\n# width = {}\n# periodic_x = {}\n# periodic_y = {}\n# surface = {}\n# bulk_density = {}\n",
            self.length, self.width, self.periodic[0], self.periodic[1], self.surface, self.bulk_density
        );
        for (a, b) in &self.bonds {
            s += &format!("bond {a} {b}\n");
        }
        for p in &self.particles {
            s += &format!(
                "{} {:e} {:e} {:e} {:e} {}\n",
                p.id, p.pos.x, p.pos.y, p.pos.z, p.radius, p.material
            );
        }
        s
    }

    /// Reads a bin written by [`SoilBin::to_text`].
    pub fn from_text(text: &str) -> Result<Self, BinError> {
        let mut lines = text.lines().enumerate();
        let err = |line: usize, why: &str| BinError::Parse {
            line: line + 1,
            why: why.to_string(),
        };
        match lines.next() {
            Some((_, l)) if l.trim() == "# harvester-twin soil bin v1" => {}
            _ => return Err(err(0, "not a harvester-twin soil bin (first line must be '# harvester-twin soil bin v1'); regenerate it with `twin bin`")),
        }
        let mut meta = std::collections::HashMap::new();
        let mut particles = Vec::new();
        let mut bonds = Vec::new();
        for (k, l) in lines {
            if let Some(rest) = l.strip_prefix('#') {
                if let Some((a, b)) = rest.split_once('=') {
                    meta.insert(a.trim().to_string(), b.trim().to_string());
                }
                continue;
            }
            if l.trim().is_empty() {
                continue;
            }
            if let Some(rest) = l.strip_prefix("bond ") {
                let ids: Vec<u64> = rest
                    .split_whitespace()
                    .filter_map(|t| t.parse().ok())
                    .collect();
                if ids.len() != 2 {
                    return Err(err(k, "expected `bond ID ID`"));
                }
                bonds.push((ids[0], ids[1]));
                continue;
            }
            let c: Vec<&str> = l.split_whitespace().collect();
            if c.len() != 6 {
                return Err(err(k, "expected `id x y z radius material`"));
            }
            let f = |s: &str| {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| err(k, &format!("'{s}' is not a finite number")))
            };
            let id = c[0].parse::<u64>().map_err(|_| err(k, "bad id"))?;
            let mat = c[5]
                .parse::<u16>()
                .map_err(|_| err(k, "bad material index"))?;
            let r = f(c[4])?;
            if r <= 0.0 {
                return Err(err(k, "radius must be positive"));
            }
            particles.push(ParticleInit::at_rest(
                id,
                Vec3::new(f(c[1])?, f(c[2])?, f(c[3])?),
                r,
                mat,
            ));
        }
        let get = |key: &str| -> Result<String, BinError> {
            meta.get(key)
                .cloned()
                .ok_or_else(|| err(0, &format!("header lacks '{key}'")))
        };
        let num = |key: &str| -> Result<f64, BinError> {
            get(key)?
                .parse::<f64>()
                .map_err(|_| err(0, &format!("header '{key}' is not a number")))
        };
        let flag = |key: &str| -> Result<bool, BinError> {
            get(key)?
                .parse::<bool>()
                .map_err(|_| err(0, &format!("header '{key}' is not true/false")))
        };
        if particles.is_empty() {
            return Err(err(0, "no particles"));
        }
        Ok(Self {
            length: num("length")?,
            width: num("width")?,
            periodic: [flag("periodic_x")?, flag("periodic_y")?],
            surface: num("surface")?,
            bulk_density: num("bulk_density")?,
            particles,
            bonds,
            lid_load_at_release_n: 0.0,
        })
    }
}

//! Scene files: a serde description of a whole simulation (TOML in practice), turned into a
//! [`Simulation`]. File contents (STL, particle lists) come through an asset loader supplied
//! by the caller, so this module stays free of I/O.
//!
//! ```toml
//! [simulation]
//! duration = 0.4            # s
//! time_step = { rayleigh-fraction = 0.2 }   # or { fixed = 3.2e-5 }
//! skin = 2.5e-3
//! [domain]
//! lo = [0, 0, 0]
//! hi = [0.5, 0.2, 0.3]
//! periodic = [false, true, false]
//! [contact]
//! normal = { model = "hertz" }
//! tangential = { model = "mindlin", form = "total" }
//! rolling = { model = "elastic-plastic" }
//! [[materials]]
//! name = "soil"
//! density = 2600.0
//! youngs_modulus = 5.2e7
//! poisson_ratio = 0.3
//! defaults = { restitution = 0.6, friction = 0.45, rolling_friction = 0.18 }
//! [[particles]]
//! kind = "file"
//! path = "bed.xyzr"
//! material = "soil"
//! [[walls]]
//! name = "floor"
//! kind = "plane"
//! point = [0, 0, 0]
//! normal = [0, 0, 1]
//! material = "soil"
//! [output]
//! wall_forces_every = 50
//! snapshot_every = 0.1
//! ```

use crate::contact::ContactLaw;
use crate::domain::Domain;
use crate::input::parse_xyzr;
use crate::material::{Material, MaterialTable, PairEntry};
use crate::mesh::TriMesh;
use crate::motion::PrescribedMotion;
use crate::packing::{random_box, RadiusDistribution};
use crate::particles::ParticleInit;
use crate::simulation::{SimError, Simulation, SimulationBuilder, TimeStep};
use crate::wall::Wall;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::io::Cursor;

type Vec3 = Vector3<f64>;

/// A complete scene.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Run control.
    pub simulation: RunSettings,
    /// The box.
    pub domain: Domain,
    /// The contact law (default Hertz–Mindlin, no rolling resistance).
    #[serde(default)]
    pub contact: ContactLaw,
    /// Materials.
    pub materials: Vec<Material>,
    /// Explicit pair coefficients.
    #[serde(default)]
    pub pairs: Vec<PairEntry>,
    /// Particle sources.
    #[serde(default)]
    pub particles: Vec<ParticleSource>,
    /// Walls and meshes.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// What to write.
    #[serde(default)]
    pub output: OutputSpec,
}

/// Run control.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// Simulated duration, s.
    pub duration: f64,
    /// Time-step rule (default 20 % of the Rayleigh time).
    #[serde(default)]
    pub time_step: TimeStepSpec,
    /// Verlet skin, m (default half the smallest radius).
    #[serde(default)]
    pub skin: Option<f64>,
    /// Gravity, m/s².
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// Time-step rule in a scene.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum TimeStepSpec {
    /// Fraction of the Rayleigh time.
    RayleighFraction(f64),
    /// Fixed step, s.
    Fixed(f64),
}

impl Default for TimeStepSpec {
    fn default() -> Self {
        TimeStepSpec::RayleighFraction(0.2)
    }
}

/// A source of particles.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ParticleSource {
    /// An `id x y z radius` text file.
    File {
        /// Asset path.
        path: String,
        /// Material name.
        material: String,
    },
    /// Random non-overlapping insertion in a box.
    RandomBox {
        /// Lower corner.
        lo: [f64; 3],
        /// Upper corner.
        hi: [f64; 3],
        /// Number of particles.
        count: usize,
        /// Radius distribution.
        radius: RadiusDistribution,
        /// Material name.
        material: String,
        /// Random seed.
        #[serde(default)]
        seed: u64,
    },
}

/// A wall in a scene.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WallSpec {
    /// An infinite plane.
    Plane {
        /// Name.
        name: String,
        /// Point on the plane.
        point: [f64; 3],
        /// Normal into the particle region.
        normal: [f64; 3],
        /// Material name.
        material: String,
    },
    /// An STL mesh.
    Mesh {
        /// Name.
        name: String,
        /// Asset path of the STL file (ASCII or binary).
        path: String,
        /// Material name.
        material: String,
        /// Uniform scale applied to the file's coordinates (e.g. 0.001 for mm files).
        #[serde(default = "one")]
        scale: f64,
        /// Offset added after scaling, m.
        #[serde(default)]
        offset: [f64; 3],
        /// Prescribed motion.
        #[serde(default)]
        motion: Option<PrescribedMotion>,
    },
}

fn one() -> f64 {
    1.0
}

/// Outputs of a scene run.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write wall force/torque means over windows of this many steps (0 = off; default 50).
    #[serde(default = "fifty")]
    pub wall_forces_every: u64,
    /// Write a VTU particle snapshot every this many simulated seconds (0 = only the last).
    #[serde(default)]
    pub snapshot_every: f64,
}

fn fifty() -> u64 {
    50
}

/// Errors building a scene.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// An asset could not be loaded.
    #[error("cannot load '{path}': {why}")]
    Asset {
        /// Path in the scene.
        path: String,
        /// Reason.
        why: String,
    },
    /// A name does not resolve.
    #[error("{0}")]
    Invalid(String),
    /// The simulation rejected the setup.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// Loads asset bytes by the path written in the scene.
pub type AssetLoader<'a> = &'a dyn Fn(&str) -> Result<Vec<u8>, String>;

impl Scene {
    /// Parses TOML text.
    pub fn from_toml(text: &str) -> Result<Self, SceneError> {
        toml_de(text)
    }

    /// Builds the simulation.
    pub fn build(&self, load: AssetLoader) -> Result<Simulation, SceneError> {
        let s = &self.simulation;
        if !(s.duration.is_finite() && s.duration > 0.0) {
            return Err(SceneError::Invalid(format!(
                "simulation.duration = {} must be a positive number of seconds",
                s.duration
            )));
        }
        let table =
            MaterialTable::new(self.materials.clone(), &self.pairs).map_err(SimError::from)?;
        let mat = |name: &str| {
            table.id(name).ok_or_else(|| {
                SceneError::Invalid(format!(
                    "unknown material '{name}': define it under [[materials]] (known: {})",
                    self.materials
                        .iter()
                        .map(|m| m.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
        };
        let asset = |path: &str| {
            load(path).map_err(|why| SceneError::Asset {
                path: path.to_string(),
                why,
            })
        };
        let mut particles: Vec<ParticleInit> = Vec::new();
        for src in &self.particles {
            let first = particles.iter().map(|p| p.id + 1).max().unwrap_or(0);
            match src {
                ParticleSource::File { path, material } => {
                    let m = mat(material)?;
                    let bytes = asset(path)?;
                    let text = String::from_utf8(bytes).map_err(|_| SceneError::Asset {
                        path: path.clone(),
                        why: "not UTF-8 text".into(),
                    })?;
                    let mut ps = parse_xyzr(&text, m).map_err(|e| SceneError::Asset {
                        path: path.clone(),
                        why: e.to_string(),
                    })?;
                    // Ids of later sources never collide with earlier ones.
                    if particles.iter().any(|p| ps.iter().any(|q| q.id == p.id)) {
                        for (k, p) in ps.iter_mut().enumerate() {
                            p.id = first + k as u64;
                        }
                    }
                    particles.extend(ps);
                }
                ParticleSource::RandomBox {
                    lo,
                    hi,
                    count,
                    radius,
                    material,
                    seed,
                } => {
                    let m = mat(material)?;
                    let ps = random_box(
                        Vec3::from(*lo),
                        Vec3::from(*hi),
                        *count,
                        radius,
                        m,
                        *seed,
                        first,
                    )
                    .map_err(|e| {
                        SceneError::Invalid(format!("particles in box {lo:?}..{hi:?}: {e}"))
                    })?;
                    particles.extend(ps);
                }
            }
        }
        let ts = match s.time_step {
            TimeStepSpec::RayleighFraction(f) => TimeStep::RayleighFraction(f),
            TimeStepSpec::Fixed(dt) => TimeStep::Fixed(dt),
        };
        let mut b = SimulationBuilder::new(table.clone(), self.contact, self.domain)
            .gravity(Vec3::from(s.gravity))
            .time_step(ts)
            .particles(particles);
        if let Some(skin) = s.skin {
            b = b.skin(skin);
        }
        for w in &self.walls {
            b = b.wall(match w {
                WallSpec::Plane {
                    name,
                    point,
                    normal,
                    material,
                } => {
                    let n = Vec3::from(*normal);
                    if !(n.norm() > 0.0 && n.iter().all(|c| c.is_finite())) {
                        return Err(SceneError::Invalid(format!(
                            "wall '{name}': normal {normal:?} must be a non-zero vector"
                        )));
                    }
                    Wall::plane(name, Vec3::from(*point), n, mat(material)?)
                }
                WallSpec::Mesh {
                    name,
                    path,
                    material,
                    scale,
                    offset,
                    motion,
                } => {
                    let bytes = asset(path)?;
                    let raw = TriMesh::read_stl(&mut Cursor::new(bytes)).map_err(|e| {
                        SceneError::Asset {
                            path: path.clone(),
                            why: e.to_string(),
                        }
                    })?;
                    let mesh = if *scale != 1.0 || *offset != [0.0; 3] {
                        if !(scale.is_finite() && *scale > 0.0) {
                            return Err(SceneError::Invalid(format!(
                                "wall '{name}': scale {scale} must be positive"
                            )));
                        }
                        let o = Vec3::from(*offset);
                        let v = raw.vertices().iter().map(|v| v * *scale + o).collect();
                        TriMesh::new(v, raw.triangles().to_vec()).map_err(|e| {
                            SceneError::Asset {
                                path: path.clone(),
                                why: e.to_string(),
                            }
                        })?
                    } else {
                        raw
                    };
                    let kin = match motion {
                        Some(m) => {
                            m.validate()
                                .map_err(|e| SceneError::Invalid(format!("wall '{name}': {e}")))?;
                            Some(Box::new(m.clone()) as Box<dyn crate::motion::Kinematics>)
                        }
                        None => None,
                    };
                    Wall::mesh(name, mesh, mat(material)?, kin)
                }
            });
        }
        Ok(b.build()?)
    }
}

fn toml_de(text: &str) -> Result<Scene, SceneError> {
    toml::from_str(text).map_err(|e| SceneError::Invalid(format!("scene file: {e}")))
}

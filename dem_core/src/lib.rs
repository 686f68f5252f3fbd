//! `dem_core`: the discrete-element engine of harvester-twin.
//!
//! A pure library (no I/O, no async): spheres in a structure of arrays ([`particles`]),
//! contact laws composed from independent parts ([`contact`]), materials and mixing
//! ([`material`]), cell-list/Verlet neighbour search ([`neighbor`]), triangle meshes and flat
//! walls ([`mesh`], [`wall`]) moved by prescribed kinematics ([`motion`]), velocity-Verlet
//! integration with an automatic Rayleigh time step ([`simulation`], [`timestep`]), and
//! wall-load sensors. Parallel with rayon and bit-for-bit deterministic across thread counts
//! (see [`simulation`]).

pub mod bench_case;
pub mod bond;
pub mod contact;
pub mod crop;
pub mod digging;
pub mod domain;
pub mod export;
pub mod input;
pub mod material;
pub mod mesh;
pub mod motion;
pub mod neighbor;
pub mod packing;
pub mod particles;
pub mod plant;
pub mod repose;
pub mod rsm;
pub mod scene;
pub mod shapes;
pub mod shovel;
pub mod simulation;
pub mod soil_bin;
pub mod soils;
pub mod timestep;
pub mod vibration;
pub mod wall;

pub use nalgebra;

/// 3-vector of f64 used throughout.
pub type Vec3 = nalgebra::Vector3<f64>;

//! `bags`: rosbag2 bags with MCAP storage for the harvester twin, and the sim-vs-field tools
//! built on them. Pure Rust, no DDS.
//!
//! - [`writer::BagWriter`]: writes a bag directory (`metadata.yaml` + `<name>_0.mcap`, profile
//!   `ros2`, `ros2msg` schemas, `cdr` messages, QoS channel metadata, zstd chunks, all indexes)
//!   with a periodic flush that bounds crash loss to about a second.
//! - [`reader::Bag`]: opens a bag directory or `.mcap`, [`reader::BagInfo`] for `twin bag
//!   info`, message iteration and decoding of the `msgs` types.
//! - [`mod@recover`]: salvages every complete message of a truncated, killed or damaged recording
//!   into a new valid bag.
//! - [`field`]: imports field CSVs (steady-state operating points or time series) as bags.
//! - [`compare`]: field vs twin per operating point, response-surface statistics
//!   ([`stats`]), SVG plots and a Markdown report.
//!
//! Layout facts and pitfalls are in `shared/reference/mcap-rosbag2.md`.

#![warn(missing_docs)]

pub mod bench;
pub mod compare;
pub mod error;
pub mod field;
pub mod metadata;
mod plots;
pub mod qos;
pub mod reader;
pub mod recover;
mod scan;
pub mod stats;
pub mod writer;

pub use error::{BagError, Result};
pub use qos::Qos;
pub use reader::{Bag, BagInfo, BagMessage, Decoded};
pub use recover::{recover, salvage_scan, RecoverOptions, RecoveryReport, Salvage};
pub use scan::{ScanEnd, ScanStats};
pub use writer::{BagWriter, ChunkCompression, TopicId, WriterOptions, WrittenBag};

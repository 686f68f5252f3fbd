//! Sim-to-real gap diagnosis (`twin gap`, issue 8): where the twin disagrees with the field,
//! which unmodelled effect of the candidate library explains it, how far it shrinks on
//! held-out points, and what the data cannot tell apart.
//!
//! * [`field`]: steady field measurements (CSV) and their alignment with twin points.
//! * [`cache`]: the DEM run cache (`data/gap/*.json`, built by `twin gap sweep`).
//! * [`emulator`]: per-point baseline plus DEM sensitivity columns; body and measurement
//!   effects are analytic (they act after the DEM, so they are exact, not emulated).
//! * [`candidates`]: the library of effects (a plug-in point).
//! * [`diagnose`]: residual breakdown, fitting, blocked CV, selection, identifiability.
//! * [`validate`]: the withheld-effect proof suite.
//! * [`report`]: Markdown, SVG plots and JSON.

pub mod cache;
pub mod candidates;
pub mod diagnose;
pub mod emulator;
pub mod field;
pub mod linalg;
pub mod report;
pub mod validate;

/// Errors of the gap diagnosis.
#[derive(Debug, thiserror::Error)]
pub enum GapError {
    /// Unreadable or malformed field data.
    #[error("field data: {0}")]
    Field(String),
    /// Missing or inconsistent DEM run cache.
    #[error("run cache: {0}")]
    Cache(String),
    /// The design cannot support the requested analysis.
    #[error("design: {0}")]
    Design(String),
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// File concerned.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
}

/// Result alias of the gap diagnosis.
pub type Result<T> = std::result::Result<T, GapError>;

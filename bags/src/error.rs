//! The crate's error type.

use std::path::PathBuf;

use thiserror::Error;

use crate::recover::Salvage;

/// Everything that can go wrong reading, writing, recovering, importing or comparing bags.
#[derive(Debug, Error)]
pub enum BagError {
    /// A file or directory could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },

    /// The `mcap` crate refused an operation on an otherwise readable file.
    #[error("{}: MCAP error: {source}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What the crate reported.
        source: mcap::McapError,
    },

    /// The input is not an MCAP file (no magic) and not a bag directory with MCAP files.
    #[error("{}: not an MCAP file or rosbag2 bag: {detail}", path.display())]
    NotMcap {
        /// The input.
        path: PathBuf,
        /// What was found instead.
        detail: String,
    },

    /// The file ends before its summary and footer: a killed recording or a cut copy.
    #[error(
        "{}: truncated MCAP ({reason}); {salvage}. Recover the complete messages with \
         `twin bag recover {} OUT_DIR`",
        path.display(),
        path.display()
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Where and how the data ends.
        reason: String,
        /// What a recovery would keep.
        salvage: Box<Salvage>,
    },

    /// Records inside the file are damaged (bad chunk, bad record) although it has an end.
    #[error(
        "{}: corrupt MCAP ({reason}); {salvage}. Recover the intact messages with \
         `twin bag recover {} OUT_DIR`",
        path.display(),
        path.display()
    )]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// The first damage found.
        reason: String,
        /// What a recovery would keep.
        salvage: Box<Salvage>,
    },

    /// A bag directory to be written already exists and is not empty.
    #[error("{}: output exists and is not empty; choose a new directory", path.display())]
    OutputExists {
        /// The directory.
        path: PathBuf,
    },

    /// A topic was added twice with different types or QoS.
    #[error("topic {topic} already has type {existing}; cannot add it again as {new}")]
    TopicConflict {
        /// The topic.
        topic: String,
        /// Its type (and QoS) so far.
        existing: String,
        /// The type (and QoS) asked for now.
        new: String,
    },

    /// A message was written to a topic id this writer did not hand out.
    #[error("unknown topic id {0}")]
    UnknownTopic(u16),

    /// The bag was already finished; nothing more can be written.
    #[error("the bag is already finished")]
    Finished,

    /// A message could not be encoded or decoded.
    #[error("{context}: {source}")]
    Msg {
        /// Topic or type being processed.
        context: String,
        /// The codec's error.
        source: msgs::MsgError,
    },

    /// A CSV file has a bad header or value.
    #[error("{}: line {line}, column {column:?}: {reason}", path.display())]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number (0 = the whole file).
        line: u64,
        /// Column name (or the expected column when one is missing).
        column: String,
        /// What is wrong.
        reason: String,
    },

    /// Inputs of a comparison do not fit together (no common operating points, ...).
    #[error("compare: {0}")]
    Compare(String),

    /// The response-surface statistics failed.
    #[error("statistics: {0}")]
    Rsm(#[from] dem_core::rsm::RsmError),

    /// A plot could not be drawn.
    #[error("plot {}: {reason}", path.display())]
    Plot {
        /// The SVG being written.
        path: PathBuf,
        /// The backend's message.
        reason: String,
    },
}

/// Result type of this crate.
pub type Result<T> = std::result::Result<T, BagError>;

/// Attaches a path to an I/O error.
pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> BagError {
    let path = path.into();
    move |source| BagError::Io { path, source }
}

/// Attaches a path to an `mcap` error.
pub(crate) fn mcap_err(path: impl Into<PathBuf>) -> impl FnOnce(mcap::McapError) -> BagError {
    let path = path.into();
    move |source| BagError::Mcap { path, source }
}

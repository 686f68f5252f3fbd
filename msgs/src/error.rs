//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong when encoding, decoding or describing a message.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum MsgError {
    /// The payload cannot even hold the 4-byte CDR encapsulation header.
    #[error("CDR payload of {len} bytes is shorter than the 4-byte encapsulation header")]
    MissingEncapsulation {
        /// Length of the payload in bytes.
        len: usize,
    },

    /// The encapsulation header names a representation other than plain CDR (XCDR1).
    #[error(
        "unsupported CDR representation {id:02x?} ({}); expected plain CDR, 00 01 (little endian) or 00 00 (big endian)",
        representation_name(*.id)
    )]
    UnsupportedRepresentation {
        /// The two representation-identifier bytes.
        id: [u8; 2],
    },

    /// The payload ends before the message does.
    #[error("CDR payload truncated: {type_name} needs more than the {body_len} bytes after the encapsulation header")]
    Truncated {
        /// Rust type that was being decoded.
        type_name: &'static str,
        /// Bytes available after the encapsulation header.
        body_len: usize,
    },

    /// The bytes are not a valid encoding of the type (bad bool, bad UTF-8, ...).
    #[error("invalid CDR for {type_name}: {reason}")]
    Invalid {
        /// Rust type that was being decoded.
        type_name: &'static str,
        /// What the decoder found.
        reason: String,
    },

    /// More bytes follow the message than alignment padding (at most 3) explains.
    #[error("{count} bytes left over after decoding {type_name} (at most 3 bytes of padding are allowed)")]
    TrailingBytes {
        /// Rust type that was decoded.
        type_name: &'static str,
        /// Number of unused bytes.
        count: usize,
    },

    /// The value could not be encoded.
    #[error("cannot encode {type_name} as CDR: {reason}")]
    Encode {
        /// Rust type that was being encoded.
        type_name: &'static str,
        /// What the encoder reported.
        reason: String,
    },

    /// A `.msg` definition does not parse.
    #[error("{type_name}.msg line {line}: {reason}")]
    MsgSyntax {
        /// Message type whose definition failed (`pkg/Name`).
        type_name: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },

    /// A message type name is malformed or not known to the definition source.
    #[error("unknown message type {type_name:?}")]
    UnknownType {
        /// The name that was asked for.
        type_name: String,
    },

    /// Message definitions refer to each other in a cycle, or nest absurdly deep.
    #[error("message definitions nest deeper than {max_depth} levels below {type_name} (cycle?)")]
    TooDeep {
        /// Root type of the schema.
        type_name: String,
        /// The depth limit.
        max_depth: usize,
    },
}

/// Name of a DDS-XTypes representation identifier, for error messages.
fn representation_name(id: [u8; 2]) -> &'static str {
    match id {
        [0x00, 0x00] => "CDR_BE",
        [0x00, 0x01] => "CDR_LE",
        [0x00, 0x02] => "PL_CDR_BE",
        [0x00, 0x03] => "PL_CDR_LE",
        [0x00, 0x04] => "XML",
        [0x00, 0x10] => "CDR2_BE",
        [0x00, 0x11] => "CDR2_LE",
        [0x00, 0x12] => "PL_CDR2_BE",
        [0x00, 0x13] => "PL_CDR2_LE",
        [0x00, 0x14] => "D_CDR2_BE",
        [0x00, 0x15] => "D_CDR2_LE",
        _ => "not a known representation",
    }
}

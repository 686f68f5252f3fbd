//! CDR encoding as ROS 2 puts it on the wire and into bags: plain CDR (XCDR1), little endian,
//! behind the 4-byte encapsulation header `00 01 00 00`.
//!
//! The codec is `cdr-encoding`, the one RustDDS/ros2-client use, so bytes written here and by
//! the node are the same. It aligns each primitive to its size, counted from the first byte
//! after the header; strings are a u32 length that includes the NUL, the bytes, the NUL;
//! sequences a u32 count and the elements; fixed arrays the elements only.

use byteorder::{BigEndian, ByteOrder, LittleEndian};
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::MsgError;

/// Encapsulation header for plain CDR, little endian, options 0.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Encodes `msg` as a ROS 2 CDR payload: [`CDR_LE_HEADER`] followed by the little-endian body.
pub fn to_cdr<T: Serialize>(msg: &T) -> Result<Vec<u8>, MsgError> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&CDR_LE_HEADER);
    // The serializer counts alignment from its own first byte, i.e. after the header.
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut out, msg).map_err(|e| MsgError::Encode {
        type_name: std::any::type_name::<T>(),
        reason: e.to_string(),
    })?;
    Ok(out)
}

/// Decodes a ROS 2 CDR payload (with its encapsulation header) into `T`.
///
/// Accepts plain CDR in either byte order (`00 01` little, `00 00` big endian) and up to 3
/// trailing bytes: DDS implementations pad the serialized payload to a multiple of 4 (and say
/// so in the options bytes). Rejects — with an error, never a panic — a missing header, other
/// representations (parameter lists, XCDR2), truncated bodies, invalid values (bool other than
/// 0/1, strings that are not UTF-8) and longer leftovers.
pub fn from_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, MsgError> {
    if bytes.len() < 4 {
        return Err(MsgError::MissingEncapsulation { len: bytes.len() });
    }
    let body = &bytes[4..];
    match [bytes[0], bytes[1]] {
        [0x00, 0x01] => decode_body::<T, LittleEndian>(body),
        [0x00, 0x00] => decode_body::<T, BigEndian>(body),
        id => Err(MsgError::UnsupportedRepresentation { id }),
    }
}

fn decode_body<T: DeserializeOwned, BO: ByteOrder>(body: &[u8]) -> Result<T, MsgError> {
    let type_name = std::any::type_name::<T>();
    let (value, consumed) = cdr_encoding::from_bytes::<T, BO>(body).map_err(|e| match e {
        cdr_encoding::Error::Eof => MsgError::Truncated {
            type_name,
            body_len: body.len(),
        },
        other => MsgError::Invalid {
            type_name,
            reason: other.to_string(),
        },
    })?;
    let left = body.len().saturating_sub(consumed);
    if left > 3 {
        return Err(MsgError::TrailingBytes {
            type_name,
            count: left,
        });
    }
    Ok(value)
}

//! CAN frames of the harvester twin: the codec of `msgs/dbc/harvester.dbc`.
//!
//! The DBC file is the single definition of every frame; this module is a hand-written codec
//! of it, held to it by the tests in `msgs/tests/can_dbc.rs` (every signal's start bit,
//! length, byte order, sign, factor, offset and range compared with the parsed DBC) and by
//! golden vectors cross-checked with cantools in both directions
//! (`msgs/tests/data/can_golden.json`, `msgs/tests/python/can_crosscheck.py`).
//!
//! # Frames
//!
//! | message | PGN | 29-bit id (default) | sender | cycle |
//! |---|---|---|---|---|
//! | [`RearHitchStatus`] | 0xFE45 (ISO 11783-7) | 0x0CFE45F0 | twin (tractor-ECU role) | 100 ms |
//! | [`WheelBasedSpeedDist`] | 0xFE48 (ISO 11783-7) | 0x0CFE48F0 | twin (tractor-ECU role) | 100 ms |
//! | [`GroundBasedSpeedDist`] | 0xFE49 (ISO 11783-7) | 0x0CFE49F0 | twin (tractor-ECU role) | 100 ms |
//! | [`HarvesterStatus`] | 0xFF10 (Proprietary B) | 0x18FF1080 | twin (harvester ECU) | 100 ms |
//! | [`HarvesterSetpoints`] | 0xFF11 (Proprietary B) | 0x18FF1180 | twin (harvester ECU) | 100 ms |
//! | [`VibrationCommand`] | 0xFF20 (Proprietary B) | 0x18FF2081 | PLC logic | 100 ms, stale after 300 ms |
//! | [`SpeedCommand`] | 0xFF21 (Proprietary B) | 0x18FF2181 | PLC logic | 100 ms, stale after 300 ms |
//!
//! Receivers match on the PGN ([`j1939::pgn`]), not on priority or source address, as J1939
//! receivers do: a PLC at another source address is still heard. The twin's harvester-ECU
//! frames (0xFF10, 0xFF11) go out from the address it claimed (ISO 11783-5 address claim,
//! default 0x80, another dynamic address after losing a contest); the ids above are the
//! defaults. The network-management frames of the claim (Address Claimed 0xEE00, Request
//! 0xEA00, the 64-bit [`j1939::Name`]) are in [`j1939`], not in the DBC.
//!
//! # Integrity: rolling counter and checksum
//! The Proprietary B frames carry a 4-bit rolling counter (byte 6, bits 0–3: +1 per frame of
//! that message, 15 wraps to 0) and a checksum in byte 7: **CRC-8 SAE J1850** (polynomial
//! 0x1D, initial value 0xFF, final XOR 0xFF, not reflected; check value 0x4B for
//! `"123456789"`), computed over the message's PGN as 3 bytes little-endian followed by data
//! bytes 0–6 ([`crc::frame_checksum`]). Why the PGN is included: a frame copied onto the wrong
//! identifier fails the check (the "data ID" of AUTOSAR E2E profile 1, which uses the same
//! CRC). Undefined bits are sent as 1 (J1939 reserved) and are covered by the CRC.
//!
//! A receiver tracks the counter per message with [`CounterCheck`]: the same counter twice is
//! a repeated frame, a step back (more than 8 behind, modulo 16) a stale one; up to 7 frames
//! may be lost in between. After a reset (e.g. the command went stale) any counter is
//! accepted as the new start.

pub mod crc;
pub mod j1939;
mod messages;
mod signal;

pub use messages::*;
pub use signal::{MessageDef, SignalDef};

/// Why a frame was refused (decoding) or could not be built (encoding).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CanError {
    /// An 11-bit identifier: every frame of this network is a 29-bit J1939 frame.
    #[error(
        "standard (11-bit) identifier 0x{id:03X}: this network uses 29-bit J1939 identifiers only"
    )]
    StandardId {
        /// The identifier.
        id: u32,
    },
    /// A remote (RTR) frame: J1939 uses the Request PGN instead.
    #[error("remote frame 0x{id:08X}: J1939 has no remote frames")]
    Remote {
        /// The identifier.
        id: u32,
    },
    /// No message of the DBC has this PGN.
    #[error("unknown identifier 0x{id:08X} (PGN 0x{pgn:04X}): not in harvester.dbc")]
    UnknownId {
        /// The 29-bit identifier.
        id: u32,
        /// Its PGN.
        pgn: u32,
    },
    /// Wrong data length (DLC).
    #[error("{message}: {got} data bytes, expected {expected}")]
    BadLength {
        /// Message name.
        message: &'static str,
        /// DLC of the DBC.
        expected: usize,
        /// DLC received.
        got: usize,
    },
    /// The checksum does not match the data.
    #[error("{message}: checksum 0x{got:02X}, expected 0x{expected:02X} (CRC-8 SAE J1850 over PGN and bytes 0-6)")]
    BadChecksum {
        /// Message name.
        message: &'static str,
        /// Checksum computed from the data.
        expected: u8,
        /// Checksum in the frame.
        got: u8,
    },
    /// A value marked "error" or "not available" (J1939 0xFB00–0xFFFF for 16 bits).
    #[error("{signal}: raw value 0x{raw:X} means error / not available")]
    NotAvailable {
        /// Signal name.
        signal: &'static str,
        /// Raw value received.
        raw: u64,
    },
    /// The same rolling counter as the last accepted frame: a repeated frame.
    #[error("{message}: rolling counter {counter} repeated")]
    RepeatedCounter {
        /// Message name.
        message: &'static str,
        /// Counter received.
        counter: u8,
    },
    /// The rolling counter went backwards: an old, delayed or replayed frame.
    #[error("{message}: rolling counter {counter} is stale (last accepted {last})")]
    StaleCounter {
        /// Message name.
        message: &'static str,
        /// Counter received.
        counter: u8,
        /// Last accepted counter.
        last: u8,
    },
    /// A physical value outside the signal's DBC range (encoding only).
    #[error("{signal}: {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Signal name.
        signal: &'static str,
        /// The value.
        value: f64,
        /// DBC minimum.
        min: f64,
        /// DBC maximum.
        max: f64,
    },
}

/// Rolling-counter check of one message stream (see the module docs for the rule).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CounterCheck {
    last: Option<u8>,
}

impl CounterCheck {
    /// Largest forward step accepted (7 frames lost in between); larger steps are stale.
    pub const MAX_STEP: u8 = 8;

    /// Checks `counter` (4 bits) and, when accepted, makes it the last one.
    pub fn check(&mut self, message: &'static str, counter: u8) -> Result<(), CanError> {
        let counter = counter & 0x0F;
        if let Some(last) = self.last {
            let step = counter.wrapping_sub(last) & 0x0F;
            if step == 0 {
                return Err(CanError::RepeatedCounter { message, counter });
            }
            if step > Self::MAX_STEP {
                return Err(CanError::StaleCounter {
                    message,
                    counter,
                    last,
                });
            }
        }
        self.last = Some(counter);
        Ok(())
    }

    /// Forgets the last counter: the next one is accepted whatever it is.
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// The last accepted counter.
    pub fn last(&self) -> Option<u8> {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counter_rule() {
        let mut c = CounterCheck::default();
        assert!(c.check("m", 14).is_ok());
        assert!(c.check("m", 15).is_ok());
        assert!(c.check("m", 0).is_ok(), "wraps");
        assert!(matches!(
            c.check("m", 0),
            Err(CanError::RepeatedCounter { .. })
        ));
        assert!(c.check("m", 3).is_ok(), "two lost frames are fine");
        assert!(matches!(
            c.check("m", 1),
            Err(CanError::StaleCounter { .. })
        ));
        assert!(
            c.check("m", 11).is_ok(),
            "a step of 8 is the largest accepted"
        );
        assert!(matches!(
            c.check("m", 4),
            Err(CanError::StaleCounter { .. })
        ));
        c.reset();
        assert!(c.check("m", 2).is_ok());
        assert_eq!(c.last(), Some(2));
    }
}

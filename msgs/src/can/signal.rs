//! Signal and message definitions (the DBC in Rust) and Intel bit packing.

use super::{crc, CanError};

/// One signal: Intel (little-endian) byte order, unsigned, as every signal of harvester.dbc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignalDef {
    /// Name in the DBC.
    pub name: &'static str,
    /// Start bit (Intel numbering: bit 0 = LSB of byte 0).
    pub start_bit: u32,
    /// Length in bits.
    pub len: u32,
    /// Physical = raw · factor + offset.
    pub factor: f64,
    /// Offset of the physical value.
    pub offset: f64,
    /// DBC minimum (physical).
    pub min: f64,
    /// DBC maximum (physical).
    pub max: f64,
    /// Unit.
    pub unit: &'static str,
}

impl SignalDef {
    /// Largest raw value the bits hold.
    pub fn raw_max(&self) -> u64 {
        if self.len >= 64 {
            u64::MAX
        } else {
            (1u64 << self.len) - 1
        }
    }

    /// Raw value of the signal in a frame.
    pub fn extract(&self, data: &[u8; 8]) -> u64 {
        (u64::from_le_bytes(*data) >> self.start_bit) & self.raw_max()
    }

    /// Writes a raw value (masked to the signal's bits) into a frame.
    pub fn insert(&self, data: &mut [u8; 8], raw: u64) {
        let mask = self.raw_max() << self.start_bit;
        let word = (u64::from_le_bytes(*data) & !mask) | ((raw << self.start_bit) & mask);
        *data = word.to_le_bytes();
    }

    /// Physical value of a raw value.
    pub fn physical(&self, raw: u64) -> f64 {
        raw as f64 * self.factor + self.offset
    }

    /// Raw value of a physical value (rounded to the nearest step), refusing values outside
    /// the DBC range.
    pub fn raw(&self, value: f64) -> Result<u64, CanError> {
        // Half a step of tolerance, so that values read back from a frame re-encode.
        let tol = 0.5 * self.factor.abs();
        if !(value.is_finite() && value >= self.min - tol && value <= self.max + tol) {
            return Err(CanError::OutOfRange {
                signal: self.name,
                value,
                min: self.min,
                max: self.max,
            });
        }
        let r = ((value - self.offset) / self.factor).round();
        Ok((r.max(0.0) as u64).min(self.raw_max()))
    }

    /// Raw value of a physical value clamped into the DBC range first (for measured values
    /// that must still be sent when they exceed the range: they saturate).
    pub fn raw_saturating(&self, value: f64) -> u64 {
        let v = if value.is_nan() { self.min } else { value };
        self.raw(v.clamp(self.min, self.max)).unwrap_or(0)
    }

    /// Whether a raw value is a J1939 "error / not available" marker: 0xFB00–0xFFFF for
    /// 16-bit, 0xFB–0xFF for 8-bit, 0xFB00_0000.. for 32-bit, all ones for 2-bit states.
    pub fn is_not_available(&self, raw: u64) -> bool {
        match self.len {
            8 => raw >= 0xFB,
            16 => raw >= 0xFB00,
            32 => raw >= 0xFB00_0000,
            2 => raw == 3,
            _ => false,
        }
    }
}

/// One message of the DBC.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MessageDef {
    /// Name in the DBC.
    pub name: &'static str,
    /// Default 29-bit identifier (priority, PGN, source address of its sender).
    pub id: u32,
    /// Parameter group number (what receivers match on).
    pub pgn: u32,
    /// Data length, bytes.
    pub dlc: usize,
    /// Transmission cycle, ms.
    pub cycle_ms: u32,
    /// Sending node in the DBC.
    pub transmitter: &'static str,
    /// Signals, in DBC order.
    pub signals: &'static [SignalDef],
    /// Index of the rolling counter signal.
    pub counter: Option<usize>,
    /// Index of the checksum signal.
    pub checksum: Option<usize>,
}

impl MessageDef {
    /// The signal of this name.
    pub fn signal(&self, name: &str) -> Option<&'static SignalDef> {
        self.signals.iter().find(|s| s.name == name)
    }

    /// Packs raw values (one per signal, in order; counter included, checksum ignored) into a
    /// frame: undefined bits 1, checksum computed last.
    pub fn pack(&self, raws: &[u64]) -> [u8; 8] {
        let mut data = [0xFFu8; 8];
        for (s, &r) in self.signals.iter().zip(raws) {
            s.insert(&mut data, r);
        }
        if let Some(c) = self.checksum {
            let sum = crc::frame_checksum(self.pgn, &data);
            self.signals[c].insert(&mut data, u64::from(sum));
        }
        data
    }

    /// Raw values of every signal after checking length and checksum.
    pub fn unpack(&self, data: &[u8]) -> Result<Vec<u64>, CanError> {
        let frame = self.frame_bytes(data)?;
        if let Some(c) = self.checksum {
            let got = self.signals[c].extract(&frame) as u8;
            let expected = crc::frame_checksum(self.pgn, &frame);
            if got != expected {
                return Err(CanError::BadChecksum {
                    message: self.name,
                    expected,
                    got,
                });
            }
        }
        Ok(self.signals.iter().map(|s| s.extract(&frame)).collect())
    }

    /// The data as an 8-byte array, refusing any other length.
    pub fn frame_bytes(&self, data: &[u8]) -> Result<[u8; 8], CanError> {
        if data.len() != self.dlc || data.len() != 8 {
            return Err(CanError::BadLength {
                message: self.name,
                expected: self.dlc,
                got: data.len(),
            });
        }
        let mut frame = [0u8; 8];
        frame.copy_from_slice(data);
        Ok(frame)
    }
}

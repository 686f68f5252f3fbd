//! CRC-8 SAE J1850 and the frame checksum of the harvester's Proprietary B frames.

/// CRC-8 SAE J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF, not reflected.
pub fn crc8_j1850(bytes: impl IntoIterator<Item = u8>) -> u8 {
    let mut crc = 0xFFu8;
    for b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x1D
            } else {
                crc << 1
            };
        }
    }
    crc ^ 0xFF
}

/// Checksum of a frame: CRC-8 SAE J1850 over the PGN (3 bytes, little-endian) followed by
/// data bytes 0..6 (byte 7 holds the checksum).
pub fn frame_checksum(pgn: u32, data: &[u8; 8]) -> u8 {
    let p = pgn.to_le_bytes();
    crc8_j1850(p[..3].iter().chain(&data[..7]).copied())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value() {
        // The catalogued check value of CRC-8/SAE-J1850.
        assert_eq!(crc8_j1850(*b"123456789"), 0x4B);
        assert_eq!(crc8_j1850([]), 0x00);
    }
}

//! SAE J1939 / ISO 11783 29-bit identifiers: priority, PGN and source address.
//!
//! Layout: bits 28–26 priority, 25 extended data page, 24 data page, 23–16 PDU format (PF),
//! 15–8 PDU specific (PS), 7–0 source address. PF < 240 is PDU1 (PS = destination, not part of
//! the PGN); PF ≥ 240 is PDU2 (PS = group extension, part of the PGN).

/// The PGN of a 29-bit identifier.
pub fn pgn(id: u32) -> u32 {
    let pf = (id >> 16) & 0xFF;
    let dp = (id >> 24) & 0x3;
    if pf < 240 {
        (dp << 16) | (pf << 8)
    } else {
        (dp << 16) | (pf << 8) | ((id >> 8) & 0xFF)
    }
}

/// Priority (0 = highest, 7 = lowest).
pub fn priority(id: u32) -> u8 {
    ((id >> 26) & 0x7) as u8
}

/// Source address.
pub fn source_address(id: u32) -> u8 {
    (id & 0xFF) as u8
}

/// Builds a 29-bit identifier of a PDU2 (broadcast) PGN; for PDU1 PGNs `destination` goes
/// into PS, for PDU2 it is ignored.
pub fn id(priority: u8, pgn: u32, source_address: u8, destination: u8) -> u32 {
    let pf = (pgn >> 8) & 0xFF;
    let ps = if pf < 240 {
        u32::from(destination)
    } else {
        pgn & 0xFF
    };
    (u32::from(priority & 7) << 26)
        | (((pgn >> 16) & 0x3) << 24)
        | (pf << 16)
        | (ps << 8)
        | u32::from(source_address)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers() {
        // Values of the reference (cantools.j1939 agrees).
        assert_eq!(pgn(0x18FF0100), 65281);
        assert_eq!(id(3, 0xFE45, 0x00, 0xFF), 0x0CFE4500);
        assert_eq!(priority(0x0CFE45F0), 3);
        assert_eq!(source_address(0x18FF2081), 0x81);
        // PDU1: PS is the destination, not part of the PGN.
        assert_eq!(pgn(0x18EF2081), 0xEF00);
        assert_eq!(id(6, 0xEF00, 0x81, 0x20), 0x18EF2081);
    }
}

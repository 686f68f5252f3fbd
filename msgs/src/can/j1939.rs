//! SAE J1939 / ISO 11783 29-bit identifiers: priority, PGN and source address.
//!
//! Layout: bits 28–26 priority, 25 extended data page, 24 data page, 23–16 PDU format (PF),
//! 15–8 PDU specific (PS), 7–0 source address. PF < 240 is PDU1 (PS = destination, not part of
//! the PGN); PF ≥ 240 is PDU2 (PS = group extension, part of the PGN).
//!
//! Also the network-management pieces of ISO 11783-5 / J1939-81 address claiming: the
//! [`Name`], Address Claimed and Request frames (the claim procedure itself is the CAN
//! bridge's, `twin_node/src/can/address_claim.rs`).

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

/// Request PGN (PDU1, destination in PS): data = the requested PGN, 3 bytes little endian.
pub const PGN_REQUEST: u32 = 0xEA00;
/// Address Claimed / Cannot Claim PGN (PDU1, sent to the global address): data = the NAME.
pub const PGN_ADDRESS_CLAIMED: u32 = 0xEE00;
/// The global (broadcast) destination address.
pub const GLOBAL_ADDRESS: u8 = 0xFF;
/// The null address: source of Cannot Claim and of nodes without an address.
pub const NULL_ADDRESS: u8 = 0xFE;
/// Default priority of the network-management messages (J1939-81 / ISO 11783-5).
pub const NM_PRIORITY: u8 = 6;
/// Addresses that self-configurable control functions pick from (ISO 11783-5; J1939-81's
/// industry-group-independent dynamic range).
pub const DYNAMIC_ADDRESSES: std::ops::RangeInclusive<u8> = 128..=247;

/// The 64-bit ISO 11783-5 / J1939-81 NAME of a control function, field by field. Sent
/// little endian as the data of Address Claimed; on contention the numerically lower NAME
/// wins the address.
///
/// | bits | field |
/// |---|---|
/// | 0–20 | identity number (serial, unique per manufacturer) |
/// | 21–31 | manufacturer code |
/// | 32–34 | ECU instance |
/// | 35–39 | function instance |
/// | 40–47 | function |
/// | 48 | reserved (0) |
/// | 49–55 | device class (J1939: vehicle system) |
/// | 56–59 | device class instance |
/// | 60–62 | industry group (2 = agricultural and forestry equipment) |
/// | 63 | self-configurable address (arbitrary address capable) |
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Name {
    /// Identity number, 21 bits.
    pub identity_number: u32,
    /// Manufacturer code, 11 bits.
    pub manufacturer_code: u16,
    /// ECU instance, 3 bits.
    pub ecu_instance: u8,
    /// Function instance, 5 bits.
    pub function_instance: u8,
    /// Function, 8 bits (128 and up depend on industry group and device class).
    pub function: u8,
    /// Device class, 7 bits.
    pub device_class: u8,
    /// Device class instance, 4 bits.
    pub device_class_instance: u8,
    /// Industry group, 3 bits.
    pub industry_group: u8,
    /// May pick another address when it loses its own.
    pub self_configurable: bool,
}

impl Name {
    /// The 64-bit value (fields masked to their widths).
    pub fn to_u64(&self) -> u64 {
        u64::from(self.identity_number & 0x1F_FFFF)
            | u64::from(self.manufacturer_code & 0x7FF) << 21
            | u64::from(self.ecu_instance & 0x7) << 32
            | u64::from(self.function_instance & 0x1F) << 35
            | u64::from(self.function) << 40
            | u64::from(self.device_class & 0x7F) << 49
            | u64::from(self.device_class_instance & 0xF) << 56
            | u64::from(self.industry_group & 0x7) << 60
            | u64::from(self.self_configurable) << 63
    }

    /// The fields of a 64-bit NAME (the reserved bit 48 is dropped).
    pub fn from_u64(v: u64) -> Name {
        Name {
            identity_number: (v & 0x1F_FFFF) as u32,
            manufacturer_code: ((v >> 21) & 0x7FF) as u16,
            ecu_instance: ((v >> 32) & 0x7) as u8,
            function_instance: ((v >> 35) & 0x1F) as u8,
            function: ((v >> 40) & 0xFF) as u8,
            device_class: ((v >> 49) & 0x7F) as u8,
            device_class_instance: ((v >> 56) & 0xF) as u8,
            industry_group: ((v >> 60) & 0x7) as u8,
            self_configurable: v >> 63 == 1,
        }
    }
}

/// Identifier and data of an Address Claimed message for `name` from `source_address`
/// (Cannot Claim when it is [`NULL_ADDRESS`]).
pub fn address_claimed(name: u64, source_address: u8) -> (u32, [u8; 8]) {
    (
        id(
            NM_PRIORITY,
            PGN_ADDRESS_CLAIMED,
            source_address,
            GLOBAL_ADDRESS,
        ),
        name.to_le_bytes(),
    )
}

/// Identifier and data of a Request for `pgn` to `destination` (global: [`GLOBAL_ADDRESS`]).
pub fn request(pgn: u32, source_address: u8, destination: u8) -> (u32, [u8; 3]) {
    let b = pgn.to_le_bytes();
    (
        id(NM_PRIORITY, PGN_REQUEST, source_address, destination),
        [b[0], b[1], b[2]],
    )
}

/// Destination address of a PDU1 identifier (PF < 240); `None` for PDU2 (broadcast).
pub fn destination(id: u32) -> Option<u8> {
    ((id >> 16) & 0xFF < 240).then_some(((id >> 8) & 0xFF) as u8)
}

/// The PGN a Request asks for (`None` unless it has at least 3 data bytes; longer requests,
/// padded to 8 bytes by some senders, are accepted).
pub fn requested_pgn(data: &[u8]) -> Option<u32> {
    (data.len() >= 3).then(|| u32::from_le_bytes([data[0], data[1], data[2], 0]))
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

    #[test]
    fn name_fields_and_network_management_frames() {
        let n = Name {
            identity_number: 0x1_2345,
            manufacturer_code: 0x5A5,
            ecu_instance: 3,
            function_instance: 17,
            function: 128,
            device_class: 8,
            device_class_instance: 2,
            industry_group: 2,
            self_configurable: true,
        };
        let v = n.to_u64();
        assert_eq!(v, 0xA210_808B_B4A1_2345);
        assert_eq!(Name::from_u64(v), n);
        // Over-wide fields are masked, not spilled into the next one.
        let wide = Name {
            identity_number: u32::MAX,
            ..n
        };
        assert_eq!(wide.to_u64() >> 21, v >> 21);
        let (cid, data) = address_claimed(v, 0x80);
        assert_eq!(cid, 0x18EE_FF80);
        assert_eq!(u64::from_le_bytes(data), v);
        assert_eq!(pgn(cid), PGN_ADDRESS_CLAIMED);
        assert_eq!(destination(cid), Some(GLOBAL_ADDRESS));
        assert_eq!(address_claimed(v, NULL_ADDRESS).0, 0x18EE_FFFE);
        let (rid, rdata) = request(PGN_ADDRESS_CLAIMED, NULL_ADDRESS, 0x80);
        assert_eq!(rid, 0x18EA_80FE);
        assert_eq!(rdata, [0x00, 0xEE, 0x00]);
        assert_eq!(destination(rid), Some(0x80));
        assert_eq!(requested_pgn(&rdata), Some(PGN_ADDRESS_CLAIMED));
        assert_eq!(requested_pgn(&[0, 0xEE]), None);
        assert_eq!(destination(0x18FF_1080), None);
    }
}

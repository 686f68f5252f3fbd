//! ISO 11783-5 (J1939-81) address claim of the twin's control function (the harvester ECU):
//! which source address its frames may use, and when it may send at all. Pure logic, driven
//! by the bridge with a monotonic wall clock (the bus lives in wall time, whatever the
//! simulation's time scale).
//!
//! # Procedure
//! - **Claim** ([`AddressClaimer::start`], on connection and on every reconnection): send
//!   Address Claimed (PGN 0xEE00 to the global address, data = the 64-bit [`Name`]) from the
//!   address to claim, then hold every other frame back for [`HOLD_OFF_S`] (250 ms): an ECU
//!   with a lower NAME has that long to contest the address.
//! - **Contest**: an Address Claimed from another node for the same address: the numerically
//!   lower NAME wins. Winning: send Address Claimed again (the loser hears who keeps it).
//!   Losing (an identical NAME counts as losing: it can only be a misconfigured twin):
//!   - self-configurable NAME (bit 63): take the next free address of the dynamic range
//!     128–247 after the lost one (wrapping), claim it and hold back for 250 ms again;
//!   - otherwise, or with no free address left: send Cannot Claim (Address Claimed from the
//!     null address 0xFE) and send nothing else until the next reconnection.
//! - **Request** (PGN 0xEA00) for PGN 0xEE00, to the global address or to ours: answer with
//!   Address Claimed (Cannot Claim when the address was lost). The pseudo-random 0–153 ms
//!   delay that J1939-81 asks of Cannot Claim answers is not applied.
//! - **Free addresses**: those no other node has claimed *or been heard sending from*: a PLC
//!   that never claims (as `plc_controller` at 0x81) still owns the address it sends from.
//!   The address of the twin's tractor-ECU role (0xF0, the ISO 11783-7 frames) is never
//!   picked. What was heard is forgotten on reconnection (the network may have changed).

use msgs::can::j1939::{self, Name};
use serde::Serialize;
use std::collections::BTreeMap;

/// Frames held back after an Address Claimed, s (ISO 11783-5: 250 ms).
pub const HOLD_OFF_S: f64 = 0.25;

/// The twin's default NAME (override it with `twin run --can-name`).
///
/// - identity number 1;
/// - manufacturer code 0: a placeholder, the code the SAE/ISO list keeps reserved, assigned
///   to no manufacturer; a product needs its own code;
/// - ECU instance 0, function instance 0;
/// - function 128: the first of the device-class-specific (implement) function codes of
///   ISO 11783-1, a placeholder for the code of the implement's actual function;
/// - device class 8, root harvesters (7 is the general harvesters class), instance 0 (class
///   numbers as the ISO 11783-1 data dictionary lists them for industry group 2; check them
///   against a licensed copy);
/// - industry group 2, agricultural and forestry equipment;
/// - self-configurable: it moves to a free dynamic address when it loses its own.
pub fn default_name() -> Name {
    Name {
        identity_number: 1,
        manufacturer_code: 0,
        ecu_instance: 0,
        function_instance: 0,
        function: 128,
        device_class: 8,
        device_class_instance: 0,
        industry_group: 2,
        self_configurable: true,
    }
}

/// Where the claim stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClaimState {
    /// Not on a bus (before the first connection, or after losing it).
    Idle,
    /// Address Claimed sent; other frames held back until the hold-off ends.
    Claiming,
    /// The address is ours: frames may be sent from it.
    Claimed,
    /// The address was lost and no other could be claimed: nothing is sent.
    CannotClaim,
}

impl ClaimState {
    /// The name diagnostics show.
    pub fn as_str(self) -> &'static str {
        match self {
            ClaimState::Idle => "idle",
            ClaimState::Claiming => "claiming",
            ClaimState::Claimed => "claimed",
            ClaimState::CannotClaim => "cannot_claim",
        }
    }

    /// The code stored in the lock-free counters (see [`ClaimState::from_code`]).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The state of a [`ClaimState::code`].
    pub fn from_code(c: u8) -> ClaimState {
        match c {
            1 => ClaimState::Claiming,
            2 => ClaimState::Claimed,
            3 => ClaimState::CannotClaim,
            _ => ClaimState::Idle,
        }
    }
}

/// Something the claim did that the bridge counts and logs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClaimEvent {
    /// A rival with a higher NAME claimed our address; we kept it.
    Defended {
        /// The address.
        address: u8,
        /// The rival's NAME.
        rival: u64,
    },
    /// A rival with a lower NAME took our address; we claimed another.
    Moved {
        /// The lost address.
        from: u8,
        /// The new one (held back for 250 ms).
        to: u8,
        /// The rival's NAME.
        rival: u64,
    },
    /// We lost our address and sent Cannot Claim; nothing more is sent.
    CannotClaim {
        /// The lost address.
        address: u8,
        /// The rival's NAME.
        rival: u64,
        /// Whether our NAME is self-configurable (then the dynamic range was full).
        self_configurable: bool,
    },
    /// A Request for Address Claimed was answered.
    RequestAnswered,
}

/// What a received frame meant to the claim.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClaimOutput {
    /// A network-management frame (Address Claimed or Request for it): not application data.
    pub network_management: bool,
    /// Frames to send now.
    pub frames: Vec<(u32, [u8; 8])>,
    /// What happened, if anything worth counting.
    pub event: Option<ClaimEvent>,
}

/// The address-claim state machine of one control function.
#[derive(Clone, Debug)]
pub struct AddressClaimer {
    name: u64,
    address: u8,
    /// Never picked when moving (addresses of the twin's other roles).
    reserved: Vec<u8>,
    state: ClaimState,
    /// When the current claim was sent (wall seconds of the caller's clock).
    since_s: f64,
    /// Addresses in use by others: their NAME when they claimed, `None` when only heard.
    taken: BTreeMap<u8, Option<u64>>,
}

impl AddressClaimer {
    /// A claimer for `name` that starts with `address`.
    pub fn new(name: u64, address: u8, reserved: &[u8]) -> Self {
        Self {
            name,
            address,
            reserved: reserved.to_vec(),
            state: ClaimState::Idle,
            since_s: 0.0,
            taken: BTreeMap::new(),
        }
    }

    /// The NAME.
    pub fn name(&self) -> u64 {
        self.name
    }

    /// The address claimed, being claimed, or last lost.
    pub fn address(&self) -> u8 {
        self.address
    }

    /// The state at `now_s` (the hold-off ends by itself).
    pub fn state(&mut self, now_s: f64) -> ClaimState {
        if self.state == ClaimState::Claiming && now_s - self.since_s >= HOLD_OFF_S - 1e-9 {
            self.state = ClaimState::Claimed;
        }
        self.state
    }

    /// Whether frames other than network management may be sent at `now_s`.
    pub fn may_send(&mut self, now_s: f64) -> bool {
        self.state(now_s) == ClaimState::Claimed
    }

    fn self_configurable(&self) -> bool {
        self.name >> 63 == 1
    }

    fn claim_frame(&self) -> (u32, [u8; 8]) {
        j1939::address_claimed(self.name, self.address)
    }

    /// (Re)starts the claim on a (re)connected bus: the Address Claimed frame to send.
    pub fn start(&mut self, now_s: f64) -> (u32, [u8; 8]) {
        self.taken.clear();
        self.state = ClaimState::Claiming;
        self.since_s = now_s;
        self.claim_frame()
    }

    /// The bus is gone: nothing may be sent until [`AddressClaimer::start`].
    pub fn stop(&mut self) {
        self.state = ClaimState::Idle;
    }

    /// The next free dynamic address after the current one, wrapping within the range.
    fn next_free(&self) -> Option<u8> {
        let (lo, hi) = (
            *j1939::DYNAMIC_ADDRESSES.start(),
            *j1939::DYNAMIC_ADDRESSES.end(),
        );
        let n = u16::from(hi - lo) + 1;
        let first = if j1939::DYNAMIC_ADDRESSES.contains(&self.address) {
            u16::from(self.address - lo) + 1
        } else {
            0
        };
        (0..n).map(|k| lo + ((first + k) % n) as u8).find(|a| {
            *a != self.address && !self.taken.contains_key(a) && !self.reserved.contains(a)
        })
    }

    /// Handles a received 29-bit data frame; every frame's source address is noted as taken.
    pub fn on_frame(&mut self, id: u32, data: &[u8], now_s: f64) -> ClaimOutput {
        let sa = j1939::source_address(id);
        let pgn = j1939::pgn(id);
        let active = matches!(
            self.state(now_s),
            ClaimState::Claiming | ClaimState::Claimed
        );
        let mut out = ClaimOutput::default();
        if pgn == j1939::PGN_ADDRESS_CLAIMED && data.len() == 8 {
            out.network_management = true;
            if sa == j1939::NULL_ADDRESS || sa == j1939::GLOBAL_ADDRESS {
                // Someone else's Cannot Claim: it holds no address.
                return out;
            }
            let rival = u64::from_le_bytes(data.try_into().expect("8 bytes"));
            self.taken.insert(sa, Some(rival));
            if !active || sa != self.address {
                return out;
            }
            if self.name < rival {
                out.frames.push(self.claim_frame());
                out.event = Some(ClaimEvent::Defended { address: sa, rival });
                return out;
            }
            let lost = self.address;
            match self.self_configurable().then(|| self.next_free()).flatten() {
                Some(to) => {
                    self.address = to;
                    self.state = ClaimState::Claiming;
                    self.since_s = now_s;
                    out.frames.push(self.claim_frame());
                    out.event = Some(ClaimEvent::Moved {
                        from: lost,
                        to,
                        rival,
                    });
                }
                None => {
                    self.state = ClaimState::CannotClaim;
                    out.frames
                        .push(j1939::address_claimed(self.name, j1939::NULL_ADDRESS));
                    out.event = Some(ClaimEvent::CannotClaim {
                        address: lost,
                        rival,
                        self_configurable: self.self_configurable(),
                    });
                }
            }
            return out;
        }
        if pgn == j1939::PGN_REQUEST && j1939::requested_pgn(data).is_some() {
            out.network_management = true;
            if j1939::requested_pgn(data) != Some(j1939::PGN_ADDRESS_CLAIMED) {
                return out;
            }
            let to = j1939::destination(id).unwrap_or(j1939::GLOBAL_ADDRESS);
            let frame = match self.state {
                ClaimState::Claiming | ClaimState::Claimed
                    if to == j1939::GLOBAL_ADDRESS || to == self.address =>
                {
                    Some(self.claim_frame())
                }
                ClaimState::CannotClaim if to == j1939::GLOBAL_ADDRESS => {
                    Some(j1939::address_claimed(self.name, j1939::NULL_ADDRESS))
                }
                _ => None,
            };
            if let Some(f) = frame {
                out.frames.push(f);
                out.event = Some(ClaimEvent::RequestAnswered);
            }
            return out;
        }
        if sa != j1939::NULL_ADDRESS && sa != j1939::GLOBAL_ADDRESS {
            self.taken.entry(sa).or_insert(None);
        }
        out
    }
}

/// Parses a `--can-address`: a J1939 source address, decimal or `0x` hex, that may be
/// claimed (0x00–0xFD; 0xFE is the null and 0xFF the global address) and is not the
/// tractor-ECU role's `reserved` address.
pub fn parse_address(s: &str, reserved: u8) -> Result<u8, String> {
    let t = s.trim();
    let v = match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(h) => u32::from_str_radix(h, 16),
        None => t.parse::<u32>(),
    }
    .map_err(|_| format!("CAN address '{s}' is not a number (decimal, or hex as 0x80)"))?;
    if v > 0xFD {
        return Err(format!(
            "CAN address '{s}' is out of range: a source address is 0x00-0xFD (0xFE is the null, 0xFF the global address); the dynamic range is 0x80-0xF7"
        ));
    }
    if v == u32::from(reserved) {
        return Err(format!(
            "CAN address '{s}' is the address of the twin's tractor-ECU role (the ISO 11783-7 frames); pick another, e.g. 0x80"
        ));
    }
    Ok(v as u8)
}

/// Parses a `--can-name`: 16 hex digits (an optional `0x` prefix), the 64-bit NAME.
pub fn parse_name(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let h = t
        .strip_prefix("0x")
        .or_else(|| t.strip_prefix("0X"))
        .unwrap_or(t)
        .replace('_', "");
    if h.is_empty() || h.len() > 16 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(format!(
            "CAN NAME '{s}' must be up to 16 hex digits, e.g. 0x{:016X} (the default; bit 63 = self-configurable)",
            default_name().to_u64()
        ));
    }
    u64::from_str_radix(&h, 16).map_err(|e| format!("CAN NAME '{s}': {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::can::j1939::{address_claimed, request, PGN_ADDRESS_CLAIMED};

    const TRACTOR: u8 = 0xF0;

    fn twin() -> AddressClaimer {
        AddressClaimer::new(default_name().to_u64(), 0x80, &[TRACTOR])
    }

    #[test]
    fn default_name_fields() {
        let n = default_name().to_u64();
        assert_eq!(n, 0xA010_8000_0000_0001);
        assert_eq!(n >> 60 & 7, 2, "industry group 2: agricultural");
        assert_eq!(n >> 63, 1, "self-configurable");
    }

    #[test]
    fn claim_then_hold_off_250_ms() {
        let mut c = twin();
        assert!(!c.may_send(0.0), "nothing before the first claim");
        let (id, data) = c.start(10.0);
        assert_eq!(id, 0x18EE_FF80);
        assert_eq!(u64::from_le_bytes(data), c.name());
        assert_eq!(c.state(10.0), ClaimState::Claiming);
        assert!(!c.may_send(10.249));
        assert!(c.may_send(10.25));
        assert_eq!(c.state(11.0), ClaimState::Claimed);
        // Bus lost: silent until the next claim, which holds back again.
        c.stop();
        assert!(!c.may_send(12.0));
        c.start(12.0);
        assert!(!c.may_send(12.1) && c.may_send(12.3));
    }

    #[test]
    fn a_higher_name_loses_to_us() {
        let mut c = twin();
        c.start(0.0);
        let (id, data) = address_claimed(u64::MAX, 0x80);
        let out = c.on_frame(id, &data, 1.0);
        assert!(out.network_management);
        assert_eq!(out.frames, vec![address_claimed(c.name(), 0x80)]);
        assert_eq!(
            out.event,
            Some(ClaimEvent::Defended {
                address: 0x80,
                rival: u64::MAX
            })
        );
        assert_eq!(c.address(), 0x80);
        assert!(c.may_send(1.0), "defending does not restart the hold-off");
    }

    #[test]
    fn a_lower_name_moves_us_to_the_next_free_address() {
        let mut c = twin();
        c.start(0.0);
        // 0x81 is heard (a PLC that never claims), 0x82 claimed by another node.
        let out = c.on_frame(0x18FF_2081, &[0; 8], 0.5);
        assert_eq!(out, ClaimOutput::default());
        let (id, data) = address_claimed(0x10, 0x82);
        assert!(c.on_frame(id, &data, 0.6).frames.is_empty());
        let (id, data) = address_claimed(1, 0x80);
        let out = c.on_frame(id, &data, 1.0);
        assert_eq!(
            out.event,
            Some(ClaimEvent::Moved {
                from: 0x80,
                to: 0x83,
                rival: 1
            })
        );
        assert_eq!(out.frames, vec![address_claimed(c.name(), 0x83)]);
        assert_eq!(c.address(), 0x83);
        assert!(!c.may_send(1.2), "the new claim holds back again");
        assert!(c.may_send(1.25));
        // A contest for the old address is no longer ours.
        let (id, data) = address_claimed(0, 0x80);
        assert!(c.on_frame(id, &data, 2.0).frames.is_empty());
    }

    #[test]
    fn moving_wraps_in_the_dynamic_range_and_skips_the_tractor_role() {
        let mut c = AddressClaimer::new(default_name().to_u64(), 0xEF, &[TRACTOR]);
        c.start(0.0);
        for a in 0xF1..=0xF7u8 {
            let (id, data) = address_claimed(5, a);
            c.on_frame(id, &data, 0.1);
        }
        let (id, data) = address_claimed(1, 0xEF);
        let out = c.on_frame(id, &data, 0.2);
        assert_eq!(c.address(), 128, "{out:?}");
        // An address outside the range moves into it.
        let mut c = AddressClaimer::new(default_name().to_u64(), 0x20, &[]);
        c.start(0.0);
        let (id, data) = address_claimed(1, 0x20);
        c.on_frame(id, &data, 0.1);
        assert_eq!(c.address(), 128);
    }

    #[test]
    fn not_self_configurable_sends_cannot_claim_and_stops() {
        let name = Name {
            self_configurable: false,
            ..default_name()
        }
        .to_u64();
        let mut c = AddressClaimer::new(name, 0x80, &[]);
        c.start(0.0);
        let (id, data) = address_claimed(1, 0x80);
        let out = c.on_frame(id, &data, 1.0);
        assert_eq!(out.frames, vec![address_claimed(name, 0xFE)]);
        assert_eq!(
            out.event,
            Some(ClaimEvent::CannotClaim {
                address: 0x80,
                rival: 1,
                self_configurable: false
            })
        );
        assert_eq!(c.state(5.0), ClaimState::CannotClaim);
        assert!(!c.may_send(5.0));
        // Asked globally, it says it cannot claim; asked at the lost address, nothing.
        let (rid, rdata) = request(PGN_ADDRESS_CLAIMED, 0xFE, 0xFF);
        assert_eq!(
            c.on_frame(rid, &rdata, 6.0).frames,
            vec![address_claimed(name, 0xFE)]
        );
        let (rid, rdata) = request(PGN_ADDRESS_CLAIMED, 0xFE, 0x80);
        assert!(c.on_frame(rid, &rdata, 6.0).frames.is_empty());
        // A reconnection claims again.
        c.start(7.0);
        assert!(c.may_send(7.3));
    }

    #[test]
    fn a_full_dynamic_range_means_cannot_claim() {
        let mut c = twin();
        c.start(0.0);
        for a in 128..=247u8 {
            c.on_frame(0x18FF_0000 | u32::from(a), &[0; 8], 0.1);
        }
        let (id, data) = address_claimed(1, 0x80);
        let out = c.on_frame(id, &data, 0.2);
        assert!(matches!(
            out.event,
            Some(ClaimEvent::CannotClaim {
                self_configurable: true,
                ..
            })
        ));
        assert_eq!(c.state(1.0), ClaimState::CannotClaim);
    }

    #[test]
    fn requests_for_address_claimed_are_answered() {
        let mut c = twin();
        let (rid, rdata) = request(PGN_ADDRESS_CLAIMED, 0xFE, 0xFF);
        assert!(
            c.on_frame(rid, &rdata, 0.0).frames.is_empty(),
            "not on a bus yet"
        );
        c.start(0.0);
        let claim = address_claimed(c.name(), 0x80);
        // Global, or to our address (even during the hold-off); padded to 8 bytes too.
        for (to, data) in [
            (0xFF, &rdata[..]),
            (0x80, &[0, 0xEE, 0, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF][..]),
        ] {
            let (id, _) = request(PGN_ADDRESS_CLAIMED, 0x25, to);
            let out = c.on_frame(id, data, 0.1);
            assert!(out.network_management);
            assert_eq!(out.frames, vec![claim]);
            assert_eq!(out.event, Some(ClaimEvent::RequestAnswered));
        }
        // To another node, or for another PGN: not ours to answer.
        let (id, data) = request(PGN_ADDRESS_CLAIMED, 0x25, 0x90);
        assert!(c.on_frame(id, &data, 0.2).frames.is_empty());
        let (id, data) = request(0xFE45, 0x25, 0xFF);
        let out = c.on_frame(id, &data, 0.2);
        assert!(out.network_management && out.frames.is_empty());
        assert!(c.may_send(0.3), "answering does not restart the hold-off");
    }

    #[test]
    fn state_codes_round_trip() {
        for s in [
            ClaimState::Idle,
            ClaimState::Claiming,
            ClaimState::Claimed,
            ClaimState::CannotClaim,
        ] {
            assert_eq!(ClaimState::from_code(s.code()), s);
        }
    }

    #[test]
    fn addresses_and_names_parse_or_say_why_not() {
        assert_eq!(parse_address("0x80", TRACTOR), Ok(0x80));
        assert_eq!(parse_address("129", TRACTOR), Ok(0x81));
        assert_eq!(parse_address("0xFD", TRACTOR), Ok(0xFD));
        for bad in ["0xFE", "255", "300", "-1", "x", ""] {
            assert!(parse_address(bad, TRACTOR).is_err(), "{bad}");
        }
        assert!(parse_address("0xF0", TRACTOR)
            .unwrap_err()
            .contains("tractor-ECU role"));
        assert_eq!(
            parse_name("0xA010800000000001"),
            Ok(default_name().to_u64())
        );
        assert_eq!(
            parse_name("a010_8000_0000_0001"),
            Ok(default_name().to_u64())
        );
        assert_eq!(parse_name("1"), Ok(1));
        for bad in ["", "0x", "0x1FFFFFFFFFFFFFFFF", "xyz"] {
            assert!(parse_name(bad).is_err(), "{bad}");
        }
    }
}

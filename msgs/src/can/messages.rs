//! The messages of harvester.dbc: definitions and typed views.

use super::signal::{MessageDef, SignalDef};
use super::{j1939, CanError};

macro_rules! sig {
    ($name:literal, $start:literal, $len:literal, $factor:expr, $offset:expr, $min:expr, $max:expr, $unit:literal) => {
        SignalDef {
            name: $name,
            start_bit: $start,
            len: $len,
            factor: $factor,
            offset: $offset,
            min: $min,
            max: $max,
            unit: $unit,
        }
    };
}

/// ISO 11783-7 rear hitch status (PGN 0xFE45).
pub const REAR_HITCH_STATUS: MessageDef = MessageDef {
    name: "RearHitchStatus",
    id: 0x0CFE_45F0,
    pgn: 0xFE45,
    dlc: 8,
    cycle_ms: 100,
    transmitter: "TWIN",
    signals: &[
        sig!("RearHitchPosition", 0, 8, 0.4, 0.0, 0.0, 100.0, "%"),
        sig!("RearHitchLimitStatus", 11, 3, 1.0, 0.0, 0.0, 7.0, ""),
        sig!("RearHitchInWork", 14, 2, 1.0, 0.0, 0.0, 3.0, ""),
        sig!(
            "RearNominalLowerLinkForce",
            16,
            8,
            0.8,
            -100.0,
            -100.0,
            100.0,
            "%"
        ),
        sig!(
            "RearDraft",
            24,
            16,
            10.0,
            -320000.0,
            -320000.0,
            322550.0,
            "N"
        ),
    ],
    counter: None,
    checksum: None,
};

/// ISO 11783-7 wheel-based speed and distance (PGN 0xFE48).
pub const WHEEL_BASED_SPEED_DIST: MessageDef = MessageDef {
    name: "WheelBasedSpeedDist",
    id: 0x0CFE_48F0,
    pgn: 0xFE48,
    dlc: 8,
    cycle_ms: 100,
    transmitter: "TWIN",
    signals: &[
        sig!(
            "WheelBasedMachineSpeed",
            0,
            16,
            0.001,
            0.0,
            0.0,
            64.255,
            "m/s"
        ),
        sig!(
            "WheelBasedMachineDistance",
            16,
            32,
            0.001,
            0.0,
            0.0,
            4211081.215,
            "m"
        ),
        sig!("MaxTimeOfTractorPower", 48, 8, 1.0, 0.0, 0.0, 250.0, "min"),
        sig!("WheelBasedDirection", 56, 2, 1.0, 0.0, 0.0, 3.0, ""),
        sig!("KeySwitchState", 58, 2, 1.0, 0.0, 0.0, 3.0, ""),
        sig!("ImplementStartStopOps", 60, 2, 1.0, 0.0, 0.0, 3.0, ""),
        sig!("OperatorDirectionReversed", 62, 2, 1.0, 0.0, 0.0, 3.0, ""),
    ],
    counter: None,
    checksum: None,
};

/// ISO 11783-7 ground-based speed and distance (PGN 0xFE49).
pub const GROUND_BASED_SPEED_DIST: MessageDef = MessageDef {
    name: "GroundBasedSpeedDist",
    id: 0x0CFE_49F0,
    pgn: 0xFE49,
    dlc: 8,
    cycle_ms: 100,
    transmitter: "TWIN",
    signals: &[
        sig!(
            "GroundBasedMachineSpeed",
            0,
            16,
            0.001,
            0.0,
            0.0,
            64.255,
            "m/s"
        ),
        sig!(
            "GroundBasedMachineDistance",
            16,
            32,
            0.001,
            0.0,
            0.0,
            4211081.215,
            "m"
        ),
        sig!("GroundBasedDirection", 56, 2, 1.0, 0.0, 0.0, 3.0, ""),
    ],
    counter: None,
    checksum: None,
};

/// Harvester status (Proprietary B 0xFF10).
pub const HARVESTER_STATUS: MessageDef = MessageDef {
    name: "HarvesterStatus",
    id: 0x18FF_1080,
    pgn: 0xFF10,
    dlc: 8,
    cycle_ms: 100,
    transmitter: "TWIN",
    signals: &[
        sig!("Draught", 0, 16, 2.0, -64000.0, -64000.0, 64510.0, "N"),
        sig!("VibrationFrequency", 16, 12, 0.01, 0.0, 0.0, 40.0, "Hz"),
        sig!("ForwardSpeed", 28, 10, 0.01, 0.0, 0.0, 10.0, "km/h"),
        sig!("DiggingDepth", 38, 10, 0.001, 0.0, 0.0, 1.0, "m"),
        sig!("StatusCounter", 48, 4, 1.0, 0.0, 0.0, 15.0, ""),
        sig!("VibrationState", 52, 2, 1.0, 0.0, 0.0, 3.0, ""),
        sig!("StatusChecksum", 56, 8, 1.0, 0.0, 0.0, 255.0, ""),
    ],
    counter: Some(4),
    checksum: Some(6),
};

/// Setpoints held by the twin's PLC (Proprietary B 0xFF11).
pub const HARVESTER_SETPOINTS: MessageDef = MessageDef {
    name: "HarvesterSetpoints",
    id: 0x18FF_1180,
    pgn: 0xFF11,
    dlc: 8,
    cycle_ms: 100,
    transmitter: "TWIN",
    signals: &[
        sig!("VibrationAmplitude", 0, 16, 0.01, 0.0, 0.0, 100.0, "mm"),
        sig!("FrequencySetpoint", 16, 12, 0.01, 0.0, 0.0, 40.0, "Hz"),
        sig!("SpeedSetpoint", 28, 10, 0.01, 0.0, 0.0, 10.0, "km/h"),
        sig!("CommandFallback", 38, 1, 1.0, 0.0, 0.0, 1.0, ""),
        sig!("SetpointSource", 39, 3, 1.0, 0.0, 0.0, 7.0, ""),
        sig!("SetpointsCounter", 48, 4, 1.0, 0.0, 0.0, 15.0, ""),
        sig!("SetpointsChecksum", 56, 8, 1.0, 0.0, 0.0, 255.0, ""),
    ],
    counter: Some(5),
    checksum: Some(6),
};

/// Vibration frequency command (Proprietary B 0xFF20).
pub const VIBRATION_COMMAND: MessageDef = MessageDef {
    name: "VibrationCommand",
    id: 0x18FF_2081,
    pgn: 0xFF20,
    dlc: 8,
    cycle_ms: 100,
    transmitter: "PLC",
    signals: &[
        sig!(
            "VibrationFrequencyCommand",
            0,
            16,
            0.01,
            0.0,
            0.0,
            20.0,
            "Hz"
        ),
        sig!("VibrationCommandCounter", 48, 4, 1.0, 0.0, 0.0, 15.0, ""),
        sig!("VibrationCommandChecksum", 56, 8, 1.0, 0.0, 0.0, 255.0, ""),
    ],
    counter: Some(1),
    checksum: Some(2),
};

/// Forward speed command (Proprietary B 0xFF21).
pub const SPEED_COMMAND: MessageDef = MessageDef {
    name: "SpeedCommand",
    id: 0x18FF_2181,
    pgn: 0xFF21,
    dlc: 8,
    cycle_ms: 100,
    transmitter: "PLC",
    signals: &[
        sig!("SpeedCommandValue", 0, 16, 0.001, 0.0, 0.0, 8.0, "km/h"),
        sig!("SpeedCommandCounter", 48, 4, 1.0, 0.0, 0.0, 15.0, ""),
        sig!("SpeedCommandChecksum", 56, 8, 1.0, 0.0, 0.0, 255.0, ""),
    ],
    counter: Some(1),
    checksum: Some(2),
};

/// Every message of harvester.dbc.
pub const MESSAGES: [&MessageDef; 7] = [
    &REAR_HITCH_STATUS,
    &WHEEL_BASED_SPEED_DIST,
    &GROUND_BASED_SPEED_DIST,
    &HARVESTER_STATUS,
    &HARVESTER_SETPOINTS,
    &VIBRATION_COMMAND,
    &SPEED_COMMAND,
];

/// The message of a 29-bit identifier, matched on its PGN.
pub fn message_by_id(id: u32) -> Option<&'static MessageDef> {
    let pgn = j1939::pgn(id);
    MESSAGES.iter().copied().find(|m| m.pgn == pgn)
}

/// Raw value of a 2-bit J1939 state.
fn state2(raw: u64) -> u8 {
    (raw & 3) as u8
}

/// Physical value, `None` for the J1939 error / not-available markers.
fn opt(s: &SignalDef, raw: u64) -> Option<f64> {
    (!s.is_not_available(raw)).then(|| s.physical(raw))
}

/// Raw value of an optional physical value (`None` → all ones = not available).
fn raw_opt(s: &SignalDef, v: Option<f64>) -> u64 {
    v.map_or(s.raw_max(), |v| s.raw_saturating(v))
}

/// ISO 11783-7 rear hitch status.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RearHitchStatus {
    /// Hitch position, % (`None` = not available).
    pub position_pct: Option<f64>,
    /// Position limit status (3 bits, 7 = not available).
    pub limit_status: u8,
    /// In-work indication: 0 not in work, 1 in work, 2 error, 3 not available.
    pub in_work: u8,
    /// Nominal lower-link force, % (`None` = not available).
    pub lower_link_force_pct: Option<f64>,
    /// Draft force at the lower links, N (`None` = not available). Saturates at the range.
    pub draft_n: Option<f64>,
}

impl RearHitchStatus {
    /// The frame data.
    pub fn encode(&self) -> [u8; 8] {
        let s = REAR_HITCH_STATUS.signals;
        REAR_HITCH_STATUS.pack(&[
            raw_opt(&s[0], self.position_pct),
            u64::from(self.limit_status & 7),
            u64::from(self.in_work & 3),
            raw_opt(&s[3], self.lower_link_force_pct),
            raw_opt(&s[4], self.draft_n),
        ])
    }

    /// Decodes frame data.
    pub fn decode(data: &[u8]) -> Result<Self, CanError> {
        let r = REAR_HITCH_STATUS.unpack(data)?;
        let s = REAR_HITCH_STATUS.signals;
        Ok(Self {
            position_pct: opt(&s[0], r[0]),
            limit_status: r[1] as u8,
            in_work: state2(r[2]),
            lower_link_force_pct: opt(&s[3], r[3]),
            draft_n: opt(&s[4], r[4]),
        })
    }
}

/// ISO 11783-7 wheel-based speed and distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelBasedSpeedDist {
    /// Speed, m/s (`None` = not available).
    pub speed_mps: Option<f64>,
    /// Distance travelled, m (`None` = not available); wraps as a 32-bit counter of mm.
    pub distance_m: Option<f64>,
    /// Maximum time of tractor power, min (`None` = not available).
    pub max_time_of_power_min: Option<f64>,
    /// Direction: 0 reverse, 1 forward, 2 error, 3 not available.
    pub direction: u8,
    /// Key switch state (2 bits, 3 = not available).
    pub key_switch: u8,
    /// Implement start/stop operations (2 bits, 3 = not available).
    pub start_stop: u8,
    /// Operator direction reversed (2 bits, 3 = not available).
    pub operator_reversed: u8,
}

/// Raw distance: a 32-bit counter of mm that wraps below the not-available markers.
fn distance_raw(s: &SignalDef, d: Option<f64>) -> u64 {
    match d {
        None => s.raw_max(),
        Some(d) if d.is_finite() && d >= 0.0 => ((d / s.factor).round() as u64) % 0xFB00_0000,
        Some(_) => 0,
    }
}

impl WheelBasedSpeedDist {
    /// The frame data.
    pub fn encode(&self) -> [u8; 8] {
        let s = WHEEL_BASED_SPEED_DIST.signals;
        WHEEL_BASED_SPEED_DIST.pack(&[
            raw_opt(&s[0], self.speed_mps),
            distance_raw(&s[1], self.distance_m),
            raw_opt(&s[2], self.max_time_of_power_min),
            u64::from(self.direction & 3),
            u64::from(self.key_switch & 3),
            u64::from(self.start_stop & 3),
            u64::from(self.operator_reversed & 3),
        ])
    }

    /// Decodes frame data.
    pub fn decode(data: &[u8]) -> Result<Self, CanError> {
        let r = WHEEL_BASED_SPEED_DIST.unpack(data)?;
        let s = WHEEL_BASED_SPEED_DIST.signals;
        Ok(Self {
            speed_mps: opt(&s[0], r[0]),
            distance_m: opt(&s[1], r[1]),
            max_time_of_power_min: opt(&s[2], r[2]),
            direction: state2(r[3]),
            key_switch: state2(r[4]),
            start_stop: state2(r[5]),
            operator_reversed: state2(r[6]),
        })
    }
}

/// ISO 11783-7 ground-based speed and distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundBasedSpeedDist {
    /// Speed, m/s (`None` = not available).
    pub speed_mps: Option<f64>,
    /// Distance travelled, m (`None` = not available).
    pub distance_m: Option<f64>,
    /// Direction: 0 reverse, 1 forward, 2 error, 3 not available.
    pub direction: u8,
}

impl GroundBasedSpeedDist {
    /// The frame data.
    pub fn encode(&self) -> [u8; 8] {
        let s = GROUND_BASED_SPEED_DIST.signals;
        GROUND_BASED_SPEED_DIST.pack(&[
            raw_opt(&s[0], self.speed_mps),
            distance_raw(&s[1], self.distance_m),
            u64::from(self.direction & 3),
        ])
    }

    /// Decodes frame data.
    pub fn decode(data: &[u8]) -> Result<Self, CanError> {
        let r = GROUND_BASED_SPEED_DIST.unpack(data)?;
        let s = GROUND_BASED_SPEED_DIST.signals;
        Ok(Self {
            speed_mps: opt(&s[0], r[0]),
            distance_m: opt(&s[1], r[1]),
            direction: state2(r[2]),
        })
    }
}

/// Harvester status: what the PLC measures, every PLC cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HarvesterStatus {
    /// Draught (filtered hitch load cell), N; saturates at the signal range when encoded.
    pub draught_n: f64,
    /// Vibration frequency, Hz.
    pub frequency_hz: f64,
    /// Forward speed, km/h.
    pub speed_kmh: f64,
    /// Digging depth, m.
    pub depth_m: f64,
    /// Rolling counter (4 bits).
    pub counter: u8,
    /// Vibration drive state: 0 off, 1 ramping, 2 on, 3 fault.
    pub vibration_state: u8,
}

impl HarvesterStatus {
    /// The frame data (values saturate at their ranges).
    pub fn encode(&self) -> [u8; 8] {
        let s = HARVESTER_STATUS.signals;
        HARVESTER_STATUS.pack(&[
            s[0].raw_saturating(self.draught_n),
            s[1].raw_saturating(self.frequency_hz),
            s[2].raw_saturating(self.speed_kmh),
            s[3].raw_saturating(self.depth_m),
            u64::from(self.counter & 0x0F),
            u64::from(self.vibration_state & 3),
            0,
        ])
    }

    /// Decodes frame data (length and checksum checked; the counter is the caller's).
    pub fn decode(data: &[u8]) -> Result<Self, CanError> {
        let r = HARVESTER_STATUS.unpack(data)?;
        let s = HARVESTER_STATUS.signals;
        Ok(Self {
            draught_n: s[0].physical(r[0]),
            frequency_hz: s[1].physical(r[1]),
            speed_kmh: s[2].physical(r[2]),
            depth_m: s[3].physical(r[3]),
            counter: r[4] as u8,
            vibration_state: state2(r[5]),
        })
    }
}

/// Setpoints held by the twin's PLC, and where the last one came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HarvesterSetpoints {
    /// Vibration amplitude at the cutting edge, mm.
    pub amplitude_mm: f64,
    /// Vibration frequency setpoint, Hz.
    pub frequency_hz: f64,
    /// Forward speed setpoint, km/h.
    pub speed_kmh: f64,
    /// The stale-command fallback holds the setpoints.
    pub fallback: bool,
    /// Source of the last accepted setpoint: 0 local, 1 ROS 2, 2 CAN, 3 replay, 4 fallback,
    /// 7 none yet.
    pub source: u8,
    /// Rolling counter (4 bits).
    pub counter: u8,
}

impl HarvesterSetpoints {
    /// The frame data (values saturate at their ranges).
    pub fn encode(&self) -> [u8; 8] {
        let s = HARVESTER_SETPOINTS.signals;
        HARVESTER_SETPOINTS.pack(&[
            s[0].raw_saturating(self.amplitude_mm),
            s[1].raw_saturating(self.frequency_hz),
            s[2].raw_saturating(self.speed_kmh),
            u64::from(self.fallback),
            u64::from(self.source & 7),
            u64::from(self.counter & 0x0F),
            0,
        ])
    }

    /// Decodes frame data (length and checksum checked).
    pub fn decode(data: &[u8]) -> Result<Self, CanError> {
        let r = HARVESTER_SETPOINTS.unpack(data)?;
        let s = HARVESTER_SETPOINTS.signals;
        Ok(Self {
            amplitude_mm: s[0].physical(r[0]),
            frequency_hz: s[1].physical(r[1]),
            speed_kmh: s[2].physical(r[2]),
            fallback: r[3] == 1,
            source: r[4] as u8,
            counter: r[5] as u8,
        })
    }
}

/// Vibration frequency command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VibrationCommand {
    /// Frequency, Hz (0 = off). Decoding does not range-check it: the twin's setpoint
    /// validation does, the same for every source.
    pub frequency_hz: f64,
    /// Rolling counter (4 bits).
    pub counter: u8,
}

impl VibrationCommand {
    /// The frame data; refuses frequencies outside the DBC range.
    pub fn encode(&self) -> Result<[u8; 8], CanError> {
        let s = VIBRATION_COMMAND.signals;
        Ok(VIBRATION_COMMAND.pack(&[
            s[0].raw(self.frequency_hz)?,
            u64::from(self.counter & 0x0F),
            0,
        ]))
    }

    /// Decodes frame data: length, checksum and the not-available marker checked.
    pub fn decode(data: &[u8]) -> Result<Self, CanError> {
        let r = VIBRATION_COMMAND.unpack(data)?;
        let s = &VIBRATION_COMMAND.signals[0];
        if s.is_not_available(r[0]) {
            return Err(CanError::NotAvailable {
                signal: s.name,
                raw: r[0],
            });
        }
        Ok(Self {
            frequency_hz: s.physical(r[0]),
            counter: r[1] as u8,
        })
    }
}

/// Forward speed command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedCommand {
    /// Speed, km/h. Decoding does not range-check it (the twin's setpoint validation does).
    pub speed_kmh: f64,
    /// Rolling counter (4 bits).
    pub counter: u8,
}

impl SpeedCommand {
    /// The frame data; refuses speeds outside the DBC range.
    pub fn encode(&self) -> Result<[u8; 8], CanError> {
        let s = SPEED_COMMAND.signals;
        Ok(SPEED_COMMAND.pack(&[s[0].raw(self.speed_kmh)?, u64::from(self.counter & 0x0F), 0]))
    }

    /// Decodes frame data: length, checksum and the not-available marker checked.
    pub fn decode(data: &[u8]) -> Result<Self, CanError> {
        let r = SPEED_COMMAND.unpack(data)?;
        let s = &SPEED_COMMAND.signals[0];
        if s.is_not_available(r[0]) {
            return Err(CanError::NotAvailable {
                signal: s.name,
                raw: r[0],
            });
        }
        Ok(Self {
            speed_kmh: s.physical(r[0]),
            counter: r[1] as u8,
        })
    }
}

/// A decoded frame of any message of the DBC.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Frame {
    /// PGN 0xFE45.
    RearHitchStatus(RearHitchStatus),
    /// PGN 0xFE48.
    WheelBasedSpeedDist(WheelBasedSpeedDist),
    /// PGN 0xFE49.
    GroundBasedSpeedDist(GroundBasedSpeedDist),
    /// PGN 0xFF10.
    HarvesterStatus(HarvesterStatus),
    /// PGN 0xFF11.
    HarvesterSetpoints(HarvesterSetpoints),
    /// PGN 0xFF20.
    VibrationCommand(VibrationCommand),
    /// PGN 0xFF21.
    SpeedCommand(SpeedCommand),
}

/// Decodes a 29-bit frame by its PGN (length and checksum checked; counters are stateful and
/// left to the receiver, see [`super::CounterCheck`]).
pub fn decode(id: u32, data: &[u8]) -> Result<Frame, CanError> {
    let id = id & 0x1FFF_FFFF;
    let m = message_by_id(id).ok_or(CanError::UnknownId {
        id,
        pgn: j1939::pgn(id),
    })?;
    Ok(match m.pgn {
        0xFE45 => Frame::RearHitchStatus(RearHitchStatus::decode(data)?),
        0xFE48 => Frame::WheelBasedSpeedDist(WheelBasedSpeedDist::decode(data)?),
        0xFE49 => Frame::GroundBasedSpeedDist(GroundBasedSpeedDist::decode(data)?),
        0xFF10 => Frame::HarvesterStatus(HarvesterStatus::decode(data)?),
        0xFF11 => Frame::HarvesterSetpoints(HarvesterSetpoints::decode(data)?),
        0xFF20 => Frame::VibrationCommand(VibrationCommand::decode(data)?),
        _ => Frame::SpeedCommand(SpeedCommand::decode(data)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_example_layout() {
        // The reference's cantools example, same scalings: {10000 N, 20.0 Hz, 20.0 km/h}.
        let s = [
            sig!("a", 0, 16, 1.0, 0.0, 0.0, 65535.0, "N"),
            sig!("b", 16, 16, 0.1, 0.0, 0.0, 6553.5, "Hz"),
            sig!("c", 32, 16, 0.01, 0.0, 0.0, 655.35, "km/h"),
        ];
        let mut d = [0u8; 8];
        for (s, v) in s.iter().zip([10000.0, 20.0, 20.0]) {
            s.insert(&mut d, s.raw(v).unwrap());
        }
        assert_eq!(d, [0x10, 0x27, 0xC8, 0x00, 0xD0, 0x07, 0, 0]);
    }

    #[test]
    fn round_trips_and_rejections() {
        let st = HarvesterStatus {
            draught_n: 6420.0,
            frequency_hz: 9.75,
            speed_kmh: 2.0,
            depth_m: 0.2,
            counter: 7,
            vibration_state: 2,
        };
        let d = st.encode();
        assert_eq!(HarvesterStatus::decode(&d).unwrap(), st);
        assert!(matches!(
            decode(HARVESTER_STATUS.id, &d[..7]),
            Err(CanError::BadLength { got: 7, .. })
        ));
        let mut bad = d;
        bad[0] ^= 1;
        assert!(matches!(
            decode(HARVESTER_STATUS.id, &bad),
            Err(CanError::BadChecksum { .. })
        ));
        // The same bytes on another PGN fail the checksum (the PGN is in the CRC).
        let cmd = VibrationCommand {
            frequency_hz: 12.5,
            counter: 1,
        }
        .encode()
        .unwrap();
        assert!(matches!(
            decode(SPEED_COMMAND.id, &cmd),
            Err(CanError::BadChecksum { .. })
        ));
        // Any source address and priority: matched on the PGN.
        assert_eq!(
            decode(0x0CFF_2042, &cmd).unwrap(),
            Frame::VibrationCommand(VibrationCommand {
                frequency_hz: 12.5,
                counter: 1
            })
        );
        assert!(matches!(
            decode(0x18FF_3081, &cmd),
            Err(CanError::UnknownId { pgn: 0xFF30, .. })
        ));
        assert!(VibrationCommand {
            frequency_hz: 25.0,
            counter: 0
        }
        .encode()
        .is_err());
        // Not available.
        let na = VIBRATION_COMMAND.pack(&[0xFFFF, 3, 0]);
        assert!(matches!(
            VibrationCommand::decode(&na),
            Err(CanError::NotAvailable { .. })
        ));
        // Saturation of measured values.
        let big = HarvesterStatus {
            draught_n: 1e6,
            ..st
        };
        let b = HarvesterStatus::decode(&big.encode()).unwrap();
        assert_eq!(b.draught_n, 64510.0);
    }
}

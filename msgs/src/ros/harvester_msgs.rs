//! `harvester_msgs`: this project's ROS 2 package (`msgs/msg/*.msg`, built by colcon from
//! `msgs/package.xml` and `msgs/CMakeLists.txt`).
//!
//! The PLC-facing messages keep the PLC's units (km/h), as the issue asks; the SI view of the
//! draught is `tool/wrench` (`geometry_msgs/WrenchStamped`).

use serde::{Deserialize, Serialize};

use super::ros_message;
use super::std_msgs::Header;

/// `harvester_msgs/msg/PlcStatus`: what the PLC reports each cycle (100 ms), on `plc/status`.
///
/// Values the PLC does not have are NaN.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PlcStatus {
    /// `stamp`: simulated time of the PLC cycle; `frame_id`: frame of the draught measurement.
    pub header: Header,
    /// PLC cycle counter, +1 per status, wrapping at `u32::MAX`; a gap means lost messages.
    pub sequence_number: u32,
    /// Horizontal draught force, N; positive = resisting forward motion.
    pub draught_force_n: f64,
    /// Measured vibration frequency, Hz; 0 when off.
    pub vibration_frequency_hz: f64,
    /// Measured vibration amplitude at the shovel tip, m (half of peak to peak).
    pub vibration_amplitude_m: f64,
    /// Measured forward speed, km/h; positive = forward.
    pub forward_speed_kmh: f64,
    /// Working depth of the shovel tip below the soil surface, m.
    pub working_depth_m: f64,
    /// Vibration frequency setpoint the PLC holds, Hz; 0 = off.
    pub vibration_frequency_setpoint_hz: f64,
    /// Forward speed setpoint the PLC holds, km/h.
    pub forward_speed_setpoint_kmh: f64,
    /// One of the `VIBRATION_*` constants.
    pub vibration_state: u8,
}

ros_message!(
    PlcStatus,
    "harvester_msgs/msg/PlcStatus",
    include_str!("../../msg/PlcStatus.msg"),
    [
        ("header", "std_msgs/Header"),
        ("sequence_number", "uint32"),
        ("draught_force_n", "float64"),
        ("vibration_frequency_hz", "float64"),
        ("vibration_amplitude_m", "float64"),
        ("forward_speed_kmh", "float64"),
        ("working_depth_m", "float64"),
        ("vibration_frequency_setpoint_hz", "float64"),
        ("forward_speed_setpoint_kmh", "float64"),
        ("vibration_state", "uint8"),
    ]
);

impl PlcStatus {
    /// `vibration_state`: drive stopped.
    pub const VIBRATION_OFF: u8 = 0;
    /// `vibration_state`: drive accelerating or braking towards the setpoint.
    pub const VIBRATION_RAMPING: u8 = 1;
    /// `vibration_state`: drive running at the setpoint.
    pub const VIBRATION_ON: u8 = 2;
    /// `vibration_state`: drive fault; the PLC has stopped the vibration.
    pub const VIBRATION_FAULT: u8 = 3;
}

/// `harvester_msgs/msg/VibrationCommand`: vibration setpoint, on `plc/cmd/vibration`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct VibrationCommand {
    /// `stamp`: simulated time the setpoint was issued; `frame_id` unused.
    pub header: Header,
    /// Frequency setpoint, Hz; [`Self::FREQUENCY_OFF_HZ`] switches the vibration off.
    pub frequency_hz: f64,
}

ros_message!(
    VibrationCommand,
    "harvester_msgs/msg/VibrationCommand",
    include_str!("../../msg/VibrationCommand.msg"),
    [("header", "std_msgs/Header"), ("frequency_hz", "float64")]
);

impl VibrationCommand {
    /// The `frequency_hz` that switches the vibration off.
    pub const FREQUENCY_OFF_HZ: f64 = 0.0;
}

/// `harvester_msgs/msg/SpeedCommand`: forward-speed setpoint, on `plc/cmd/speed`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SpeedCommand {
    /// `stamp`: simulated time the setpoint was issued; `frame_id` unused.
    pub header: Header,
    /// Speed setpoint, km/h; 0 = stop; positive = forward.
    pub speed_kmh: f64,
}

ros_message!(
    SpeedCommand,
    "harvester_msgs/msg/SpeedCommand",
    include_str!("../../msg/SpeedCommand.msg"),
    [("header", "std_msgs/Header"), ("speed_kmh", "float64")]
);

/// `harvester_msgs/msg/FieldObservation`: one steady-state field measurement (operating point
/// and measured means). Values that were not measured are NaN.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FieldObservation {
    /// `stamp`: start of the steady-state window (zero if unknown); `frame_id` unused.
    pub header: Header,
    /// Origin of the data: publication, field-trial log or "twin".
    pub source: String,
    /// Run or treatment within the source.
    pub label: String,
    /// Vibration frequency, Hz; 0 = off.
    pub frequency_hz: f64,
    /// Forward speed, km/h.
    pub speed_kmh: f64,
    /// Soil profile name or description.
    pub soil: String,
    /// Working depth, m.
    pub depth_m: f64,
    /// Mean draught force, N.
    pub draught_n: f64,
    /// Mean drawbar power, kW.
    pub drawbar_power_kw: f64,
}

ros_message!(
    FieldObservation,
    "harvester_msgs/msg/FieldObservation",
    include_str!("../../msg/FieldObservation.msg"),
    [
        ("header", "std_msgs/Header"),
        ("source", "string"),
        ("label", "string"),
        ("frequency_hz", "float64"),
        ("speed_kmh", "float64"),
        ("soil", "string"),
        ("depth_m", "float64"),
        ("draught_n", "float64"),
        ("drawbar_power_kw", "float64"),
    ]
);

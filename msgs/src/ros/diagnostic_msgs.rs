//! `diagnostic_msgs`: the `/diagnostics` messages.

use serde::{Deserialize, Serialize};

use super::ros_message;
use super::std_msgs::Header;

/// `diagnostic_msgs/msg/KeyValue`: one named value of a status.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct KeyValue {
    /// Label of the value.
    pub key: String,
    /// The value, formatted as text.
    pub value: String,
}

ros_message!(
    KeyValue,
    "diagnostic_msgs/msg/KeyValue",
    include_str!("../../ros_std/diagnostic_msgs/msg/KeyValue.msg"),
    [("key", "string"), ("value", "string")]
);

impl KeyValue {
    /// A key-value pair.
    pub fn new(key: impl Into<String>, value: impl ToString) -> KeyValue {
        KeyValue {
            key: key.into(),
            value: value.to_string(),
        }
    }
}

/// `diagnostic_msgs/msg/DiagnosticStatus`: the status of one component.
///
/// `level` is a `byte` (IDL `octet`): one unsigned byte on the wire and `uint8_t` in C++, but a
/// one-byte `bytes` object in rclpy (`b'\x02'`, not `2`). In ROS 1 `byte` meant `int8`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// One of [`Self::OK`], [`Self::WARN`], [`Self::ERROR`], [`Self::STALE`].
    pub level: u8,
    /// Name of the test or component.
    pub name: String,
    /// Human-readable description of the status.
    pub message: String,
    /// Hardware identifier.
    pub hardware_id: String,
    /// Values of the status.
    pub values: Vec<KeyValue>,
}

ros_message!(
    DiagnosticStatus,
    "diagnostic_msgs/msg/DiagnosticStatus",
    include_str!("../../ros_std/diagnostic_msgs/msg/DiagnosticStatus.msg"),
    [
        ("level", "byte"),
        ("name", "string"),
        ("message", "string"),
        ("hardware_id", "string"),
        ("values", "diagnostic_msgs/KeyValue[]"),
    ]
);

impl DiagnosticStatus {
    /// Level: operating normally.
    pub const OK: u8 = 0;
    /// Level: degraded.
    pub const WARN: u8 = 1;
    /// Level: failed.
    pub const ERROR: u8 = 2;
    /// Level: no recent data.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`: all statuses of one report, on `/diagnostics`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp of the report.
    pub header: Header,
    /// The statuses.
    pub status: Vec<DiagnosticStatus>,
}

ros_message!(
    DiagnosticArray,
    "diagnostic_msgs/msg/DiagnosticArray",
    include_str!("../../ros_std/diagnostic_msgs/msg/DiagnosticArray.msg"),
    [
        ("header", "std_msgs/Header"),
        ("status", "diagnostic_msgs/DiagnosticStatus[]")
    ]
);

//! `geometry_msgs`: the wrench types of `tool/wrench`.

use serde::{Deserialize, Serialize};

use super::ros_message;
use super::std_msgs::Header;

/// `geometry_msgs/msg/Vector3`: a free vector (SI units of the containing message).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}

ros_message!(
    Vector3,
    "geometry_msgs/msg/Vector3",
    include_str!("../../ros_std/geometry_msgs/msg/Vector3.msg"),
    [("x", "float64"), ("y", "float64"), ("z", "float64")]
);

impl Vector3 {
    /// A vector from its components.
    pub fn new(x: f64, y: f64, z: f64) -> Vector3 {
        Vector3 { x, y, z }
    }
}

/// `geometry_msgs/msg/Wrench`: force (N) and torque (N·m).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3,
    /// Torque, N·m.
    pub torque: Vector3,
}

ros_message!(
    Wrench,
    "geometry_msgs/msg/Wrench",
    include_str!("../../ros_std/geometry_msgs/msg/Wrench.msg"),
    [
        ("force", "geometry_msgs/Vector3"),
        ("torque", "geometry_msgs/Vector3")
    ]
);

/// `geometry_msgs/msg/WrenchStamped`: a wrench in `header.frame_id` at `header.stamp`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct WrenchStamped {
    /// Stamp and frame of the wrench.
    pub header: Header,
    /// The wrench.
    pub wrench: Wrench,
}

ros_message!(
    WrenchStamped,
    "geometry_msgs/msg/WrenchStamped",
    include_str!("../../ros_std/geometry_msgs/msg/WrenchStamped.msg"),
    [
        ("header", "std_msgs/Header"),
        ("wrench", "geometry_msgs/Wrench")
    ]
);

//! `rosgraph_msgs`: the `/clock` message.

use serde::{Deserialize, Serialize};

use super::builtin_interfaces::Time;
use super::ros_message;

/// `rosgraph_msgs/msg/Clock`: the current ROS time, on `/clock` (ClockQoS).
///
/// Same CDR bytes as a bare `Time`, but DDS matches on the type name
/// (`rosgraph_msgs::msg::dds_::Clock_`), so publish it under this type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Clock {
    /// The current time.
    pub clock: Time,
}

ros_message!(
    Clock,
    "rosgraph_msgs/msg/Clock",
    include_str!("../../ros_std/rosgraph_msgs/msg/Clock.msg"),
    [("clock", "builtin_interfaces/Time")]
);

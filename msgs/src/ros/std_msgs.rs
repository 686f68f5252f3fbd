//! `std_msgs`: only `Header`; the primitive wrappers are deprecated upstream.

use serde::{Deserialize, Serialize};

use super::builtin_interfaces::Time;
use super::ros_message;

/// `std_msgs/msg/Header`: stamp and coordinate frame of stamped data.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data (simulated time in the twin).
    pub stamp: Time,
    /// Frame the data refers to; empty when none applies.
    pub frame_id: String,
}

ros_message!(
    Header,
    "std_msgs/msg/Header",
    include_str!("../../ros_std/std_msgs/msg/Header.msg"),
    [("stamp", "builtin_interfaces/Time"), ("frame_id", "string")]
);

impl Header {
    /// A header with the given stamp and frame.
    pub fn new(stamp: Time, frame_id: impl Into<String>) -> Header {
        Header {
            stamp,
            frame_id: frame_id.into(),
        }
    }
}

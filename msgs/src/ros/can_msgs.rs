//! `can_msgs`: one raw CAN frame, the type of `ros2_socketcan` and ROS-Industrial's
//! `ros_canopen` (`<ns>/can/frames` in the twin's bags).

use serde::{Deserialize, Serialize};

use super::ros_message;
use super::std_msgs::Header;

/// `can_msgs/msg/Frame`: a classic CAN frame (up to 8 data bytes).
///
/// `data` always has 8 bytes (the `.msg` declares `uint8[8]`); only the first `dlc` are
/// payload, the rest are 0. Error frames carry the error class bits in `id` and the error
/// details in `data`, as SocketCAN reports them.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Frame {
    /// Time of the frame; `frame_id` is free for the publisher's use.
    pub header: Header,
    /// Identifier, 11 or 29 bits, without flags.
    pub id: u32,
    /// Remote (RTR) frame.
    pub is_rtr: bool,
    /// 29-bit identifier.
    pub is_extended: bool,
    /// Error frame.
    pub is_error: bool,
    /// Data length code (0–8).
    pub dlc: u8,
    /// Payload, zero-padded to 8 bytes.
    pub data: [u8; 8],
}

ros_message!(
    Frame,
    "can_msgs/msg/Frame",
    include_str!("../../ros_std/can_msgs/msg/Frame.msg"),
    [
        ("header", "std_msgs/Header"),
        ("id", "uint32"),
        ("is_rtr", "bool"),
        ("is_extended", "bool"),
        ("is_error", "bool"),
        ("dlc", "uint8"),
        ("data", "uint8[8]")
    ]
);

impl Frame {
    /// A data frame; `data` longer than 8 bytes is cut to 8 (classic CAN).
    pub fn data_frame(header: Header, id: u32, extended: bool, data: &[u8]) -> Frame {
        let n = data.len().min(8);
        let mut d = [0u8; 8];
        d[..n].copy_from_slice(&data[..n]);
        Frame {
            header,
            id,
            is_rtr: false,
            is_extended: extended,
            is_error: false,
            dlc: n as u8,
            data: d,
        }
    }

    /// The payload (`dlc` bytes; none for remote frames).
    pub fn payload(&self) -> &[u8] {
        if self.is_rtr {
            &[]
        } else {
            &self.data[..usize::from(self.dlc.min(8))]
        }
    }
}

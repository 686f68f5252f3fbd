//! The harvester-twin wire contract in one place.
//!
//! - [`ros`]: ROS 2 messages as Rust types — the project's own `harvester_msgs` package (whose
//!   `.msg` files, `package.xml` and `CMakeLists.txt` live beside this crate, buildable with
//!   colcon) and the standard types the node uses (`can_msgs/msg/Frame` for the raw CAN frames
//!   of the bags among them) — with CDR encoding ([`to_cdr`],
//!   [`from_cdr`]), the [`RosMessage`] trait (type names, definitions, fields), a `.msg` parser
//!   ([`ros::msg_def`]) and rosbag2/MCAP `ros2msg` schemas ([`ros2msg_schema`]).
//! - [`can`]: the CAN frames of `dbc/harvester.dbc` (J1939 / ISO 11783 identifiers, codec,
//!   rolling counter and CRC-8 checksum).
//!
//! The per-package modules are re-exported at the crate root, so the types read like their ROS
//! names: `msgs::geometry_msgs::WrenchStamped`, `msgs::harvester_msgs::PlcStatus`.

#![warn(missing_docs)]

pub mod can;
pub mod error;
pub mod ros;

pub use error::MsgError;
pub use ros::cdr::{from_cdr, to_cdr};
pub use ros::schema::ros2msg_schema;
pub use ros::{
    builtin_interfaces, can_msgs, diagnostic_msgs, geometry_msgs, harvester_msgs, rosgraph_msgs,
    std_msgs, RosMessage,
};

//! ROS 2 messages: Rust types, their `.msg` definitions, CDR and `ros2msg` schemas.
//!
//! Every type here is a plain serde struct whose fields are declared in `.msg` order, which is
//! all the CDR encoding (and ros2-client/RustDDS) needs. Each implements [`RosMessage`], which
//! ties it to its ROS 2 name and `.msg` text. The `.msg` files are embedded from the crate
//! folder: `msg/` (this project's `harvester_msgs`) and `ros_std/` (upstream definitions).

pub mod cdr;
pub mod msg_def;
pub mod schema;
pub mod type_hash;

pub mod builtin_interfaces;
pub mod can_msgs;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod harvester_msgs;
pub mod rosgraph_msgs;
pub mod std_msgs;

use serde::de::DeserializeOwned;
use serde::Serialize;

/// A ROS 2 message type: its names, its `.msg` definition and its fields.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// ROS 2 type name, `pkg/msg/Name` (as in `ros2 topic info` and MCAP schema names).
    const TYPE_NAME: &'static str;
    /// The `.msg` text as installed by the package (comments included).
    const DEFINITION: &'static str;
    /// (field name, canonical field type) in declaration order, written out by hand: the tests
    /// compare it with the parsed [`Self::DEFINITION`] and with the serde field order. Types
    /// are canonical as [`msg_def::FieldType`] prints them (`geometry_msgs/Vector3`,
    /// `diagnostic_msgs/KeyValue[]`).
    const FIELDS: &'static [(&'static str, &'static str)];

    /// DDS type name on the wire, `pkg::msg::dds_::Name_`.
    fn dds_type_name() -> String {
        dds_type_name(Self::TYPE_NAME)
    }

    /// The `.msg` text ([`Self::DEFINITION`]).
    fn definition() -> &'static str {
        Self::DEFINITION
    }

    /// The fields ([`Self::FIELDS`]).
    fn fields() -> &'static [(&'static str, &'static str)] {
        Self::FIELDS
    }

    /// The full `ros2msg` schema (own text plus dependency blocks) for rosbag2/MCAP.
    fn ros2msg_schema() -> String {
        // Every RosMessage is in the registry and its closure resolves (checked by the tests
        // for each type), so this cannot fail for a type of this crate.
        schema::ros2msg_schema(Self::TYPE_NAME)
            .unwrap_or_else(|e| panic!("schema of built-in type {}: {e}", Self::TYPE_NAME))
    }

    /// The REP-2011 type hash (`RIHS01_…`) that ROS 2 and rosbag2 give this type.
    fn type_hash() -> String {
        // As for the schema: the tests check every type of the registry.
        type_hash::type_hash(Self::TYPE_NAME)
            .unwrap_or_else(|e| panic!("type hash of built-in type {}: {e}", Self::TYPE_NAME))
    }
}

/// Maps a ROS 2 type name (`pkg/msg/Name` or `pkg/Name`) to its DDS type name
/// (`pkg::msg::dds_::Name_`), per the ROS 2 design article on DDS name mapping.
pub fn dds_type_name(ros_type: &str) -> String {
    let mut parts = ros_type.split('/').filter(|p| !p.is_empty() && *p != "msg");
    let package = parts.next().unwrap_or_default();
    let name = parts.next_back().unwrap_or_default();
    format!("{package}::msg::dds_::{name}_")
}

/// `pkg/Name` for `pkg/msg/Name` (the form used in `.msg` files and `MSG:` schema lines).
pub fn short_type_name(ros_type: &str) -> String {
    match msg_def::split_type_name(ros_type) {
        Ok((package, name)) => format!("{package}/{name}"),
        Err(_) => ros_type.to_string(),
    }
}

/// (ROS type name, `.msg` text) of every message this crate knows.
const REGISTRY: &[(&str, &str)] = &[
    (
        builtin_interfaces::Time::TYPE_NAME,
        builtin_interfaces::Time::DEFINITION,
    ),
    (std_msgs::Header::TYPE_NAME, std_msgs::Header::DEFINITION),
    (
        geometry_msgs::Vector3::TYPE_NAME,
        geometry_msgs::Vector3::DEFINITION,
    ),
    (
        geometry_msgs::Wrench::TYPE_NAME,
        geometry_msgs::Wrench::DEFINITION,
    ),
    (
        geometry_msgs::WrenchStamped::TYPE_NAME,
        geometry_msgs::WrenchStamped::DEFINITION,
    ),
    (
        rosgraph_msgs::Clock::TYPE_NAME,
        rosgraph_msgs::Clock::DEFINITION,
    ),
    (
        diagnostic_msgs::KeyValue::TYPE_NAME,
        diagnostic_msgs::KeyValue::DEFINITION,
    ),
    (
        diagnostic_msgs::DiagnosticStatus::TYPE_NAME,
        diagnostic_msgs::DiagnosticStatus::DEFINITION,
    ),
    (
        diagnostic_msgs::DiagnosticArray::TYPE_NAME,
        diagnostic_msgs::DiagnosticArray::DEFINITION,
    ),
    (
        harvester_msgs::PlcStatus::TYPE_NAME,
        harvester_msgs::PlcStatus::DEFINITION,
    ),
    (
        harvester_msgs::VibrationCommand::TYPE_NAME,
        harvester_msgs::VibrationCommand::DEFINITION,
    ),
    (
        harvester_msgs::SpeedCommand::TYPE_NAME,
        harvester_msgs::SpeedCommand::DEFINITION,
    ),
    (
        harvester_msgs::FieldObservation::TYPE_NAME,
        harvester_msgs::FieldObservation::DEFINITION,
    ),
    (can_msgs::Frame::TYPE_NAME, can_msgs::Frame::DEFINITION),
];

/// The ROS type names (`pkg/msg/Name`) of every message this crate knows.
pub fn known_types() -> impl Iterator<Item = &'static str> {
    REGISTRY.iter().map(|(name, _)| *name)
}

/// The `.msg` text of a known type, by `pkg/msg/Name` or `pkg/Name`.
pub fn definition(type_name: &str) -> Option<&'static str> {
    let wanted = short_type_name(type_name);
    REGISTRY
        .iter()
        .find(|(name, _)| short_type_name(name) == wanted)
        .map(|(_, text)| *text)
}

/// Implements [`RosMessage`]; `$def` is the `include_str!` of the `.msg` file, written at the
/// call site so that the path is relative to the calling module.
macro_rules! ros_message {
    ($ty:ty, $name:literal, $def:expr, [$(($field:literal, $fty:literal)),* $(,)?]) => {
        impl $crate::ros::RosMessage for $ty {
            const TYPE_NAME: &'static str = $name;
            const DEFINITION: &'static str = $def;
            const FIELDS: &'static [(&'static str, &'static str)] = &[$(($field, $fty)),*];
        }
    };
}
pub(crate) use ros_message;

//! `ros2msg` schemas: the message definition text that rosbag2 stores in MCAP Schema records
//! (encoding `ros2msg`) and that `mcap-ros2-support`, Foxglove and `rosbags` decode with.
//!
//! Layout, as rosbag2's `LocalMessageDefinitionSource` builds it: the root type's `.msg` text as
//! installed, then for each dependency a block `"\n" + 80 × '=' + "\nMSG: pkg/Name\n" + text`.
//! Dependencies are visited depth first; each message's own dependencies in sorted order
//! (rosbag2 keeps them in a `std::set`), every type once. So `WrenchStamped` lists
//! `geometry_msgs/Wrench`, `geometry_msgs/Vector3`, then `std_msgs/Header`,
//! `builtin_interfaces/Time` — not field order.

use std::collections::BTreeSet;

use super::msg_def::{split_type_name, MsgDef};
use crate::MsgError;

/// The 80 '=' characters that open a dependency block.
pub const SEPARATOR: &str =
    "================================================================================";

/// Deepest nesting followed before giving up (rosbag2 stops at 50 as well).
const MAX_DEPTH: usize = 50;

/// The full `ros2msg` schema of a type this crate knows (`pkg/msg/Name` or `pkg/Name`).
pub fn ros2msg_schema(type_name: &str) -> Result<String, MsgError> {
    ros2msg_schema_with(type_name, super::definition)
}

/// The full `ros2msg` schema of `type_name`, taking `.msg` texts from `lookup` (called with
/// `pkg/Name`; `None` = unknown). For types outside this crate, e.g. from a bag.
pub fn ros2msg_schema_with<'a>(
    type_name: &str,
    lookup: impl Fn(&str) -> Option<&'a str>,
) -> Result<String, MsgError> {
    let (package, name) = split_type_name(type_name)?;
    let root = format!("{package}/{name}");
    let mut seen = BTreeSet::new();
    let mut out = String::new();
    append(&root, &root, &lookup, &mut seen, &mut out, MAX_DEPTH)?;
    Ok(out)
}

fn append<'a>(
    root: &str,
    short_name: &str,
    lookup: &impl Fn(&str) -> Option<&'a str>,
    seen: &mut BTreeSet<String>,
    out: &mut String,
    depth: usize,
) -> Result<(), MsgError> {
    if depth == 0 {
        return Err(MsgError::TooDeep {
            type_name: root.to_string(),
            max_depth: MAX_DEPTH,
        });
    }
    let text = lookup(short_name).ok_or_else(|| MsgError::UnknownType {
        type_name: short_name.to_string(),
    })?;
    out.push_str(text);
    for dep in MsgDef::parse(short_name, text)?.dependencies() {
        if seen.insert(dep.clone()) {
            out.push('\n');
            out.push_str(SEPARATOR);
            out.push_str("\nMSG: ");
            out.push_str(&dep);
            out.push('\n');
            append(root, &dep, lookup, seen, out, depth - 1)?;
        }
    }
    Ok(())
}

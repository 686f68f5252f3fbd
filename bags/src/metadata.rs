//! rosbag2 bag metadata (version 9): `metadata.yaml` beside the MCAP files, and the same
//! structure as the `serialized_metadata` entry of the MCAP `rosbag2` metadata record.
//!
//! Written by hand rather than through a YAML library: the layout is fixed and small, and the
//! QoS list must come out of [`crate::qos`] exactly as the channel metadata does.

use serde::Serialize;

use crate::qos::{profiles_to_yaml_block, Qos};

/// One topic of a bag with its message count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicMetadata {
    /// ROS topic name, e.g. `/harvester/plc/status`.
    pub name: String,
    /// ROS type name, `pkg/msg/Type`.
    pub type_name: String,
    /// Always `cdr` for this crate.
    pub serialization_format: String,
    /// Offered QoS profiles (one per publisher; this crate writes one).
    pub offered_qos_profiles: Vec<Qos>,
    /// REP-2011 type hash (`RIHS01_…`); empty when unknown.
    pub type_description_hash: String,
    /// Messages on the topic.
    pub message_count: u64,
}

/// One storage file of a bag.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FileMetadata {
    /// File name relative to the bag directory.
    pub path: String,
    /// Earliest log time, ns.
    pub starting_time_ns: u64,
    /// Latest minus earliest log time, ns.
    pub duration_ns: u64,
    /// Messages in the file.
    pub message_count: u64,
}

/// The whole bag's metadata, as `metadata.yaml` version 9 holds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BagMetadata {
    /// Earliest log time, ns.
    pub starting_time_ns: u64,
    /// Latest minus earliest log time, ns.
    pub duration_ns: u64,
    /// Messages in the bag.
    pub message_count: u64,
    /// Topics in channel order.
    pub topics: Vec<TopicMetadata>,
    /// Storage files.
    pub files: Vec<FileMetadata>,
    /// ROS distribution name written into the metadata.
    pub ros_distro: String,
}

/// The metadata format version written.
pub const METADATA_VERSION: u32 = 9;

impl BagMetadata {
    /// `metadata.yaml` text (top-level key `rosbag2_bagfile_information`).
    pub fn to_metadata_yaml(&self) -> String {
        let mut out = String::from("rosbag2_bagfile_information:\n");
        self.body("  ", &mut out);
        out
    }

    /// The `serialized_metadata` text of the MCAP `rosbag2` metadata record: the same mapping
    /// without the top-level key (rosbag2's `YAML::convert<BagMetadata>::encode`).
    pub fn to_serialized_metadata(&self) -> String {
        let mut out = String::new();
        self.body("", &mut out);
        out
    }

    fn body(&self, i: &str, out: &mut String) {
        let push = |out: &mut String, s: String| {
            out.push_str(&s);
            out.push('\n');
        };
        push(out, format!("{i}version: {METADATA_VERSION}"));
        push(out, format!("{i}storage_identifier: mcap"));
        push(out, format!("{i}duration:"));
        push(out, format!("{i}  nanoseconds: {}", self.duration_ns));
        push(out, format!("{i}starting_time:"));
        push(
            out,
            format!("{i}  nanoseconds_since_epoch: {}", self.starting_time_ns),
        );
        push(out, format!("{i}message_count: {}", self.message_count));
        if self.topics.is_empty() {
            push(out, format!("{i}topics_with_message_count: []"));
        } else {
            push(out, format!("{i}topics_with_message_count:"));
        }
        for t in &self.topics {
            push(out, format!("{i}  - topic_metadata:"));
            push(out, format!("{i}      name: {}", yaml_str(&t.name)));
            push(out, format!("{i}      type: {}", yaml_str(&t.type_name)));
            push(
                out,
                format!(
                    "{i}      serialization_format: {}",
                    yaml_str(&t.serialization_format)
                ),
            );
            if t.offered_qos_profiles.is_empty() {
                push(out, format!("{i}      offered_qos_profiles: []"));
            } else {
                push(out, format!("{i}      offered_qos_profiles:"));
                out.push_str(&profiles_to_yaml_block(
                    &t.offered_qos_profiles,
                    &format!("{i}        "),
                ));
            }
            push(
                out,
                format!(
                    "{i}      type_description_hash: {}",
                    yaml_str(&t.type_description_hash)
                ),
            );
            push(out, format!("{i}    message_count: {}", t.message_count));
        }
        push(out, format!("{i}compression_format: \"\""));
        push(out, format!("{i}compression_mode: \"\""));
        if self.files.is_empty() {
            push(out, format!("{i}relative_file_paths: []"));
            push(out, format!("{i}files: []"));
        } else {
            push(out, format!("{i}relative_file_paths:"));
            for f in &self.files {
                push(out, format!("{i}  - {}", yaml_str(&f.path)));
            }
            push(out, format!("{i}files:"));
            for f in &self.files {
                push(out, format!("{i}  - path: {}", yaml_str(&f.path)));
                push(out, format!("{i}    starting_time:"));
                push(
                    out,
                    format!("{i}      nanoseconds_since_epoch: {}", f.starting_time_ns),
                );
                push(out, format!("{i}    duration:"));
                push(out, format!("{i}      nanoseconds: {}", f.duration_ns));
                push(out, format!("{i}    message_count: {}", f.message_count));
            }
        }
        push(out, format!("{i}custom_data: ~"));
        push(
            out,
            format!("{i}ros_distro: {}", yaml_str(&self.ros_distro)),
        );
    }
}

/// A YAML scalar: plain when that is unambiguous, else double-quoted with escapes.
pub(crate) fn yaml_str(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '/' | '_' | '-' | '.'))
        && !s.starts_with(['-', '.'])
        // Words YAML would read as something else than a string.
        && !matches!(
            s.to_ascii_lowercase().as_str(),
            "true" | "false" | "yes" | "no" | "on" | "off" | "null" | "~"
        )
        && s.parse::<f64>().is_err();
    if plain {
        return s.to_string();
    }
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\x{:02x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_yaml_has_the_v9_layout() {
        let m = BagMetadata {
            starting_time_ns: 5,
            duration_ns: 10,
            message_count: 3,
            topics: vec![TopicMetadata {
                name: "/harvester/plc/status".into(),
                type_name: "harvester_msgs/msg/PlcStatus".into(),
                serialization_format: "cdr".into(),
                offered_qos_profiles: vec![Qos::default()],
                type_description_hash: String::new(),
                message_count: 3,
            }],
            files: vec![FileMetadata {
                path: "b_0.mcap".into(),
                starting_time_ns: 5,
                duration_ns: 10,
                message_count: 3,
            }],
            ros_distro: "jazzy".into(),
        };
        let y = m.to_metadata_yaml();
        assert!(y.starts_with(
            "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
        ));
        assert!(y.contains("\n  topics_with_message_count:\n    - topic_metadata:\n        name: /harvester/plc/status\n"));
        assert!(y.contains("\n        offered_qos_profiles:\n          - history: keep_last\n            depth: 10\n"));
        assert!(y.contains("\n        type_description_hash: \"\"\n      message_count: 3\n"));
        assert!(y.contains("\n  relative_file_paths:\n    - b_0.mcap\n"));
        assert!(y.ends_with("  custom_data: ~\n  ros_distro: jazzy\n"));
        assert!(m.to_serialized_metadata().starts_with("version: 9\n"));
    }

    #[test]
    fn yaml_strings_are_quoted_when_needed() {
        assert_eq!(yaml_str("/a/b_c"), "/a/b_c");
        assert_eq!(yaml_str(""), "\"\"");
        assert_eq!(yaml_str("true"), "\"true\"");
        assert_eq!(yaml_str("12"), "\"12\"");
        assert_eq!(yaml_str("a: b"), "\"a: b\"");
        assert_eq!(yaml_str("q\"x"), "\"q\\\"x\"");
    }
}

//! ROS 2 QoS profiles as rosbag2 stores them: a YAML string in the MCAP channel metadata
//! (`offered_qos_profiles`) and a YAML list in `metadata.yaml` (version 9, enum names as
//! lower-case strings, "infinite" durations as `sec: 9223372036, nsec: 854775807`).
//!
//! Both forms are generated from one [`Qos`] value: `rosbags` silently yields 0 messages when
//! they differ (reference §6), so they must never be written from two sources.

use serde::Serialize;

/// History policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum History {
    /// Implementation default.
    SystemDefault,
    /// Keep the last `depth` samples.
    KeepLast,
    /// Keep every sample.
    KeepAll,
    /// Not known.
    Unknown,
}

/// Reliability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    /// Implementation default.
    SystemDefault,
    /// Retransmit until received.
    Reliable,
    /// Send once.
    BestEffort,
    /// Not known.
    Unknown,
}

/// Durability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Durability {
    /// Implementation default.
    SystemDefault,
    /// Late joiners get the last samples.
    TransientLocal,
    /// Late joiners get nothing old.
    Volatile,
    /// Not known.
    Unknown,
}

/// Liveliness policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Liveliness {
    /// Implementation default.
    SystemDefault,
    /// Asserted by the middleware.
    Automatic,
    /// Asserted by the publishing node (deprecated upstream).
    ManualByNode,
    /// Asserted by each publisher.
    ManualByTopic,
    /// Not known.
    Unknown,
}

/// A ROS duration in a QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct QosTime {
    /// Seconds.
    pub sec: i64,
    /// Nanoseconds.
    pub nsec: i64,
}

impl QosTime {
    /// What rclcpp calls "infinite" (`RMW_DURATION_INFINITE`), as rosbag2 writes it.
    pub const INFINITE: QosTime = QosTime {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
}

/// One offered QoS profile of a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Qos {
    /// History policy.
    pub history: History,
    /// History depth.
    pub depth: u32,
    /// Reliability policy.
    pub reliability: Reliability,
    /// Durability policy.
    pub durability: Durability,
    /// Deadline.
    pub deadline: QosTime,
    /// Lifespan.
    pub lifespan: QosTime,
    /// Liveliness policy.
    pub liveliness: Liveliness,
    /// Liveliness lease duration.
    pub liveliness_lease_duration: QosTime,
    /// Whether ROS namespace conventions are bypassed.
    pub avoid_ros_namespace_conventions: bool,
}

impl Default for Qos {
    /// rclcpp's default: reliable, keep last 10, volatile.
    fn default() -> Self {
        Qos::reliable(10)
    }
}

impl Qos {
    /// Reliable, volatile, keep last `depth` (rclcpp's `QoS(depth)`).
    pub fn reliable(depth: u32) -> Qos {
        Qos {
            history: History::KeepLast,
            depth,
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            deadline: QosTime::INFINITE,
            lifespan: QosTime::INFINITE,
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: QosTime::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }

    /// Best effort, keep last 5 (rclcpp's `SensorDataQoS`).
    pub fn sensor_data() -> Qos {
        Qos {
            reliability: Reliability::BestEffort,
            ..Qos::reliable(5)
        }
    }

    /// Reliable, transient local, keep last 1 (latched topics such as `/tf_static`).
    pub fn latched() -> Qos {
        Qos {
            durability: Durability::TransientLocal,
            ..Qos::reliable(1)
        }
    }

    /// The profile as YAML mapping lines, each prefixed by `indent` (the first line starts
    /// with `- ` in place of two spaces, as a list item).
    fn yaml_item(&self, indent: &str, out: &mut String) {
        let t = |name: &str, v: QosTime, out: &mut String| {
            out.push_str(&format!(
                "{indent}  {name}:\n{indent}    sec: {}\n{indent}    nsec: {}\n",
                v.sec, v.nsec
            ));
        };
        out.push_str(&format!(
            "{indent}- history: {}\n",
            history_name(self.history)
        ));
        out.push_str(&format!("{indent}  depth: {}\n", self.depth));
        out.push_str(&format!(
            "{indent}  reliability: {}\n",
            reliability_name(self.reliability)
        ));
        out.push_str(&format!(
            "{indent}  durability: {}\n",
            durability_name(self.durability)
        ));
        t("deadline", self.deadline, out);
        t("lifespan", self.lifespan, out);
        out.push_str(&format!(
            "{indent}  liveliness: {}\n",
            liveliness_name(self.liveliness)
        ));
        t(
            "liveliness_lease_duration",
            self.liveliness_lease_duration,
            out,
        );
        out.push_str(&format!(
            "{indent}  avoid_ros_namespace_conventions: {}\n",
            self.avoid_ros_namespace_conventions
        ));
    }
}

/// The channel-metadata form: the profile list as one YAML document (no trailing newline,
/// as yaml-cpp's `Dump` leaves it).
pub fn profiles_to_yaml_string(profiles: &[Qos]) -> String {
    if profiles.is_empty() {
        return "[]".to_string();
    }
    let mut out = String::new();
    for q in profiles {
        q.yaml_item("", &mut out);
    }
    out.truncate(out.trim_end().len());
    out
}

/// The `metadata.yaml` form: list items indented by `indent` (one line per key, newline
/// terminated). An empty list is written `[]` on the key's line by the caller.
pub(crate) fn profiles_to_yaml_block(profiles: &[Qos], indent: &str) -> String {
    let mut out = String::new();
    for q in profiles {
        q.yaml_item(indent, &mut out);
    }
    out
}

/// Parses `offered_qos_profiles` as rosbag2 writes it (v9 strings or the older integer
/// enums; any consistent indentation). Returns `None` for text this parser does not follow.
pub fn parse_profiles(text: &str) -> Option<Vec<Qos>> {
    let trimmed = text.trim();
    if trimmed.is_empty() || trimmed == "[]" || trimmed == "~" {
        return Some(Vec::new());
    }
    let mut profiles = Vec::new();
    let mut cur: Option<Qos> = None;
    let mut parent: Option<String> = None;
    let mut base_indent: Option<usize> = None;
    for raw in text.lines() {
        let line = raw.trim_end();
        if line.trim().is_empty() || line.trim_start().starts_with('#') {
            continue;
        }
        let indent = line.len() - line.trim_start().len();
        let mut body = line.trim_start();
        let mut key_indent = indent;
        if let Some(rest) = body.strip_prefix("- ") {
            if let Some(q) = cur.take() {
                profiles.push(q);
            }
            cur = Some(Qos::default());
            base_indent = Some(indent + 2);
            body = rest.trim_start();
            key_indent = indent + 2;
            parent = None;
        }
        let q = cur.as_mut()?;
        let (key, value) = body.split_once(':')?;
        let key = key.trim();
        let value = value.trim().trim_matches(|c| c == '"' || c == '\'');
        let nested = key_indent > base_indent?;
        if value.is_empty() {
            parent = Some(key.to_string());
            continue;
        }
        if nested {
            let field = match parent.as_deref()? {
                "deadline" => &mut q.deadline,
                "lifespan" => &mut q.lifespan,
                "liveliness_lease_duration" => &mut q.liveliness_lease_duration,
                _ => continue,
            };
            let v: i64 = value.parse().ok()?;
            match key {
                "sec" => field.sec = v,
                "nsec" => field.nsec = v,
                _ => {}
            }
            continue;
        }
        parent = None;
        match key {
            "history" => q.history = parse_enum(value, HISTORY)?,
            "depth" => q.depth = value.parse().ok()?,
            "reliability" => q.reliability = parse_enum(value, RELIABILITY)?,
            "durability" => q.durability = parse_enum(value, DURABILITY)?,
            "liveliness" => q.liveliness = parse_enum(value, LIVELINESS)?,
            "avoid_ros_namespace_conventions" => {
                q.avoid_ros_namespace_conventions = matches!(value, "true" | "True" | "1")
            }
            _ => {}
        }
    }
    if let Some(q) = cur.take() {
        profiles.push(q);
    }
    Some(profiles)
}

/// (name, rmw integer value, variant) tables; rmw numbers the enums 0 = system default.
const HISTORY: &[(&str, i64, History)] = &[
    ("system_default", 0, History::SystemDefault),
    ("keep_last", 1, History::KeepLast),
    ("keep_all", 2, History::KeepAll),
    ("unknown", 3, History::Unknown),
];
const RELIABILITY: &[(&str, i64, Reliability)] = &[
    ("system_default", 0, Reliability::SystemDefault),
    ("reliable", 1, Reliability::Reliable),
    ("best_effort", 2, Reliability::BestEffort),
    ("unknown", 3, Reliability::Unknown),
];
const DURABILITY: &[(&str, i64, Durability)] = &[
    ("system_default", 0, Durability::SystemDefault),
    ("transient_local", 1, Durability::TransientLocal),
    ("volatile", 2, Durability::Volatile),
    ("unknown", 3, Durability::Unknown),
];
const LIVELINESS: &[(&str, i64, Liveliness)] = &[
    ("system_default", 0, Liveliness::SystemDefault),
    ("automatic", 1, Liveliness::Automatic),
    ("manual_by_node", 2, Liveliness::ManualByNode),
    ("manual_by_topic", 3, Liveliness::ManualByTopic),
    ("unknown", 4, Liveliness::Unknown),
];

fn parse_enum<T: Copy>(value: &str, table: &[(&str, i64, T)]) -> Option<T> {
    let lower = value.to_ascii_lowercase();
    let number: Option<i64> = value.parse().ok();
    table
        .iter()
        .find(|(name, n, _)| *name == lower || Some(*n) == number)
        .map(|(_, _, v)| *v)
}

fn name_of<T: PartialEq + Copy>(v: T, table: &[(&'static str, i64, T)]) -> &'static str {
    table
        .iter()
        .find(|(_, _, t)| *t == v)
        .map_or("unknown", |(n, _, _)| n)
}

fn history_name(v: History) -> &'static str {
    name_of(v, HISTORY)
}
fn reliability_name(v: Reliability) -> &'static str {
    name_of(v, RELIABILITY)
}
fn durability_name(v: Durability) -> &'static str {
    name_of(v, DURABILITY)
}
fn liveliness_name(v: Liveliness) -> &'static str {
    name_of(v, LIVELINESS)
}

impl std::fmt::Display for Qos {
    /// Short form for `twin bag info`: `reliable, volatile, keep_last 10`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}, {}, {}",
            reliability_name(self.reliability),
            durability_name(self.durability),
            history_name(self.history)
        )?;
        if self.history == History::KeepLast {
            write!(f, " {}", self.depth)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_form_parses_back_to_the_same_profiles() {
        let profiles = [Qos::default(), Qos::sensor_data(), Qos::latched()];
        let text = profiles_to_yaml_string(&profiles);
        assert!(text.starts_with("- history: keep_last\n  depth: 10\n  reliability: reliable"));
        assert!(!text.ends_with('\n'));
        assert_eq!(parse_profiles(&text).as_deref(), Some(&profiles[..]));
        let block = profiles_to_yaml_block(&profiles, "          ");
        assert_eq!(parse_profiles(&block).as_deref(), Some(&profiles[..]));
    }

    #[test]
    fn old_integer_form_and_odd_text() {
        let v8 = "- history: 1\n  depth: 7\n  reliability: 2\n  durability: 1\n  deadline:\n    sec: 1\n    nsec: 2\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false";
        let p = parse_profiles(v8).expect("v8 form");
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].depth, 7);
        assert_eq!(p[0].reliability, Reliability::BestEffort);
        assert_eq!(p[0].durability, Durability::TransientLocal);
        assert_eq!(p[0].deadline, QosTime { sec: 1, nsec: 2 });
        assert_eq!(parse_profiles(""), Some(vec![]));
        assert_eq!(parse_profiles("not: [yaml"), None);
        assert_eq!(parse_profiles("- history: sometimes"), None);
    }
}

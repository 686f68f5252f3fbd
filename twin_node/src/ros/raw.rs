//! Pre-serialized CDR on DDS, for `twin replay` (publishing a bag's payloads) and `twin record`
//! (storing what arrives): no decode, no re-encode, so any message type passes through.
//!
//! - Publishing: ros2-client's [`ros2_client::Publisher`] always serializes with RustDDS's
//!   `CDRSerializerAdapter` (little endian, header `00 01 00 00` written by RustDDS). A
//!   [`RawCdr`] serializes as a CDR *tuple* of bytes, which the CDR serializer writes with no
//!   length prefix and no padding (alignment 1): the body goes out byte for byte, so the
//!   publisher stays a node publisher (listed in the ROS graph). Only little-endian CDR
//!   (`00 01`) can go this way; [`RawCdr::is_cdr_le`] tells.
//! - Receiving: [`RawCdrAdapter`] is a RustDDS `DeserializerAdapter` that keeps the body and
//!   puts the representation identifier back in front. The two option bytes are not handed to
//!   adapters by RustDDS; they are stored as 0 (what every ROS 2 RMW sends for plain CDR).
//!
//! Also here: ROS ↔ DDS type names and the QoS conversions between bag metadata
//! ([`bags::Qos`]), ros2-client profiles and what DDS discovery announces.

use bags::qos::{Durability, History, Liveliness, QosTime, Reliability};
use bags::Qos;
use ros2_client::qos::{
    Durability as RDurability, History as RHistory, Liveliness as RLiveliness, WhenFull,
};
use ros2_client::QosProfile;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter};
use rustdds::RepresentationIdentifier;
use serde::ser::SerializeTuple;
use std::time::Duration;

/// The encapsulation header of little-endian plain CDR, as rosbag2 stores it.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// One CDR payload with its 4-byte encapsulation header, as a bag stores it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

impl RawCdr {
    /// Whether the payload is little-endian plain CDR (the only kind [`serde::Serialize`]
    /// reproduces exactly).
    pub fn is_cdr_le(&self) -> bool {
        self.0.len() >= 4 && self.0[..2] == CDR_LE_HEADER[..2]
    }

    /// The payload after the encapsulation header.
    pub fn body(&self) -> &[u8] {
        self.0.get(4..).unwrap_or_default()
    }
}

impl serde::Serialize for RawCdr {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // A tuple: CDR writes neither a length nor padding, so the body is copied verbatim.
        let body = self.body();
        let mut t = s.serialize_tuple(body.len())?;
        for b in body {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

/// RustDDS adapter that receives any payload as [`RawCdr`].
pub struct RawCdrAdapter;

/// The decoder of [`RawCdrAdapter`].
#[derive(Clone, Copy)]
pub struct RawCdrDecoder;

impl DeserializerAdapter<RawCdr> for RawCdrAdapter {
    type Error = std::convert::Infallible;
    type Decoded = RawCdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        // Every representation: the bytes are stored, not interpreted.
        const ALL: [RepresentationIdentifier; 4] = [
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
            RepresentationIdentifier::CDR2_LE,
            RepresentationIdentifier::CDR2_BE,
        ];
        &ALL
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl<'de> Decode<'de, RawCdr> for RawCdrDecoder {
    type Error = std::convert::Infallible;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, Self::Error> {
        let mut v = Vec::with_capacity(input_bytes.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input_bytes);
        Ok(RawCdr(v))
    }
}

impl DefaultDecoder<RawCdr> for RawCdrAdapter {
    type Decoder = RawCdrDecoder;
    const DECODER: RawCdrDecoder = RawCdrDecoder;
}

/// `(package, Name)` of a ROS type name `pkg/msg/Name`; `None` for anything else (services,
/// actions, malformed names), which ros2-client cannot publish as a message topic.
pub fn ros_type_parts(type_name: &str) -> Option<(&str, &str)> {
    let mut it = type_name.split('/');
    match (it.next(), it.next(), it.next(), it.next()) {
        (Some(pkg), Some("msg"), Some(name), None) if !pkg.is_empty() && !name.is_empty() => {
            Some((pkg, name))
        }
        _ => None,
    }
}

/// The ROS type name of a DDS type name (`pkg::msg::dds_::Name_` → `pkg/msg/Name`).
pub fn ros_type_of_dds(dds_type: &str) -> Option<String> {
    let (pkg, rest) = dds_type.split_once("::msg::dds_::")?;
    let name = rest.strip_suffix('_')?;
    if pkg.is_empty() || name.is_empty() || pkg.contains(':') || name.contains(':') {
        return None;
    }
    Some(format!("{pkg}/msg/{name}"))
}

/// The ROS topic name of a DDS topic (`rt/harvester/plc/status` → `/harvester/plc/status`);
/// `None` for service, action-internal and DDS-internal topics.
pub fn ros_topic_of_dds(dds_topic: &str) -> Option<String> {
    let rest = dds_topic.strip_prefix("rt/")?;
    (!rest.is_empty()).then(|| format!("/{rest}"))
}

fn qos_time(d: QosTime) -> Option<Duration> {
    // Negative or "infinite" (as rosbag2 writes it, or 0 = unset in older bags) = no limit.
    if d == QosTime::INFINITE || d.sec < 0 || d.nsec < 0 || (d.sec == 0 && d.nsec == 0) {
        return None;
    }
    let d = Duration::from_secs(d.sec as u64) + Duration::from_nanos(d.nsec as u64);
    // Values near rclcpp's "infinite" (2^63 ns) are infinite too.
    (d < Duration::from_secs(1 << 32)).then_some(d)
}

fn dds_time(d: rustdds::Duration) -> QosTime {
    if d == rustdds::Duration::INFINITE {
        return QosTime::INFINITE;
    }
    let ns = d.to_nanoseconds().max(0);
    QosTime {
        sec: ns / 1_000_000_000,
        nsec: ns % 1_000_000_000,
    }
}

/// Depth used where the bag gives none (history unknown, keep-all, depth 0): rclcpp's default.
pub const FALLBACK_DEPTH: usize = 10;

/// How [`publisher_qos`] departs from what a bag recorded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum QosNote {
    /// A policy the bag leaves open was filled in (e.g. history `unknown` in rosbag2 bags).
    Filled(String),
    /// The recorded QoS could not be used; the fallback profile applies.
    Fallback(String),
}

/// The publisher profile for a bag topic's offered QoS, and how it differs from what was
/// recorded (if it does). `None` or an empty list: reliable, volatile, keep last 10.
pub fn publisher_qos(offered: Option<&[Qos]>) -> (QosProfile, Option<QosNote>) {
    let reliable = || {
        QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .durability(RDurability::Volatile)
            .history(RHistory::KeepLast {
                depth: FALLBACK_DEPTH,
            })
    };
    let profiles = match offered {
        Some(p) if !p.is_empty() => p,
        Some(_) | None => {
            return (
                reliable(),
                Some(QosNote::Fallback(
                    "the bag records no offered QoS: using reliable, volatile, keep last 10".into(),
                )),
            )
        }
    };
    let q = profiles[0];
    if profiles
        .iter()
        .any(|p| p.reliability != q.reliability || p.durability != q.durability)
    {
        return (
            reliable(),
            Some(QosNote::Fallback(format!(
                "the bag records {} publishers with different QoS: using reliable, volatile, keep last 10",
                profiles.len()
            ))),
        );
    }
    let mut note = Vec::new();
    let mut p = QosProfile::publisher_default();
    p = match q.reliability {
        Reliability::BestEffort => p.reliability_best_effort(),
        Reliability::Reliable => p.reliability_reliable(WhenFull::DEFAULT),
        other => {
            note.push(format!(
                "reliability {} → reliable",
                format!("{other:?}").to_lowercase()
            ));
            p.reliability_reliable(WhenFull::DEFAULT)
        }
    };
    p = match q.durability {
        Durability::TransientLocal => p.durability(RDurability::TransientLocal),
        Durability::Volatile => p.durability(RDurability::Volatile),
        other => {
            note.push(format!(
                "durability {} → volatile",
                format!("{other:?}").to_lowercase()
            ));
            p.durability(RDurability::Volatile)
        }
    };
    p = match q.history {
        History::KeepLast if q.depth > 0 => p.history(RHistory::KeepLast {
            depth: q.depth as usize,
        }),
        History::KeepAll => p.history(RHistory::KeepAll),
        other => {
            note.push(format!(
                "history {}, depth {} → keep last {FALLBACK_DEPTH}",
                format!("{other:?}").to_lowercase(),
                q.depth
            ));
            p.history(RHistory::KeepLast {
                depth: FALLBACK_DEPTH,
            })
        }
    };
    p = p
        .deadline(qos_time(q.deadline))
        .lifespan(qos_time(q.lifespan))
        .liveliness_lease(qos_time(q.liveliness_lease_duration))
        .liveliness(match q.liveliness {
            Liveliness::ManualByTopic => RLiveliness::ManualByTopic,
            _ => RLiveliness::Automatic,
        });
    let note = (!note.is_empty()).then(|| QosNote::Filled(note.join(", ")));
    (p, note)
}

/// The offered QoS of a discovered DDS writer, as rosbag2 records it: DDS discovery does not
/// announce a writer's history, so history is `unknown` with depth 0 (as in `ros2 bag record`
/// bags); unset policies take their DDS defaults (writers: reliable, volatile, automatic).
pub fn offered_qos(w: &rustdds::discovery::PublicationBuiltinTopicData) -> Qos {
    use rustdds::policy;
    let reliability = match w.reliability {
        Some(policy::Reliability::BestEffort) => Reliability::BestEffort,
        Some(policy::Reliability::Reliable { .. }) | None => Reliability::Reliable,
    };
    let durability = match w.durability {
        Some(policy::Durability::Volatile) | None => Durability::Volatile,
        Some(_) => Durability::TransientLocal,
    };
    let (liveliness, lease) = match w.liveliness {
        Some(policy::Liveliness::Automatic { lease_duration }) => {
            (Liveliness::Automatic, dds_time(lease_duration))
        }
        Some(policy::Liveliness::ManualByParticipant { lease_duration }) => {
            (Liveliness::ManualByNode, dds_time(lease_duration))
        }
        Some(policy::Liveliness::ManualByTopic { lease_duration }) => {
            (Liveliness::ManualByTopic, dds_time(lease_duration))
        }
        None => (Liveliness::Automatic, QosTime::INFINITE),
    };
    Qos {
        history: History::Unknown,
        depth: 0,
        reliability,
        durability,
        deadline: w.deadline.map_or(QosTime::INFINITE, |d| dds_time(d.0)),
        lifespan: w
            .lifespan
            .map_or(QosTime::INFINITE, |l| dds_time(l.duration)),
        liveliness,
        liveliness_lease_duration: lease,
        avoid_ros_namespace_conventions: false,
    }
}

/// Nanoseconds since the Unix epoch of an RTPS timestamp.
pub fn timestamp_ns(t: rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    let secs = ticks >> 32;
    let frac = ticks & 0xFFFF_FFFF;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::harvester_msgs::PlcStatus;
    use msgs::std_msgs::Header;
    use rustdds::no_key::SerializerAdapter;

    #[test]
    fn raw_payload_goes_out_byte_for_byte() {
        let m = PlcStatus {
            header: Header::new(
                msgs::builtin_interfaces::Time::from_nanos(1_500_000_000),
                "hitch_link",
            ),
            sequence_number: 7,
            draught_force_n: 4520.5,
            vibration_state: 1,
            ..Default::default()
        };
        let cdr = msgs::to_cdr(&m).unwrap();
        let raw = RawCdr(cdr.clone());
        assert!(raw.is_cdr_le());
        let out = rustdds::CDRSerializerAdapter::<RawCdr>::to_bytes(&raw).unwrap();
        assert_eq!(&out[..], &cdr[4..], "the body is copied verbatim");
        // And the receiving adapter restores the bag form.
        let back = RawCdrDecoder
            .decode_bytes(&out, RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert_eq!(back.0, cdr);
        assert!(!RawCdr(vec![0, 0, 0, 0, 1]).is_cdr_le());
    }

    #[test]
    fn type_and_topic_names_map_between_ros_and_dds() {
        assert_eq!(
            ros_type_parts("harvester_msgs/msg/PlcStatus"),
            Some(("harvester_msgs", "PlcStatus"))
        );
        assert_eq!(ros_type_parts("example/srv/Add_Request"), None);
        assert_eq!(ros_type_parts("PlcStatus"), None);
        assert_eq!(
            ros_type_of_dds("harvester_msgs::msg::dds_::PlcStatus_").as_deref(),
            Some("harvester_msgs/msg/PlcStatus")
        );
        assert_eq!(
            ros_type_of_dds("rcl_interfaces::srv::dds_::GetParameters_Request_"),
            None
        );
        assert_eq!(
            ros_topic_of_dds("rt/harvester/plc/status").as_deref(),
            Some("/harvester/plc/status")
        );
        assert_eq!(
            ros_topic_of_dds("rq/harvester/twin/get_parametersRequest"),
            None
        );
        assert_eq!(ros_topic_of_dds("ros_discovery_info"), None);
    }

    #[test]
    fn bag_qos_becomes_the_publisher_profile() {
        let (p, note) = publisher_qos(Some(&[Qos::sensor_data()]));
        assert_eq!(p.reliability, ros2_client::qos::Reliability::BestEffort);
        assert_eq!(p.history, RHistory::KeepLast { depth: 5 });
        assert_eq!(p.deadline, None);
        assert!(note.is_none());
        let (p, note) = publisher_qos(Some(&[Qos::latched()]));
        assert_eq!(p.durability, RDurability::TransientLocal);
        assert!(note.is_none());
        // rosbag2-recorded profiles: history unknown, depth 0.
        let rec = Qos {
            history: History::Unknown,
            depth: 0,
            ..Qos::sensor_data()
        };
        let (p, note) = publisher_qos(Some(&[rec]));
        assert_eq!(p.history, RHistory::KeepLast { depth: 10 });
        assert!(matches!(note, Some(QosNote::Filled(n)) if n.contains("keep last 10")));
        let (p, note) = publisher_qos(None);
        assert!(matches!(
            p.reliability,
            ros2_client::qos::Reliability::Reliable { .. }
        ));
        assert!(matches!(note, Some(QosNote::Fallback(_))));
        let (_, note) = publisher_qos(Some(&[Qos::sensor_data(), Qos::reliable(10)]));
        assert!(matches!(note, Some(QosNote::Fallback(n)) if n.contains("different QoS")));
    }

    #[test]
    fn rtps_timestamps_convert_to_unix_nanoseconds() {
        let t = rustdds::Timestamp::from_ticks((1_700_000_000u64 << 32) | (1u64 << 31));
        assert_eq!(timestamp_ns(t), 1_700_000_000_500_000_000);
    }
}

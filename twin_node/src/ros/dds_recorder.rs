//! `twin record OUT_DIR`: a DDS recorder like `ros2 bag record`, writing the rosbag2/MCAP
//! layout of `twin run --record` (the `bags` writer: `ros2msg` schemas from the `msgs` crate,
//! `offered_qos_profiles`, zstd chunks, a flush at least once a wall second).
//!
//! - Topics: the twin's (`<ns>/plc/status`, `<ns>/plc/cmd/vibration`, `<ns>/plc/cmd/speed`,
//!   `<ns>/tool/wrench`, `/clock`, `/diagnostics`) by default, `--topics` to choose, or `--all`
//!   for every `rt/` topic that DDS discovery shows. A topic is subscribed once a publisher
//!   of it is discovered, and added to the bag with its first message (an empty topic would
//!   make `rosbags` count wrong). Types need a schema: those the `msgs` crate knows; others
//!   are skipped with a warning (DDS peers such as RustDDS send no type information).
//! - QoS, adapted to the discovered publishers as rosbag2 does: a reliable subscription
//!   where every publisher of the topic is reliable (nothing is lost to the recorder), best
//!   effort otherwise (best effort matches both kinds of publisher); transient local only
//!   where every publisher is. The recorded `offered_qos_profiles` is what the publishers
//!   offer; DDS discovery does not announce a writer's history, so history is `unknown` with
//!   depth 0, as in `ros2 bag record` bags. A publisher that appears later with a QoS the
//!   subscription cannot match is reported, not recorded.
//! - Payloads are stored as received (raw CDR, [`super::raw::RawCdrAdapter`]); log time is the
//!   receive time, publish time the sample's source timestamp (receive time without one).
//! - SIGINT/SIGTERM or `--duration` (wall seconds) finish the bag (summary, footer,
//!   `metadata.yaml`); a killed recorder leaves what `twin bag recover` restores.

use super::discovery::{self, DiscoveryRange};
use super::raw::{self, RawCdr, RawCdrAdapter};
use super::topics;
use crate::record::topic_name;
use anyhow::{bail, Context as _, Result};
use bags::qos::{Durability, Reliability};
use bags::{BagWriter, Qos, TopicId, WriterOptions};
use rustdds::no_key::SimpleDataReader;
use rustdds::{policy, DomainParticipant, QosPolicyBuilder, Subscriber, TopicKind};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Arguments of `twin record`.
#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    /// The bag directory to write (must not exist, or be empty).
    pub out: PathBuf,
    /// Only these topics (absolute, or relative to --namespace) [default: every topic of the twin].
    #[arg(long, num_args = 1.., conflicts_with = "all")]
    pub topics: Vec<String>,
    /// Every topic DDS discovery finds (of message types the twin has schemas for).
    #[arg(long)]
    pub all: bool,
    /// Stop after this many wall seconds (default: until SIGINT/SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Namespace of the twin's topics.
    #[arg(long, default_value = "/harvester")]
    pub namespace: String,
    /// DDS discovery range: localhost (default, as ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
    /// or subnet. The environment variable is honoured when the flag is absent.
    #[arg(long, env = "ROS_AUTOMATIC_DISCOVERY_RANGE")]
    pub discovery: Option<String>,
}

/// The twin's topics under `namespace` (the default selection).
pub fn twin_topics(namespace: &str) -> Vec<String> {
    [
        topics::PLC_STATUS,
        topics::CMD_VIBRATION,
        topics::CMD_SPEED,
        topics::TOOL_WRENCH,
        topics::CLOCK,
        topics::DIAGNOSTICS,
    ]
    .iter()
    .map(|t| topic_name(namespace, t))
    .collect()
}

/// Which topics to record.
#[derive(Clone, Debug)]
pub enum Selection {
    /// Exactly these ROS topic names.
    Topics(BTreeSet<String>),
    /// Every discovered `rt/` topic.
    All,
}

impl Selection {
    fn wants(&self, topic: &str) -> bool {
        match self {
            Selection::Topics(t) => t.contains(topic),
            Selection::All => true,
        }
    }
}

/// What to record and how.
#[derive(Clone, Debug)]
pub struct RecordOptions {
    /// The bag directory.
    pub out: PathBuf,
    /// Topics.
    pub selection: Selection,
    /// Wall seconds to record (None: until stopped).
    pub duration_s: Option<f64>,
    /// Who may discover the recorder.
    pub discovery: DiscoveryRange,
    /// DDS domain.
    pub domain_id: u16,
}

/// One recorded topic in the summary.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RecordedTopic {
    /// ROS type name.
    pub type_name: String,
    /// Messages written.
    pub messages: u64,
    /// Reliability of the subscription.
    pub subscription: String,
}

/// What a recording wrote.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RecordSummary {
    /// The bag directory.
    pub dir: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Wall seconds recorded.
    pub wall_s: f64,
    /// Log-time span of the bag, s.
    pub bag_s: f64,
    /// Subscribed topics.
    pub topics: BTreeMap<String, RecordedTopic>,
    /// Discovered topics not recorded, with the reason.
    pub skipped: BTreeMap<String, String>,
    /// Selected topics that never had a publisher.
    pub never_seen: Vec<String>,
}

/// A subscribed topic.
struct Sub {
    type_name: String,
    schema: String,
    reader: SimpleDataReader<RawCdr, RawCdrAdapter>,
    reliable: bool,
    transient_local: bool,
    offered: Qos,
    bag_topic: Option<TopicId>,
    count: u64,
    /// Writers already checked against the subscription's QoS.
    checked: BTreeSet<rustdds::GUID>,
}

/// The profile recorded for a topic: its publishers' common profile, or (when they differ)
/// the least strict one, which is what the subscription uses.
fn common_offer(offers: &[Qos]) -> Qos {
    let mut q = offers[0];
    if offers
        .iter()
        .any(|o| o.reliability == Reliability::BestEffort)
    {
        q.reliability = Reliability::BestEffort;
    }
    if offers.iter().any(|o| o.durability == Durability::Volatile) {
        q.durability = Durability::Volatile;
    }
    q
}

struct Recorder {
    dp: DomainParticipant,
    subscriber: Subscriber,
    selection: Selection,
    subs: BTreeMap<String, Sub>,
    skipped: BTreeMap<String, String>,
    writer: BagWriter,
}

impl Recorder {
    /// Subscribes to newly discovered topics; reports publishers a subscription cannot match.
    fn scan(&mut self) -> Result<()> {
        let mut found: BTreeMap<String, Vec<(rustdds::GUID, String, Qos)>> = BTreeMap::new();
        for w in self.dp.discovered_writers() {
            let p = &w.publication_topic_data;
            let Some(topic) = raw::ros_topic_of_dds(&p.topic_name) else {
                continue;
            };
            if !self.selection.wants(&topic) {
                continue;
            }
            found
                .entry(topic)
                .or_default()
                .push((p.key, p.type_name.clone(), raw::offered_qos(p)));
        }
        for (topic, writers) in found {
            if self.skipped.contains_key(&topic) {
                continue;
            }
            if let Some(sub) = self.subs.get_mut(&topic) {
                for (guid, _, q) in &writers {
                    if sub.checked.insert(*guid)
                        && ((sub.reliable && q.reliability == Reliability::BestEffort)
                            || (sub.transient_local && q.durability == Durability::Volatile))
                    {
                        tracing::warn!(
                            "{topic}: a publisher offering {q} joined after the subscription \
                             ({}) was made; it does not match and is not recorded",
                            if sub.reliable {
                                "reliable"
                            } else {
                                "best effort"
                            }
                        );
                    }
                }
                continue;
            }
            let dds_type = &writers[0].1;
            if let Some(other) = writers.iter().find(|w| &w.1 != dds_type) {
                self.skip(
                    &topic,
                    format!(
                        "publishers disagree on the type ({dds_type} vs {})",
                        other.1
                    ),
                );
                continue;
            }
            let Some(type_name) = raw::ros_type_of_dds(dds_type) else {
                self.skip(
                    &topic,
                    format!("DDS type {dds_type} is not a ROS message type"),
                );
                continue;
            };
            let schema = match msgs::ros2msg_schema(&type_name) {
                Ok(s) => s,
                Err(e) => {
                    tracing::debug!("schema of {type_name}: {e}");
                    self.skip(
                        &topic,
                        format!("the twin has no message definition of {type_name}, and a bag needs its schema"),
                    );
                    continue;
                }
            };
            let offers: Vec<Qos> = writers.iter().map(|w| w.2).collect();
            let offered = common_offer(&offers);
            let reliable = offered.reliability == Reliability::Reliable;
            let transient_local = offered.durability == Durability::TransientLocal;
            let qos = QosPolicyBuilder::new()
                .reliability(if reliable {
                    policy::Reliability::Reliable {
                        max_blocking_time: rustdds::Duration::from_millis(100),
                    }
                } else {
                    policy::Reliability::BestEffort
                })
                .durability(if transient_local {
                    policy::Durability::TransientLocal
                } else {
                    policy::Durability::Volatile
                })
                // Deep: the loop polls every few ms, and nothing may be dropped in between.
                .history(policy::History::KeepLast { depth: 1000 })
                .build();
            let t = self
                .dp
                .create_topic(
                    format!("rt{topic}"),
                    dds_type.clone(),
                    &qos,
                    TopicKind::NoKey,
                )
                .with_context(|| format!("creating topic {topic}"))?;
            let reader = self
                .subscriber
                .create_simple_datareader_no_key::<RawCdr, RawCdrAdapter>(&t, Some(qos))
                .with_context(|| format!("subscribing to {topic}"))?;
            tracing::info!(
                "recording {topic} ({type_name}), {} subscription; publishers offer {offered}",
                if reliable { "reliable" } else { "best-effort" }
            );
            self.subs.insert(
                topic,
                Sub {
                    type_name,
                    schema,
                    reader,
                    reliable,
                    transient_local,
                    offered,
                    bag_topic: None,
                    count: 0,
                    checked: writers.iter().map(|w| w.0).collect(),
                },
            );
        }
        Ok(())
    }

    fn skip(&mut self, topic: &str, why: String) {
        tracing::warn!("not recording {topic}: {why}");
        self.skipped.insert(topic.to_string(), why);
    }

    /// Takes every sample waiting and writes them in receive-time order.
    fn drain(&mut self) -> Result<()> {
        let mut batch: Vec<(u64, u64, String, RawCdr)> = Vec::new();
        for (topic, sub) in &self.subs {
            sub.reader.drain_read_notifications();
            loop {
                match sub.reader.try_take_one() {
                    Ok(Some(dcc)) => {
                        let log = raw::timestamp_ns(dcc.receive_instant);
                        let publish = dcc.source_timestamp().map_or(log, raw::timestamp_ns);
                        batch.push((log, publish, topic.clone(), dcc.into_value()));
                    }
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!("{topic}: a sample could not be read: {e}");
                        break;
                    }
                }
            }
        }
        batch.sort_by_key(|b| b.0);
        for (log, publish, topic, data) in batch {
            let sub = self.subs.get_mut(&topic).expect("taken from subs");
            let id = match sub.bag_topic {
                Some(id) => id,
                None => *sub.bag_topic.insert(self.writer.add_topic(
                    &topic,
                    &sub.type_name,
                    &sub.schema,
                    &sub.offered,
                )?),
            };
            self.writer
                .write_with_publish_time(id, log, publish, &data.0)?;
            sub.count += 1;
        }
        Ok(())
    }
}

/// Records until `stop` is set or the duration ends; finishes the bag in every case once it
/// was created.
pub fn record(o: &RecordOptions, stop: &AtomicBool) -> Result<RecordSummary> {
    if let Some(d) = o.duration_s {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d} must be a positive number of seconds");
        }
    }
    let writer = BagWriter::create(&o.out, WriterOptions::default())
        .with_context(|| format!("creating the bag {}", o.out.display()))?;
    let dp = discovery::participant(o.discovery, o.domain_id)?;
    let subscriber = dp
        .create_subscriber(&QosPolicyBuilder::new().build())
        .context("creating the DDS subscriber")?;
    let mut r = Recorder {
        dp,
        subscriber,
        selection: o.selection.clone(),
        subs: BTreeMap::new(),
        skipped: BTreeMap::new(),
        writer,
    };
    tracing::info!(
        "recording to {} ({}), domain {}, discovery {}",
        o.out.display(),
        match &o.selection {
            Selection::All => "every discovered topic".to_string(),
            Selection::Topics(t) => t.iter().cloned().collect::<Vec<_>>().join(", "),
        },
        o.domain_id,
        o.discovery
    );
    let t0 = Instant::now();
    let until = o.duration_s.map(|d| t0 + Duration::from_secs_f64(d));
    let mut next_scan = t0;
    let mut failure = None;
    loop {
        let now = Instant::now();
        if stop.load(Ordering::SeqCst) || until.is_some_and(|u| now >= u) {
            break;
        }
        let step = (|| -> Result<()> {
            if now >= next_scan {
                r.scan()?;
                next_scan = now + Duration::from_millis(200);
            }
            r.drain()?;
            r.writer.tick()?;
            Ok(())
        })();
        if let Err(e) = step {
            tracing::error!("recording stopped: {e:#}");
            failure = Some(e);
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // What arrived up to the stop.
    if failure.is_none() {
        if let Err(e) = r.drain() {
            failure = Some(e);
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let Recorder {
        subs,
        skipped,
        writer,
        subscriber,
        dp,
        ..
    } = r;
    let topics: BTreeMap<String, RecordedTopic> = subs
        .iter()
        .map(|(name, s)| {
            (
                name.clone(),
                RecordedTopic {
                    type_name: s.type_name.clone(),
                    messages: s.count,
                    subscription: if s.reliable {
                        "reliable"
                    } else {
                        "best_effort"
                    }
                    .into(),
                },
            )
        })
        .collect();
    let never_seen = match &o.selection {
        Selection::Topics(t) => t
            .iter()
            .filter(|t| !subs.contains_key(*t) && !skipped.contains_key(*t))
            .cloned()
            .collect(),
        Selection::All => Vec::new(),
    };
    // Readers before the subscriber and participant, as RustDDS wants.
    drop(subs);
    drop(subscriber);
    let written = writer
        .finish()
        .with_context(|| format!("finishing the bag {}", o.out.display()))?;
    drop(dp);
    if let Some(e) = failure {
        return Err(e.context(format!(
            "recording to {} failed; the bag holds what was written before",
            written.dir.display()
        )));
    }
    let m = &written.metadata;
    Ok(RecordSummary {
        dir: written.dir.clone(),
        messages: m.message_count,
        wall_s,
        bag_s: m.duration_ns as f64 * 1e-9,
        topics,
        skipped,
        never_seen,
    })
}

/// Runs `twin record`.
pub fn run(a: RecordArgs) -> Result<()> {
    let selection = if a.all {
        Selection::All
    } else if a.topics.is_empty() {
        Selection::Topics(twin_topics(&a.namespace).into_iter().collect())
    } else {
        let mut set = BTreeSet::new();
        for t in &a.topics {
            let name = topic_name(&a.namespace, t);
            if ros2_client::Name::parse(&name).is_err() {
                bail!("--topics {t}: {name} is not a valid ROS topic name (e.g. /harvester/plc/status)");
            }
            set.insert(name);
        }
        Selection::Topics(set)
    };
    let o = RecordOptions {
        out: a.out.clone(),
        selection,
        duration_s: a.duration,
        discovery: DiscoveryRange::resolve(a.discovery.as_deref())?,
        domain_id: discovery::domain_id(std::env::var("ROS_DOMAIN_ID").ok().as_deref())?,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let s = record(&o, &stop)?;
    println!(
        "recorded {} messages on {} topics ({:.3} s of log time) in {:.1} s to {}",
        s.messages,
        s.topics.values().filter(|t| t.messages > 0).count(),
        s.bag_s,
        s.wall_s,
        s.dir.display()
    );
    for (name, t) in &s.topics {
        println!(
            "  {name}: {} messages ({}, {} subscription)",
            t.messages, t.type_name, t.subscription
        );
    }
    for (name, why) in &s.skipped {
        println!("  {name}: not recorded ({why})");
    }
    if !s.never_seen.is_empty() {
        println!("  no publisher seen on: {}", s.never_seen.join(", "));
    }
    println!(
        "record summary: {}",
        serde_json::to_string(&s).unwrap_or_default()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_topics_are_the_twins() {
        let t = twin_topics("/tractor");
        assert!(t.contains(&"/tractor/plc/status".to_string()));
        assert!(t.contains(&"/tractor/plc/cmd/speed".to_string()));
        assert!(t.contains(&"/clock".to_string()));
        assert!(t.contains(&"/diagnostics".to_string()));
        assert_eq!(t.len(), 6);
    }

    #[test]
    fn mixed_publishers_record_the_least_strict_offer() {
        let q = common_offer(&[Qos::reliable(10), Qos::sensor_data()]);
        assert_eq!(q.reliability, Reliability::BestEffort);
        let q = common_offer(&[Qos::latched(), Qos::latched()]);
        assert_eq!(q.durability, Durability::TransientLocal);
        let q = common_offer(&[Qos::latched(), Qos::reliable(1)]);
        assert_eq!(q.durability, Durability::Volatile);
    }

    #[test]
    fn bad_duration_is_refused_before_anything_is_created() {
        let out = std::env::temp_dir().join(format!("twin-rec-bad-{}", std::process::id()));
        let o = RecordOptions {
            out: out.clone(),
            selection: Selection::All,
            duration_s: Some(f64::NAN),
            discovery: DiscoveryRange::Localhost,
            domain_id: 0,
        };
        let e = record(&o, &AtomicBool::new(false)).unwrap_err().to_string();
        assert!(e.contains("--duration"), "{e}");
        assert!(!out.exists());
    }
}

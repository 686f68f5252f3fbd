//! DDS replay of a bag (`twin replay BAG [--rate R] [--clock] [--topics T ...]`), like
//! `ros2 bag play`: every topic is re-published under its recorded name and type, with the QoS
//! recorded in the bag's `offered_qos_profiles`, on the schedule of the messages' log times.
//!
//! - Payloads are forwarded as the raw CDR the bag holds ([`super::raw::RawCdr`]): no decode,
//!   so types the twin does not know replay as well. Only little-endian CDR passes (every
//!   ROS 2 platform in use); other payloads are counted as skipped.
//! - Timing: message `i` goes out at `t0 + (log_time_i − bag start) / rate` of wall time;
//!   late messages are sent at once, never dropped, and the lag is reported.
//! - `--clock`: `/clock` (`rosgraph_msgs/msg/Clock`, ClockQoS as `twin run` offers it) at
//!   [`CLOCK_HZ`] of wall time, carrying the playback position in bag time (the log-time
//!   base), last value the bag's end. If the bag holds its own `/clock` topic, the recorded
//!   `/clock` is *not* published with `--clock`: two clocks on one topic make ROS time jump
//!   back and forth. Without `--clock` a recorded `/clock` is replayed like any topic.
//! - The bag is read and checked completely before anything is published: a damaged bag
//!   fails with the reader's error (which names `twin bag recover`), never half-way through.
//! - Discovery is that of `twin run` ([`super::discovery`], localhost by default). Samples
//!   sent before a subscriber is matched are lost (volatile QoS, as with `ros2 bag play`), so
//!   publishing starts `--delay` seconds after the publishers exist, and the publishers stay
//!   `--linger` seconds after the last message.

use super::discovery::{self, DiscoveryRange};
use super::qos;
use super::raw::{self, RawCdr};
use anyhow::{anyhow, bail, Context as _, Result};
use bags::reader::TopicInfo;
use bags::Bag;
use msgs::builtin_interfaces::Time;
use msgs::rosgraph_msgs::Clock;
use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Rate of the `/clock` messages of `--clock`, per wall second (ros2 bag play's default is 40;
/// 100 matches the twin's own 10 ms clock).
pub const CLOCK_HZ: f64 = 100.0;

/// The recorded clock topic.
const CLOCK_TOPIC: &str = "/clock";

/// What to replay and how.
#[derive(Clone, Debug)]
pub struct PlayOptions {
    /// The bag (directory or `.mcap`).
    pub bag: PathBuf,
    /// Playback rate (2 = twice as fast as recorded).
    pub rate: f64,
    /// Publish `/clock` from the playback position.
    pub clock: bool,
    /// Only these topics (empty: all).
    pub topics: Vec<String>,
    /// Wall seconds between creating the publishers and the first message.
    pub delay_s: f64,
    /// Wall seconds the publishers stay after the last message (reliable delivery of the
    /// final samples happens after `publish` returns).
    pub linger_s: f64,
    /// Who may discover the player.
    pub discovery: DiscoveryRange,
    /// DDS domain.
    pub domain_id: u16,
}

/// Counts of one replayed topic.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TopicCount {
    /// Messages of the topic in the bag.
    pub in_bag: u64,
    /// Messages published.
    pub published: u64,
    /// Messages not published (payload not little-endian CDR).
    pub skipped: u64,
}

/// What a replay did (printed as the summary and as one JSON line).
#[derive(Clone, Debug, Default, Serialize)]
pub struct PlaySummary {
    /// The bag.
    pub bag: PathBuf,
    /// Playback rate asked for.
    pub rate: f64,
    /// Bag seconds replayed (first to last message, or to the interruption).
    pub bag_s: f64,
    /// Wall seconds from the first to the last publish.
    pub wall_s: f64,
    /// `bag_s / wall_s`.
    pub achieved_rate: f64,
    /// Per replayed topic.
    pub topics: BTreeMap<String, TopicCount>,
    /// `/clock` messages published by `--clock`.
    pub clock: u64,
    /// Topics of the bag not replayed, with the reason.
    pub not_replayed: BTreeMap<String, String>,
    /// Publish calls that failed.
    pub publish_errors: u64,
    /// Largest delay of a message behind its schedule, ms.
    pub max_lag_ms: f64,
    /// Stopped by SIGINT/SIGTERM before the end.
    pub interrupted: bool,
}

/// Checks `--rate`: a finite number above 0.
pub fn validate_rate(rate: f64) -> Result<()> {
    if !(rate.is_finite() && rate > 0.0) {
        bail!(
            "--rate {rate} is not a playback rate: give a finite number above 0 (1 = as recorded, \
             2 = twice as fast, 0.5 = half speed)"
        );
    }
    Ok(())
}

/// A topic to replay.
struct Track {
    name: String,
    type_name: String,
    qos: ros2_client::QosProfile,
    publisher: Option<Publisher<RawCdr>>,
    count: TopicCount,
}

/// Picks the bag topics to replay: `--topics` (each must exist), minus the recorded `/clock`
/// under `--clock`, minus topics that cannot be published as raw CDR messages.
fn select(
    info: &bags::BagInfo,
    o: &PlayOptions,
    not_replayed: &mut BTreeMap<String, String>,
) -> Result<Vec<Track>> {
    let listing = || {
        info.topics
            .iter()
            .map(|t| format!("{} ({}, {} messages)", t.name, t.type_name, t.message_count))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut chosen: Vec<&TopicInfo> = Vec::new();
    if o.topics.is_empty() {
        chosen.extend(info.topics.iter());
    } else {
        for want in &o.topics {
            let norm = if want.starts_with('/') {
                want.clone()
            } else {
                format!("/{want}")
            };
            let Some(t) = info.topics.iter().find(|t| t.name == norm) else {
                bail!(
                    "topic {want} is not in {}; its topics are: {}",
                    info.path.display(),
                    if info.topics.is_empty() {
                        "none".to_string()
                    } else {
                        listing()
                    }
                );
            };
            if !chosen.iter().any(|c| c.name == t.name) {
                chosen.push(t);
            }
        }
    }
    let mut tracks = Vec::new();
    for t in chosen {
        let reason = if o.clock && t.name == CLOCK_TOPIC {
            Some("--clock publishes /clock from the playback position instead".to_string())
        } else if t.message_encoding != "cdr" {
            Some(format!(
                "message encoding {:?}, only cdr is published",
                t.message_encoding
            ))
        } else if raw::ros_type_parts(&t.type_name).is_none() {
            Some(format!(
                "type {:?} is not a ROS message type (pkg/msg/Name)",
                t.type_name
            ))
        } else {
            None
        };
        if let Some(r) = reason {
            if o.clock && t.name == CLOCK_TOPIC {
                tracing::info!("not replaying the recorded {}: {r}", t.name);
            } else {
                tracing::warn!("not replaying {}: {r}", t.name);
            }
            not_replayed.insert(t.name.clone(), r);
            continue;
        }
        let (qos, note) = raw::publisher_qos(t.qos.as_deref());
        match note {
            Some(raw::QosNote::Filled(n)) => tracing::info!("{}: {n}", t.name),
            Some(raw::QosNote::Fallback(n)) => tracing::warn!("{}: {n}", t.name),
            None => {}
        }
        tracks.push(Track {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            qos,
            publisher: None,
            count: TopicCount {
                in_bag: t.message_count,
                ..TopicCount::default()
            },
        });
    }
    if tracks.is_empty() && !o.clock {
        bail!(
            "nothing to replay from {}: no publishable topic selected (topics: {})",
            info.path.display(),
            listing()
        );
    }
    Ok(tracks)
}

/// Counts a failed publish, logging the first few.
fn count_error(errors: &mut u64, what: String) {
    *errors += 1;
    if *errors <= 5 {
        tracing::warn!("{what}");
    }
}

fn publish_clock(p: &Publisher<Clock>, ns: u64, count: &mut u64, errors: &mut u64) {
    let m = Clock {
        clock: Time::from_nanos(ns.min(i64::MAX as u64) as i64),
    };
    match p.publish(m) {
        Ok(()) => *count += 1,
        Err(e) => count_error(errors, format!("publishing /clock failed: {e}")),
    }
}

/// Sleeps until `t` in slices, returning early (false) when `stop` is set.
fn sleep_until(t: Instant, stop: &AtomicBool) -> bool {
    loop {
        if stop.load(Ordering::SeqCst) {
            return false;
        }
        let now = Instant::now();
        if now >= t {
            return true;
        }
        std::thread::sleep((t - now).min(Duration::from_millis(50)));
    }
}

fn publisher<M: Serialize>(
    node: &mut Node,
    topic: &str,
    type_name: MessageTypeName,
    qos: &ros2_client::QosProfile,
) -> Result<Publisher<M>> {
    let name = Name::parse(topic).map_err(|e| anyhow!("topic name {topic}: {e:?}"))?;
    let t = node
        .create_topic(&name, type_name, qos)
        .with_context(|| format!("creating topic {topic}"))?;
    node.create_publisher::<M>(&t, Some(qos.clone()))
        .with_context(|| format!("creating the publisher of {topic}"))
}

/// Replays the bag until its end or until `stop` is set.
pub fn play(o: &PlayOptions, stop: &AtomicBool) -> Result<PlaySummary> {
    validate_rate(o.rate)?;
    if !(o.delay_s.is_finite() && o.delay_s >= 0.0) {
        bail!("--delay {} must be a number of seconds ≥ 0", o.delay_s);
    }
    if !(o.linger_s.is_finite() && o.linger_s >= 0.0) {
        bail!("--linger {} must be a number of seconds ≥ 0", o.linger_s);
    }
    let bag = Bag::open(&o.bag).with_context(|| format!("opening {}", o.bag.display()))?;
    let info = bag.info().clone();
    if info.message_count == 0 {
        bail!("{} holds no messages: nothing to replay", o.bag.display());
    }
    let mut summary = PlaySummary {
        bag: o.bag.clone(),
        rate: o.rate,
        ..PlaySummary::default()
    };
    let mut tracks = select(&info, o, &mut summary.not_replayed)?;
    let index: HashMap<String, usize> = tracks
        .iter()
        .enumerate()
        .map(|(i, t)| (t.name.clone(), i))
        .collect();
    // Everything read (and so checked) before the first publish; log-time order, as
    // `ros2 bag play`, whatever the chunk order of the file.
    let mut queue: Vec<(u64, usize, RawCdr)> = Vec::new();
    for m in bag.messages() {
        let m = m.with_context(|| format!("reading {}", o.bag.display()))?;
        if let Some(&i) = index.get(m.topic()) {
            let raw = RawCdr(m.data);
            if raw.is_cdr_le() {
                queue.push((m.log_time_ns, i, raw));
            } else {
                let t = &mut tracks[i];
                if t.count.skipped == 0 {
                    tracing::warn!(
                        "{}: payload is not little-endian CDR (header {:02x?}); such messages are skipped",
                        t.name,
                        raw.0.get(..4).unwrap_or(&raw.0)
                    );
                }
                t.count.skipped += 1;
            }
        }
    }
    drop(bag);
    queue.sort_by_key(|(t, _, _)| *t);
    let (start_ns, end_ns) = (info.start_ns, info.end_ns);

    let dp = discovery::participant(o.discovery, o.domain_id)?;
    let context = Context::from_domain_participant(dp).context("creating the ROS 2 context")?;
    let mut node = context
        .new_node(
            NodeName::new("/", "twin_player").map_err(|e| anyhow!("node name: {e:?}"))?,
            NodeOptions::new(),
        )
        .map_err(|e| anyhow!("creating the ROS 2 node: {e}"))?;
    for t in &mut tracks {
        let (pkg, name) = raw::ros_type_parts(&t.type_name).expect("checked in select");
        let p = publisher::<RawCdr>(&mut node, &t.name, MessageTypeName::new(pkg, name), &t.qos)?;
        tracing::debug!("publishing {} as {} ({:?})", t.name, t.type_name, t.qos);
        t.publisher = Some(p);
    }
    let clock_pub = if o.clock {
        Some(publisher::<Clock>(
            &mut node,
            CLOCK_TOPIC,
            MessageTypeName::new("rosgraph_msgs", "Clock"),
            &qos::clock(),
        )?)
    } else {
        None
    };
    // The spinner serves the node's graph and parameter services while we publish.
    let spinner = node
        .spinner()
        .map_err(|e| anyhow!("starting the ROS 2 spinner: {e}"))?;
    let spin = std::thread::Builder::new()
        .name("twin-replay-spin".into())
        .spawn(move || {
            if let Err(e) = smol::block_on(spinner.spin()) {
                tracing::debug!("replay spinner ended: {e}");
            }
        })
        .context("spawning the ROS 2 spinner thread")?;
    tracing::info!(
        "replaying {} ({:.3} s, {} messages on {} topics) at rate {}{}; domain {}, discovery {}",
        o.bag.display(),
        (end_ns - start_ns) as f64 * 1e-9,
        queue.len(),
        tracks.len(),
        o.rate,
        if o.clock { ", with /clock" } else { "" },
        o.domain_id,
        o.discovery
    );

    let mut errors = 0u64;
    let mut interrupted = !sleep_until(Instant::now() + Duration::from_secs_f64(o.delay_s), stop);
    let t0 = Instant::now();
    let wall_of = |ns: u64| t0 + Duration::from_secs_f64((ns - start_ns) as f64 * 1e-9 / o.rate);
    let bag_now = |now: Instant| -> u64 {
        let ns = (now.duration_since(t0).as_secs_f64() * o.rate * 1e9) as u64;
        (start_ns + ns).min(end_ns)
    };
    let period = Duration::from_secs_f64(1.0 / CLOCK_HZ);
    let mut next_clock = t0;
    let mut last_clock_ns = None;
    let mut last_pub: Option<u64> = None;
    let mut i = 0;
    while !interrupted {
        let next_msg = queue.get(i).map(|(t, _, _)| wall_of(*t));
        let next = match (clock_pub.is_some(), next_msg) {
            (_, None) => break,
            (true, Some(m)) => m.min(next_clock),
            (false, Some(m)) => m,
        };
        if !sleep_until(next, stop) {
            interrupted = true;
            break;
        }
        let now = Instant::now();
        if let Some(p) = clock_pub.as_ref().filter(|_| now >= next_clock) {
            let ns = bag_now(now);
            publish_clock(p, ns, &mut summary.clock, &mut errors);
            last_clock_ns = Some(ns);
            next_clock += period;
            // After a stall, carry on at the clock rate instead of bursting to catch up.
            if next_clock < now {
                next_clock = now + period;
            }
        }
        while let Some((t, k, _)) = queue.get(i) {
            let due = wall_of(*t);
            let now = Instant::now();
            if due > now {
                break;
            }
            let (t, k) = (*t, *k);
            let lag = now.duration_since(due).as_secs_f64() * 1e3;
            summary.max_lag_ms = summary.max_lag_ms.max(lag);
            let m = std::mem::replace(&mut queue[i].2, RawCdr(Vec::new()));
            let track = &mut tracks[k];
            if let Some(p) = &track.publisher {
                match p.publish(m) {
                    Ok(()) => track.count.published += 1,
                    Err(e) => count_error(
                        &mut errors,
                        format!("publishing {} failed: {e}", track.name),
                    ),
                }
            }
            last_pub = Some(t);
            i += 1;
        }
    }
    if let Some(p) = clock_pub.as_ref().filter(|_| !interrupted) {
        if last_clock_ns != Some(end_ns) {
            // The last position: the bag's end.
            publish_clock(p, end_ns, &mut summary.clock, &mut errors);
        }
    }
    let end = Instant::now();
    summary.publish_errors = errors;
    summary.interrupted = interrupted;
    summary.wall_s = end.duration_since(t0).as_secs_f64();
    summary.bag_s = if interrupted {
        last_pub.map_or(0.0, |t| (t - start_ns) as f64 * 1e-9)
    } else {
        (end_ns - start_ns) as f64 * 1e-9
    };
    summary.achieved_rate = if summary.wall_s > 0.0 {
        summary.bag_s / summary.wall_s
    } else {
        0.0
    };
    summary.topics = tracks
        .iter()
        .map(|t| (t.name.clone(), t.count.clone()))
        .collect();

    // Dropping a writer right after its last write can lose that sample to a reliable
    // reader (seen: the bag's last /diagnostics, about one replay in ten).
    if !interrupted {
        sleep_until(Instant::now() + Duration::from_secs_f64(o.linger_s), stop);
    }
    // Tear down inside out while the participant still runs (as the twin's node does):
    // publishers, then the node, whose drop stops the spinner.
    for t in &mut tracks {
        t.publisher = None;
    }
    drop(clock_pub);
    drop(node);
    let t_stop = Instant::now();
    while !spin.is_finished() && t_stop.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(10));
    }
    if spin.is_finished() {
        let _ = spin.join();
    }
    Ok(summary)
}

/// Prints the summary: one line, a line per topic, and one JSON line for scripts and tests.
pub fn print_summary(s: &PlaySummary) {
    let published: u64 = s.topics.values().map(|c| c.published).sum();
    println!(
        "{} {}: {:.3} s of bag in {:.3} s wall at rate {} (achieved {:.3}x); {} messages on {} topics{}; max lag {:.1} ms{}",
        if s.interrupted { "interrupted replay of" } else { "replayed" },
        s.bag.display(),
        s.bag_s,
        s.wall_s,
        s.rate,
        s.achieved_rate,
        published,
        s.topics.len(),
        if s.clock > 0 {
            format!(", {} /clock", s.clock)
        } else {
            String::new()
        },
        s.max_lag_ms,
        if s.publish_errors > 0 {
            format!(", {} publish errors", s.publish_errors)
        } else {
            String::new()
        }
    );
    for (name, c) in &s.topics {
        println!(
            "  {name}: {} of {} published{}",
            c.published,
            c.in_bag,
            if c.skipped > 0 {
                format!(" ({} skipped: not little-endian CDR)", c.skipped)
            } else {
                String::new()
            }
        );
    }
    for (name, why) in &s.not_replayed {
        println!("  {name}: not replayed ({why})");
    }
    println!(
        "replay summary: {}",
        serde_json::to_string(s).unwrap_or_default()
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use bags::{BagWriter, Qos, WriterOptions};
    use msgs::harvester_msgs::PlcStatus;

    fn opts(bag: PathBuf) -> PlayOptions {
        PlayOptions {
            bag,
            rate: 1.0,
            clock: false,
            topics: vec![],
            delay_s: 0.0,
            linger_s: 0.0,
            discovery: DiscoveryRange::Localhost,
            domain_id: 0,
        }
    }

    #[test]
    fn rates_must_be_finite_and_positive() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = validate_rate(bad).unwrap_err().to_string();
            assert!(e.contains("--rate"), "{e}");
        }
        validate_rate(0.25).unwrap();
    }

    #[test]
    fn topic_selection_names_the_bag_topics_and_drops_a_recorded_clock() {
        let dir = std::env::temp_dir().join(format!("twin-playback-sel-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
        let s = w
            .add_message_topic::<PlcStatus>("/harvester/plc/status", &Qos::sensor_data())
            .unwrap();
        let c = w
            .add_message_topic::<Clock>("/clock", &Qos::sensor_data())
            .unwrap();
        w.write_message(s, 1, &PlcStatus::default()).unwrap();
        w.write_message(c, 2, &Clock::default()).unwrap();
        w.finish().unwrap();
        let bag = Bag::open(&dir).unwrap();
        let mut o = opts(dir.clone());
        let mut skipped = BTreeMap::new();
        let all = select(bag.info(), &o, &mut skipped).unwrap();
        assert_eq!(all.len(), 2);
        o.clock = true;
        let t = select(bag.info(), &o, &mut skipped).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].name, "/harvester/plc/status");
        assert!(skipped["/clock"].contains("--clock"));
        o.topics = vec!["harvester/plc/status".into()];
        assert_eq!(select(bag.info(), &o, &mut skipped).unwrap().len(), 1);
        o.topics = vec!["/nope".into()];
        let e = select(bag.info(), &o, &mut skipped)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("/nope is not in"), "{e}");
        assert!(
            e.contains("/harvester/plc/status (harvester_msgs/msg/PlcStatus, 1 messages)"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

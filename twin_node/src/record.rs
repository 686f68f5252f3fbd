//! Recording the twin (`twin run --record DIR`): a rosbag2 bag (MCAP) with every twin topic
//! under the names, types and QoS the ROS 2 node publishes them with, stamped with simulated
//! time, so that a recording made with `--no-ros` and one made by `ros2 bag record` agree.
//!
//! | topic | type | QoS |
//! |---|---|---|
//! | `<ns>/plc/status` | `harvester_msgs/msg/PlcStatus` | sensor data |
//! | `<ns>/tool/wrench` | `geometry_msgs/msg/WrenchStamped` | sensor data |
//! | `<ns>/plc/cmd/vibration`, `<ns>/plc/cmd/speed` | accepted setpoints | reliable, keep last 10 |
//! | `/clock` | `rosgraph_msgs/msg/Clock` | clock (best effort, keep last 1) |
//! | `/diagnostics` | `diagnostic_msgs/msg/DiagnosticArray` | reliable, keep last 10 |
//!
//! The [`BagWriter`] closes its open chunk at least once a wall second, so a killed recording
//! loses at most the last second (`twin bag recover` restores the rest); SIGINT/SIGTERM stop
//! the runtime, whose `Stopped` event makes the recorder finish the bag cleanly.

use crate::ros::diagnostics::DiagState;
use crate::ros::params::NodeParams;
use crate::ros::topics;
use crate::runtime::TwinEvent;
use anyhow::{Context as _, Result};
use bags::{BagWriter, Qos, TopicId, WriterOptions, WrittenBag};
use dem_core::plant::Setpoint;
use msgs::builtin_interfaces::Time;
use msgs::diagnostic_msgs::DiagnosticArray;
use msgs::geometry_msgs::WrenchStamped;
use msgs::harvester_msgs::{PlcStatus, SpeedCommand, VibrationCommand};
use msgs::rosgraph_msgs::Clock;
use msgs::std_msgs::Header;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// `rclcpp::ClockQoS` (best effort, keep last 1), as the node offers `/clock`.
fn clock_qos() -> Qos {
    Qos {
        depth: 1,
        ..Qos::sensor_data()
    }
}

/// Simulated seconds to bag nanoseconds (negative times clamp to 0).
pub fn sim_ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

/// Absolute topic name of a namespace-relative one (`/harvester` + `plc/status`).
pub fn topic_name(namespace: &str, relative: &str) -> String {
    if relative.starts_with('/') {
        return relative.to_string();
    }
    format!("{}/{relative}", namespace.trim_end_matches('/'))
}

/// The twin's topics in a bag being written.
#[derive(Debug, Clone, Copy)]
struct TwinTopics {
    status: TopicId,
    wrench: TopicId,
    clock: TopicId,
    diagnostics: TopicId,
}

/// Writes runtime events into a bag as the ROS 2 node publishes them (shared by the
/// recorder and `twin replay --drive`).
pub struct BagSink {
    writer: BagWriter,
    topics: TwinTopics,
    namespace: String,
    /// Setpoint topics, added with their first message: a topic with no messages makes
    /// `rosbags` report connection counts that disagree with what it iterates.
    vibration: Option<TopicId>,
    speed: Option<TopicId>,
    diag: DiagState,
    /// Added to every simulated time (ns): replay aligns the twin with the recorded bag.
    offset_ns: u64,
}

impl BagSink {
    /// Creates the bag `dir` (new or empty) with the twin topics of `namespace`.
    pub fn create(dir: &Path, namespace: &str, params: NodeParams) -> Result<BagSink> {
        let mut writer = BagWriter::create(dir, WriterOptions::default())
            .with_context(|| format!("creating the bag {}", dir.display()))?;
        let ns = |rel| topic_name(namespace, rel);
        let topics = TwinTopics {
            status: writer
                .add_message_topic::<PlcStatus>(&ns(topics::PLC_STATUS), &Qos::sensor_data())?,
            wrench: writer.add_message_topic::<WrenchStamped>(
                &ns(topics::TOOL_WRENCH),
                &Qos::sensor_data(),
            )?,
            clock: writer.add_message_topic::<Clock>(topics::CLOCK, &clock_qos())?,
            diagnostics: writer
                .add_message_topic::<DiagnosticArray>(topics::DIAGNOSTICS, &Qos::reliable(10))?,
        };
        // Same node name as the ROS adapter's, so the diagnostics statuses are named alike.
        let node = topic_name(namespace, "twin");
        Ok(BagSink {
            writer,
            topics,
            namespace: namespace.to_string(),
            vibration: None,
            speed: None,
            diag: DiagState::new(&node, params),
            offset_ns: 0,
        })
    }

    /// Shifts every stamp by `offset_ns` (replay: simulated time 0 = the recorded bag's start).
    pub fn set_offset_ns(&mut self, offset_ns: u64) {
        self.offset_ns = offset_ns;
    }

    /// The underlying writer (to add and write further topics).
    pub fn writer_mut(&mut self) -> &mut BagWriter {
        &mut self.writer
    }

    fn stamp(&self, t_s: f64) -> (u64, Time) {
        let ns = self.offset_ns + sim_ns(t_s);
        (ns, Time::from_nanos(ns.min(i64::MAX as u64) as i64))
    }

    /// Writes what the node would publish for `e`; returns true for the last event (`Stopped`).
    pub fn event(&mut self, e: &TwinEvent) -> Result<bool> {
        let tp = self.topics;
        match e {
            TwinEvent::Plc(s) => {
                let (ns, stamp) = self.stamp(s.time_s);
                let mut m = topics::plc_status(s);
                m.header.stamp = stamp;
                self.writer.write_message(tp.status, ns, &m)?;
                self.diag.plc(*s);
            }
            TwinEvent::Wrench { time_s, load } => {
                let (ns, stamp) = self.stamp(*time_s);
                let mut m = topics::wrench(*time_s, load);
                m.header.stamp = stamp;
                self.writer.write_message(tp.wrench, ns, &m)?;
            }
            TwinEvent::Clock(t) => {
                let (ns, stamp) = self.stamp(*t);
                self.writer
                    .write_message(tp.clock, ns, &Clock { clock: stamp })?;
            }
            TwinEvent::Accepted {
                time_s, request, ..
            } => {
                // The setpoints as the PLC took them, so that `replay --drive` can re-apply
                // them at the same simulated time.
                let (ns, stamp) = self.stamp(*time_s);
                let header = Header::new(stamp, "");
                match request.setpoint {
                    Setpoint::VibrationHz(f) => {
                        let id = match self.vibration {
                            Some(id) => id,
                            None => *self.vibration.insert(
                                self.writer.add_message_topic::<VibrationCommand>(
                                    &topic_name(&self.namespace, topics::CMD_VIBRATION),
                                    &Qos::reliable(10),
                                )?,
                            ),
                        };
                        self.writer.write_message(
                            id,
                            ns,
                            &VibrationCommand {
                                header,
                                frequency_hz: f,
                            },
                        )?
                    }
                    Setpoint::SpeedKmh(v) => {
                        let id =
                            match self.speed {
                                Some(id) => id,
                                None => *self.speed.insert(
                                    self.writer.add_message_topic::<SpeedCommand>(
                                        &topic_name(&self.namespace, topics::CMD_SPEED),
                                        &Qos::reliable(10),
                                    )?,
                                ),
                            };
                        self.writer.write_message(
                            id,
                            ns,
                            &SpeedCommand {
                                header,
                                speed_kmh: v,
                            },
                        )?
                    }
                }
            }
            TwinEvent::Rejected {
                time_s,
                request,
                error,
            } => {
                let source = format!("{:?}", request.source).to_lowercase();
                self.diag
                    .rejected(*time_s, format!("{error} (from {source})"));
                // At once, as the node does.
                self.write_diagnostics()?;
            }
            TwinEvent::Diagnostics(d) => {
                self.diag.runtime(d.clone(), false);
                self.write_diagnostics()?;
            }
            TwinEvent::Stopped(d) => {
                self.diag.runtime(d.clone(), true);
                self.write_diagnostics()?;
                return Ok(true);
            }
        }
        // Hook for raw CAN frames: when the CAN bridge publishes its frames as events, add a
        // `<ns>/can/frames` topic in `create` and write them here.
        Ok(false)
    }

    fn write_diagnostics(&mut self) -> Result<()> {
        let mut m = self.diag.report();
        let (ns, stamp) = self.stamp(m.header.stamp.as_secs_f64());
        m.header.stamp = stamp;
        self.writer.write_message(self.topics.diagnostics, ns, &m)?;
        Ok(())
    }

    /// Periodic flush check (call when no events arrive).
    pub fn tick(&mut self) -> Result<()> {
        Ok(self.writer.tick()?)
    }

    /// Writes the summary, footer and `metadata.yaml`.
    pub fn finish(self) -> Result<WrittenBag> {
        let dir = self.writer.dir().to_path_buf();
        self.writer
            .finish()
            .with_context(|| format!("finishing the bag {}", dir.display()))
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone)]
pub struct RecordSummary {
    /// The bag directory.
    pub dir: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Simulated time span, s.
    pub duration_s: f64,
}

/// The recorder of `twin run --record`: a thread that writes the runtime's events to a bag
/// until the runtime stops; [`Recorder::finish`] waits for the finished bag.
pub struct Recorder {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<RecordSummary>>>,
}

impl Recorder {
    /// Creates the bag (failing at once when `dir` exists and is not empty) and starts
    /// recording `events` (subscribe before the runtime produces what should be recorded).
    pub fn start(
        dir: &Path,
        namespace: &str,
        params: NodeParams,
        events: Receiver<TwinEvent>,
    ) -> Result<Recorder> {
        let sink = BagSink::create(dir, namespace, params)?;
        tracing::info!("recording to {}", dir.display());
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let thread = std::thread::Builder::new()
            .name("twin-record".into())
            .spawn(move || record_loop(sink, events, stop2))
            .context("spawning the recorder thread")?;
        Ok(Recorder {
            stop,
            thread: Some(thread),
        })
    }

    /// Waits until the runtime's `Stopped` event is written (or the runtime is gone) and the
    /// bag is finished.
    pub fn finish(mut self) -> Result<RecordSummary> {
        self.join()
    }

    fn join(&mut self) -> Result<RecordSummary> {
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => anyhow::bail!("the recorder thread panicked"),
            None => anyhow::bail!("the recorder was already finished"),
        }
    }
}

impl Drop for Recorder {
    /// Finishes the bag even when `twin run` leaves early on an error.
    fn drop(&mut self) {
        if self.thread.is_some() {
            self.stop.store(true, Ordering::SeqCst);
            if let Err(e) = self.join() {
                tracing::warn!("recorder: {e:#}");
            }
        }
    }
}

fn record_loop(
    mut sink: BagSink,
    events: Receiver<TwinEvent>,
    stop: Arc<AtomicBool>,
) -> Result<RecordSummary> {
    let mut failure = None;
    while !stop.load(Ordering::SeqCst) {
        let step = match events.recv_timeout(Duration::from_millis(200)) {
            Ok(e) => sink.event(&e).and_then(|last| sink.tick().map(|()| last)),
            // Keeps the one-second flush bound while the runtime is quiet.
            Err(RecvTimeoutError::Timeout) => sink.tick().map(|()| false),
            Err(RecvTimeoutError::Disconnected) => Ok(true),
        };
        match step {
            Ok(false) => {}
            Ok(true) => break,
            Err(e) => {
                // Disk full or similar: stop writing but still try to finish what is there.
                tracing::error!("recording stopped: {e:#}");
                failure = Some(e);
                break;
            }
        }
    }
    let written = sink.finish()?;
    let m = &written.metadata;
    tracing::info!(
        "recorded {} messages ({:.2} s) to {}",
        m.message_count,
        m.duration_ns as f64 * 1e-9,
        written.dir.display()
    );
    if let Some(e) = failure {
        return Err(e.context(format!(
            "recording to {} failed; the bag holds what was written before",
            written.dir.display()
        )));
    }
    Ok(RecordSummary {
        dir: written.dir,
        messages: m.message_count,
        duration_s: m.duration_ns as f64 * 1e-9,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_follow_the_namespace() {
        assert_eq!(
            topic_name("/harvester", topics::PLC_STATUS),
            "/harvester/plc/status"
        );
        assert_eq!(topic_name("/harvester/", topics::CLOCK), "/clock");
        assert_eq!(sim_ns(1.25), 1_250_000_000);
        assert_eq!(sim_ns(-1.0), 0);
    }

    #[test]
    fn clock_qos_is_keep_last_one_best_effort() {
        let q = clock_qos();
        assert_eq!(q.depth, 1);
        assert_eq!(q.reliability, Qos::sensor_data().reliability);
    }
}

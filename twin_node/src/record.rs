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
//! | `<ns>/can/frames` (with `--can`) | `can_msgs/msg/Frame` | reliable, keep last 100 |
//!
//! `<ns>/can/frames` holds every frame the CAN bridge wrote or read (valid or not):
//! `header.frame_id` is `tx` or `rx`, and stamp and log time are the simulated time the bridge
//! had reached when it wrote or read the frame (see `crate::can`). The frames come on their
//! own channel from the bridge, not as runtime events; the topic appears with its first frame.
//!
//! The [`BagWriter`] closes its open chunk at least once a wall second, so a killed recording
//! loses at most the last second (`twin bag recover` restores the rest); SIGINT/SIGTERM stop
//! the runtime, whose `Stopped` event makes the recorder finish the bag cleanly.

use crate::can::RecordedFrame;
use crate::ros::diagnostics::DiagState;
use crate::ros::params::NodeParams;
use crate::ros::topics;
use crate::runtime::TwinEvent;
use anyhow::{Context as _, Result};
use bags::{BagWriter, Qos, TopicId, WriterOptions, WrittenBag};
use dem_core::plant::Setpoint;
use msgs::builtin_interfaces::Time;
use msgs::can_msgs::Frame;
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

/// The raw CAN frames topic, relative to the namespace.
pub const CAN_FRAMES: &str = "can/frames";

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
    can_frames: Option<TopicId>,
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
            can_frames: None,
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
        Ok(false)
    }

    /// Writes one frame of the CAN bridge to `<ns>/can/frames`.
    pub fn can_frame(&mut self, f: &RecordedFrame) -> Result<()> {
        let id = match self.can_frames {
            Some(id) => id,
            None => *self
                .can_frames
                .insert(self.writer.add_message_topic::<Frame>(
                    &topic_name(&self.namespace, CAN_FRAMES),
                    &Qos::reliable(100),
                )?),
        };
        let (ns, stamp) = self.stamp(f.time_s);
        let m = Frame {
            header: Header::new(stamp, f.direction.as_str()),
            id: f.id,
            is_rtr: f.rtr,
            is_extended: f.extended,
            is_error: f.error,
            dlc: f.dlc,
            data: f.data,
        };
        self.writer.write_message(id, ns, &m)?;
        Ok(())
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
    /// recording `events` (subscribe before the runtime produces what should be recorded) and,
    /// when given, the CAN bridge's frames (their sender is `crate::can::BridgeConfig::record`).
    pub fn start(
        dir: &Path,
        namespace: &str,
        params: NodeParams,
        events: Receiver<TwinEvent>,
        can_frames: Option<Receiver<RecordedFrame>>,
    ) -> Result<Recorder> {
        let sink = BagSink::create(dir, namespace, params)?;
        tracing::info!("recording to {}", dir.display());
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let thread = std::thread::Builder::new()
            .name("twin-record".into())
            .spawn(move || record_loop(sink, events, can_frames, stop2))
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

/// Writes the CAN frames waiting in `frames`.
fn take_frames(sink: &mut BagSink, frames: Option<&Receiver<RecordedFrame>>) -> Result<()> {
    if let Some(rx) = frames {
        while let Ok(f) = rx.try_recv() {
            sink.can_frame(&f)?;
        }
    }
    Ok(())
}

/// After the runtime stopped, the bridge still writes what it read and sent until it sees
/// `Stopped` itself: takes its frames until it hangs up (at most `limit`).
fn finish_frames(sink: &mut BagSink, rx: &Receiver<RecordedFrame>, limit: Duration) -> Result<()> {
    let end = std::time::Instant::now() + limit;
    loop {
        let left = end.saturating_duration_since(std::time::Instant::now());
        match rx.recv_timeout(left) {
            Ok(f) => sink.can_frame(&f)?,
            Err(_) => return Ok(()),
        }
    }
}

fn record_loop(
    mut sink: BagSink,
    events: Receiver<TwinEvent>,
    frames: Option<Receiver<RecordedFrame>>,
    stop: Arc<AtomicBool>,
) -> Result<RecordSummary> {
    let mut failure = None;
    // CAN frames arrive on their own channel: wake often enough to take them.
    let wait = Duration::from_millis(if frames.is_some() { 20 } else { 200 });
    while !stop.load(Ordering::SeqCst) {
        let step = match events.recv_timeout(wait) {
            Ok(e) => take_frames(&mut sink, frames.as_ref())
                .and_then(|()| sink.event(&e))
                .and_then(|last| sink.tick().map(|()| last)),
            // Keeps the one-second flush bound while the runtime is quiet.
            Err(RecvTimeoutError::Timeout) => take_frames(&mut sink, frames.as_ref())
                .and_then(|()| sink.tick())
                .map(|()| false),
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
    if failure.is_none() {
        if let Some(rx) = &frames {
            if let Err(e) = finish_frames(&mut sink, rx, Duration::from_secs(2)) {
                tracing::error!("recording stopped: {e:#}");
                failure = Some(e);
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

    fn params() -> NodeParams {
        NodeParams {
            time_scale: crate::runtime::TimeScale::Max,
            plc_period_s: 0.1,
            soil: "clay".into(),
            shovel: "fork".into(),
            depth_m: 0.2,
            preset: "twin".into(),
        }
    }

    fn frame(time_s: f64, direction: crate::can::Direction, id: u32, dlc: u8) -> RecordedFrame {
        RecordedFrame {
            time_s,
            direction,
            id,
            extended: id > 0x7FF,
            rtr: false,
            error: false,
            dlc,
            data: [dlc; 8],
        }
    }

    /// Frames from the bridge's channel land on `<ns>/can/frames`, those sent after the
    /// runtime's `Stopped` included, and read back with the bag reader.
    #[test]
    fn can_frames_are_recorded_and_read_back() {
        use crate::can::Direction::{Rx, Tx};
        let dir = std::env::temp_dir().join(format!("twin-record-can-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (ev_tx, ev_rx) = std::sync::mpsc::channel();
        let (fr_tx, fr_rx) = std::sync::mpsc::channel();
        let rec = Recorder::start(&dir, "/harvester", params(), ev_rx, Some(fr_rx)).unwrap();
        ev_tx.send(TwinEvent::Clock(0.1)).unwrap();
        let mut sent = vec![
            frame(0.1, Tx, 0x18EE_FF80, 8),
            frame(0.1, Rx, 0x18FF_2081, 8),
            frame(0.2, Rx, 0x123, 2),
            RecordedFrame {
                rtr: true,
                ..frame(0.2, Rx, 0x18FF_2081, 8)
            },
        ];
        for f in &sent {
            fr_tx.send(*f).unwrap();
        }
        ev_tx.send(TwinEvent::Stopped(Default::default())).unwrap();
        // The bridge's last frames, after the runtime stopped.
        let late = frame(0.3, Tx, 0x18FF_1080, 8);
        fr_tx.send(late).unwrap();
        sent.push(late);
        drop(fr_tx);
        let summary = rec.finish().unwrap();
        let bag = bags::Bag::open(&summary.dir).unwrap();
        let got = bag.read_topic::<Frame>("/harvester/can/frames").unwrap();
        assert_eq!(got.len(), sent.len());
        let info = bag.info();
        let topic = info
            .topics
            .iter()
            .find(|t| t.name == "/harvester/can/frames")
            .expect("topic listed");
        assert_eq!(topic.type_name, "can_msgs/msg/Frame");
        assert_eq!(topic.message_count, sent.len() as u64);
        for (f, (t_ns, m)) in sent.iter().zip(&got) {
            assert_eq!(*t_ns, sim_ns(f.time_s));
            assert_eq!(m.header.stamp.as_nanos() as u64, *t_ns);
            assert_eq!(m.header.frame_id, f.direction.as_str());
            assert_eq!(
                (m.id, m.is_extended, m.is_rtr, m.dlc, m.data),
                (f.id, f.extended, f.rtr, f.dlc, f.data)
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

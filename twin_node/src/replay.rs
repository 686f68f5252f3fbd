//! `twin replay BAG`: replays a recording.
//!
//! - `--drive`: feeds the recorded setpoints into the twin and records its response. The
//!   setpoints are the bag's `VibrationCommand`/`SpeedCommand` messages; without any, the
//!   `PlcStatus` setpoint fields (or, where those are not finite, the measured frequency and
//!   speed) wherever they change. The plant is driven directly, step by step, so each
//!   setpoint applies at exactly its recorded simulated time, whatever the machine's speed.
//!   The output bag holds the twin's topics as `twin run --record` writes them and every
//!   recorded topic copied under a prefix (`/recorded/...`), so `twin compare BAG OUT` and
//!   plots see both side by side.
//! - without `--drive`: DDS replay like `ros2 bag play` (`--rate`, `--clock`, `--topics`,
//!   `--delay`, `--linger`, `--discovery`), in [`crate::ros::playback`].
//!
//! Times: a bag that starts within its first simulated second (a twin recording) keeps its
//! times; any other bag (e.g. a field log stamped with wall-clock time) is replayed with
//! simulated time 0 at its first message and the twin's output shifted back onto its times.

use crate::plant_setup::PlantArgs;
use crate::record::{self, BagSink};
use crate::ros::params::NodeParams;
use crate::runtime::{RuntimeDiagnostics, SetpointRequest, Source, TimeScale, TwinEvent};
use anyhow::{bail, Context as _, Result};
use bags::{Bag, BagMessage, Qos, TopicId};
use dem_core::plant::{PlcConfig, Setpoint, Setpoints};
use msgs::harvester_msgs::{PlcStatus, SpeedCommand, VibrationCommand};
use msgs::RosMessage;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `twin replay`.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The recording: a rosbag2 bag directory or an `.mcap` file.
    pub bag: PathBuf,
    /// Playback rate for DDS replay (2 = twice as fast as recorded).
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// DDS replay: publish `/clock` from the bag (as `ros2 bag play --clock`).
    #[arg(long)]
    pub clock: bool,
    /// DDS replay: only these topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// DDS replay: wall seconds between creating the publishers and the first message, for
    /// discovery to match running subscribers (samples sent before a match are lost).
    #[arg(long, default_value_t = 0.5)]
    pub delay: f64,
    /// DDS replay: wall seconds the publishers stay after the last message, so that reliable
    /// subscribers get the final samples (DDS sends them after `publish` returns).
    #[arg(long, default_value_t = 0.5)]
    pub linger: f64,
    /// DDS replay: discovery range, localhost (default) or subnet, as `twin run`
    /// (ROS_AUTOMATIC_DISCOVERY_RANGE is honoured when the flag is absent; ROS_DOMAIN_ID too).
    #[arg(long, env = "ROS_AUTOMATIC_DISCOVERY_RANGE")]
    pub discovery: Option<String>,
    /// Drive the twin with the recorded setpoints and record its response (no DDS).
    #[arg(long)]
    pub drive: bool,
    /// Output bag of `--drive` (default: `<BAG>_drive` beside the bag).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Prefix of the recorded topics copied into the `--drive` output.
    #[arg(long, default_value = "/recorded")]
    pub prefix: String,
    /// Namespace of the twin's topics (and of the recorded ones).
    #[arg(long, default_value = "/harvester")]
    pub namespace: String,
    /// `--drive`: replay at most this many seconds of the bag.
    #[arg(long)]
    pub duration: Option<f64>,
    /// PLC cycle of the twin, s of simulated time.
    #[arg(long, default_value_t = 0.1)]
    pub plc_period: f64,
    #[command(flatten)]
    pub plant: PlantArgs,
}

/// Runs `twin replay`: `--drive`, or DDS replay.
pub fn run(a: ReplayArgs) -> Result<()> {
    if a.drive {
        if a.clock || !a.topics.is_empty() {
            tracing::warn!("--clock and --topics apply to DDS replay; --drive ignores them");
        }
        return drive(&a).map(|_| ());
    }
    let o = crate::ros::playback::PlayOptions {
        bag: a.bag.clone(),
        rate: a.rate,
        clock: a.clock,
        topics: a.topics.clone(),
        delay_s: a.delay,
        linger_s: a.linger,
        discovery: crate::ros::discovery::DiscoveryRange::resolve(a.discovery.as_deref())?,
        domain_id: crate::ros::discovery::domain_id(
            std::env::var("ROS_DOMAIN_ID").ok().as_deref(),
        )?,
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let summary = crate::ros::playback::play(&o, &stop)?;
    crate::ros::playback::print_summary(&summary);
    Ok(())
}

/// Setpoints to apply while replaying: the initial ones and timed changes.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Setpoints at simulated time 0.
    pub initial: Setpoints,
    /// Changes at simulated times, s, in time order.
    pub changes: Vec<(f64, Setpoint)>,
    /// Simulated time at which the replay ends, s.
    pub end_s: f64,
    /// Bag nanoseconds of simulated time 0.
    pub offset_ns: u64,
    /// Where the setpoints came from (for the log).
    pub source: &'static str,
}

/// Bags starting before this (ns) are taken to be stamped with simulated time.
const SIM_TIME_BAG_NS: u64 = 1_000_000_000;

fn finite_or(x: f64, fallback: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        fallback
    }
}

/// The setpoints of a PLC status: the setpoint fields, or the measured values where the
/// fields are not finite (field logs without setpoints).
fn status_setpoints(s: &PlcStatus) -> Setpoints {
    Setpoints {
        frequency_hz: finite_or(s.vibration_frequency_setpoint_hz, s.vibration_frequency_hz),
        speed_kmh: finite_or(s.forward_speed_setpoint_kmh, s.forward_speed_kmh),
    }
}

/// Reads the replay schedule of `bag`, ignoring topics under `prefix` (a driven bag's copy of
/// its own recording).
pub fn schedule(bag: &Bag, prefix: &str, status_topic: &str) -> Result<Schedule> {
    let info = bag.info();
    if info.message_count == 0 {
        bail!(
            "{} holds no messages: nothing to replay",
            info.path.display()
        );
    }
    let offset_ns = if info.start_ns < SIM_TIME_BAG_NS {
        0
    } else {
        info.start_ns
    };
    let rel = |ns: u64| ns.saturating_sub(offset_ns) as f64 * 1e-9;
    let own = |topic: &str| !topic.starts_with(&format!("{}/", prefix.trim_end_matches('/')));
    let mut commands: Vec<(f64, Setpoint)> = Vec::new();
    for (topic, t, m) in bag.read_type::<VibrationCommand>()? {
        if own(&topic) {
            commands.push((rel(t), Setpoint::VibrationHz(m.frequency_hz)));
        }
    }
    for (topic, t, m) in bag.read_type::<SpeedCommand>()? {
        if own(&topic) {
            commands.push((rel(t), Setpoint::SpeedKmh(m.speed_kmh)));
        }
    }
    commands.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut statuses: Vec<(String, u64, PlcStatus)> = bag
        .read_type::<PlcStatus>()?
        .into_iter()
        .filter(|(topic, _, _)| own(topic))
        .collect();
    // One status stream: the twin's topic when present, otherwise the first one.
    if let Some(first) = statuses.first().map(|(t, _, _)| t.clone()) {
        let pick = if statuses.iter().any(|(t, _, _)| t == status_topic) {
            status_topic.to_string()
        } else {
            first
        };
        statuses.retain(|(t, _, _)| *t == pick);
    }
    let end_s = rel(info.end_ns);
    let defaults = Setpoints {
        frequency_hz: 9.75,
        speed_kmh: 2.0,
    };
    let (initial, changes, source) = if !commands.is_empty() {
        let mut initial = statuses
            .first()
            .map(|(_, _, s)| status_setpoints(s))
            .unwrap_or(defaults);
        // Commands at the very start set the initial setpoints.
        let mut changes = Vec::new();
        for (t, s) in commands {
            match (t <= 0.0, initial.with(s)) {
                (true, Ok(i)) => initial = i,
                _ => changes.push((t, s)),
            }
        }
        (initial, changes, "recorded setpoint commands")
    } else if let Some((_, _, first)) = statuses.first() {
        let initial = status_setpoints(first);
        let mut held = initial;
        let mut changes = Vec::new();
        for (_, t, s) in &statuses[1..] {
            let now = status_setpoints(s);
            if now.frequency_hz != held.frequency_hz {
                changes.push((rel(*t), Setpoint::VibrationHz(now.frequency_hz)));
            }
            if now.speed_kmh != held.speed_kmh {
                changes.push((rel(*t), Setpoint::SpeedKmh(now.speed_kmh)));
            }
            held = now;
        }
        (initial, changes, "recorded PLC status")
    } else {
        bail!(
            "{} has no setpoints to replay: no {}, {} or {} messages; record the twin with \
             `twin run --record DIR` or import a field log with `twin field import`",
            info.path.display(),
            VibrationCommand::TYPE_NAME,
            SpeedCommand::TYPE_NAME,
            PlcStatus::TYPE_NAME
        );
    };
    let initial = initial.validate().with_context(|| {
        format!(
            "the initial setpoints of {} are not valid for the twin",
            info.path.display()
        )
    })?;
    Ok(Schedule {
        initial,
        changes,
        end_s,
        offset_ns,
        source,
    })
}

/// Default output of `--drive`: `<bag>_drive` beside the bag (`.mcap` files: beside the file).
fn default_out(bag: &Path) -> PathBuf {
    let stem = if bag.is_dir() {
        bag.file_name()
    } else {
        bag.file_stem()
    }
    .map(|s| s.to_string_lossy().into_owned())
    .unwrap_or_else(|| "replay".into());
    bag.parent()
        .unwrap_or_else(|| Path::new("."))
        .join(format!("{stem}_drive"))
}

/// What a `--drive` replay produced.
#[derive(Debug, Clone)]
pub struct DriveSummary {
    /// The output bag.
    pub out: PathBuf,
    /// Simulated seconds replayed.
    pub sim_s: f64,
    /// Wall seconds of the DEM.
    pub wall_s: f64,
    /// Setpoints applied / rejected.
    pub accepted: u64,
    /// Setpoints the plant refused.
    pub rejected: u64,
    /// Messages written.
    pub messages: u64,
}

/// Copies recorded messages into the output under the prefix, creating topics on first use.
struct Copier {
    prefix: String,
    topics: HashMap<u16, Option<TopicId>>,
    qos: HashMap<String, Qos>,
}

impl Copier {
    fn copy(&mut self, sink: &mut BagSink, m: &BagMessage) -> Result<()> {
        let id = match self.topics.get(&m.channel.id) {
            Some(id) => *id,
            None => {
                let name = format!("{}{}", self.prefix.trim_end_matches('/'), m.topic());
                let id = match &m.channel.schema {
                    Some(s) if s.encoding == "ros2msg" && m.channel.message_encoding == "cdr" => {
                        let text = String::from_utf8_lossy(&s.data);
                        let qos = self.qos.get(m.topic()).copied().unwrap_or_default();
                        Some(sink.writer_mut().add_topic(&name, &s.name, &text, &qos)?)
                    }
                    _ => {
                        tracing::warn!(
                            "not copying {}: only cdr messages with ros2msg schemas are copied",
                            m.topic()
                        );
                        None
                    }
                };
                self.topics.insert(m.channel.id, id);
                id
            }
        };
        if let Some(id) = id {
            sink.writer_mut().write_with_publish_time(
                id,
                m.log_time_ns,
                m.publish_time_ns,
                &m.data,
            )?;
        }
        Ok(())
    }
}

/// `twin replay BAG --drive`: runs the twin through the bag's setpoint schedule.
pub fn drive(a: &ReplayArgs) -> Result<DriveSummary> {
    let bag = Bag::open(&a.bag).with_context(|| format!("opening {}", a.bag.display()))?;
    let status_topic = record::topic_name(&a.namespace, crate::ros::topics::PLC_STATUS);
    let mut sched = schedule(&bag, &a.prefix, &status_topic)?;
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d} must be a positive number of seconds");
        }
        sched.end_s = sched.end_s.min(d);
    }
    tracing::info!(
        "replaying {:.2} s of {} from its {}: start f {} Hz, v {} km/h, {} changes",
        sched.end_s,
        a.bag.display(),
        sched.source,
        sched.initial.frequency_hz,
        sched.initial.speed_kmh,
        sched.changes.len()
    );
    let plc = PlcConfig {
        cycle_s: a.plc_period,
        ..PlcConfig::default()
    };
    let mut plant = a.plant.build(sched.initial, plc)?;
    let out = a.out.clone().unwrap_or_else(|| default_out(&a.bag));
    let mut sink = BagSink::create(
        &out,
        &a.namespace,
        NodeParams {
            time_scale: TimeScale::Max,
            plc_period_s: a.plc_period,
            soil: a.plant.soil.clone(),
            shovel: a.plant.shovel.clone(),
            depth_m: a.plant.depth,
            preset: a.plant.preset.clone(),
        },
    )?;
    sink.set_offset_ns(sched.offset_ns);
    let mut copier = Copier {
        prefix: a.prefix.clone(),
        topics: HashMap::new(),
        qos: bag
            .info()
            .topics
            .iter()
            .filter_map(|t| Some((t.name.clone(), *t.qos.as_ref()?.first()?)))
            .collect(),
    };
    let end_ns = sched.offset_ns + record::sim_ns(sched.end_s);
    let mut recorded = bag
        .messages()
        .filter(|m| m.as_ref().map_or(true, |m| m.log_time_ns <= end_ns))
        .peekable();

    // The runtime's schedule, without the wall clock: clock every 10 ms, wrench + status per
    // PLC cycle, one diagnostics array per simulated second.
    const CLOCK_PERIOD_S: f64 = 0.01;
    let wall0 = Instant::now();
    let dt = plant.dt();
    let t0 = plant.time();
    let mut next_clock = t0;
    let mut next_diag = t0 + 1.0;
    let mut diag = RuntimeDiagnostics {
        requested_scale: None,
        dt_s: dt,
        ..Default::default()
    };
    let fill = |d: &mut RuntimeDiagnostics, plant: &dem_core::plant::Plant| {
        d.sim_time_s = plant.time();
        d.wall_time_s = wall0.elapsed().as_secs_f64();
        d.mean_factor = (plant.time() - t0) / d.wall_time_s.max(1e-9);
        d.achieved_factor = d.mean_factor;
        d.particles = plant.strip().simulation().particles.len();
        d.setpoints = Some(plant.setpoints());
        let (v, f) = plant.actual();
        d.actual_speed_kmh = v;
        d.actual_frequency_hz = f;
    };
    let mut next_change = 0;
    while plant.time() + 0.5 * dt < sched.end_s {
        let now = plant.time();
        while next_change < sched.changes.len() && sched.changes[next_change].0 <= now + 0.5 * dt {
            let (_, setpoint) = sched.changes[next_change];
            next_change += 1;
            let request = SetpointRequest {
                setpoint,
                source: Source::Replay,
            };
            let e = match plant.apply(setpoint) {
                Ok(held) => {
                    diag.accepted += 1;
                    tracing::info!(?setpoint, "setpoint applied at t = {now:.3} s");
                    TwinEvent::Accepted {
                        time_s: now,
                        request,
                        now: held,
                    }
                }
                Err(error) => {
                    diag.rejected += 1;
                    tracing::warn!("recorded setpoint rejected at t = {now:.3} s: {error}");
                    TwinEvent::Rejected {
                        time_s: now,
                        request,
                        error,
                    }
                }
            };
            sink.event(&e)?;
        }
        let now_ns = sched.offset_ns + record::sim_ns(now);
        while let Some(m) =
            recorded.next_if(|m| m.as_ref().map_or(true, |m| m.log_time_ns <= now_ns))
        {
            copier.copy(&mut sink, &m?)?;
        }
        let sample = plant
            .step()
            .with_context(|| format!("the plant stopped at t = {:.3} s", plant.time()))?;
        let t = plant.time();
        if t + 1e-12 >= next_clock {
            sink.event(&TwinEvent::Clock(t))?;
            next_clock += CLOCK_PERIOD_S;
        }
        if let Some(s) = sample {
            sink.event(&TwinEvent::Wrench {
                time_s: s.time_s,
                load: plant.cycle_load(),
            })?;
            sink.event(&TwinEvent::Plc(s))?;
        }
        if t >= next_diag {
            fill(&mut diag, &plant);
            tracing::info!(
                "replay t {:.2}/{:.2} s, {:.2}x real time",
                t,
                sched.end_s,
                diag.mean_factor
            );
            sink.event(&TwinEvent::Diagnostics(diag.clone()))?;
            next_diag += 1.0;
        }
    }
    for m in recorded {
        copier.copy(&mut sink, &m?)?;
    }
    fill(&mut diag, &plant);
    sink.event(&TwinEvent::Stopped(diag.clone()))?;
    let written = sink.finish()?;
    let summary = DriveSummary {
        out: written.dir.clone(),
        sim_s: plant.time() - t0,
        wall_s: wall0.elapsed().as_secs_f64(),
        accepted: diag.accepted,
        rejected: diag.rejected,
        messages: written.metadata.message_count,
    };
    println!(
        "replayed {:.2} s of {} in {:.1} s ({:.2}x real time): {} setpoints applied, {} rejected; \
         {} messages written to {} (recorded topics under {})",
        summary.sim_s,
        a.bag.display(),
        summary.wall_s,
        summary.sim_s / summary.wall_s.max(1e-9),
        summary.accepted,
        summary.rejected,
        summary.messages,
        summary.out.display(),
        a.prefix
    );
    // The output holds the recorded PlcStatus too: name the twin's topic when comparing.
    println!(
        "compare with: twin compare {} {} --sim-topic {status_topic}",
        a.bag.display(),
        summary.out.display()
    );
    Ok(summary)
}

/// Arguments of the hidden `twin replay-speed` benchmark.
#[derive(clap::Args, Debug)]
pub struct ReplaySpeedArgs {
    /// The bag to read.
    pub bag: PathBuf,
    /// Passes over the bag.
    #[arg(long, default_value_t = 5)]
    pub repeat: u32,
}

/// Replay speed without DDS: open, read and decode every message of a bag, as a replay does
/// before publishing; prints bag seconds per wall second.
pub fn speed(a: ReplaySpeedArgs) -> Result<()> {
    let t0 = Instant::now();
    let mut messages = 0u64;
    let mut duration_ns = 0;
    for _ in 0..a.repeat.max(1) {
        let bag = Bag::open(&a.bag).with_context(|| format!("opening {}", a.bag.display()))?;
        duration_ns = bag.info().duration_ns;
        for m in bag.messages() {
            let m = m?;
            if m.decode_known()?.is_none() {
                tracing::debug!("{}: type {} not decoded", m.topic(), m.type_name());
            }
            messages += 1;
        }
    }
    let wall = t0.elapsed().as_secs_f64() / f64::from(a.repeat.max(1));
    let per_pass = messages / u64::from(a.repeat.max(1));
    println!(
        "replay read+decode: {} messages, {:.2} s of bag in {:.4} s per pass: {:.0}x real time, {:.0} messages/s",
        per_pass,
        duration_ns as f64 * 1e-9,
        wall,
        duration_ns as f64 * 1e-9 / wall.max(1e-12),
        per_pass as f64 / wall.max(1e-12)
    );
    Ok(())
}

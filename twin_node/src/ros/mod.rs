//! The ROS 2 node adapter of `twin run`: the twin as a node that behaves like the harvester's
//! PLC, over ros2-client/RustDDS (no ROS 2 installation needed).
//!
//! One thread (`twin-ros`) runs a small `smol` executor with the node's spinner (parameter
//! services, graph bookkeeping) and a loop that publishes the runtime's events and forwards
//! setpoints to the runtime; a second thread bridges the runtime's blocking event channel
//! into it. DDS names are ROS 2's: topic `plc/status` of namespace `/harvester` is
//! `rt/harvester/plc/status` with type `harvester_msgs::msg::dds_::PlcStatus_`.
//!
//! | topic | type | QoS |
//! |---|---|---|
//! | `plc/status` | `harvester_msgs/msg/PlcStatus` | sensor data (best effort, keep last 5) |
//! | `tool/wrench` | `geometry_msgs/msg/WrenchStamped` | sensor data |
//! | `plc/cmd/vibration` | `harvester_msgs/msg/VibrationCommand` (subscribed) | reliable, keep last 10 |
//! | `plc/cmd/speed` | `harvester_msgs/msg/SpeedCommand` (subscribed) | reliable, keep last 10 |
//! | `/clock` | `rosgraph_msgs/msg/Clock`, every 10 ms simulated | clock (best effort, keep last 1) |
//! | `/diagnostics` | `diagnostic_msgs/msg/DiagnosticArray` | reliable, keep last 10 |
//!
//! Setpoint messages are validated by the plant (the one rule for every source); a message
//! that does not decode (malformed CDR, wrong layout) is counted, logged and reported on
//! `/diagnostics`, and the plant keeps its last good setpoint.

pub mod dds_recorder;
pub mod diagnostics;
pub mod discovery;
pub mod params;
pub mod playback;
pub mod qos;
pub mod raw;
pub mod topics;

use crate::runtime::{RuntimeHandle, SetpointRequest, Source, TwinEvent};
use anyhow::{anyhow, Context as _, Result};
use dem_core::plant::Setpoint;
use diagnostics::DiagState;
use discovery::DiscoveryRange;
use futures::{FutureExt, StreamExt};
use msgs::harvester_msgs::{SpeedCommand, VibrationCommand};
use msgs::RosMessage;
use params::NodeParams;
use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, Publisher, QosProfile};
use rustdds::TopicDescription;
use serde::Serialize;
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;
use std::time::Duration;

/// Settings of the node.
#[derive(Clone, Debug)]
pub struct RosConfig {
    /// Node namespace, e.g. `/harvester`.
    pub namespace: String,
    /// Node base name.
    pub node_name: String,
    /// Who may discover the node.
    pub discovery: DiscoveryRange,
    /// DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: u16,
    /// Parameter values at start.
    pub params: NodeParams,
}

/// Counts of a finished node, for the final log line.
#[derive(Clone, Debug, Default)]
pub struct RosSummary {
    /// PLC status messages published.
    pub plc_status: u64,
    /// Setpoint messages received (decoded).
    pub setpoints: u64,
    /// Command messages that did not decode.
    pub malformed: u64,
    /// Publish calls that failed.
    pub publish_errors: u64,
}

/// The running node; [`RosAdapter::join`] waits for it after the runtime stopped.
pub struct RosAdapter {
    thread: Option<JoinHandle<RosSummary>>,
    stop: smol::channel::Sender<()>,
}

impl RosAdapter {
    /// Creates the participant and node, attaches them to the runtime and starts publishing.
    /// Returns once the node exists (or failed to be created).
    pub fn start(config: RosConfig, runtime: &RuntimeHandle) -> Result<Self> {
        let events = runtime.subscribe();
        let commands = runtime.commands();
        let control = runtime.control();
        let (ready_tx, ready_rx) = mpsc::sync_channel::<Result<()>>(1);
        let (stop, stop_rx) = smol::channel::bounded(1);
        let thread = std::thread::Builder::new()
            .name("twin-ros".into())
            .spawn(move || node_thread(config, events, commands, control, stop_rx, ready_tx))
            .context("spawning the ROS 2 thread")?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self {
                thread: Some(thread),
                stop,
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let _ = thread.join();
                Err(anyhow!("the ROS 2 thread ended during start-up"))
            }
        }
    }

    /// Waits for the node to finish (it does when the runtime stops), at most `timeout`,
    /// then stops it.
    pub fn join(mut self, timeout: Duration) -> RosSummary {
        let t0 = std::time::Instant::now();
        while self.thread.as_ref().is_some_and(|t| !t.is_finished()) && t0.elapsed() < timeout {
            std::thread::sleep(Duration::from_millis(20));
        }
        self.shutdown()
    }

    fn shutdown(&mut self) -> RosSummary {
        let _ = self.stop.try_send(());
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(s)) => s,
            _ => RosSummary::default(),
        }
    }
}

impl Drop for RosAdapter {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Publishers of the node.
struct Outputs {
    plc: Publisher<msgs::harvester_msgs::PlcStatus>,
    wrench: Publisher<msgs::geometry_msgs::WrenchStamped>,
    clock: Publisher<msgs::rosgraph_msgs::Clock>,
    diagnostics: Publisher<msgs::diagnostic_msgs::DiagnosticArray>,
}

fn ros_type<M: RosMessage>() -> MessageTypeName {
    // TYPE_NAME is `pkg/msg/Name`; ros2-client wants (pkg, Name) and adds `msg`.
    let mut parts = M::TYPE_NAME.split('/');
    let package = parts.next().unwrap_or_default();
    let name = parts.next_back().unwrap_or_default();
    MessageTypeName::new(package, name)
}

fn publisher<M: RosMessage>(
    node: &mut Node,
    topic: &str,
    qos: &QosProfile,
) -> Result<Publisher<M>> {
    let name = Name::parse(topic).map_err(|e| anyhow!("topic name {topic}: {e:?}"))?;
    let t = node
        .create_topic(&name, ros_type::<M>(), qos)
        .with_context(|| format!("creating topic {topic}"))?;
    tracing::debug!("publishing {} as {}", t.name(), t.get_type().name());
    node.create_publisher::<M>(&t, Some(qos.clone()))
        .with_context(|| format!("creating the publisher of {topic}"))
}

fn subscription<M: RosMessage + 'static>(
    node: &mut Node,
    topic: &str,
    qos: &QosProfile,
) -> Result<ros2_client::Subscription<M>> {
    let name = Name::parse(topic).map_err(|e| anyhow!("topic name {topic}: {e:?}"))?;
    let t = node
        .create_topic(&name, ros_type::<M>(), qos)
        .with_context(|| format!("creating topic {topic}"))?;
    tracing::debug!("subscribing to {} as {}", t.name(), t.get_type().name());
    node.create_subscription::<M>(&t, Some(qos.clone()))
        .with_context(|| format!("creating the subscription of {topic}"))
}

struct NodeParts {
    /// Held past the node's drop so the participant outlives every endpoint of the node.
    context: Context,
    node: Node,
    out: Outputs,
    vibration: ros2_client::Subscription<VibrationCommand>,
    speed: ros2_client::Subscription<SpeedCommand>,
}

fn build_node(
    config: &RosConfig,
    control: Sender<crate::runtime::RuntimeControl>,
) -> Result<NodeParts> {
    let dp = discovery::participant(config.discovery, config.domain_id)?;
    let context = Context::from_domain_participant(dp).context("creating the ROS 2 context")?;
    let name = NodeName::new(&config.namespace, &config.node_name).map_err(|e| {
        anyhow!(
            "node name {}/{}: {e:?} (a namespace is like /harvester)",
            config.namespace,
            config.node_name
        )
    })?;
    let mut node = context
        .new_node(name, config.params.node_options(control))
        .map_err(|e| anyhow!("creating the ROS 2 node: {e}"))?;
    let sensor = qos::sensor_data();
    let reliable = qos::reliable();
    let out = Outputs {
        plc: publisher(&mut node, topics::PLC_STATUS, &sensor)?,
        wrench: publisher(&mut node, topics::TOOL_WRENCH, &sensor)?,
        clock: publisher(&mut node, topics::CLOCK, &qos::clock())?,
        diagnostics: publisher(&mut node, topics::DIAGNOSTICS, &reliable)?,
    };
    let vibration = subscription(&mut node, topics::CMD_VIBRATION, &reliable)?;
    let speed = subscription(&mut node, topics::CMD_SPEED, &reliable)?;
    Ok(NodeParts {
        context,
        node,
        out,
        vibration,
        speed,
    })
}

/// Publishes, counting (and logging the first few of) the failures.
fn send<M: Serialize>(p: &Publisher<M>, m: M, errors: &mut u64, what: &str) {
    if let Err(e) = p.publish(m) {
        *errors += 1;
        if *errors <= 5 {
            tracing::warn!("publishing {what} failed: {e}");
        }
    }
}

fn node_thread(
    config: RosConfig,
    events: Receiver<TwinEvent>,
    commands: Sender<SetpointRequest>,
    control: Sender<crate::runtime::RuntimeControl>,
    stop: smol::channel::Receiver<()>,
    ready: mpsc::SyncSender<Result<()>>,
) -> RosSummary {
    let NodeParts {
        context,
        mut node,
        out,
        vibration,
        speed,
    } = match build_node(&config, control) {
        Ok(p) => p,
        Err(e) => {
            let _ = ready.send(Err(e));
            return RosSummary::default();
        }
    };
    let ex = smol::LocalExecutor::new();
    match node.spinner() {
        Ok(s) => ex
            .spawn(async move {
                if let Err(e) = s.spin().await {
                    tracing::error!("ROS 2 spinner failed: {e}");
                }
            })
            .detach(),
        Err(e) => {
            let _ = ready.send(Err(anyhow!("starting the ROS 2 spinner: {e}")));
            return RosSummary::default();
        }
    }
    let fqn = node.fully_qualified_name();
    tracing::info!(
        "ROS 2 node {fqn} up: domain {}, discovery {}, topics {ns}/{}, {ns}/{}, {ns}/{}, {ns}/{}, {}, {}",
        config.domain_id,
        config.discovery,
        topics::PLC_STATUS,
        topics::TOOL_WRENCH,
        topics::CMD_VIBRATION,
        topics::CMD_SPEED,
        topics::CLOCK,
        topics::DIAGNOSTICS,
        ns = config.namespace.trim_end_matches('/'),
    );
    let _ = ready.send(Ok(()));

    // Bridge: the runtime's blocking channel into the executor.
    let (ev_tx, ev_rx) = smol::channel::unbounded::<TwinEvent>();
    let bridge = std::thread::Builder::new()
        .name("twin-ros-events".into())
        .spawn(move || loop {
            match events.recv_timeout(Duration::from_millis(100)) {
                Ok(e) => {
                    let last = matches!(e, TwinEvent::Stopped(_));
                    if ev_tx.send_blocking(e).is_err() || last {
                        break;
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) if ev_tx.is_closed() => break,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        });

    let mut diag = DiagState::new(&fqn, config.params.clone());
    let mut summary = RosSummary::default();
    let main = async {
        let mut vib = std::pin::pin!(vibration.async_stream());
        let mut spd = std::pin::pin!(speed.async_stream());
        let setpoint = |s: Setpoint, summary: &mut RosSummary| {
            summary.setpoints += 1;
            tracing::debug!(?s, "setpoint message");
            if commands
                .send(SetpointRequest {
                    setpoint: s,
                    source: Source::Ros,
                })
                .is_err()
            {
                tracing::warn!("setpoint {s:?} dropped: the runtime has stopped");
            }
        };
        loop {
            futures::select! {
                ev = ev_rx.recv().fuse() => {
                    let Ok(ev) = ev else { break };
                    let e = &mut summary.publish_errors;
                    match ev {
                        TwinEvent::Plc(s) => {
                            summary.plc_status += 1;
                            send(&out.plc, topics::plc_status(&s), e, topics::PLC_STATUS);
                            diag.plc(s);
                        }
                        TwinEvent::Wrench { time_s, load } => {
                            send(&out.wrench, topics::wrench(time_s, &load), e, topics::TOOL_WRENCH);
                        }
                        TwinEvent::Clock(t) => send(&out.clock, topics::clock(t), e, topics::CLOCK),
                        TwinEvent::Rejected { time_s, request, error } => {
                            let source = format!("{:?}", request.source).to_lowercase();
                            diag.rejected(time_s, format!("{error} (from {source})"));
                            // At once, not at the next period: the sender wants to know.
                            send(&out.diagnostics, diag.report(), e, topics::DIAGNOSTICS);
                        }
                        TwinEvent::Accepted { .. } => {}
                        TwinEvent::Diagnostics(d) => {
                            diag.runtime(d, false);
                            send(&out.diagnostics, diag.report(), e, topics::DIAGNOSTICS);
                        }
                        TwinEvent::Stopped(d) => {
                            diag.runtime(d, true);
                            send(&out.diagnostics, diag.report(), e, topics::DIAGNOSTICS);
                            break;
                        }
                    }
                }
                m = vib.select_next_some() => match m {
                    Ok((cmd, _info)) => setpoint(Setpoint::VibrationHz(cmd.frequency_hz), &mut summary),
                    Err(err) => {
                        let reason = format!("{err}");
                        tracing::warn!("malformed message on {} dropped: {reason}", topics::CMD_VIBRATION);
                        diag.malformed(topics::CMD_VIBRATION, &reason);
                        send(&out.diagnostics, diag.report(), &mut summary.publish_errors, topics::DIAGNOSTICS);
                    }
                },
                m = spd.select_next_some() => match m {
                    Ok((cmd, _info)) => setpoint(Setpoint::SpeedKmh(cmd.speed_kmh), &mut summary),
                    Err(err) => {
                        let reason = format!("{err}");
                        tracing::warn!("malformed message on {} dropped: {reason}", topics::CMD_SPEED);
                        diag.malformed(topics::CMD_SPEED, &reason);
                        send(&out.diagnostics, diag.report(), &mut summary.publish_errors, topics::DIAGNOSTICS);
                    }
                },
                _ = stop.recv().fuse() => break,
            }
        }
    };
    smol::block_on(ex.run(main));
    summary.malformed = diag.malformed_count();
    ev_rx.close();
    let _ = bridge.map(|b| b.join());
    // Tear down inside out while the participant still runs, or RustDDS logs an error for
    // every endpoint it can no longer remove: our endpoints, then the node (its drop signals
    // the spinner, whose task must still exist to take the signal), then the spinner task,
    // and last the context that holds the participant (the node drops its own context
    // before its writers).
    drop(vibration);
    drop(speed);
    drop(out);
    drop(node);
    drop(ex);
    drop(context);
    tracing::info!(
        "ROS 2 node {fqn} stopped: {} PLC status messages, {} setpoints received, {} malformed, {} publish errors",
        summary.plc_status,
        summary.setpoints,
        summary.malformed,
        summary.publish_errors
    );
    summary
}

//! `twin run`: the digital twin live: the plant in real-time-scaled mode, with its adapters
//! (ROS 2 node, CAN bridge, recorder) attached to the runtime.

use crate::plant_setup::PlantArgs;
use crate::runtime::{self, RuntimeConfig, TimeScale, TwinEvent};
use anyhow::Result;
use dem_core::plant::{PlcConfig, Setpoints};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Arguments of `twin run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Initial vibration frequency setpoint, Hz (0 = off).
    #[arg(long, default_value_t = 9.75)]
    pub frequency: f64,
    /// Initial forward speed setpoint, km/h.
    #[arg(long, default_value_t = 2.0)]
    pub speed: f64,
    /// Simulated seconds per wall second (1 = real time), or `max`.
    #[arg(long, default_value = "1")]
    pub time_scale: TimeScale,
    /// PLC cycle, s of simulated time.
    #[arg(long, default_value_t = 0.1)]
    pub plc_period: f64,
    /// Stop after this many simulated seconds (default: run until SIGINT/SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Node namespace.
    #[arg(long, default_value = "/harvester")]
    pub namespace: String,
    /// DDS discovery range: localhost (default, as ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
    /// or subnet. The environment variable is honoured when the flag is absent.
    #[arg(long, env = "ROS_AUTOMATIC_DISCOVERY_RANGE")]
    pub discovery: Option<String>,
    /// Run without the ROS 2 node (plant and console only).
    #[arg(long)]
    pub no_ros: bool,
    /// Mirror the PLC frames on this SocketCAN interface.
    #[arg(long)]
    pub can: Option<String>,
    /// CAN command timeout, s of simulated time: a command stream without a valid frame for
    /// this long falls back (vibration off, speed 0). At least one PLC cycle.
    #[arg(long, default_value_t = 0.3, value_name = "SECONDS")]
    pub can_timeout: f64,
    /// J1939 source address the twin's harvester ECU claims (ISO 11783-5 address claim),
    /// decimal or 0x hex; it moves to a free one in 0x80-0xF7 when a lower NAME takes it.
    #[arg(long, default_value = "0x80", value_name = "SA", value_parser = parse_can_address)]
    pub can_address: u8,
    /// 64-bit NAME of the twin's ECU, hex [default: 0xA010800000000001: industry group 2,
    /// root harvesters, self-configurable, placeholder manufacturer code 0].
    #[arg(long, value_name = "HEX", value_parser = crate::can::address_claim::parse_name)]
    pub can_name: Option<u64>,
    /// Record every twin topic to this rosbag2 directory.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Print one status line per wall second to stdout (default on a terminal).
    #[arg(long)]
    pub quiet: bool,
}

fn parse_can_address(s: &str) -> Result<u8, String> {
    crate::can::address_claim::parse_address(s, crate::can::TRACTOR_ROLE_ADDRESS)
}

/// Runs the twin until the duration ends or a signal arrives.
pub fn run(a: RunArgs) -> Result<()> {
    if a.can.is_some() {
        crate::can::check_command_timeout(a.can_timeout, a.plc_period)
            .map_err(|e| anyhow::anyhow!("--can-timeout: {e}"))?;
    }
    // The CAN bridge's frames go to the recorder on their own channel.
    let (can_record_tx, can_record_rx) = match (&a.can, &a.record) {
        (Some(_), Some(_)) => {
            let (tx, rx) = std::sync::mpsc::channel();
            (Some(tx), Some(rx))
        }
        _ => (None, None),
    };
    let initial = Setpoints {
        frequency_hz: a.frequency,
        speed_kmh: a.speed,
    }
    .validate()?;
    let plc = PlcConfig {
        cycle_s: a.plc_period,
        ..PlcConfig::default()
    };
    let plant = a.plant.build(initial, plc)?;
    tracing::info!(
        "plant ready: {} particles, dt {:.3e} s; time scale {}",
        plant.strip().simulation().particles.len(),
        plant.dt(),
        a.time_scale
    );
    let handle = runtime::spawn(
        plant,
        RuntimeConfig {
            time_scale: a.time_scale,
            until_s: a.duration,
            ..RuntimeConfig::default()
        },
    );
    let stop = handle.stop_flag();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let events = handle.subscribe();
    // --- recorder (src/record.rs): attached with --record DIR, subscribed before the adapters
    // start so that the bag begins with the plant. ---
    let recorder = match &a.record {
        None => None,
        Some(dir) => Some(crate::record::Recorder::start(
            dir,
            &a.namespace,
            crate::ros::params::NodeParams {
                time_scale: a.time_scale,
                plc_period_s: a.plc_period,
                soil: a.plant.soil.clone(),
                shovel: a.plant.shovel.clone(),
                depth_m: a.plant.depth,
                preset: a.plant.preset.clone(),
            },
            handle.subscribe(),
            can_record_rx,
        )?),
    };
    // --- end recorder ---
    // --- ROS 2 node adapter (src/ros): attached unless --no-ros. ---
    let ros = if a.no_ros {
        None
    } else {
        let config = crate::ros::RosConfig {
            namespace: a.namespace.clone(),
            node_name: "twin".into(),
            discovery: crate::ros::discovery::DiscoveryRange::resolve(a.discovery.as_deref())?,
            domain_id: crate::ros::discovery::domain_id(
                std::env::var("ROS_DOMAIN_ID").ok().as_deref(),
            )?,
            params: crate::ros::params::NodeParams {
                time_scale: a.time_scale,
                plc_period_s: a.plc_period,
                soil: a.plant.soil.clone(),
                shovel: a.plant.shovel.clone(),
                depth_m: a.plant.depth,
                preset: a.plant.preset.clone(),
            },
        };
        Some(crate::ros::RosAdapter::start(config, &handle)?)
    };
    // --- end ROS 2 node adapter ---
    // --- CAN bridge (src/can): attached with --can IFACE. ---
    let can = match &a.can {
        None => None,
        Some(iface) => {
            let config = crate::can::BridgeConfig {
                core: crate::can::CoreConfig {
                    command_timeout_s: a.can_timeout,
                    name: a
                        .can_name
                        .unwrap_or_else(|| crate::can::address_claim::default_name().to_u64()),
                    address: a.can_address,
                },
                record: can_record_tx,
                ..crate::can::BridgeConfig::new(iface)
            };
            let bridge =
                crate::can::CanBridge::spawn(config, handle.subscribe(), handle.commands())?;
            handle.attach_can(iface, bridge.stats());
            Some(bridge)
        }
    };
    // --- end CAN bridge ---
    let mut last_plc = None;
    loop {
        match events.recv_timeout(Duration::from_millis(200)) {
            Ok(TwinEvent::Plc(s)) => last_plc = Some(s),
            Ok(TwinEvent::Accepted {
                time_s,
                request,
                now,
            }) => {
                if !a.quiet {
                    println!(
                        "t {time_s:7.2} s  setpoint from {:?} accepted: now {} Hz, {} km/h",
                        request.source, now.frequency_hz, now.speed_kmh
                    );
                }
            }
            Ok(TwinEvent::Diagnostics(d)) => {
                if !a.quiet {
                    if let Some(s) = last_plc {
                        println!(
                            "t {:7.2} s  RTF {:4.2}  draught {:7.0} N  f {:5.2} Hz  v {:4.2} km/h  depth {:.3} m  particles {}",
                            s.time_s, d.achieved_factor, s.draught_n, s.frequency_hz, s.speed_kmh, s.depth_m, d.particles
                        );
                    }
                }
            }
            Ok(TwinEvent::Stopped(d)) => {
                println!(
                    "stopped at t = {:.2} s after {:.1} s wall: mean real-time factor {:.2}, {} overruns, {} setpoints accepted, {} rejected{}",
                    d.sim_time_s,
                    d.wall_time_s,
                    d.mean_factor,
                    d.overruns,
                    d.accepted,
                    d.rejected,
                    d.error.as_deref().map(|e| format!("; error: {e}")).unwrap_or_default()
                );
                break;
            }
            Ok(_) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if handle.is_finished() && stop.load(Ordering::SeqCst) {
                    break;
                }
            }
            Err(_) => break,
        }
    }
    let d = handle.stop();
    if let Some(r) = recorder {
        // The runtime has stopped: the recorder writes its Stopped event and finishes the bag.
        let r = r.finish()?;
        println!(
            "recorded {} messages ({:.2} s simulated) to {}",
            r.messages,
            r.duration_s,
            r.dir.display()
        );
    }
    if let Some(can) = can {
        // Ends on the runtime's Stopped event; one JSON line for scripts and tests.
        let c = can.join();
        println!(
            "CAN bridge on {}: {} frames sent, {} read, {} commands accepted, {} bad frames rejected, {} stale fallbacks, command latency mean {:.0} µs max {} µs",
            c.interface,
            c.tx_frames,
            c.rx_frames,
            c.commands_accepted,
            c.rejected_frames(),
            c.stale_fallbacks,
            c.latency_mean_us(),
            c.latency_max_us
        );
        println!(
            "can bridge: {}",
            serde_json::to_string(&c).unwrap_or_default()
        );
    }
    // The node publishes the final diagnostics on the runtime's Stopped event, then ends.
    if let Some(ros) = ros {
        ros.join(Duration::from_secs(2));
    }
    if let Some(e) = d.error {
        anyhow::bail!("the plant stopped: {e}");
    }
    Ok(())
}

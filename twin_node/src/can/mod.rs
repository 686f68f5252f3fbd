//! The CAN bridge of `twin run --can IFACE`: the twin's PLC frames on a SocketCAN bus, and
//! command frames from it as setpoints. Frames are those of `msgs/dbc/harvester.dbc`
//! ([`msgs::can`]).
//!
//! # Crate choice
//! `socketcan` 4 with its `tokio` feature: the maintained successor of `tokio-socketcan`
//! (which wraps the old socketcan 1.7 API and pulls in a second mio), 3–7× faster in the
//! reference's round-trip runs, with kernel filters, error masks and netlink interface
//! management. The bridge runs its own current-thread tokio runtime in one thread, beside
//! the runtime thread (plain channels) and the ROS 2 adapter (its own executor).
//!
//! # Behaviour
//! - **Status**: every PLC cycle (100 ms of simulated time by default) the bridge sends
//!   RearHitchStatus, WheelBasedSpeedDist, GroundBasedSpeedDist, HarvesterStatus and
//!   HarvesterSetpoints. At `--time-scale 1` that is every 100 ms of wall time; with other
//!   scales the cycle follows simulated time, as the PLC's own does.
//! - **Commands**: a valid VibrationCommand / SpeedCommand (any source address or priority,
//!   8 bytes, CRC-8 correct, counter advancing) becomes a [`SetpointRequest`] with
//!   [`Source::Can`]; the runtime validates it as every setpoint (one rule for all sources)
//!   and the most recent valid setpoint wins, whatever its source.
//! - **Bad traffic** is counted per kind ([`CanStats`]), logged at debug level and dropped;
//!   it never stops the bridge. Valid frames are not lost to floods: the command frames come
//!   through their own socket, filtered in the kernel to the two command PGNs, with a 4 MiB
//!   receive buffer; a second socket sees everything else (unknown ids, error and remote
//!   frames, other nodes' frames) for counting, and sends the status frames.
//! - **Stale command**: once a command stream has been heard, no valid frame of it within
//!   [`CoreConfig::command_timeout_s`] (300 ms = 3 cycles) of *simulated* time makes the
//!   bridge apply the safe fallback with [`Source::Fallback`]: vibration off (0 Hz) for the
//!   vibration stream, speed 0 km/h for the speed stream (the tractor slows through its
//!   actuator lag, a ramp, not a jump). It logs a warning, counts `stale_fallbacks`, raises
//!   `CommandFallback` in HarvesterSetpoints and the `*_fallback` flags in diagnostics, and
//!   accepts any counter as the new start. The next valid frame of that stream ends the
//!   fallback. Simulated time is used so that the timeout means the same at every time scale.
//! - **Bus loss**: a missing interface, an interface that is down, or a socket error is
//!   logged once with the fix, counted (`bus_lost`), status frames are dropped
//!   (`tx_dropped`) and the bridge retries every second until the interface is back.

// The PLC logic example (the `plc_controller` binary includes the same file).
#[cfg(test)]
mod closed_loop_tests;
#[cfg(test)]
pub mod controller;
mod core;
mod stats;

pub use self::core::{BridgeCore, CoreConfig, RxFrame, RxOutcome};
pub use self::stats::{CanDiagnostics, CanStats};

use crate::runtime::{SetpointRequest, Source, TwinEvent};
use socketcan::tokio::CanSocket;
use socketcan::{CanFrame, EmbeddedFrame, ExtendedId, Frame, SocketOptions};
use std::collections::VecDeque;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Settings of the bridge.
#[derive(Clone, Debug)]
pub struct BridgeConfig {
    /// SocketCAN interface (`can0`, `vcan0`).
    pub interface: String,
    /// Logic settings (command timeout).
    pub core: CoreConfig,
    /// Wait between reconnection attempts.
    pub retry: Duration,
}

impl BridgeConfig {
    /// Defaults for an interface.
    pub fn new(interface: &str) -> Self {
        Self {
            interface: interface.to_string(),
            core: CoreConfig::default(),
            retry: Duration::from_secs(1),
        }
    }
}

/// A running bridge.
pub struct CanBridge {
    stats: Arc<CanStats>,
    interface: String,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl CanBridge {
    /// Starts the bridge thread on runtime events and a setpoint sender. It ends when the
    /// runtime stops (its event stream closes or sends `Stopped`).
    pub fn spawn(
        config: BridgeConfig,
        events: Receiver<TwinEvent>,
        commands: Sender<SetpointRequest>,
    ) -> std::io::Result<Self> {
        let stats = Arc::new(CanStats::default());
        let s2 = stats.clone();
        let interface = config.interface.clone();
        let thread = std::thread::Builder::new()
            .name("can-bridge".into())
            .spawn(move || {
                let rt = match tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                {
                    Ok(rt) => rt,
                    Err(e) => {
                        tracing::error!("CAN bridge: cannot start its tokio runtime: {e}");
                        return;
                    }
                };
                rt.block_on(run(config, events, commands, s2));
            })?;
        Ok(Self {
            stats,
            interface,
            thread: Some(thread),
        })
    }

    /// The live counters (for diagnostics).
    pub fn stats(&self) -> Arc<CanStats> {
        self.stats.clone()
    }

    /// A snapshot of the counters.
    pub fn diagnostics(&self) -> CanDiagnostics {
        self.stats.snapshot(&self.interface)
    }

    /// Waits for the bridge thread (after the runtime stopped).
    pub fn join(mut self) -> CanDiagnostics {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.diagnostics()
    }
}

/// The two sockets of a connection.
struct Sockets {
    /// Command PGNs only (kernel filter); large receive buffer.
    commands: CanSocket,
    /// Everything else, for counting; also sends.
    monitor: CanSocket,
}

const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_RTR_FLAG: u32 = 0x4000_0000;
/// Data page + PDU format + PDU specific: the PGN bits of a PDU2 identifier.
const PGN_MASK: u32 = 0x03FF_FF00;

fn is_command_id(id: u32) -> bool {
    let pgn = msgs::can::j1939::pgn(id);
    pgn == msgs::can::VIBRATION_COMMAND.pgn || pgn == msgs::can::SPEED_COMMAND.pgn
}

/// Whether the interface exists and is up (from sysfs; `None` if it does not exist).
fn link_up(iface: &str) -> Option<bool> {
    let flags = std::fs::read_to_string(format!("/sys/class/net/{iface}/flags")).ok()?;
    let flags = u32::from_str_radix(flags.trim().trim_start_matches("0x"), 16).ok()?;
    Some(flags & 1 != 0)
}

fn open(iface: &str) -> std::io::Result<Sockets> {
    match link_up(iface) {
        None => {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("CAN interface '{iface}' does not exist (for a virtual bus: `ip link add dev {iface} type vcan && ip link set up {iface}`)"),
            ))
        }
        Some(false) => {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotConnected,
                format!("CAN interface '{iface}' is down (`ip link set up {iface}`)"),
            ))
        }
        Some(true) => {}
    }
    let commands = CanSocket::open(iface)?;
    let filters: Vec<(u32, u32)> = [
        msgs::can::VIBRATION_COMMAND.pgn,
        msgs::can::SPEED_COMMAND.pgn,
    ]
    .iter()
    .map(|pgn| {
        (
            CAN_EFF_FLAG | (pgn << 8),
            CAN_EFF_FLAG | CAN_RTR_FLAG | PGN_MASK,
        )
    })
    .collect();
    commands.set_filters(&filters)?;
    let monitor = CanSocket::open(iface)?;
    monitor.set_filter_accept_all()?;
    monitor.set_error_filter_accept_all()?;
    for s in [&commands, &monitor] {
        // SO_RCVBUFFORCE needs CAP_NET_ADMIN; fall back to what SO_RCVBUF allows.
        if s.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, 4 << 20)
            .is_err()
        {
            let _ = s.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUF, 4 << 20);
        }
    }
    Ok(Sockets { commands, monitor })
}

fn rx_frame(f: &CanFrame) -> RxFrame<'_> {
    match f {
        CanFrame::Data(d) => RxFrame::Data {
            id: d.raw_id(),
            extended: d.is_extended(),
            data: d.data(),
        },
        CanFrame::Remote(r) => RxFrame::Remote { id: r.raw_id() },
        CanFrame::Error(e) => RxFrame::Error {
            class: e.id_word() & 0x1FFF_FFFF,
        },
    }
}

/// The bridge state that outlives a connection.
struct State {
    core: BridgeCore,
    stats: Arc<CanStats>,
    commands: Sender<SetpointRequest>,
    /// Read times of CAN setpoints on their way to the runtime (it handles them in order).
    pending: VecDeque<Instant>,
    window: (Instant, u64),
}

impl State {
    fn frame(&mut self, f: &CanFrame, from_command_socket: bool) {
        // The monitor socket also sees the command frames; the command socket counts them.
        if !from_command_socket {
            if let CanFrame::Data(d) = f {
                if d.is_extended() && is_command_id(d.raw_id()) {
                    return;
                }
            }
        }
        if let RxOutcome::Setpoint(req) = self.core.on_frame(rx_frame(f)) {
            self.pending.push_back(Instant::now());
            let _ = self.commands.send(req);
        }
        // Peak frames per second over one-second windows.
        let now = Instant::now();
        self.window.1 += 1;
        if now.duration_since(self.window.0) >= Duration::from_secs(1) {
            self.stats.peak_rx_per_s.fetch_max(self.window.1, Relaxed);
            self.window = (now, 0);
        }
    }

    /// Returns false when the runtime has stopped.
    fn event(&mut self, e: TwinEvent, socks: Option<&Sockets>) -> bool {
        if let TwinEvent::Accepted { request, .. } | TwinEvent::Rejected { request, .. } = &e {
            if request.source == Source::Can {
                if let Some(t) = self.pending.pop_front() {
                    self.stats.latency(t.elapsed().as_micros() as u64);
                }
            }
        }
        let (frames, fallbacks) = self.core.on_event(&e);
        for r in fallbacks {
            let _ = self.commands.send(r);
        }
        for (id, data) in frames {
            let sent = socks.and_then(|s| {
                let f = CanFrame::new(ExtendedId::new(id)?, &data)?;
                // Never block the loop on a full queue (bus off): drop and count instead.
                s.monitor.try_write_frame(f).ok()
            });
            match sent {
                Some(()) => CanStats::inc(&self.stats.tx_frames),
                None => CanStats::inc(&self.stats.tx_dropped),
            }
        }
        !matches!(e, TwinEvent::Stopped(_))
    }
}

/// Reads every frame already queued (batching the wake-ups under floods).
fn drain(sock: &CanSocket, first: CanFrame, st: &mut State, command: bool) {
    st.frame(&first, command);
    for _ in 0..1024 {
        match sock.try_read_frame() {
            Ok(f) => st.frame(&f, command),
            Err(_) => break,
        }
    }
}

async fn run(
    config: BridgeConfig,
    events: Receiver<TwinEvent>,
    commands: Sender<SetpointRequest>,
    stats: Arc<CanStats>,
) {
    let iface = config.interface.clone();
    // The runtime's std channel into the async world.
    let (ev_tx, mut ev_rx) = tokio::sync::mpsc::unbounded_channel();
    std::thread::Builder::new()
        .name("can-events".into())
        .spawn(move || {
            while let Ok(e) = events.recv() {
                if ev_tx.send(e).is_err() {
                    break;
                }
            }
        })
        .ok();
    let mut st = State {
        core: BridgeCore::new(config.core, stats.clone()),
        stats: stats.clone(),
        commands,
        pending: VecDeque::new(),
        window: (Instant::now(), 0),
    };
    let mut socks: Option<Sockets> = None;
    let mut last_error: Option<String> = None;
    let mut check = tokio::time::interval(config.retry);
    loop {
        let connected = socks.is_some();
        let mut lost: Option<String> = None;
        tokio::select! {
            e = ev_rx.recv() => match e {
                Some(e) => if !st.event(e, socks.as_ref()) { break },
                None => break,
            },
            r = async { socks.as_ref().expect("guarded").commands.read_frame().await }, if connected => match r {
                Ok(f) => drain(&socks.as_ref().expect("guarded").commands, f, &mut st, true),
                Err(e) => lost = Some(format!("reading: {e}")),
            },
            r = async { socks.as_ref().expect("guarded").monitor.read_frame().await }, if connected => match r {
                Ok(f) => drain(&socks.as_ref().expect("guarded").monitor, f, &mut st, false),
                Err(e) => lost = Some(format!("reading: {e}")),
            },
            _ = check.tick() => {
                if connected {
                    if link_up(&iface) != Some(true) {
                        lost = Some(match link_up(&iface) {
                            None => "the interface disappeared".into(),
                            _ => "the interface went down".into(),
                        });
                    }
                } else {
                    match open(&iface) {
                        Ok(s) => {
                            tracing::info!("CAN bridge on {iface}: connected (sending PLC frames, listening for commands)");
                            stats.connected.store(true, Relaxed);
                            CanStats::inc(&stats.connects);
                            last_error = None;
                            socks = Some(s);
                        }
                        Err(e) => {
                            let msg = e.to_string();
                            if last_error.as_deref() != Some(msg.as_str()) {
                                tracing::error!("CAN bridge: {msg}; retrying every {:?}", config.retry);
                                last_error = Some(msg);
                            }
                        }
                    }
                }
            }
        }
        if let Some(why) = lost {
            tracing::error!("CAN bus {iface} lost ({why}); reconnecting when it is back");
            stats.connected.store(false, Relaxed);
            CanStats::inc(&stats.bus_lost);
            socks = None;
            last_error = None;
        }
    }
    stats.connected.store(false, Relaxed);
}

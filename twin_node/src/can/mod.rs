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
//!   the command timeout (`--can-timeout SECONDS`, [`CoreConfig::command_timeout_s`];
//!   default 300 ms = 3 cycles; at least one PLC cycle) of *simulated* time makes the
//!   bridge apply the safe fallback with [`Source::Fallback`]: vibration off (0 Hz) for the
//!   vibration stream, speed 0 km/h for the speed stream (the tractor slows through its
//!   actuator lag, a ramp, not a jump). It logs a warning, counts `stale_fallbacks`, raises
//!   `CommandFallback` in HarvesterSetpoints and the `*_fallback` flags in diagnostics, and
//!   accepts any counter as the new start. The next valid frame of that stream ends the
//!   fallback. Simulated time is used so that the timeout means the same at every time scale.
//! - **Bus loss**: a missing interface, an interface that is down, or a socket error is
//!   logged once with the fix, counted (`bus_lost`), status frames are dropped
//!   (`tx_dropped`) and the bridge retries every second until the interface is back.
//! - **Address claim** (ISO 11783-5, [`address_claim`]): the twin's harvester ECU claims its
//!   source address (`--can-address`, default 0x80) with its 64-bit NAME (`--can-name`,
//!   default [`address_claim::default_name`]: industry group 2, root harvesters,
//!   self-configurable, placeholder manufacturer code 0) on every (re)connection, holds all
//!   other frames back for 250 ms of wall time, answers Requests for Address Claimed, and on
//!   a contest keeps its address (lower NAME) or moves to the next free dynamic address
//!   (128–247), or sends Cannot Claim and stops sending when it cannot move. HarvesterStatus
//!   and HarvesterSetpoints go out from the claimed address; the ISO 11783-7 frames keep the
//!   tractor-ECU role's 0xF0 (not claimed: on a real bus the tractor claims it), but are held
//!   back with the rest. Claim state, address and NAME are in the counters (`/diagnostics`).
//! - **Recording** (`--record DIR` with `--can`): every frame written and every frame read
//!   (valid or not, both sockets) goes to the recorder as a [`RecordedFrame`], which writes
//!   it to `<ns>/can/frames` (`can_msgs/msg/Frame`, `header.frame_id` = `rx` or `tx`),
//!   stamped with the simulated time the bridge had reached when it read or wrote the frame
//!   (the latest Clock or PLC event: at most one clock period, 10 ms, behind; status frames
//!   exactly at their PLC cycle).

// The PLC logic example (the `plc_controller` binary includes the same file).
pub mod address_claim;
#[cfg(test)]
mod closed_loop_tests;
#[cfg(test)]
pub mod controller;
mod core;
mod stats;

pub use self::core::{
    check_command_timeout, BridgeCore, CoreConfig, RxFrame, RxOutcome, TRACTOR_ROLE_ADDRESS,
};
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
    /// Where every frame written or read goes (the recorder), if anywhere.
    pub record: Option<Sender<RecordedFrame>>,
}

impl BridgeConfig {
    /// Defaults for an interface.
    pub fn new(interface: &str) -> Self {
        Self {
            interface: interface.to_string(),
            core: CoreConfig::default(),
            retry: Duration::from_secs(1),
            record: None,
        }
    }
}

/// Which way a recorded frame went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Read from the bus.
    Rx,
    /// Written by the twin.
    Tx,
}

impl Direction {
    /// `rx` or `tx` (the `header.frame_id` of the recorded frame).
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Rx => "rx",
            Direction::Tx => "tx",
        }
    }
}

/// A frame the bridge wrote or read, for the recorder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordedFrame {
    /// Simulated time the bridge had reached when it read or wrote the frame, s.
    pub time_s: f64,
    /// Read or written.
    pub direction: Direction,
    /// Identifier without flags (error class bits for error frames).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Remote frame.
    pub rtr: bool,
    /// Error frame.
    pub error: bool,
    /// Data length code.
    pub dlc: u8,
    /// Payload, zero-padded.
    pub data: [u8; 8],
}

impl RecordedFrame {
    fn new(time_s: f64, direction: Direction, f: &CanFrame) -> Self {
        let mut data = [0u8; 8];
        let payload = f.data();
        let n = payload.len().min(8);
        data[..n].copy_from_slice(&payload[..n]);
        let (id, extended, rtr, error) = match f {
            CanFrame::Data(d) => (d.raw_id(), d.is_extended(), false, false),
            CanFrame::Remote(r) => (r.raw_id(), r.is_extended(), true, false),
            CanFrame::Error(e) => (e.id_word() & 0x1FFF_FFFF, false, false, true),
        };
        Self {
            time_s,
            direction,
            id,
            extended,
            rtr,
            error,
            dlc: f.dlc().min(8) as u8,
            data,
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
        // Built here so that NAME, address and timeout are in the counters at once.
        let core = BridgeCore::new(config.core, stats.clone());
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
                rt.block_on(run(config, core, events, commands, s2));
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
    record: Option<Sender<RecordedFrame>>,
    /// Origin of the wall clock of the address claim.
    t0: Instant,
    /// Read times of CAN setpoints on their way to the runtime (it handles them in order).
    pending: VecDeque<Instant>,
    window: (Instant, u64),
}

impl State {
    fn now_s(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    fn record(&mut self, direction: Direction, f: &CanFrame) {
        if let Some(tx) = &self.record {
            if tx
                .send(RecordedFrame::new(self.core.sim_time_s(), direction, f))
                .is_err()
            {
                // The recorder has finished (or failed): stop offering frames.
                self.record = None;
            }
        }
    }

    /// Writes one frame from the monitor socket, counting and recording it.
    fn send(&mut self, socks: Option<&Sockets>, id: u32, data: &[u8]) {
        let frame = ExtendedId::new(id).and_then(|i| CanFrame::new(i, data));
        // Never block the loop on a full queue (bus off): drop and count instead.
        let sent = match (socks, &frame) {
            (Some(s), Some(f)) => s.monitor.try_write_frame(*f).is_ok(),
            _ => false,
        };
        match (sent, frame) {
            (true, Some(f)) => {
                CanStats::inc(&self.stats.tx_frames);
                self.record(Direction::Tx, &f);
            }
            _ => CanStats::inc(&self.stats.tx_dropped),
        }
    }

    fn frame(&mut self, f: &CanFrame, from_command_socket: bool, socks: &Sockets) {
        // The monitor socket also sees the command frames; the command socket counts them.
        if !from_command_socket {
            if let CanFrame::Data(d) = f {
                if d.is_extended() && is_command_id(d.raw_id()) {
                    return;
                }
            }
        }
        self.record(Direction::Rx, f);
        let now = self.now_s();
        match self.core.on_frame(rx_frame(f), now) {
            RxOutcome::Setpoint(req) => {
                self.pending.push_back(Instant::now());
                let _ = self.commands.send(req);
            }
            RxOutcome::Network(replies) => {
                for (id, data) in replies {
                    self.send(Some(socks), id, &data);
                }
            }
            _ => {}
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
        let now = self.now_s();
        let (frames, fallbacks) = self.core.on_event(&e, now);
        for r in fallbacks {
            let _ = self.commands.send(r);
        }
        for (id, data) in frames {
            self.send(socks, id, &data);
        }
        !matches!(e, TwinEvent::Stopped(_))
    }
}

/// Reads every frame already queued (batching the wake-ups under floods).
fn drain(socks: &Sockets, first: CanFrame, st: &mut State, command: bool) {
    let sock = if command {
        &socks.commands
    } else {
        &socks.monitor
    };
    st.frame(&first, command, socks);
    for _ in 0..1024 {
        match sock.try_read_frame() {
            Ok(f) => st.frame(&f, command, socks),
            Err(_) => break,
        }
    }
}

async fn run(
    config: BridgeConfig,
    core: BridgeCore,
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
        core,
        stats: stats.clone(),
        commands,
        record: config.record.clone(),
        t0: Instant::now(),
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
                Ok(f) => drain(socks.as_ref().expect("guarded"), f, &mut st, true),
                Err(e) => lost = Some(format!("reading: {e}")),
            },
            r = async { socks.as_ref().expect("guarded").monitor.read_frame().await }, if connected => match r {
                Ok(f) => drain(socks.as_ref().expect("guarded"), f, &mut st, false),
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
                            // Address Claimed first; status frames after the hold-off.
                            let (id, data) = st.core.on_connect(st.now_s());
                            st.send(Some(&s), id, &data);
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
            st.core.on_disconnect();
            socks = None;
            last_error = None;
        }
    }
    stats.connected.store(false, Relaxed);
}

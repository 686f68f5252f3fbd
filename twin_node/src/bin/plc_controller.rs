//! `plc_controller`: example PLC logic run against the twin over a CAN bus.
//!
//! Reads HarvesterStatus frames, answers each with a VibrationCommand from the draught
//! limiter (a PI on frequency, see `src/can/controller.rs`), and prints one line per cycle:
//!
//! ```text
//! twin run --no-ros --can vcan0 --duration 20 &
//! plc_controller --can vcan0 --limit 6000
//! ```

#[path = "../can/controller.rs"]
mod controller;

use anyhow::{Context, Result};
use clap::Parser;
use controller::{DraughtLimiter, LimiterConfig};
use socketcan::{CanFrame, CanSocket, EmbeddedFrame, ExtendedId, Frame, Socket, SocketOptions};
use std::time::{Duration, Instant};

/// Draught limiter commanding the vibration frequency over CAN.
#[derive(Parser, Debug)]
#[command(name = "plc_controller", version)]
struct Args {
    /// SocketCAN interface.
    #[arg(long, default_value = "vcan0")]
    can: String,
    /// Draught limit, N.
    #[arg(long, default_value_t = 6000.0)]
    limit: f64,
    /// Proportional gain, Hz/N.
    #[arg(long, default_value_t = 0.0005)]
    kp: f64,
    /// Integral gain, Hz/(N·s).
    #[arg(long, default_value_t = 0.002)]
    ki: f64,
    /// Frequency at zero error, Hz.
    #[arg(long, default_value_t = 9.75)]
    base: f64,
    /// Lowest commanded frequency, Hz.
    #[arg(long, default_value_t = 5.0)]
    min: f64,
    /// Highest commanded frequency, Hz.
    #[arg(long, default_value_t = 18.0)]
    max: f64,
    /// Stop after this many status frames (default: until no status arrives for --idle).
    #[arg(long)]
    frames: Option<u64>,
    /// Stop when no status frame arrived for this many wall seconds.
    #[arg(long, default_value_t = 30.0)]
    idle: f64,
    /// Source address of the commands.
    #[arg(long, default_value_t = 0x81)]
    source_address: u8,
}

fn main() -> Result<()> {
    let a = Args::parse();
    let sock = CanSocket::open(&a.can).with_context(|| {
        format!(
            "opening CAN interface '{}' (does it exist and is it up?)",
            a.can
        )
    })?;
    // Only the status PGN (any sender): the rest of the bus is not this controller's business.
    let pgn = msgs::can::HARVESTER_STATUS.pgn;
    sock.set_filters(&[(0x8000_0000 | (pgn << 8), 0xC3FF_FF00)])?;
    sock.set_read_timeout(Duration::from_millis(200))?;
    let mut lim = DraughtLimiter::new(LimiterConfig {
        limit_n: a.limit,
        kp_hz_per_n: a.kp,
        ki_hz_per_n_s: a.ki,
        base_hz: a.base,
        min_hz: a.min,
        max_hz: a.max,
        ..LimiterConfig::default()
    });
    let cmd_id = msgs::can::j1939::id(6, msgs::can::VIBRATION_COMMAND.pgn, a.source_address, 0xFF);
    let id = ExtendedId::new(cmd_id).context("command identifier")?;
    let (mut n, mut bad, mut last) = (0u64, 0u64, Instant::now());
    println!("plc_controller: limit {} N on {}", a.limit, a.can);
    loop {
        if a.frames.is_some_and(|f| n >= f) || last.elapsed().as_secs_f64() > a.idle {
            break;
        }
        let f = match sock.read_frame() {
            Ok(f) => f,
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut =>
            {
                continue
            }
            Err(e) => return Err(e).context("reading the CAN bus"),
        };
        let CanFrame::Data(d) = f else { continue };
        match lim.on_status(d.data()) {
            Ok((s, cmd)) => {
                n += 1;
                last = Instant::now();
                let frame = CanFrame::new(id, &cmd).context("command frame")?;
                sock.write_frame(&frame).context("writing the command")?;
                println!(
                    "cycle {n:5}  draught {:8.0} N  f {:5.2} Hz  command {:5.2} Hz",
                    s.draught_n, s.frequency_hz, lim.last_command_hz
                );
            }
            Err(e) => {
                bad += 1;
                eprintln!(
                    "plc_controller: status frame 0x{:08X} ignored: {e}",
                    d.raw_id()
                );
            }
        }
    }
    println!(
        "plc_controller: {n} status frames, {bad} refused, last command {:.2} Hz",
        lim.last_command_hz
    );
    Ok(())
}

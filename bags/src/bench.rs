//! Recording throughput for small messages: `PlcStatus` (≈100 B of CDR) written with zstd
//! chunks on one core, the target being 500,000 messages/s. Shared by
//! `benches/record.rs` and the hidden `twin bag bench`.

use std::path::Path;
use std::time::Instant;

use msgs::builtin_interfaces::Time;
use msgs::harvester_msgs::PlcStatus;
use msgs::std_msgs::Header;
use serde::Serialize;

use crate::error::Result;
use crate::qos::Qos;
use crate::writer::{BagWriter, WriterOptions};

/// The recording target, messages per second.
pub const TARGET_MSGS_PER_S: f64 = 500_000.0;

/// One benchmark case.
#[derive(Debug, Clone, Serialize)]
pub struct BenchCase {
    /// What was measured.
    pub name: String,
    /// Messages written.
    pub messages: u64,
    /// Payload size, bytes.
    pub payload_bytes: usize,
    /// Wall time including `finish()`, s.
    pub seconds: f64,
    /// Messages per second.
    pub msgs_per_s: f64,
    /// `msgs_per_s` / [`TARGET_MSGS_PER_S`].
    pub ratio_to_target: f64,
    /// Bag file size, bytes.
    pub file_bytes: u64,
}

fn status(i: u64) -> PlcStatus {
    // A plausible signal (not constant) so that zstd does not get an unrealistically easy
    // stream: draught varies with the vibration, sequence and stamp count up.
    let t = i as f64 * 0.1;
    PlcStatus {
        header: Header::new(Time::from_nanos((i * 100_000_000) as i64), "hitch_link"),
        sequence_number: i as u32,
        draught_force_n: 17_000.0 + 800.0 * (t * 9.75 * std::f64::consts::TAU).sin(),
        vibration_frequency_hz: 9.75 + 0.01 * (t * 0.3).sin(),
        vibration_amplitude_m: 0.012,
        forward_speed_kmh: 2.0 + 0.02 * (t * 0.7).cos(),
        working_depth_m: 0.2,
        vibration_frequency_setpoint_hz: 9.75,
        forward_speed_setpoint_kmh: 2.0,
        vibration_state: PlcStatus::VIBRATION_ON,
    }
}

/// Runs both cases in `scratch` (created, then removed): pre-encoded payloads through
/// [`BagWriter::write`], and encode-and-write through [`BagWriter::write_message`].
pub fn run(scratch: &Path, messages: u64) -> Result<Vec<BenchCase>> {
    let mut out = Vec::new();
    // Pre-encode a cycle of distinct payloads: measures the recorder, not the encoder.
    let cycle: Vec<Vec<u8>> = (0..4096)
        .map(|i| msgs::to_cdr(&status(i)))
        .collect::<std::result::Result<_, _>>()
        .map_err(|source| crate::BagError::Msg {
            context: "benchmark payload".into(),
            source,
        })?;
    let payload_bytes = cycle[0].len();
    // The producer's values are made up front: the encode case times encoding, not sin().
    let statuses: Vec<PlcStatus> = (0..4096).map(status).collect();
    let mut m = status(0);
    for encode in [false, true] {
        let dir = scratch.join(if encode { "encode" } else { "raw" });
        let _ = std::fs::remove_dir_all(&dir);
        let start = Instant::now();
        let mut w = BagWriter::create(&dir, WriterOptions::default())?;
        let topic = w.add_message_topic::<PlcStatus>("/harvester/plc/status", &Qos::default())?;
        for i in 0..messages {
            let t = i * 100_000_000;
            if encode {
                let src = &statuses[(i % 4096) as usize];
                m.header.stamp = src.header.stamp;
                m.sequence_number = i as u32;
                m.draught_force_n = src.draught_force_n;
                m.vibration_frequency_hz = src.vibration_frequency_hz;
                m.forward_speed_kmh = src.forward_speed_kmh;
                w.write_message(topic, t, &m)?;
            } else {
                w.write(topic, t, &cycle[(i % 4096) as usize])?;
            }
        }
        let written = w.finish()?;
        let seconds = start.elapsed().as_secs_f64();
        let file_bytes = std::fs::metadata(&written.mcap_path).map_or(0, |m| m.len());
        let rate = messages as f64 / seconds;
        out.push(BenchCase {
            name: if encode {
                "PlcStatus encode + write, zstd, 1 thread".into()
            } else {
                "PlcStatus pre-encoded write, zstd, 1 thread".into()
            },
            messages,
            payload_bytes,
            seconds,
            msgs_per_s: rate,
            ratio_to_target: rate / TARGET_MSGS_PER_S,
            file_bytes,
        });
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(scratch);
    Ok(out)
}

/// One line per case for terminals.
pub fn format(cases: &[BenchCase]) -> String {
    cases
        .iter()
        .map(|c| {
            format!(
                "{}: {} messages of {} B in {:.3} s = {:.0} msg/s ({:.2}x the {:.0} msg/s target), {:.1} B/msg on disk\n",
                c.name,
                c.messages,
                c.payload_bytes,
                c.seconds,
                c.msgs_per_s,
                c.ratio_to_target,
                TARGET_MSGS_PER_S,
                c.file_bytes as f64 / c.messages.max(1) as f64
            )
        })
        .collect()
}

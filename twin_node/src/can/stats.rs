//! Counters of the CAN bridge, shared with the runtime's diagnostics (and so `/diagnostics`).

use super::address_claim::ClaimState;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering::Relaxed};

macro_rules! counters {
    ($( $(#[$doc:meta])* $name:ident ),* $(,)?) => {
        /// Live counters, updated by the bridge thread, read by anyone (lock-free).
        #[derive(Debug, Default)]
        pub struct CanStats {
            $( $(#[$doc])* pub $name: AtomicU64, )*
            /// The sockets are open on an interface that is up.
            pub connected: AtomicBool,
            /// The vibration-command fallback is active.
            pub vibration_fallback: AtomicBool,
            /// The speed-command fallback is active.
            pub speed_fallback: AtomicBool,
            /// The twin's current source address (claimed, being claimed, or last lost).
            pub source_address: AtomicU8,
            /// [`ClaimState::code`] of the address claim.
            pub address_state: AtomicU8,
            /// The twin's NAME.
            pub name: AtomicU64,
            /// `f64::to_bits` of the command timeout, s of simulated time.
            pub command_timeout_bits: AtomicU64,
        }

        /// A snapshot of [`CanStats`] (what diagnostics carry).
        #[derive(Clone, Debug, Default, PartialEq, Serialize)]
        pub struct CanDiagnostics {
            /// Interface name.
            pub interface: String,
            /// The sockets are open on an interface that is up.
            pub connected: bool,
            /// The vibration-command fallback is active.
            pub vibration_fallback: bool,
            /// The speed-command fallback is active.
            pub speed_fallback: bool,
            /// The twin's source address (claimed, being claimed, or last lost).
            pub source_address: u8,
            /// Address claim: `idle`, `claiming`, `claimed` or `cannot_claim` (sending nothing).
            pub address_state: String,
            /// The twin's 64-bit NAME, hex.
            pub name: String,
            /// A command stream falls back after this much simulated time without a frame, s.
            pub command_timeout_s: f64,
            $( $(#[$doc])* pub $name: u64, )*
        }

        impl CanStats {
            /// A consistent-enough snapshot (each counter read once).
            pub fn snapshot(&self, interface: &str) -> CanDiagnostics {
                CanDiagnostics {
                    interface: interface.to_string(),
                    connected: self.connected.load(Relaxed),
                    vibration_fallback: self.vibration_fallback.load(Relaxed),
                    speed_fallback: self.speed_fallback.load(Relaxed),
                    source_address: self.source_address.load(Relaxed),
                    address_state: ClaimState::from_code(self.address_state.load(Relaxed))
                        .as_str()
                        .to_string(),
                    name: format!("0x{:016X}", self.name.load(Relaxed)),
                    command_timeout_s: f64::from_bits(self.command_timeout_bits.load(Relaxed)),
                    $( $name: self.$name.load(Relaxed), )*
                }
            }
        }

        impl CanDiagnostics {
            /// Name/value pairs for a `diagnostic_msgs/KeyValue` list.
            // For the ROS 2 adapter's /diagnostics (it reads `RuntimeDiagnostics::can`).
            #[allow(dead_code)]
            pub fn key_values(&self) -> Vec<(String, String)> {
                vec![
                    ("interface".into(), self.interface.clone()),
                    ("connected".into(), self.connected.to_string()),
                    ("vibration_fallback".into(), self.vibration_fallback.to_string()),
                    ("speed_fallback".into(), self.speed_fallback.to_string()),
                    ("source_address".into(), format!("0x{:02X}", self.source_address)),
                    ("address_state".into(), self.address_state.clone()),
                    ("name".into(), self.name.clone()),
                    ("command_timeout_s".into(), self.command_timeout_s.to_string()),
                    $( (stringify!($name).into(), self.$name.to_string()), )*
                ]
            }
        }
    };
}

counters! {
    /// Frames read from the bus (every kind).
    rx_frames,
    /// Valid command frames handed to the runtime as setpoints.
    commands_accepted,
    /// CAN setpoints the runtime refused (the common setpoint validation).
    setpoints_rejected,
    /// Frames of a known message with the wrong data length.
    bad_length,
    /// Frames whose CRC-8 does not match.
    bad_checksum,
    /// Command frames repeating the last counter.
    repeated_counter,
    /// Command frames with a counter that went backwards.
    stale_counter,
    /// Command values marked error / not available.
    not_available,
    /// Identifiers not in harvester.dbc (11-bit ones included).
    unknown_id,
    /// Frames of the DBC that the twin sends itself, seen from another node.
    foreign_status,
    /// Remote (RTR) frames.
    remote_frames,
    /// Error frames.
    error_frames,
    /// Stale-command fallbacks applied (no valid command within the timeout).
    stale_fallbacks,
    /// Frames written.
    tx_frames,
    /// Status frames held back: the address claim's 250 ms hold-off, or no address held.
    tx_held,
    /// Address Claimed (and Cannot Claim) frames sent.
    claims_sent,
    /// Address Claimed frames of other nodes for the twin's address (won or lost).
    address_contests,
    /// Moves to another address after losing a contest.
    address_changes,
    /// Times the twin lost its address for good and sent Cannot Claim (it then sends nothing).
    cannot_claim,
    /// Requests for Address Claimed answered.
    claim_requests,
    /// Frames that could not be written (bus down, queue full).
    tx_dropped,
    /// Times the bus was lost (interface missing, down, or a socket error).
    bus_lost,
    /// Successful (re)connections.
    connects,
    /// Command frames whose setpoint the runtime has acted on (accepted or rejected).
    latency_count,
    /// Sum of command-frame-read → runtime-applied latencies, µs.
    latency_sum_us,
    /// Largest such latency, µs.
    latency_max_us,
    /// Frames read in the busiest one-second window so far.
    peak_rx_per_s,
}

impl CanStats {
    /// Adds one to a counter.
    pub fn inc(c: &AtomicU64) {
        c.fetch_add(1, Relaxed);
    }

    /// Records a command-to-setpoint latency.
    pub fn latency(&self, us: u64) {
        self.latency_count.fetch_add(1, Relaxed);
        self.latency_sum_us.fetch_add(us, Relaxed);
        self.latency_max_us.fetch_max(us, Relaxed);
    }
}

impl CanDiagnostics {
    /// Mean command-to-setpoint latency, µs.
    pub fn latency_mean_us(&self) -> f64 {
        self.latency_sum_us as f64 / self.latency_count.max(1) as f64
    }

    /// Bad frames of every kind.
    pub fn rejected_frames(&self) -> u64 {
        self.bad_length
            + self.bad_checksum
            + self.repeated_counter
            + self.stale_counter
            + self.not_available
            + self.unknown_id
            + self.remote_frames
            + self.error_frames
    }
}

//! Prints the CDR bytes and the `ros2msg` schema of one sample of every message type, as hex,
//! one `TYPE_NAME CDR_HEX SCHEMA_HEX` line each. `scripts/cdr_crosscheck.py` compares them
//! with independent ROS 2 serializers (rosbags, Cyclone DDS).
//!
//! `cargo run -p msgs --example cdr_samples`

#[path = "../tests/common/mod.rs"]
mod common;

use msgs::{to_cdr, RosMessage};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn line<T: RosMessage>(sample: &T) {
    let cdr = to_cdr(sample).expect("samples encode");
    println!(
        "{} {} {}",
        T::TYPE_NAME,
        hex(&cdr),
        hex(T::ros2msg_schema().as_bytes())
    );
}

fn main() {
    line(&common::time());
    line(&common::header());
    line(&common::vector3());
    line(&common::wrench());
    line(&common::wrench_stamped());
    line(&common::clock());
    line(&common::key_value());
    line(&common::diagnostic_status());
    line(&common::diagnostic_array());
    line(&common::plc_status());
    line(&common::vibration_command());
    line(&common::speed_command());
    line(&common::field_observation());
}

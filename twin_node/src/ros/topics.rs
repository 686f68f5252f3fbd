//! The twin's topics (names relative to the node namespace, ROS 2 types) and the conversion
//! of runtime events into their messages. Every stamp is simulated time.

use dem_core::digging::ToolLoad;
use dem_core::plant::PlcSample;
use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::{Vector3, Wrench, WrenchStamped};
use msgs::harvester_msgs::PlcStatus;
use msgs::rosgraph_msgs::Clock;
use msgs::std_msgs::Header;

/// PLC status, relative to the namespace (`harvester_msgs/msg/PlcStatus`, sensor data QoS).
pub const PLC_STATUS: &str = "plc/status";
/// Vibration setpoints (`harvester_msgs/msg/VibrationCommand`, reliable).
pub const CMD_VIBRATION: &str = "plc/cmd/vibration";
/// Speed setpoints (`harvester_msgs/msg/SpeedCommand`, reliable).
pub const CMD_SPEED: &str = "plc/cmd/speed";
/// Tool load (`geometry_msgs/msg/WrenchStamped`, SI, sensor data QoS).
pub const TOOL_WRENCH: &str = "tool/wrench";
/// Simulated time (`rosgraph_msgs/msg/Clock`, clock QoS); absolute, as in every ROS 2 system.
pub const CLOCK: &str = "/clock";
/// Health (`diagnostic_msgs/msg/DiagnosticArray`, reliable); absolute.
pub const DIAGNOSTICS: &str = "/diagnostics";

/// Frame of the PLC's draught measurement (the load cell in the hitch).
pub const HITCH_FRAME: &str = "hitch_link";
/// Frame of `tool/wrench`: at the shovel pin, x forward, y left, z up (REP 103).
pub const PIN_FRAME: &str = "shovel_pin";

/// A ROS time from simulated seconds.
pub fn stamp(time_s: f64) -> Time {
    Time::from_secs_f64(time_s)
}

/// The `plc/status` message of a PLC cycle: the PLC's values, units and resolution as sampled.
pub fn plc_status(s: &PlcSample) -> PlcStatus {
    PlcStatus {
        header: Header::new(stamp(s.time_s), HITCH_FRAME),
        sequence_number: s.sequence,
        draught_force_n: s.draught_n,
        vibration_frequency_hz: s.frequency_hz,
        vibration_amplitude_m: s.amplitude_m,
        forward_speed_kmh: s.speed_kmh,
        working_depth_m: s.depth_m,
        vibration_frequency_setpoint_hz: s.frequency_setpoint_hz,
        forward_speed_setpoint_kmh: s.speed_setpoint_kmh,
        vibration_state: s.vibration_state as u8,
    }
}

/// The `tool/wrench` message: the force the soil exerts on the tool, in the pin frame.
///
/// Draught resists forward motion, so `force.x = −draught`; the torque is the pitching
/// moment about the pin (y axis); the other torque components are not modelled (0).
pub fn wrench(time_s: f64, load: &ToolLoad) -> WrenchStamped {
    WrenchStamped {
        header: Header::new(stamp(time_s), PIN_FRAME),
        wrench: Wrench {
            force: Vector3::new(-load.draught_n, load.lateral_n, load.vertical_n),
            torque: Vector3::new(0.0, load.torque_nm, 0.0),
        },
    }
}

/// The `/clock` message.
pub fn clock(time_s: f64) -> Clock {
    Clock {
        clock: stamp(time_s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::plant::VibrationState;

    #[test]
    fn plc_status_keeps_the_plc_values_and_stamps_sim_time() {
        let s = PlcSample {
            time_s: 12.3,
            sequence: 7,
            draught_n: 4520.0,
            frequency_hz: 9.7,
            amplitude_m: 0.011,
            speed_kmh: 2.0,
            depth_m: 0.2,
            frequency_setpoint_hz: 9.75,
            speed_setpoint_kmh: 2.0,
            vibration_state: VibrationState::On,
        };
        let m = plc_status(&s);
        assert_eq!(
            m.header.stamp,
            Time {
                sec: 12,
                nanosec: 300_000_000
            }
        );
        assert_eq!(m.sequence_number, 7);
        assert_eq!(m.draught_force_n, 4520.0);
        assert_eq!(m.vibration_state, PlcStatus::VIBRATION_ON);
        assert_eq!(m.header.frame_id, HITCH_FRAME);
    }

    #[test]
    fn wrench_is_the_force_on_the_tool() {
        let load = ToolLoad {
            draught_n: 5000.0,
            vertical_n: -800.0,
            lateral_n: 10.0,
            torque_nm: 120.0,
        };
        let w = wrench(1.0, &load);
        assert_eq!(w.wrench.force.x, -5000.0);
        assert_eq!(w.wrench.force.z, -800.0);
        assert_eq!(w.wrench.torque.y, 120.0);
    }
}

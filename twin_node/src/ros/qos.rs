//! QoS profiles of the twin's topics, as the ROS 2 client libraries define them (rclcpp
//! `SensorDataQoS`, `ClockQoS`, the default profile), always set explicitly: ros2-client's
//! own defaults differ (its subscription default is best effort).

use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::QosProfile;

/// `rclcpp::SensorDataQoS`: best effort, volatile, keep last 5 (`plc/status`, `tool/wrench`).
pub fn sensor_data() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// `rclcpp::ClockQoS`: best effort, volatile, keep last 1 (`/clock`).
pub fn clock() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
}

/// The ROS 2 default profile: reliable, volatile, keep last 10 (setpoints, `/diagnostics`).
///
/// Volatile, not transient-local: a volatile reader matches both volatile and transient-local
/// writers, so any ROS 2 tool can command the twin; a transient-local reader would refuse
/// the default (volatile) publishers of `ros2 topic pub` and rclpy.
pub fn reliable() -> QosProfile {
    QosProfile::publisher_default()
        // Bounded wait when the send window is full: a slow reader must not stall the node.
        .reliability_reliable(WhenFull::Wait(std::time::Duration::from_millis(20)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

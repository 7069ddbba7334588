//! The QoS of each kind of topic, as ROS 2's own presets (rmw's
//! `qos_profile_sensor_data` and `qos_profile_default`), so that the
//! usual ROS 2 drivers and bases match them.
//!
//! | topic | direction | QoS |
//! |---|---|---|
//! | `/scan`, `/odom` | in | sensor data: best effort, keep last 5, volatile |
//! | `/cmd_vel` | out | default: reliable, keep last 10, volatile |
//! | `/cmd_vel_in` (filter mode) | in | the same |
//! | the bridge's markers, decision, `/diagnostics` | out | the same |
//! | the bridge's path and `/goal_pose` | in | the same (RViz and Nav2 write them reliable) |
//!
//! A best-effort reader matches both reliable and best-effort writers, so
//! subscribing with the sensor-data preset accepts any scan or odometry
//! publisher. The reliable writer never waits for a full send window: a
//! velocity that cannot go out at once is dropped and counted, as the next
//! one follows within a control period.

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, WhenFull};

/// Sensor data: best effort, keep last 5, volatile.
pub fn sensor_data() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// Commands and state: reliable, keep last 10, volatile; a full send
/// window fails the write at once instead of waiting.
pub fn commands() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

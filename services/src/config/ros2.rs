//! The `ros2` driver's and backend's keys (`[lidar.ros2]`,
//! `[actuator.ros2]`): ROS 2 topic names and frame ids (REP-105 names by
//! default), and their checks. The DDS domain is `ROS_DOMAIN_ID`'s, as for
//! every ROS 2 process.

use controller::config::{InvalidValue, check_range};
use serde::{Deserialize, Serialize};

/// Section `[lidar.ros2]`: where the `ros2` driver reads scans and odometry.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarRos2Config {
    /// The `sensor_msgs/LaserScan` topic.
    pub topic: String,
    /// The `nav_msgs/Odometry` topic.
    pub odom_topic: String,
    /// The frame the scans must be in (`header.frame_id`); its pose on the
    /// robot is `lidar.mount`.
    pub laser_frame: String,
    /// The odometry's frame (`header.frame_id`); `path` is in it.
    pub odom_frame: String,
    /// The robot's base frame (the odometry's `child_frame_id`).
    pub base_frame: String,
    /// A change of a publisher's clock offset beyond this is a clock jump,
    /// ms.
    pub clock_jump_ms: f64,
    /// The `geometry_msgs/Twist` topic an outside planner sends its
    /// velocity on, read in filter mode (`controller.mode = "filter"`).
    pub cmd_vel_in_topic: String,
}

impl Default for LidarRos2Config {
    fn default() -> Self {
        Self {
            topic: "/scan".into(),
            odom_topic: "/odom".into(),
            laser_frame: "laser".into(),
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            clock_jump_ms: 500.0,
            cmd_vel_in_topic: "/cmd_vel_in".into(),
        }
    }
}

impl LidarRos2Config {
    /// Checks the keys; `prefix` is `lidar.ros2.`.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_topic(prefix, "topic", &self.topic)?;
        check_topic(prefix, "odom_topic", &self.odom_topic)?;
        check_frame(prefix, "laser_frame", &self.laser_frame)?;
        check_frame(prefix, "odom_frame", &self.odom_frame)?;
        check_frame(prefix, "base_frame", &self.base_frame)?;
        check_topic(prefix, "cmd_vel_in_topic", &self.cmd_vel_in_topic)?;
        check_range(prefix, "clock_jump_ms", self.clock_jump_ms, 10.0, 60_000.0)
    }
}

/// Section `[actuator.ros2]`: where the `ros2` backend sends the motion.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorRos2Config {
    /// The velocity topic.
    pub topic: String,
    /// Send `geometry_msgs/TwistStamped` instead of `Twist` (as Jazzy's
    /// `ros2_control` diff-drive controller takes by default).
    pub stamped: bool,
    /// The frame of a stamped twist: the robot's base.
    pub frame_id: String,
}

impl Default for ActuatorRos2Config {
    fn default() -> Self {
        Self {
            topic: "/cmd_vel".into(),
            stamped: false,
            frame_id: "base_link".into(),
        }
    }
}

impl ActuatorRos2Config {
    /// Checks the keys; `prefix` is `actuator.ros2.`.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_topic(prefix, "topic", &self.topic)?;
        check_frame(prefix, "frame_id", &self.frame_id)
    }
}

/// Filter mode takes the outside planner's velocity from ROS 2: it needs
/// the `ros2` lidar driver, whose node forwards it (`mode` is the
/// `controller.mode` in use, `driver_is_ros2` whether `lidar.driver` is
/// `"ros2"`).
pub fn validate_filter_mode(
    mode: controller::filter::ControllerMode,
    driver_is_ros2: bool,
) -> Result<(), InvalidValue> {
    if mode == controller::filter::ControllerMode::Filter && !driver_is_ros2 {
        return Err(InvalidValue::new(
            "controller.",
            "mode",
            "\"filter\"",
            "\"route\" unless lidar.driver = \"ros2\" (the filter mode's planner velocity comes in on lidar.ros2.cmd_vel_in_topic)",
        ));
    }
    Ok(())
}

/// Checks `ROS_DOMAIN_ID` of this process's environment, which the DDS
/// participants of the `ros2` driver and backend join.
pub fn validate_domain_id() -> Result<u16, InvalidValue> {
    ros2_link::node::domain_id_from_env().map_err(|_| {
        InvalidValue::new(
            "",
            ros2_link::node::DOMAIN_ID_VAR,
            format!(
                "{:?} (environment)",
                std::env::var(ros2_link::node::DOMAIN_ID_VAR).unwrap_or_default()
            ),
            format!("an integer from 0 to {}", ros2_link::node::MAX_DOMAIN_ID),
        )
    })
}

pub(crate) fn check_topic(prefix: &str, key: &str, name: &str) -> Result<(), InvalidValue> {
    ros2_link::node::check_name(name).map_err(|reason| {
        InvalidValue::new(
            prefix,
            key,
            format!("{name:?}"),
            format!("a ROS 2 topic name such as \"/scan\" ({reason})"),
        )
    })
}

pub(crate) fn check_frame(prefix: &str, key: &str, frame: &str) -> Result<(), InvalidValue> {
    let valid = !frame.is_empty()
        && frame.len() <= 128
        && frame
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/');
    if valid {
        Ok(())
    } else {
        Err(InvalidValue::new(
            prefix,
            key,
            format!("{frame:?}"),
            "a frame id of 1 to 128 characters of a-z, A-Z, 0-9, _ and /",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::layers::build_from as build;
    use controller::filter::ControllerMode;

    #[test]
    fn a_bad_ros2_topic_or_frame_names_the_key() {
        let err = build(None, &[], &["lidar.ros2.topic=\"/scan//x\""]).unwrap_err();
        assert!(err.to_string().contains("lidar.ros2.topic"), "{err}");
        let err = build(None, &[], &["actuator.ros2.frame_id=\"\""]).unwrap_err();
        assert!(err.to_string().contains("actuator.ros2.frame_id"), "{err}");
        let err = build(None, &[], &["lidar.ros2.clock_jump_ms=1.0"]).unwrap_err();
        assert!(
            err.to_string().contains("lidar.ros2.clock_jump_ms"),
            "{err}"
        );
    }

    #[test]
    fn the_filter_mode_without_the_ros2_driver_names_controller_mode() {
        let err = validate_filter_mode(ControllerMode::Filter, false).expect_err("no ROS reader");
        let text = err.to_string();
        assert!(
            text.contains("controller.mode") && text.contains("lidar.driver"),
            "{text}"
        );
        validate_filter_mode(ControllerMode::Filter, true).expect("with the ros2 driver");
        validate_filter_mode(ControllerMode::Route, false).expect("route mode needs nothing");
    }

    #[test]
    fn a_bad_planner_topic_names_its_key() {
        let config = LidarRos2Config {
            cmd_vel_in_topic: "cmd vel".into(),
            ..LidarRos2Config::default()
        };
        let err = config.validate("lidar.ros2.").expect_err("a space");
        assert!(
            err.to_string().contains("lidar.ros2.cmd_vel_in_topic"),
            "{err}"
        );
    }
}

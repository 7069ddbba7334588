//! Section `[bridge]`: the optional ROS 2 bridge process (RViz markers of
//! the tracks, the speed decision, routes and goals in, the monitor's
//! latency figures as diagnostics), its topics, frame and period, and
//! their checks. The DDS domain is `ROS_DOMAIN_ID`'s.

use controller::config::{InvalidValue, check_range};
use serde::{Deserialize, Serialize};

use super::ros2::{check_frame, check_topic, validate_domain_id};

/// Section `[bridge]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// Whether the launcher starts the bridge with the set.
    pub enabled: bool,
    /// The frame the markers are in: the odometry frame the tracks and
    /// routes are in (REP-105 `odom`).
    pub frame_id: String,
    /// `visualization_msgs/MarkerArray` of the tracks, per obstacle list.
    pub markers_topic: String,
    /// `std_msgs/String` holding the speed decision as JSON, per command.
    pub decision_topic: String,
    /// `nav_msgs/Path` in: replaces the route.
    pub path_topic: String,
    /// `geometry_msgs/PoseStamped` in: a single goal replaces the route.
    pub goal_topic: String,
    /// `diagnostic_msgs/DiagnosticArray` of the monitor's figures.
    pub diagnostics_topic: String,
    /// How often the diagnostics go out, ms.
    pub diagnostics_period_ms: f64,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            frame_id: "odom".into(),
            markers_topic: "/dodger/tracks".into(),
            decision_topic: "/dodger/speed_decision".into(),
            path_topic: "/dodger/path".into(),
            goal_topic: "/goal_pose".into(),
            diagnostics_topic: "/diagnostics".into(),
            diagnostics_period_ms: 1000.0,
        }
    }
}

impl BridgeConfig {
    /// Checks the keys; `prefix` is `bridge.`. An enabled bridge also needs
    /// a valid `ROS_DOMAIN_ID`.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_frame(prefix, "frame_id", &self.frame_id)?;
        for (key, topic) in [
            ("markers_topic", &self.markers_topic),
            ("decision_topic", &self.decision_topic),
            ("path_topic", &self.path_topic),
            ("goal_topic", &self.goal_topic),
            ("diagnostics_topic", &self.diagnostics_topic),
        ] {
            check_topic(prefix, key, topic)?;
        }
        check_range(
            prefix,
            "diagnostics_period_ms",
            self.diagnostics_period_ms,
            100.0,
            60_000.0,
        )?;
        if self.enabled {
            validate_domain_id()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_off() {
        let config = BridgeConfig::default();
        assert!(!config.enabled);
        config.validate("bridge.").expect("valid");
    }

    #[test]
    fn a_bad_topic_frame_or_period_names_its_key() {
        let bad_topic = BridgeConfig {
            goal_topic: "goal pose".into(),
            ..BridgeConfig::default()
        };
        let err = bad_topic.validate("bridge.").expect_err("space");
        assert!(err.to_string().contains("bridge.goal_topic"), "{err}");
        let bad_frame = BridgeConfig {
            frame_id: String::new(),
            ..BridgeConfig::default()
        };
        let err = bad_frame.validate("bridge.").expect_err("empty");
        assert!(err.to_string().contains("bridge.frame_id"), "{err}");
        let bad_period = BridgeConfig {
            diagnostics_period_ms: 10.0,
            ..BridgeConfig::default()
        };
        let err = bad_period.validate("bridge.").expect_err("fast");
        assert!(
            err.to_string().contains("bridge.diagnostics_period_ms"),
            "{err}"
        );
    }
}

//! `diagnostic_msgs/DiagnosticArray`: the ROS convention for a node's
//! health figures (`/diagnostics`, read by `rqt_robot_monitor` and the
//! diagnostic aggregator).

use serde::{Deserialize, Serialize};

use super::ros_type;
use super::std_msgs::Header;

/// [`DiagnosticStatus::level`]: all well.
pub const OK: u8 = 0;
/// [`DiagnosticStatus::level`]: something to look at.
pub const WARN: u8 = 1;

/// `diagnostic_msgs/KeyValue`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// What.
    pub key: String,
    /// Its value, as text.
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus`: one component's state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`OK`], [`WARN`], ERROR (2) or STALE (3).
    pub level: u8,
    /// The component, e.g. `dodger: sensor-to-actuator`.
    pub name: String,
    /// A one-line summary.
    pub message: String,
    /// The hardware it runs on.
    pub hardware_id: String,
    /// The figures.
    pub values: Vec<KeyValue>,
}

/// `diagnostic_msgs/DiagnosticArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// When.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}
ros_type!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");

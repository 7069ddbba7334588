//! Section `[robot]`: the robot's body and drive limits.

use controller::robot::RobotParams;
use serde::{Deserialize, Serialize};

/// Section `[robot]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// Footprint radius, m.
    pub radius_m: f64,
    /// Wheel base, m.
    pub wheel_base_m: f64,
    /// Wheel speed limit, m/s.
    pub max_wheel_speed_m_s: f64,
    /// Wheel acceleration limit, m/s^2.
    pub max_accel_m_s2: f64,
}

impl Default for RobotSection {
    fn default() -> Self {
        let p = RobotParams::default();
        Self {
            radius_m: p.radius_m,
            wheel_base_m: p.wheel_base_m,
            max_wheel_speed_m_s: p.max_wheel_speed_m_s,
            max_accel_m_s2: p.max_accel_m_s2,
        }
    }
}

impl RobotSection {
    /// As the algorithms take it.
    pub fn params(&self) -> RobotParams {
        RobotParams {
            radius_m: self.radius_m,
            wheel_base_m: self.wheel_base_m,
            max_wheel_speed_m_s: self.max_wheel_speed_m_s,
            max_accel_m_s2: self.max_accel_m_s2,
        }
    }
}

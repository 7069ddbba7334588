//! The robot's body and drive limits, as the algorithms need them.

use serde::{Deserialize, Serialize};

use crate::config::{InvalidValue, check_positive};

/// Footprint and drive limits of a differential-drive robot (also the
/// `[robot]` section of the service set's configuration).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// Radius of the circular footprint, m.
    pub radius_m: f64,
    /// Distance between the wheels, m.
    pub wheel_base_m: f64,
    /// Largest wheel speed, m/s.
    pub max_wheel_speed_m_s: f64,
    /// Largest wheel acceleration and braking deceleration, m/s^2.
    pub max_accel_m_s2: f64,
}

impl Default for RobotParams {
    /// The robot of the paper's experiment as the scenario files describe it.
    fn default() -> Self {
        Self {
            radius_m: 0.2,
            wheel_base_m: 0.3,
            max_wheel_speed_m_s: 1.0,
            max_accel_m_s2: 1.0,
        }
    }
}

impl RobotParams {
    /// Checks every field; `prefix` is the keys' dotted path (e.g. `robot.`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "radius_m", self.radius_m, 5.0)?;
        check_positive(prefix, "wheel_base_m", self.wheel_base_m, 5.0)?;
        check_positive(
            prefix,
            "max_wheel_speed_m_s",
            self.max_wheel_speed_m_s,
            10.0,
        )?;
        check_positive(prefix, "max_accel_m_s2", self.max_accel_m_s2, 50.0)
    }
}

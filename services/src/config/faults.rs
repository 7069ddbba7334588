//! Section `[faults]`: delays injected on purpose, and their checks.

use controller::config::{InvalidValue, check_range};
use serde::{Deserialize, Serialize};

use super::Service;

/// Section `[faults]`: delays injected on purpose, to test that the monitor
/// attributes them to the right hop. Never set on a robot.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultsConfig {
    /// The lidar sleeps this long after each tick before it works, ms.
    pub lidar_delay_ms: f64,
    /// The tracker sleeps this long after waking on a scan before it reads it, ms.
    pub tracker_delay_ms: f64,
    /// The fuzzy controller likewise on an obstacle list, ms.
    pub fuzzy_controller_delay_ms: f64,
    /// The actuator likewise on a command or a tick, ms.
    pub actuator_delay_ms: f64,
}

impl FaultsConfig {
    /// Checks the keys of `[faults]`.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        for (key, ms) in [
            ("lidar_delay_ms", self.lidar_delay_ms),
            ("tracker_delay_ms", self.tracker_delay_ms),
            ("fuzzy_controller_delay_ms", self.fuzzy_controller_delay_ms),
            ("actuator_delay_ms", self.actuator_delay_ms),
        ] {
            check_range("faults.", key, ms, 0.0, 1000.0)?;
        }
        Ok(())
    }

    /// The delay injected into `service`, if any.
    pub fn delay(&self, service: Service) -> Option<std::time::Duration> {
        let ms = match service {
            Service::Lidar => self.lidar_delay_ms,
            Service::Tracker => self.tracker_delay_ms,
            Service::FuzzyController => self.fuzzy_controller_delay_ms,
            Service::Actuator => self.actuator_delay_ms,
        };
        (ms > 0.0).then(|| std::time::Duration::from_secs_f64(ms * 1e-3))
    }
}

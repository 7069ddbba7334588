//! Section `[realtime]`: scheduling and memory locking per service, and
//! their checks.

use controller::config::{InvalidValue, check_range};
use runtime::realtime::RealtimeConfig;
use serde::{Deserialize, Serialize};

/// Section `[realtime]`: one table per service.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSection {
    /// The lidar process.
    pub lidar: RealtimeConfig,
    /// The tracker.
    pub tracker: RealtimeConfig,
    /// The fuzzy controller.
    pub fuzzy_controller: RealtimeConfig,
    /// The actuator.
    pub actuator: RealtimeConfig,
    /// The monitor (normal priority unless configured).
    pub monitor: RealtimeConfig,
}

impl RealtimeSection {
    /// Checks the keys of `[realtime]`.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        for (name, rt) in [
            ("lidar", &self.lidar),
            ("tracker", &self.tracker),
            ("fuzzy_controller", &self.fuzzy_controller),
            ("actuator", &self.actuator),
            ("monitor", &self.monitor),
        ] {
            if let Some(p) = rt.fifo_priority {
                check_range(&format!("realtime.{name}."), "fifo_priority", p, 1, 99)?;
            }
        }
        Ok(())
    }
}

//! Section `[timing]`: the fail-safe deadlines, and their checks.

use controller::config::{InvalidValue, check_range};
use serde::{Deserialize, Serialize};

/// Section `[timing]`: the fail-safe rules of ARCHITECTURE.md.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// The actuator stops the wheels when its newest command's scan is older
    /// than this, ms.
    pub command_timeout_ms: f64,
    /// Downstream stages treat an input as missing after this many scan
    /// periods without one.
    pub input_deadline_scans: f64,
    /// Odometry older than this at a scan's time is stale, ms.
    pub odometry_timeout_ms: f64,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            command_timeout_ms: 150.0,
            input_deadline_scans: 3.0,
            odometry_timeout_ms: 100.0,
        }
    }
}

impl TimingConfig {
    /// Checks the keys of `[timing]`.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        check_range(
            "timing.",
            "command_timeout_ms",
            self.command_timeout_ms,
            10.0,
            10_000.0,
        )?;
        check_range(
            "timing.",
            "input_deadline_scans",
            self.input_deadline_scans,
            1.0,
            100.0,
        )?;
        check_range(
            "timing.",
            "odometry_timeout_ms",
            self.odometry_timeout_ms,
            5.0,
            10_000.0,
        )
    }
}

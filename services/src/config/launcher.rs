//! Section `[launcher]`: how the launcher supervises the set, and its
//! checks.

use controller::config::InvalidValue;
use serde::{Deserialize, Serialize};

/// Section `[launcher]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LauncherConfig {
    /// First restart delay after a service died, ms; doubled on each death
    /// in a row up to `restart_backoff_max_ms`. Longer than the input
    /// deadlines and `timing.command_timeout_ms`, so the wheels are stopped
    /// by the fail-safe before a replacement (which starts with no tracks
    /// and no history) takes over.
    pub restart_backoff_min_ms: u64,
    /// Longest restart delay, ms.
    pub restart_backoff_max_ms: u64,
    /// Whether the monitor process is started.
    pub monitor: bool,
}

impl Default for LauncherConfig {
    fn default() -> Self {
        Self {
            restart_backoff_min_ms: 300,
            restart_backoff_max_ms: 2000,
            monitor: true,
        }
    }
}

impl LauncherConfig {
    /// Checks the keys of `[launcher]`.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        if self.restart_backoff_min_ms > self.restart_backoff_max_ms {
            return Err(InvalidValue::new(
                "launcher.",
                "restart_backoff_min_ms",
                self.restart_backoff_min_ms,
                format!(
                    "at most restart_backoff_max_ms ({})",
                    self.restart_backoff_max_ms
                ),
            ));
        }
        Ok(())
    }
}

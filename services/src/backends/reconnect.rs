//! A wheel backend's link to its board, the same for every board: when a
//! lost link is tried again (bounded exponential backoff), how many failed
//! cycles in a row lose it, the fault reported meanwhile, and the odometry
//! sample waiting for the actuator; and [`BoardBackend`], a board's backend
//! whose link health answers the actuator for it.

use std::path::Path;

use wheel_backends::serial::{LinkError, ReplyName};

use crate::stage::StageError;
use crate::stages::actuator::WheelBackend;

/// Failed cycles in a row that make a lost link.
pub const FAILURES_TO_LOSE: u32 = 3;

/// First wait after a link is lost, ns.
pub const BACKOFF_MIN_NS: u64 = 100_000_000;
/// Longest wait between attempts, ns.
pub const BACKOFF_MAX_NS: u64 = 2_000_000_000;

/// Attempts to reconnect, spaced from [`BACKOFF_MIN_NS`] doubling to
/// [`BACKOFF_MAX_NS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    next_attempt_ns: u64,
    delay_ns: u64,
}

impl Default for Backoff {
    fn default() -> Self {
        Self::new()
    }
}

impl Backoff {
    /// Ready for an attempt at once.
    pub fn new() -> Self {
        Self {
            next_attempt_ns: 0,
            delay_ns: BACKOFF_MIN_NS,
        }
    }

    /// Whether an attempt is due at `now_ns`.
    pub fn due(&self, now_ns: u64) -> bool {
        now_ns >= self.next_attempt_ns
    }

    /// An attempt at `now_ns` failed: the next one waits longer.
    pub fn failed(&mut self, now_ns: u64) {
        self.next_attempt_ns = now_ns + self.delay_ns;
        self.delay_ns = (self.delay_ns * 2).min(BACKOFF_MAX_NS);
    }

    /// The link was lost at `now_ns`: the first attempt after the shortest wait.
    pub fn lost(&mut self, now_ns: u64) {
        self.delay_ns = BACKOFF_MIN_NS;
        self.failed(now_ns);
    }

    /// The link is up: the next loss starts from the shortest wait.
    pub fn connected(&mut self) {
        self.delay_ns = BACKOFF_MIN_NS;
    }
}

/// The backend of a motor controller on a link kept by a [`LinkHealth`]:
/// it only drives the board; the rest of what the actuator asks of a
/// [`WheelBackend`] (the encoders' samples, the fault) its link health
/// answers, the same for every board.
pub trait BoardBackend {
    /// Sends wheel speeds, m/s, at `now_ns`, connecting first when a
    /// connect is due ([`WheelBackend::apply`]).
    fn drive(&mut self, left_m_s: f64, right_m_s: f64, now_ns: u64) -> Result<(), StageError>;
    /// The link's state.
    fn health(&self) -> &LinkHealth;
    /// The link's state, to take its measurement.
    fn health_mut(&mut self) -> &mut LinkHealth;
}

impl<B: BoardBackend> WheelBackend for B {
    fn apply(&mut self, left_m_s: f64, right_m_s: f64, now_ns: u64) -> Result<(), StageError> {
        self.drive(left_m_s, right_m_s, now_ns)
    }

    fn measured(&mut self, each: &mut dyn FnMut(f64, f64, u64)) -> Result<(), StageError> {
        self.health_mut().take_measurement(each);
        Ok(())
    }

    fn has_odometry(&self) -> bool {
        true
    }

    fn fault(&self) -> Option<&'static str> {
        self.health().fault()
    }
}

/// The state of a backend's link to its board, apart from the link itself.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkHealth {
    backoff: Backoff,
    failures: u32,
    fault: Option<&'static str>,
    links_lost: u64,
    measurement: Option<(f64, f64, u64)>,
}

impl Default for LinkHealth {
    fn default() -> Self {
        Self::new()
    }
}

impl LinkHealth {
    /// Not connected yet; a connect is due at once.
    pub fn new() -> Self {
        Self {
            backoff: Backoff::new(),
            failures: 0,
            fault: Some("not connected yet"),
            links_lost: 0,
            measurement: None,
        }
    }

    /// Whether a connect is due at `now_ns` (while there is no link).
    pub fn connect_due(&self, now_ns: u64) -> bool {
        self.backoff.due(now_ns)
    }

    /// The link is up: no fault.
    pub fn connected(&mut self) {
        self.backoff.connected();
        self.fault = None;
    }

    /// A connect to the board on `port` failed at `now_ns` for `reason`:
    /// logged, and the next attempt waits longer.
    pub fn connect_failed(&mut self, now_ns: u64, port: &Path, reason: &str) {
        self.backoff.failed(now_ns);
        tracing::warn!(port = %port.display(), "wheel link: cannot connect: {reason}");
    }

    /// A cycle went through.
    pub fn cycle_ok(&mut self) {
        self.failures = 0;
    }

    /// A cycle failed with `error`: whether that loses the link (a hung-up
    /// device, or [`FAILURES_TO_LOSE`] failed cycles in a row).
    pub fn cycle_failed<R: ReplyName>(&mut self, error: &LinkError<R>) -> bool {
        self.failures += 1;
        if error.is_hangup() || self.failures >= FAILURES_TO_LOSE {
            return true;
        }
        tracing::debug!(fault = error.name(), "wheel link: {error}");
        false
    }

    /// The link was lost at `now_ns` to the fault `name`.
    pub fn lost(&mut self, name: &'static str, now_ns: u64) {
        self.failures = 0;
        self.links_lost += 1;
        self.fault = Some(name);
        self.backoff.lost(now_ns);
    }

    /// The fault, while there is one.
    pub fn fault(&self) -> Option<&'static str> {
        self.fault
    }

    /// Links lost since start.
    pub fn links_lost(&self) -> u64 {
        self.links_lost
    }

    /// The wheels were measured at `(left, right)` m/s at `read_ns`.
    pub fn measured(&mut self, left_m_s: f64, right_m_s: f64, read_ns: u64) {
        self.measurement = Some((left_m_s, right_m_s, read_ns));
    }

    /// Hands the measurement not yet taken to `each`.
    pub fn take_measurement(&mut self, each: &mut dyn FnMut(f64, f64, u64)) {
        if let Some((l, r, t)) = self.measurement.take() {
            each(l, r, t);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_double_up_to_the_bound() {
        let mut b = Backoff::new();
        assert!(b.due(0));
        let mut now = 0;
        let mut waits = Vec::new();
        for _ in 0..8 {
            b.failed(now);
            let start = now;
            while !b.due(now) {
                now += 1_000_000;
            }
            waits.push((now - start) / 1_000_000);
        }
        assert_eq!(waits, [100, 200, 400, 800, 1600, 2000, 2000, 2000]);
    }
}

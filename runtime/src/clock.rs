//! The time base every message uses: `CLOCK_MONOTONIC` in nanoseconds,
//! comparable across the processes of one machine; and the [`Clock`] stage
//! logic reads it through, so a test can hand it a [`ManualClock`] instead.

use std::cell::Cell;

use nix::time::{ClockId, clock_gettime};

/// Where stage logic reads the time from: [`MonotonicClock`] in the
/// processes, [`ManualClock`] in tests.
pub trait Clock {
    /// Now, monotonic ns.
    fn now_ns(&self) -> u64;
}

/// `CLOCK_MONOTONIC`, the clock of the running set.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }
}

/// A clock that stands still until it is set or advanced: stage logic
/// under test, without the wall clock.
#[derive(Debug, Default)]
pub struct ManualClock {
    now_ns: Cell<u64>,
}

impl ManualClock {
    /// A clock that reads `now_ns`.
    pub fn at(now_ns: u64) -> Self {
        Self {
            now_ns: Cell::new(now_ns),
        }
    }

    /// Sets the time to `now_ns`.
    pub fn set(&self, now_ns: u64) {
        self.now_ns.set(now_ns);
    }

    /// Moves the time on by `ns`.
    pub fn advance(&self, ns: u64) {
        self.now_ns.set(self.now_ns.get() + ns);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.get()
    }
}

/// Now on `CLOCK_MONOTONIC`, ns.
pub fn monotonic_ns() -> u64 {
    // CLOCK_MONOTONIC cannot fail on Linux; if it ever did, 0 makes every
    // message look stale, which stops the wheels.
    clock_gettime(ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
        .unwrap_or(0)
}

/// Nanoseconds as seconds.
pub fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// Seconds as nanoseconds (negative and NaN give 0).
pub fn s_to_ns(s: f64) -> u64 {
    if s > 0.0 { (s * 1e9).round() as u64 } else { 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_monotonic_clock_never_goes_back() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }

    #[test]
    fn a_manual_clock_moves_only_when_told() {
        let clock = ManualClock::at(5);
        assert_eq!(clock.now_ns(), 5);
        clock.advance(10);
        assert_eq!(clock.now_ns(), 15);
        clock.set(3);
        assert_eq!(clock.now_ns(), 3);
    }

    #[test]
    fn conversions_round_trip_and_clamp() {
        assert_eq!(s_to_ns(0.05), 50_000_000);
        assert_eq!(ns_to_s(50_000_000), 0.05);
        assert_eq!(s_to_ns(-1.0), 0);
        assert_eq!(s_to_ns(f64::NAN), 0);
    }
}

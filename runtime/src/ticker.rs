//! A periodic tick on absolute deadlines from a `timerfd`, a descriptor the
//! loop's [`Waiter`](super::waiter::Waiter) watches beside its inputs, so a
//! loop wakes on its tick and on its inputs alike.
//!
//! iceoryx2 0.10's own `attach_interval` rides on epoll's timeout in whole
//! milliseconds, rounded up (it drifts below 10 ms periods and merges missed
//! ticks); a timerfd armed with an absolute `CLOCK_MONOTONIC` period keeps
//! nanosecond deadlines with no drift: tick `k` is due at
//! `start + k * period`, whenever the loop ran.

use std::os::fd::{AsFd, IntoRawFd};

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};

use super::clock::monotonic_ns;
use super::waiter::Source;

/// Why the ticker could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum TickerError {
    /// The timerfd could not be created or armed.
    #[error("timerfd: {0}")]
    Timer(#[from] nix::Error),
    /// The period is zero.
    #[error("the period must be above 0 ns")]
    ZeroPeriod,
}

/// A non-blocking `CLOCK_MONOTONIC` timerfd, and a duplicate of its
/// descriptor as the iceoryx2 `FileDescriptor` through which the waiter
/// watches it (`FileDescriptorBased`); the duplicate closes itself, so the
/// timer's own descriptor is never closed twice.
fn monotonic_timer() -> Result<(TimerFd, FileDescriptor), TickerError> {
    let timer = TimerFd::new(
        ClockId::CLOCK_MONOTONIC,
        TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
    )?;
    let duplicate = nix::unistd::dup(timer.as_fd())?;
    let waiter_fd = FileDescriptor::new(duplicate.into_raw_fd())
        .ok_or(TickerError::Timer(nix::Error::EBADF))?;
    Ok((timer, waiter_fd))
}

/// A periodic timer on absolute deadlines.
#[derive(Debug)]
pub struct Ticker {
    timer: TimerFd,
    /// The duplicate of the timer's descriptor the waiter watches.
    waiter_fd: FileDescriptor,
    start_ns: u64,
    period_ns: u64,
    /// Number of the tick expected next.
    next_tick: u64,
}

impl Ticker {
    /// A ticker whose first tick is one period from now.
    pub fn new(period_ns: u64) -> Result<Self, TickerError> {
        if period_ns == 0 {
            return Err(TickerError::ZeroPeriod);
        }
        let (timer, waiter_fd) = monotonic_timer()?;
        let start_ns = monotonic_ns();
        let first = TimeSpec::from_duration(std::time::Duration::from_nanos(start_ns + period_ns));
        let period = TimeSpec::from_duration(std::time::Duration::from_nanos(period_ns));
        timer.set(
            Expiration::IntervalDelayed(first, period),
            TimerSetTimeFlags::TFD_TIMER_ABSTIME,
        )?;
        Ok(Self {
            timer,
            waiter_fd,
            start_ns,
            period_ns,
            next_tick: 1,
        })
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Deadline of the tick expected next, monotonic ns.
    pub fn next_deadline_ns(&self) -> u64 {
        self.start_ns + self.next_tick * self.period_ns
    }

    /// Takes the ticks that came due (call when the waiter reports this
    /// ticker) and returns `(deadline_ns, missed)`: the deadline of the
    /// latest due tick and how many earlier ticks were skipped because the
    /// loop was late. `None` if no tick was due (a spurious wake-up).
    ///
    /// The count is recomputed from the clock, exact however the wake-ups
    /// were merged; the timer's own counter is read by the waiter before it
    /// next blocks ([`Source::drained_by_waiter`]: the `read`, which also
    /// re-arms the periodic timer, comes after the cycle's work, not
    /// between the wake-up and it), or here when slept on with [`Self::wait`].
    pub fn take(&mut self) -> Option<(u64, u64)> {
        let now = monotonic_ns();
        let due = now.saturating_sub(self.start_ns) / self.period_ns;
        if due < self.next_tick {
            return None;
        }
        let missed = due - self.next_tick;
        self.next_tick = due + 1;
        Some((self.start_ns + due * self.period_ns, missed))
    }

    /// Blocks until the next tick (for loops with no inputs), then as
    /// [`Ticker::take`]. Returns `None` only if interrupted by a signal.
    pub fn wait(&mut self) -> Option<(u64, u64)> {
        loop {
            let deadline = self.next_deadline_ns();
            let now = monotonic_ns();
            if now < deadline {
                let request = TimeSpec::from_duration(std::time::Duration::from_nanos(deadline));
                match nix::time::clock_nanosleep(
                    nix::time::ClockId::CLOCK_MONOTONIC,
                    nix::time::ClockNanosleepFlags::TIMER_ABSTIME,
                    &request,
                ) {
                    Ok(_) => {}
                    Err(nix::Error::EINTR) => return None,
                    Err(_) => {}
                }
            }
            let tick = self.take();
            let _ = self.timer.wait();
            if tick.is_some() {
                return tick;
            }
        }
    }
}

impl FileDescriptorBased for Ticker {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.waiter_fd
    }
}

impl SynchronousMultiplexing for Ticker {}

/// Drained by the waiter after the cycle: see [`Ticker::take`].
impl Source for Ticker {
    fn drained_by_waiter(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_fall_on_absolute_deadlines() {
        let mut ticker = Ticker::new(2_000_000).unwrap();
        let first = ticker.next_deadline_ns();
        let (d1, missed1) = ticker.wait().unwrap();
        let (d2, _) = ticker.wait().unwrap();
        assert_eq!(d1, first);
        assert_eq!(missed1, 0);
        assert_eq!(d2 - d1, 2_000_000);
        assert!(monotonic_ns() >= d2);
    }

    #[test]
    fn a_late_loop_is_told_how_many_ticks_it_missed() {
        let mut ticker = Ticker::new(1_000_000).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(5));
        let (deadline, missed) = ticker.take().unwrap();
        assert!(missed >= 3, "{missed}");
        assert!(deadline <= monotonic_ns());
        // The next tick is after the one taken, not a backlog.
        assert!(ticker.next_deadline_ns() > deadline);
    }

    #[test]
    fn a_zero_period_is_refused() {
        assert!(matches!(Ticker::new(0), Err(TickerError::ZeroPeriod)));
    }
}

/// A one-shot timer at an absolute deadline, re-armed as inputs arrive: it
/// fires when an input is overdue (a missed deadline), with nanosecond
/// precision, on the same waiter as the inputs.
#[derive(Debug)]
pub struct Deadline {
    timer: TimerFd,
    waiter_fd: FileDescriptor,
    armed_for_ns: Option<u64>,
}

impl Deadline {
    /// An unarmed deadline timer.
    pub fn new() -> Result<Self, TickerError> {
        let (timer, waiter_fd) = monotonic_timer()?;
        Ok(Self {
            timer,
            waiter_fd,
            armed_for_ns: None,
        })
    }

    /// Fires at `deadline_ns` (monotonic) unless re-armed before.
    pub fn arm(&mut self, deadline_ns: u64) -> Result<(), TickerError> {
        let at = TimeSpec::from_duration(std::time::Duration::from_nanos(deadline_ns.max(1)));
        self.timer.set(
            Expiration::OneShot(at),
            TimerSetTimeFlags::TFD_TIMER_ABSTIME,
        )?;
        self.armed_for_ns = Some(deadline_ns);
        Ok(())
    }

    /// Stops the timer: it fires no more until armed again.
    pub fn disarm(&mut self) -> Result<(), TickerError> {
        self.timer.unset()?;
        self.armed_for_ns = None;
        Ok(())
    }

    /// The deadline it is armed for, monotonic ns.
    pub fn armed_for_ns(&self) -> Option<u64> {
        self.armed_for_ns
    }

    /// Consumes an expiry: returns the deadline that passed, if it did.
    pub fn take(&mut self) -> Option<u64> {
        let _ = self.timer.wait();
        match self.armed_for_ns {
            Some(deadline) if monotonic_ns() >= deadline => {
                self.armed_for_ns = None;
                Some(deadline)
            }
            _ => None,
        }
    }
}

impl FileDescriptorBased for Deadline {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.waiter_fd
    }
}

impl SynchronousMultiplexing for Deadline {}

/// Drained by [`Deadline::take`].
impl Source for Deadline {}

//! What every loop records about itself: how late each wake-up was, how long
//! each cycle ran, overruns and deadline misses, and the running health
//! counters, as one [`StageTiming`] message per cycle for the monitor.

use ipc_types::{ServiceId, StageTiming};

use super::clock::monotonic_ns;

/// The timing of one cycle, started at wake-up.
#[derive(Debug, Clone, Copy)]
pub struct Cycle {
    woke_ns: u64,
    lateness_ns: u64,
}

impl Cycle {
    /// Monotonic time the cycle woke, ns.
    pub fn woke_ns(&self) -> u64 {
        self.woke_ns
    }

    /// How late the wake-up was against its deadline, ns.
    pub fn lateness_ns(&self) -> u64 {
        self.lateness_ns
    }
}

/// Running counters of a service and the timing message they feed.
#[derive(Debug, Clone)]
pub struct CycleStats {
    timing: StageTiming,
    period_ns: u64,
    /// Publish stamp of the current cycle's output, if it published one.
    output_ns: Option<u64>,
}

impl CycleStats {
    /// Counters for `service`, whose cycles are meant to finish within `period_ns`.
    pub fn new(service: ServiceId, period_ns: u64) -> Self {
        let timing = StageTiming {
            service: service as u32,
            pid: std::process::id(),
            ..StageTiming::default()
        };
        Self {
            timing,
            period_ns,
            output_ns: None,
        }
    }

    /// Starts a cycle that woke for `deadline_ns` (its tick, or its input's
    /// publish time for event-driven stages).
    pub fn begin(&mut self, deadline_ns: u64) -> Cycle {
        self.begin_at(monotonic_ns(), deadline_ns)
    }

    /// Starts a cycle that woke at `woke_ns` for `deadline_ns`.
    pub fn begin_at(&mut self, woke_ns: u64, deadline_ns: u64) -> Cycle {
        Cycle {
            woke_ns,
            lateness_ns: woke_ns.saturating_sub(deadline_ns),
        }
    }

    /// Notes that the cycle's output was published, stamped `published_ns`
    /// ([`super::ipc::TopicPublisher::publish`]'s return): the cycle's run
    /// then ends there. Its send and notify, and whatever a downstream
    /// stage woken by them does before this loop runs on, belong to the
    /// next hop, which is measured from that same stamp; so hops and cycle
    /// runs add up to the sensor-to-actuator time without counting any of
    /// it twice.
    pub fn output_published(&mut self, published_ns: u64) {
        self.output_ns = Some(published_ns);
    }

    /// Ends `cycle` and returns the timing message of it (the publisher
    /// fills the header's sequence number and publish time). The run lasts
    /// until the output's publish stamp if [`Self::output_published`] was
    /// called in the cycle, else until now.
    /// `input_latency_ns` is receive time minus the input's publish time,
    /// `origin_latency_ns` the time since the originating scan, both 0 when
    /// the cycle had none; `origin_scan` the scan's header fields.
    pub fn end(
        &mut self,
        cycle: Cycle,
        input_latency_ns: u64,
        origin_latency_ns: u64,
        origin_scan: (u64, u64),
    ) -> StageTiming {
        self.end_at(
            monotonic_ns,
            cycle,
            input_latency_ns,
            origin_latency_ns,
            origin_scan,
        )
    }

    /// As [`Self::end`], with `now_ns` read for the end of a cycle that
    /// published nothing.
    pub fn end_at(
        &mut self,
        now_ns: impl FnOnce() -> u64,
        cycle: Cycle,
        input_latency_ns: u64,
        origin_latency_ns: u64,
        origin_scan: (u64, u64),
    ) -> StageTiming {
        let end_ns = self.output_ns.take().unwrap_or_else(now_ns);
        let run_ns = end_ns.saturating_sub(cycle.woke_ns);
        if run_ns > self.period_ns {
            self.timing.overruns += 1;
        }
        let t = &mut self.timing;
        t.cycle += 1;
        t.wake_lateness_ns = cycle.lateness_ns;
        t.cycle_run_ns = run_ns;
        t.input_latency_ns = input_latency_ns;
        t.origin_latency_ns = origin_latency_ns;
        t.header.origin_scan_seq = origin_scan.0;
        t.header.origin_scan_time_ns = origin_scan.1;
        *t
    }

    /// Counts an input that did not come within its deadline.
    pub fn deadline_missed(&mut self) {
        self.timing.deadline_misses += 1;
    }

    /// Counts a watchdog stop.
    pub fn watchdog_stop(&mut self) {
        self.timing.watchdog_stops += 1;
    }

    /// Counts `n` truncated items (beams, tracks).
    pub fn truncated(&mut self, n: u64) {
        self.timing.truncations += n;
    }

    /// Sets the input messages missed so far (from sequence-number gaps).
    pub fn set_input_gaps(&mut self, total: u64) {
        self.timing.input_gaps = total;
    }

    /// Sets the count of log records dropped so far.
    pub fn set_log_drops(&mut self, n: u64) {
        self.timing.log_drops = n;
    }

    /// Counts `n` ticks skipped because the loop was late.
    pub fn missed_ticks(&mut self, n: u64) {
        self.timing.overruns += n;
    }

    /// The counters so far.
    pub fn timing(&self) -> &StageTiming {
        &self.timing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cycle_longer_than_the_period_counts_as_an_overrun() {
        let mut stats = CycleStats::new(ServiceId::Tracker, 1_000_000);
        let cycle = stats.begin(monotonic_ns());
        std::thread::sleep(std::time::Duration::from_millis(3));
        let timing = stats.end(cycle, 0, 0, (0, 0));
        assert_eq!(timing.overruns, 1);
        assert!(timing.cycle_run_ns >= 3_000_000);
        assert_eq!(timing.cycle, 1);
    }

    #[test]
    fn a_cycle_that_published_ends_at_its_output_s_stamp() {
        let mut stats = CycleStats::new(ServiceId::Tracker, 1_000_000_000);
        let cycle = stats.begin(monotonic_ns());
        stats.output_published(cycle.woke_ns() + 7_000);
        std::thread::sleep(std::time::Duration::from_millis(2));
        assert_eq!(stats.end(cycle, 0, 0, (0, 0)).cycle_run_ns, 7_000);
        // The stamp belongs to that cycle only.
        let next = stats.begin(monotonic_ns());
        std::thread::sleep(std::time::Duration::from_millis(1));
        assert!(stats.end(next, 0, 0, (0, 0)).cycle_run_ns >= 1_000_000);
    }

    #[test]
    fn lateness_is_wake_time_after_the_deadline() {
        let mut stats = CycleStats::new(ServiceId::Lidar, 50_000_000);
        let deadline = monotonic_ns() - 2_000_000;
        let cycle = stats.begin(deadline);
        assert!(cycle.lateness_ns() >= 2_000_000);
        let early = stats.begin(monotonic_ns() + 1_000_000_000);
        assert_eq!(early.lateness_ns(), 0);
    }
}

//! Time order: each stream keeps its file order with non-decreasing times, and the streams are
//! then merged by time.
//!
//! A time that steps back is raised to the latest time of its stream rather than moved earlier:
//! in the intel log, the four FLASER lines whose stamps step back (by 0.05 to 0.86 s) sit where
//! their poses fit the trajectory in file order (the heading keeps turning the same way), so
//! the stamps are what is off, not the order.

use super::ReplayEvent;

/// Keeps one stream's times non-decreasing and counts the times it had to raise.
#[derive(Debug, Default)]
pub(crate) struct MonotonicTimes {
    latest_ns: u64,
    fixes: usize,
}

impl MonotonicTimes {
    /// `time_ns`, or the latest time so far when `time_ns` is earlier (counted as a fix).
    pub fn admit(&mut self, time_ns: u64) -> u64 {
        if time_ns < self.latest_ns {
            self.fixes += 1;
        } else {
            self.latest_ns = time_ns;
        }
        self.latest_ns
    }

    /// How many times were raised.
    pub fn fixes(&self) -> usize {
        self.fixes
    }
}

/// Merges streams that are each in non-decreasing time into one: a stable sort, so events
/// with equal times keep their file order.
pub(crate) fn merge_streams(events: &mut [ReplayEvent]) {
    events.sort_by_key(ReplayEvent::time_ns);
}

/// The median time between consecutive scans, s; `None` with fewer than two scans.
pub(crate) fn median_scan_spacing_s(events: &[ReplayEvent]) -> Option<f64> {
    let scan_times = events.iter().filter_map(|event| match event {
        ReplayEvent::Scan(scan) => Some(scan.time_ns),
        ReplayEvent::Odometry(_) => None,
    });
    let mut spacings_ns: Vec<u64> = scan_times
        .clone()
        .zip(scan_times.skip(1))
        .map(|(earlier, later)| later.saturating_sub(earlier))
        .collect();
    if spacings_ns.is_empty() {
        return None;
    }
    let middle = spacings_ns.len() / 2;
    let (_, median_ns, _) = spacings_ns.select_nth_unstable(middle);
    Some(*median_ns as f64 * 1e-9)
}

/// Fills the period of every scan whose source did not give a usable one with the median
/// spacing of the scans.
pub(crate) fn fill_scan_periods(events: &mut [ReplayEvent]) {
    let Some(median_s) = median_scan_spacing_s(events) else {
        return;
    };
    for event in events {
        if let ReplayEvent::Scan(scan) = event
            && !(scan.scan_period_s.is_finite() && scan.scan_period_s > 0.0)
        {
            scan.scan_period_s = median_s as f32;
        }
    }
}

//! The 1 µs latency histogram both loops fill, as cyclictest keeps it.

use super::super::Percentiles;

/// Largest lateness the 1 µs histograms hold (cyclictest's `-h`), µs;
/// above it a wake-up counts as an overflow.
pub const HISTOGRAM_MAX_US: usize = 10_000;

/// A latency histogram in whole microseconds, as cyclictest keeps it:
/// bucket `k` counts latencies in `[k, k + 1)` µs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UsHistogram {
    /// Counts per µs bucket.
    pub counts: Vec<u64>,
    /// Latencies beyond the last bucket.
    pub overflows: u64,
    /// Largest latency seen, µs.
    pub max_us: u64,
}

impl UsHistogram {
    /// An empty histogram of `buckets` 1 µs buckets.
    pub fn new(buckets: usize) -> Self {
        Self {
            counts: vec![0; buckets],
            overflows: 0,
            max_us: 0,
        }
    }

    /// Records a latency in ns (truncated to µs, as cyclictest does).
    pub fn record_ns(&mut self, ns: u64) {
        let us = ns / 1000;
        match self.counts.get_mut(us as usize) {
            Some(count) => *count += 1,
            None => self.overflows += 1,
        }
        self.max_us = self.max_us.max(us);
    }

    /// Adds `other` (same bucket count or not) to this one.
    pub fn merge(&mut self, other: &UsHistogram) {
        if self.counts.len() < other.counts.len() {
            self.counts.resize(other.counts.len(), 0);
        }
        for (mine, theirs) in self.counts.iter_mut().zip(&other.counts) {
            *mine += theirs;
        }
        self.overflows += other.overflows;
        self.max_us = self.max_us.max(other.max_us);
    }

    /// Samples, overflows included.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum::<u64>() + self.overflows
    }

    /// The smallest latency (µs bucket) at or below which a fraction `q` of
    /// the samples lie; in the overflow, the largest latency. `None` when empty.
    pub fn quantile_us(&self, q: f64) -> Option<u64> {
        let total = self.total();
        if total == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (bucket, &count) in self.counts.iter().enumerate() {
            seen += count;
            if seen >= rank {
                return Some(bucket as u64);
            }
        }
        Some(self.max_us.max(self.counts.len() as u64))
    }

    /// The percentiles of the table, µs.
    pub fn percentiles(&self) -> Percentiles {
        let q = |q| self.quantile_us(q).unwrap_or(0) as f64;
        Percentiles {
            count: self.total(),
            p50_us: q(0.5),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: if self.total() == 0 {
                0.0
            } else {
                self.max_us as f64
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_take_the_bucket_where_the_rank_falls() {
        let mut h = UsHistogram::new(100);
        // 98 samples at 5 us, one at 20 us, one at 50 us.
        for _ in 0..98 {
            h.record_ns(5_900);
        }
        h.record_ns(20_000);
        h.record_ns(50_999);
        assert_eq!(h.quantile_us(0.5), Some(5));
        // Rank 99 of 100 is the 20 us sample.
        assert_eq!(h.quantile_us(0.99), Some(20));
        assert_eq!(h.quantile_us(0.999), Some(50));
        assert_eq!(h.quantile_us(1.0), Some(50));
        assert_eq!(h.percentiles().max_us, 50.0);
        assert_eq!(UsHistogram::new(10).quantile_us(0.99), None);
    }

    #[test]
    fn a_quantile_in_the_overflow_is_the_largest_latency() {
        let mut h = UsHistogram::new(10);
        h.record_ns(1_000);
        h.record_ns(500_000);
        assert_eq!(h.overflows, 1);
        assert_eq!(h.quantile_us(0.99), Some(500));
    }

    #[test]
    fn merged_histograms_add_up() {
        let mut a = UsHistogram::new(3);
        a.record_ns(1_000);
        let mut b = UsHistogram::new(5);
        b.record_ns(4_000);
        b.record_ns(9_000);
        a.merge(&b);
        assert_eq!(a.counts, vec![0, 1, 0, 0, 1]);
        assert_eq!(a.overflows, 1);
        assert_eq!(a.max_us, 9);
        assert_eq!(a.total(), 3);
    }
}

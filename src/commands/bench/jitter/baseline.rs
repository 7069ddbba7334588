//! The baseline loop: cyclictest from rt-tests, its histogram read from
//! its output, or without it a bare `clock_nanosleep` loop in this process.

use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use runtime::clock::monotonic_ns;
use serde::Serialize;

use super::super::latency::sleep_until;
use super::super::{ChildGuard, record_ns, setup_thread};
use super::histogram::{HISTOGRAM_MAX_US, UsHistogram};
use super::measure::Measured;

/// Which loop the baseline is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Baseline {
    /// cyclictest from rt-tests.
    Cyclictest,
    /// A bare clock_nanosleep loop in this process.
    ClockNanosleep,
}

impl Baseline {
    /// Its name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Baseline::Cyclictest => "cyclictest",
            Baseline::ClockNanosleep => "clock_nanosleep",
        }
    }
}

/// Why cyclictest's output could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CyclictestParseError {
    /// No histogram lines at all (was `-h` given?).
    #[error("no histogram in cyclictest's output")]
    NoHistogram,
    /// The bucket counts do not add up to its `# Total:` line.
    #[error("cyclictest's histogram holds {counted} samples but its total says {total}")]
    TotalMismatch {
        /// Sum of the buckets.
        counted: u64,
        /// What `# Total:` says.
        total: u64,
    },
}

/// Reads the histogram cyclictest prints with `-h` (and `-q`): lines
/// `BUCKET COUNT [COUNT...]` (one count per thread, summed here), then
/// `# Total:`, `# Max Latencies:` and `# Histogram Overflows:` lines.
pub fn parse_cyclictest(text: &str) -> Result<UsHistogram, CyclictestParseError> {
    let mut histogram = UsHistogram::new(0);
    let mut total = None;
    let mut seen_bucket = false;
    let numbers = |rest: &str| -> Vec<u64> {
        rest.split_whitespace()
            .map_while(|t| t.parse::<u64>().ok())
            .collect()
    };
    for line in text.lines() {
        let line = line.trim();
        if let Some(comment) = line.strip_prefix('#') {
            let Some((key, rest)) = comment.split_once(':') else {
                continue;
            };
            match key.trim() {
                "Total" => total = Some(numbers(rest).iter().sum::<u64>()),
                "Max Latencies" => {
                    histogram.max_us = numbers(rest).into_iter().max().unwrap_or(0);
                }
                "Histogram Overflows" => histogram.overflows = numbers(rest).iter().sum(),
                _ => {}
            }
            continue;
        }
        let values = numbers(line);
        let tokens = line.split_whitespace().count();
        if values.len() < 2 || values.len() != tokens {
            continue;
        }
        let bucket = values[0] as usize;
        if histogram.counts.len() <= bucket {
            histogram.counts.resize(bucket + 1, 0);
        }
        histogram.counts[bucket] += values[1..].iter().sum::<u64>();
        seen_bucket = true;
    }
    if !seen_bucket {
        return Err(CyclictestParseError::NoHistogram);
    }
    let counted: u64 = histogram.counts.iter().sum();
    match total {
        Some(total) if total != counted => {
            Err(CyclictestParseError::TotalMismatch { counted, total })
        }
        _ => Ok(histogram),
    }
}

/// The fallback baseline: cyclictest's loop, bare (`clock_nanosleep` to an
/// absolute `next`, lateness = now - next, `next` advanced past now).
pub fn nanosleep_loop(period_ns: u64, loops: u64, priority: Option<u8>) -> Result<Measured> {
    std::thread::Builder::new()
        .name("jitter-bare".into())
        .spawn(move || -> Measured {
            let setup = setup_thread(priority, &[]);
            let mut measured = Measured::new();
            measured.fifo = setup.fifo;
            let mut next = monotonic_ns() + period_ns;
            for _ in 0..loops {
                sleep_until(next);
                let now = monotonic_ns();
                let late = now.saturating_sub(next);
                measured.us.record_ns(late);
                record_ns(&mut measured.hdr, late);
                next += period_ns;
                while next <= now {
                    next += period_ns;
                    measured.missed += 1;
                }
            }
            measured
        })
        .context("cannot start the baseline's thread")?
        .join()
        .map_err(|_| anyhow!("the baseline's thread panicked"))
}

/// One cyclictest run of `loops` wake-ups, its histogram.
pub fn cyclictest(priority: Option<u8>, interval_us: u64, loops: u64) -> Result<UsHistogram> {
    let mut command = Command::new("cyclictest");
    command
        .args(["-m", "-q", "-i", &interval_us.to_string()])
        .args([
            "-l",
            &loops.to_string(),
            "-h",
            &HISTOGRAM_MAX_US.to_string(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    match priority {
        Some(p) => command.args(["--policy=fifo", "-p", &p.to_string()]),
        None => command.args(["--policy=other", "-p", "0"]),
    };
    let expected = Duration::from_micros(interval_us.saturating_mul(loops));
    let output = ChildGuard::spawn("cyclictest", &mut command)?
        .finish(expected * 2 + Duration::from_secs(30))?;
    Ok(parse_cyclictest(&output)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What `cyclictest -m -p 90 -i 1000 -l 2000 -h 40 -q` printed on the
    /// development VM (rt-tests 2.4, a busy moment: one wake-up at 75 us
    /// overflowed the 40 us histogram).
    const SAMPLE: &str = include_str!("../testdata/cyclictest-h40.txt");

    #[test]
    fn cyclictest_output_reads_as_its_histogram() {
        let h = parse_cyclictest(SAMPLE).unwrap();
        assert_eq!(h.counts.len(), 40);
        assert_eq!(h.counts.iter().sum::<u64>(), 1999);
        assert_eq!(h.overflows, 1);
        assert_eq!(h.max_us, 75);
        let p = h.percentiles();
        assert_eq!(p.count, 2000);
        // Ranks 1000, 1980 and 1998 of 2000, counted through the buckets.
        assert_eq!(
            (p.p50_us, p.p99_us, p.p999_us, p.max_us),
            (13.0, 20.0, 30.0, 75.0)
        );
    }

    #[test]
    fn two_threads_columns_are_summed_and_comments_ignored() {
        let text = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n000000 000000 000001\n\
                    000001 000002 000003\n000002 000000 000000\n# Total: 000000002 000000004\n\
                    # Min Latencies: 00000 00000\n# Max Latencies: 00001 00003\n\
                    # Histogram Overflows: 00000 00001\n# Histogram Overflow at cycle number:\n\
                    # Thread 0:\n# Thread 1: 00007\n";
        let h = parse_cyclictest(text).unwrap();
        assert_eq!(h.counts, vec![1, 5, 0]);
        assert_eq!(h.overflows, 1);
        assert_eq!(h.max_us, 3);
        assert_eq!(h.total(), 7);
    }

    #[test]
    fn output_without_a_histogram_or_with_a_wrong_total_is_refused() {
        assert!(matches!(
            parse_cyclictest("T: 0 ( 123) P:90 I:1000 C: 10 Min: 5 Act: 6 Avg: 6 Max: 9"),
            Err(CyclictestParseError::NoHistogram)
        ));
        assert!(matches!(
            parse_cyclictest("000000 000003\n# Total: 000000004\n"),
            Err(CyclictestParseError::TotalMismatch {
                counted: 3,
                total: 4
            })
        ));
    }
}

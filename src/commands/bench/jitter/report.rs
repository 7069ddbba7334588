//! The figures of a `bench jitter` run, as `--json` prints them, and the
//! table printed otherwise.

use serde::Serialize;

use super::super::{Machine, Percentiles, show_ratio};
use super::P99_RATIO_GOAL;
use super::baseline::Baseline;

/// What one loop measured.
#[derive(Debug, Clone, Serialize)]
pub struct LoopFigures {
    /// Lateness in whole µs (the figures compared).
    pub lateness_us: Percentiles,
    /// Lateness at ns resolution (HDR), when measured here.
    pub lateness_hdr: Option<Percentiles>,
    /// Wake-ups beyond the 1 µs histogram's range.
    pub overflows: u64,
    /// Ticks skipped because a wake-up was later than a period.
    pub missed_ticks: Option<u64>,
}

/// The figures of one `bench jitter` run, as `--json` prints them.
#[derive(Debug, Clone, Serialize)]
pub struct JitterReport {
    /// The machine.
    pub machine: Machine,
    /// `cyclictest` or `clock_nanosleep`.
    pub baseline: Baseline,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Period, µs.
    pub interval_us: u64,
    /// Seconds each loop ran.
    pub seconds: f64,
    /// Rounds the time was split into.
    pub rounds: u32,
    /// Whether stress-ng loaded every core meanwhile.
    pub load: bool,
    /// The scheduling policy of both loops.
    pub policy: &'static str,
    /// Their SCHED_FIFO priority (0: normal scheduler).
    pub priority: u8,
    /// Whether SCHED_FIFO was in effect for our loop (and permitted for the
    /// baseline, which sets it itself).
    pub sched_fifo: bool,
    /// Whether the PM QoS latency request was held at 0 µs.
    pub pm_qos_zero: bool,
    /// The baseline's p99 lateness, µs.
    pub baseline_p99_us: f64,
    /// Our loop's p99 lateness, µs.
    pub loop_p99_us: f64,
    /// `loop_p99_us / baseline_p99_us`.
    pub p99_ratio: Option<f64>,
    /// Whether the ratio is at most 1.2.
    pub goal_met: bool,
    /// The baseline's figures.
    pub baseline_lateness: LoopFigures,
    /// Our loop's figures.
    pub loop_lateness: LoopFigures,
    /// `--diagnose`: our loop's lateness when epoll returned, before the
    /// tick was taken (ns resolution).
    pub loop_woken: Option<Percentiles>,
    /// `--diagnose`: the same ticker slept on with `clock_nanosleep`.
    pub ticker_sleeping: Option<LoopFigures>,
}

/// Prints the comparison as a table.
pub fn print_table(r: &JitterReport) {
    println!(
        "dodger bench jitter: {} CPUs, kernel {}, load {:.2}; {} priority {} ({}), {} Hz \
         ({} us), {:.1} s each in {} alternating rounds; stress-ng load: {}",
        r.machine.cpus,
        r.machine.kernel,
        r.machine.load_average_1min,
        r.policy,
        r.priority,
        if r.sched_fifo {
            "in effect"
        } else {
            "not in effect"
        },
        r.rate_hz,
        r.interval_us,
        r.seconds,
        r.rounds,
        if r.load { "on" } else { "off" }
    );
    println!(
        "{:<30} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>7}",
        "wake-up lateness (us)", "count", "p50", "p99", "p99.9", "max", "overflows", "missed"
    );
    let line = |label: &str, f: &LoopFigures| {
        let p = &f.lateness_us;
        println!(
            "  {label:<28} {:>8} {:>8.0} {:>8.0} {:>8.0} {:>8.0} {:>9} {:>7}",
            p.count,
            p.p50_us,
            p.p99_us,
            p.p999_us,
            p.max_us,
            f.overflows,
            f.missed_ticks.map_or("-".to_string(), |m| m.to_string())
        );
    };
    line(r.baseline.name(), &r.baseline_lateness);
    line("ours (Ticker + Waiter)", &r.loop_lateness);
    if let Some(f) = &r.ticker_sleeping {
        line("our Ticker, clock_nanosleep", f);
    }
    if let Some(h) = &r.loop_lateness.lateness_hdr {
        println!(
            "  ours at ns resolution: p50 {:.2} us, p99 {:.2} us, p99.9 {:.2} us, max {:.2} us",
            h.p50_us, h.p99_us, h.p999_us, h.max_us
        );
    }
    if let Some(h) = &r.loop_woken {
        println!(
            "  ours when epoll returned:  p50 {:.2} us, p99 {:.2} us, p99.9 {:.2} us, max {:.2} us",
            h.p50_us, h.p99_us, h.p999_us, h.max_us
        );
    }
    println!(
        "goal: our p99 {:.0} us / {} p99 {:.0} us = {} (goal <= {P99_RATIO_GOAL}x): {}",
        r.loop_p99_us,
        r.baseline.name(),
        r.baseline_p99_us,
        show_ratio(r.p99_ratio),
        if r.goal_met { "met" } else { "MISSED" }
    );
}

//! The monitor: what the running service set's timing looks like.
//!
//! Every service publishes a [`StageTiming`] message per cycle. The monitor
//! subscribes to them (it never blocks a publisher: the topic drops the
//! oldest message when a subscriber's queue is full, and the monitor counts
//! those drops) and keeps an HDR histogram per measurement:
//!
//! - per-hop latency, receive time minus publish time: lidar -> tracker,
//!   tracker -> fuzzy-controller, fuzzy-controller -> actuator;
//! - sensor-to-actuator latency: wheel command applied minus scan time;
//! - each service's wake-up lateness and cycle run time;
//!
//! and the counters: overruns, deadline misses, watchdog stops, restarts
//! (a new process id), truncations, input messages missed, log records
//! dropped, timing messages the monitor itself missed.
//!
//! [`Collector`] does the collecting; [`Report`] is what it knows, as JSON;
//! [`run`] is the monitor process (live view, periodic report);
//! [`prometheus`] serves the figures to scrapers.
//!
//! ```
//! use monitor::{Collector, Measure};
//! use ipc_types::{ServiceId, StageTiming};
//!
//! let mut collector = Collector::default();
//! let timing = StageTiming {
//!     service: ServiceId::Tracker as u32,
//!     input_latency_ns: 20_000,
//!     cycle_run_ns: 15_000,
//!     ..StageTiming::default()
//! };
//! collector.record(&timing, 1);
//! let report = collector.report();
//! let hop = report.row("lidar->tracker", Measure::HopLatency).unwrap();
//! assert_eq!(hop.count, 1);
//! assert!((hop.p50_us - 20.0).abs() < 0.1);
//! ```

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use hdrhistogram::Histogram;
use ipc_types::{ServiceId, StageTiming, topic};
use runtime::clock::{MonotonicClock, monotonic_ns};
use runtime::cycle::CycleStats;
use runtime::ipc::{Bus, BusError, TopicSubscriber};
use runtime::stage::{Cx, LoopError, NoSink, Stage, StageLoop, Tick};
use runtime::ticker::TickerError;
use runtime::waiter::WaiterError;
use serde::{Deserialize, Serialize};

pub mod prometheus;

/// What a histogram row measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Measure {
    /// Receive time minus the input's publish time.
    HopLatency,
    /// Wheel command applied minus the scan's time.
    SensorToActuator,
    /// Wake-up time minus the deadline (tick or input publish time).
    WakeLateness,
    /// How long a cycle's work took.
    CycleRun,
}

impl Measure {
    /// A short label for tables.
    pub fn label(self) -> &'static str {
        match self {
            Measure::HopLatency => "hop latency",
            Measure::SensorToActuator => "sensor-to-actuator",
            Measure::WakeLateness => "wake-up lateness",
            Measure::CycleRun => "cycle run time",
        }
    }

    /// The name `report.json` and the Prometheus labels use (`hop-latency`).
    pub fn key(self) -> &'static str {
        match self {
            Measure::HopLatency => "hop-latency",
            Measure::SensorToActuator => "sensor-to-actuator",
            Measure::WakeLateness => "wake-lateness",
            Measure::CycleRun => "cycle-run",
        }
    }
}

/// The hop that ends at `service` (its input's publisher, then it).
pub fn hop_name(service: ServiceId) -> Option<&'static str> {
    match service {
        ServiceId::Tracker => Some("lidar->tracker"),
        ServiceId::FuzzyController => Some("tracker->fuzzy-controller"),
        ServiceId::Actuator => Some("fuzzy-controller->actuator"),
        _ => None,
    }
}

/// One histogram row of a report, in microseconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The service or hop it belongs to.
    pub name: String,
    /// What it measures.
    pub measure: Measure,
    /// Samples.
    pub count: u64,
    /// Percentiles and extremes, µs.
    pub p50_us: f64,
    /// 90th percentile, µs.
    pub p90_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Largest, µs.
    pub max_us: f64,
    /// Mean, µs.
    pub mean_us: f64,
    /// The distribution: `(quantile, µs)` at [`DISTRIBUTION_QUANTILES`].
    pub distribution: Vec<(f64, f64)>,
    /// The whole histogram as `(value ns, count)` of every non-empty
    /// bucket, so reports of several runs can be pooled exactly; only in
    /// the report written on the way out (empty in the once-a-second ones).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub buckets_ns: Vec<(u64, u64)>,
}

/// Quantiles at which a row's distribution is kept (HDR-style: dense near 1).
pub const DISTRIBUTION_QUANTILES: [f64; 14] = [
    0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95, 0.99, 0.995, 0.999, 0.9995, 0.9999, 0.99999, 1.0,
];

/// The counters of one service, as its latest timing message had them
/// (summed over its restarts).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Cycles seen.
    pub cycles: u64,
    /// Cycles that overran their period, and ticks skipped.
    pub overruns: u64,
    /// Inputs overdue.
    pub deadline_misses: u64,
    /// Watchdog stops.
    pub watchdog_stops: u64,
    /// Beams or tracks truncated to fit a message.
    pub truncations: u64,
    /// Input messages the service missed.
    pub input_gaps: u64,
    /// Log records dropped.
    pub log_drops: u64,
    /// Times the service came back with a new process id.
    pub restarts: u64,
    /// Timing messages of the service the monitor did not receive.
    pub timing_messages_missed: u64,
}

/// Everything the monitor knows, as written to `report.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Wall-clock seconds the monitor collected for.
    pub duration_s: f64,
    /// Histogram rows, in a stable order.
    pub rows: Vec<Row>,
    /// Counters per service.
    pub counters: BTreeMap<String, Counters>,
    /// Largest wake-up lateness per service per second of the run, µs.
    pub lateness_timeline_us: BTreeMap<String, Vec<f64>>,
    /// The monitor's own cost: CPU time it used per wall second, in percent.
    pub monitor_cpu_percent: f64,
}

impl Report {
    /// The row of `name` measuring `measure`.
    pub fn row(&self, name: &str, measure: Measure) -> Option<&Row> {
        self.rows
            .iter()
            .find(|r| r.name == name && r.measure == measure)
    }

    /// Reads a report written by [`Report::write`].
    pub fn read(path: &Path) -> Result<Self, MonitorError> {
        let text = std::fs::read_to_string(path).map_err(|e| MonitorError::Report {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        serde_json::from_str(&text).map_err(|e| MonitorError::Report {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    }

    /// Writes the report as JSON to `path`, atomically (a reader never sees
    /// half a file, and a kill loses at most the newest version).
    pub fn write(&self, path: &Path) -> Result<(), MonitorError> {
        let error = |reason: String| MonitorError::Report {
            path: path.display().to_string(),
            reason,
        };
        let text = serde_json::to_string_pretty(self).map_err(|e| error(e.to_string()))?;
        let partial = path.with_extension("json.partial");
        std::fs::write(&partial, text).map_err(|e| error(e.to_string()))?;
        std::fs::rename(&partial, path).map_err(|e| error(e.to_string()))
    }
}

/// Why the monitor failed.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// Shared memory failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The waiter failed.
    #[error(transparent)]
    Waiter(#[from] WaiterError),
    /// The refresh tick failed.
    #[error(transparent)]
    Ticker(#[from] TickerError),
    /// A report could not be read or written.
    #[error("report {path}: {reason}")]
    Report {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// The Prometheus endpoint could not be opened.
    #[error("prometheus endpoint {address}: {reason}")]
    Endpoint {
        /// The address.
        address: String,
        /// What went wrong.
        reason: String,
    },
}

impl From<LoopError> for MonitorError {
    fn from(error: LoopError) -> Self {
        match error {
            LoopError::Waiter(e) => Self::Waiter(e),
            LoopError::Ticker(e) => Self::Ticker(e),
            LoopError::Bus(e) => Self::Bus(e),
        }
    }
}

/// Latencies up to a minute are recorded at three significant digits.
const HISTOGRAM_MAX_NS: u64 = 60_000_000_000;

/// A histogram that covers 1 ns up to the largest value recorded so far
/// (it grows as larger values come, to [`HISTOGRAM_MAX_NS`] at most), so
/// a row holds only the buckets of its range: about 60 KiB for values up
/// to 16 ms, where one sized for a minute from the start takes 110 KiB.
/// Counts are `u32`, saturating at 4.29e9 samples per bucket (248 days of
/// 200 Hz scans all in one bucket).
fn histogram() -> Histogram<u32> {
    let mut histogram =
        Histogram::new_with_bounds(1, 2, 3).expect("the bounds are valid constants");
    histogram.auto(true);
    histogram
}

#[derive(Debug)]
struct ServiceTrack {
    pid: u32,
    last_seq: Option<u64>,
    /// Counters of earlier incarnations (before restarts).
    base: Counters,
    latest: StageTiming,
    counters: Counters,
}

/// Collects timing messages into histograms and counters.
#[derive(Debug)]
pub struct Collector {
    histograms: BTreeMap<(String, Measure), Histogram<u32>>,
    services: BTreeMap<String, ServiceTrack>,
    lateness_timeline: BTreeMap<String, Vec<u64>>,
    started: Instant,
}

impl Default for Collector {
    fn default() -> Self {
        Self {
            histograms: BTreeMap::new(),
            services: BTreeMap::new(),
            lateness_timeline: BTreeMap::new(),
            started: Instant::now(),
        }
    }
}

impl Collector {
    fn record_value(&mut self, name: &str, measure: Measure, value_ns: u64) {
        let histogram = self
            .histograms
            .entry((name.to_string(), measure))
            .or_insert_with(histogram);
        // Grows the histogram where needed; a bucket's count saturates.
        let _ = histogram.record(value_ns.clamp(1, HISTOGRAM_MAX_NS));
    }

    /// Takes one timing message; `second` is the wall-clock second of the
    /// run it arrived in (for the lateness timeline).
    pub fn record(&mut self, timing: &StageTiming, second: usize) {
        let Some(service) = ServiceId::from_code(timing.service) else {
            return;
        };
        let name = service.name();
        self.record_value(name, Measure::WakeLateness, timing.wake_lateness_ns);
        self.record_value(name, Measure::CycleRun, timing.cycle_run_ns);
        if timing.input_latency_ns > 0
            && let Some(hop) = hop_name(service)
        {
            self.record_value(hop, Measure::HopLatency, timing.input_latency_ns);
        }
        if service == ServiceId::Actuator && timing.origin_latency_ns > 0 {
            self.record_value(name, Measure::SensorToActuator, timing.origin_latency_ns);
        }
        let timeline = self.lateness_timeline.entry(name.to_string()).or_default();
        if timeline.len() <= second {
            timeline.resize(second + 1, 0);
        }
        timeline[second] = timeline[second].max(timing.wake_lateness_ns);

        let track = self
            .services
            .entry(name.to_string())
            .or_insert_with(|| ServiceTrack {
                pid: timing.pid,
                last_seq: None,
                base: Counters::default(),
                latest: *timing,
                counters: Counters::default(),
            });
        if track.pid != timing.pid {
            // A new process: its counters start again from 0.
            track.base = track.counters.clone();
            track.base.restarts += 1;
            track.pid = timing.pid;
            track.last_seq = None;
        }
        if let Some(last) = track.last_seq
            && timing.header.seq > last + 1
        {
            track.base.timing_messages_missed += timing.header.seq - last - 1;
        }
        track.last_seq = Some(timing.header.seq);
        track.latest = *timing;
        let b = &track.base;
        track.counters = Counters {
            cycles: b.cycles + timing.cycle,
            overruns: b.overruns + timing.overruns,
            deadline_misses: b.deadline_misses + timing.deadline_misses,
            watchdog_stops: b.watchdog_stops + timing.watchdog_stops,
            truncations: b.truncations + timing.truncations,
            input_gaps: b.input_gaps + timing.input_gaps,
            log_drops: b.log_drops + timing.log_drops,
            restarts: b.restarts,
            timing_messages_missed: b.timing_messages_missed,
        };
    }

    /// Wall-clock second since the collector started.
    pub fn second(&self) -> usize {
        self.started.elapsed().as_secs() as usize
    }

    /// Everything known so far.
    pub fn report(&self) -> Report {
        self.report_of(false)
    }

    /// The report with every row's whole histogram ([`Row::buckets_ns`]),
    /// as the monitor writes it on the way out.
    pub fn final_report(&self) -> Report {
        self.report_of(true)
    }

    fn report_of(&self, with_buckets: bool) -> Report {
        let us = |ns: u64| ns as f64 / 1000.0;
        let rows = self
            .histograms
            .iter()
            .map(|((name, measure), h)| Row {
                name: name.clone(),
                measure: *measure,
                count: h.len(),
                p50_us: us(h.value_at_quantile(0.5)),
                p90_us: us(h.value_at_quantile(0.9)),
                p99_us: us(h.value_at_quantile(0.99)),
                p999_us: us(h.value_at_quantile(0.999)),
                max_us: us(h.max()),
                mean_us: h.mean() / 1000.0,
                distribution: DISTRIBUTION_QUANTILES
                    .iter()
                    .map(|&q| (q, us(h.value_at_quantile(q))))
                    .collect(),
                buckets_ns: if with_buckets {
                    h.iter_recorded()
                        .map(|v| (v.value_iterated_to(), u64::from(v.count_at_value())))
                        .collect()
                } else {
                    Vec::new()
                },
            })
            .collect();
        Report {
            duration_s: self.started.elapsed().as_secs_f64(),
            rows,
            counters: self
                .services
                .iter()
                .map(|(name, t)| (name.clone(), t.counters.clone()))
                .collect(),
            lateness_timeline_us: self
                .lateness_timeline
                .iter()
                .map(|(name, v)| (name.clone(), v.iter().map(|&ns| us(ns)).collect()))
                .collect(),
            monitor_cpu_percent: 0.0,
        }
    }
}

/// Formats the report as a table: one row per measurement with count,
/// p50, p90, p99, p99.9 and max (µs), then the counters.
pub fn table(report: &Report) -> String {
    let mut out = format!(
        "{:<28} {:<20} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
        "", "measure", "count", "p50 us", "p90 us", "p99 us", "p99.9 us", "max us"
    );
    for r in &report.rows {
        out.push_str(&format!(
            "{:<28} {:<20} {:>8} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}\n",
            r.name,
            r.measure.label(),
            r.count,
            r.p50_us,
            r.p90_us,
            r.p99_us,
            r.p999_us,
            r.max_us
        ));
    }
    out.push_str(&format!(
        "\n{:<18} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
        "service",
        "cycles",
        "overruns",
        "deadline",
        "watchdog",
        "restarts",
        "truncated",
        "gaps",
        "log drop"
    ));
    for (name, c) in &report.counters {
        out.push_str(&format!(
            "{:<18} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
            name,
            c.cycles,
            c.overruns,
            c.deadline_misses,
            c.watchdog_stops,
            c.restarts,
            c.truncations,
            c.input_gaps + c.timing_messages_missed,
            c.log_drops
        ));
    }
    out
}

/// CPU time this process has used, s.
fn process_cpu_s() -> f64 {
    nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_SELF)
        .map(|u| {
            let t = |tv: nix::sys::time::TimeVal| tv.tv_sec() as f64 + tv.tv_usec() as f64 * 1e-6;
            t(u.user_time()) + t(u.system_time())
        })
        .unwrap_or(0.0)
}

/// What the monitor does with its figures: section `[monitor]` of
/// `dodger.toml`.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MonitorConfig {
    /// Where the report (JSON) and its figures are written, every second
    /// and on exit; none writes no report.
    pub report_dir: Option<PathBuf>,
    /// Refresh a table of every measurement on stdout once a second.
    pub live: bool,
    /// Serve the figures in the Prometheus text format on this address
    /// (`127.0.0.1:9187`); none serves nothing.
    pub prometheus: Option<String>,
}

/// How often the monitor drains the timing topic, ns.
pub const DRAIN_PERIOD_NS: u64 = 100_000_000;

/// How often it refreshes the live view, the report and the endpoint, ns.
const REFRESH_PERIOD_NS: u64 = 1_000_000_000;

/// The monitor process: collects until SIGINT or SIGTERM, refreshing the
/// live view and the report once a second; writes the report one last time
/// on the way out and returns it. It runs on the runtime's stage loop,
/// ticking every [`DRAIN_PERIOD_NS`]; its own cycles are not reported.
pub fn run(prefix: &str, config: &MonitorConfig) -> Result<Report, MonitorError> {
    let bus = Bus::open(prefix, "monitor")?;
    let report_path = config.report_dir.as_ref().map(|d| report_file(d));
    if let Some(dir) = &config.report_dir {
        std::fs::create_dir_all(dir).map_err(|e| MonitorError::Report {
            path: dir.display().to_string(),
            reason: e.to_string(),
        })?;
    }
    let endpoint = match &config.prometheus {
        Some(address) => Some(prometheus::Endpoint::open(address)?),
        None => None,
    };
    let mut stage = MonitorStage {
        timing: bus.subscriber::<StageTiming>(topic::TIMING)?,
        collector: Collector::default(),
        report_path,
        endpoint,
        live: config.live,
        terminal: std::io::stdout().is_terminal(),
        started: Instant::now(),
        cpu_at_start: process_cpu_s(),
        last_refresh_ns: monotonic_ns(),
        final_report: None,
    };
    let stats = CycleStats::new(ServiceId::Monitor, DRAIN_PERIOD_NS);
    StageLoop::new(stats, None)?.run(&mut stage, &MonotonicClock, &mut NoSink)?;
    Ok(stage.final_report.unwrap_or_default())
}

/// The monitor's stage: drain the timing topic each tick, refresh once a
/// second, the final report on stop.
struct MonitorStage {
    timing: TopicSubscriber<StageTiming>,
    collector: Collector,
    report_path: Option<PathBuf>,
    endpoint: Option<prometheus::Endpoint>,
    live: bool,
    terminal: bool,
    started: Instant,
    cpu_at_start: f64,
    last_refresh_ns: u64,
    final_report: Option<Report>,
}

impl MonitorStage {
    fn cpu_percent(&self) -> f64 {
        100.0 * (process_cpu_s() - self.cpu_at_start)
            / self.started.elapsed().as_secs_f64().max(1e-9)
    }
}

impl Stage for MonitorStage {
    type Error = MonitorError;

    fn tick_period_ns(&self) -> Option<u64> {
        Some(DRAIN_PERIOD_NS)
    }

    fn on_tick(&mut self, _tick: Tick, cx: &mut Cx<'_>) -> Result<(), MonitorError> {
        let second = self.collector.second();
        while let Some(message) = self.timing.receive()? {
            self.collector.record(message.message(), second);
        }
        let now_ns = cx.now_ns();
        if now_ns.saturating_sub(self.last_refresh_ns) >= REFRESH_PERIOD_NS {
            self.last_refresh_ns = now_ns;
            let mut report = self.collector.report();
            report.monitor_cpu_percent = self.cpu_percent();
            if self.live {
                if self.terminal {
                    // Clear the screen and redraw from the top.
                    print!("\x1b[2J\x1b[H");
                }
                println!("{}", table(&report));
            }
            if let Some(path) = &self.report_path {
                report.write(path)?;
            }
            if let Some(endpoint) = &self.endpoint {
                endpoint.update(&self.collector, &report);
            }
        }
        Ok(())
    }

    fn stop(&mut self, _cx: &mut Cx<'_>) -> Result<(), MonitorError> {
        let mut report = self.collector.final_report();
        report.monitor_cpu_percent = self.cpu_percent();
        if let Some(path) = &self.report_path {
            report.write(path)?;
        }
        self.final_report = Some(report);
        Ok(())
    }
}

/// The report file inside a report directory.
pub fn report_file(dir: &Path) -> PathBuf {
    dir.join("report.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(service: ServiceId, pid: u32, seq: u64, lateness_ns: u64) -> StageTiming {
        let mut t = StageTiming {
            service: service as u32,
            pid,
            cycle: seq + 1,
            wake_lateness_ns: lateness_ns,
            cycle_run_ns: 10_000,
            input_latency_ns: 20_000,
            ..StageTiming::default()
        };
        t.header.seq = seq;
        t
    }

    #[test]
    fn histograms_fill_and_their_percentiles_are_ordered() {
        let mut c = Collector::default();
        for k in 0..1000u64 {
            c.record(&timing(ServiceId::Tracker, 7, k, 1_000 + k * 10), 0);
        }
        let report = c.report();
        let row = report.row("tracker", Measure::WakeLateness).unwrap();
        assert_eq!(row.count, 1000);
        assert!(row.p50_us <= row.p90_us && row.p90_us <= row.p99_us);
        assert!(row.p99_us <= row.p999_us && row.p999_us <= row.max_us);
        assert!(report.row("lidar->tracker", Measure::HopLatency).is_some());
    }

    #[test]
    fn a_row_grows_to_its_largest_value_and_keeps_three_digits() {
        let mut c = Collector::default();
        // 99 small values, then one of 12.345 s: the row must grow to it.
        for k in 0..99u64 {
            c.record(&timing(ServiceId::Lidar, 3, k, 10_000 + k), 0);
        }
        c.record(&timing(ServiceId::Lidar, 3, 99, 12_345_000_000), 0);
        // Beyond a minute is recorded as a minute.
        c.record(&timing(ServiceId::Lidar, 3, 100, 3_600_000_000_000), 0);
        let report = c.report();
        let row = report.row("lidar", Measure::WakeLateness).unwrap();
        assert_eq!(row.count, 101);
        assert!((row.p50_us - 10.049).abs() < 0.011, "{row:?}");
        assert!((row.p99_us / 12_345_000.0 - 1.0).abs() < 1e-3, "{row:?}");
        assert!((row.max_us / 60_000_000.0 - 1.0).abs() < 1e-3, "{row:?}");
    }

    #[test]
    fn the_final_report_carries_every_bucket_and_the_live_one_none() {
        let mut c = Collector::default();
        for k in 0..500u64 {
            c.record(&timing(ServiceId::Tracker, 7, k, 1_000 + k * 10), 0);
        }
        let live = c.report();
        let row = live.row("tracker", Measure::WakeLateness).unwrap();
        assert!(row.buckets_ns.is_empty());
        let last = c.final_report();
        let row = last.row("tracker", Measure::WakeLateness).unwrap();
        let counted: u64 = row.buckets_ns.iter().map(|&(_, n)| n).sum();
        assert_eq!(counted, 500);
        let mut rebuilt = histogram();
        for &(value, n) in &row.buckets_ns {
            rebuilt.record_n(value, u32::try_from(n).unwrap()).unwrap();
        }
        assert_eq!(rebuilt.value_at_quantile(0.99), {
            let h = &c.histograms[&("tracker".to_string(), Measure::WakeLateness)];
            h.value_at_quantile(0.99)
        });
    }

    #[test]
    fn a_new_process_id_counts_as_a_restart_and_keeps_the_histograms() {
        let mut c = Collector::default();
        let mut t = timing(ServiceId::Actuator, 1, 0, 1_000);
        t.watchdog_stops = 2;
        c.record(&t, 0);
        let mut t = timing(ServiceId::Actuator, 2, 0, 1_000);
        t.watchdog_stops = 1;
        c.record(&t, 0);
        let report = c.report();
        let counters = &report.counters["actuator"];
        assert_eq!(counters.restarts, 1);
        assert_eq!(counters.watchdog_stops, 3);
        assert_eq!(report.row("actuator", Measure::CycleRun).unwrap().count, 2);
    }

    #[test]
    fn a_measures_key_is_its_name_in_the_report() {
        for m in [
            Measure::HopLatency,
            Measure::SensorToActuator,
            Measure::WakeLateness,
            Measure::CycleRun,
        ] {
            assert_eq!(serde_json::to_value(m).unwrap(), m.key());
        }
    }

    #[test]
    fn a_gap_in_timing_messages_is_counted() {
        let mut c = Collector::default();
        c.record(&timing(ServiceId::Lidar, 1, 0, 0), 0);
        c.record(&timing(ServiceId::Lidar, 1, 5, 0), 0);
        assert_eq!(c.report().counters["lidar"].timing_messages_missed, 4);
    }

    #[test]
    fn a_report_written_reads_back_with_every_row() {
        let mut c = Collector::default();
        c.record(&timing(ServiceId::FuzzyController, 1, 0, 3_000), 0);
        let report = c.report();
        let dir = tempfile::tempdir().unwrap();
        let path = report_file(dir.path());
        report.write(&path).unwrap();
        assert_eq!(Report::read(&path).unwrap(), report);
    }
}

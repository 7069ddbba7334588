//! The figures of a `bench latency` run, as `--json` prints them, and the
//! table printed otherwise.

use serde::Serialize;
use services::launcher::RunSummary;

use super::super::{Machine, Payload, Percentiles, ratio, show_ratio};
use super::{HOP_P99_RATIO_GOAL, join};

/// Percentiles of a named hop or stage.
#[derive(Debug, Clone, Serialize)]
pub struct Named {
    /// The hop or stage.
    pub name: String,
    /// Its figures.
    #[serde(flatten)]
    pub figures: Percentiles,
}

/// A bare ticker standing for one of our set's background loops in the
/// bare hop's rounds.
#[derive(Debug, Clone, Serialize)]
pub struct Background {
    /// Which of our loops it stands for.
    pub stands_for: String,
    /// Its rate, Hz.
    pub rate_hz: f64,
    /// SCHED_FIFO priority (none: the normal scheduler).
    pub fifo_priority: Option<u8>,
    /// CPUs it is pinned to (empty: all).
    pub cpus: Vec<usize>,
}

/// A stage's real-time settings in the run.
#[derive(Debug, Clone, Serialize)]
pub struct StageRealtime {
    /// The stage.
    pub stage: String,
    /// SCHED_FIFO priority (none: the normal scheduler).
    pub fifo_priority: Option<u8>,
    /// CPUs it is pinned to (empty: all).
    pub cpus: Vec<usize>,
}

/// One round's headline figures.
#[derive(Debug, Clone, Serialize)]
pub struct RoundSummary {
    /// `bare` or `ours`.
    pub kind: &'static str,
    /// The 1-minute load average when the round began.
    pub load_average_1min: f64,
    /// The bare hop's, or our slowest hop's, p50, µs.
    pub hop_p50_us: f64,
    /// The bare hop's, or our slowest hop's, p99, µs.
    pub hop_p99_us: f64,
    /// Our slowest hop in the round (empty for the bare hop).
    pub worst_hop: String,
}

/// The figures of one `bench latency` run, as `--json` prints them.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyReport {
    /// The machine.
    pub machine: Machine,
    /// The bare hop's payload.
    pub payload: Payload,
    /// Its size, bytes.
    pub payload_bytes: usize,
    /// The bare hop's message rate, Hz.
    pub rate_hz: f64,
    /// The bare sender's tick rate (the sim lidar's physics rate), Hz.
    pub tick_hz: f64,
    /// The scan rate of our set's run, Hz.
    pub scan_rate_hz: f64,
    /// The bare tickers beside the bare hop.
    pub background: Vec<Background>,
    /// Each stage's scheduling and pinning; the bare sender takes the
    /// lidar's, the peer the tracker's, the actuator ticker the actuator's.
    pub realtime: Vec<StageRealtime>,
    /// Whether every SCHED_FIFO priority asked for was in effect for the
    /// bare sender and peer, and permitted for our stages (each applies it
    /// itself, warning if refused).
    pub sched_fifo: bool,
    /// Every round, in the order run.
    pub rounds: Vec<RoundSummary>,
    /// Bare hop latency, pooled over its rounds.
    pub bare_hop: Percentiles,
    /// Bare hop messages the peer missed.
    pub bare_hop_missed: u64,
    /// Our hops' latency, by hop, pooled over our rounds.
    pub hops: Vec<Named>,
    /// Our sensor-to-actuator latency.
    pub sensor_to_actuator: Percentiles,
    /// Cycle run time of each stage.
    pub cycle_run: Vec<Named>,
    /// Wake-up lateness of each stage.
    pub wake_lateness: Vec<Named>,
    /// p99 of the bare hop, µs.
    pub bare_hop_p99_us: f64,
    /// Our slowest hop (by p99).
    pub worst_hop: String,
    /// Its p99, µs.
    pub worst_hop_p99_us: f64,
    /// `worst_hop_p99_us / bare_hop_p99_us`.
    pub hop_p99_ratio: Option<f64>,
    /// The slowest hop's p50 over the bare hop's p50.
    pub hop_p50_ratio: Option<f64>,
    /// Sensor-to-actuator p99, µs.
    pub sensor_to_actuator_p99_us: f64,
    /// Tracker cycle-run p99 plus fuzzy-controller cycle-run p99, µs.
    pub pipeline_compute_p99_us: f64,
    /// Three bare-hop p99s plus the pipeline's compute p99, µs.
    pub sensor_to_actuator_budget_us: f64,
    /// `sensor_to_actuator_p99_us / sensor_to_actuator_budget_us`.
    pub sensor_to_actuator_budget_ratio: Option<f64>,
    /// Whether our slowest hop's p99 is within 1.25x the bare hop's.
    pub hop_goal_met: bool,
    /// Whether sensor-to-actuator p99 is within its budget.
    pub sensor_to_actuator_goal_met: bool,
    /// The monitor's CPU use, percent of one core (mean of our rounds).
    pub monitor_cpu_percent: f64,
    /// Timing messages the monitor did not receive (summed over services
    /// and rounds).
    pub monitor_timing_messages_missed: u64,
    /// How our set's last round ended, and how long it took.
    pub run: RunSummary,
}

/// Prints the comparison as a table.
pub fn print_table(r: &LatencyReport) {
    println!(
        "dodger bench latency: {} CPUs, kernel {}, load {:.2} at the start; SCHED_FIFO as asked: {}",
        r.machine.cpus,
        r.machine.kernel,
        r.machine.load_average_1min,
        if r.sched_fifo {
            "in effect"
        } else {
            "NOT in effect"
        },
    );
    let show = |p: Option<u8>, cpus: &[usize]| {
        format!(
            "{} on CPUs {}",
            p.map_or("normal".to_string(), |p| format!("FIFO {p}")),
            if cpus.is_empty() {
                "all".to_string()
            } else {
                join(cpus)
            }
        )
    };
    println!(
        "stages (bare stand-in): {}; monitor (and its ticker): normal on CPUs all",
        r.realtime
            .iter()
            .map(|s| {
                let stand_in = match s.stage.as_str() {
                    "lidar" => " (sender)",
                    "tracker" => " (peer)",
                    "actuator" => " (ticker)",
                    _ => "",
                };
                format!("{}{stand_in} {}", s.stage, show(s.fifo_priority, &s.cpus))
            })
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "bare hop: {} messages of {} B ({}) at {} Hz, sender ticking at {} Hz, beside {}; \
         our set: {} scans at {} Hz",
        r.bare_hop.count,
        r.payload_bytes,
        r.payload.name(),
        r.rate_hz,
        r.tick_hz,
        r.background
            .iter()
            .map(|b| format!("a {} Hz ticker ({})", b.rate_hz, b.stands_for))
            .collect::<Vec<_>>()
            .join(" and "),
        r.hops.first().map_or(0, |h| h.figures.count),
        r.scan_rate_hz,
    );
    println!("rounds (kind, load, hop p50 / p99 us):");
    for (k, round) in r.rounds.iter().enumerate() {
        println!(
            "  {:>2} {:<5} load {:>5.2}  {:>8.1} / {:>8.1}  {}",
            k + 1,
            round.kind,
            round.load_average_1min,
            round.hop_p50_us,
            round.hop_p99_us,
            round.worst_hop
        );
    }
    println!(
        "{:<34} {:>7} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8}",
        "latency (us), pooled", "count", "p50", "p99", "p99.9", "max", "p50/bare", "p99/bare"
    );
    let line = |label: &str, p: &Percentiles, vs_bare: bool| {
        let (r50, r99) = if vs_bare {
            (
                show_ratio(ratio(p.p50_us, r.bare_hop.p50_us)),
                show_ratio(ratio(p.p99_us, r.bare_hop.p99_us)),
            )
        } else {
            (String::new(), String::new())
        };
        println!(
            "  {label:<32} {:>7} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {r50:>8} {r99:>8}",
            p.count, p.p50_us, p.p99_us, p.p999_us, p.max_us
        );
    };
    line("bare iceoryx2 hop", &r.bare_hop, false);
    for hop in &r.hops {
        line(&hop.name, &hop.figures, true);
    }
    line("sensor-to-actuator", &r.sensor_to_actuator, false);
    for stage in &r.cycle_run {
        line(&format!("cycle run: {}", stage.name), &stage.figures, false);
    }
    for stage in &r.wake_lateness {
        line(&format!("lateness: {}", stage.name), &stage.figures, false);
    }
    let verdict = |met: bool| if met { "met" } else { "MISSED" };
    println!(
        "hop goal: worst hop {} p99 {:.1} us / bare {:.1} us = {} (goal <= {HOP_P99_RATIO_GOAL}x): {}",
        r.worst_hop,
        r.worst_hop_p99_us,
        r.bare_hop_p99_us,
        show_ratio(r.hop_p99_ratio),
        verdict(r.hop_goal_met)
    );
    println!(
        "sensor-to-actuator goal: p99 {:.1} us vs 3 x {:.1} + compute {:.1} = {:.1} us ({}): {}",
        r.sensor_to_actuator_p99_us,
        r.bare_hop_p99_us,
        r.pipeline_compute_p99_us,
        r.sensor_to_actuator_budget_us,
        show_ratio(r.sensor_to_actuator_budget_ratio),
        verdict(r.sensor_to_actuator_goal_met)
    );
    println!(
        "monitor: {:.2} % of a CPU, {} timing messages missed; bare hop: {} messages missed",
        r.monitor_cpu_percent, r.monitor_timing_messages_missed, r.bare_hop_missed
    );
}

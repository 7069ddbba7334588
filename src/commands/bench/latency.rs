//! `dodger bench latency`: a bare iceoryx2 hop and our service set under
//! the same load, in alternating rounds (A B B A ...), with the same
//! scheduling policy, priority, pinning and scan payload.
//!
//! (A) The bare hop, with the background of our set stood in for by bare
//! tickers: this process's sender thread ticks at the sim lidar's physics
//! rate (200 Hz for the built-in scenarios) and on every scan-period's
//! tick loans a `LaserScan`, writes the publish time into its header,
//! sends it and notifies an event service; a second process ([`super::peer`],
//! the `dodger` binary itself, standing for the tracker) sleeps on the
//! `Listener`, receives and records receive minus publish time. Two more
//! processes ([`ticker`]) only wake and sleep again on absolute deadlines:
//! one at the actuator's rate with the stages' policy, priority and
//! pinning, one at the monitor's drain rate on the normal scheduler and
//! every CPU, as the monitor runs. Nothing of our runtime is involved but
//! the clock and the bench's iceoryx2 prefix. The tickers do no work when
//! they wake: the baseline gets our set's wake-up pattern, not its CPU time
//! (the physics, the ray cast, the odometry), which is ours to pay.
//!
//! (B) Ours: the real set (`services::launcher::launch` with the monitor,
//! as `dodger run` starts it) on the sim driver for the round's scans; the
//! hop, sensor-to-actuator and cycle rows come from the monitor's final
//! report, whose whole histograms are pooled over the rounds.
//!
//! The pipeline's compute time is the tracker's cycle-run p99 plus the fuzzy
//! controller's: each stage's cycle run is the time from taking its input
//! off the topic to its output's publish stamp (odometry intake, the
//! algorithm, the loan); the send and the notify are in the next hop, which
//! is measured from that stamp. So the two add up to the sensor-to-actuator
//! time that is not spent in hops, except the lidar's own share (its
//! wake-up and the ray cast before the scan is published), which is shown
//! apart.

mod bare;
mod ours;
mod report;

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;
use lidar_driver_sim::Scenario;
use monitor::{Measure, Report};
use runtime::ipc::{
    cleanup_dead_nodes, iceoryx2_config, live_nodes, remove_global_segment_if_unused,
};
use runtime::{logging, waiter};

pub use bare::{sleep_until, ticker};

use super::{LatencyArgs, Machine, Percentiles, fifo_permitted, histogram_ns, pool_buckets, ratio};
use bare::bare_hop;
use ours::{our_config, our_set, patrol};
use report::{Background, LatencyReport, Named, RoundSummary, StageRealtime, print_table};

/// The bench's shared-memory prefix: its own, so a running robot (prefix
/// `dodger`) is never touched; fixed, so a killed bench's leftovers are
/// cleaned up by the next one.
pub const PREFIX: &str = "dodger-bench";

/// Goal: our slowest hop's p99 at most this many times the bare hop's.
pub const HOP_P99_RATIO_GOAL: f64 = 1.25;
/// Goal: sensor-to-actuator p99 at most this many bare hops plus the
/// pipeline's compute time.
pub const SENSOR_TO_ACTUATOR_HOPS: f64 = 3.0;

/// Our three hops, in pipeline order.
pub const HOPS: [&str; 3] = [
    "lidar->tracker",
    "tracker->fuzzy-controller",
    "fuzzy-controller->actuator",
];

/// Our four stages, in pipeline order.
const STAGES: [&str; 4] = ["lidar", "tracker", "fuzzy-controller", "actuator"];

/// Whether round `k` (from 0) of an alternating run is a bare one: A B B A
/// A B B A ..., so a drift in the machine's load hits both alike.
pub fn bare_round(k: u32) -> bool {
    matches!(k % 4, 0 | 3)
}

/// How many of `samples` round `k` of `rounds` takes (the rounds of each
/// kind share the samples; the first ones take the remainder).
pub fn round_samples(samples: u64, rounds: u32, k: u32) -> u64 {
    let of_kind = u64::from(
        (0..rounds)
            .filter(|&j| bare_round(j) == bare_round(k))
            .count() as u32,
    );
    let index = u64::from((0..k).filter(|&j| bare_round(j) == bare_round(k)).count() as u32);
    samples / of_kind + u64::from(index < samples % of_kind)
}

/// Histograms pooled over rounds.
#[derive(Default)]
struct Pool {
    bare: Option<Histogram<u64>>,
    rows: BTreeMap<(String, Measure), Histogram<u64>>,
}

impl Pool {
    fn add_report(&mut self, report: &Report) {
        for row in &report.rows {
            let h = self
                .rows
                .entry((row.name.clone(), row.measure))
                .or_insert_with(histogram_ns);
            pool_buckets(h, &row.buckets_ns);
        }
    }

    fn row(&self, name: &str, measure: Measure) -> Percentiles {
        self.rows
            .get(&(name.to_string(), measure))
            .map(Percentiles::of_ns)
            .unwrap_or_default()
    }
}

/// Runs both measurements, alternating, and prints them.
pub fn run(args: &LatencyArgs) -> Result<()> {
    if args.samples == 0 {
        bail!("--samples must be at least 1");
    }
    if args.rounds < 2 {
        bail!("--rounds must be at least 2 (one of each kind)");
    }
    if u64::from(args.rounds) > args.samples {
        bail!("--rounds must be at most --samples");
    }
    let scenario = Scenario::load(&args.scenario)?;
    let scan_rate_hz = scenario.lidar.rate_hz;
    let rate_hz = args.rate_hz.unwrap_or(scan_rate_hz);
    if !(rate_hz > 0.0 && rate_hz <= 100_000.0) {
        bail!("--rate-hz must be above 0 and at most 100000");
    }
    let tick_hz = (1.0 / scenario.physics_dt_s).max(rate_hz);
    let machine = Machine::here();
    let iox = iceoryx2_config(PREFIX)?;
    cleanup_dead_nodes(&iox);
    if live_nodes(&iox) > 0 {
        bail!("another `dodger bench latency` is running (prefix `{PREFIX}` has live nodes)");
    }
    let work = tempdir()?;
    // The configuration names the scenario file, which must exist when it
    // is checked; each round of ours rewrites it for its own scans.
    let scenario_file = work.path.join("scenario.toml");
    let whole = patrol(scenario.clone(), &args.scenario, args.samples);
    std::fs::write(&scenario_file, toml::to_string(&whole)?)
        .with_context(|| format!("cannot write {}", scenario_file.display()))?;
    let config = our_config(args, &work.path)?;
    let rt = &config.realtime;
    let stages = [
        ("lidar", &rt.lidar),
        ("tracker", &rt.tracker),
        ("fuzzy-controller", &rt.fuzzy_controller),
        ("actuator", &rt.actuator),
    ];
    let realtime: Vec<StageRealtime> = stages
        .iter()
        .map(|(stage, c)| StageRealtime {
            stage: stage.to_string(),
            fifo_priority: c.fifo_priority,
            cpus: c.cpus.clone(),
        })
        .collect();
    let mut sched_fifo = true;
    for (stage, c) in &stages {
        if let Some(p) = c.fifo_priority
            && !fifo_permitted(p)
        {
            eprintln!(
                "dodger bench: SCHED_FIFO {p} ({stage}) is not permitted here: that stage and \
                 its bare stand-in run on the normal scheduler"
            );
            sched_fifo = false;
        }
    }
    let sender = (rt.lidar.fifo_priority, rt.lidar.cpus.clone());
    let peer = (rt.tracker.fifo_priority, rt.tracker.cpus.clone());
    let background = vec![
        Background {
            stands_for: "actuator".into(),
            rate_hz: config.actuator.rate_hz,
            fifo_priority: rt.actuator.fifo_priority,
            cpus: rt.actuator.cpus.clone(),
        },
        Background {
            stands_for: "monitor".into(),
            rate_hz: 1e9 / monitor::DRAIN_PERIOD_NS as f64,
            fifo_priority: None,
            cpus: Vec::new(),
        },
    ];

    waiter::block_termination_signals()?;
    let _log = logging::init(super::super::log_level());
    let mut pool = Pool::default();
    let mut rounds = Vec::new();
    let (mut bare_sent, mut bare_missed, mut bare_setup_fifo) = (0, 0, true);
    let (mut monitor_cpu, mut monitor_missed) = (0.0, 0);
    let mut last_run = None;
    for k in 0..args.rounds {
        let n = round_samples(args.samples, args.rounds, k);
        let load = Machine::here().load_average_1min;
        if bare_round(k) {
            if !args.json {
                eprintln!(
                    "round {}/{}: bare hop, {n} messages of {} B at {rate_hz} Hz (ticks at \
                     {tick_hz} Hz) beside tickers at {} Hz (load {load:.2}) ...",
                    k + 1,
                    args.rounds,
                    args.payload.size_bytes(),
                    background
                        .iter()
                        .map(|b| b.rate_hz.to_string())
                        .collect::<Vec<_>>()
                        .join(" and "),
                );
            }
            let round = bare_hop(args, &sender, &peer, n, (rate_hz, tick_hz), &background)?;
            cleanup_dead_nodes(&iox);
            let mut h = histogram_ns();
            pool_buckets(&mut h, &round.peer.buckets_ns);
            let p = Percentiles::of_ns(&h);
            rounds.push(RoundSummary {
                kind: "bare",
                load_average_1min: load,
                hop_p50_us: p.p50_us,
                hop_p99_us: p.p99_us,
                worst_hop: String::new(),
            });
            bare_sent += round.sent;
            bare_missed += round.peer.missed;
            bare_setup_fifo &= (round.sender.fifo || sender.0.is_none())
                && (round.peer.setup.fifo || peer.0.is_none());
            match &mut pool.bare {
                Some(all) => {
                    let _ = all.add(&h);
                }
                None => pool.bare = Some(h),
            }
        } else {
            if !args.json {
                eprintln!(
                    "round {}/{}: our set, {n} scans of {} at {scan_rate_hz} Hz (load {load:.2}) ...",
                    k + 1,
                    args.rounds,
                    scenario.name
                );
            }
            let (run, report) = our_set(args, &config, &scenario, n, &work.path)?;
            let mut one = Pool::default();
            one.add_report(&report);
            let worst = HOPS
                .iter()
                .map(|h| (*h, one.row(h, Measure::HopLatency)))
                .max_by(|a, b| a.1.p99_us.total_cmp(&b.1.p99_us))
                .unwrap_or(("", Percentiles::default()));
            rounds.push(RoundSummary {
                kind: "ours",
                load_average_1min: load,
                hop_p50_us: worst.1.p50_us,
                hop_p99_us: worst.1.p99_us,
                worst_hop: worst.0.to_string(),
            });
            pool.add_report(&report);
            monitor_cpu += report.monitor_cpu_percent;
            monitor_missed += report
                .counters
                .values()
                .map(|c| c.timing_messages_missed)
                .sum::<u64>();
            last_run = Some(run);
        }
    }
    let _ = remove_global_segment_if_unused(PREFIX);
    let ours_rounds = rounds.iter().filter(|r| r.kind == "ours").count().max(1);
    let bare_p = pool
        .bare
        .as_ref()
        .map(Percentiles::of_ns)
        .unwrap_or_default();
    let hops: Vec<Named> = HOPS
        .iter()
        .map(|n| Named {
            name: n.to_string(),
            figures: pool.row(n, Measure::HopLatency),
        })
        .collect();
    let stages = |measure| -> Vec<Named> {
        STAGES
            .iter()
            .map(|n| Named {
                name: n.to_string(),
                figures: pool.row(n, measure),
            })
            .collect()
    };
    let (worst_hop, worst) = hops
        .iter()
        .max_by(|a, b| a.figures.p99_us.total_cmp(&b.figures.p99_us))
        .map(|h| (h.name.clone(), h.figures))
        .unwrap_or_default();
    let s2a = pool.row("actuator", Measure::SensorToActuator);
    let compute = pool.row("tracker", Measure::CycleRun).p99_us
        + pool.row("fuzzy-controller", Measure::CycleRun).p99_us;
    let budget = budget_us(bare_p.p99_us, compute);
    let hop_p99_ratio = ratio(worst.p99_us, bare_p.p99_us);
    let s2a_ratio = ratio(s2a.p99_us, budget);
    let report = LatencyReport {
        machine,
        payload: args.payload,
        payload_bytes: args.payload.size_bytes(),
        rate_hz,
        tick_hz,
        scan_rate_hz,
        background,
        realtime,
        sched_fifo: sched_fifo && bare_setup_fifo,
        rounds,
        bare_hop: bare_p,
        bare_hop_missed: bare_missed + bare_sent.saturating_sub(bare_p.count),
        hops,
        sensor_to_actuator: s2a,
        cycle_run: stages(Measure::CycleRun),
        wake_lateness: stages(Measure::WakeLateness),
        bare_hop_p99_us: bare_p.p99_us,
        worst_hop,
        worst_hop_p99_us: worst.p99_us,
        hop_p99_ratio,
        hop_p50_ratio: ratio(worst.p50_us, bare_p.p50_us),
        sensor_to_actuator_p99_us: s2a.p99_us,
        pipeline_compute_p99_us: compute,
        sensor_to_actuator_budget_us: budget,
        sensor_to_actuator_budget_ratio: s2a_ratio,
        hop_goal_met: hop_p99_ratio.is_some_and(|r| r <= HOP_P99_RATIO_GOAL),
        sensor_to_actuator_goal_met: s2a_ratio.is_some_and(|r| r <= 1.0),
        monitor_cpu_percent: monitor_cpu / ours_rounds as f64,
        monitor_timing_messages_missed: monitor_missed,
        run: last_run.context("no round of our set ran")?,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&report);
    }
    Ok(())
}

/// The sensor-to-actuator budget: three bare hops plus the compute, µs.
pub fn budget_us(bare_hop_p99_us: f64, pipeline_compute_p99_us: f64) -> f64 {
    SENSOR_TO_ACTUATOR_HOPS * bare_hop_p99_us + pipeline_compute_p99_us
}

fn join(cpus: &[usize]) -> String {
    cpus.iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

/// A private directory removed when dropped.
struct TempDir {
    path: PathBuf,
}

fn tempdir() -> Result<TempDir> {
    let path = std::env::temp_dir().join(format!("dodger-bench-{}", std::process::id()));
    std::fs::create_dir_all(&path).with_context(|| format!("cannot create {}", path.display()))?;
    Ok(TempDir { path })
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_alternate_abba_and_share_the_samples() {
        let kinds: Vec<bool> = (0..8).map(bare_round).collect();
        assert_eq!(kinds, [true, false, false, true, true, false, false, true]);
        // 1001 samples over 4 rounds: each kind gets all of them.
        let bare: u64 = (0..4)
            .filter(|&k| bare_round(k))
            .map(|k| round_samples(1001, 4, k))
            .sum();
        let ours: u64 = (0..4)
            .filter(|&k| !bare_round(k))
            .map(|k| round_samples(1001, 4, k))
            .sum();
        assert_eq!((bare, ours), (1001, 1001));
        assert_eq!(round_samples(1001, 4, 0), 501);
        assert_eq!(round_samples(1001, 4, 3), 500);
        // Three rounds: A B B, the bare hop takes all its samples at once.
        assert_eq!(round_samples(10, 3, 0), 10);
        assert_eq!(round_samples(10, 3, 1) + round_samples(10, 3, 2), 10);
    }

    #[test]
    fn the_budget_is_three_bare_hops_plus_the_compute() {
        assert_eq!(budget_us(20.0, 35.0), 95.0);
    }
}

//! `dodger bench jitter`: our fixed-rate loop's wake-up lateness against
//! cyclictest's, same policy, priority and interval, in one run.
//!
//! Our loop is the lidar's: a [`Ticker`] watched by a [`Waiter`], woken by
//! epoll, the tick taken, the cycle begun with [`CycleStats::begin`], on a
//! thread set up by our runtime's [`realtime::apply`] (SCHED_FIFO, locked
//! memory). Its lateness is measured against the tick it was waiting for
//! (when ticks were skipped, the earliest one), as cyclictest measures
//! against its `next`.
//!
//! The baseline is `cyclictest -m -p P -i I -l L -h H -q`, its histogram
//! read from its output; without cyclictest, a bare `clock_nanosleep`
//! (`TIMER_ABSTIME`) loop on a thread with the same scheduling. The two
//! run back to back, not at once: at the same rate and on two CPUs, two
//! loops running together would wake at a fixed phase to each other and
//! could delay each other on every cycle. To keep a changing machine load
//! (this machine is shared) from favouring one of them, the time is split
//! into rounds and the order alternates (baseline first, then ours, then
//! ours first, ...); the histograms add up over the rounds.
//!
//! Both are compared in whole microseconds, the resolution cyclictest
//! reports (it truncates each latency to µs): our lateness goes into the
//! same 1 µs histogram as well as an HDR one (ns). The power-management
//! latency request (`/dev/cpu_dma_latency`), which cyclictest sets to 0 µs
//! while it runs, is held at 0 µs for the whole bench, so both loops see
//! the same idle policy.

mod baseline;
mod histogram;
mod measure;
mod report;

use std::io::Write as _;
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{Result, bail};
use nix::sys::mman::{MlockAllFlags, mlockall};

use super::{
    ChildGuard, JitterArgs, Machine, Percentiles, fifo_permitted, install_tools, installed, ratio,
};
use baseline::{Baseline, cyclictest, nanosleep_loop};
use measure::{Measured, our_loop};
use report::{JitterReport, print_table};

/// Goal: our loop's p99 lateness at most this many times the baseline's.
pub const P99_RATIO_GOAL: f64 = 1.2;

/// Runs both loops in alternating rounds and prints the comparison.
pub fn run(args: &JitterArgs) -> Result<()> {
    if !(args.rate_hz > 0.0 && args.rate_hz <= 100_000.0) {
        bail!("--rate-hz must be above 0 and at most 100000");
    }
    if args.seconds.is_nan() || args.seconds <= 0.0 || args.rounds == 0 {
        bail!("--seconds must be above 0 and --rounds at least 1");
    }
    let machine = Machine::here();
    let interval_us = (1e6 / args.rate_hz).round() as u64;
    let period_ns = interval_us * 1000;
    let loops_per_round =
        ((args.seconds * 1e6 / interval_us as f64) / f64::from(args.rounds)).round() as u64;
    let loops_per_round = loops_per_round.max(1);
    let priority = match args.priority {
        0 => None,
        p if fifo_permitted(p) => Some(p),
        p => {
            eprintln!(
                "dodger bench: SCHED_FIFO {p} is not permitted here: both loops run on the \
                 normal scheduler"
            );
            None
        }
    };
    let baseline = if args.no_cyclictest {
        Baseline::ClockNanosleep
    } else if installed("cyclictest") {
        Baseline::Cyclictest
    } else {
        eprintln!(
            "dodger bench: cyclictest is not installed (package rt-tests; \
             scripts/install-bench-tools.sh installs it): the baseline is a bare \
             clock_nanosleep loop"
        );
        Baseline::ClockNanosleep
    };
    let loops_run = if args.diagnose { 3.0 } else { 2.0 };
    let rounds_s =
        loops_per_round as f64 * f64::from(args.rounds) * loops_run * interval_us as f64 * 1e-6;
    let _stress = if args.load {
        Some(start_load(machine.cpus, rounds_s)?)
    } else {
        None
    };
    let pm_qos = hold_pm_qos_zero();
    // cyclictest -m locks its memory: so does this process, for both loops.
    let _ = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE);

    let mut ours = Measured::new();
    let mut base = Measured::new();
    let mut sleeping = Measured::new();
    let mut kinds = vec![Kind::Baseline, Kind::Ours];
    if args.diagnose {
        kinds.push(Kind::OursSleeping);
    }
    for round in 0..args.rounds {
        // ABBA...: the order flips every round.
        if round > 0 {
            kinds.reverse();
        }
        for &kind in &kinds {
            if !args.json {
                eprintln!(
                    "round {}/{}: {} for {loops_per_round} wake-ups ...",
                    round + 1,
                    args.rounds,
                    match kind {
                        Kind::Baseline => baseline.name(),
                        Kind::Ours => "our loop",
                        Kind::OursSleeping => "our ticker, sleeping",
                    },
                );
            }
            match kind {
                Kind::Ours => ours.add(&our_loop(period_ns, loops_per_round, priority, false)?)?,
                Kind::OursSleeping => {
                    sleeping.add(&our_loop(period_ns, loops_per_round, priority, true)?)?;
                }
                Kind::Baseline if baseline == Baseline::Cyclictest => {
                    base.us
                        .merge(&cyclictest(priority, interval_us, loops_per_round)?);
                }
                Kind::Baseline => {
                    base.add(&nanosleep_loop(period_ns, loops_per_round, priority)?)?
                }
            }
        }
    }
    drop(pm_qos);

    let baseline_p99 = base.us.percentiles().p99_us;
    let loop_p99 = ours.us.percentiles().p99_us;
    let p99_ratio = ratio(loop_p99, baseline_p99);
    let measured_here = baseline == Baseline::ClockNanosleep;
    let report = JitterReport {
        machine,
        baseline,
        rate_hz: args.rate_hz,
        interval_us,
        seconds: loops_per_round as f64 * f64::from(args.rounds) * interval_us as f64 * 1e-6,
        rounds: args.rounds,
        load: args.load,
        policy: if priority.is_some() {
            "SCHED_FIFO"
        } else {
            "SCHED_OTHER"
        },
        priority: priority.unwrap_or(0),
        sched_fifo: priority.is_some() && ours.fifo,
        pm_qos_zero: pm_qos_held(),
        baseline_p99_us: baseline_p99,
        loop_p99_us: loop_p99,
        p99_ratio,
        goal_met: p99_ratio.is_some_and(|r| r <= P99_RATIO_GOAL),
        baseline_lateness: base.figures(measured_here),
        loop_lateness: ours.figures(true),
        loop_woken: Some(Percentiles::of_ns(&ours.woken)).filter(|_| args.diagnose),
        ticker_sleeping: args.diagnose.then(|| sleeping.figures(true)),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&report);
    }
    Ok(())
}

/// The loops of a round.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Baseline,
    Ours,
    OursSleeping,
}

/// Starts `stress-ng --cpu N` for `seconds` (plus a margin), installing it
/// first if it is missing; it is stopped when the guard is dropped.
fn start_load(cpus: usize, seconds: f64) -> Result<ChildGuard> {
    let available = installed("stress-ng") || (install_tools() && installed("stress-ng"));
    if !available {
        bail!("--load needs stress-ng: run scripts/install-bench-tools.sh");
    }
    let timeout_s = (seconds + 30.0).ceil() as u64;
    let mut command = Command::new("stress-ng");
    command
        .args([
            "--cpu",
            &cpus.to_string(),
            "--timeout",
            &format!("{timeout_s}s"),
            "-q",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let stress = ChildGuard::spawn("stress-ng", &mut command)?;
    // Let its workers start and spread over the cores.
    std::thread::sleep(Duration::from_secs(1));
    Ok(stress)
}

/// Holds the PM QoS CPU latency request at 0 µs while the file is open
/// (root only); `None` if not permitted.
fn hold_pm_qos_zero() -> Option<std::fs::File> {
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .ok()?;
    file.write_all(&0i32.to_ne_bytes()).ok()?;
    PM_QOS_HELD.store(true, std::sync::atomic::Ordering::Relaxed);
    Some(file)
}

static PM_QOS_HELD: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn pm_qos_held() -> bool {
    PM_QOS_HELD.load(std::sync::atomic::Ordering::Relaxed)
}

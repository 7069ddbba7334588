//! `dodger run` and `dodger up`: the whole service set as separate
//! processes, started, supervised and stopped by the launcher.

use std::path::PathBuf;

use anyhow::{Context, Result};
use monitor::{Measure, Report, report_file};
use runtime::{logging, waiter};
use services::config::{DriverKind, ServiceConfig, load};
use services::launcher::{LaunchOptions, RunMode, RunSummary, launch};
use services::plan::RunPlan;
use services::process::ServiceProgram;

use super::InputError;
use crate::cli::{DriverArg, PlanArgs, RunArgs, SetArgs};

/// Runs one episode and prints its outcome and latencies.
pub fn run(args: &RunArgs) -> Result<()> {
    let mode = RunMode::Episode {
        duration_s: args.duration,
    };
    let (summary, report) = start(&args.set, mode)?;
    print_summary(&summary, report.as_ref());
    if let Some(path) = &args.summary_json {
        let json = serde_json::json!({ "run": summary, "latency": report });
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Runs the set until SIGINT or SIGTERM.
pub fn up(args: &SetArgs) -> Result<()> {
    let (summary, report) = start(args, RunMode::UntilSignal)?;
    print_summary(&summary, report.as_ref());
    Ok(())
}

/// `dodger plan`: the run plan of `args.set`, written to `args.out` or
/// printed.
pub fn plan(args: &PlanArgs) -> Result<()> {
    let plan = RunPlan::resolve(set_config(&args.set)?)?;
    match &args.out {
        Some(path) => {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            plan.write(path)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        None => println!("{}", serde_json::to_string_pretty(&plan)?),
    }
    Ok(())
}

/// The configuration `args` ask for.
pub fn set_config(args: &SetArgs) -> Result<ServiceConfig> {
    let mut settings = args.settings.clone();
    let quote = |p: &PathBuf| format!("{:?}", p.display().to_string());
    if let Some(scenario) = &args.scenario {
        settings.push(format!("lidar.scenario={}", quote(scenario)));
    }
    match args.driver {
        Some(DriverArg::Sim) => settings.push("lidar.driver=\"sim\"".into()),
        Some(DriverArg::Replay) => {
            settings.push("lidar.driver=\"replay\"".into());
            settings.push("actuator.backend=\"none\"".into());
        }
        None => {}
    }
    if let Some(log) = &args.log {
        settings.push(format!("lidar.log={}", quote(log)));
    }
    if let Some(speed) = args.speed {
        settings.push(format!("lidar.speed={speed}"));
    }
    if let Some(prefix) = &args.prefix {
        settings.push(format!("prefix={prefix:?}"));
    }
    Ok(load(args.config.as_deref(), &settings)?)
}

fn start(args: &SetArgs, mode: RunMode) -> Result<(RunSummary, Option<Report>)> {
    waiter::block_termination_signals()?;
    let _log = logging::init(super::log_level());
    let mut config = set_config(args)?;
    if check_recording(&config)? == Some(0) {
        // A recording without odometry is a sensor at rest.
        config.lidar.odometry = services::config::OdometrySource::None;
    }
    if config.lidar.odometry == services::config::OdometrySource::None {
        println!("no odometry: tracking as a sensor at rest");
    }
    let program = ServiceProgram::beside(
        &std::env::current_exe().context("cannot find the dodger executable")?,
    );
    // The monitor writes its report here (a temporary folder unless one is
    // configured); the summary reads it at the end.
    let keep_report = config.monitor.report_dir.is_some();
    let report_dir = config
        .monitor
        .report_dir
        .get_or_insert_with(|| {
            std::env::temp_dir().join(format!("dodger-report-{}", std::process::id()))
        })
        .clone();
    let mut companions = Vec::new();
    if config.launcher.monitor && !args.no_monitor {
        companions.push("monitor".to_string());
    }
    if config.bridge.enabled {
        companions.push("bridge".to_string());
    }
    let options = LaunchOptions {
        plan: RunPlan::resolve(config)?,
        program,
        mode,
        timeline: args.timeline.clone(),
        companions,
    };
    let summary = launch(&options)?;
    let report = Report::read(&report_file(&report_dir)).ok();
    match (keep_report, &report) {
        (true, Some(report)) => super::service::draw_report(report, &report_dir)?,
        (true, None) => {}
        (false, _) => {
            let _ = std::fs::remove_dir_all(&report_dir);
        }
    }
    Ok((summary, report))
}

/// A replay's recording is read once before anything starts, so that a
/// missing, empty or unreadable file is an error (exit status 2) naming it,
/// not a set whose lidar fails until the time limit.
/// Returns the recording's odometry sample count, `None` for no replay.
fn check_recording(config: &ServiceConfig) -> Result<Option<usize>> {
    if config.lidar.driver != DriverKind::Replay {
        return Ok(None);
    }
    let Some(path) = config.lidar.log.as_deref() else {
        return Err(InputError(
            "the replay driver needs a recording: --log F (or lidar.log in dodger.toml)".into(),
        )
        .into());
    };
    let recording =
        services::replay::Recording::open(path).map_err(|e| InputError(e.to_string()))?;
    Ok(Some(recording.summary().odometry_samples))
}

fn print_summary(summary: &RunSummary, report: Option<&Report>) {
    println!(
        "dodger run: {} driver, ended by {} after {:.1} s",
        summary.driver, summary.ended_by, summary.wall_time_s
    );
    if let Some(sim) = &summary.sim {
        match sim.time_to_goal_s {
            Some(t) => println!("goal                reached after {t:.2} s"),
            None => println!(
                "goal                not reached ({:.1} s simulated)",
                sim.sim_time_s
            ),
        }
        println!(
            "collisions          {} ({} while the robot moved)",
            sim.collisions, sim.robot_fault_collisions
        );
        super::sim::print_motion(sim);
    }
    println!(
        "tracks              {} ({} moving; {} of {} lists had a moving track)",
        summary.tracks,
        summary.moving_tracks,
        summary.lists_with_moving_tracks,
        summary.obstacle_lists
    );
    if !summary.restarts.is_empty() {
        println!("restarts            {:?}", summary.restarts);
    }
    let Some(report) = report else {
        println!("latency             (no monitor report)");
        return;
    };
    println!("latency (us)        count      p50      p99    p99.9      max");
    for (name, measure) in [
        ("lidar->tracker", Measure::HopLatency),
        ("tracker->fuzzy-controller", Measure::HopLatency),
        ("fuzzy-controller->actuator", Measure::HopLatency),
        ("actuator", Measure::SensorToActuator),
    ] {
        if let Some(r) = report.row(name, measure) {
            let label = if measure == Measure::SensorToActuator {
                "sensor-to-actuator"
            } else {
                name
            };
            println!(
                "  {label:<26} {:>7} {:>8.1} {:>8.1} {:>8.1} {:>8.1}",
                r.count, r.p50_us, r.p99_us, r.p999_us, r.max_us
            );
        }
    }
}

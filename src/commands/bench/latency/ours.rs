//! (B) Ours: the real set through the launcher, with the monitor, on a
//! patrol of the scenario that lasts the round's scans.

use std::path::Path;

use anyhow::{Context, Result};
use lidar_driver_sim::Scenario;
use monitor::{Report, report_file};
use services::config::{Layers, ServiceConfig};
use services::launcher::{LaunchOptions, RunMode, RunSummary, launch};
use services::plan::RunPlan;
use services::process::ServiceProgram;

use super::super::LatencyArgs;
use super::{PREFIX, join};

/// Our set's configuration: the built-in defaults (or `--config`'s file)
/// with the sim driver, the monitor, and the bench's priority and pinning
/// for the four stages when given.
pub fn our_config(args: &LatencyArgs, work: &Path) -> Result<ServiceConfig> {
    let scenario_file = work.join("scenario.toml");
    let report_dir = work.join("report");
    let quote = |p: &Path| format!("{:?}", p.display().to_string());
    let mut settings = vec![
        format!("prefix={PREFIX:?}"),
        "lidar.driver=\"sim\"".to_string(),
        "actuator.backend=\"sim\"".to_string(),
        format!("lidar.scenario={}", quote(&scenario_file)),
        "launcher.monitor=true".to_string(),
        format!("monitor.report_dir={}", quote(&report_dir)),
    ];
    for stage in ["lidar", "tracker", "fuzzy_controller", "actuator"] {
        if let Some(p) = args.fifo_priority {
            settings.push(format!("realtime.{stage}.fifo_priority={p}"));
        }
        if !args.cpus.is_empty() {
            settings.push(format!("realtime.{stage}.cpus=[{}]", join(&args.cpus)));
        }
    }
    // Built-in defaults, `--config`'s file and these flags only: a
    // dodger.toml in the working directory or /etc must not change what is
    // compared with the bare hop unless asked for.
    let mut layers = Layers::new();
    if let Some(file) = &args.config {
        layers = layers.file(file)?;
    }
    Ok(layers.flags(settings.iter().map(String::as_str))?.build()?)
}

/// (B): one round of our set through the launcher, with the monitor, for
/// `scans` scans.
pub fn our_set(
    args: &LatencyArgs,
    config: &ServiceConfig,
    scenario: &Scenario,
    scans: u64,
    work: &Path,
) -> Result<(RunSummary, Report)> {
    let scenario_file = work.join("scenario.toml");
    let report_dir = work.join("report");
    let _ = std::fs::remove_dir_all(&report_dir);
    let scenario = patrol(scenario.clone(), &args.scenario, scans);
    let sim_s = scenario.duration_s;
    std::fs::write(&scenario_file, toml::to_string(&scenario)?)
        .with_context(|| format!("cannot write {}", scenario_file.display()))?;
    let mut config = config.clone();
    config.monitor.report_dir = Some(report_dir.clone());
    let options = LaunchOptions {
        plan: RunPlan::resolve(config)?,
        program: ServiceProgram::beside(&std::env::current_exe().context("cannot find dodger")?),
        // The sim ends the episode after `sim_s`; the limit only guards
        // against a set that never gets going.
        mode: RunMode::Episode {
            duration_s: Some(sim_s + 30.0),
        },
        timeline: None,
        companions: vec!["monitor".to_string()],
    };
    let run = launch(&options)?;
    let report = Report::read(&report_file(&report_dir))
        .context("the monitor wrote no report of our set's run")?;
    Ok((run, report))
}

/// How far from the start the patrol's unreachable goal lies, m (each axis).
const GOAL_AWAY_M: f64 = 1000.0;

/// `scenario` made to run for `scans` scans: its time limit set to that,
/// and its path driven there and back again and again, more legs than the
/// robot can drive in that time, then a goal far away, so reaching the
/// goal does not end the run early (the robot keeps meeting the obstacles,
/// so the stages keep doing their usual work). A relative rule-base path
/// is made absolute, as the copy lives elsewhere.
pub fn patrol(mut scenario: Scenario, file: &Path, scans: u64) -> Scenario {
    let period_s = 1.0 / scenario.lidar.rate_hz;
    // Scans are taken at t = 0, T, 2T, ...; the run ends when sim time
    // reaches the limit, after the scan taken at the limit.
    scenario.duration_s = (scans.saturating_sub(1)) as f64 * period_s + 0.5 * period_s;
    let start = [scenario.robot.start[0], scenario.robot.start[1]];
    let outward = scenario.robot.path.clone();
    let mut back: Vec<[f64; 2]> = outward.iter().rev().skip(1).copied().collect();
    back.push(start);
    let leg_m: f64 = std::iter::once(start)
        .chain(outward.iter().copied())
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    // Enough legs to last at full speed; the robot is slower, so it never
    // runs out of path.
    let legs = if leg_m > 0.0 {
        (scenario.duration_s * scenario.robot.max_wheel_speed_m_s / leg_m).ceil() as usize + 1
    } else {
        1
    };
    let mut path = Vec::new();
    for leg in 0..legs {
        path.extend(if leg % 2 == 0 { &outward } else { &back });
    }
    // The goal is the last waypoint, reached whenever the robot comes near
    // it: put it where the robot never gets within the run.
    path.push([start[0] - GOAL_AWAY_M, start[1] - GOAL_AWAY_M]);
    scenario.robot.path = path;
    if let Some(rules) = &scenario.controller.fuzzy.rules
        && rules.is_relative()
    {
        let base = file.parent().unwrap_or(Path::new("."));
        scenario.controller.fuzzy.rules = Some(base.join(rules));
    }
    scenario
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario() -> Scenario {
        let noisy = lidar_driver_sim::scenario::EMPTY_WORLD
            .replace("noise_std_m = 0.0", "noise_std_m = 0.01");
        Scenario::parse(&noisy, "test").unwrap()
    }

    #[test]
    fn a_patrol_runs_for_the_scans_asked_and_goes_there_and_back() {
        let s = patrol(scenario(), Path::new("scenarios/x.toml"), 1000);
        // Scans at 0, 50 ms, ..., 49.95 s: 1000 of them, the run ends at 49.975 s.
        assert!((s.duration_s - 49.975).abs() < 1e-9, "{}", s.duration_s);
        assert_eq!(&s.robot.path[..3], &[[6.0, 0.0], [0.0, 0.0], [6.0, 0.0]]);
        // 50 s at 1 m/s over 6 m legs: at least 9 legs, then the far goal.
        assert!(s.robot.path.len() >= 10, "{}", s.robot.path.len());
        assert_eq!(s.robot.path.last(), Some(&[-1000.0, -1000.0]));
    }
}

//! `dodger service NAME`: one process of the set, the same code as the
//! lean `dodger-service NAME` the launcher and the systemd units start.

use anyhow::Result;
use runtime::{logging, waiter};
use services::process::PlanSource;

use crate::cli::{MonitorArgs, ServiceArgs};

/// Runs the named process until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let source = match &args.plan {
        Some(plan) => PlanSource::Plan(plan.clone()),
        None => PlanSource::Config {
            file: args.config.clone(),
            settings: args.settings.clone(),
        },
    };
    services::process::run(&args.name, &source)?;
    Ok(())
}

/// Draws the report's figures into `dir`: `latency.svg`, `lateness.svg`.
pub fn draw_report(report: &monitor::Report, dir: &std::path::Path) -> Result<()> {
    use crate::plot::{self, report::LatencyFigure, report::LatenessFigure};
    plot::render(
        &dir.join("latency.svg"),
        (1000, 650),
        &LatencyFigure::new(report),
    )?;
    plot::render(
        &dir.join("lateness.svg"),
        (1000, 650),
        &LatenessFigure::new(report),
    )?;
    Ok(())
}

/// `dodger monitor`: the monitor in the foreground, attached to a running set.
pub fn monitor(args: &MonitorArgs) -> Result<()> {
    waiter::block_termination_signals()?;
    let _log = logging::init(super::log_level());
    let config = monitor::MonitorConfig {
        live: true,
        report_dir: args.report_dir.clone(),
        prometheus: args.prometheus.clone(),
    };
    let report = monitor::run(&args.prefix, &config)?;
    if let Some(dir) = &args.report_dir {
        draw_report(&report, dir)?;
    }
    println!("{}", monitor::table(&report));
    Ok(())
}

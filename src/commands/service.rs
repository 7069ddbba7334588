//! `dodger service NAME`: one process of the set, as the launcher and the
//! systemd units start it.

use anyhow::{Result, bail};
use runtime::{logging, waiter};
use services::config::{Service, load};
use services::launcher::die_with_parent;

use crate::cli::{MonitorArgs, ServiceArgs};

/// Runs the named process until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    die_with_parent();
    waiter::block_termination_signals()?;
    let log = logging::init(super::log_level());
    let config = load(args.config.as_deref(), &args.settings)?;
    let drops = log.as_ref().map(logging::LogGuard::dropped_counter);
    if args.name == "monitor" {
        let report = monitor::run(&config.prefix, &config.monitor)?;
        if let Some(dir) = &config.monitor.report_dir {
            draw_report(&report, dir)?;
        }
        return Ok(());
    }
    if args.name == "bridge" {
        services::bridge::run(&config)?;
        return Ok(());
    }
    let Some(service) = Service::from_name(&args.name) else {
        bail!(
            "unknown service `{}`: one of lidar, tracker, fuzzy-controller, actuator, monitor, bridge",
            args.name
        );
    };
    services::run_service(service, &config, drops)?;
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

//! `dodger service NAME`: one process of the set, as the launcher and the
//! systemd units start it.

use anyhow::{Result, bail};
use services::config::{Service, load};
use services::launcher::die_with_parent;
use services::runtime::{logging, waiter};

use crate::cli::ServiceArgs;

/// Runs the named process until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    die_with_parent();
    waiter::block_termination_signals()?;
    let log = logging::init(super::log_level());
    let config = load(args.config.as_deref(), &args.settings)?;
    let drops = log.as_ref().map(logging::LogGuard::dropped_counter);
    if args.name == "monitor" {
        monitor::run(&config, drops)?;
        return Ok(());
    }
    let Some(service) = Service::from_name(&args.name) else {
        bail!(
            "unknown service `{}`: one of lidar, tracker, fuzzy-controller, actuator, monitor",
            args.name
        );
    };
    services::run_service(service, &config, drops)?;
    Ok(())
}

//! The dodger service set: lidar acquisition, obstacle tracking, fuzzy
//! velocity control and wheel actuation as separate processes over iceoryx2,
//! on the `runtime` crate they share with the monitor.
//!
//! - [`config`]: `dodger.toml` and its layers, the wiring check;
//! - [`stages`]: the four processes; [`backends`]: the wheels on real
//!   motor controllers; [`drivers`]: where scans come from
//!   (sim, replay); [`replay`]: the recording readers;
//! - [`stage`]: what every stage process does around its loop.

use std::sync::Arc;
use std::sync::atomic::AtomicU64;

pub mod backends;
pub mod bridge;
pub mod config;
pub mod drivers;
pub mod inspect;
pub mod install;
pub mod launcher;
pub mod odometry_history;
pub mod offline;
pub mod plan;
pub mod process;
pub mod replay;
pub mod stage;
pub mod stages;

/// The logging queue's counter of dropped records, when logging is on.
pub type LogDrops = Option<Arc<AtomicU64>>;

/// Runs stage `service` of the run `plan` until SIGINT or SIGTERM. Call
/// [`runtime::waiter::block_termination_signals`] first.
pub fn run_service(
    service: config::Service,
    plan: &plan::RunPlan,
    log_drops: LogDrops,
) -> Result<(), stage::StageError> {
    // The span's name is what every log record of the process starts with.
    let span = match service {
        config::Service::Lidar => tracing::info_span!("lidar"),
        config::Service::Tracker => tracing::info_span!("tracker"),
        config::Service::FuzzyController => tracing::info_span!("fuzzy-controller"),
        config::Service::Actuator => tracing::info_span!("actuator"),
    };
    let _entered = span.enter();
    match service {
        config::Service::Lidar => stages::lidar::run(plan, log_drops),
        config::Service::Tracker => stages::tracker::run(plan, log_drops),
        config::Service::FuzzyController => stages::fuzzy_controller::run(plan, log_drops),
        config::Service::Actuator => stages::actuator::run(plan, log_drops),
    }
}

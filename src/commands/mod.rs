//! The subcommands of `dodger`, one module each.

// bench latency / jitter
pub mod bench;
pub mod emulate;
pub mod emulate_ros2;
mod eval;
pub mod faults;
mod fuzzy;
mod inspect;
pub mod lidar;
mod run;
mod service;
mod sim;
mod track;
mod wheels;

use std::process::ExitCode;

use anyhow::Result;
use controller::config::ConfigError;

use crate::cli::{Cli, Command};

/// Bad input from the user (a malformed file, a bad row): exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Runs the subcommand.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        None => run::run(&crate::cli::RunArgs::default()),
        Some(Command::Run(args)) => run::run(&args),
        Some(Command::Up(args)) => run::up(&args),
        Some(Command::Service(args)) => service::run(&args),
        Some(Command::Monitor(args)) => service::monitor(&args),
        Some(Command::Topics(args)) => inspect::topics(&args),
        Some(Command::Echo(args)) => inspect::echo(&args),
        Some(Command::Install(args)) => inspect::install(&args),
        Some(Command::Plan(args)) => run::plan(&args),
        Some(Command::Bench(crate::cli::BenchCommand::Faults(args))) => faults::run(&args),
        // bench latency / jitter
        Some(Command::Bench(crate::cli::BenchCommand::Latency(args))) => bench::latency(&args),
        Some(Command::Bench(crate::cli::BenchCommand::Jitter(args))) => bench::jitter(&args),
        Some(Command::Bench(crate::cli::BenchCommand::Peer(args))) => bench::peer(&args),
        Some(Command::Bench(crate::cli::BenchCommand::Ticker(args))) => bench::ticker(&args),
        Some(Command::Bench(crate::cli::BenchCommand::Memory(args))) => bench::memory::run(&args),
        Some(Command::Bench(crate::cli::BenchCommand::ScanLatency(args))) => {
            bench::scan_latency::run(&args)
        }
        Some(Command::Fuzzy(command)) => fuzzy::run(command),
        Some(Command::Sim(command)) => sim::run(command),
        Some(Command::Track(args)) => track::run(&args),
        Some(Command::Eval(crate::cli::EvalCommand::Tracking(args))) => eval::tracking(&args),
        Some(Command::Lidar(crate::cli::LidarCommand::Probe(args))) => lidar::probe(&args),
        Some(Command::Emulate(crate::cli::EmulateCommand::Lidar(args))) => emulate::lidar(&args),
        Some(Command::Wheels(crate::cli::WheelsCommand::Probe(args))) => wheels::probe(&args),
        Some(Command::Emulate(crate::cli::EmulateCommand::Wheels(args))) => wheels::emulate(&args),
        Some(Command::Emulate(crate::cli::EmulateCommand::Ros2(args))) => emulate_ros2::ros2(&args),
    }
}

pub use services::process::log_level;

/// The exit status for an error: 2 for bad input or configuration, 1 otherwise.
pub fn exit_code(error: &anyhow::Error) -> ExitCode {
    let bad_input = error.chain().any(|cause| {
        cause.is::<ConfigError>()
            || cause.is::<InputError>()
            || cause
                .downcast_ref::<services::process::ProcessError>()
                .is_some_and(services::process::ProcessError::is_bad_input)
    });
    if bad_input {
        ExitCode::from(2)
    } else {
        ExitCode::FAILURE
    }
}

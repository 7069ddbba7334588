//! `dodger-service NAME [--config F] [--set KEY=VALUE]...` (or `--plan F`,
//! the run plan a launcher resolved): one process of the set (lidar,
//! tracker, fuzzy-controller, actuator, monitor, bridge), as the launcher
//! and the systemd units start it. A separate executable
//! from `dodger` so that each process maps only the service code, not the
//! command line's simulator batches, plots and fonts.

use std::path::PathBuf;
use std::process::ExitCode;

use services::process::{self, PROCESS_NAMES, PlanSource};

const USAGE: &str = "usage: dodger-service NAME [--config F] [--set KEY=VALUE]...\n       dodger-service NAME --plan F";

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let mut name = None;
    let mut config = None;
    let mut settings = Vec::new();
    let mut plan = None;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "-h" | "--help" => {
                println!("{USAGE}\nNAME: one of {PROCESS_NAMES}");
                return ExitCode::SUCCESS;
            }
            "--config" => match args.next() {
                Some(file) => config = Some(PathBuf::from(file)),
                None => return usage_error("--config needs a file"),
            },
            "--plan" => match args.next() {
                Some(file) => plan = Some(PathBuf::from(file)),
                None => return usage_error("--plan needs a file"),
            },
            "--set" => match args.next() {
                Some(setting) => settings.push(setting),
                None => return usage_error("--set needs KEY=VALUE"),
            },
            _ if name.is_none() && !arg.starts_with('-') => name = Some(arg),
            _ => return usage_error(&format!("unexpected argument `{arg}`")),
        }
    }
    let Some(name) = name else {
        return usage_error(&format!("which process? one of {PROCESS_NAMES}"));
    };
    let source = match plan {
        Some(_) if config.is_some() || !settings.is_empty() => {
            return usage_error("--plan takes no --config or --set: the plan is resolved");
        }
        Some(plan) => PlanSource::Plan(plan),
        None => PlanSource::Config {
            file: config,
            settings,
        },
    };
    match process::run(&name, &source) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("dodger-service: {error}");
            ExitCode::from(if error.is_bad_input() { 2 } else { 1 })
        }
    }
}

fn usage_error(message: &str) -> ExitCode {
    eprintln!("dodger-service: {message}\n{USAGE}");
    ExitCode::from(2)
}

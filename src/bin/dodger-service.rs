//! `dodger-service NAME [--config F] [--set KEY=VALUE]...`: one process of
//! the set (lidar, tracker, fuzzy-controller, actuator, monitor, bridge),
//! as the launcher and the systemd units start it. A separate executable
//! from `dodger` so that each process maps only the service code, not the
//! command line's simulator batches, plots and fonts.

use std::path::PathBuf;
use std::process::ExitCode;

use services::process::{self, PROCESS_NAMES};

const USAGE: &str = "usage: dodger-service NAME [--config F] [--set KEY=VALUE]...";

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let mut name = None;
    let mut config = None;
    let mut settings = Vec::new();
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
            "--set" => match args.next() {
                Some(setting) => settings.push(setting),
                None => return usage_error("--set needs KEY=VALUE"),
            },
            _ if name.is_none() && !arg.starts_with('-') => name = Some(arg),
            _ => return usage_error(&format!("unexpected argument `{arg}`")),
        }
    }
    let Some(name) = name else {
        return usage_error(
            "which process? one of lidar, tracker, fuzzy-controller, actuator, monitor, bridge",
        );
    };
    match process::run(&name, config.as_deref(), &settings) {
        Ok(_) => ExitCode::SUCCESS,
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

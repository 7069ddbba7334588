//! One process of the set, chosen by name: what `dodger-service NAME` (the
//! lean executable the launcher and the systemd units start) and
//! `dodger service NAME` run.

use std::path::{Path, PathBuf};

use runtime::{logging, waiter};

use controller::config::ConfigError;

use crate::config::{Service, load};
use crate::launcher::die_with_parent;
use crate::plan::RunPlan;
use crate::stage::StageError;

/// The names [`Process::from_name`] knows, for messages.
pub const PROCESS_NAMES: &str = "lidar, tracker, fuzzy-controller, actuator, monitor, bridge";

/// File name of the lean executable that runs one process of the set.
pub const SERVICE_EXECUTABLE: &str = "dodger-service";

/// A process of the set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Process {
    /// One of the four pipeline stages.
    Stage(Service),
    /// The latency monitor.
    Monitor,
    /// The ROS 2 bridge.
    Bridge,
}

impl Process {
    /// The process called `name`, if there is one.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "monitor" => Some(Self::Monitor),
            "bridge" => Some(Self::Bridge),
            _ => Service::from_name(name).map(Self::Stage),
        }
    }
}

/// Why a process of the set ended with an error.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// No process has that name.
    #[error("unknown service `{0}`: one of {PROCESS_NAMES}")]
    UnknownName(String),
    /// The configuration could not be read or is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A stage or the bridge failed.
    #[error(transparent)]
    Stage(#[from] StageError),
    /// The monitor failed.
    #[error(transparent)]
    Monitor(#[from] monitor::MonitorError),
    /// Signals could not be set up.
    #[error(transparent)]
    Signals(#[from] runtime::waiter::WaiterError),
}

impl ProcessError {
    /// True for bad input (a wrong name or configuration): exit status 2.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Self::UnknownName(_) | Self::Config(_))
    }
}

/// The log level: `DODGER_LOG` (error, warn, info, debug, trace), else info.
pub fn log_level() -> tracing::Level {
    std::env::var("DODGER_LOG")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(tracing::Level::INFO)
}

/// Where a process takes its values from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlanSource {
    /// A run plan the launcher resolved (`--plan F`, JSON).
    Plan(PathBuf),
    /// The configuration file (`--config F`, else the default search) and
    /// `key=value` overrides, resolved here.
    Config {
        /// The file, if named.
        file: Option<PathBuf>,
        /// The `--set` overrides.
        settings: Vec<String>,
    },
}

impl PlanSource {
    /// The run plan this source gives.
    pub fn resolve(&self) -> Result<RunPlan, ConfigError> {
        match self {
            Self::Plan(path) => RunPlan::read(path),
            Self::Config { file, settings } => RunPlan::resolve(load(file.as_deref(), settings)?),
        }
    }
}

/// Runs the process `name` on the plan `source` gives until SIGINT or
/// SIGTERM (the monitor leaves its report in its report folder).
pub fn run(name: &str, source: &PlanSource) -> Result<(), ProcessError> {
    let process = Process::from_name(name).ok_or_else(|| ProcessError::UnknownName(name.into()))?;
    die_with_parent();
    waiter::block_termination_signals()?;
    let log = logging::init(log_level());
    let plan = source.resolve()?;
    let config = &plan.config;
    match process {
        Process::Monitor => {
            monitor::run(&config.prefix, &config.monitor)?;
        }
        Process::Bridge => crate::bridge::run(config)?,
        Process::Stage(service) => {
            let drops = log.as_ref().map(logging::LogGuard::dropped_counter);
            crate::run_service(service, &plan, drops)?;
        }
    }
    Ok(())
}

/// How to start a process of the set: the executable and the arguments
/// before the process's name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceProgram {
    /// The executable.
    pub executable: PathBuf,
    /// Arguments before the name (`service` for `dodger service NAME`).
    pub leading_args: Vec<String>,
}

impl ServiceProgram {
    /// `dodger-service` beside `command` (the running `dodger`); where it
    /// has not been built (`cargo run` builds only `dodger`), `command
    /// service`, the same code in the larger executable.
    pub fn beside(command: &Path) -> Self {
        let lean = command.with_file_name(SERVICE_EXECUTABLE);
        if lean.is_file() {
            Self {
                executable: lean,
                leading_args: Vec::new(),
            }
        } else {
            Self {
                executable: command.to_path_buf(),
                leading_args: vec!["service".to_string()],
            }
        }
    }

    /// The arguments that start process `name` with `extra` after its name.
    pub fn args(&self, name: &str, extra: impl IntoIterator<Item = String>) -> Vec<String> {
        let mut args = self.leading_args.clone();
        args.push(name.to_string());
        args.extend(extra);
        args
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_process_name_is_known_and_others_are_not() {
        for name in PROCESS_NAMES.split(", ") {
            assert!(Process::from_name(name).is_some(), "{name}");
        }
        assert_eq!(
            Process::from_name("tracker"),
            Some(Process::Stage(Service::Tracker))
        );
        assert_eq!(Process::from_name("trackers"), None);
    }

    #[test]
    fn the_lean_executable_beside_dodger_is_used_where_it_exists() {
        let dir = tempfile::tempdir().unwrap();
        let dodger = dir.path().join("dodger");
        let without = ServiceProgram::beside(&dodger);
        assert_eq!(without.executable, dodger);
        assert_eq!(
            without.args("lidar", ["--config".to_string(), "f.toml".to_string()]),
            ["service", "lidar", "--config", "f.toml"]
        );
        std::fs::write(dir.path().join(SERVICE_EXECUTABLE), b"").unwrap();
        let with = ServiceProgram::beside(&dodger);
        assert_eq!(with.executable, dir.path().join(SERVICE_EXECUTABLE));
        assert_eq!(with.args("monitor", []), ["monitor"]);
    }
}

//! The service set's configuration (`dodger.toml`): built-in defaults, then
//! the file, then `DODGER_*` environment variables, then command-line
//! `--set key=value` flags, each layer overriding the one before.
//!
//! The layers are merged as TOML tables, then read into [`ServiceConfig`]
//! (unknown keys and wrong types rejected with the key's dotted path) and
//! validated (ranges, and the wiring: every topic a configured service
//! subscribes to has a publisher in the set). Every error names where the
//! offending value came from: the file, the environment variable or the flag.
//!
//! An environment variable `DODGER_TIMING__COMMAND_TIMEOUT_MS=200` sets
//! `timing.command_timeout_ms` (sections separated by `__`); its value is read
//! as a TOML value, or as a string when it is not one.

//! One file per section of `dodger.toml` (the section's keys, defaults and
//! checks: [`lidar`], [`timing`], [`actuator`], [`realtime`], [`launcher`],
//! [`faults`], [`ros2`], [`bridge`]; the monitor's, the controller's and
//! the robot's (`RobotParams`) sections live in their crates), the
//! services and their topics ([`wiring`]), and the layering ([`layers`]). Every public type is
//! re-exported here: `services::config::LidarConfig`.

use controller::config::InvalidValue;
use controller::pipeline::ControllerConfig;
use controller::robot::RobotParams;
use ipc_types::topic;
use monitor::MonitorConfig;
use serde::{Deserialize, Serialize};

pub mod actuator;
pub mod bridge;
pub mod faults;
pub mod launcher;
pub mod layers;
pub mod lidar;
pub mod realtime;
pub mod ros2;
pub mod timing;
pub mod wiring;

pub use actuator::{ActuatorConfig, BackendKind, OdriveSection};
pub use faults::FaultsConfig;
pub use launcher::LauncherConfig;
pub use layers::{DEFAULT_CONFIG_PATHS, ENV_PREFIX, Layers, find_config_file, load};
pub use lidar::{DriverKind, LidarConfig, OdometrySource, RplidarScanMode, ScipCommand};
pub use realtime::RealtimeSection;
pub use timing::TimingConfig;
pub use wiring::Service;

/// The whole service set's configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceConfig {
    /// Name of the service set in shared memory: service names start with
    /// `<prefix>/`, files with `<prefix>_`. Two sets with different prefixes
    /// never see each other.
    pub prefix: String,
    /// Where the scans come from.
    pub lidar: LidarConfig,
    /// Fail-safe timing.
    pub timing: TimingConfig,
    /// The actuator.
    pub actuator: ActuatorConfig,
    /// The robot's body and drive limits (the sim driver takes them from its
    /// scenario instead).
    pub robot: RobotParams,
    /// The path in the odometry frame, m (the sim driver takes it from its
    /// scenario instead).
    pub path: Vec<[f64; 2]>,
    /// The algorithm's parameters (ALGORITHM.md).
    pub controller: ControllerConfig,
    /// Real-time settings per service.
    pub realtime: RealtimeSection,
    /// The launcher's supervision.
    pub launcher: LauncherConfig,
    /// The monitor.
    pub monitor: MonitorConfig,
    /// Faults injected on purpose, for tests and benchmarks.
    pub faults: FaultsConfig,
    /// The optional ROS 2 bridge process.
    pub bridge: bridge::BridgeConfig,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            prefix: topic::DEFAULT_PREFIX.to_string(),
            lidar: LidarConfig::default(),
            timing: TimingConfig::default(),
            actuator: ActuatorConfig::default(),
            robot: RobotParams::default(),
            path: vec![[6.0, 0.0]],
            controller: ControllerConfig::default(),
            realtime: RealtimeSection::default(),
            launcher: LauncherConfig::default(),
            monitor: MonitorConfig::default(),
            faults: FaultsConfig::default(),
            bridge: bridge::BridgeConfig::default(),
        }
    }
}

impl ServiceConfig {
    /// Checks every section's ranges, then the wiring.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let valid_prefix = !self.prefix.is_empty()
            && self.prefix.len() <= 64
            && self
                .prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !valid_prefix {
            return Err(InvalidValue::new(
                "",
                "prefix",
                format!("{:?}", self.prefix),
                "1 to 64 characters of a-z, A-Z, 0-9, - and _",
            ));
        }
        self.lidar.validate()?;
        self.lidar.ros2.validate("lidar.ros2.")?;
        self.actuator.ros2.validate("actuator.ros2.")?;
        if self.lidar.driver == DriverKind::Ros2 || self.actuator.backend == BackendKind::Ros2 {
            ros2::validate_domain_id()?;
        }
        self.timing.validate()?;
        self.actuator.validate()?;
        self.robot.validate("robot.")?;
        if self.path.is_empty() {
            return Err(InvalidValue::new("", "path", "[]", "at least one waypoint"));
        }
        self.controller.validate("controller.")?;
        ros2::validate_filter_mode(self.controller.mode, self.lidar.driver == DriverKind::Ros2)?;
        self.bridge.validate("bridge.")?;
        self.realtime.validate()?;
        self.faults.validate()?;
        self.launcher.validate()?;
        self.check_wiring()
    }

    /// Whether the fuzzy controller limits an outside planner's velocity
    /// (`controller.mode = "filter"`) instead of following the route.
    pub fn filter_mode(&self) -> bool {
        self.controller.mode == controller::filter::ControllerMode::Filter
    }

    /// Whether the set drives the simulated world of `lidar.scenario`: the
    /// sim driver, or a hardware driver reading an emulated sensor with the
    /// sim wheels (`dodger emulate lidar` hosts the world). The robot, the
    /// path and the controller then come from the scenario.
    pub fn simulated_world(&self) -> bool {
        self.lidar.driver == DriverKind::Sim
            || (self.lidar.driver.is_hardware() && self.actuator.backend == BackendKind::Sim)
    }
}

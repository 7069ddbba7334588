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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use controller::config::{ConfigError, InvalidValue, check_positive, check_range};
use controller::pipeline::ControllerConfig;
use controller::robot::RobotParams;
use ipc_types::topic;
use monitor::MonitorConfig;
use serde::{Deserialize, Serialize};

use runtime::realtime::RealtimeConfig;

pub mod ros2;

/// Where the configuration file is looked for when none is given.
pub const DEFAULT_CONFIG_PATHS: [&str; 2] = ["dodger.toml", "/etc/dodger/dodger.toml"];

/// Prefix of the environment variables that override the file.
pub const ENV_PREFIX: &str = "DODGER_";

/// `DODGER_*` variables that are not configuration keys: the file to read,
/// the recorded data, the log level, the launcher's process id.
const RESERVED_ENV: [&str; 4] = ["CONFIG", "DATA_DIR", "LOG", "LAUNCHER_PID"];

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
    pub robot: RobotSection,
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
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            prefix: topic::DEFAULT_PREFIX.to_string(),
            lidar: LidarConfig::default(),
            timing: TimingConfig::default(),
            actuator: ActuatorConfig::default(),
            robot: RobotSection::default(),
            path: vec![[6.0, 0.0]],
            controller: ControllerConfig::default(),
            realtime: RealtimeSection::default(),
            launcher: LauncherConfig::default(),
            monitor: MonitorConfig::default(),
            faults: FaultsConfig::default(),
        }
    }
}

/// Which lidar driver the `lidar` process runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DriverKind {
    /// The simulated world of `lidar-driver-sim`, driven by the actuator's
    /// sim backend.
    Sim,
    /// A recorded log (CARMEN or ROS bag), with its odometry.
    Replay,
    /// A Slamtec RPLIDAR on the serial port `lidar.port`.
    Rplidar,
    /// A Hokuyo scanner (SCIP 2.0) at the network address `lidar.address`
    /// or on the serial port `lidar.port`.
    Hokuyo,
    /// `sensor_msgs/LaserScan` and `nav_msgs/Odometry` from ROS 2 over DDS
    /// (`[lidar.ros2]`).
    Ros2,
}

impl DriverKind {
    /// Whether the driver reads a real device (paced by its bytes).
    pub fn is_hardware(self) -> bool {
        matches!(self, DriverKind::Rplidar | DriverKind::Hokuyo)
    }
}

/// Which scan an RPLIDAR runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RplidarScanMode {
    /// The legacy express scan (0x82 capsules): twice the samples.
    Express,
    /// The standard scan (0x81 nodes): every model and firmware.
    Standard,
}

/// Which scan command a Hokuyo streams (`lidar.scip_command`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScipCommand {
    /// MD: distances in three characters (every model).
    #[default]
    Md,
    /// ME: distances and intensities in three characters (UST, UTM).
    Me,
    /// MS: distances in two characters, up to 4.095 m (fewer bytes on a
    /// slow serial line).
    Ms,
}

/// Section `[lidar]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    /// The driver.
    pub driver: DriverKind,
    /// The sim driver's scenario file.
    pub scenario: PathBuf,
    /// The replay driver's recording.
    pub log: Option<PathBuf>,
    /// Replay speed: 1 is the recorded rate, 2 twice as fast.
    pub speed: f64,
    /// Where the tracker finds the sensor's motion: `recorded` (the odometry
    /// topic) or `none` (a sensor at rest: every scan is taken from the
    /// origin of the odometry frame). `dodger run` chooses `none` itself for
    /// a recording without odometry.
    pub odometry: OdometrySource,
    /// A hardware driver's serial port (`/dev/ttyUSB0`).
    pub port: Option<PathBuf>,
    /// The serial port's speed, baud (RPLIDAR A1/A2: 115200, A3/S1:
    /// 256000, C1: 460800, S2: 1000000).
    pub baud: u32,
    /// The scan an RPLIDAR runs.
    pub scan_mode: RplidarScanMode,
    /// A network sensor's address, `host:port` (Hokuyo UST/UTM:
    /// "192.168.0.10:10940").
    pub address: Option<String>,
    /// The scan command a Hokuyo streams.
    pub scip_command: ScipCommand,
    /// The sensor's mounting on the robot: `[x_m, y_m, yaw_rad]`.
    pub mount: [f64; 3],
    /// Beam angle ranges excluded (the robot's own body), sensor frame:
    /// `[[from_rad, to_rad], ...]`, counter-clockwise from `from` to `to`.
    pub masks: Vec<[f64; 2]>,
    /// The `ros2` driver's topics and frames.
    pub ros2: ros2::LidarRos2Config,
}

/// Where the tracker finds the sensor's motion (`lidar.odometry`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OdometrySource {
    /// The odometry topic; a scan with no pose near its time is a fault.
    #[default]
    Recorded,
    /// None: the sensor is at rest, at the origin of the odometry frame.
    None,
}

impl Default for LidarConfig {
    fn default() -> Self {
        Self {
            driver: DriverKind::Sim,
            scenario: PathBuf::from("scenarios/paper-crossing.toml"),
            log: None,
            speed: 1.0,
            odometry: OdometrySource::Recorded,
            port: None,
            baud: 115_200,
            scan_mode: RplidarScanMode::Express,
            address: None,
            scip_command: ScipCommand::Md,
            mount: [0.0; 3],
            masks: Vec::new(),
            ros2: ros2::LidarRos2Config::default(),
        }
    }
}

/// Section `[timing]`: the fail-safe rules of ARCHITECTURE.md.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// The actuator stops the wheels when its newest command's scan is older
    /// than this, ms.
    pub command_timeout_ms: f64,
    /// Downstream stages treat an input as missing after this many scan
    /// periods without one.
    pub input_deadline_scans: f64,
    /// Odometry older than this at a scan's time is stale, ms.
    pub odometry_timeout_ms: f64,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            command_timeout_ms: 150.0,
            input_deadline_scans: 3.0,
            odometry_timeout_ms: 100.0,
        }
    }
}

/// Which wheel backend the actuator drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    /// The simulated robot of the sim lidar driver, over shared memory.
    Sim,
    /// No wheels: commands are applied to nothing (replay); odometry comes
    /// from the recording.
    None,
    /// A Basicmicro RoboClaw in packet serial mode on `actuator.port`.
    #[serde(rename = "roboclaw")]
    RoboClaw,
    /// An ODrive (firmware 0.5.x) over its ASCII protocol on
    /// `actuator.port`.
    #[serde(rename = "odrive")]
    Odrive,
    /// `geometry_msgs/Twist` to a ROS 2 base over DDS (`[actuator.ros2]`);
    /// odometry then comes from the `ros2` lidar driver.
    Ros2,
}

impl BackendKind {
    /// Whether it drives a motor controller on a serial port.
    pub fn is_hardware(self) -> bool {
        matches!(self, BackendKind::RoboClaw | BackendKind::Odrive)
    }
}

/// Section `[actuator]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// The wheel backend.
    pub backend: BackendKind,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// The motor controller's serial device (hardware backends), e.g.
    /// `/dev/ttyACM0` or a stable `/dev/serial/by-id/...` link.
    pub port: Option<PathBuf>,
    /// Serial baud rate (a USB connection ignores it).
    pub baud: u32,
    /// Encoder counts per metre of wheel travel: speeds are sent and read
    /// back in counts per second.
    pub counts_per_m: f64,
    /// The RoboClaw's packet-serial address, 128 (0x80) to 135 (0x87).
    pub roboclaw_address: u8,
    /// The board's own timeout, ms: with no valid packet for this long it
    /// stops both motors by itself, even if this whole computer hangs.
    /// RoboClaw: 100 to 25500 in steps of 100; ODrive (its axes'
    /// watchdog): 10 to 10000.
    pub board_timeout_ms: f64,
    /// Longest wait for one reply from the board, ms.
    pub reply_timeout_ms: f64,
    /// The motor channel of the left wheel: 0 (RoboClaw M1, ODrive axis0)
    /// or 1 (M2, axis1).
    pub left_channel: u8,
    /// The motor channel of the right wheel: 0 or 1, not the left's.
    pub right_channel: u8,
    /// 1, or -1 when the left motor turns backwards for a positive speed.
    pub left_sign: i8,
    /// 1, or -1 when the right motor turns backwards for a positive speed.
    pub right_sign: i8,
    /// The `ros2` backend's topic and frame.
    pub ros2: ros2::ActuatorRos2Config,
    /// The ODrive backend's own keys.
    pub odrive: OdriveSection,
}

/// Section `[actuator.odrive]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdriveSection {
    /// Motor turns per metre of wheel travel: velocities are sent in
    /// turns/s and positions read back in turns (a 0.165 m wheel driven
    /// directly: 1 / (0.165 m × π) ≈ 1.93).
    pub turns_per_m: f64,
}

impl Default for OdriveSection {
    fn default() -> Self {
        Self { turns_per_m: 2.0 }
    }
}

impl Default for ActuatorConfig {
    fn default() -> Self {
        Self {
            backend: BackendKind::Sim,
            rate_hz: 100.0,
            port: None,
            baud: 115_200,
            counts_per_m: 10_000.0,
            roboclaw_address: 0x80,
            board_timeout_ms: 200.0,
            reply_timeout_ms: 20.0,
            left_channel: 0,
            right_channel: 1,
            left_sign: 1,
            right_sign: 1,
            odrive: OdriveSection::default(),
            ros2: ros2::ActuatorRos2Config::default(),
        }
    }
}

impl ActuatorConfig {
    /// Checks the hardware backends' keys (`prefix` is `actuator.`).
    pub fn validate_hardware(&self, prefix: &str) -> Result<(), InvalidValue> {
        if !self.backend.is_hardware() {
            return Ok(());
        }
        if self.port.is_none() {
            return Err(InvalidValue::new(
                prefix,
                "port",
                "none",
                format!(
                    "the motor controller's serial device when {prefix}backend = {:?}",
                    self.backend
                ),
            ));
        }
        if self.backend == BackendKind::Odrive {
            return self.validate_odrive(prefix);
        }
        let bauds = wheel_backends::roboclaw::BAUD_RATES;
        if !bauds.contains(&self.baud) {
            return Err(InvalidValue::new(
                prefix,
                "baud",
                self.baud,
                format!("one of {bauds:?}"),
            ));
        }
        check_positive(prefix, "counts_per_m", self.counts_per_m, 10_000_000.0)?;
        check_range(
            prefix,
            "roboclaw_address",
            self.roboclaw_address,
            wheel_backends::roboclaw::MIN_ADDRESS,
            wheel_backends::roboclaw::MAX_ADDRESS,
        )?;
        check_range(
            prefix,
            "board_timeout_ms",
            self.board_timeout_ms,
            100.0,
            25_500.0,
        )?;
        if self.board_timeout_ms % 100.0 != 0.0 {
            return Err(InvalidValue::new(
                prefix,
                "board_timeout_ms",
                self.board_timeout_ms,
                "a multiple of 100 (the RoboClaw's unit)",
            ));
        }
        check_range(
            prefix,
            "reply_timeout_ms",
            self.reply_timeout_ms,
            2.0,
            100.0,
        )?;
        self.validate_wheels(prefix)
    }

    /// The ODrive's keys (the port is checked already).
    fn validate_odrive(&self, prefix: &str) -> Result<(), InvalidValue> {
        if wheel_backends::serial::baud_rate(self.baud).is_none() {
            return Err(InvalidValue::new(
                prefix,
                "baud",
                self.baud,
                "a standard rate from 2400 to 921600 (the ODrive's UART: 115200)",
            ));
        }
        check_positive(
            &format!("{prefix}odrive."),
            "turns_per_m",
            self.odrive.turns_per_m,
            10_000.0,
        )?;
        check_range(
            prefix,
            "board_timeout_ms",
            self.board_timeout_ms,
            10.0,
            10_000.0,
        )?;
        check_range(
            prefix,
            "reply_timeout_ms",
            self.reply_timeout_ms,
            2.0,
            100.0,
        )?;
        self.validate_wheels(prefix)
    }

    /// Channels and signs, for every hardware backend.
    fn validate_wheels(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_range(prefix, "left_channel", self.left_channel, 0, 1)?;
        check_range(prefix, "right_channel", self.right_channel, 0, 1)?;
        if self.left_channel == self.right_channel {
            return Err(InvalidValue::new(
                prefix,
                "right_channel",
                self.right_channel,
                format!(
                    "the other channel than left_channel ({})",
                    self.left_channel
                ),
            ));
        }
        for (key, sign) in [
            ("left_sign", self.left_sign),
            ("right_sign", self.right_sign),
        ] {
            if sign != 1 && sign != -1 {
                return Err(InvalidValue::new(prefix, key, sign, "1 or -1"));
            }
        }
        Ok(())
    }
}

/// Section `[robot]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// Footprint radius, m.
    pub radius_m: f64,
    /// Wheel base, m.
    pub wheel_base_m: f64,
    /// Wheel speed limit, m/s.
    pub max_wheel_speed_m_s: f64,
    /// Wheel acceleration limit, m/s^2.
    pub max_accel_m_s2: f64,
}

impl Default for RobotSection {
    fn default() -> Self {
        let p = RobotParams::default();
        Self {
            radius_m: p.radius_m,
            wheel_base_m: p.wheel_base_m,
            max_wheel_speed_m_s: p.max_wheel_speed_m_s,
            max_accel_m_s2: p.max_accel_m_s2,
        }
    }
}

impl RobotSection {
    /// As the algorithms take it.
    pub fn params(&self) -> RobotParams {
        RobotParams {
            radius_m: self.radius_m,
            wheel_base_m: self.wheel_base_m,
            max_wheel_speed_m_s: self.max_wheel_speed_m_s,
            max_accel_m_s2: self.max_accel_m_s2,
        }
    }
}

/// Section `[realtime]`: one table per service.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSection {
    /// The lidar process.
    pub lidar: RealtimeConfig,
    /// The tracker.
    pub tracker: RealtimeConfig,
    /// The fuzzy controller.
    pub fuzzy_controller: RealtimeConfig,
    /// The actuator.
    pub actuator: RealtimeConfig,
    /// The monitor (normal priority unless configured).
    pub monitor: RealtimeConfig,
}

/// Section `[launcher]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LauncherConfig {
    /// First restart delay after a service died, ms; doubled on each death
    /// in a row up to `restart_backoff_max_ms`. Longer than the input
    /// deadlines and `timing.command_timeout_ms`, so the wheels are stopped
    /// by the fail-safe before a replacement (which starts with no tracks
    /// and no history) takes over.
    pub restart_backoff_min_ms: u64,
    /// Longest restart delay, ms.
    pub restart_backoff_max_ms: u64,
    /// Whether the monitor process is started.
    pub monitor: bool,
}

impl Default for LauncherConfig {
    fn default() -> Self {
        Self {
            restart_backoff_min_ms: 300,
            restart_backoff_max_ms: 2000,
            monitor: true,
        }
    }
}

/// Section `[faults]`: delays injected on purpose, to test that the monitor
/// attributes them to the right hop. Never set on a robot.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultsConfig {
    /// The lidar sleeps this long after each tick before it works, ms.
    pub lidar_delay_ms: f64,
    /// The tracker sleeps this long after waking on a scan before it reads it, ms.
    pub tracker_delay_ms: f64,
    /// The fuzzy controller likewise on an obstacle list, ms.
    pub fuzzy_controller_delay_ms: f64,
    /// The actuator likewise on a command or a tick, ms.
    pub actuator_delay_ms: f64,
}

impl FaultsConfig {
    /// The delay injected into `service`, if any.
    pub fn delay(&self, service: Service) -> Option<std::time::Duration> {
        let ms = match service {
            Service::Lidar => self.lidar_delay_ms,
            Service::Tracker => self.tracker_delay_ms,
            Service::FuzzyController => self.fuzzy_controller_delay_ms,
            Service::Actuator => self.actuator_delay_ms,
        };
        (ms > 0.0).then(|| std::time::Duration::from_secs_f64(ms * 1e-3))
    }
}

/// A service of the set, and what it subscribes to and publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Service {
    /// Lidar acquisition.
    Lidar,
    /// Obstacle tracking.
    Tracker,
    /// Fuzzy velocity control.
    FuzzyController,
    /// Wheel actuation.
    Actuator,
}

impl Service {
    /// The four stages, in pipeline order.
    pub const ALL: [Service; 4] = [
        Service::Lidar,
        Service::Tracker,
        Service::FuzzyController,
        Service::Actuator,
    ];

    /// The process name (`dodger service <name>`).
    pub fn name(self) -> &'static str {
        match self {
            Service::Lidar => "lidar",
            Service::Tracker => "tracker",
            Service::FuzzyController => "fuzzy-controller",
            Service::Actuator => "actuator",
        }
    }

    /// The service a process name stands for.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The id its timing messages carry.
    pub fn id(self) -> ipc_types::ServiceId {
        match self {
            Service::Lidar => ipc_types::ServiceId::Lidar,
            Service::Tracker => ipc_types::ServiceId::Tracker,
            Service::FuzzyController => ipc_types::ServiceId::FuzzyController,
            Service::Actuator => ipc_types::ServiceId::Actuator,
        }
    }

    /// The topics it subscribes to under `config`: what its stage declares
    /// ([`crate::stages::ports`]).
    pub fn subscribes(self, config: &ServiceConfig) -> Vec<&'static str> {
        crate::stages::ports(self, config).subscribes
    }

    /// The topics it publishes under `config`: what its stage declares.
    pub fn publishes(self, config: &ServiceConfig) -> Vec<&'static str> {
        crate::stages::ports(self, config).publishes
    }
}

impl ServiceConfig {
    /// Checks ranges and the wiring; `prefix` is the keys' dotted path.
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
        check_positive("lidar.", "speed", self.lidar.speed, 1000.0)?;
        if self.lidar.driver == DriverKind::Replay && self.lidar.log.is_none() {
            return Err(InvalidValue::new(
                "lidar.",
                "log",
                "none",
                "a recording to replay when lidar.driver = \"replay\"",
            ));
        }
        self.validate_lidar_device()?;
        self.lidar.ros2.validate("lidar.ros2.")?;
        self.actuator.ros2.validate("actuator.ros2.")?;
        if self.lidar.driver == DriverKind::Ros2 || self.actuator.backend == BackendKind::Ros2 {
            ros2::validate_domain_id()?;
        }
        check_range(
            "timing.",
            "command_timeout_ms",
            self.timing.command_timeout_ms,
            10.0,
            10_000.0,
        )?;
        check_range(
            "timing.",
            "input_deadline_scans",
            self.timing.input_deadline_scans,
            1.0,
            100.0,
        )?;
        check_range(
            "timing.",
            "odometry_timeout_ms",
            self.timing.odometry_timeout_ms,
            5.0,
            10_000.0,
        )?;
        check_range("actuator.", "rate_hz", self.actuator.rate_hz, 1.0, 2000.0)?;
        self.actuator.validate_hardware("actuator.")?;
        self.robot.params().validate("robot.")?;
        if self.path.is_empty() {
            return Err(InvalidValue::new("", "path", "[]", "at least one waypoint"));
        }
        self.controller.validate("controller.")?;
        for (name, rt) in [
            ("lidar", &self.realtime.lidar),
            ("tracker", &self.realtime.tracker),
            ("fuzzy_controller", &self.realtime.fuzzy_controller),
            ("actuator", &self.realtime.actuator),
            ("monitor", &self.realtime.monitor),
        ] {
            if let Some(p) = rt.fifo_priority {
                check_range(&format!("realtime.{name}."), "fifo_priority", p, 1, 99)?;
            }
        }
        for (key, ms) in [
            ("lidar_delay_ms", self.faults.lidar_delay_ms),
            ("tracker_delay_ms", self.faults.tracker_delay_ms),
            (
                "fuzzy_controller_delay_ms",
                self.faults.fuzzy_controller_delay_ms,
            ),
            ("actuator_delay_ms", self.faults.actuator_delay_ms),
        ] {
            check_range("faults.", key, ms, 0.0, 1000.0)?;
        }
        if self.launcher.restart_backoff_min_ms > self.launcher.restart_backoff_max_ms {
            return Err(InvalidValue::new(
                "launcher.",
                "restart_backoff_min_ms",
                self.launcher.restart_backoff_min_ms,
                format!(
                    "at most restart_backoff_max_ms ({})",
                    self.launcher.restart_backoff_max_ms
                ),
            ));
        }
        self.check_wiring()
    }

    /// Whether the set drives the simulated world of `lidar.scenario`: the
    /// sim driver, or a hardware driver reading an emulated sensor with the
    /// sim wheels (`dodger emulate lidar` hosts the world). The robot, the
    /// path and the controller then come from the scenario.
    pub fn simulated_world(&self) -> bool {
        self.lidar.driver == DriverKind::Sim
            || (self.lidar.driver.is_hardware() && self.actuator.backend == BackendKind::Sim)
    }

    /// The hardware drivers' keys of `[lidar]`.
    fn validate_lidar_device(&self) -> Result<(), InvalidValue> {
        let lidar = &self.lidar;
        if lidar.driver == DriverKind::Rplidar && lidar.port.is_none() {
            return Err(InvalidValue::new(
                "lidar.",
                "port",
                "none",
                "a serial device (\"/dev/ttyUSB0\") when lidar.driver = \"rplidar\"",
            ));
        }
        if lidar.driver == DriverKind::Hokuyo {
            match (&lidar.address, &lidar.port) {
                (None, None) => {
                    return Err(InvalidValue::new(
                        "lidar.",
                        "address",
                        "none",
                        "a network sensor's \"host:port\" (\"192.168.0.10:10940\"), or lidar.port for a serial one, when lidar.driver = \"hokuyo\"",
                    ));
                }
                (Some(address), Some(_)) => {
                    return Err(InvalidValue::new(
                        "lidar.",
                        "address",
                        address,
                        "unset when lidar.port is set: a Hokuyo is on the network or on a serial port, not both",
                    ));
                }
                (Some(address), None) if !address.contains(':') => {
                    return Err(InvalidValue::new(
                        "lidar.",
                        "address",
                        address,
                        "\"host:port\" (\"192.168.0.10:10940\")",
                    ));
                }
                _ => {}
            }
        }
        check_range("lidar.", "baud", lidar.baud, 1200, 4_000_000)?;
        let [x, y, yaw] = lidar.mount;
        check_range("lidar.", "mount[0]", x, -10.0, 10.0)?;
        check_range("lidar.", "mount[1]", y, -10.0, 10.0)?;
        check_range(
            "lidar.",
            "mount[2]",
            yaw,
            -std::f64::consts::TAU,
            std::f64::consts::TAU,
        )?;
        for (i, [from, to]) in lidar.masks.iter().enumerate() {
            let tau = std::f64::consts::TAU;
            check_range("lidar.", &format!("masks[{i}][0]"), *from, -tau, tau)?;
            check_range("lidar.", &format!("masks[{i}][1]"), *to, -tau, tau)?;
        }
        Ok(())
    }

    /// Topics published from outside the set, by the device emulators that
    /// host or bridge the simulated world: with a hardware lidar driver and
    /// the sim wheels, `dodger emulate lidar` publishes the wheel state the
    /// sim backend reads; with the sim driver and a hardware wheel backend,
    /// `dodger emulate wheels` publishes the wheel commands the sim driver
    /// reads.
    pub fn external_topics(&self) -> Vec<&'static str> {
        let mut topics = Vec::new();
        if self.lidar.driver.is_hardware() && self.actuator.backend == BackendKind::Sim {
            topics.push(topic::SIM_WHEEL_STATE);
        }
        if self.lidar.driver == DriverKind::Sim && self.actuator.backend.is_hardware() {
            topics.push(topic::SIM_WHEEL_CMD);
        }
        topics
    }

    /// Every topic a service subscribes to has a publisher in the set (or
    /// outside it, [`Self::external_topics`]), and no topic has two.
    pub fn check_wiring(&self) -> Result<(), InvalidValue> {
        let mut publishers: BTreeMap<&str, Service> = BTreeMap::new();
        for service in Service::ALL {
            for t in service.publishes(self) {
                if let Some(other) = publishers.insert(t, service) {
                    return Err(InvalidValue::new(
                        "",
                        "actuator.backend",
                        format!("{:?}", self.actuator.backend),
                        format!(
                            "a set where one service publishes `{t}` (now {} and {})",
                            other.name(),
                            service.name()
                        ),
                    ));
                }
            }
        }
        for service in Service::ALL {
            for t in service.subscribes(self) {
                if !publishers.contains_key(t) && !self.external_topics().contains(&t) {
                    return Err(InvalidValue::new(
                        "",
                        "lidar.driver",
                        format!(
                            "{:?} with actuator.backend {:?}",
                            self.lidar.driver, self.actuator.backend
                        ),
                        format!(
                            "a set where some service publishes `{t}`, which {} reads",
                            service.name()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The layers a configuration is built from, with where each value came from.
#[derive(Debug, Default)]
pub struct Layers {
    merged: toml::Table,
    /// Dotted key -> the label of the layer that set it last.
    origin: BTreeMap<String, String>,
}

impl Layers {
    /// Starts from the built-in defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a TOML file (its path labels its values).
    pub fn file(mut self, path: &Path) -> Result<Self, ConfigError> {
        let label = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            file: label.clone(),
            source,
        })?;
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ConfigError::Parse {
                file: label.clone(),
                key: ".".to_string(),
                message: e.to_string().trim_end().to_string(),
            })?;
        self.merge(table, &label);
        Ok(self)
    }

    /// Adds the `DODGER_*` variables of `vars` (e.g. `std::env::vars()`).
    pub fn environment(mut self, vars: impl IntoIterator<Item = (String, String)>) -> Self {
        for (name, value) in vars {
            let Some(rest) = name.strip_prefix(ENV_PREFIX) else {
                continue;
            };
            if rest.is_empty() || RESERVED_ENV.contains(&rest) {
                continue;
            }
            let key = rest.to_ascii_lowercase().replace("__", ".");
            self.set(&key, &value, &format!("environment variable {name}"));
        }
        self
    }

    /// Adds `key=value` flags (`--set timing.command_timeout_ms=200`).
    pub fn flags<'a>(
        mut self,
        settings: impl IntoIterator<Item = &'a str>,
    ) -> Result<Self, ConfigError> {
        for setting in settings {
            let Some((key, value)) = setting.split_once('=') else {
                return Err(ConfigError::Parse {
                    file: "command line".to_string(),
                    key: setting.to_string(),
                    message: "expected --set key=value".to_string(),
                });
            };
            self.set(key.trim(), value.trim(), &format!("flag --set {setting}"));
        }
        Ok(self)
    }

    /// Sets one dotted key; the value is read as TOML, else kept as a string.
    pub fn set(&mut self, key: &str, value: &str, label: &str) {
        let parsed = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let mut table = toml::Table::new();
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or(key);
        let mut cursor = &mut table;
        for part in parts {
            cursor = cursor
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("just inserted as a table");
        }
        cursor.insert(last.to_string(), parsed);
        self.merge(table, label);
    }

    fn merge(&mut self, table: toml::Table, label: &str) {
        merge_into(&mut self.merged, table, "", label, &mut self.origin);
    }

    /// Reads and validates the merged layers.
    pub fn build(self) -> Result<ServiceConfig, ConfigError> {
        let origin_of = |key: &str| -> String {
            // The layer that set the key, or the nearest table above it.
            let mut probe = key.to_string();
            loop {
                if let Some(label) = self.origin.get(&probe) {
                    return label.clone();
                }
                match probe.rfind(['.', '[']) {
                    Some(i) => probe.truncate(i),
                    None => return "built-in defaults".to_string(),
                }
            }
        };
        let text = toml::to_string(&self.merged).map_err(|e| ConfigError::Parse {
            file: "configuration".to_string(),
            key: ".".to_string(),
            message: e.to_string(),
        })?;
        let config: ServiceConfig = controller::config::parse_toml(&text, "configuration")
            .map_err(|e| match e {
                ConfigError::Parse { key, message, .. } => ConfigError::Parse {
                    file: origin_of(&key),
                    // The line numbers of the merged text mean nothing to the user.
                    message: message.lines().last().unwrap_or_default().to_string(),
                    key,
                },
                other => other,
            })?;
        config
            .validate()
            .map_err(|invalid| ConfigError::invalid(origin_of(&invalid.key), invalid))?;
        Ok(config)
    }
}

fn merge_into(
    target: &mut toml::Table,
    source: toml::Table,
    path: &str,
    label: &str,
    origin: &mut BTreeMap<String, String>,
) {
    for (key, value) in source {
        let dotted = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        match (target.get_mut(&key), value) {
            (Some(toml::Value::Table(existing)), toml::Value::Table(incoming)) => {
                merge_into(existing, incoming, &dotted, label, origin);
            }
            (_, value) => {
                if let toml::Value::Table(t) = &value {
                    record_origins(t, &dotted, label, origin);
                }
                origin.insert(dotted, label.to_string());
                target.insert(key, value);
            }
        }
    }
}

fn record_origins(
    table: &toml::Table,
    path: &str,
    label: &str,
    origin: &mut BTreeMap<String, String>,
) {
    for (key, value) in table {
        let dotted = format!("{path}.{key}");
        if let toml::Value::Table(t) = value {
            record_origins(t, &dotted, label, origin);
        }
        origin.insert(dotted, label.to_string());
    }
}

/// The configuration file to use: `explicit`, else `$DODGER_CONFIG`, else
/// the first of [`DEFAULT_CONFIG_PATHS`] that exists, else none.
pub fn find_config_file(explicit: Option<&Path>) -> Option<PathBuf> {
    if let Some(path) = explicit {
        return Some(path.to_path_buf());
    }
    if let Some(path) = std::env::var_os("DODGER_CONFIG") {
        return Some(PathBuf::from(path));
    }
    DEFAULT_CONFIG_PATHS
        .iter()
        .map(PathBuf::from)
        .find(|p| p.is_file())
}

/// Loads the configuration: defaults < file < environment < flags.
pub fn load(file: Option<&Path>, settings: &[String]) -> Result<ServiceConfig, ConfigError> {
    let mut layers = Layers::new();
    if let Some(path) = find_config_file(file) {
        layers = layers.file(&path)?;
    }
    layers
        .environment(std::env::vars())
        .flags(settings.iter().map(String::as_str))?
        .build()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn build(
        file_text: Option<&str>,
        env: &[(&str, &str)],
        flags: &[&str],
    ) -> Result<ServiceConfig, ConfigError> {
        let mut layers = Layers::new();
        let dir = tempfile::tempdir().unwrap();
        if let Some(text) = file_text {
            let path = dir.path().join("dodger.toml");
            std::fs::write(&path, text).unwrap();
            layers = layers.file(&path)?;
        }
        layers
            .environment(env.iter().map(|(k, v)| (k.to_string(), v.to_string())))
            .flags(flags.iter().copied())?
            .build()
    }

    #[test]
    fn later_layers_override_earlier_ones() {
        let config = build(
            Some("[timing]\ncommand_timeout_ms = 200\ninput_deadline_scans = 4\n"),
            &[("DODGER_TIMING__COMMAND_TIMEOUT_MS", "250")],
            &["timing.input_deadline_scans=5"],
        )
        .unwrap();
        assert_eq!(config.timing.command_timeout_ms, 250.0);
        assert_eq!(config.timing.input_deadline_scans, 5.0);
        assert_eq!(config.timing.odometry_timeout_ms, 100.0);
    }

    #[test]
    fn an_unknown_key_in_the_file_names_the_file_and_the_key() {
        let err = build(Some("[timing]\ncommand_timeout = 200\n"), &[], &[]).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("dodger.toml"), "{text}");
        assert!(text.contains("timing.command_timeout"), "{text}");
    }

    #[test]
    fn an_out_of_range_value_names_the_layer_that_set_it() {
        let err = build(None, &[("DODGER_TIMING__COMMAND_TIMEOUT_MS", "1")], &[]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.starts_with("environment variable DODGER_TIMING__COMMAND_TIMEOUT_MS"),
            "{text}"
        );
        assert!(text.contains("10 <= value <= 10000"), "{text}");
    }

    #[test]
    fn a_wrong_type_from_a_flag_names_the_flag() {
        let err = build(None, &[], &["actuator.rate_hz=fast"]).unwrap_err();
        assert!(
            err.to_string().contains("flag --set actuator.rate_hz=fast"),
            "{err}"
        );
    }

    #[test]
    fn replay_without_a_log_is_rejected() {
        let err = build(
            Some("[lidar]\ndriver = \"replay\"\n[actuator]\nbackend = \"none\"\n"),
            &[],
            &[],
        )
        .unwrap_err();
        assert!(err.to_string().contains("lidar.log"), "{err}");
    }

    #[test]
    fn a_sim_driver_without_the_sim_backend_fails_the_wiring_check() {
        let err = build(Some("[actuator]\nbackend = \"none\"\n"), &[], &[]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("publishes `sim/wheel_cmd`, which lidar reads"),
            "{text}"
        );
    }

    #[test]
    fn two_publishers_of_odometry_fail_the_wiring_check() {
        let err = build(
            Some("[lidar]\ndriver = \"replay\"\nlog = \"x.bag\"\n"),
            &[],
            &[],
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("one service publishes `odom`"),
            "{err}"
        );
    }

    #[test]
    fn a_roboclaw_backend_without_a_port_names_the_key() {
        let err = build(None, &[], &["actuator.backend=\"roboclaw\""]).unwrap_err();
        assert!(err.to_string().contains("actuator.port"), "{err}");
    }

    #[test]
    fn a_roboclaw_address_out_of_range_names_the_range() {
        let err = build(
            Some("[actuator]\nbackend = \"roboclaw\"\nport = \"/dev/ttyACM0\"\nroboclaw_address = 12\n"),
            &[],
            &[],
        )
        .unwrap_err();
        let text = err.to_string();
        assert!(text.contains("actuator.roboclaw_address"), "{text}");
        assert!(text.contains("128 <= value <= 135"), "{text}");
    }

    #[test]
    fn an_odrive_takes_its_turns_per_metre_and_any_watchdog_timeout_in_range() {
        let config = build(
            Some("[actuator]\nbackend = \"odrive\"\nport = \"/dev/ttyACM0\"\nboard_timeout_ms = 250\n[actuator.odrive]\nturns_per_m = 1.93\n"),
            &[],
            &[],
        )
        .unwrap();
        assert_eq!(config.actuator.backend, BackendKind::Odrive);
        assert_eq!(config.actuator.odrive.turns_per_m, 1.93);
    }

    #[test]
    fn an_odrive_turns_per_metre_out_of_range_names_the_key() {
        let err = build(
            None,
            &[],
            &[
                "actuator.backend=\"odrive\"",
                "actuator.port=\"/dev/ttyACM0\"",
                "actuator.odrive.turns_per_m=-2",
            ],
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("actuator.odrive.turns_per_m"),
            "{err}"
        );
    }

    #[test]
    fn an_odrive_watchdog_below_10_ms_is_refused() {
        let err = build(
            None,
            &[],
            &[
                "actuator.backend=\"odrive\"",
                "actuator.port=\"/dev/ttyACM0\"",
                "actuator.board_timeout_ms=5",
            ],
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("actuator.board_timeout_ms"),
            "{err}"
        );
    }

    #[test]
    fn a_board_timeout_off_the_roboclaw_grid_is_refused() {
        let err = build(
            None,
            &[],
            &[
                "actuator.backend=\"roboclaw\"",
                "actuator.port=\"/dev/ttyACM0\"",
                "actuator.board_timeout_ms=250",
            ],
        )
        .unwrap_err();
        assert!(err.to_string().contains("multiple of 100"), "{err}");
    }

    #[test]
    fn the_same_channel_for_both_wheels_is_refused() {
        let err = build(
            None,
            &[],
            &[
                "actuator.backend=\"roboclaw\"",
                "actuator.port=\"/dev/ttyACM0\"",
                "actuator.right_channel=0",
            ],
        )
        .unwrap_err();
        assert!(err.to_string().contains("actuator.right_channel"), "{err}");
    }

    #[test]
    fn a_roboclaw_in_the_simulated_world_is_wired_through_the_emulator() {
        let config = build(
            None,
            &[],
            &[
                "actuator.backend=\"roboclaw\"",
                "actuator.port=\"/tmp/roboclaw\"",
            ],
        )
        .unwrap();
        assert_eq!(config.external_topics(), vec![topic::SIM_WHEEL_CMD]);
    }

    #[test]
    fn the_rplidar_driver_needs_a_port_and_takes_the_emulated_world_with_sim_wheels() {
        let err = build(None, &[], &["lidar.driver=\"rplidar\""]).unwrap_err();
        assert!(err.to_string().contains("lidar.port"), "{err}");
        let config = build(
            None,
            &[],
            &["lidar.driver=\"rplidar\"", "lidar.port=\"/dev/ttyUSB0\""],
        )
        .unwrap();
        assert!(config.simulated_world());
    }

    #[test]
    fn the_hokuyo_driver_needs_an_address_or_a_port_but_not_both() {
        let err = build(None, &[], &["lidar.driver=\"hokuyo\""]).unwrap_err();
        assert!(err.to_string().contains("lidar.address"), "{err}");
        let err = build(
            None,
            &[],
            &[
                "lidar.driver=\"hokuyo\"",
                "lidar.address=\"127.0.0.1:10940\"",
                "lidar.port=\"/dev/ttyACM0\"",
            ],
        )
        .unwrap_err();
        assert!(err.to_string().contains("not both"), "{err}");
        let err = build(
            None,
            &[],
            &["lidar.driver=\"hokuyo\"", "lidar.address=\"127.0.0.1\""],
        )
        .unwrap_err();
        assert!(err.to_string().contains("host:port"), "{err}");
        let config = build(
            None,
            &[],
            &[
                "lidar.driver=\"hokuyo\"",
                "lidar.address=\"127.0.0.1:10940\"",
                "lidar.scip_command=\"me\"",
            ],
        )
        .unwrap();
        assert!(config.simulated_world());
        assert_eq!(config.lidar.scip_command, ScipCommand::Me);
    }

    #[test]
    fn an_out_of_range_mount_or_mask_names_its_element() {
        let err = build(None, &[], &["lidar.mount=[0.0, 11.0, 0.0]"]).unwrap_err();
        assert!(err.to_string().contains("lidar.mount[1]"), "{err}");
        assert!(err.to_string().contains("-10 <= value <= 10"), "{err}");
        let err = build(None, &[], &["lidar.masks=[[0.0, 7.0]]"]).unwrap_err();
        assert!(err.to_string().contains("lidar.masks[0][1]"), "{err}");
        let err = build(None, &[], &["lidar.baud=12"]).unwrap_err();
        assert!(err.to_string().contains("lidar.baud"), "{err}");
    }

    #[test]
    fn the_ros2_driver_takes_the_ros2_backend_and_refuses_the_sim_wheels() {
        let ros2 = ["lidar.driver=\"ros2\"", "actuator.backend=\"ros2\""];
        let config = build(None, &[], &ros2).unwrap();
        assert!(config.check_wiring().is_ok());
        assert!(!config.simulated_world());
        // The sim backend's odometry beside the driver's: two publishers.
        let err = build(None, &[], &["lidar.driver=\"ros2\""]).unwrap_err();
        assert!(err.to_string().contains("`odom`"), "{err}");
    }

    #[test]
    fn a_bad_ros2_topic_or_frame_names_the_key() {
        let err = build(None, &[], &["lidar.ros2.topic=\"/scan//x\""]).unwrap_err();
        assert!(err.to_string().contains("lidar.ros2.topic"), "{err}");
        let err = build(None, &[], &["actuator.ros2.frame_id=\"\""]).unwrap_err();
        assert!(err.to_string().contains("actuator.ros2.frame_id"), "{err}");
        let err = build(None, &[], &["lidar.ros2.clock_jump_ms=1.0"]).unwrap_err();
        assert!(
            err.to_string().contains("lidar.ros2.clock_jump_ms"),
            "{err}"
        );
    }

    #[test]
    fn the_defaults_are_a_valid_wired_sim_set() {
        let config = build(None, &[], &[]).unwrap();
        assert_eq!(config.lidar.driver, DriverKind::Sim);
        assert!(config.check_wiring().is_ok());
    }
}

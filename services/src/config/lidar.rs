//! Section `[lidar]`: which driver makes the scans, its device, the
//! sensor's mounting and masks, and their checks.

use std::path::PathBuf;

use controller::config::{InvalidValue, check_positive, check_range};
use serde::{Deserialize, Serialize};

use super::ros2;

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
    /// The scan an RPLIDAR without a scan-mode table runs (firmware before
    /// 1.24); one with a table runs its typical mode or `rplidar_mode`.
    pub scan_mode: RplidarScanMode,
    /// The RPLIDAR scan mode to run, by the name the sensor's scan-mode
    /// table gives it ("Standard", "Express", "Boost", "Sensitivity",
    /// "DenseBoost", ...; `dodger lidar probe --driver rplidar` lists
    /// them); unset: the sensor's typical mode. A name the sensor does not
    /// report is an error at start naming the modes it does.
    pub rplidar_mode: Option<String>,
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
            rplidar_mode: None,
            address: None,
            scip_command: ScipCommand::Md,
            mount: [0.0; 3],
            masks: Vec::new(),
            ros2: ros2::LidarRos2Config::default(),
        }
    }
}

impl LidarConfig {
    /// Checks the keys of `[lidar]` but for `[lidar.ros2]`.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        check_positive("lidar.", "speed", self.speed, 1000.0)?;
        if self.driver == DriverKind::Replay && self.log.is_none() {
            return Err(InvalidValue::new(
                "lidar.",
                "log",
                "none",
                "a recording to replay when lidar.driver = \"replay\"",
            ));
        }
        self.validate_device()
    }

    /// The hardware drivers' keys.
    fn validate_device(&self) -> Result<(), InvalidValue> {
        let lidar = self;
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
        if let Some(name) = &lidar.rplidar_mode
            && (name.trim().is_empty() || name.len() > lidar_drivers::rplidar::MAX_MODE_NAME_LEN)
        {
            return Err(InvalidValue::new(
                "lidar.",
                "rplidar_mode",
                format!("{name:?}"),
                "the name of one of the sensor's scan modes (\"DenseBoost\", \"Sensitivity\", ...), or unset for its typical mode",
            ));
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
}

#[cfg(test)]
mod tests {
    use super::ScipCommand;
    use crate::config::layers::build_from as build;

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
    fn an_rplidar_mode_is_a_name_and_unset_is_the_typical_mode() {
        let config = build(None, &[], &[]).unwrap();
        assert_eq!(config.lidar.rplidar_mode, None);
        let config = build(Some("[lidar]\nrplidar_mode = \"DenseBoost\"\n"), &[], &[]).unwrap();
        assert_eq!(config.lidar.rplidar_mode.as_deref(), Some("DenseBoost"));
        let err = build(Some("[lidar]\nrplidar_mode = \" \"\n"), &[], &[]).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("dodger.toml"), "{text}");
        assert!(text.contains("lidar.rplidar_mode"), "{text}");
        assert!(text.contains("typical mode"), "{text}");
    }
}

//! Section `[actuator]` and `[actuator.odrive]`: the wheel backend, its
//! motor controller's keys, and their checks.

use std::path::PathBuf;

use controller::config::{InvalidValue, check_positive, check_range};
use serde::{Deserialize, Serialize};

use super::ros2;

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
    /// Checks the keys of `[actuator]` but for `[actuator.ros2]`.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        check_range("actuator.", "rate_hz", self.rate_hz, 1.0, 2000.0)?;
        self.validate_hardware("actuator.")
    }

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
        self.validate_reply_and_wheels(prefix)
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
        self.validate_reply_and_wheels(prefix)
    }

    /// The reply timeout, channels and signs, for every hardware backend.
    fn validate_reply_and_wheels(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_range(
            prefix,
            "reply_timeout_ms",
            self.reply_timeout_ms,
            2.0,
            100.0,
        )?;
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

#[cfg(test)]
mod tests {
    use super::BackendKind;
    use crate::config::layers::build_from as build;

    #[test]
    fn a_roboclaw_backend_without_a_port_names_the_key() {
        let err = build(None, &[], &["actuator.backend=\"roboclaw\""]).unwrap_err();
        assert!(err.to_string().contains("actuator.port"), "{err}");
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
    fn a_hardware_backend_key_out_of_range_names_the_key_and_what_is_allowed() {
        // (backend, the offending flag, what the error must say)
        let cases = [
            (
                "roboclaw",
                "actuator.roboclaw_address=12",
                ["actuator.roboclaw_address", "128 <= value <= 135"],
            ),
            (
                "roboclaw",
                "actuator.board_timeout_ms=250",
                ["actuator.board_timeout_ms", "multiple of 100"],
            ),
            (
                "roboclaw",
                "actuator.right_channel=0",
                ["actuator.right_channel", "other channel"],
            ),
            (
                "odrive",
                "actuator.odrive.turns_per_m=-2",
                ["actuator.odrive.turns_per_m", "0 < value <= 10000"],
            ),
            (
                "odrive",
                "actuator.board_timeout_ms=5",
                ["actuator.board_timeout_ms", "10 <= value <= 10000"],
            ),
            (
                "odrive",
                "actuator.right_channel=0",
                ["actuator.right_channel", "other channel"],
            ),
        ];
        for (backend, flag, expected) in cases {
            let backend_flag = format!("actuator.backend=\"{backend}\"");
            let flags = [
                backend_flag.as_str(),
                "actuator.port=\"/dev/ttyACM0\"",
                flag,
            ];
            let err = build(None, &[], &flags).expect_err(flag);
            for text in expected {
                assert!(err.to_string().contains(text), "{backend} {flag}: {err}");
            }
        }
    }
}

//! The actuator's wheels on a Basicmicro RoboClaw (packet serial; the
//! protocol is `wheel_backends::roboclaw`, after "RoboClaw Series User
//! Manual", Basicmicro, Revision 5.7).
//!
//! At connect: the firmware version is read (a wrong or silent device fails
//! here) and the board's serial timeout is set to `actuator.board_timeout_ms`,
//! so the board stops both motors by itself when packets stop coming, even
//! if this whole computer hangs. Each cycle: one drive command (both motors,
//! counts per second) and one read of both encoder counters; the wheel
//! speeds for odometry are the counters' change over the time between
//! reads, so odometry counts what the wheels actually did.
//!
//! A hung-up device, or [`FAILURES_TO_LOSE`] failed cycles in a row (no
//! reply, CRC errors, no acknowledgement), is a lost link: it is closed,
//! logged by name, reported as [`crate::stages::actuator::WheelBackend::fault`], and reopened with
//! bounded backoff ([`super::reconnect`]). Every exchange waits at most
//! `actuator.reply_timeout_ms`, so a dead board costs the loop a bounded
//! time, and nothing is allocated per cycle.

use std::path::PathBuf;

use wheel_backends::roboclaw::count_delta;
use wheel_backends::roboclaw::link::{LinkError, RoboClawLink, Version};
use wheel_backends::serial::SerialPort;

pub use super::reconnect::FAILURES_TO_LOSE;
use super::reconnect::{BoardBackend, LinkHealth};
use crate::config::ActuatorConfig;
use crate::stage::StageError;

/// How the robot's wheels map onto the board's two channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelMap {
    /// Encoder counts (or the board's other unit) per metre of wheel
    /// travel.
    pub counts_per_m: f64,
    /// The channel (0 = M1, 1 = M2) of the left and right wheel.
    pub channels: [usize; 2],
    /// +1 or -1 per wheel (left, right).
    pub signs: [f64; 2],
}

impl WheelMap {
    /// From the `[actuator]` section.
    pub fn new(config: &ActuatorConfig) -> Self {
        Self {
            counts_per_m: config.counts_per_m,
            channels: [
                usize::from(config.left_channel),
                usize::from(config.right_channel),
            ],
            signs: [f64::from(config.left_sign), f64::from(config.right_sign)],
        }
    }

    /// The same wiring with another unit per metre (an ODrive's turns).
    pub fn with_units_per_m(self, units_per_m: f64) -> Self {
        Self {
            counts_per_m: units_per_m,
            ..self
        }
    }

    /// Wheel values (m or m/s, left and right) as channel values in the
    /// board's unit, unrounded.
    pub fn to_channel_units(&self, left_m_s: f64, right_m_s: f64) -> [f64; 2] {
        let mut out = [0.0; 2];
        for (wheel, v) in [left_m_s, right_m_s].into_iter().enumerate() {
            out[self.channels[wheel]] = v * self.signs[wheel] * self.counts_per_m;
        }
        out
    }

    /// Wheel speeds (m/s, left and right) as channel speeds, counts/s.
    pub fn to_channels(&self, left_m_s: f64, right_m_s: f64) -> [i32; 2] {
        self.to_channel_units(left_m_s, right_m_s).map(|units| {
            let counts = units.round();
            // A non-finite speed never reaches here (the watchdog refuses
            // it); saturate anyway rather than wrap.
            if counts.is_finite() {
                counts.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
            } else {
                0
            }
        })
    }

    /// Channel values (counts or counts/s) as wheel values in metres
    /// (left, right).
    pub fn to_wheels(&self, channels: [f64; 2]) -> (f64, f64) {
        let wheel = |w: usize| channels[self.channels[w]] * self.signs[w] / self.counts_per_m;
        (wheel(0), wheel(1))
    }
}

/// The RoboClaw backend.
pub struct RoboClawBackend {
    port: PathBuf,
    baud: u32,
    address: u8,
    board_timeout_tenths: u8,
    reply_timeout_ns: u64,
    map: WheelMap,
    link: Option<RoboClawLink>,
    health: LinkHealth,
    /// The counters and the time of the last read.
    last_counts: Option<([u32; 2], u64)>,
}

impl RoboClawBackend {
    /// A backend for the board `config` describes; it connects on the first
    /// cycle (and reconnects after a loss), so a board that is not there yet
    /// is a named fault and stopped wheels, not a failed start.
    pub fn new(config: &ActuatorConfig) -> Self {
        Self {
            port: config.port.clone().unwrap_or_default(),
            baud: config.baud,
            address: config.roboclaw_address,
            board_timeout_tenths: (config.board_timeout_ms / 100.0).round().clamp(1.0, 255.0) as u8,
            reply_timeout_ns: (config.reply_timeout_ms * 1e6) as u64,
            map: WheelMap::new(config),
            link: None,
            health: LinkHealth::new(),
            last_counts: None,
        }
    }

    /// Links lost since start.
    pub fn links_lost(&self) -> u64 {
        self.health.links_lost()
    }

    /// The link's error counters, while connected.
    pub fn counters(&self) -> Option<wheel_backends::roboclaw::link::LinkCounters> {
        self.link.as_ref().map(RoboClawLink::counters)
    }

    /// Opens the port and does the handshake: version, serial timeout,
    /// encoder baseline.
    fn connect(&mut self, now_ns: u64) -> Result<Version, String> {
        let port = SerialPort::open(&self.port, self.baud).map_err(|e| e.to_string())?;
        let mut link = RoboClawLink::new(port, self.address, self.reply_timeout_ns);
        let version = link
            .read_version()
            .map_err(|e| format!("reading the firmware version: {e}"))?;
        link.set_serial_timeout(self.board_timeout_tenths)
            .map_err(|e| format!("setting the serial timeout: {e}"))?;
        let (m1, m2) = link
            .read_encoders()
            .map_err(|e| format!("reading the encoders: {e}"))?;
        self.last_counts = Some(([m1, m2], now_ns));
        self.link = Some(link);
        Ok(version)
    }

    fn lose(&mut self, error: &LinkError, now_ns: u64) {
        self.link = None;
        self.last_counts = None;
        self.health.lost(error.name(), now_ns);
        tracing::warn!(
            port = %self.port.display(),
            fault = error.name(),
            "wheel link lost: {error}; the board's own timeout stops the motors; reconnecting"
        );
    }

    /// One cycle on a connected link.
    fn exchange(&mut self, left_m_s: f64, right_m_s: f64) -> Result<(), LinkError> {
        let Some(link) = self.link.as_mut() else {
            return Ok(());
        };
        let [m1, m2] = self.map.to_channels(left_m_s, right_m_s);
        link.drive_speeds(m1, m2)?;
        let (c1, c2) = link.read_encoders()?;
        let read_ns = wheel_backends::serial::monotonic_ns();
        if let Some((before, before_ns)) = self.last_counts {
            let dt_s = read_ns.saturating_sub(before_ns) as f64 * 1e-9;
            if dt_s > 0.0 {
                let delta = [
                    count_delta(before[0], c1) as f64 / dt_s,
                    count_delta(before[1], c2) as f64 / dt_s,
                ];
                let (l, r) = self.map.to_wheels(delta);
                self.health.measured(l, r, read_ns);
            }
        }
        self.last_counts = Some(([c1, c2], read_ns));
        Ok(())
    }
}

impl BoardBackend for RoboClawBackend {
    fn drive(&mut self, left_m_s: f64, right_m_s: f64, now_ns: u64) -> Result<(), StageError> {
        if self.link.is_none() {
            if !self.health.connect_due(now_ns) {
                return Ok(());
            }
            match self.connect(now_ns) {
                Ok(version) => {
                    self.health.connected();
                    tracing::info!(
                        port = %self.port.display(),
                        version = version.as_str(),
                        board_timeout_ms = u32::from(self.board_timeout_tenths) * 100,
                        "wheel link up"
                    );
                }
                Err(reason) => {
                    self.health.connect_failed(now_ns, &self.port, &reason);
                    return Ok(());
                }
            }
        }
        match self.exchange(left_m_s, right_m_s) {
            Ok(()) => self.health.cycle_ok(),
            Err(error) => {
                if self.health.cycle_failed(&error) {
                    self.lose(&error, now_ns);
                }
            }
        }
        Ok(())
    }

    fn health(&self) -> &LinkHealth {
        &self.health
    }

    fn health_mut(&mut self) -> &mut LinkHealth {
        &mut self.health
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wheels_map_onto_channels_with_their_signs_and_back() {
        let map = WheelMap {
            counts_per_m: 1000.0,
            channels: [1, 0],
            signs: [1.0, -1.0],
        };
        assert_eq!(map.to_channels(0.5, 0.25), [-250, 500]);
        assert_eq!(map.to_wheels([-250.0, 500.0]), (0.5, 0.25));
    }
}

//! The actuator's wheels on a two-axis ODrive (the ASCII protocol of
//! firmware 0.5.x; the protocol is `wheel_backends::odrive`, after the
//! ODrive documentation's "ASCII Protocol" page).
//!
//! At connect: the firmware version is read (a silent device, another
//! device or another firmware series fails here); each axis' watchdog is
//! disabled and its error register read: a watchdog expiry (the last run's
//! link was lost) and an arming refused after it are cleared, any other
//! error is a failed connect naming it, to be cleared on the board once
//! its cause is fixed. Then each axis is set to velocity
//! control with its setpoints passed through, the board's watchdog timeout
//! set to `actuator.board_timeout_ms`, fed, enabled, and the axis put in
//! closed-loop control; the connect waits until both axes report it.
//!
//! Each cycle is one burst: both velocity setpoints (turns/s, from
//! `actuator.odrive.turns_per_m`), both watchdogs fed (`u`), both axes'
//! feedback (`f`), and one axis' error register, the axes taking turns.
//! The wheel speeds for odometry are the positions' change over the time
//! between reads, so odometry counts what the wheels actually did.
//!
//! An axis error stops both axes and is a lost link named by the error
//! (`WATCHDOG_TIMER_EXPIRED`, `OVER_TEMP`, ...). A hung-up device, or
//! [`FAILURES_TO_LOSE`] failed cycles in a row (no reply, checksum errors,
//! malformed replies), is a lost link too: it is closed, logged by name,
//! reported as [`crate::stages::actuator::WheelBackend::fault`], and reopened with bounded backoff
//! ([`super::reconnect`]); meanwhile the board's watchdog, no longer fed,
//! stops the motors even if this whole computer hangs. When the backend is
//! dropped (the actuator stops), both axes are set idle and their watchdogs
//! disabled. Every exchange waits at most `actuator.reply_timeout_ms`, and
//! nothing is allocated per cycle.

use std::path::PathBuf;

use wheel_backends::odrive::errors::{
    INVALID_STATE, WATCHDOG_TIMER_EXPIRED, axis_error_name, axis_error_names,
};
use wheel_backends::odrive::link::{FirmwareVersion, LinkError, OdriveLink};
use wheel_backends::odrive::{
    AXES, AXIS_STATE_CLOSED_LOOP_CONTROL, AXIS_STATE_IDLE, CONTROL_MODE_VELOCITY_CONTROL,
    INPUT_MODE_PASSTHROUGH, Value,
};
use wheel_backends::serial::{SerialPort, monotonic_ns};

pub use super::reconnect::FAILURES_TO_LOSE;
use super::reconnect::{BoardBackend, LinkHealth};
use super::roboclaw::WheelMap;
use crate::config::ActuatorConfig;
use crate::stage::StageError;

/// Longest wait at connect for both axes to enter closed-loop control, ns.
pub const ARM_TIMEOUT_NS: u64 = 1_000_000_000;

/// Axis errors a connect clears: a watchdog expiry (an earlier link was
/// lost) and the refused arming that may follow it. Anything else has a
/// cause on the board that must be fixed first.
const CLEARED_AT_CONNECT: u32 = WATCHDOG_TIMER_EXPIRED | INVALID_STATE;

/// The firmware series this backend speaks: 0.5.x.
const FIRMWARE_SERIES: (u32, u32) = (0, 5);

/// Why a connect failed, for its log line.
type ConnectError = String;

/// The ODrive backend.
pub struct OdriveBackend {
    port: PathBuf,
    baud: u32,
    watchdog_timeout_s: f64,
    reply_timeout_ns: u64,
    map: WheelMap,
    link: Option<OdriveLink>,
    health: LinkHealth,
    error_axis: u8,
    /// Both axes' positions, turns, and the time of their read.
    last_positions: Option<([f64; AXES], u64)>,
    firmware: Option<FirmwareVersion>,
}

impl OdriveBackend {
    /// A backend for the board `config` describes; it connects on the first
    /// cycle (and reconnects after a loss), so a board that is not there yet
    /// is a named fault and stopped wheels, not a failed start.
    pub fn new(config: &ActuatorConfig) -> Self {
        Self {
            port: config.port.clone().unwrap_or_default(),
            baud: config.baud,
            watchdog_timeout_s: config.board_timeout_ms * 1e-3,
            reply_timeout_ns: (config.reply_timeout_ms * 1e6) as u64,
            map: WheelMap::new(config).with_units_per_m(config.odrive.turns_per_m),
            link: None,
            health: LinkHealth::new(),
            error_axis: 0,
            last_positions: None,
            firmware: None,
        }
    }

    /// Links lost since start.
    pub fn links_lost(&self) -> u64 {
        self.health.links_lost()
    }

    /// The link's counters, while connected.
    pub fn counters(&self) -> Option<wheel_backends::odrive::link::LinkCounters> {
        self.link.as_ref().map(OdriveLink::counters)
    }

    /// The firmware version of the board last connected.
    pub fn firmware(&self) -> Option<FirmwareVersion> {
        self.firmware
    }

    /// Opens the port and does the handshake (see the module's doc).
    fn connect(&mut self) -> Result<FirmwareVersion, ConnectError> {
        let port = SerialPort::open(&self.port, self.baud).map_err(|e| e.to_string())?;
        let mut link = OdriveLink::new(port, self.reply_timeout_ns);
        let step = |what: &'static str| move |e: LinkError| format!("{what}: {e}");
        link.end_partial_line()
            .map_err(step("ending a partial line"))?;
        let version = link
            .firmware_version()
            .map_err(step("reading the firmware version"))?;
        if (version.major, version.minor) != FIRMWARE_SERIES {
            return Err(format!(
                "firmware {version}: this backend speaks the ASCII protocol of firmware 0.5.x"
            ));
        }
        for axis in 0..AXES as u8 {
            let a = Some(axis);
            // A watchdog left enabled by an earlier link would expire again
            // the moment its expiry is cleared.
            link.write_checked("axis{axis}.config.enable_watchdog", a, Value::Int(0))
                .map_err(step("disabling the watchdog"))?;
            let error = link
                .read_int("axis{axis}.error", a)
                .map_err(step("reading an axis error"))?;
            if error & !CLEARED_AT_CONNECT != 0 {
                let names: Vec<&str> = axis_error_names(error).collect();
                return Err(format!(
                    "axis{axis} reports {}: clear it on the board once its cause is fixed",
                    names.join(", ")
                ));
            }
            if error != 0 {
                tracing::info!(
                    axis,
                    error = axis_error_name(error),
                    "clearing what an earlier link left"
                );
                link.write_checked("axis{axis}.error", a, Value::Int(0))
                    .map_err(step("clearing the axis error"))?;
            }
            for (name, value) in [
                (
                    "axis{axis}.controller.config.control_mode",
                    Value::Int(CONTROL_MODE_VELOCITY_CONTROL),
                ),
                (
                    "axis{axis}.controller.config.input_mode",
                    Value::Int(INPUT_MODE_PASSTHROUGH),
                ),
                (
                    "axis{axis}.config.watchdog_timeout",
                    Value::Float(self.watchdog_timeout_s),
                ),
            ] {
                link.write_checked(name, a, value)
                    .map_err(step("configuring an axis"))?;
            }
        }
        // Fed first: a watchdog enabled unfed expires at once.
        link.cycle([0.0; AXES], 0)
            .map_err(step("zeroing the setpoints"))?;
        for axis in 0..AXES as u8 {
            link.write_checked(
                "axis{axis}.config.enable_watchdog",
                Some(axis),
                Value::Int(1),
            )
            .map_err(step("enabling the watchdog"))?;
        }
        link.write_unchecked(&[
            (
                "axis{axis}.requested_state",
                Some(0),
                Value::Int(AXIS_STATE_CLOSED_LOOP_CONTROL),
            ),
            (
                "axis{axis}.requested_state",
                Some(1),
                Value::Int(AXIS_STATE_CLOSED_LOOP_CONTROL),
            ),
        ])
        .map_err(step("requesting closed-loop control"))?;
        let deadline = monotonic_ns() + ARM_TIMEOUT_NS;
        let mut armed = [false; AXES];
        let mut axis = 0u8;
        let feedback = loop {
            let feedback = link
                .cycle([0.0; AXES], axis)
                .map_err(step("waiting for closed-loop control"))?;
            if feedback.axis_error != 0 {
                return Err(format!(
                    "axis{axis} did not enter closed-loop control: {}",
                    axis_error_name(feedback.axis_error)
                ));
            }
            let state = link
                .read_int("axis{axis}.current_state", Some(axis))
                .map_err(step("reading an axis state"))?;
            armed[usize::from(axis)] = state == AXIS_STATE_CLOSED_LOOP_CONTROL;
            if armed.iter().all(|&a| a) {
                break feedback;
            }
            if monotonic_ns() >= deadline {
                return Err(format!(
                    "axis{axis} stays in state {state}, not closed-loop control ({AXIS_STATE_CLOSED_LOOP_CONTROL})"
                ));
            }
            axis = (axis + 1) % AXES as u8;
        };
        self.last_positions = Some((feedback.axes.map(|(pos, _)| pos), monotonic_ns()));
        self.link = Some(link);
        Ok(version)
    }

    /// Best effort, the link may be garbled: both setpoints zero, both axes
    /// idle, the watchdogs off (a stopped board should not report expiries).
    fn idle_axes(link: &mut OdriveLink) {
        let mut writes = [("", None, Value::Int(0)); 3 * AXES];
        for axis in 0..AXES {
            let a = Some(axis as u8);
            writes[3 * axis] = ("axis{axis}.controller.input_vel", a, Value::Float(0.0));
            writes[3 * axis + 1] = ("axis{axis}.requested_state", a, Value::Int(AXIS_STATE_IDLE));
            writes[3 * axis + 2] = ("axis{axis}.config.enable_watchdog", a, Value::Int(0));
        }
        let _ = link.write_unchecked(&writes);
    }

    fn lose(&mut self, name: &'static str, reason: &dyn std::fmt::Display, now_ns: u64) {
        if let Some(mut link) = self.link.take() {
            // Stopped at once, rather than at the watchdog's timeout.
            let _ = link.write_unchecked(&[
                (
                    "axis{axis}.controller.input_vel",
                    Some(0),
                    Value::Float(0.0),
                ),
                (
                    "axis{axis}.controller.input_vel",
                    Some(1),
                    Value::Float(0.0),
                ),
            ]);
        }
        self.last_positions = None;
        self.health.lost(name, now_ns);
        tracing::warn!(
            port = %self.port.display(),
            fault = name,
            "wheel link lost: {reason}; the board's watchdog stops the motors; reconnecting"
        );
    }

    /// One cycle on a connected link; an axis error comes back as its value.
    fn exchange(&mut self, left_m_s: f64, right_m_s: f64) -> Result<u32, LinkError> {
        let Some(link) = self.link.as_mut() else {
            return Ok(0);
        };
        let turns_s = self.map.to_channel_units(left_m_s, right_m_s);
        let axis = self.error_axis;
        self.error_axis = (axis + 1) % AXES as u8;
        let feedback = link.cycle(turns_s, axis)?;
        let read_ns = monotonic_ns();
        let positions = feedback.axes.map(|(pos, _)| pos);
        if let Some((before, before_ns)) = self.last_positions {
            let dt_s = read_ns.saturating_sub(before_ns) as f64 * 1e-9;
            if dt_s > 0.0 {
                let rates = [
                    (positions[0] - before[0]) / dt_s,
                    (positions[1] - before[1]) / dt_s,
                ];
                let (l, r) = self.map.to_wheels(rates);
                self.health.measured(l, r, read_ns);
            }
        }
        self.last_positions = Some((positions, read_ns));
        Ok(feedback.axis_error)
    }
}

impl BoardBackend for OdriveBackend {
    fn drive(&mut self, left_m_s: f64, right_m_s: f64, now_ns: u64) -> Result<(), StageError> {
        if self.link.is_none() {
            if !self.health.connect_due(now_ns) {
                return Ok(());
            }
            match self.connect() {
                Ok(version) => {
                    self.health.connected();
                    self.firmware = Some(version);
                    tracing::info!(
                        port = %self.port.display(),
                        firmware = %version,
                        watchdog_timeout_ms = self.watchdog_timeout_s * 1e3,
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
            Ok(0) => self.health.cycle_ok(),
            Ok(axis_error) => {
                let name = axis_error_name(axis_error);
                if let Some(link) = self.link.as_mut() {
                    Self::idle_axes(link);
                }
                self.lose(
                    name,
                    &format_args!("axis error {name} ({axis_error:#x})"),
                    now_ns,
                );
            }
            Err(error) => {
                if self.health.cycle_failed(&error) {
                    self.lose(error.name(), &error, now_ns);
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

impl Drop for OdriveBackend {
    fn drop(&mut self) {
        if let Some(link) = self.link.as_mut() {
            Self::idle_axes(link);
        }
    }
}

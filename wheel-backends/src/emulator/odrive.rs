//! An emulated two-axis ODrive speaking the ASCII protocol of firmware
//! 0.5.x (see [`crate::odrive`]): lines end at `\r`, `\n` or `!`, a line
//! with a wrong checksum is dropped without a word, a checksummed command
//! gets a checksummed reply, unknown properties and commands are refused
//! with the board's texts. Each axis has the board's watchdog: once
//! enabled, an axis not fed (`u`, `v`) within `config.watchdog_timeout`
//! gets `WATCHDOG_TIMER_EXPIRED` and goes idle, its motor stopped. The
//! encoders count what the wheels actually did, fed in by the caller.

use core::fmt::Write as _;

use crate::odrive::errors::WATCHDOG_TIMER_EXPIRED;
use crate::odrive::{
    AXES, AXIS_STATE_CLOSED_LOOP_CONTROL, AXIS_STATE_IDLE, CONTROL_MODE_VELOCITY_CONTROL,
    INPUT_MODE_PASSTHROUGH, MAX_LINE_LEN, SliceWriter, checksum,
};

use super::pty::{EmulatorError, Pty};

/// The firmware version the emulated board reports.
pub const EMULATED_FIRMWARE: (u32, u32, u32) = (0, 5, 6);
/// The hardware version it reports (an ODrive v3.6, 56 V).
pub const EMULATED_HARDWARE: (u32, u32, u32) = (3, 6, 56);
/// The bus voltage it reports, V.
pub const EMULATED_VBUS_V: f64 = 24.0;

/// Room for one reply line with its checksum and line end.
const REPLY_CAPACITY: usize = 80;
/// Room for all the replies to one read of the pty.
const OUT_CAPACITY: usize = 4096;

/// One emulated axis.
#[derive(Debug, Clone, Copy)]
struct Axis {
    error: u32,
    state: u32,
    control_mode: u32,
    input_mode: u32,
    input_vel_turns_s: f64,
    watchdog_timeout_s: f64,
    watchdog_enabled: bool,
    last_feed_ns: Option<u64>,
    pos_turns: f64,
    vel_turns_s: f64,
}

impl Axis {
    const POWER_UP: Self = Self {
        error: 0,
        state: AXIS_STATE_IDLE,
        control_mode: 3,
        input_mode: INPUT_MODE_PASSTHROUGH,
        input_vel_turns_s: 0.0,
        watchdog_timeout_s: 0.0,
        watchdog_enabled: false,
        last_feed_ns: None,
        pos_turns: 0.0,
        vel_turns_s: 0.0,
    };

    fn check_watchdog(&mut self, now_ns: u64) {
        if !self.watchdog_enabled {
            return;
        }
        let timeout_ns = (self.watchdog_timeout_s.max(0.0) * 1e9) as u64;
        let starved = self
            .last_feed_ns
            .is_none_or(|fed| now_ns.saturating_sub(fed) > timeout_ns);
        if starved {
            self.error |= WATCHDOG_TIMER_EXPIRED;
            self.state = AXIS_STATE_IDLE;
        }
    }

    fn driven_turns_s(&self) -> f64 {
        let running = self.state == AXIS_STATE_CLOSED_LOOP_CONTROL
            && self.error == 0
            && self.control_mode == CONTROL_MODE_VELOCITY_CONTROL;
        if running { self.input_vel_turns_s } else { 0.0 }
    }
}

/// The board's protocol logic and axes, without I/O.
#[derive(Debug, Clone)]
pub struct OdriveBoard {
    line: [u8; MAX_LINE_LEN],
    len: usize,
    overflowed: bool,
    axes: [Axis; AXES],
    lines: u64,
    checksum_errors: u64,
    reply: [u8; REPLY_CAPACITY],
    reply_len: usize,
}

impl Default for OdriveBoard {
    fn default() -> Self {
        Self::new()
    }
}

impl OdriveBoard {
    /// A board as after power-up: both axes idle, no errors, watchdogs off.
    pub fn new() -> Self {
        Self {
            line: [0; MAX_LINE_LEN],
            len: 0,
            overflowed: false,
            axes: [Axis::POWER_UP; AXES],
            lines: 0,
            checksum_errors: 0,
            reply: [0; REPLY_CAPACITY],
            reply_len: 0,
        }
    }

    /// Command lines taken.
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// Lines dropped for their checksum.
    pub fn checksum_errors(&self) -> u64 {
        self.checksum_errors
    }

    /// An axis' error register.
    pub fn axis_error(&self, axis: usize) -> u32 {
        self.axes[axis].error
    }

    /// An axis' state (1 idle, 8 closed loop).
    pub fn axis_state(&self, axis: usize) -> u32 {
        self.axes[axis].state
    }

    /// Whether an axis' watchdog is enabled.
    pub fn watchdog_enabled(&self, axis: usize) -> bool {
        self.axes[axis].watchdog_enabled
    }

    /// An axis' watchdog timeout, s.
    pub fn watchdog_timeout_s(&self, axis: usize) -> f64 {
        self.axes[axis].watchdog_timeout_s
    }

    /// The velocities the motors turn at now, turns/s: the setpoints of
    /// the axes in closed-loop velocity control without errors, else zero.
    /// Runs the watchdogs first.
    pub fn motor_turns_s(&mut self, now_ns: u64) -> [f64; AXES] {
        for axis in &mut self.axes {
            axis.check_watchdog(now_ns);
        }
        [self.axes[0].driven_turns_s(), self.axes[1].driven_turns_s()]
    }

    /// Advances the encoders by what the wheels did: `turns_s` each for
    /// `dt_s`.
    pub fn advance_encoders(&mut self, turns_s: [f64; AXES], dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        for (axis, &v) in self.axes.iter_mut().zip(&turns_s) {
            if v.is_finite() {
                axis.pos_turns += v * dt_s;
                axis.vel_turns_s = v;
            }
        }
    }

    /// Takes one byte received at `now_ns`; returns the reply to send, if
    /// the byte ended a line that has one.
    pub fn receive(&mut self, byte: u8, now_ns: u64) -> Option<&[u8]> {
        if matches!(byte, b'\r' | b'\n' | b'!') {
            let len = std::mem::take(&mut self.len);
            if std::mem::take(&mut self.overflowed) || len == 0 {
                return None;
            }
            let mut line = [0u8; MAX_LINE_LEN];
            line[..len].copy_from_slice(&self.line[..len]);
            self.reply_len = 0;
            self.process(&line[..len], now_ns);
            return (self.reply_len > 0).then_some(&self.reply[..self.reply_len]);
        }
        if self.len == MAX_LINE_LEN {
            self.overflowed = true;
            self.len = 0;
        }
        if !self.overflowed {
            self.line[self.len] = byte;
            self.len += 1;
        }
        None
    }

    fn process(&mut self, line: &[u8], now_ns: u64) {
        // A comment ends the command; a checksum follows a `*`.
        let line = match line.iter().position(|&b| b == b';') {
            Some(at) => &line[..at],
            None => line,
        };
        let (text, with_checksum) = match line.iter().position(|&b| b == b'*') {
            Some(star) => {
                let received = std::str::from_utf8(&line[star + 1..])
                    .ok()
                    .and_then(|s| s.trim().parse::<u16>().ok());
                if received != Some(u16::from(checksum(&line[..star]))) {
                    self.checksum_errors += 1;
                    return;
                }
                (&line[..star], true)
            }
            None => (line, false),
        };
        let Ok(text) = std::str::from_utf8(text) else {
            self.respond("unknown command", with_checksum);
            return;
        };
        self.lines += 1;
        let mut words = text.split_ascii_whitespace();
        let Some(command) = words.next() else {
            return;
        };
        let mut out = [0u8; REPLY_CAPACITY];
        let mut w = SliceWriter {
            out: &mut out,
            len: 0,
        };
        match command {
            "v" | "u" | "f" => {
                let axis = words.next().and_then(|a| a.parse::<usize>().ok());
                let Some(axis) = axis else {
                    self.respond("invalid command format", with_checksum);
                    return;
                };
                if axis >= AXES {
                    let _ = write!(w, "invalid motor {axis}");
                } else {
                    let a = &mut self.axes[axis];
                    match command {
                        "v" => match words.next().map(str::parse::<f64>) {
                            Some(Ok(v)) => {
                                a.control_mode = CONTROL_MODE_VELOCITY_CONTROL;
                                a.input_vel_turns_s = v;
                                a.last_feed_ns = Some(now_ns);
                            }
                            _ => {
                                let _ = w.write_str("invalid command format");
                            }
                        },
                        "u" => a.last_feed_ns = Some(now_ns),
                        _ => {
                            let _ = write!(w, "{:.6} {:.6}", a.pos_turns, a.vel_turns_s);
                        }
                    }
                }
            }
            "r" => match words.next().and_then(|name| self.read(name, &mut w)) {
                Some(()) => {}
                None => {
                    w.len = 0;
                    let _ = w.write_str("invalid property");
                }
            },
            "w" => {
                let (name, value) = (words.next(), words.next());
                match (name, value) {
                    (Some(name), Some(value)) => match self.write(name, value, now_ns) {
                        Ok(()) => {}
                        Err(text) => {
                            let _ = w.write_str(text);
                        }
                    },
                    _ => {
                        let _ = w.write_str("invalid command format");
                    }
                }
            }
            _ => {
                let _ = w.write_str("unknown command");
            }
        }
        let len = w.len;
        if len > 0 {
            let mut text = [0u8; REPLY_CAPACITY];
            text[..len].copy_from_slice(&out[..len]);
            if let Ok(t) = std::str::from_utf8(&text[..len]) {
                self.respond(t, with_checksum);
            }
        }
    }

    fn respond(&mut self, text: &str, with_checksum: bool) {
        let mut w = SliceWriter {
            out: &mut self.reply,
            len: 0,
        };
        let _ = w.write_str(text);
        if with_checksum {
            let _ = write!(w, "*{}", checksum(text.as_bytes()));
        }
        let _ = w.write_str("\r\n");
        self.reply_len = w.len;
    }

    /// Writes property `name`'s value; `None` for an unknown property.
    fn read(&self, name: &str, w: &mut SliceWriter<'_>) -> Option<()> {
        let (major, minor, revision) = EMULATED_FIRMWARE;
        let (hw_major, hw_minor, hw_variant) = EMULATED_HARDWARE;
        let written = match name {
            "fw_version_major" => write!(w, "{major}"),
            "fw_version_minor" => write!(w, "{minor}"),
            "fw_version_revision" => write!(w, "{revision}"),
            "fw_version_unreleased" => write!(w, "0"),
            "hw_version_major" => write!(w, "{hw_major}"),
            "hw_version_minor" => write!(w, "{hw_minor}"),
            "hw_version_variant" => write!(w, "{hw_variant}"),
            "vbus_voltage" => write!(w, "{EMULATED_VBUS_V:.6}"),
            _ => {
                let (axis, property) = axis_property(name)?;
                let a = &self.axes[axis];
                match property {
                    "error" => write!(w, "{}", a.error),
                    "current_state" => write!(w, "{}", a.state),
                    "requested_state" => write!(w, "0"),
                    "config.watchdog_timeout" => write!(w, "{:.6}", a.watchdog_timeout_s),
                    "config.enable_watchdog" => write!(w, "{}", u8::from(a.watchdog_enabled)),
                    "controller.config.control_mode" => write!(w, "{}", a.control_mode),
                    "controller.config.input_mode" => write!(w, "{}", a.input_mode),
                    "controller.input_vel" => write!(w, "{:.6}", a.input_vel_turns_s),
                    "encoder.pos_estimate" => write!(w, "{:.6}", a.pos_turns),
                    "encoder.vel_estimate" => write!(w, "{:.6}", a.vel_turns_s),
                    _ => return None,
                }
            }
        };
        written.ok()
    }

    /// Sets property `name` to `value`; the board's refusal text if not.
    fn write(&mut self, name: &str, value: &str, now_ns: u64) -> Result<(), &'static str> {
        let (axis, property) = axis_property(name).ok_or("invalid property")?;
        let number = value.parse::<f64>().map_err(|_| "invalid value")?;
        let int = || {
            (number >= 0.0 && number.fract() == 0.0 && number <= f64::from(u32::MAX))
                .then_some(number as u32)
                .ok_or("invalid value")
        };
        let a = &mut self.axes[axis];
        match property {
            "error" => a.error = int()?,
            "requested_state" => match int()? {
                AXIS_STATE_IDLE => a.state = AXIS_STATE_IDLE,
                AXIS_STATE_CLOSED_LOOP_CONTROL => {
                    // A board with an error refuses to arm, and says so in
                    // the error register.
                    a.check_watchdog(now_ns);
                    if a.error == 0 {
                        a.state = AXIS_STATE_CLOSED_LOOP_CONTROL;
                    } else {
                        a.error |= 0x1;
                    }
                }
                _ => a.error |= 0x1,
            },
            "config.watchdog_timeout" => a.watchdog_timeout_s = number,
            "config.enable_watchdog" => a.watchdog_enabled = int()? != 0,
            "controller.config.control_mode" => a.control_mode = int()?,
            "controller.config.input_mode" => a.input_mode = int()?,
            "controller.input_vel" => a.input_vel_turns_s = number,
            _ => return Err("invalid property"),
        }
        Ok(())
    }
}

/// `axis0.error` as `(0, "error")`.
fn axis_property(name: &str) -> Option<(usize, &str)> {
    let rest = name.strip_prefix("axis")?;
    let (axis, property) = rest.split_once('.')?;
    let axis = axis.parse::<usize>().ok().filter(|&a| a < AXES)?;
    Some((axis, property))
}

/// An [`OdriveBoard`] on a [`Pty`].
#[derive(Debug)]
pub struct EmulatedOdrive {
    pty: Pty,
    /// The board.
    pub board: OdriveBoard,
    /// The line is cut: bytes in both directions are lost (a broken cable,
    /// a board that stops answering).
    pub cut: bool,
    /// This many of the next reply lines get one character changed on the
    /// line (noise).
    pub corrupt_replies: u32,
}

impl EmulatedOdrive {
    /// A board behind a new pty linked at `link`.
    pub fn create(link: &std::path::Path) -> Result<Self, EmulatorError> {
        Ok(Self {
            pty: Pty::create(link)?,
            board: OdriveBoard::new(),
            cut: false,
            corrupt_replies: 0,
        })
    }

    /// The pty.
    pub fn pty(&self) -> &Pty {
        &self.pty
    }

    /// Serves the line: waits up to `timeout_ms` for bytes, takes them and
    /// answers the lines they end, all replies in one write.
    pub fn serve(&mut self, timeout_ms: u16) -> Result<(), EmulatorError> {
        let mut buf = [0u8; 512];
        let n = self.pty.read(&mut buf, timeout_ms)?;
        if self.cut {
            return Ok(());
        }
        let now = crate::serial::monotonic_ns();
        let mut out = [0u8; OUT_CAPACITY];
        let mut len = 0;
        for &b in &buf[..n] {
            if let Some(reply) = self.board.receive(b, now) {
                if len + reply.len() > out.len() {
                    continue;
                }
                out[len..len + reply.len()].copy_from_slice(reply);
                if self.corrupt_replies > 0 {
                    self.corrupt_replies -= 1;
                    out[len] ^= 0x01;
                }
                len += reply.len();
            }
        }
        self.pty.write(&out[..len])
    }

    /// Sends `bytes` down the line as they are (garbage, noise).
    pub fn inject(&self, bytes: &[u8]) -> Result<(), EmulatorError> {
        self.pty.write(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::odrive::{Command, CommandLine, Value, parse_feedback, parse_int};

    const MS: u64 = 1_000_000;

    fn send(board: &mut OdriveBoard, commands: &[Command<'_>], now_ns: u64) -> Vec<Vec<u8>> {
        let mut lines = CommandLine::new();
        for &c in commands {
            assert!(lines.push(c, true));
        }
        let mut replies = Vec::new();
        for &b in lines.as_bytes() {
            if let Some(reply) = board.receive(b, now_ns) {
                let text = reply.strip_suffix(b"\r\n").expect("a line end");
                replies.push(text.to_vec());
            }
        }
        replies
    }

    fn arm(board: &mut OdriveBoard, now_ns: u64) {
        for axis in 0..2 {
            let a = Some(axis);
            send(
                board,
                &[
                    Command::Write {
                        name: "axis{axis}.config.watchdog_timeout",
                        axis: a,
                        value: Value::Float(0.2),
                    },
                    Command::FeedWatchdog { axis },
                    Command::Write {
                        name: "axis{axis}.config.enable_watchdog",
                        axis: a,
                        value: Value::Int(1),
                    },
                    Command::Write {
                        name: "axis{axis}.requested_state",
                        axis: a,
                        value: Value::Int(AXIS_STATE_CLOSED_LOOP_CONTROL),
                    },
                ],
                now_ns,
            );
        }
    }

    #[test]
    fn velocity_setpoints_drive_armed_axes_and_feedback_reads_the_encoders() {
        let mut board = OdriveBoard::new();
        arm(&mut board, 0);
        send(
            &mut board,
            &[
                Command::Velocity {
                    axis: 0,
                    turns_s: 2.0,
                },
                Command::Velocity {
                    axis: 1,
                    turns_s: -1.0,
                },
            ],
            MS,
        );
        assert_eq!(board.motor_turns_s(2 * MS), [2.0, -1.0]);
        board.advance_encoders([2.0, -1.0], 0.5);
        let replies = send(&mut board, &[Command::Feedback { axis: 1 }], 3 * MS);
        assert_eq!(parse_feedback(&replies[0]), Ok((-0.5, -1.0)));
    }

    #[test]
    fn a_starved_watchdog_stops_the_axis_with_its_error() {
        let mut board = OdriveBoard::new();
        arm(&mut board, 0);
        send(
            &mut board,
            &[Command::Velocity {
                axis: 0,
                turns_s: 1.0,
            }],
            0,
        );
        send(&mut board, &[Command::FeedWatchdog { axis: 1 }], 150 * MS);
        assert_eq!(board.motor_turns_s(190 * MS), [1.0, 0.0]);
        assert_eq!(board.motor_turns_s(201 * MS), [0.0, 0.0]);
        let replies = send(
            &mut board,
            &[Command::Read {
                name: "axis{axis}.error",
                axis: Some(0),
            }],
            202 * MS,
        );
        assert_eq!(parse_int(&replies[0]), Ok(WATCHDOG_TIMER_EXPIRED));
        assert_eq!(board.axis_state(0), AXIS_STATE_IDLE);
    }

    #[test]
    fn enabling_the_watchdog_unfed_trips_it_at_once() {
        let mut board = OdriveBoard::new();
        send(
            &mut board,
            &[Command::Write {
                name: "axis{axis}.config.enable_watchdog",
                axis: Some(0),
                value: Value::Int(1),
            }],
            0,
        );
        board.motor_turns_s(MS);
        assert_eq!(board.axis_error(0), WATCHDOG_TIMER_EXPIRED);
    }

    #[test]
    fn a_line_with_a_wrong_checksum_is_dropped_silently() {
        let mut board = OdriveBoard::new();
        let mut out = Vec::new();
        for &b in b"f 0*1\n" {
            if let Some(r) = board.receive(b, 0) {
                out.extend_from_slice(r);
            }
        }
        assert!(out.is_empty());
        assert_eq!(board.checksum_errors(), 1);
    }

    #[test]
    fn unknown_properties_and_commands_are_refused_in_the_boards_words() {
        let mut board = OdriveBoard::new();
        let replies = send(
            &mut board,
            &[
                Command::Read {
                    name: "axis0.no_such_thing",
                    axis: None,
                },
                Command::Feedback { axis: 7 },
            ],
            0,
        );
        let text = |r: &[u8]| {
            String::from_utf8(r.to_vec())
                .unwrap()
                .split('*')
                .next()
                .unwrap()
                .to_string()
        };
        assert_eq!(text(&replies[0]), "invalid property");
        assert_eq!(text(&replies[1]), "invalid motor 7");
        let mut plain = Vec::new();
        for &b in b"x\n" {
            if let Some(r) = board.receive(b, 0) {
                plain.extend_from_slice(r);
            }
        }
        assert_eq!(plain, b"unknown command\r\n");
    }
}

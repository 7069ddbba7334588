//! The ODrive ASCII protocol, as the ODrive documentation's "ASCII
//! Protocol" page for firmware 0.5.x describes it.
//!
//! A command is one line of text: `command *checksum ; comment`, ended by a
//! line feed (the board also ends a line at a carriage return or `!`). The
//! checksum is optional: the XOR of every byte before the `*`, written in
//! decimal. The board drops a line whose checksum does not match without a
//! word, and answers a line that carried a checksum with a checksummed
//! reply; replies end with `\r\n`. The commands used here:
//!
//! - `v axis velocity torque_ff`: velocity setpoint, turns/s (and torque
//!   feed-forward, Nm); no reply. It also feeds the axis' watchdog.
//! - `u axis`: feeds the axis' watchdog; no reply.
//! - `f axis`: feedback, replied as `position velocity` (turns, turns/s).
//! - `r property`: reads a property (`axis0.error`, `fw_version_major`),
//!   replied as its value.
//! - `w property value`: writes a property; no reply.
//!
//! A refused command is answered with a line of text such as `invalid
//! property` or `unknown command` ([`Refusal`]).
//!
//! This module only formats commands and parses replies, without
//! allocating; [`link`] moves them over a serial port, [`errors`] names the
//! axis error bits.
//!
//! ```
//! use wheel_backends::odrive::{Command, CommandLine, Reply, parse_reply};
//! let mut line = CommandLine::new();
//! line.push(Command::Velocity { axis: 0, turns_s: 1.5 }, true);
//! assert_eq!(line.as_bytes(), b"v 0 1.500000 0*76\n");
//! assert_eq!(parse_reply(b"0.250000 1.500000*35"), Ok(Reply::Text("0.250000 1.500000")));
//! ```

pub mod errors;
pub mod link;

use core::fmt::Write as _;

/// The longest line the board takes, bytes (a longer one is dropped).
pub const MAX_LINE_LEN: usize = 256;
/// The axes of a two-axis board.
pub const AXES: usize = 2;
/// `axisN.requested_state` / `current_state`: the motor off.
pub const AXIS_STATE_IDLE: u32 = 1;
/// `axisN.requested_state` / `current_state`: closed-loop control.
pub const AXIS_STATE_CLOSED_LOOP_CONTROL: u32 = 8;
/// `axisN.controller.config.control_mode`: velocity control.
pub const CONTROL_MODE_VELOCITY_CONTROL: u32 = 2;
/// `axisN.controller.config.input_mode`: setpoints taken as they come.
pub const INPUT_MODE_PASSTHROUGH: u32 = 1;

/// The checksum of a line's text: the XOR of its bytes.
pub fn checksum(text: &[u8]) -> u8 {
    text.iter().fold(0, |c, &b| c ^ b)
}

/// One command of those used here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command<'a> {
    /// `v axis turns_s 0`: velocity setpoint, no torque feed-forward.
    Velocity {
        /// 0 or 1.
        axis: u8,
        /// Turns per second.
        turns_s: f64,
    },
    /// `u axis`: feed the watchdog.
    FeedWatchdog {
        /// 0 or 1.
        axis: u8,
    },
    /// `f axis`: position and velocity.
    Feedback {
        /// 0 or 1.
        axis: u8,
    },
    /// `r name`: a property's value.
    Read {
        /// Dotted property name, `{axis}` in it replaced by the axis.
        name: &'a str,
        /// The axis for `{axis}`, if the name has it.
        axis: Option<u8>,
    },
    /// `w name value`.
    Write {
        /// Dotted property name, `{axis}` in it replaced by the axis.
        name: &'a str,
        /// The axis for `{axis}`.
        axis: Option<u8>,
        /// The value.
        value: Value,
    },
}

/// A value written to a property.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// An integer (states, modes, booleans as 0 or 1).
    Int(u32),
    /// A real number.
    Float(f64),
}

/// A buffer of command lines, written as one burst. Formatting into it
/// never allocates; a line that does not fit is not added.
#[derive(Clone)]
pub struct CommandLine {
    bytes: [u8; 4 * MAX_LINE_LEN],
    len: usize,
}

impl Default for CommandLine {
    fn default() -> Self {
        Self::new()
    }
}

impl core::fmt::Debug for CommandLine {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_tuple("CommandLine")
            .field(&String::from_utf8_lossy(self.as_bytes()))
            .finish()
    }
}

/// Writes text into a fixed slice, refusing what does not fit (the host's
/// command lines and the emulated board's replies).
pub(crate) struct SliceWriter<'a> {
    /// The slice.
    pub(crate) out: &'a mut [u8],
    /// Bytes written.
    pub(crate) len: usize,
}

impl core::fmt::Write for SliceWriter<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len + s.len();
        if end > self.out.len() {
            return Err(core::fmt::Error);
        }
        self.out[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// Writes `name` with `{axis}` replaced by `axis`.
fn write_name(w: &mut SliceWriter<'_>, name: &str, axis: Option<u8>) -> core::fmt::Result {
    match (name.split_once("{axis}"), axis) {
        (Some((before, after)), Some(a)) => write!(w, "{before}{a}{after}"),
        _ => w.write_str(name),
    }
}

impl CommandLine {
    /// No lines yet.
    pub const fn new() -> Self {
        Self {
            bytes: [0; 4 * MAX_LINE_LEN],
            len: 0,
        }
    }

    /// Forgets the lines.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// The lines so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }

    /// Adds `command` as a line, with its checksum when `with_checksum`;
    /// returns whether it fit.
    pub fn push(&mut self, command: Command<'_>, with_checksum: bool) -> bool {
        let start = self.len;
        let end = (start + MAX_LINE_LEN).min(self.bytes.len());
        let mut w = SliceWriter {
            out: &mut self.bytes[start..end],
            len: 0,
        };
        let text = match command {
            // Six decimals: 1e-6 turns/s, far below any wheel's resolution.
            Command::Velocity { axis, turns_s } => write!(w, "v {axis} {turns_s:.6} 0"),
            Command::FeedWatchdog { axis } => write!(w, "u {axis}"),
            Command::Feedback { axis } => write!(w, "f {axis}"),
            Command::Read { name, axis } => w
                .write_str("r ")
                .and_then(|()| write_name(&mut w, name, axis)),
            Command::Write { name, axis, value } => w
                .write_str("w ")
                .and_then(|()| write_name(&mut w, name, axis))
                .and_then(|()| match value {
                    Value::Int(v) => write!(w, " {v}"),
                    Value::Float(v) => write!(w, " {v:.6}"),
                }),
        };
        let text_len = w.len;
        let sum = checksum(&w.out[..text_len]);
        let ok = text.is_ok()
            && if with_checksum {
                writeln!(w, "*{sum}").is_ok()
            } else {
                w.write_str("\n").is_ok()
            };
        if ok {
            self.len = start + w.len;
        }
        ok
    }
}

/// How the board refuses a command (its reply text).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// `invalid property`: no such property (or another firmware's name).
    InvalidProperty,
    /// `invalid command format`.
    InvalidFormat,
    /// `invalid motor N`: no such axis.
    InvalidMotor,
    /// `invalid value`.
    InvalidValue,
    /// `unknown command`.
    UnknownCommand,
    /// `not implemented`.
    NotImplemented,
}

impl Refusal {
    /// The refusal a reply's text is, if it is one.
    pub fn of(text: &str) -> Option<Self> {
        Some(match text {
            "invalid property" => Refusal::InvalidProperty,
            "invalid command format" => Refusal::InvalidFormat,
            "invalid value" => Refusal::InvalidValue,
            "unknown command" => Refusal::UnknownCommand,
            "not implemented" => Refusal::NotImplemented,
            t if t.starts_with("invalid motor") => Refusal::InvalidMotor,
            _ => return None,
        })
    }

    /// The board's text for it.
    pub fn text(self) -> &'static str {
        match self {
            Refusal::InvalidProperty => "invalid property",
            Refusal::InvalidFormat => "invalid command format",
            Refusal::InvalidMotor => "invalid motor",
            Refusal::InvalidValue => "invalid value",
            Refusal::UnknownCommand => "unknown command",
            Refusal::NotImplemented => "not implemented",
        }
    }
}

/// A reply line, its checksum (if any) checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reply<'a> {
    /// The reply's text, without checksum and line end.
    Text(&'a str),
    /// The board refused the command.
    Refused(Refusal),
}

/// Why a reply line was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// The checksum after `*` does not match the text.
    #[error("checksum mismatch: computed {computed}, received {received}")]
    Checksum {
        /// Over the text received.
        computed: u8,
        /// What the line said (or 256 and more when it was not a number).
        received: u16,
    },
    /// The command carried a checksum and the reply did not.
    #[error("a reply without the checksum its command asked for")]
    NoChecksum,
    /// The text is not ASCII.
    #[error("a reply line that is not text")]
    NotText,
    /// The text is not the reply asked for (not two numbers for `f`, not
    /// a number for a read).
    #[error("a reply of the wrong form")]
    Malformed,
    /// The board refused the command.
    #[error("the board refused the command: {}", .0.text())]
    Refused(Refusal),
}

/// Parses one reply line (without its `\r\n`): checks a trailing
/// `*checksum`, and recognises the board's refusals.
pub fn parse_reply(line: &[u8]) -> Result<Reply<'_>, ReplyError> {
    let text = match line.iter().rposition(|&b| b == b'*') {
        Some(star) => {
            let (text, sum) = (&line[..star], &line[star + 1..]);
            let received = std::str::from_utf8(sum)
                .ok()
                .and_then(|s| s.trim().parse::<u16>().ok())
                .unwrap_or(u16::MAX);
            let computed = checksum(text);
            if received != u16::from(computed) {
                return Err(ReplyError::Checksum { computed, received });
            }
            text
        }
        None => line,
    };
    if !text.is_ascii() {
        return Err(ReplyError::NotText);
    }
    let text = std::str::from_utf8(text)
        .map_err(|_| ReplyError::NotText)?
        .trim();
    Ok(match Refusal::of(text) {
        Some(refusal) => Reply::Refused(refusal),
        None => Reply::Text(text),
    })
}

/// The text of a reply that must not be a refusal.
fn reply_text(line: &[u8]) -> Result<&str, ReplyError> {
    match parse_reply(line)? {
        Reply::Text(t) => Ok(t),
        Reply::Refused(r) => Err(ReplyError::Refused(r)),
    }
}

/// The feedback of `f axis`: position, turns, and velocity, turns/s.
pub fn parse_feedback(line: &[u8]) -> Result<(f64, f64), ReplyError> {
    let text = reply_text(line)?;
    let mut words = text.split_ascii_whitespace();
    let mut number = || {
        words
            .next()
            .and_then(|w| w.parse::<f64>().ok())
            .filter(|v| v.is_finite())
            .ok_or(ReplyError::Malformed)
    };
    let position = number()?;
    let velocity = number()?;
    if words.next().is_some() {
        return Err(ReplyError::Malformed);
    }
    Ok((position, velocity))
}

/// An integer property's value (`r axis0.error`); the board may print it
/// as a real number.
pub fn parse_int(line: &[u8]) -> Result<u32, ReplyError> {
    let text = reply_text(line)?;
    if let Ok(v) = text.parse::<u32>() {
        return Ok(v);
    }
    match text.parse::<f64>() {
        Ok(v) if v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v) => Ok(v as u32),
        _ => Err(ReplyError::Malformed),
    }
}

/// A real-valued property's value.
pub fn parse_float(line: &[u8]) -> Result<f64, ReplyError> {
    reply_text(line)?
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or(ReplyError::Malformed)
}

/// Gathers received bytes into lines, as the board ends them: at `\n` or
/// `\r` (empty lines skipped); a line longer than [`MAX_LINE_LEN`] is
/// dropped whole, counted in [`LineReader::overlong`].
#[derive(Clone)]
pub struct LineReader {
    buf: [u8; MAX_LINE_LEN],
    len: usize,
    overflowed: bool,
    overlong: u64,
}

impl Default for LineReader {
    fn default() -> Self {
        Self::new()
    }
}

impl core::fmt::Debug for LineReader {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LineReader")
            .field("pending", &self.len)
            .field("overlong", &self.overlong)
            .finish()
    }
}

impl LineReader {
    /// Nothing received yet.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_LINE_LEN],
            len: 0,
            overflowed: false,
            overlong: 0,
        }
    }

    /// Forgets a partly received line.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflowed = false;
    }

    /// Lines dropped for their length.
    pub fn overlong(&self) -> u64 {
        self.overlong
    }

    /// Takes one byte; returns the line it ends, if it ends one (without
    /// the line end).
    pub fn push(&mut self, byte: u8) -> Option<&[u8]> {
        if byte == b'\n' || byte == b'\r' {
            let len = std::mem::take(&mut self.len);
            if std::mem::take(&mut self.overflowed) {
                self.overlong += 1;
                return None;
            }
            return (len > 0).then_some(&self.buf[..len]);
        }
        if self.len == MAX_LINE_LEN {
            self.overflowed = true;
            self.len = 0;
        }
        if !self.overflowed {
            self.buf[self.len] = byte;
            self.len += 1;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(command: Command<'_>, with_checksum: bool) -> String {
        let mut l = CommandLine::new();
        assert!(l.push(command, with_checksum));
        String::from_utf8(l.as_bytes().to_vec()).unwrap()
    }

    #[test]
    fn a_velocity_command_carries_turns_per_second_and_no_torque() {
        assert_eq!(
            line(
                Command::Velocity {
                    axis: 1,
                    turns_s: -0.25
                },
                false
            ),
            "v 1 -0.250000 0\n"
        );
    }

    #[test]
    fn the_checksum_is_the_xor_of_the_text_in_decimal() {
        let text = line(Command::FeedWatchdog { axis: 0 }, true);
        let sum = b'u' ^ b' ' ^ b'0';
        assert_eq!(text, format!("u 0*{sum}\n"));
    }

    #[test]
    fn property_names_take_their_axis() {
        assert_eq!(
            line(
                Command::Write {
                    name: "axis{axis}.config.enable_watchdog",
                    axis: Some(1),
                    value: Value::Int(1)
                },
                false
            ),
            "w axis1.config.enable_watchdog 1\n"
        );
        assert_eq!(
            line(
                Command::Read {
                    name: "fw_version_major",
                    axis: None
                },
                false
            ),
            "r fw_version_major\n"
        );
    }

    #[test]
    fn a_reply_with_a_wrong_checksum_is_refused() {
        let mut reply = b"1.000000 2.000000".to_vec();
        let sum = checksum(&reply) ^ 1;
        reply.extend_from_slice(format!("*{sum}").as_bytes());
        assert!(matches!(
            parse_feedback(&reply),
            Err(ReplyError::Checksum { .. })
        ));
    }

    #[test]
    fn feedback_is_two_finite_numbers() {
        assert_eq!(parse_feedback(b"12.5 -0.75"), Ok((12.5, -0.75)));
        assert_eq!(parse_feedback(b"12.5"), Err(ReplyError::Malformed));
        assert_eq!(parse_feedback(b"nan 1"), Err(ReplyError::Malformed));
        assert_eq!(parse_feedback(b"1 2 3"), Err(ReplyError::Malformed));
        assert_eq!(
            parse_feedback(b"invalid motor 3"),
            Err(ReplyError::Refused(Refusal::InvalidMotor))
        );
    }

    #[test]
    fn integers_may_come_as_reals() {
        assert_eq!(parse_int(b"2048"), Ok(2048));
        assert_eq!(parse_int(b"8.000000"), Ok(8));
        assert_eq!(parse_int(b"0.5"), Err(ReplyError::Malformed));
        assert_eq!(
            parse_int(b"invalid property"),
            Err(ReplyError::Refused(Refusal::InvalidProperty))
        );
    }

    #[test]
    fn lines_end_at_either_line_end_and_overlong_ones_are_dropped() {
        let mut reader = LineReader::new();
        let mut lines = Vec::new();
        for &b in b"0.5 1\r\n\r\nabc\n" {
            if let Some(l) = reader.push(b) {
                lines.push(l.to_vec());
            }
        }
        assert_eq!(lines, [b"0.5 1".to_vec(), b"abc".to_vec()]);
        for _ in 0..MAX_LINE_LEN + 10 {
            assert!(reader.push(b'x').is_none());
        }
        assert!(reader.push(b'\n').is_none());
        assert_eq!(reader.overlong(), 1);
        assert_eq!(reader.push(b'1'), None);
        assert_eq!(reader.push(b'\n'), Some(&b"1"[..]));
    }
}

//! An ODrive on a serial port (its USB CDC device, or a UART): every line
//! sent with its checksum, so the board checks each command and checksums
//! each reply; the replies of a burst read in order, all bounded by one
//! reply timeout. Replies carry no tag, so after an error (a lost, late or
//! garbled reply) the link stays quiet briefly and drops whatever arrives
//! meanwhile, before it asks again. Nothing is allocated per exchange.

use crate::serial::{ReplyName, SerialPort, monotonic_ns};

use super::{
    AXES, Command, CommandLine, LineReader, ReplyError, Value, parse_feedback, parse_float,
    parse_int,
};

/// Quiet time after an error, in which late replies arrive and are
/// dropped, ns.
pub const RESYNC_QUIET_NS: u64 = 5_000_000;

/// Why an exchange failed.
pub type LinkError = crate::serial::LinkError<ReplyError>;

impl ReplyName for ReplyError {
    fn name(&self) -> &'static str {
        match self {
            ReplyError::Checksum { .. } | ReplyError::NoChecksum => "checksum error",
            ReplyError::Refused(_) => "command refused",
            ReplyError::NotText | ReplyError::Malformed => "malformed reply",
        }
    }
}

/// What a link has seen since it was opened.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Bursts whose replies all came and parsed.
    pub replies: u64,
    /// Reply lines whose checksum did not match (or was missing).
    pub checksum_errors: u64,
    /// Reply lines of the wrong form, or refusals.
    pub malformed: u64,
    /// Bursts with a reply missing at the timeout.
    pub timeouts: u64,
    /// Bytes that came when no reply was awaited (dropped).
    pub stray_bytes: u64,
}

/// The firmware version, `fw_version_major.minor.revision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FirmwareVersion {
    /// Major.
    pub major: u32,
    /// Minor.
    pub minor: u32,
    /// Revision.
    pub revision: u32,
}

impl core::fmt::Display for FirmwareVersion {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}.{}.{}", self.major, self.minor, self.revision)
    }
}

/// Both axes' feedback and one axis' error register, from one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleFeedback {
    /// Per axis: position, turns, and velocity, turns/s.
    pub axes: [(f64, f64); AXES],
    /// The axis whose `error` was read this cycle.
    pub error_axis: u8,
    /// Its value.
    pub axis_error: u32,
}

/// The most replies one burst waits for.
const MAX_REPLIES: usize = 4;

/// A reply line as read, for parsing after the burst.
#[derive(Clone, Copy)]
struct ReplyLine {
    bytes: [u8; super::MAX_LINE_LEN],
    len: usize,
}

impl ReplyLine {
    const EMPTY: Self = Self {
        bytes: [0; super::MAX_LINE_LEN],
        len: 0,
    };

    fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
}

/// An ODrive on `port`.
#[derive(Debug)]
pub struct OdriveLink {
    port: SerialPort,
    reply_timeout_ns: u64,
    lines: CommandLine,
    reader: LineReader,
    replies: [ReplyLine; MAX_REPLIES],
    quiet_until_ns: u64,
    counters: LinkCounters,
}

impl core::fmt::Debug for ReplyLine {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&String::from_utf8_lossy(self.as_bytes()))
    }
}

impl OdriveLink {
    /// Talks to the board on `port`, waiting at most `reply_timeout_ns`
    /// for the replies of each burst.
    pub fn new(port: SerialPort, reply_timeout_ns: u64) -> Self {
        Self {
            port,
            reply_timeout_ns,
            lines: CommandLine::new(),
            reader: LineReader::new(),
            replies: [ReplyLine::EMPTY; MAX_REPLIES],
            quiet_until_ns: 0,
            counters: LinkCounters::default(),
        }
    }

    /// What the link has seen so far.
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// Sends the lines queued in `self.lines` and reads `expected` reply
    /// lines into `self.replies`.
    fn burst(&mut self, expected: usize) -> Result<(), LinkError> {
        let now = monotonic_ns();
        if now < self.quiet_until_ns {
            std::thread::sleep(std::time::Duration::from_nanos(self.quiet_until_ns - now));
        }
        // Nothing is awaited now: what is waiting is late or stray.
        self.counters.stray_bytes += self.port.drain_input();
        self.reader.reset();
        let result = self.exchange(expected);
        match &result {
            Ok(()) => self.counters.replies += 1,
            Err(e) => {
                match e {
                    LinkError::Timeout => self.counters.timeouts += 1,
                    LinkError::Reply(ReplyError::Checksum { .. } | ReplyError::NoChecksum) => {
                        self.counters.checksum_errors += 1
                    }
                    LinkError::Reply(_) => self.counters.malformed += 1,
                    LinkError::Serial(_) => {}
                }
                self.quiet_until_ns = monotonic_ns() + RESYNC_QUIET_NS;
            }
        }
        result
    }

    fn exchange(&mut self, expected: usize) -> Result<(), LinkError> {
        let deadline = monotonic_ns() + self.reply_timeout_ns;
        self.port.write_all(self.lines.as_bytes(), deadline)?;
        let mut taken = 0;
        let mut buf = [0u8; 128];
        while taken < expected {
            let n = self.port.read_some(&mut buf, deadline)?;
            for (i, &b) in buf[..n].iter().enumerate() {
                let Some(line) = self.reader.push(b) else {
                    continue;
                };
                // Every command went with a checksum: so must every reply.
                if !line.contains(&b'*') {
                    return Err(ReplyError::NoChecksum.into());
                }
                let slot = &mut self.replies[taken];
                slot.bytes[..line.len()].copy_from_slice(line);
                slot.len = line.len();
                taken += 1;
                if taken == expected {
                    self.counters.stray_bytes += (n - i - 1) as u64;
                    break;
                }
            }
        }
        Ok(())
    }

    fn queue(&mut self, command: Command<'_>) {
        let fits = self.lines.push(command, true);
        debug_assert!(fits, "a burst fits its buffer");
    }

    /// Reads an integer property, `{axis}` in `name` replaced by `axis`.
    pub fn read_int(&mut self, name: &str, axis: Option<u8>) -> Result<u32, LinkError> {
        self.lines.clear();
        self.queue(Command::Read { name, axis });
        self.burst(1)?;
        Ok(parse_int(self.replies[0].as_bytes()).inspect_err(|e| self.resync(e))?)
    }

    /// Reads a real-valued property.
    pub fn read_float(&mut self, name: &str, axis: Option<u8>) -> Result<f64, LinkError> {
        self.lines.clear();
        self.queue(Command::Read { name, axis });
        self.burst(1)?;
        Ok(parse_float(self.replies[0].as_bytes()).inspect_err(|e| self.resync(e))?)
    }

    /// Writes a property (the board does not answer a write), then reads
    /// it back: a refused write or another value is an error.
    pub fn write_checked(
        &mut self,
        name: &str,
        axis: Option<u8>,
        value: Value,
    ) -> Result<(), LinkError> {
        self.lines.clear();
        self.queue(Command::Write { name, axis, value });
        self.queue(Command::Read { name, axis });
        self.burst(1)?;
        let line = self.replies[0].as_bytes();
        let same = match value {
            Value::Int(v) => parse_int(line).map(|read| read == v),
            Value::Float(v) => {
                parse_float(line).map(|read| (read - v).abs() <= 1e-4 * v.abs().max(1.0))
            }
        }
        .inspect_err(|e| self.resync(e))?;
        if same {
            Ok(())
        } else {
            self.resync(&ReplyError::Malformed);
            Err(ReplyError::Malformed.into())
        }
    }

    /// Writes properties without reading anything back.
    pub fn write_unchecked(
        &mut self,
        writes: &[(&str, Option<u8>, Value)],
    ) -> Result<(), LinkError> {
        self.lines.clear();
        for &(name, axis, value) in writes {
            self.queue(Command::Write { name, axis, value });
        }
        let deadline = monotonic_ns() + self.reply_timeout_ns;
        self.port.write_all(self.lines.as_bytes(), deadline)?;
        Ok(())
    }

    /// Sends a bare line end, so that what the board holds of an earlier,
    /// unfinished line (a host that died mid-line, noise) ends there and
    /// the next command starts a line of its own.
    pub fn end_partial_line(&mut self) -> Result<(), LinkError> {
        let deadline = monotonic_ns() + self.reply_timeout_ns;
        self.port.write_all(b"\n", deadline)?;
        Ok(())
    }

    /// `f axis`: position, turns, and velocity, turns/s.
    pub fn feedback(&mut self, axis: u8) -> Result<(f64, f64), LinkError> {
        self.lines.clear();
        self.queue(Command::Feedback { axis });
        self.burst(1)?;
        Ok(parse_feedback(self.replies[0].as_bytes()).inspect_err(|e| self.resync(e))?)
    }

    /// The firmware version (`fw_version_major`, `_minor`, `_revision`).
    pub fn firmware_version(&mut self) -> Result<FirmwareVersion, LinkError> {
        Ok(FirmwareVersion {
            major: self.read_int("fw_version_major", None)?,
            minor: self.read_int("fw_version_minor", None)?,
            revision: self.read_int("fw_version_revision", None)?,
        })
    }

    /// One control cycle in one burst: both velocity setpoints (turns/s),
    /// both watchdogs fed, both axes' feedback and `error_axis`' error
    /// register read.
    pub fn cycle(
        &mut self,
        turns_s: [f64; AXES],
        error_axis: u8,
    ) -> Result<CycleFeedback, LinkError> {
        self.lines.clear();
        for (axis, &v) in turns_s.iter().enumerate() {
            self.queue(Command::Velocity {
                axis: axis as u8,
                turns_s: v,
            });
        }
        for axis in 0..AXES as u8 {
            self.queue(Command::FeedWatchdog { axis });
        }
        for axis in 0..AXES as u8 {
            self.queue(Command::Feedback { axis });
        }
        self.queue(Command::Read {
            name: "axis{axis}.error",
            axis: Some(error_axis),
        });
        self.burst(AXES + 1)?;
        let parsed = (|| {
            Ok::<_, ReplyError>(CycleFeedback {
                axes: [
                    parse_feedback(self.replies[0].as_bytes())?,
                    parse_feedback(self.replies[1].as_bytes())?,
                ],
                error_axis,
                axis_error: parse_int(self.replies[2].as_bytes())?,
            })
        })();
        Ok(parsed.inspect_err(|e| self.resync(e))?)
    }

    /// After a reply that parsed wrong, the next replies may be shifted:
    /// stay quiet and drop what comes before asking again.
    fn resync(&mut self, error: &ReplyError) {
        match error {
            ReplyError::Checksum { .. } | ReplyError::NoChecksum => {
                self.counters.checksum_errors += 1
            }
            _ => self.counters.malformed += 1,
        }
        self.counters.replies = self.counters.replies.saturating_sub(1);
        self.quiet_until_ns = monotonic_ns() + RESYNC_QUIET_NS;
    }
}

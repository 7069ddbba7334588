//! A RoboClaw on a serial port: one request and its reply at a time, each
//! bounded by a reply timeout, with the manual's resynchronisation (10 ms of
//! silence, stale input discarded) after any error. Nothing is allocated per
//! transaction.

use crate::serial::{ReplyName, SerialPort, monotonic_ns};

use super::{
    Expect, PACKET_GAP_NS, Progress, ReplyError, ReplyParser, VERSION_MAX_LEN, command,
    drive_speeds, encoders, read_request, set_serial_timeout, speed, version_text,
};

/// Why a transaction failed.
pub type LinkError = crate::serial::LinkError<ReplyError>;

impl ReplyName for ReplyError {
    fn name(&self) -> &'static str {
        match self {
            ReplyError::Crc { .. } => "CRC error",
            ReplyError::NotAck(_) => "write not acknowledged",
            ReplyError::VersionTooLong => "version too long",
        }
    }
}

/// Errors seen on a link since it was opened.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Transactions that completed.
    pub replies: u64,
    /// Replies whose CRC did not match.
    pub crc_errors: u64,
    /// Writes answered with something other than the acknowledgement.
    pub not_acknowledged: u64,
    /// Requests with no (whole) reply in time.
    pub timeouts: u64,
    /// Bytes that came after a whole reply, part of nothing asked for
    /// (dropped).
    pub stray_bytes: u64,
}

/// The firmware version text of a board.
#[derive(Debug, Clone, Copy)]
pub struct Version {
    bytes: [u8; VERSION_MAX_LEN + 2],
    len: usize,
}

impl Version {
    /// The text, e.g. `USB Roboclaw 2x7a v4.1.34`.
    pub fn as_str(&self) -> &str {
        version_text(&self.bytes[..self.len]).unwrap_or("(not UTF-8)")
    }
}

/// A RoboClaw at `address` on `port`.
#[derive(Debug)]
pub struct RoboClawLink {
    port: SerialPort,
    address: u8,
    reply_timeout_ns: u64,
    quiet_until_ns: u64,
    counters: LinkCounters,
}

impl RoboClawLink {
    /// Talks to the board at `address` on `port`, waiting at most
    /// `reply_timeout_ns` for each reply.
    pub fn new(port: SerialPort, address: u8, reply_timeout_ns: u64) -> Self {
        Self {
            port,
            address,
            reply_timeout_ns,
            quiet_until_ns: 0,
            counters: LinkCounters::default(),
        }
    }

    /// The errors so far.
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// Sends `request` and reads the reply `expect` into a parser.
    fn transact(&mut self, request: &[u8], parser: &mut ReplyParser) -> Result<(), LinkError> {
        // After an error the board may hold a partial packet: let it drop
        // it (10 ms of silence) and forget what arrived meanwhile.
        let now = monotonic_ns();
        if now < self.quiet_until_ns {
            std::thread::sleep(std::time::Duration::from_nanos(self.quiet_until_ns - now));
            self.counters.stray_bytes += self.port.drain_input();
        }
        let result = self.exchange(request, parser);
        match &result {
            Ok(()) => self.counters.replies += 1,
            Err(e) => {
                match e {
                    LinkError::Timeout => self.counters.timeouts += 1,
                    LinkError::Reply(ReplyError::Crc { .. }) => self.counters.crc_errors += 1,
                    LinkError::Reply(_) => self.counters.not_acknowledged += 1,
                    LinkError::Serial(_) => {}
                }
                self.quiet_until_ns = monotonic_ns() + PACKET_GAP_NS;
            }
        }
        result
    }

    fn exchange(&mut self, request: &[u8], parser: &mut ReplyParser) -> Result<(), LinkError> {
        let deadline = monotonic_ns() + self.reply_timeout_ns;
        self.port.write_all(request, deadline)?;
        let mut buf = [0u8; 64];
        loop {
            let n = self.port.read_some(&mut buf, deadline)?;
            for (i, &b) in buf[..n].iter().enumerate() {
                if parser.push(b)? == Progress::Complete {
                    self.counters.stray_bytes += (n - i - 1) as u64;
                    return Ok(());
                }
            }
        }
    }

    fn write(&mut self, packet: &[u8]) -> Result<(), LinkError> {
        let cmd = packet[1];
        let mut parser = ReplyParser::new(self.address, cmd, Expect::Ack);
        self.transact(packet, &mut parser)
    }

    fn read(&mut self, cmd: u8) -> Result<ReplyParser, LinkError> {
        let expect = Expect::of(cmd).unwrap_or(Expect::Ack);
        let mut parser = ReplyParser::new(self.address, cmd, expect);
        self.transact(&read_request(self.address, cmd), &mut parser)?;
        Ok(parser)
    }

    /// Command 37: both motors at signed speeds, encoder counts per second.
    pub fn drive_speeds(&mut self, m1_counts_s: i32, m2_counts_s: i32) -> Result<(), LinkError> {
        self.write(&drive_speeds(self.address, m1_counts_s, m2_counts_s))
    }

    /// Command 14: the board's own serial timeout, 100 ms units.
    pub fn set_serial_timeout(&mut self, tenths: u8) -> Result<(), LinkError> {
        self.write(&set_serial_timeout(self.address, tenths))
    }

    /// Command 15: the board's serial timeout, 100 ms units.
    pub fn read_serial_timeout(&mut self) -> Result<u8, LinkError> {
        Ok(self.read(command::READ_SERIAL_TIMEOUT)?.data()[0])
    }

    /// Command 78: both encoder counters `(m1, m2)`.
    pub fn read_encoders(&mut self) -> Result<(u32, u32), LinkError> {
        Ok(encoders(self.read(command::READ_ENCODERS)?.data()))
    }

    /// Commands 18 and 19: both encoder speeds `(m1, m2)`, counts per second.
    pub fn read_speeds(&mut self) -> Result<(i32, i32), LinkError> {
        let m1 = speed(self.read(command::READ_SPEED_M1)?.data());
        let m2 = speed(self.read(command::READ_SPEED_M2)?.data());
        Ok((m1, m2))
    }

    /// Command 21: the firmware version.
    pub fn read_version(&mut self) -> Result<Version, LinkError> {
        let parser = self.read(command::READ_VERSION)?;
        let data = parser.data();
        let mut version = Version {
            bytes: [0; VERSION_MAX_LEN + 2],
            len: data.len(),
        };
        version.bytes[..data.len()].copy_from_slice(data);
        Ok(version)
    }
}

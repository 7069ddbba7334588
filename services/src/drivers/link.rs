//! A device's byte stream: a serial tty (a USB adapter's `/dev/ttyUSB0`,
//! or a pseudo-terminal in the tests) or a TCP socket, non-blocking, with
//! bounded waits for the request/response exchanges at connection time.
//!
//! The tty is set up by `serial_io::tty` (raw, 8N1, no flow control, at
//! any rate: the RPLIDAR S1's 256000 baud is not one of the POSIX `Bnnn`
//! constants).

use std::fs::File;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::os::fd::{AsFd, BorrowedFd};
use std::path::Path;

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios;

use runtime::clock::monotonic_ns;

/// Why the link failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The device could not be opened or set up.
    #[error("cannot open {device}: {reason}")]
    Open {
        /// The port or address.
        device: String,
        /// What the system said.
        reason: std::io::Error,
    },
    /// The device did not answer in time.
    #[error("no answer to {what} within {timeout_ms} ms")]
    Timeout {
        /// What was waited for.
        what: &'static str,
        /// How long, ms.
        timeout_ms: u64,
    },
    /// The device went away (unplugged, pseudo-terminal closed, socket
    /// closed by the sensor).
    #[error("the device went away ({0})")]
    Closed(String),
    /// Reading or writing failed otherwise.
    #[error("device I/O: {0}")]
    Io(#[from] std::io::Error),
}

/// A connected byte stream.
#[derive(Debug)]
pub enum Link {
    /// A serial tty.
    Serial(File),
    /// A TCP connection.
    Tcp(TcpStream),
}

impl Link {
    /// Opens the tty at `path` at `baud`, raw.
    pub fn open_serial(path: &Path, baud: u32) -> Result<Self, LinkError> {
        use std::os::unix::fs::OpenOptionsExt;
        let error = |reason: std::io::Error| LinkError::Open {
            device: path.display().to_string(),
            reason,
        };
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(nix::libc::O_NOCTTY | nix::libc::O_NONBLOCK)
            .open(path)
            .map_err(error)?;
        // VMIN 1: with O_NONBLOCK an empty tty reads as EAGAIN, so a read
        // of 0 bytes is the end of the stream (a hang-up), as on a socket.
        serial_io::tty::make_raw(file.as_fd(), 1).map_err(|(_, e)| error(e.into()))?;
        serial_io::tty::set_speed(file.as_fd(), baud).map_err(error)?;
        let _ = termios::tcflush(&file, termios::FlushArg::TCIOFLUSH);
        Ok(Link::Serial(file))
    }

    /// Connects to `address` (`host:port`) within `timeout_ms`.
    pub fn connect_tcp(address: &str, timeout_ms: u64) -> Result<Self, LinkError> {
        use std::net::ToSocketAddrs;
        let error = |reason: std::io::Error| LinkError::Open {
            device: address.to_string(),
            reason,
        };
        let addr = address
            .to_socket_addrs()
            .map_err(error)?
            .next()
            .ok_or_else(|| error(std::io::Error::other("no address")))?;
        let stream =
            TcpStream::connect_timeout(&addr, std::time::Duration::from_millis(timeout_ms))
                .map_err(error)?;
        stream.set_nodelay(true).map_err(error)?;
        stream.set_nonblocking(true).map_err(error)?;
        Ok(Link::Tcp(stream))
    }

    /// The descriptor, for the waiter.
    pub fn fd(&self) -> BorrowedFd<'_> {
        match self {
            Link::Serial(f) => f.as_fd(),
            Link::Tcp(s) => s.as_fd(),
        }
    }

    /// Reads what has arrived into `buf`, without waiting: `Ok(0)` when
    /// nothing has; [`LinkError::Closed`] when the device is gone.
    pub fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        let result = match self {
            Link::Serial(f) => f.read(buf),
            Link::Tcp(s) => s.read(buf),
        };
        match result {
            Ok(0) if !buf.is_empty() => Err(LinkError::Closed("end of stream".into())),
            Ok(n) => Ok(n),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(0),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(0),
            // A pseudo-terminal whose other side closed, an unplugged adapter.
            Err(e) if e.raw_os_error() == Some(nix::libc::EIO) => {
                Err(LinkError::Closed(e.to_string()))
            }
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => {
                Err(LinkError::Closed(e.to_string()))
            }
            Err(e) => Err(e.into()),
        }
    }

    /// Reads what has arrived into `buf`, polling every 2 ms for at least
    /// one byte until `deadline_ns`; past it, a [`LinkError::Timeout`]
    /// naming `what` and the whole wait, `timeout_ms`.
    pub fn read_within(
        &mut self,
        buf: &mut [u8],
        deadline_ns: u64,
        what: &'static str,
        timeout_ms: u64,
    ) -> Result<usize, LinkError> {
        loop {
            let now = monotonic_ns();
            match self.read_available(buf)? {
                0 if now >= deadline_ns => return Err(LinkError::Timeout { what, timeout_ms }),
                0 => std::thread::sleep(std::time::Duration::from_millis(2)),
                n => return Ok(n),
            }
        }
    }

    /// Writes all of `bytes`, waiting for room at most until `deadline_ns`.
    pub fn write_all(&mut self, bytes: &[u8], deadline_ns: u64) -> Result<(), LinkError> {
        let mut written = 0;
        while written < bytes.len() {
            let result = match self {
                Link::Serial(f) => f.write(&bytes[written..]),
                Link::Tcp(s) => s.write(&bytes[written..]),
            };
            match result {
                Ok(n) => written += n,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    self.wait(PollFlags::POLLOUT, deadline_ns, "a write")?;
                }
                Err(e) if e.raw_os_error() == Some(nix::libc::EIO) => {
                    return Err(LinkError::Closed(e.to_string()));
                }
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                    return Err(LinkError::Closed(e.to_string()));
                }
                Err(e) => return Err(e.into()),
            }
        }
        Ok(())
    }

    /// Fills `buf` from the stream, waiting at most until `deadline_ns`.
    pub fn read_exact(
        &mut self,
        buf: &mut [u8],
        deadline_ns: u64,
        what: &'static str,
    ) -> Result<(), LinkError> {
        let mut got = 0;
        while got < buf.len() {
            let n = self.read_available(&mut buf[got..])?;
            got += n;
            if n == 0 && got < buf.len() {
                self.wait(PollFlags::POLLIN, deadline_ns, what)?;
            }
        }
        Ok(())
    }

    /// Reads and drops input until none has come for `quiet_ms` or until
    /// `deadline_ns`; returns the bytes dropped.
    pub fn discard_input(&mut self, quiet_ms: u64, deadline_ns: u64) -> Result<usize, LinkError> {
        let mut scratch = [0u8; 512];
        let mut dropped = 0;
        loop {
            let n = self.read_available(&mut scratch)?;
            dropped += n;
            if n > 0 {
                continue;
            }
            let quiet_end = (monotonic_ns() + quiet_ms * 1_000_000).min(deadline_ns);
            match self.wait(PollFlags::POLLIN, quiet_end, "silence") {
                Ok(()) => {}
                Err(LinkError::Timeout { .. }) => return Ok(dropped),
                Err(e) => return Err(e),
            }
            if monotonic_ns() >= deadline_ns {
                return Ok(dropped);
            }
        }
    }

    /// Sets (`true`) or clears the serial adapter's DTR line. A
    /// pseudo-terminal or a socket has none: an error the caller may ignore.
    pub fn set_dtr(&self, on: bool) -> std::io::Result<()> {
        let Link::Serial(file) = self else {
            return Err(std::io::Error::other("a TCP link has no DTR line"));
        };
        serial_io::tty::set_dtr(file.as_fd(), on)
    }

    fn wait(
        &self,
        flags: PollFlags,
        deadline_ns: u64,
        what: &'static str,
    ) -> Result<(), LinkError> {
        let now = monotonic_ns();
        let timeout = || LinkError::Timeout {
            what,
            timeout_ms: deadline_ns.saturating_sub(now).div_ceil(1_000_000),
        };
        if now >= deadline_ns {
            return Err(timeout());
        }
        let ms = (deadline_ns - now).div_ceil(1_000_000);
        let mut fds = [PollFd::new(self.fd(), flags)];
        match poll(
            &mut fds,
            PollTimeout::try_from(ms).unwrap_or(PollTimeout::MAX),
        ) {
            Ok(0) => Err(timeout()),
            Ok(_) => {
                let revents = fds[0].revents().unwrap_or(PollFlags::empty());
                if revents.contains(PollFlags::POLLHUP) && !revents.contains(PollFlags::POLLIN) {
                    return Err(LinkError::Closed("hang-up".into()));
                }
                Ok(())
            }
            Err(nix::Error::EINTR) => Ok(()),
            Err(e) => Err(LinkError::Io(e.into())),
        }
    }
}

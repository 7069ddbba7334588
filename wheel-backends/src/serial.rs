//! A serial port on the tty's own descriptor (termios through `nix`): raw
//! 8N1 at a chosen baud rate, non-blocking, with every write and read bounded
//! by a deadline on the monotonic clock, so a dead or unplugged device costs
//! a bounded wait and never a hang.

use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::path::Path;

use nix::errno::Errno;
use nix::fcntl::{OFlag, open};
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::stat::Mode;
use nix::sys::termios::{BaudRate, FlushArg, tcflush};

/// Why the serial port failed.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    /// The device could not be opened (absent, unplugged, no permission).
    #[error("cannot open {path}: {errno}")]
    Open {
        /// The device path.
        path: String,
        /// What the system said.
        errno: Errno,
    },
    /// The device is not a terminal, or refused the settings.
    #[error("cannot configure {path} ({what}): {errno}")]
    Configure {
        /// The device path.
        path: String,
        /// The step that failed.
        what: &'static str,
        /// What the system said.
        errno: Errno,
    },
    /// The baud rate is not one the system offers.
    #[error("unsupported baud rate {0}")]
    Baud(u32),
    /// Nothing (or not everything) came before the deadline.
    #[error("timed out")]
    Timeout,
    /// The device went away (unplugged, the other end of a pty closed).
    #[error("the device hung up")]
    Hangup,
    /// A read or write failed.
    #[error("{what} failed: {errno}")]
    Io {
        /// Read, write or poll.
        what: &'static str,
        /// What the system said.
        errno: Errno,
    },
}

/// Why an exchange with a board on a serial port failed, for a protocol
/// whose refused replies are `R`.
#[derive(Debug, thiserror::Error)]
pub enum LinkError<R: ReplyName> {
    /// The board did not answer (whole) in time.
    #[error("no reply within the timeout")]
    Timeout,
    /// A reply was garbled or refused.
    #[error(transparent)]
    Reply(R),
    /// The port failed or went away.
    #[error(transparent)]
    Serial(SerialError),
}

/// A protocol's refused reply, with a short name for logs and counters.
pub trait ReplyName: std::error::Error + 'static {
    /// The short name ("checksum error", "CRC error").
    fn name(&self) -> &'static str;
}

impl<R: ReplyName> From<R> for LinkError<R> {
    fn from(error: R) -> Self {
        LinkError::Reply(error)
    }
}

impl<R: ReplyName> From<SerialError> for LinkError<R> {
    fn from(error: SerialError) -> Self {
        match error {
            SerialError::Timeout => LinkError::Timeout,
            other => LinkError::Serial(other),
        }
    }
}

impl<R: ReplyName> LinkError<R> {
    /// A short name for logs and counters.
    pub fn name(&self) -> &'static str {
        match self {
            LinkError::Timeout => "reply timeout",
            LinkError::Reply(reply) => reply.name(),
            LinkError::Serial(SerialError::Hangup) => "device hung up",
            LinkError::Serial(_) => "serial I/O error",
        }
    }

    /// Whether the device itself is gone (a reopen is needed).
    pub fn is_hangup(&self) -> bool {
        matches!(
            self,
            LinkError::Serial(SerialError::Hangup | SerialError::Io { .. })
        )
    }
}

/// The termios speed of `baud`: the rates a wheel backend's port is
/// opened at.
pub fn baud_rate(baud: u32) -> Option<BaudRate> {
    Some(match baud {
        2400 => BaudRate::B2400,
        9600 => BaudRate::B9600,
        19200 => BaudRate::B19200,
        38400 => BaudRate::B38400,
        57600 => BaudRate::B57600,
        115200 => BaudRate::B115200,
        230400 => BaudRate::B230400,
        460800 => BaudRate::B460800,
        921600 => BaudRate::B921600,
        _ => return None,
    })
}

pub use serial_io::monotonic_ns;

/// An open serial device.
#[derive(Debug)]
pub struct SerialPort {
    fd: OwnedFd,
}

impl SerialPort {
    /// Opens `path` (which may be a symbolic link to the device) at `baud`,
    /// raw, and discards whatever was waiting in its buffers.
    pub fn open(path: &Path, baud: u32) -> Result<Self, SerialError> {
        baud_rate(baud).ok_or(SerialError::Baud(baud))?;
        let fd = open(
            path,
            OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_NONBLOCK | OFlag::O_CLOEXEC,
            Mode::empty(),
        )
        .map_err(|source| SerialError::Open {
            path: path.display().to_string(),
            errno: source,
        })?;
        let configure = |what, errno| SerialError::Configure {
            path: path.display().to_string(),
            what,
            errno,
        };
        // Reads return at once (VMIN = VTIME = 0).
        serial_io::tty::make_raw(fd.as_fd(), 0).map_err(|(what, errno)| configure(what, errno))?;
        serial_io::tty::set_speed(fd.as_fd(), baud).map_err(|e| {
            configure(
                "the speed",
                Errno::from_raw(e.raw_os_error().unwrap_or(nix::libc::EINVAL)),
            )
        })?;
        let port = Self { fd };
        port.discard_input();
        Ok(port)
    }

    /// The descriptor, for a poll or an epoll.
    pub fn fd(&self) -> BorrowedFd<'_> {
        self.fd.as_fd()
    }

    /// Drops whatever was received and not read yet.
    pub fn discard_input(&self) {
        let _ = tcflush(self.fd.as_fd(), FlushArg::TCIFLUSH);
    }

    /// Drops whatever was received, also bytes still on their way through
    /// the kernel's buffers; returns how many bytes were read and dropped.
    pub fn drain_input(&self) -> u64 {
        self.discard_input();
        let mut dropped = 0;
        let mut buf = [0u8; 64];
        while let Ok(n @ 1..) = nix::unistd::read(&self.fd, &mut buf) {
            dropped += n as u64;
        }
        dropped
    }

    /// Waits until the port is readable (or writable) or `deadline_ns` passes.
    fn wait(&self, flags: PollFlags, deadline_ns: u64) -> Result<(), SerialError> {
        loop {
            let now = monotonic_ns();
            if now >= deadline_ns {
                return Err(SerialError::Timeout);
            }
            // Rounded up, so a wait never ends before the deadline.
            let ms = (deadline_ns - now).div_ceil(1_000_000).min(60_000) as u16;
            let mut fds = [PollFd::new(self.fd.as_fd(), flags)];
            match poll(&mut fds, PollTimeout::from(ms)) {
                Ok(0) => continue,
                Ok(_) => {
                    let revents = fds[0].revents().unwrap_or(PollFlags::empty());
                    // A hung-up tty also polls readable (reads give 0):
                    // the hangup comes first.
                    if revents.intersects(PollFlags::POLLHUP | PollFlags::POLLERR) {
                        return Err(SerialError::Hangup);
                    }
                    if revents.intersects(flags) {
                        return Ok(());
                    }
                    if revents.contains(PollFlags::POLLNVAL) {
                        return Err(SerialError::Io {
                            what: "poll",
                            errno: Errno::EBADF,
                        });
                    }
                }
                Err(Errno::EINTR) => continue,
                Err(source) => {
                    return Err(SerialError::Io {
                        what: "poll",
                        errno: source,
                    });
                }
            }
        }
    }

    /// Writes all of `bytes` before `deadline_ns`.
    pub fn write_all(&self, mut bytes: &[u8], deadline_ns: u64) -> Result<(), SerialError> {
        while !bytes.is_empty() {
            match nix::unistd::write(&self.fd, bytes) {
                Ok(n) => bytes = &bytes[n..],
                Err(Errno::EAGAIN) => self.wait(PollFlags::POLLOUT, deadline_ns)?,
                Err(Errno::EINTR) => {}
                Err(Errno::EIO | Errno::ENXIO | Errno::ENODEV) => return Err(SerialError::Hangup),
                Err(source) => {
                    return Err(SerialError::Io {
                        what: "write",
                        errno: source,
                    });
                }
            }
        }
        Ok(())
    }

    /// Reads what has arrived into `buf`, waiting for at least one byte
    /// until `deadline_ns`; returns how many bytes were read.
    pub fn read_some(&self, buf: &mut [u8], deadline_ns: u64) -> Result<usize, SerialError> {
        loop {
            match nix::unistd::read(&self.fd, buf) {
                // With VMIN = VTIME = 0 a tty reads 0 when nothing is there
                // (before O_NONBLOCK would say EAGAIN): wait for bytes; a
                // hangup shows in the poll.
                Ok(0) | Err(Errno::EAGAIN) => self.wait(PollFlags::POLLIN, deadline_ns)?,
                Ok(n) => return Ok(n),
                Err(Errno::EINTR) => {}
                Err(Errno::EIO | Errno::ENXIO | Errno::ENODEV) => return Err(SerialError::Hangup),
                Err(source) => {
                    return Err(SerialError::Io {
                        what: "read",
                        errno: source,
                    });
                }
            }
        }
    }
}

//! A pseudo-terminal pair with a symbolic link to its slave side.

use std::os::fd::BorrowedFd;
use std::path::Path;

use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use serial_io::pty::{PtyError, PtyPair};

/// Why an emulator could not start or went on.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// The pseudo-terminal or its link could not be set up.
    #[error("cannot set up the pseudo-terminal at {link}: {error}")]
    Pty {
        /// The link's path.
        link: String,
        /// What failed.
        error: PtyError,
    },
    /// Reading or writing the pseudo-terminal failed.
    #[error("pseudo-terminal ({what}): {errno}")]
    Io {
        /// The step that failed.
        what: &'static str,
        /// What the system said.
        errno: Errno,
    },
}

/// A pseudo-terminal pair ([`serial_io::pty::PtyPair`]): the emulator
/// holds the master side and keeps the slave open too, so a backend may
/// close and reopen the link without the pair going away; when the
/// emulator ends, the backend's end hangs up, as an unplugged USB adapter
/// does.
#[derive(Debug)]
pub struct Pty {
    pair: PtyPair,
}

impl Pty {
    /// Makes the pair, in raw mode, and links `link` to its slave device
    /// (replacing a link left at that path).
    pub fn create(link: &Path) -> Result<Self, EmulatorError> {
        let pair = PtyPair::create(link).map_err(|e| EmulatorError::Pty {
            link: link.display().to_string(),
            error: e,
        })?;
        Ok(Self { pair })
    }

    /// The link's path.
    pub fn link(&self) -> &Path {
        self.pair.link()
    }

    /// The master side's descriptor.
    pub fn master(&self) -> BorrowedFd<'_> {
        self.pair.master()
    }

    /// Waits up to `timeout_ms` for bytes from the backend, then reads what
    /// there is into `buf` (0 when nothing came).
    pub fn read(&self, buf: &mut [u8], timeout_ms: u16) -> Result<usize, EmulatorError> {
        let mut fds = [PollFd::new(self.pair.master(), PollFlags::POLLIN)];
        match poll(&mut fds, PollTimeout::from(timeout_ms)) {
            Ok(0) | Err(Errno::EINTR) => return Ok(0),
            Ok(_) => {}
            Err(source) => {
                return Err(EmulatorError::Io {
                    what: "poll",
                    errno: source,
                });
            }
        }
        match self.pair.read(buf) {
            Ok(n) => Ok(n),
            Err(Errno::EAGAIN | Errno::EINTR) => Ok(0),
            Err(source) => Err(EmulatorError::Io {
                what: "read",
                errno: source,
            }),
        }
    }

    /// Writes `bytes` to the backend (what does not fit in the pty's buffer
    /// is dropped, as a line with nobody reading loses it).
    pub fn write(&self, bytes: &[u8]) -> Result<(), EmulatorError> {
        let mut rest = bytes;
        while !rest.is_empty() {
            match self.pair.write(rest) {
                Ok(n) => rest = &rest[n..],
                Err(Errno::EINTR) => {}
                Err(Errno::EAGAIN) => return Ok(()),
                Err(source) => {
                    return Err(EmulatorError::Io {
                        what: "write",
                        errno: source,
                    });
                }
            }
        }
        Ok(())
    }
}

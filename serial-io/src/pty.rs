//! A pseudo-terminal pair for an emulated device: the emulator holds the
//! master side and keeps the slave open too, so a host that closes and
//! reopens the port finds the device still there; a symbolic link at a
//! path of the caller's choice names the slave, as `/dev/ttyUSB0` names a
//! USB serial adapter. Dropping the pair is unplugging the device: the
//! host's end hangs up and the link goes.

use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::path::{Path, PathBuf};

use nix::errno::Errno;

/// Why the pair could not be made.
#[derive(Debug)]
pub struct PtyError {
    /// The step that failed.
    pub what: &'static str,
    /// What the system said.
    pub source: std::io::Error,
}

impl std::fmt::Display for PtyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.what, self.source)
    }
}

impl std::error::Error for PtyError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// A pseudo-terminal pair and the link to its slave.
#[derive(Debug)]
pub struct PtyPair {
    master: OwnedFd,
    _slave: OwnedFd,
    slave_path: PathBuf,
    link: PathBuf,
}

impl PtyPair {
    /// Makes the pair, its slave raw (no echo, no line editing of the
    /// protocol's bytes) and its master non-blocking, and points `link` at
    /// the slave (replacing a symbolic link left at that path).
    pub fn create(link: &Path) -> Result<Self, PtyError> {
        let step = |what: &'static str| {
            move |e: Errno| PtyError {
                what,
                source: e.into(),
            }
        };
        let pair = nix::pty::openpty(None, None).map_err(step("openpty"))?;
        crate::tty::make_raw(pair.slave.as_fd(), 0).map_err(|(what, e)| step(what)(e))?;
        let slave_path = nix::unistd::ttyname(pair.slave.as_fd()).map_err(step("ttyname"))?;
        let flags = nix::fcntl::fcntl(&pair.master, nix::fcntl::FcntlArg::F_GETFL)
            .map_err(step("F_GETFL"))?;
        let flags = nix::fcntl::OFlag::from_bits_truncate(flags) | nix::fcntl::OFlag::O_NONBLOCK;
        nix::fcntl::fcntl(&pair.master, nix::fcntl::FcntlArg::F_SETFL(flags))
            .map_err(step("O_NONBLOCK"))?;
        let link_error = |source| PtyError {
            what: "the symbolic link",
            source,
        };
        if std::fs::symlink_metadata(link).is_ok_and(|m| m.file_type().is_symlink()) {
            std::fs::remove_file(link).map_err(link_error)?;
        }
        std::os::unix::fs::symlink(&slave_path, link).map_err(link_error)?;
        Ok(Self {
            master: pair.master,
            _slave: pair.slave,
            slave_path,
            link: link.to_path_buf(),
        })
    }

    /// The master side's descriptor, to wait on.
    pub fn master(&self) -> BorrowedFd<'_> {
        self.master.as_fd()
    }

    /// The slave's own path (`/dev/pts/N`).
    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    /// The symbolic link.
    pub fn link(&self) -> &Path {
        &self.link
    }

    /// Reads what the host sent into `buf`, without waiting (`EAGAIN` when
    /// nothing is there).
    pub fn read(&self, buf: &mut [u8]) -> Result<usize, Errno> {
        nix::unistd::read(&self.master, buf)
    }

    /// Writes what fits of `bytes` to the host, without waiting (`EAGAIN`
    /// when nothing fits).
    pub fn write(&self, bytes: &[u8]) -> Result<usize, Errno> {
        nix::unistd::write(&self.master, bytes)
    }
}

impl Drop for PtyPair {
    fn drop(&mut self) {
        // Only our own link: a newer device may have taken the path over.
        if std::fs::read_link(&self.link).is_ok_and(|target| target == self.slave_path) {
            let _ = std::fs::remove_file(&self.link);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_cross_the_pair_raw_and_the_link_goes_with_it() {
        let dir = tempfile::tempdir().expect("a folder");
        let link = dir.path().join("ttyTEST");
        let pair = PtyPair::create(&link).expect("a pair");
        assert_eq!(
            std::fs::read_link(&link).ok().as_deref(),
            Some(pair.slave_path())
        );
        use std::os::unix::fs::OpenOptionsExt;
        let host = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(nix::libc::O_NOCTTY)
            .open(&link)
            .expect("the slave opens");
        use std::io::Write;
        (&host).write_all(b"\r\n\x03").expect("written");
        let mut buf = [0u8; 8];
        let mut got = 0;
        for _ in 0..100 {
            match pair.read(&mut buf[got..]) {
                Ok(n) => got += n,
                Err(Errno::EAGAIN) => std::thread::sleep(std::time::Duration::from_millis(2)),
                Err(e) => unreachable!("the master reads: {e}"),
            }
            if got == 3 {
                break;
            }
        }
        // Raw: no translation of CR, no signal for ^C.
        assert_eq!(&buf[..got], b"\r\n\x03");
        assert_eq!(pair.read(&mut buf), Err(Errno::EAGAIN));
        drop(pair);
        assert!(std::fs::symlink_metadata(&link).is_err(), "the link goes");
    }
}

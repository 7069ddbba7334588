//! Serial lines for dodger's device crates, written once for the lidar
//! drivers and the wheel backends (and their emulators):
//!
//! - [`tty`]: a serial tty set raw (8N1, no flow control, modem lines
//!   ignored) at any baud rate, and its DTR line;
//! - [`pty`]: a pseudo-terminal pair whose slave a symbolic link names, as
//!   a USB serial adapter's `/dev/ttyUSB0` would be: the device's side of
//!   an emulator;
//! - [`monotonic_ns`]: the clock every deadline on a line is read on.
//!
//! ```
//! let dir = tempfile::tempdir().unwrap();
//! let pair = serial_io::pty::PtyPair::create(&dir.path().join("ttyDEV")).unwrap();
//! assert!(pair.slave_path().starts_with("/dev/pts"));
//! ```

pub mod pty;
pub mod tty;

/// Now on `CLOCK_MONOTONIC`, ns (0 if the clock could not be read, which
/// makes every deadline already past).
pub fn monotonic_ns() -> u64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
        .unwrap_or(0)
}

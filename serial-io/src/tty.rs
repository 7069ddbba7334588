//! A serial tty set up with `nix::sys::termios` (raw, 8N1, no flow
//! control, the modem lines ignored) and its speed with the Linux
//! `termios2` request, which takes any rate (the RPLIDAR S1's 256000 baud
//! is not one of the POSIX `Bnnn` constants). The `serialport` crate would
//! do the same but is MPL-licensed, outside the project's license policy.

use std::os::fd::{AsRawFd, BorrowedFd};

use nix::errno::Errno;
use nix::sys::termios::{self, ControlFlags, SetArg, SpecialCharacterIndices};

/// Puts the terminal `fd` in raw 8N1 mode, the modem lines ignored, reads
/// returning once `vmin` bytes are there (0: at once, with what there is),
/// without a timer; the speed is left as it is ([`set_speed`]).
pub fn make_raw(fd: BorrowedFd<'_>, vmin: u8) -> Result<(), (&'static str, Errno)> {
    let mut t = termios::tcgetattr(fd).map_err(|e| ("tcgetattr", e))?;
    termios::cfmakeraw(&mut t);
    t.control_flags |= ControlFlags::CLOCAL | ControlFlags::CREAD;
    t.control_flags &= !(ControlFlags::CSTOPB | ControlFlags::CRTSCTS);
    t.control_chars[SpecialCharacterIndices::VMIN as usize] = vmin;
    t.control_chars[SpecialCharacterIndices::VTIME as usize] = 0;
    termios::tcsetattr(fd, SetArg::TCSANOW, &t).map_err(|e| ("tcsetattr", e))
}

/// Sets the terminal `fd`'s input and output speed to `baud`, any rate the
/// driver takes.
// The speed and the modem lines are set with ioctls that nix does not
// wrap; libc's `ioctl` is unsafe by its signature.
#[allow(unsafe_code)]
pub fn set_speed(fd: BorrowedFd<'_>, baud: u32) -> std::io::Result<()> {
    use nix::libc;
    let fd = fd.as_raw_fd();
    let mut t = libc::termios2 {
        c_iflag: 0,
        c_oflag: 0,
        c_cflag: 0,
        c_lflag: 0,
        c_line: 0,
        c_cc: [0; 19],
        c_ispeed: 0,
        c_ospeed: 0,
    };
    // SAFETY: `fd` is an open descriptor, borrowed for the call, and `t` is
    // a valid, writable `termios2` that TCGETS2 fills.
    if unsafe { libc::ioctl(fd, libc::TCGETS2, &mut t) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    t.c_cflag &= !libc::CBAUD;
    t.c_cflag |= libc::BOTHER;
    t.c_ispeed = baud;
    t.c_ospeed = baud;
    // SAFETY: as above; TCSETS2 only reads `t`.
    if unsafe { libc::ioctl(fd, libc::TCSETS2, &t) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Sets (`true`) or clears the serial adapter's DTR line on `fd`; a
/// pseudo-terminal has none, which is an error the caller may ignore.
#[allow(unsafe_code)]
pub fn set_dtr(fd: BorrowedFd<'_>, on: bool) -> std::io::Result<()> {
    use nix::libc;
    let bits: libc::c_int = libc::TIOCM_DTR;
    let request = if on { libc::TIOCMBIS } else { libc::TIOCMBIC };
    // SAFETY: `fd` is open, borrowed for the call; the request reads one
    // `c_int` through the pointer, which points at `bits`.
    if unsafe { libc::ioctl(fd.as_raw_fd(), request, &bits) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

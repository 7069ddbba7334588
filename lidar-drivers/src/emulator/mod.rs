//! Device emulators: the sensor's side of each protocol, fed with scans of
//! a scene (the simulated world in `dodger emulate lidar`, a fixed room in
//! tests), served on a pseudo-terminal pair whose slave a symlink names,
//! as a USB serial adapter's `/dev/ttyUSB0` would be, or on a loopback TCP
//! port, as an Ethernet sensor's address would be.
//!
//! - [`Emulator`]: a protocol's state machine ([`rplidar::RplidarEmulator`],
//!   [`hokuyo::HokuyoEmulator`]).
//! - [`Scene`]: where the scans come from; [`RoomScene`] is a round room.
//! - [`DeviceLink`]: the device's side of the byte stream: [`PtyLink`]
//!   (the pseudo-terminal pair and its symlink) or [`TcpDevice`] (a
//!   listening socket on 127.0.0.1 and the host connected to it).
//! - [`serve`]: the loop that moves bytes between them in real time;
//!   [`Faults`] makes the device hang up or fall silent on request.

pub mod hokuyo;
pub mod rplidar;

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::os::fd::{AsFd, BorrowedFd};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use serial_io::pty::PtyPair;

/// Why an emulator could not run.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// The pseudo-terminal or its symlink could not be set up.
    #[error("cannot set up the pseudo-terminal at {link}: {source}")]
    Pty {
        /// The symlink asked for.
        link: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The listening socket could not be set up.
    #[error("cannot listen on {address}: {source}")]
    Listen {
        /// The address asked for.
        address: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// Reading or writing the device side failed.
    #[error("device I/O: {0}")]
    Io(#[from] std::io::Error),
    /// The scene failed.
    #[error("scene: {0}")]
    Scene(String),
}

/// One scan of a scene: ranges counter-clockwise from `angle_min_rad`.
#[derive(Debug, Clone, Copy)]
pub struct ScanFrame<'a> {
    /// Ranges, m (+inf: no return, NaN: dropout).
    pub ranges_m: &'a [f32],
    /// Angle of beam 0, rad, sensor frame, counter-clockwise.
    pub angle_min_rad: f64,
    /// Angle between beams, rad.
    pub increment_rad: f64,
    /// Time one revolution takes, ns.
    pub period_ns: u64,
}

/// A protocol's sensor side.
pub trait Emulator {
    /// Bytes the host sent.
    fn on_input(&mut self, bytes: &[u8], now_ns: u64);
    /// Whether the host has a scan running.
    fn scanning(&self) -> bool;
    /// A new scan of the scene, taken at `now_ns`.
    fn on_scan(&mut self, frame: &ScanFrame<'_>, now_ns: u64);
    /// The bytes due to the host by `now_ns`.
    fn output(&mut self, now_ns: u64) -> &[u8];
    /// The first `n` bytes of [`Self::output`] went out.
    fn consumed(&mut self, n: usize);
    /// The host went away.
    fn disconnected(&mut self);
}

/// Where the scans come from.
pub trait Scene {
    /// How often [`Self::advance`] must be called, ns.
    fn step_ns(&self) -> u64;
    /// Advances to `now_ns` (`scanning`: the host has a scan running, so
    /// a scene that waits for its sensor may start); returns the scan due,
    /// if one is.
    fn advance(
        &mut self,
        now_ns: u64,
        scanning: bool,
    ) -> Result<Option<ScanFrame<'_>>, EmulatorError>;
}

/// A round room of `radius_m` around the sensor, scanned at a fixed rate:
/// the scene of the tests.
#[derive(Debug, Clone)]
pub struct RoomScene {
    ranges_m: Vec<f32>,
    period_ns: u64,
    next_ns: Option<u64>,
}

impl RoomScene {
    /// `beams` beams at `radius_m`, `rate_hz` revolutions per second.
    pub fn new(beams: usize, radius_m: f32, rate_hz: f64) -> Self {
        Self {
            ranges_m: vec![radius_m; beams.max(2)],
            period_ns: (1e9 / rate_hz.max(0.1)) as u64,
            next_ns: None,
        }
    }

    /// Sets one beam's range (an obstacle), m.
    pub fn set_range(&mut self, beam: usize, range_m: f32) {
        if let Some(r) = self.ranges_m.get_mut(beam) {
            *r = range_m;
        }
    }
}

impl Scene for RoomScene {
    fn step_ns(&self) -> u64 {
        (self.period_ns / 10).max(1)
    }

    fn advance(
        &mut self,
        now_ns: u64,
        _scanning: bool,
    ) -> Result<Option<ScanFrame<'_>>, EmulatorError> {
        let next = *self.next_ns.get_or_insert(now_ns);
        if now_ns < next {
            return Ok(None);
        }
        self.next_ns = Some(next + self.period_ns);
        let beams = self.ranges_m.len();
        Ok(Some(ScanFrame {
            ranges_m: &self.ranges_m,
            angle_min_rad: -std::f64::consts::PI,
            increment_rad: std::f64::consts::TAU / beams as f64,
            period_ns: self.period_ns,
        }))
    }
}

/// A pseudo-terminal pair ([`serial_io::pty::PtyPair`]): the emulator
/// holds the master, the host opens the slave through a symlink at a path
/// of the caller's choice. The emulator also keeps the slave open itself,
/// so a host that closes and reopens the port finds the device still
/// there; dropping the link is unplugging the device (the host's reads
/// fail, the symlink goes).
#[derive(Debug)]
pub struct PtyLink {
    pair: PtyPair,
}

impl PtyLink {
    /// Opens a pair in raw mode and points `link` at its slave (an
    /// existing symlink there is replaced).
    pub fn open(link: &Path) -> Result<Self, EmulatorError> {
        let pair = PtyPair::create(link).map_err(|e| EmulatorError::Pty {
            link: link.display().to_string(),
            source: std::io::Error::new(e.source.kind(), e),
        })?;
        Ok(Self { pair })
    }

    /// The slave's own path (`/dev/pts/N`).
    pub fn slave_path(&self) -> &Path {
        self.pair.slave_path()
    }

    /// The symlink.
    pub fn link(&self) -> &Path {
        self.pair.link()
    }
}

/// Sets `O_NONBLOCK` on `fd`.
pub fn set_nonblocking(fd: &impl AsFd) -> std::io::Result<()> {
    use nix::fcntl::{FcntlArg, OFlag, fcntl};
    let flags = fcntl(fd.as_fd(), FcntlArg::F_GETFL)?;
    let flags = OFlag::from_bits_truncate(flags) | OFlag::O_NONBLOCK;
    fcntl(fd.as_fd(), FcntlArg::F_SETFL(flags))?;
    Ok(())
}

/// The monotonic clock, ns (the clock the service set stamps with).
pub use serial_io::monotonic_ns;

/// What a read of the host's bytes gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HostRead {
    /// This many bytes.
    Bytes(usize),
    /// Nothing yet.
    Nothing,
    /// The host went away (closed its connection).
    Left,
}

/// The device's side of a byte stream to one host.
pub trait DeviceLink {
    /// The descriptor to wait on: the host's bytes, or a host arriving.
    fn fd(&self) -> BorrowedFd<'_>;
    /// Whether a host is connected (a pseudo-terminal always has one).
    fn has_host(&self) -> bool;
    /// [`Self::fd`] is readable without a host: takes the host that came.
    fn accept(&mut self) -> Result<(), EmulatorError>;
    /// Reads what the host sent, without waiting.
    fn read(&mut self, buf: &mut [u8]) -> Result<HostRead, EmulatorError>;
    /// Writes what fits without waiting; a host that went away is dropped
    /// (then [`Self::has_host`] is false).
    fn write(&mut self, bytes: &[u8]) -> Result<usize, EmulatorError>;
    /// Closes the connection to the host, as a sensor that resets does
    /// (nothing for a pseudo-terminal).
    fn hang_up(&mut self);
}

impl DeviceLink for PtyLink {
    fn fd(&self) -> BorrowedFd<'_> {
        self.pair.master()
    }

    fn has_host(&self) -> bool {
        true
    }

    fn accept(&mut self) -> Result<(), EmulatorError> {
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8]) -> Result<HostRead, EmulatorError> {
        match self.pair.read(buf) {
            Ok(n) if n > 0 => Ok(HostRead::Bytes(n)),
            Ok(_) => Ok(HostRead::Nothing),
            Err(nix::errno::Errno::EAGAIN | nix::errno::Errno::EINTR) => Ok(HostRead::Nothing),
            // EIO: no process has the slave open (we keep it, so rare).
            Err(nix::errno::Errno::EIO) => Ok(HostRead::Nothing),
            Err(e) => Err(std::io::Error::from(e).into()),
        }
    }

    fn write(&mut self, bytes: &[u8]) -> Result<usize, EmulatorError> {
        match self.pair.write(bytes) {
            Ok(n) => Ok(n),
            Err(nix::errno::Errno::EAGAIN | nix::errno::Errno::EINTR) => Ok(0),
            Err(nix::errno::Errno::EIO) => Ok(0),
            Err(e) => Err(std::io::Error::from(e).into()),
        }
    }

    fn hang_up(&mut self) {}
}

/// A sensor on the network: a socket listening on a loopback address, and
/// the one host connected to it at a time (as the Ethernet sensors take
/// one connection).
#[derive(Debug)]
pub struct TcpDevice {
    listener: TcpListener,
    host: Option<TcpStream>,
    address: SocketAddr,
}

impl TcpDevice {
    /// Listens on `address` (`127.0.0.1:0` for a free port); only loopback
    /// addresses are taken.
    pub fn bind(address: &str) -> Result<Self, EmulatorError> {
        let error = |e: std::io::Error| EmulatorError::Listen {
            address: address.to_string(),
            source: e,
        };
        let wanted: SocketAddr = address
            .parse()
            .map_err(|e| error(std::io::Error::new(std::io::ErrorKind::InvalidInput, e)))?;
        if !wanted.ip().is_loopback() {
            return Err(error(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "an emulator listens on a loopback address only (127.0.0.1)",
            )));
        }
        let listener = TcpListener::bind(wanted).map_err(error)?;
        listener.set_nonblocking(true).map_err(error)?;
        let address = listener.local_addr().map_err(error)?;
        Ok(Self {
            listener,
            host: None,
            address,
        })
    }

    /// The address listened on (with the port the system chose).
    pub fn address(&self) -> SocketAddr {
        self.address
    }
}

impl DeviceLink for TcpDevice {
    fn fd(&self) -> BorrowedFd<'_> {
        match &self.host {
            Some(host) => host.as_fd(),
            None => self.listener.as_fd(),
        }
    }

    fn has_host(&self) -> bool {
        self.host.is_some()
    }

    fn accept(&mut self) -> Result<(), EmulatorError> {
        match self.listener.accept() {
            Ok((stream, _)) => {
                stream.set_nonblocking(true)?;
                stream.set_nodelay(true)?;
                self.host = Some(stream);
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(()),
            Err(e) => Err(e.into()),
        }
    }

    fn read(&mut self, buf: &mut [u8]) -> Result<HostRead, EmulatorError> {
        let Some(host) = &mut self.host else {
            return Ok(HostRead::Nothing);
        };
        match host.read(buf) {
            Ok(0) => {
                self.host = None;
                Ok(HostRead::Left)
            }
            Ok(n) => Ok(HostRead::Bytes(n)),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(HostRead::Nothing),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(HostRead::Nothing),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => {
                self.host = None;
                Ok(HostRead::Left)
            }
            Err(e) => Err(e.into()),
        }
    }

    fn write(&mut self, bytes: &[u8]) -> Result<usize, EmulatorError> {
        let Some(host) = &mut self.host else {
            return Ok(0);
        };
        match host.write(bytes) {
            Ok(n) => Ok(n),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(0),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::ConnectionReset
                ) =>
            {
                self.host = None;
                Ok(0)
            }
            Err(e) => Err(e.into()),
        }
    }

    fn hang_up(&mut self) {
        if let Some(host) = self.host.take() {
            let _ = host.shutdown(std::net::Shutdown::Both);
        }
    }
}

/// Faults asked of a served device from another thread (tests): hang up
/// on the host once, or stop answering (input dropped, nothing sent)
/// while silent.
#[derive(Debug, Default)]
pub struct Faults {
    hang_up: AtomicBool,
    silent: AtomicBool,
}

impl Faults {
    /// Closes the host's connection at the next step.
    pub fn hang_up(&self) {
        self.hang_up.store(true, Ordering::Relaxed);
    }

    /// Stops (`true`) or resumes answering.
    pub fn set_silent(&self, silent: bool) {
        self.silent.store(silent, Ordering::Relaxed);
    }
}

/// Serves `emulator` on `link` with the scans of `scene` in real time
/// until `stop` says so (checked at every step of the scene).
pub fn serve(
    link: &mut dyn DeviceLink,
    emulator: &mut dyn Emulator,
    scene: &mut dyn Scene,
    stop: &mut dyn FnMut() -> bool,
) -> Result<(), EmulatorError> {
    serve_with_faults(link, emulator, scene, stop, &Faults::default())
}

/// [`serve`], with the `faults` asked for applied at each step.
pub fn serve_with_faults(
    link: &mut dyn DeviceLink,
    emulator: &mut dyn Emulator,
    scene: &mut dyn Scene,
    stop: &mut dyn FnMut() -> bool,
    faults: &Faults,
) -> Result<(), EmulatorError> {
    let step_ns = scene.step_ns().max(100_000);
    let mut next_step_ns = monotonic_ns();
    let mut input = [0u8; 4096];
    loop {
        let now = monotonic_ns();
        if now >= next_step_ns {
            if stop() {
                return Ok(());
            }
            if faults.hang_up.swap(false, Ordering::Relaxed) && link.has_host() {
                link.hang_up();
                emulator.disconnected();
            }
            let scanning = emulator.scanning();
            if let Some(frame) = scene.advance(now, scanning)? {
                emulator.on_scan(&frame, now);
            }
            next_step_ns += step_ns;
            if next_step_ns < now {
                next_step_ns = now + step_ns;
            }
        }
        let silent = faults.silent.load(Ordering::Relaxed);
        let pending = !silent && link.has_host() && !emulator.output(now).is_empty();
        let wait_ms = next_step_ns
            .saturating_sub(monotonic_ns())
            .div_ceil(1_000_000);
        let flags = if pending {
            PollFlags::POLLIN | PollFlags::POLLOUT
        } else {
            PollFlags::POLLIN
        };
        let readable = {
            let mut fds = [PollFd::new(link.fd(), flags)];
            match poll(
                &mut fds,
                PollTimeout::try_from(wait_ms).unwrap_or(PollTimeout::MAX),
            ) {
                Ok(_) | Err(nix::Error::EINTR) => {}
                Err(e) => return Err(EmulatorError::Io(e.into())),
            }
            fds[0]
                .revents()
                .is_some_and(|r| r.intersects(PollFlags::POLLIN | PollFlags::POLLHUP))
        };
        if !link.has_host() {
            if readable {
                link.accept()?;
            }
            continue;
        }
        let now = monotonic_ns();
        match link.read(&mut input)? {
            HostRead::Bytes(_) if silent => {}
            HostRead::Bytes(n) => emulator.on_input(&input[..n], now),
            HostRead::Nothing => {}
            HostRead::Left => {
                emulator.disconnected();
                continue;
            }
        }
        let out = emulator.output(now);
        if silent {
            let n = out.len();
            emulator.consumed(n);
        } else if !out.is_empty() {
            let n = link.write(out)?;
            emulator.consumed(n);
            if !link.has_host() {
                emulator.disconnected();
            }
        }
    }
}

/// An emulator serving on its own thread (for tests): dropping it stops
/// the thread and closes the device's side, which is unplugging the
/// device.
#[derive(Debug)]
pub struct RunningEmulator {
    stop: Arc<AtomicBool>,
    faults: Arc<Faults>,
    thread: Option<std::thread::JoinHandle<Result<(), EmulatorError>>>,
}

impl RunningEmulator {
    /// Opens the link at `link` (the symlink exists when this returns) and
    /// serves `emulator` with `scene` on a new thread.
    pub fn spawn<E, S>(link: &Path, emulator: E, scene: S) -> Result<Self, EmulatorError>
    where
        E: Emulator + Send + 'static,
        S: Scene + Send + 'static,
    {
        Self::spawn_on(PtyLink::open(link)?, emulator, scene)
    }

    /// Listens on 127.0.0.1 at a free port and serves `emulator` there;
    /// returns the emulator and the address.
    pub fn spawn_tcp<E, S>(emulator: E, scene: S) -> Result<(Self, SocketAddr), EmulatorError>
    where
        E: Emulator + Send + 'static,
        S: Scene + Send + 'static,
    {
        let device = TcpDevice::bind("127.0.0.1:0")?;
        let address = device.address();
        Ok((Self::spawn_on(device, emulator, scene)?, address))
    }

    /// Serves `emulator` with `scene` on `link` on a new thread.
    pub fn spawn_on<L, E, S>(
        mut link: L,
        mut emulator: E,
        mut scene: S,
    ) -> Result<Self, EmulatorError>
    where
        L: DeviceLink + Send + 'static,
        E: Emulator + Send + 'static,
        S: Scene + Send + 'static,
    {
        let stop = Arc::new(AtomicBool::new(false));
        let faults = Arc::new(Faults::default());
        let flag = Arc::clone(&stop);
        let asked = Arc::clone(&faults);
        let thread = std::thread::Builder::new()
            .name("emulator".into())
            .spawn(move || {
                serve_with_faults(
                    &mut link,
                    &mut emulator,
                    &mut scene,
                    &mut || flag.load(Ordering::Relaxed),
                    &asked,
                )
            })?;
        Ok(Self {
            stop,
            faults,
            thread: Some(thread),
        })
    }

    /// The faults to ask of the device.
    pub fn faults(&self) -> &Faults {
        &self.faults
    }

    /// Stops the emulator and returns how its loop ended.
    pub fn stop(mut self) -> Result<(), EmulatorError> {
        self.halt()
    }

    fn halt(&mut self) -> Result<(), EmulatorError> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(EmulatorError::Scene("the emulator thread panicked".into())),
            None => Ok(()),
        }
    }
}

impl Drop for RunningEmulator {
    fn drop(&mut self) {
        let _ = self.halt();
    }
}

//! An emulated motor controller served by a thread on a pty in a temporary
//! folder, its motors turning its encoders exactly as commanded, and the
//! loop that drives a wheel backend against it: one support for every
//! backend, over the [`Emulated`] board it talks to.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use services::backends::odrive::OdriveBackend;
use services::backends::roboclaw::RoboClawBackend;
use services::config::{ActuatorConfig, BackendKind, OdriveSection};
use services::stages::actuator::WheelBackend;
use wheel_backends::emulator::{EmulatedOdrive, EmulatedRoboClaw, EmulatorError};
use wheel_backends::serial::monotonic_ns;

/// A board emulator a backend is tested against.
pub trait Emulated: Send + 'static {
    /// What the test sees of the board after a turn.
    type Seen: Copy + Default + Send + std::fmt::Debug;
    /// The backend that speaks to it.
    type Backend: WheelBackend;
    /// A board behind a new pty linked at `link`.
    fn create(link: &Path) -> Self;
    /// The backend's `[actuator]` section for the board on `port`.
    fn config(port: &Path) -> ActuatorConfig;
    /// A backend for the board on `port`.
    fn backend(port: &Path) -> Self::Backend;
    /// Cuts the line (or joins it again) and corrupts `corrupt` more replies.
    fn line(&mut self, cut: bool, corrupt: u32);
    /// Sends `bytes` down the line as they are.
    fn inject(&self, bytes: &[u8]) -> Result<(), EmulatorError>;
    /// Serves the line for up to `timeout_ms`.
    fn serve(&mut self, timeout_ms: u16) -> Result<(), EmulatorError>;
    /// Turns the encoders by the motors' speeds at `now_ns` over `dt_s`;
    /// returns what the test sees.
    fn turn(&mut self, now_ns: u64, dt_s: f64) -> Self::Seen;
    /// Whether the motors turn as the wheel speeds `(left, right)` m/s ask.
    fn at_speeds(seen: &Self::Seen, speeds_m_s: (f64, f64)) -> bool;
    /// The backend's counts of its current link (none while disconnected).
    fn line_counts(backend: &Self::Backend) -> Option<LineCounts>;
    /// Links the backend lost so far.
    fn links_lost(backend: &Self::Backend) -> u64;
}

/// What a backend counted on its line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineCounts {
    /// Replies taken.
    pub replies: u64,
    /// Replies refused for their check (checksum, CRC, a missing
    /// acknowledgement).
    pub bad_check: u64,
    /// Other bytes dropped (malformed lines, stray bytes).
    pub dropped: u64,
}

/// What the test sees of an ODrive.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OdriveSeen {
    /// The motors' velocities, turns/s.
    pub motors_turns_s: [f64; 2],
    /// The axes' error registers.
    pub errors: [u32; 2],
    /// The axes' states.
    pub states: [u32; 2],
    /// Whether each watchdog is enabled.
    pub watchdogs: [bool; 2],
    /// The watchdog timeouts, s.
    pub watchdog_timeouts_s: [f64; 2],
    /// Lines dropped for their checksum.
    pub checksum_errors: u64,
}

impl Emulated for EmulatedOdrive {
    type Seen = OdriveSeen;
    type Backend = OdriveBackend;

    fn create(link: &Path) -> Self {
        EmulatedOdrive::create(link).expect("a pty")
    }

    /// 2 turns per metre, a 200 ms watchdog.
    fn config(port: &Path) -> ActuatorConfig {
        ActuatorConfig {
            backend: BackendKind::Odrive,
            port: Some(port.to_path_buf()),
            odrive: OdriveSection { turns_per_m: 2.0 },
            ..ActuatorConfig::default()
        }
    }

    fn backend(port: &Path) -> OdriveBackend {
        OdriveBackend::new(&Self::config(port))
    }

    fn line(&mut self, cut: bool, corrupt: u32) {
        self.cut = cut;
        self.corrupt_replies += corrupt;
    }

    fn inject(&self, bytes: &[u8]) -> Result<(), EmulatorError> {
        EmulatedOdrive::inject(self, bytes)
    }

    fn serve(&mut self, timeout_ms: u16) -> Result<(), EmulatorError> {
        EmulatedOdrive::serve(self, timeout_ms)
    }

    fn turn(&mut self, now_ns: u64, dt_s: f64) -> OdriveSeen {
        let motors = self.board.motor_turns_s(now_ns);
        self.board.advance_encoders(motors, dt_s);
        let b = &self.board;
        OdriveSeen {
            motors_turns_s: motors,
            errors: [b.axis_error(0), b.axis_error(1)],
            states: [b.axis_state(0), b.axis_state(1)],
            watchdogs: [b.watchdog_enabled(0), b.watchdog_enabled(1)],
            watchdog_timeouts_s: [b.watchdog_timeout_s(0), b.watchdog_timeout_s(1)],
            checksum_errors: b.checksum_errors(),
        }
    }

    fn at_speeds(seen: &OdriveSeen, (left, right): (f64, f64)) -> bool {
        near(seen.motors_turns_s, [2.0 * left, 2.0 * right])
    }

    fn line_counts(backend: &OdriveBackend) -> Option<LineCounts> {
        backend.counters().map(|c| LineCounts {
            replies: c.replies,
            bad_check: c.checksum_errors,
            dropped: c.malformed + c.stray_bytes,
        })
    }

    fn links_lost(backend: &OdriveBackend) -> u64 {
        backend.links_lost()
    }
}

/// What the test sees of a RoboClaw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RoboClawSeen {
    /// The motors' speeds, counts/s.
    pub motors_counts_s: [i32; 2],
    /// Whether the serial timeout stopped them.
    pub timed_out: bool,
    /// The serial timeout set, 100 ms units.
    pub timeout_tenths: u8,
    /// Packets dropped for their CRC.
    pub crc_errors: u64,
}

impl Emulated for EmulatedRoboClaw {
    type Seen = RoboClawSeen;
    type Backend = RoboClawBackend;

    /// A board at 0x80.
    fn create(link: &Path) -> Self {
        EmulatedRoboClaw::create(link, 0x80).expect("a pty")
    }

    /// 10 000 counts per metre.
    fn config(port: &Path) -> ActuatorConfig {
        ActuatorConfig {
            backend: BackendKind::RoboClaw,
            port: Some(port.to_path_buf()),
            counts_per_m: 10_000.0,
            ..ActuatorConfig::default()
        }
    }

    fn backend(port: &Path) -> RoboClawBackend {
        RoboClawBackend::new(&Self::config(port))
    }

    fn line(&mut self, cut: bool, corrupt: u32) {
        self.cut = cut;
        self.corrupt_replies += corrupt;
    }

    fn inject(&self, bytes: &[u8]) -> Result<(), EmulatorError> {
        EmulatedRoboClaw::inject(self, bytes)
    }

    fn serve(&mut self, timeout_ms: u16) -> Result<(), EmulatorError> {
        EmulatedRoboClaw::serve(self, timeout_ms)
    }

    fn turn(&mut self, now_ns: u64, dt_s: f64) -> RoboClawSeen {
        let motors = self.board.motor_counts_s(now_ns);
        self.board
            .advance_encoders([f64::from(motors[0]), f64::from(motors[1])], dt_s);
        RoboClawSeen {
            motors_counts_s: motors,
            timed_out: self.board.timed_out(),
            timeout_tenths: self.board.serial_timeout_tenths(),
            crc_errors: self.board.crc_errors(),
        }
    }

    fn at_speeds(seen: &RoboClawSeen, (left, right): (f64, f64)) -> bool {
        // A board stopped by its serial timeout does not turn as asked.
        let counts = |v: f64| (v * 10_000.0).round() as i32;
        seen.motors_counts_s == [counts(left), counts(right)] && !seen.timed_out
    }

    fn line_counts(backend: &RoboClawBackend) -> Option<LineCounts> {
        backend.counters().map(|c| LineCounts {
            replies: c.replies,
            bad_check: c.crc_errors + c.not_acknowledged,
            dropped: c.stray_bytes,
        })
    }

    fn links_lost(backend: &RoboClawBackend) -> u64 {
        backend.links_lost()
    }
}

/// What the test can do to the board and sees of it.
pub struct Controls<S> {
    /// Ends the thread (the pty closes: an unplugged board).
    pub stop: AtomicBool,
    /// Cuts the line both ways.
    pub cut: AtomicBool,
    /// Replies to corrupt next.
    pub corrupt: AtomicU32,
    /// Bytes to send down the line once.
    pub garbage: Mutex<Vec<u8>>,
    /// The board's state at the thread's last turn.
    pub seen: Mutex<S>,
}

/// A board on its own thread.
pub struct Board<E: Emulated> {
    /// The controls.
    pub controls: Arc<Controls<E::Seen>>,
    thread: Option<JoinHandle<()>>,
}

impl<E: Emulated> Board<E> {
    /// Starts a board linked at `link`.
    pub fn start(link: &Path) -> Self {
        let controls = Arc::new(Controls {
            stop: AtomicBool::new(false),
            cut: AtomicBool::new(false),
            corrupt: AtomicU32::new(0),
            garbage: Mutex::new(Vec::new()),
            seen: Mutex::new(E::Seen::default()),
        });
        let mut emulator = E::create(link);
        let c = Arc::clone(&controls);
        let thread = std::thread::spawn(move || {
            let mut last = monotonic_ns();
            while !c.stop.load(Ordering::Relaxed) {
                emulator.line(
                    c.cut.load(Ordering::Relaxed),
                    c.corrupt.swap(0, Ordering::Relaxed),
                );
                {
                    let mut garbage = c.garbage.lock().expect("not poisoned");
                    if !garbage.is_empty() {
                        emulator.inject(&garbage).expect("the pty takes bytes");
                        garbage.clear();
                    }
                }
                emulator.serve(1).expect("the pty serves");
                let now = monotonic_ns();
                let dt_s = (now - last) as f64 * 1e-9;
                last = now;
                *c.seen.lock().expect("not poisoned") = emulator.turn(now, dt_s);
            }
        });
        Self {
            controls,
            thread: Some(thread),
        }
    }

    /// The board's state.
    pub fn seen(&self) -> E::Seen {
        *self.controls.seen.lock().expect("not poisoned")
    }

    /// Cuts the line both ways (`true`) or joins it again.
    pub fn cut(&self, cut: bool) {
        self.controls.cut.store(cut, Ordering::Relaxed);
    }

    /// Corrupts the next `replies` replies.
    pub fn corrupt(&self, replies: u32) {
        self.controls.corrupt.store(replies, Ordering::Relaxed);
    }

    /// Sends `bytes` down the line once.
    pub fn send_garbage(&self, bytes: &[u8]) {
        *self.controls.garbage.lock().expect("not poisoned") = bytes.to_vec();
    }

    /// Stops the thread and closes the pty.
    pub fn unplug(mut self) {
        self.stop_thread();
    }

    fn stop_thread(&mut self) {
        self.controls.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl<E: Emulated> Drop for Board<E> {
    fn drop(&mut self) {
        self.stop_thread();
    }
}

/// How long a test waits for a backend to reach what it expects.
pub const LIMIT: Duration = Duration::from_secs(10);

/// Drives `backend` at `left`, `right` (m/s) every 10 ms until `done` says
/// so or `limit` passes; returns whether `done` said so.
pub fn drive_until<B: WheelBackend>(
    backend: &mut B,
    (left, right): (f64, f64),
    limit: Duration,
    mut done: impl FnMut(&mut B) -> bool,
) -> bool {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        backend
            .apply(left, right, monotonic_ns())
            .expect("the backend handles its faults");
        if done(backend) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

/// A board linked at `link` and a backend driven at `speeds` until it has
/// no fault (asserted).
pub fn connected<E: Emulated>(link: &Path, speeds: (f64, f64)) -> (Board<E>, E::Backend) {
    let board = Board::<E>::start(link);
    let mut backend = E::backend(link);
    assert!(drive_until(&mut backend, speeds, LIMIT, |b| b
        .fault()
        .is_none()));
    (board, backend)
}

/// The last odometry sample `backend` gives, `(left, right)` m/s.
pub fn last_measurement<B: WheelBackend>(backend: &mut B) -> Option<(f64, f64)> {
    let mut last = None;
    backend
        .measured(&mut |l, r, _| last = Some((l, r)))
        .expect("measured never fails");
    last
}

/// Whether `v` is `want` within a millionth.
pub fn near(v: [f64; 2], want: [f64; 2]) -> bool {
    v.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-6)
}

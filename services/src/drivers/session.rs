//! A device-paced driver's connection life, the same for every sensor on a
//! [`Link`]: the device while it is connected, the stall limit (a number of
//! scan periods once scans come, a longer wait for the first scan), the
//! read of what arrived (a failed read is the device lost), the close and
//! the reconnect with bounded backoff (0.2 s doubling to 2 s), and the
//! count and measured period of the scans published. A [`SessionDriver`]
//! is the lidar driver of a [`Sensor`] over its session.

use std::os::fd::BorrowedFd;

use ipc_types::LaserScan;

use super::link::Link;
use super::{LidarDriver, TickOutcome};
use crate::stage::StageError;
use runtime::clock::monotonic_ns;
use runtime::ipc::TopicPublisher;

/// Tick of a session driver's loop: how often a stall and a due reconnect
/// are checked, ns.
pub const TICK_NS: u64 = 10_000_000;
/// Reconnect backoff bounds, ns.
const BACKOFF_MIN_NS: u64 = 200_000_000;
const BACKOFF_MAX_NS: u64 = 2_000_000_000;

/// A connected sensor, as a session holds it.
pub trait SessionDevice {
    /// The byte stream to the sensor.
    fn link(&self) -> &Link;
    /// The byte stream to the sensor, to read from.
    fn link_mut(&mut self) -> &mut Link;
    /// Stops the sensor's stream, as far as it still listens.
    fn stop(&mut self);
}

/// The scans a session has published: how many, when the last came, and
/// the period measured between the stamps of the last two.
#[derive(Debug, Clone, Copy, Default)]
pub struct ScanCount {
    /// Scans published, and so the sequence number of the next.
    pub seq: u64,
    last_scan_ns: u64,
    last_stamp_ns: Option<u64>,
    period_ns: Option<u64>,
}

impl ScanCount {
    /// A scan stamped `stamp_ns` is about to be published: measures the
    /// period from the previous stamp; returns the period to publish, ns
    /// (`nominal_ns` until one is measured).
    pub fn stamp(&mut self, stamp_ns: u64, nominal_ns: u64) -> u64 {
        if let Some(last) = self.last_stamp_ns {
            let measured = stamp_ns.saturating_sub(last);
            if measured > 0 {
                self.period_ns = Some(measured);
            }
        }
        self.last_stamp_ns = Some(stamp_ns);
        self.period_ns.unwrap_or(nominal_ns)
    }

    /// The scan was published, from bytes that arrived at `arrival_ns`.
    pub fn published(&mut self, arrival_ns: u64) {
        self.seq += 1;
        self.last_scan_ns = arrival_ns;
    }
}

/// What a tick of the session found.
#[derive(Debug)]
pub enum SessionTick<'a, D> {
    /// No device: not yet time to reconnect, the reconnect failed, or the
    /// device stalled and was closed at this tick.
    Waiting,
    /// The device was connected again at this tick.
    Reconnected(&'a D),
    /// The device is connected and not stalled.
    Connected {
        /// The device.
        device: &'a D,
        /// Whether its error count grew since it was last reported.
        errors_grew: bool,
    },
}

/// Bytes that arrived from the device.
#[derive(Debug)]
pub struct Arrived<'a, D> {
    /// The device they came from (its decoder).
    pub device: &'a mut D,
    /// The bytes.
    pub bytes: &'a [u8],
    /// When they were read, monotonic ns.
    pub arrival_ns: u64,
    /// The scans published so far.
    pub scans: &'a mut ScanCount,
}

/// The connection life of a sensor `D`.
#[derive(Debug)]
pub struct DeviceSession<D: SessionDevice> {
    /// The sensor's name in messages ("RPLIDAR", "Hokuyo").
    label: &'static str,
    /// The port or address.
    name: String,
    device: Option<D>,
    buf: Box<[u8]>,
    first_scan_timeout_ns: u64,
    stall_scans: f64,
    connected_ns: u64,
    reconnect_at_ns: u64,
    backoff_ns: u64,
    errors_reported: u64,
    scans: ScanCount,
}

impl<D: SessionDevice> DeviceSession<D> {
    /// A session on the connected `device` at `name` (its port or
    /// address), reading `buf_len` bytes at a time: `first_scan_timeout_ns`
    /// is the wait for the first scan after a connect, `stall_scans` the
    /// scan periods without a scan that count as a stall afterwards.
    pub fn new(
        label: &'static str,
        name: String,
        device: D,
        buf_len: usize,
        first_scan_timeout_ns: u64,
        stall_scans: f64,
    ) -> Self {
        let now = monotonic_ns();
        Self {
            label,
            name,
            device: Some(device),
            buf: vec![0; buf_len].into_boxed_slice(),
            first_scan_timeout_ns,
            stall_scans,
            connected_ns: now,
            reconnect_at_ns: 0,
            backoff_ns: BACKOFF_MIN_NS,
            errors_reported: 0,
            scans: ScanCount {
                last_scan_ns: now,
                ..ScanCount::default()
            },
        }
    }

    /// The connected device, if there is one.
    pub fn device(&self) -> Option<&D> {
        self.device.as_ref()
    }

    /// The connected device's descriptor, for the loop to wait on.
    pub fn fd(&self) -> Option<BorrowedFd<'_>> {
        self.device.as_ref().map(|d| d.link().fd())
    }

    /// Scans published.
    pub fn scans(&self) -> u64 {
        self.scans.seq
    }

    /// One tick at `now_ns`: without a device, reconnects with `connect`
    /// when the backoff is over; with one, closes it when it stalled, and
    /// otherwise reads its error count with `errors` (checksum errors,
    /// malformed frames) to say whether it grew.
    pub fn tick<E: std::fmt::Display>(
        &mut self,
        now_ns: u64,
        outcome: &mut TickOutcome,
        connect: impl FnOnce() -> Result<D, E>,
        errors: impl FnOnce(&D) -> u64,
    ) -> SessionTick<'_, D> {
        if self.device.is_none() {
            if now_ns < self.reconnect_at_ns {
                return SessionTick::Waiting;
            }
            return match connect() {
                Ok(device) => {
                    self.attach(device);
                    self.backoff_ns = BACKOFF_MIN_NS;
                    outcome.device_changed = true;
                    match &self.device {
                        Some(device) => SessionTick::Reconnected(device),
                        None => SessionTick::Waiting,
                    }
                }
                Err(e) => {
                    tracing::warn!(
                        retry_in_ms = self.backoff_ns / 1_000_000,
                        "reconnect failed: {e}"
                    );
                    self.reconnect_at_ns = now_ns + self.backoff_ns;
                    self.backoff_ns = (self.backoff_ns * 2).min(BACKOFF_MAX_NS);
                    SessionTick::Waiting
                }
            };
        }
        let limit_ns = match self.scans.period_ns {
            Some(p) if self.scans.seq > 0 => (p as f64 * self.stall_scans) as u64,
            _ => self.first_scan_timeout_ns,
        };
        let since = self.scans.last_scan_ns.max(self.connected_ns);
        let silent_ns = now_ns.saturating_sub(since);
        if silent_ns > limit_ns {
            tracing::warn!(
                device = %self.name,
                silent_ms = silent_ns / 1_000_000,
                "{} stalled: no scan; reconnecting",
                self.label
            );
            self.disconnect(now_ns, outcome);
        }
        let Some(device) = &self.device else {
            return SessionTick::Waiting;
        };
        let count = errors(device);
        let errors_grew = count > self.errors_reported;
        self.errors_reported = self.errors_reported.max(count);
        SessionTick::Connected {
            device,
            errors_grew,
        }
    }

    /// The device is readable at `now_ns`: reads what arrived (nothing
    /// without a device; a failed read closes it for a reconnect).
    pub fn read(&mut self, now_ns: u64, outcome: &mut TickOutcome) -> Option<Arrived<'_, D>> {
        let read = self
            .device
            .as_mut()?
            .link_mut()
            .read_available(&mut self.buf);
        match read {
            Ok(n) => Some(Arrived {
                device: self.device.as_mut()?,
                bytes: &self.buf[..n],
                arrival_ns: monotonic_ns(),
                scans: &mut self.scans,
            }),
            Err(e) => {
                tracing::warn!(
                    device = %self.name,
                    "{} lost: {e}; reconnecting",
                    self.label
                );
                self.disconnect(now_ns, outcome);
                None
            }
        }
    }

    /// Takes a connected device: the waits start afresh.
    fn attach(&mut self, device: D) {
        let now = monotonic_ns();
        self.connected_ns = now;
        self.scans.last_scan_ns = now;
        self.errors_reported = 0;
        self.device = Some(device);
    }

    fn disconnect(&mut self, now_ns: u64, outcome: &mut TickOutcome) {
        if let Some(mut device) = self.device.take() {
            device.stop();
        }
        self.scans.last_stamp_ns = None;
        self.reconnect_at_ns = now_ns + self.backoff_ns;
        outcome.device_changed = true;
    }
}

/// A sensor as a [`SessionDriver`] runs it: how it connects, what it does
/// when it is connected again, which errors it reports, and how the bytes
/// that arrived become scans.
pub trait Sensor {
    /// The connected device.
    type Device: SessionDevice;
    /// Why a connect failed.
    type Error: std::fmt::Display;
    /// Connects to the device (again).
    fn connect(&self) -> Result<Self::Device, Self::Error>;
    /// The device was connected again.
    fn reconnected(&mut self, device: &Self::Device);
    /// The device's count of errors on the line so far.
    fn errors(device: &Self::Device) -> u64;
    /// Logs the device's errors (their count grew).
    fn report_errors(&self, device: &Self::Device);
    /// Decodes what arrived and publishes the scans it completes.
    fn arrived(
        &mut self,
        arrived: Arrived<'_, Self::Device>,
        scans: &mut TopicPublisher<LaserScan>,
        outcome: &mut TickOutcome,
    ) -> Result<(), StageError>;
}

/// The lidar driver of a sensor paced by its device's bytes: the sensor
/// and its session.
pub struct SessionDriver<S: Sensor> {
    sensor: S,
    session: DeviceSession<S::Device>,
}

impl<S: Sensor> SessionDriver<S> {
    /// The driver of `sensor` over `session`.
    pub fn from_parts(sensor: S, session: DeviceSession<S::Device>) -> Self {
        Self { sensor, session }
    }

    /// Scans published.
    pub fn scans(&self) -> u64 {
        self.session.scans()
    }

    /// The connected device, if there is one.
    pub fn connected(&self) -> Option<&S::Device> {
        self.session.device()
    }
}

impl<S: Sensor> LidarDriver for SessionDriver<S> {
    fn tick_period_ns(&self) -> u64 {
        TICK_NS
    }

    fn tick(
        &mut self,
        now_ns: u64,
        _scans: &mut TopicPublisher<LaserScan>,
    ) -> Result<TickOutcome, StageError> {
        let mut outcome = TickOutcome::default();
        let sensor = &self.sensor;
        match self
            .session
            .tick(now_ns, &mut outcome, || sensor.connect(), S::errors)
        {
            SessionTick::Waiting => {}
            SessionTick::Reconnected(device) => self.sensor.reconnected(device),
            SessionTick::Connected {
                device,
                errors_grew,
            } => {
                if errors_grew {
                    self.sensor.report_errors(device);
                }
            }
        }
        Ok(outcome)
    }

    fn device(&self) -> Option<BorrowedFd<'_>> {
        self.session.fd()
    }

    fn on_readable(
        &mut self,
        now_ns: u64,
        scans: &mut TopicPublisher<LaserScan>,
    ) -> Result<TickOutcome, StageError> {
        let mut outcome = TickOutcome::default();
        if let Some(arrived) = self.session.read(now_ns, &mut outcome) {
            self.sensor.arrived(arrived, scans, &mut outcome)?;
        }
        Ok(outcome)
    }
}

impl<D: SessionDevice> Drop for DeviceSession<D> {
    fn drop(&mut self) {
        if let Some(device) = &mut self.device {
            device.stop();
        }
    }
}

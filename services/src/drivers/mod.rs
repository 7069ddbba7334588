//! Lidar drivers: where the `lidar` process gets its scans. One
//! implementation per source; a hardware driver is one more implementation
//! of [`LidarDriver`], and nothing else changes.
//!
//! Two kinds of pacing: the sim and replay drivers are ticked at their own
//! fixed rate; a device-paced driver (rplidar, hokuyo) also hands the loop its
//! device's descriptor ([`LidarDriver::device`]), and the loop calls
//! [`LidarDriver::on_readable`] when bytes arrive, beside the ticks that
//! watch for a stalled device and reconnect it. Both device-paced drivers
//! are a [`session::SessionDriver`]: the connection life written once, the
//! sensor's protocol apart.

pub mod hokuyo;
pub mod link;
pub mod replay;
pub mod ros2;
pub mod rplidar;
pub mod session;
pub mod sim;

use std::os::fd::BorrowedFd;

use ipc_types::LaserScan;

use crate::stage::StageError;
use runtime::ipc::TopicPublisher;

/// What a tick of a driver did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TickOutcome {
    /// The scan published, as `(seq, origin time ns)`, if one was.
    pub scan: Option<(u64, u64)>,
    /// Beams dropped because the source had more than the message holds.
    pub truncated_beams: u64,
    /// Whether the source has nothing more to give (end of a recording).
    pub finished: bool,
    /// The device's descriptor was closed or replaced: the loop must stop
    /// watching the old one and watch [`LidarDriver::device`] again.
    pub device_changed: bool,
}

/// What a driver writes into a published scan beside its ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMeta {
    /// The scan's sequence number at its source.
    pub seq: u64,
    /// When the scan was taken, monotonic ns.
    pub origin_ns: u64,
    /// Angle of beam 0, rad.
    pub angle_min_rad: f32,
    /// Angle between beams, rad.
    pub angle_increment_rad: f32,
    /// Shortest valid range, m.
    pub range_min_m: f32,
    /// Longest valid range, m.
    pub range_max_m: f32,
    /// Time between scans, s.
    pub scan_period_s: f32,
    /// The sensor's pose on the robot: x, y (m) and yaw (rad).
    pub mount: [f32; 3],
}

impl ScanMeta {
    /// Writes these fields into `scan` (its header's origin and the scan's
    /// geometry; the ranges are the caller's).
    pub fn write_to(&self, scan: &mut LaserScan) {
        scan.header.origin_scan_seq = self.seq;
        scan.header.origin_scan_time_ns = self.origin_ns;
        scan.angle_min_rad = self.angle_min_rad;
        scan.angle_increment_rad = self.angle_increment_rad;
        scan.range_min_m = self.range_min_m;
        scan.range_max_m = self.range_max_m;
        scan.scan_period_s = self.scan_period_s;
        let [x, y, yaw] = self.mount;
        scan.sensor_x_m = x;
        scan.sensor_y_m = y;
        scan.sensor_yaw_rad = yaw;
    }
}

/// A mount of the configuration (`lidar.mount`: x, y in m, yaw in rad) as
/// the scan carries it.
pub fn mount_f32(mount: [f64; 3]) -> [f32; 3] {
    mount.map(|v| v as f32)
}

/// A source of scans, ticked by the `lidar` process's fixed-rate loop.
pub trait LidarDriver {
    /// Period of the loop's tick, ns: the rate at which the driver must be
    /// polled (a sensor's scan rate, a simulation's physics step).
    fn tick_period_ns(&self) -> u64;

    /// One tick at monotonic `now_ns` (the tick's deadline): publish what is
    /// due into `scans`
    /// (loan, write in place, send) and anything else the driver carries.
    fn tick(
        &mut self,
        now_ns: u64,
        scans: &mut TopicPublisher<LaserScan>,
    ) -> Result<TickOutcome, StageError>;

    /// The descriptor whose bytes pace this driver, while it has one (a
    /// connected device); none for drivers paced by their ticks alone.
    fn device(&self) -> Option<BorrowedFd<'_>> {
        None
    }

    /// The device's descriptor is readable (or hung up) at `now_ns`: read
    /// what arrived and publish the scan it completes.
    fn on_readable(
        &mut self,
        _now_ns: u64,
        _scans: &mut TopicPublisher<LaserScan>,
    ) -> Result<TickOutcome, StageError> {
        Ok(TickOutcome::default())
    }
}

/// What a probe of a lidar (`dodger lidar probe`) measured of the scans it
/// read, the same for every sensor; each sensor's report adds what its
/// protocol tells beside it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ProbedScans {
    /// Beams of the published scan.
    pub beams: usize,
    /// Scans per second, measured over the scans read (0 when the time
    /// between them was none).
    pub rate_hz: f64,
    /// Beams of the scan summarised with a valid distance.
    pub valid_beams: usize,
    /// Nearest valid distance, m.
    pub min_range_m: Option<f32>,
    /// Farthest valid distance, m.
    pub max_range_m: Option<f32>,
    /// Checksum errors while reading them.
    pub checksum_errors: u64,
}

impl ProbedScans {
    /// Scans of `beams` beams, one every `period_s`, the one summarised
    /// with the valid distances `valid_ranges_m`.
    pub fn new(beams: usize, period_s: f64, valid_ranges_m: &[f32], checksum_errors: u64) -> Self {
        Self {
            beams,
            rate_hz: if period_s > 0.0 { 1.0 / period_s } else { 0.0 },
            valid_beams: valid_ranges_m.len(),
            min_range_m: valid_ranges_m.iter().copied().reduce(f32::min),
            max_range_m: valid_ranges_m.iter().copied().reduce(f32::max),
            checksum_errors,
        }
    }
}

//! Readers for recorded lidar logs: the data layer of the `replay` lidar driver.
//!
//! A [`Recording`] opens a CARMEN text log (`.log`, `.log.gz`) or a ROS 1 bag v2.0 (`.bag`, or a
//! `.bag.zip` holding one) and yields [`ReplayEvent`]s, laser scans ([`ScanRecord`]) and
//! odometry samples ([`OdometryRecord`]), in non-decreasing sensor time ([`ReplayEvent::time_ns`],
//! on the recording's own clock). Opening reads and decodes the whole file, so the driver's
//! loop later only moves ready events out: no file I/O and no parsing while it paces them.
//! [`RecordingSummary`] is what the launcher prints about a recording.
//!
//! Times that step backwards within a stream are raised to the previous time (file order is
//! kept, see [`RecordingSummary::time_fixes`]). A file that ends early or holds corrupted bytes
//! still delivers what was read before the fault, then the fault as a [`ReplayError`]. Nothing
//! here panics on bad input.
//!
//! # Example
//!
//! ```
//! use std::path::Path;
//! use services::replay::{Recording, ReplayError, ReplayEvent};
//!
//! // One FLASER line: 3 beams (the last is the no-return code), pose, times, host.
//! let log = "FLASER 3 1.0 2.5 81.83 0.5 0.0 0.0 0.5 0.0 0.0 12.5 pippo 12.5\n";
//! let recording = Recording::from_carmen_log(Path::new("inline.log"), log.as_bytes())?;
//! assert_eq!(recording.summary().scans, 1);
//! for event in recording {
//!     match event? {
//!         ReplayEvent::Scan(scan) => {
//!             assert_eq!(scan.time_ns, 12_500_000_000);
//!             assert_eq!(scan.ranges_m, [1.0, 2.5, f32::INFINITY]);
//!         }
//!         ReplayEvent::Odometry(odometry) => assert_eq!(odometry.x_m, 0.5),
//!     }
//! }
//! # Ok::<(), ReplayError>(())
//! ```

pub mod bag_writer;
mod carmen;
mod cursor;
mod error;
mod frames;
mod recording;
mod ros_message;
mod rosbag;
mod timeline;

pub use error::{Location, ReplayError};
pub use recording::{Recording, RecordingFormat, RecordingSummary, ReplayOptions};

/// One thing the replay driver publishes.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplayEvent {
    /// A laser scan.
    Scan(ScanRecord),
    /// A pose of the robot.
    Odometry(OdometryRecord),
}

impl ReplayEvent {
    /// Sensor time of the event, ns on the recording's own clock.
    pub fn time_ns(&self) -> u64 {
        match self {
            Self::Scan(scan) => scan.time_ns,
            Self::Odometry(odometry) => odometry.time_ns,
        }
    }
}

/// Where the laser sits on the robot: its pose in the robot's base frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SensorMounting {
    /// Forward offset, m.
    pub x_m: f32,
    /// Leftward offset, m.
    pub y_m: f32,
    /// Heading of the laser's x axis, rad, counter-clockwise.
    pub yaw_rad: f32,
}

/// One hand-annotated person (a `leg_tracker/Person` message). It has no header: it belongs
/// to the scans around its record time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PersonAnnotation {
    /// When the recorder stored the annotation, ns.
    pub record_time_ns: u64,
    /// The annotator's id of the person.
    pub id: u32,
    /// Position x, m, in the laser's frame.
    pub x_m: f64,
    /// Position y, m, in the laser's frame.
    pub y_m: f64,
}

/// One laser scan. Beam `i` points at `angle_min_rad + i * angle_increment_rad` in the laser's
/// frame (counter-clockwise, 0 = the laser's +x axis).
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRecord {
    /// Sensor time, ns: the header stamp (bags) or the `ipc_timestamp` (CARMEN), after the
    /// ordering fix.
    pub time_ns: u64,
    /// When the recorder stored the scan, ns: the bag record time or the CARMEN
    /// `logger_timestamp`, as written (not reordered).
    pub record_time_ns: u64,
    /// Angle of beam 0, rad.
    pub angle_min_rad: f32,
    /// Angle between consecutive beams, rad (positive: counter-clockwise).
    pub angle_increment_rad: f32,
    /// Smallest valid range, m (0 when the log does not say).
    pub range_min_m: f32,
    /// Largest valid range, m.
    pub range_max_m: f32,
    /// Time between scans, s: the message's `scan_time`, else the median spacing of the
    /// recording's scans (0 with a single scan).
    pub scan_period_s: f32,
    /// The laser's pose on the robot.
    pub mounting: SensorMounting,
    /// Ranges, m. `+inf` is "no return"; NaN and 0.0 are kept as recorded. A reading is a
    /// valid return only when finite and within `[range_min_m, range_max_m]`.
    pub ranges_m: Vec<f32>,
}

impl ScanRecord {
    /// Fills `scan` with this recorded scan, as scan `seq` taken at
    /// `stamp_ns` (the replay driver's clock, or the recording's own).
    pub fn write_to(&self, scan: &mut ipc_types::LaserScan, seq: u64, stamp_ns: u64) {
        crate::drivers::ScanMeta {
            seq,
            origin_ns: stamp_ns,
            angle_min_rad: self.angle_min_rad,
            angle_increment_rad: self.angle_increment_rad,
            range_min_m: self.range_min_m,
            range_max_m: self.range_max_m,
            scan_period_s: self.scan_period_s,
            mount: [self.mounting.x_m, self.mounting.y_m, self.mounting.yaw_rad],
        }
        .write_to(scan);
        scan.set_ranges(&self.ranges_m);
    }
}

/// One pose of the robot's base in the odometry (or corrected map) frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryRecord {
    /// Sensor time, ns, after the ordering fix (for CARMEN, that of the scan it came with).
    pub time_ns: u64,
    /// When the recorder stored the sample, ns, as written.
    pub record_time_ns: u64,
    /// Position x, m.
    pub x_m: f64,
    /// Position y, m.
    pub y_m: f64,
    /// Heading, rad, in (-pi, pi].
    pub yaw_rad: f64,
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Turn rate, rad/s, counter-clockwise positive.
    pub omega_rad_s: f64,
}

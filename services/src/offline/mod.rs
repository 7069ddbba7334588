//! Offline tracking: a recording run through the tracker process's own
//! per-scan code ([`TrackerCore`]) in lockstep, as fast as it goes, and the
//! tracks scored against the recording's annotated people ([`clear_mot`]).
//!
//! Events are fed in the recording's time order, exactly as the replay
//! driver publishes them: odometry samples go into the pose history, each
//! scan is tracked with the pose at its own time. The tracks of each scan
//! are handed to a visitor with the sensor's pose, so that they can be
//! written out in the odometry and in the sensor frame.

pub mod clear_mot;

use controller::geometry::RobotState;
use controller::perception::{Tracker, TrackingConfig};
use controller::robot::RobotParams;
use ipc_types::{
    LaserScan, MotionState, Odometry, PerceptionStatus, Track, TrackedObstacles, Zeroable,
};
use nalgebra::{Isometry2, Point2, Vector2};

use crate::config::OdometrySource;
use crate::replay::{Recording, ReplayError, ReplayEvent};
use crate::stages::tracker::TrackerCore;

/// One scan's outcome, as the visitor of [`track_recording`] sees it.
#[derive(Debug)]
pub struct TrackedScan<'a> {
    /// Index of the scan in the recording, from 0.
    pub index: usize,
    /// The scan's sensor time, ns on the recording's clock.
    pub time_ns: u64,
    /// When the recorder stored the scan, ns.
    pub record_time_ns: u64,
    /// The sensor's pose in the odometry frame at the scan's time; `None`
    /// when odometry had no pose then (the scan is a fault).
    pub sensor_in_odom: Option<Isometry2<f64>>,
    /// The tracker's output for the scan.
    pub obstacles: &'a TrackedObstacles,
}

impl TrackedScan<'_> {
    /// The tracks of the scan.
    pub fn tracks(&self) -> &[Track] {
        let count = (self.obstacles.track_count as usize).min(self.obstacles.tracks.len());
        &self.obstacles.tracks[..count]
    }

    /// A point of the odometry frame in the sensor's frame, when the pose is known.
    pub fn to_sensor(&self, x_m: f64, y_m: f64) -> Option<Point2<f64>> {
        self.sensor_in_odom
            .map(|pose| pose.inverse_transform_point(&Point2::new(x_m, y_m)))
    }

    /// The tracks whose state `keep` accepts, as people at their positions
    /// in the sensor's frame (what [`clear_mot`] scores); none when the
    /// pose is unknown.
    pub fn people_in_sensor_frame(
        &self,
        keep: impl Fn(MotionState) -> bool,
    ) -> Vec<clear_mot::Person> {
        self.tracks()
            .iter()
            .filter(|t| keep(t.track_state()))
            .filter_map(|t| {
                let p = self.to_sensor(t.x_m, t.y_m)?;
                Some(clear_mot::Person {
                    id: t.id,
                    x_m: p.x,
                    y_m: p.y,
                })
            })
            .collect()
    }

    /// A velocity of the odometry frame in the sensor's frame, when the pose is known.
    pub fn velocity_to_sensor(&self, vx_m_s: f64, vy_m_s: f64) -> Option<Vector2<f64>> {
        self.sensor_in_odom
            .map(|pose| pose.inverse_transform_vector(&Vector2::new(vx_m_s, vy_m_s)))
    }
}

/// What a whole offline run saw.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OfflineSummary {
    /// Scans tracked.
    pub scans: usize,
    /// Scans whose perception was a fault.
    pub fault_scans: usize,
    /// From the first scan to the last, s of recording time.
    pub duration_s: f64,
}

/// How [`track_recording`] runs the tracker.
#[derive(Debug, Clone)]
pub struct OfflineOptions {
    /// The tracker's configuration.
    pub tracking: TrackingConfig,
    /// The robot's body.
    pub robot: RobotParams,
    /// Where the sensor's motion comes from.
    pub odometry: OdometrySource,
    /// How far a scan may lie beyond the newest odometry sample, ns.
    pub odometry_gap_ns: u64,
}

/// Runs every scan of `recording` through the tracker and hands each scan's
/// outcome to `visit`. A read error after some events ends the run with that
/// error, after the scans before it were visited.
pub fn track_recording(
    recording: Recording,
    options: &OfflineOptions,
    mut visit: impl FnMut(&TrackedScan<'_>),
) -> Result<OfflineSummary, ReplayError> {
    let tracker = Tracker::new(options.tracking.clone(), options.robot);
    let mut core = TrackerCore::new(tracker, options.odometry, options.odometry_gap_ns);
    let mut scan = Box::new(LaserScan::zeroed());
    let mut obstacles = Box::new(TrackedObstacles::zeroed());
    let mut summary = OfflineSummary::default();
    let mut first_scan_ns = None;
    for event in recording {
        match event? {
            ReplayEvent::Odometry(record) => core.push_odometry(&Odometry {
                stamp_ns: record.time_ns,
                x_m: record.x_m,
                y_m: record.y_m,
                yaw_rad: record.yaw_rad,
                v_m_s: record.v_m_s,
                omega_rad_s: record.omega_rad_s,
                ..Odometry::default()
            }),
            ReplayEvent::Scan(record) => {
                record.write_to(&mut scan, summary.scans as u64, record.time_ns);
                core.step(&scan, &mut obstacles);
                let sensor_in_odom = core
                    .robot_at(record.time_ns)
                    .filter(|_| obstacles.perception_status() != PerceptionStatus::Fault)
                    .map(|robot| sensor_pose(&robot, &scan));
                if sensor_in_odom.is_none() {
                    summary.fault_scans += 1;
                }
                let first = *first_scan_ns.get_or_insert(record.time_ns);
                summary.duration_s = record.time_ns.saturating_sub(first) as f64 * 1e-9;
                visit(&TrackedScan {
                    index: summary.scans,
                    time_ns: record.time_ns,
                    record_time_ns: record.record_time_ns,
                    sensor_in_odom,
                    obstacles: &obstacles,
                });
                summary.scans += 1;
            }
        }
    }
    Ok(summary)
}

/// The sensor's pose in the odometry frame: the robot's pose, then the mounting.
fn sensor_pose(robot: &RobotState, scan: &LaserScan) -> Isometry2<f64> {
    let base = Isometry2::new(
        Vector2::new(robot.pose.x_m, robot.pose.y_m),
        robot.pose.yaw_rad,
    );
    let mounting = Isometry2::new(
        Vector2::new(f64::from(scan.sensor_x_m), f64::from(scan.sensor_y_m)),
        f64::from(scan.sensor_yaw_rad),
    );
    base * mounting
}

//! The `tracker` process: an [`InputDriven`] stage woken by each scan. It
//! finds the robot's pose at the scan's time from odometry and runs
//! [`Tracker::step`] into the obstacle list; a scan overdue makes it publish
//! stale perception instead, so the controller holds the robot.

use controller::geometry::RobotState;
use controller::perception::Tracker;
use ipc_types::{LaserScan, Odometry, PerceptionStatus, TrackedObstacles, topic};

use runtime::clock::s_to_ns;

use super::input_driven::{self, InputDriven};
use crate::LogDrops;
use crate::config::{OdometrySource, Service};
use crate::odometry_history::OdometryHistory;
use crate::plan::RunPlan;
use crate::stage::{Ports, StageError};

/// Runs the tracker until SIGINT or SIGTERM.
pub fn run(plan: &RunPlan, log_drops: LogDrops) -> Result<(), StageError> {
    input_driven::run(logic(plan), &plan.config, log_drops)
}

/// The tracker's logic under `config`: the tracking settings of the run's
/// plan, the robot's odometry as `lidar.odometry` says.
pub fn logic(plan: &RunPlan) -> TrackerStage {
    let config = &plan.config;
    let robot = plan.robot_params();
    let core = TrackerCore::new(
        Tracker::new(plan.controller_plan().config.tracking, robot),
        config.lidar.odometry,
        s_to_ns(config.timing.odometry_timeout_ms * 1e-3),
    );
    TrackerStage {
        core,
        scan_period_s: 0.0,
    }
}

/// The tracker's topics: scans and odometry in, obstacle lists out.
pub fn ports() -> Ports {
    input_driven::ports::<TrackerStage>()
}

/// The tracker process's logic: scans in, obstacle lists out, each list
/// carrying its scans' period on to the controller.
pub struct TrackerStage {
    core: TrackerCore,
    /// The period the latest scan carried, s.
    scan_period_s: f32,
}

impl InputDriven for TrackerStage {
    type Input = LaserScan;
    type Output = TrackedObstacles;
    const SERVICE: Service = Service::Tracker;
    const INPUT_TOPIC: &'static str = topic::SCAN;
    const OUTPUT_TOPIC: &'static str = topic::OBSTACLES;

    fn carried_period_s(scan: &LaserScan) -> f64 {
        f64::from(scan.scan_period_s)
    }

    fn push_odometry(&mut self, sample: &Odometry) {
        self.core.push_odometry(sample);
    }

    fn on_input(&mut self, scan: &LaserScan, _now_ns: u64, out: &mut TrackedObstacles) -> u64 {
        self.scan_period_s = scan.scan_period_s;
        self.core.step(scan, out);
        out.scan_period_s = self.scan_period_s;
        u64::from(scan.truncated_beams) + u64::from(out.truncated_tracks)
    }

    fn on_deadline(&mut self, overdue_ns: u64, out: &mut TrackedObstacles) {
        out.status = PerceptionStatus::Stale as u32;
        out.major.distance_mm = 1000.0;
        out.scan_period_s = self.scan_period_s;
        tracing::warn!(
            overdue_ms = overdue_ns / 1_000_000,
            "no scan: perception stale"
        );
    }
}

/// One scan's work of the tracker process, without its I/O: the robot's
/// pose at the scan's time from the odometry received so far (or the origin,
/// for a sensor at rest), [`Tracker::step`], and the restart after faults in
/// a row. The process and `dodger track` both run it, so offline tracking is
/// the service's own.
#[derive(Debug, Clone)]
pub struct TrackerCore {
    tracker: Tracker,
    history: OdometryHistory,
    odometry: OdometrySource,
    odometry_gap_ns: u64,
    faults_in_a_row: u32,
}

impl TrackerCore {
    /// A core around `tracker`; `odometry_gap_ns` is how far a scan may lie
    /// beyond the newest odometry sample.
    pub fn new(tracker: Tracker, odometry: OdometrySource, odometry_gap_ns: u64) -> Self {
        Self {
            tracker,
            history: OdometryHistory::default(),
            odometry,
            odometry_gap_ns,
            faults_in_a_row: 0,
        }
    }

    /// Takes in an odometry sample (ignored for a sensor at rest).
    pub fn push_odometry(&mut self, sample: &Odometry) {
        if self.odometry == OdometrySource::Recorded {
            self.history.push(sample);
        }
    }

    /// The robot's state at `stamp_ns`: from odometry, or at rest at the
    /// origin; `None` when odometry has no pose near that time.
    pub fn robot_at(&self, stamp_ns: u64) -> Option<RobotState> {
        match self.odometry {
            OdometrySource::Recorded => self.history.state_at(stamp_ns, self.odometry_gap_ns),
            OdometrySource::None => Some(RobotState::default()),
        }
    }

    /// Tracks `scan` into `out` (every field but the publisher's).
    pub fn step(&mut self, scan: &LaserScan, out: &mut TrackedObstacles) {
        let stamp = scan.header.origin_scan_time_ns;
        match self.robot_at(stamp) {
            Some(state) => self.tracker.step(scan, &state, out),
            None => {
                // No pose at the scan's time: perception cannot place
                // anything, so it reports a fault.
                out.header.origin_scan_seq = scan.header.origin_scan_seq;
                out.header.origin_scan_time_ns = stamp;
                out.status = PerceptionStatus::Fault as u32;
                out.track_count = 0;
                out.major.distance_mm = 1000.0;
            }
        }
        // Time that went backwards leaves the tracker refusing every scan
        // until it catches up: start afresh instead.
        self.faults_in_a_row = if out.perception_status() == PerceptionStatus::Fault {
            self.faults_in_a_row + 1
        } else {
            0
        };
        if self.faults_in_a_row >= self.tracker.config().reset_after_faults {
            tracing::warn!("perception faults in a row: tracker reset");
            self.tracker.reset();
            self.faults_in_a_row = 0;
        }
    }
}

//! Baseline controllers for comparison with the fuzzy scheme, driven by the
//! same scans and steering towards the same waypoints with Eq. 1:
//!
//! - [`ConstantSpeed`]: drives the path at the "average" speed, no avoidance;
//! - [`SpeedZones`]: a collision monitor of the kind ROS 2 Nav2 ships: stop
//!   when any scan point is inside the footprint plus 0.1 m, half speed
//!   inside the footprint plus 0.6 m.

use ipc_types::{
    CommandStatus, LaserScan, PerceptionStatus, TargetKind, TrackedObstacles, VelocityCommand,
};

use crate::geometry::{Pose2, RobotState};
use crate::pipeline::ScanController;
use crate::planning::path::PathFollower;
use crate::planning::steering::{Steering, SteeringConfig};
use crate::robot::RobotParams;

/// The speed both baselines drive at when nothing stops them: the fuzzy
/// controller's "average" (5 units at the default `speed_scale` 0.1), m/s.
pub const BASELINE_SPEED_M_S: f64 = 0.5;

/// Drives straight at each waypoint at [`BASELINE_SPEED_M_S`].
#[derive(Debug, Clone)]
pub struct ConstantSpeed {
    path: PathFollower,
    steering: Steering,
}

impl ConstantSpeed {
    /// A baseline following `waypoints` (odometry frame, m).
    pub fn new(robot: RobotParams, waypoints: &[nalgebra::Point2<f64>]) -> Self {
        let steering = SteeringConfig::default();
        Self {
            path: PathFollower::new(waypoints, steering.waypoint_tolerance_m),
            steering: Steering::new(steering, robot),
        }
    }
}

/// Zone radii of [`SpeedZones`], m beyond the footprint.
const STOP_ZONE_M: f64 = 0.1;
const SLOW_ZONE_M: f64 = 0.6;

/// [`ConstantSpeed`] with a stop zone and a slow-down zone around the footprint.
#[derive(Debug, Clone)]
pub struct SpeedZones {
    inner: ConstantSpeed,
    radius_m: f64,
}

impl SpeedZones {
    /// A baseline following `waypoints` (odometry frame, m).
    pub fn new(robot: RobotParams, waypoints: &[nalgebra::Point2<f64>]) -> Self {
        Self {
            inner: ConstantSpeed::new(robot, waypoints),
            radius_m: robot.radius_m,
        }
    }

    /// The speed factor the nearest valid scan point allows: 0, 0.5 or 1.
    fn zone_factor(&self, scan: &LaserScan) -> f64 {
        let increment = f64::from(scan.angle_increment_rad);
        let (sx, sy) = (f64::from(scan.sensor_x_m), f64::from(scan.sensor_y_m));
        let angle0 = f64::from(scan.sensor_yaw_rad) + f64::from(scan.angle_min_rad);
        let (range_min, range_max) = (scan.range_min_m, scan.range_max_m);
        let nearest = scan
            .ranges()
            .iter()
            .enumerate()
            .filter(|&(_, &r)| r.is_finite() && r >= range_min && r <= range_max)
            .map(|(i, &r)| {
                let angle = angle0 + i as f64 * increment;
                let (px, py) = (
                    sx + f64::from(r) * angle.cos(),
                    sy + f64::from(r) * angle.sin(),
                );
                (px * px + py * py).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        if nearest <= self.radius_m + STOP_ZONE_M {
            0.0
        } else if nearest <= self.radius_m + SLOW_ZONE_M {
            0.5
        } else {
            1.0
        }
    }
}

/// Fills the parts of an obstacle list the baselines do not compute.
fn no_perception(scan: &LaserScan, robot: &RobotState, obstacles: &mut TrackedObstacles) {
    obstacles.header.origin_scan_seq = scan.header.origin_scan_seq;
    obstacles.header.origin_scan_time_ns = scan.header.origin_scan_time_ns;
    obstacles.status = PerceptionStatus::Ok as u32;
    obstacles.track_count = 0;
    obstacles.major = Default::default();
    obstacles.major.distance_mm = 1000.0;
    obstacles.robot_x_m = robot.pose.x_m;
    obstacles.robot_y_m = robot.pose.y_m;
    obstacles.robot_yaw_rad = robot.pose.yaw_rad;
}

fn drive(
    baseline: &mut ConstantSpeed,
    scan: &LaserScan,
    pose: &Pose2,
    speed_m_s: f64,
    command: &mut VelocityCommand,
) {
    command.header.origin_scan_seq = scan.header.origin_scan_seq;
    command.header.origin_scan_time_ns = scan.header.origin_scan_time_ns;
    command.v_cap_m_s = f64::INFINITY;
    command.fuzzy_output = 0.0;
    command.v_fuzzy_m_s = speed_m_s;
    let Some(waypoint) = baseline.path.advance(pose.position()) else {
        command.status = CommandStatus::GoalReached as u32;
        command.target_kind = TargetKind::None as u32;
        command.v_wmr_m_s = 0.0;
        command.left_m_s = 0.0;
        command.right_m_s = 0.0;
        return;
    };
    let wheels = baseline.steering.wheels(pose, waypoint, speed_m_s);
    command.status = CommandStatus::Drive as u32;
    command.target_kind = TargetKind::Waypoint as u32;
    command.waypoint_index = baseline.path.next_index() as u32;
    command.target_x_m = waypoint.x;
    command.target_y_m = waypoint.y;
    command.v_wmr_m_s = speed_m_s;
    command.phi_err_rad = wheels.phi_err_rad;
    command.left_m_s = wheels.left_m_s;
    command.right_m_s = wheels.right_m_s;
}

impl ScanController for ConstantSpeed {
    fn step(
        &mut self,
        scan: &LaserScan,
        robot: &RobotState,
        obstacles: &mut TrackedObstacles,
        command: &mut VelocityCommand,
    ) {
        no_perception(scan, robot, obstacles);
        drive(self, scan, &robot.pose, BASELINE_SPEED_M_S, command);
    }
}

impl ScanController for SpeedZones {
    fn step(
        &mut self,
        scan: &LaserScan,
        robot: &RobotState,
        obstacles: &mut TrackedObstacles,
        command: &mut VelocityCommand,
    ) {
        no_perception(scan, robot, obstacles);
        let speed = BASELINE_SPEED_M_S * self.zone_factor(scan);
        drive(&mut self.inner, scan, &robot.pose, speed, command);
    }
}

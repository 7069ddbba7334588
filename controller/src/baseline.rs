//! Baseline controllers for comparison with the fuzzy scheme, driven by the
//! same scans and steering towards the same waypoints with Eq. 1:
//!
//! - [`Baseline::constant_speed`]: drives the path at the "average" speed, no
//!   avoidance;
//! - [`Baseline::speed_zones`]: a collision monitor of the kind ROS 2 Nav2 ships: stop
//!   when any scan point is inside the footprint plus 0.1 m, half speed
//!   inside the footprint plus 0.6 m.

use ipc_types::{
    CommandStatus, LaserScan, PerceptionStatus, TargetKind, TrackedObstacles, VelocityCommand,
};

use crate::geometry::RobotState;
use crate::pipeline::ScanController;
use crate::planning::path::PathFollower;
use crate::planning::steering::{Steering, SteeringConfig};
use crate::robot::RobotParams;

/// The speed both baselines drive at when nothing stops them: the fuzzy
/// controller's "average" (5 units at the default `speed_scale` 0.1), m/s.
pub const BASELINE_SPEED_M_S: f64 = 0.5;

/// Zone radii of the speed-zones baseline, m beyond the footprint.
const STOP_ZONE_M: f64 = 0.1;
const SLOW_ZONE_M: f64 = 0.6;

/// A baseline: drives straight at each waypoint at [`BASELINE_SPEED_M_S`],
/// slowed by speed zones round the footprint if it has them.
#[derive(Debug, Clone)]
pub struct Baseline {
    path: PathFollower,
    steering: Steering,
    /// The footprint's radius the zones are measured from, m (`None`: no
    /// zones, constant speed).
    zones_radius_m: Option<f64>,
}

impl Baseline {
    /// Constant speed along `waypoints` (odometry frame, m), no avoidance.
    pub fn constant_speed(robot: RobotParams, waypoints: &[nalgebra::Point2<f64>]) -> Self {
        Self::new(robot, waypoints, None)
    }

    /// Constant speed with a stop zone and a slow-down zone round the
    /// footprint, along `waypoints` (odometry frame, m).
    pub fn speed_zones(robot: RobotParams, waypoints: &[nalgebra::Point2<f64>]) -> Self {
        Self::new(robot, waypoints, Some(robot.radius_m))
    }

    fn new(
        robot: RobotParams,
        waypoints: &[nalgebra::Point2<f64>],
        zones_radius_m: Option<f64>,
    ) -> Self {
        let steering = SteeringConfig::default();
        Self {
            path: PathFollower::new(waypoints, steering.waypoint_tolerance_m),
            steering: Steering::new(steering, robot),
            zones_radius_m,
        }
    }

    /// The speed factor the nearest valid scan point allows: 0, 0.5 or 1
    /// (always 1 without zones).
    fn zone_factor(&self, scan: &LaserScan) -> f64 {
        let Some(radius_m) = self.zones_radius_m else {
            return 1.0;
        };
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
        if nearest <= radius_m + STOP_ZONE_M {
            0.0
        } else if nearest <= radius_m + SLOW_ZONE_M {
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

impl ScanController for Baseline {
    fn step(
        &mut self,
        scan: &LaserScan,
        robot: &RobotState,
        obstacles: &mut TrackedObstacles,
        command: &mut VelocityCommand,
    ) {
        no_perception(scan, robot, obstacles);
        let speed_m_s = BASELINE_SPEED_M_S * self.zone_factor(scan);
        let pose = &robot.pose;
        command.header.origin_scan_seq = scan.header.origin_scan_seq;
        command.header.origin_scan_time_ns = scan.header.origin_scan_time_ns;
        command.v_cap_m_s = f64::INFINITY;
        command.fuzzy_output = 0.0;
        command.v_fuzzy_m_s = speed_m_s;
        let Some(waypoint) = self.path.advance(pose.position()) else {
            command.status = CommandStatus::GoalReached as u32;
            command.target_kind = TargetKind::None as u32;
            command.v_wmr_m_s = 0.0;
            command.left_m_s = 0.0;
            command.right_m_s = 0.0;
            return;
        };
        let wheels = self.steering.wheels(pose, waypoint, speed_m_s);
        command.status = CommandStatus::Drive as u32;
        command.target_kind = TargetKind::Waypoint as u32;
        command.waypoint_index = self.path.next_index() as u32;
        command.target_x_m = waypoint.x;
        command.target_y_m = waypoint.y;
        command.v_wmr_m_s = speed_m_s;
        command.phi_err_rad = wheels.phi_err_rad;
        command.left_m_s = wheels.left_m_s;
        command.right_m_s = wheels.right_m_s;
    }
}

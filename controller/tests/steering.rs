//! Steering (ALGORITHM.md section 3): free line, gaps, Eq. 1.

use std::f32::consts::{PI, TAU};

use controller::geometry::Pose2;
use controller::planning::steering::{LocalTarget, Steering, SteeringConfig};
use controller::robot::RobotParams;
use ipc_types::{FreeSpace, Zeroable};
use nalgebra::Point2;

const BEAMS: usize = 360;

/// A full-turn free space, beam 0 pointing backwards (-pi), 1 degree apart,
/// every beam free to 8 m.
fn open_space() -> FreeSpace {
    let mut fs = FreeSpace::zeroed();
    fs.beam_count = BEAMS as u32;
    fs.angle_min_rad = -PI;
    fs.angle_increment_rad = TAU / BEAMS as f32;
    fs.range_max_m = 8.0;
    fs.free_range_m[..BEAMS].fill(8.0);
    fs
}

/// The beam pointing at `degrees` (counter-clockwise from straight ahead).
fn beam(degrees: i32) -> usize {
    (degrees + 180).rem_euclid(360) as usize
}

/// Puts a wall-like blockage at `range` over the beams from `from` to `to` degrees.
fn block(fs: &mut FreeSpace, from: i32, to: i32, range: f32) {
    for d in from..=to {
        fs.free_range_m[beam(d)] = range;
    }
}

fn steering() -> Steering {
    Steering::new(SteeringConfig::default(), RobotParams::default())
}

#[test]
fn the_waypoint_is_the_target_when_the_line_is_free() {
    let fs = open_space();
    let target = steering().local_target(&fs, &Pose2::default(), Point2::new(5.0, 0.0));
    assert_eq!(target, LocalTarget::Waypoint(Point2::new(5.0, 0.0)));
}

#[test]
fn an_obstacle_beside_the_line_does_not_block_it() {
    let mut fs = open_space();
    // 1 m ahead but 0.5 m to the left: outside the 0.3 m half corridor.
    let bearing = (0.5f32).atan2(1.0).to_degrees().round() as i32;
    block(&mut fs, bearing, bearing, (1.0f32 + 0.25).sqrt());
    let target = steering().local_target(&fs, &Pose2::default(), Point2::new(5.0, 0.0));
    assert!(matches!(target, LocalTarget::Waypoint(_)), "{target:?}");
}

#[test]
fn the_robot_turns_into_the_gap_when_the_line_is_blocked() {
    let mut fs = open_space();
    // A wall 0.8 m ahead from -60 to +20 degrees: the free side is the left.
    block(&mut fs, -60, 20, 0.8);
    let pose = Pose2::default();
    let target = steering().local_target(&fs, &pose, Point2::new(5.0, 0.0));
    let LocalTarget::Gap(point) = target else {
        panic!("expected a gap target, got {target:?}");
    };
    assert!(point.y > 0.0, "the gap is on the left: {point:?}");
    // The target lies beyond the wall's edge with room for the robot.
    let bearing = point.y.atan2(point.x).to_degrees();
    assert!(bearing > 20.0 && bearing < 60.0, "bearing {bearing}");
    let wheels = steering().wheels(&pose, point, 0.4);
    assert!(
        wheels.right_m_s > wheels.left_m_s,
        "a left turn: {wheels:?}"
    );
}

#[test]
fn the_cheaper_gap_is_the_one_nearer_the_waypoint_bearing() {
    let mut fs = open_space();
    // Blocked ahead; a narrow opening would exist at +-40 deg, but the right
    // side is closed further out so only the left gap is wide and deep.
    block(&mut fs, -120, 25, 0.7);
    let target = steering().local_target(&fs, &Pose2::default(), Point2::new(4.0, 1.0));
    let LocalTarget::Gap(point) = target else {
        panic!("expected a gap target, got {target:?}");
    };
    assert!(point.y > 0.3, "{point:?}");
}

#[test]
fn no_gap_wide_enough_means_blocked() {
    let mut fs = open_space();
    block(&mut fs, -180, 179, 0.6);
    // One opening of 10 degrees: its chord at 1 m is 0.17 m, narrower than the robot.
    for d in 40..50 {
        fs.free_range_m[beam(d)] = 8.0;
    }
    let target = steering().local_target(&fs, &Pose2::default(), Point2::new(5.0, 0.0));
    assert_eq!(target, LocalTarget::Blocked);
}

#[test]
fn an_obstacle_beyond_the_check_range_does_not_divert_the_robot() {
    let mut fs = open_space();
    block(&mut fs, -3, 3, 3.0); // 3 m ahead, beyond the 2 m line check
    let target = steering().local_target(&fs, &Pose2::default(), Point2::new(5.0, 0.0));
    assert!(matches!(target, LocalTarget::Waypoint(_)), "{target:?}");
}

#[test]
fn equation_1_gives_equal_wheel_speeds_with_no_heading_error() {
    let pose = Pose2::new(1.0, 2.0, 0.3);
    let ahead = pose.transform_point(Point2::new(3.0, 0.0));
    let wheels = steering().wheels(&pose, ahead, 0.5);
    assert!(wheels.phi_err_rad.abs() < 1e-12);
    assert!((wheels.left_m_s - 0.5).abs() < 1e-12);
    assert!((wheels.right_m_s - 0.5).abs() < 1e-12);
}

#[test]
fn equation_1_drives_the_left_wheel_faster_for_a_right_turn() {
    let pose = Pose2::default();
    // Target ahead and to the right (negative y): phi_next < phi_current.
    let wheels = steering().wheels(&pose, Point2::new(2.0, -1.0), 0.4);
    assert!(wheels.phi_err_rad > 0.0);
    assert!(wheels.left_m_s > wheels.right_m_s, "{wheels:?}");
    let expected = 0.4 * (1.0 + wheels.phi_err_rad.sin());
    assert!((wheels.left_m_s - expected).abs() < 1e-12);
}

#[test]
fn wheel_speeds_over_the_limit_are_scaled_together() {
    let pose = Pose2::default();
    let wheels = steering().wheels(&pose, Point2::new(1.0, -1.0), 0.7);
    let limit = RobotParams::default().max_wheel_speed_m_s;
    assert!((wheels.left_m_s - limit).abs() < 1e-12, "{wheels:?}");
    // The ratio of Eq. 1 is kept.
    let s = wheels.phi_err_rad.sin();
    let ratio = (1.0 - s) / (1.0 + s);
    assert!((wheels.right_m_s / wheels.left_m_s - ratio).abs() < 1e-12);
}

#[test]
fn a_target_behind_the_robot_turns_it_at_full_rate() {
    let pose = Pose2::default();
    let wheels = steering().wheels(&pose, Point2::new(-2.0, -0.1), 0.3);
    // Behind and a little to the right: turn right as hard as Eq. 1 allows.
    assert!((wheels.left_m_s - 0.6).abs() < 1e-12, "{wheels:?}");
    assert!(wheels.right_m_s.abs() < 1e-12, "{wheels:?}");
}

#[test]
fn zero_speed_means_standing_still() {
    let wheels = steering().wheels(&Pose2::default(), Point2::new(0.0, 3.0), 0.0);
    assert_eq!((wheels.left_m_s, wheels.right_m_s), (0.0, 0.0));
}

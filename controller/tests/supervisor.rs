//! The safety supervisor (ALGORITHM.md section 2b) holds whatever the scene: on
//! random scenes of walls, parked discs and moving discs (no faster than
//! the supervisor's `v_obs_max_m_s`) seen by a driving, turning robot, the
//! whole pipeline never commands wheel speeds from which the robot, on the
//! true scene, runs into something while it still moves, where braking at
//! once would not have. The stopping computation here is the test's own:
//! the wheels keep their speeds for the command latency, take the command
//! until the reaction time, then brake at the drive's deceleration, in
//! millisecond Euler steps against the true walls and the discs' true
//! motion, apart from the controller's forward model, reach and cap.
//! With the crossing planner on (the default) and off.

mod support;

use controller::geometry::RobotState;
use controller::pipeline::{ControllerConfig, Pipeline, ScanController};
use controller::robot::RobotParams;
use controller::safety::SupervisorConfig;
use ipc_types::{TrackedObstacles, VelocityCommand, Zeroable};
use lidar_driver_sim::raycast::Shape;
use nalgebra::{Point2, Vector2};
use proptest::prelude::*;
use support::{Disc, Drive, PERIOD_S, World, wall};

/// Scans each random scene is run for.
const SCANS: u64 = 40;
/// Time step of the test's own stopping computation, s.
const TRUTH_STEP_S: f64 = 0.001;
/// Below this forward speed the robot stands (ALGORITHM.md section 4), m/s.
const STANDING_M_S: f64 = 0.02;

fn pipeline(crossing: bool) -> Pipeline {
    let mut config = ControllerConfig::default();
    config.crossing.enabled = crossing;
    let velocity = config
        .velocity(RobotParams::default(), std::path::Path::new("."), "<test>")
        .expect("the default configuration is valid");
    Pipeline::new(config.tracking, velocity, &[Point2::new(8.0, 0.0)])
}

/// A moving disc: start x, start y, speed, direction, radius (m, m/s, rad, m).
fn mover() -> impl Strategy<Value = (f64, f64, f64, f64, f64)> {
    (
        0.8..6.0f64,
        -2.0..2.0f64,
        0.0..1.5f64,
        -3.2..3.2f64,
        0.15..0.4f64,
    )
}

/// A parked disc: x, y, radius (m).
fn parked() -> impl Strategy<Value = (f64, f64, f64)> {
    (0.6..6.0f64, -2.5..2.5f64, 0.1..0.6f64)
}

fn scene(
    robot_speed_m_s: f64,
    turn_rad_s: f64,
    front_wall_x_m: f64,
    movers: &[(f64, f64, f64, f64, f64)],
    parked: &[(f64, f64, f64)],
) -> World {
    let mut world = World::new();
    world.drive = Drive::straight(robot_speed_m_s);
    world.drive.omega_rad_s = turn_rad_s;
    world.walls.push(wall(-2.0, 3.0, 10.0, 3.0));
    world.walls.push(wall(-2.0, -3.0, 10.0, -3.0));
    world
        .walls
        .push(wall(front_wall_x_m, -3.0, front_wall_x_m, 3.0));
    // A mover starting behind the front wall is left out: discs pass
    // through walls here, and one stepping out of the wall unseen, close to
    // the robot, is nothing a supervisor of what it sees can answer for.
    world.discs.extend(
        movers
            .iter()
            .filter(|&&(x, _, _, _, r)| x + r < front_wall_x_m)
            .map(|&(x, y, speed, direction, r)| {
                Disc::moving(x, y, speed * direction.cos(), speed * direction.sin(), r)
            }),
    );
    world
        .discs
        .extend(parked.iter().map(|&(x, y, r)| Disc::parked(x, y, r)));
    world
}

/// Whether the robot in `robot` at time `t0_s` of `world`, commanded the
/// wheel speeds `left_m_s`, `right_m_s`, touches a wall or a disc of the
/// true scene while it still moves.
fn runs_into_something(
    world: &World,
    t0_s: f64,
    robot: &RobotState,
    left_m_s: f64,
    right_m_s: f64,
) -> bool {
    let params = RobotParams::default();
    let supervisor = SupervisorConfig::default();
    let (base, accel) = (params.wheel_base_m, params.max_accel_m_s2);
    let (latency, reaction) = (supervisor.command_latency_s, supervisor.reaction_time_s);
    let mut left = robot.v_m_s - 0.5 * robot.omega_rad_s * base;
    let mut right = robot.v_m_s + 0.5 * robot.omega_rad_s * base;
    let (kept_left, kept_right) = (left, right);
    let mut position = robot.pose.position();
    let mut yaw = robot.pose.yaw_rad;
    let mut t = 0.0;
    loop {
        let (want_left, want_right) = if t < latency {
            (kept_left, kept_right)
        } else if t < reaction {
            (left_m_s, right_m_s)
        } else {
            (0.0, 0.0)
        };
        let change = accel * TRUTH_STEP_S;
        left += (want_left - left).clamp(-change, change);
        right += (want_right - right).clamp(-change, change);
        let v = 0.5 * (left + right);
        if t >= reaction && v.abs() <= STANDING_M_S {
            return false;
        }
        position += Vector2::new(yaw.cos(), yaw.sin()) * (v * TRUTH_STEP_S);
        yaw += (right - left) / base * TRUTH_STEP_S;
        t += TRUTH_STEP_S;
        let walls = world.walls.iter().map(|w| w.distance_to(position));
        let discs = world.discs.iter().map(|d| {
            Shape::Circle {
                center: d.center_at(t0_s + t),
                radius: d.radius_m,
            }
            .distance_to(position)
        });
        if walls.chain(discs).any(|d| d < params.radius_m) {
            return true;
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_robot_is_never_commanded_into_a_contact_it_could_have_braked_out_of(
        robot_speed_m_s in 0.0..1.0f64,
        turn_rad_s in -0.6..0.6f64,
        front_wall_x_m in 1.5..9.0f64,
        movers in prop::collection::vec(mover(), 0..5),
        parked in prop::collection::vec(parked(), 0..4),
        crossing in any::<bool>(),
    ) {
        let world = scene(robot_speed_m_s, turn_rad_s, front_wall_x_m, &movers, &parked);
        let mut pipeline = pipeline(crossing);
        let mut obstacles = Box::new(TrackedObstacles::zeroed());
        let mut command = Box::new(VelocityCommand::zeroed());
        for k in 0..SCANS {
            let (scan, robot) = world.scan(k);
            pipeline.step(&scan, &robot, &mut obstacles, &mut command);
            let t0_s = k as f64 * PERIOD_S;
            let (left, right) = (command.left_m_s, command.right_m_s);
            if runs_into_something(&world, t0_s, &robot, 0.0, 0.0) {
                // Too late whatever it commands.
                continue;
            }
            prop_assert!(
                !runs_into_something(&world, t0_s, &robot, left, right),
                "scan {}: the wheels {:.3}, {:.3} m/s ({:?}) run the robot at {:?} into something \
                 that braking at once would have missed",
                k, left, right, command.command_status(), robot
            );
        }
    }
}

//! A robot standing in a walker's lane when the walker comes back along it
//! gets out of the way (issue 9: passive contacts). The scene is the one
//! the paper scenario's walk-ins show, made harder: the robot has stopped
//! on the lane of a walker who turned back at its far end and is coming
//! down it again; a box right ahead of the robot blocks going on, a wall
//! on one side blocks side-stepping along the lane, and a wall 1.05 m
//! behind stops a robot that backs off for the planner's whole horizon.
//! Backing off part of the way and standing there clears the lane.
//!
//! The loop is closed: every 50 ms the walker's true position becomes a
//! track, the lane memory, the supervisor and the crossing planner see it
//! and a scan of the walls, and the command drives the drive's forward
//! model. The robot must never touch the walker, standing or moving.

mod support;

use controller::drive::DriveModel;
use controller::geometry::{Pose2, RobotState};
use controller::planning::crossing::{Crossing, CrossingConfig};
use controller::planning::traffic::Traffic;
use controller::robot::RobotParams;
use controller::safety::{Supervisor, SupervisorConfig};
use ipc_types::{TRACK_CLASSIFIED, TRACK_MOVING, TRACK_SEEN, Track};
use nalgebra::Point2;
use support::{free_space, wall};

/// Control period, s.
const PERIOD_S: f64 = 0.05;
/// The walker's radius and speed, m and m/s.
const WALKER_RADIUS_M: f64 = 0.25;
const WALKER_SPEED_M_S: f64 = 0.5;
/// The walker's lane: x = 0 between these ends, m.
const LANE_LOW_M: f64 = -0.45;
const LANE_HIGH_M: f64 = 2.3;

/// Where the walker is `t_s` after it left the low end going up, and its
/// velocity along y.
fn walker_at(t_s: f64) -> (f64, f64) {
    let length = LANE_HIGH_M - LANE_LOW_M;
    let walked = (WALKER_SPEED_M_S * t_s) % (2.0 * length);
    if walked <= length {
        (LANE_LOW_M + walked, WALKER_SPEED_M_S)
    } else {
        (LANE_HIGH_M - (walked - length), -WALKER_SPEED_M_S)
    }
}

fn track(y_m: f64, vy_m_s: f64, age_scans: u32) -> Track {
    Track {
        id: 1,
        x_m: 0.0,
        y_m,
        vy_m_s,
        radius_m: WALKER_RADIUS_M,
        age_scans,
        flags: TRACK_MOVING | TRACK_SEEN | TRACK_CLASSIFIED,
        predicted_x_m: 0.0,
        predicted_y_m: y_m + vy_m_s * PERIOD_S,
        ..Track::default()
    }
}

#[test]
fn a_robot_standing_in_a_lane_a_walker_comes_back_along_gets_out_of_the_way() {
    let params = RobotParams::default();
    let supervisor_config = SupervisorConfig::default();
    let mut traffic = Traffic::new(supervisor_config.traffic_params());
    let mut supervisor = Supervisor::new(supervisor_config, &params);
    let mut crossing = Crossing::new(CrossingConfig::default(), &params, 4);
    let drive = DriveModel::new(&params, params.max_accel_m_s2);
    let shapes = [
        // The box right ahead, the wall on the right, the wall behind.
        wall(0.45, -1.5, 0.45, 1.5),
        wall(-2.0, -0.7, 0.45, -0.7),
        wall(-1.05, -0.7, -1.05, 3.0),
    ];
    let goal = Point2::new(6.0, 0.0);

    // The walker went up its lane (the robot was not yet there), turned at
    // the high end and is on its way down again, 1.6 m from the robot.
    let mut age = 1;
    let mut t = 0.0;
    let turn_back_s = (LANE_HIGH_M - LANE_LOW_M) / WALKER_SPEED_M_S;
    while t < turn_back_s + 0.6 {
        let (y, vy) = walker_at(t);
        traffic.update(&[track(y, vy, age)], t);
        t += PERIOD_S;
        age += 1;
    }

    let mut robot = RobotState {
        pose: Pose2::new(0.0, 0.0, 0.0),
        v_m_s: 0.0,
        omega_rad_s: 0.0,
    };
    let mut state = drive.start(&robot);
    let mut moved = false;
    for cycle in 0..120 {
        let (y, vy) = walker_at(t);
        let tracks = [track(y, vy, age)];
        traffic.update(&tracks, t);
        supervisor.update(&tracks, &traffic);
        let fs = free_space(&robot.pose, &shapes);
        supervisor.update_scan(&fs, &robot.pose, robot.pose.position());
        let plan = crossing.plan(
            &robot,
            &tracks,
            &fs,
            &robot.pose,
            goal,
            None,
            0.7,
            0.7,
            &supervisor,
            &traffic,
        );
        moved |= plan.v_m_s != 0.0;
        let (left, right) = if plan.v_m_s <= 0.0 {
            (plan.v_m_s, plan.v_m_s)
        } else {
            let to = (plan.target - state.position).normalize();
            drive.steer(state.heading, to, plan.v_m_s)
        };
        for _ in 0..5 {
            drive.step(&mut state, left, right, PERIOD_S / 5.0);
        }
        robot = RobotState {
            pose: Pose2::new(
                state.position.x,
                state.position.y,
                state.heading.y.atan2(state.heading.x),
            ),
            v_m_s: state.v_m_s(),
            omega_rad_s: (state.right_m_s - state.left_m_s) / params.wheel_base_m,
        };
        t += PERIOD_S;
        age += 1;
        let (y, _) = walker_at(t);
        let gap = (state.position - Point2::new(0.0, y)).norm() - WALKER_RADIUS_M - params.radius_m;
        assert!(
            gap > 0.0,
            "cycle {cycle}: the walker at (0, {y:.2}) touches the robot at {:?} \
             (speed {:.2} m/s; it moved before: {moved})",
            state.position,
            state.v_m_s(),
        );
        for shape in &shapes {
            assert!(
                shape.distance_to(state.position) > params.radius_m,
                "cycle {cycle}: the robot at {:?} touches a wall",
                state.position
            );
        }
    }
    assert!(moved, "the robot never moved");
}

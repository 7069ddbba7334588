//! A robot drives past a wall stub that the tracker keeps as a static
//! track (issue 9 item 2: corridors). The stub is a 0.9 m piece of wall
//! beside a passage 1.0 m wide (a doorway's width): short enough to be an
//! obstacle candidate, so the tracker follows it and, since it never
//! moves, classifies it static. Its track's disc (centre mid-stub, radius
//! half its length) reaches 0.45 m out from the wall, across most of the
//! passage; the wall itself leaves the robot 0.3 m on either side. A track
//! known to be static is the scan points it is made of, so the robot drives
//! through.
//!
//! The loop is closed: every 50 ms the supervisor and the crossing planner
//! see the stub's track and a scan of the walls, and the command drives the
//! drive's forward model. The robot must never touch a wall.

mod support;

use controller::drive::DriveModel;
use controller::geometry::{Pose2, RobotState};
use controller::planning::crossing::{Crossing, CrossingConfig};
use controller::planning::traffic::Traffic;
use controller::robot::RobotParams;
use controller::safety::{Supervisor, SupervisorConfig};
use ipc_types::{TRACK_CLASSIFIED, TRACK_SEEN, Track};
use nalgebra::Point2;
use support::{free_space, wall};

/// Control period, s.
const PERIOD_S: f64 = 0.05;

/// The stub's track: static (never moved), classified, seen.
fn stub_track(age_scans: u32) -> Track {
    Track {
        id: 7,
        x_m: 1.95,
        y_m: 0.5,
        radius_m: 0.45,
        age_scans,
        flags: TRACK_SEEN | TRACK_CLASSIFIED,
        predicted_x_m: 1.95,
        predicted_y_m: 0.5,
        ..Track::default()
    }
}

#[test]
fn a_robot_drives_past_a_wall_stub_whose_static_track_covers_the_passage() {
    let params = RobotParams::default();
    let supervisor_config = SupervisorConfig::default();
    let mut traffic = Traffic::new(supervisor_config.traffic_params());
    let mut supervisor = Supervisor::new(supervisor_config, &params);
    let mut crossing = Crossing::new(CrossingConfig::default(), &params, 4);
    let drive = DriveModel::new(&params, params.max_accel_m_s2);
    let shapes = [
        // The long wall on the right, the stub on the left.
        wall(-1.0, -0.5, 5.0, -0.5),
        wall(1.5, 0.5, 2.4, 0.5),
    ];
    let goal = Point2::new(4.0, 0.0);

    let mut robot = RobotState {
        pose: Pose2::new(0.0, 0.0, 0.0),
        v_m_s: 0.0,
        omega_rad_s: 0.0,
    };
    let mut state = drive.start(&robot);
    let mut t = 0.0;
    let mut reached = false;
    for cycle in 0..400u32 {
        let tracks = [stub_track(100 + cycle)];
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
            Some(goal),
            0.7,
            0.7,
            &supervisor,
            &traffic,
        );
        let (left, right) = if plan.v_m_s <= 0.0 {
            (plan.v_m_s, plan.v_m_s)
        } else {
            let to = (plan.target - state.position).normalize();
            drive.steer(state.heading, to, plan.v_m_s)
        };
        // The supervisor's last word on the wheels, as the controller has it.
        let (left, right) = if supervisor.is_safe_wheels(&robot, left, right) {
            (left, right)
        } else {
            (0.0, 0.0)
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
        for shape in &shapes {
            assert!(
                shape.distance_to(state.position) > params.radius_m,
                "cycle {cycle}: the robot at {:?} touches a wall",
                state.position
            );
        }
        if (state.position - goal).norm() < 0.15 {
            reached = true;
            break;
        }
    }
    assert!(
        reached,
        "the robot stood at {:?}, short of the goal",
        state.position
    );
}

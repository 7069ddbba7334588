//! The safety supervisor (SPEC.md section 2b) holds whatever the scene: on
//! random scenes of moving discs seen by a driving robot, the whole pipeline
//! never commands a forward speed above the supervisor's cap, nor one from
//! which the supervisor says the robot could not stop in time, with the
//! crossing planner on (the default) and off (the fuzzy speed capped).

mod support;

use controller::pipeline::{ControllerConfig, Pipeline};
use controller::robot::RobotParams;
use ipc_types::{CommandStatus, TrackedObstacles, VelocityCommand, Zeroable};
use nalgebra::Point2;
use proptest::prelude::*;
use support::{Disc, Drive, World, wall};

/// Scans each random scene is run for.
const SCANS: u64 = 40;

fn pipeline(crossing: bool) -> Pipeline {
    let mut config = ControllerConfig::default();
    config.crossing.enabled = crossing;
    let velocity = config
        .velocity(RobotParams::default(), std::path::Path::new("."), "<test>")
        .expect("the default configuration is valid");
    Pipeline::new(config.tracking, velocity, &[Point2::new(8.0, 0.0)])
}

/// A disc: start x, start y, velocity x, velocity y, radius (m, m/s).
fn disc() -> impl Strategy<Value = (f64, f64, f64, f64, f64)> {
    (
        0.8..6.0f64,
        -2.0..2.0f64,
        -1.5..1.5f64,
        -1.5..1.5f64,
        0.15..0.4f64,
    )
}

fn scene(robot_speed_m_s: f64, discs: &[(f64, f64, f64, f64, f64)]) -> World {
    let mut world = World::new();
    world.drive = Drive::straight(robot_speed_m_s);
    world.walls.push(wall(-2.0, 3.0, 10.0, 3.0));
    world.walls.push(wall(-2.0, -3.0, 10.0, -3.0));
    world.discs.extend(
        discs
            .iter()
            .map(|&(x, y, vx, vy, r)| Disc::moving(x, y, vx, vy, r)),
    );
    world
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_commanded_speed_never_exceeds_the_supervisors_cap(
        robot_speed_m_s in 0.0..1.0f64,
        discs in prop::collection::vec(disc(), 1..6),
        crossing in any::<bool>(),
    ) {
        let world = scene(robot_speed_m_s, &discs);
        let mut pipeline = pipeline(crossing);
        let mut obstacles = Box::new(TrackedObstacles::zeroed());
        let mut command = Box::new(VelocityCommand::zeroed());
        for k in 0..SCANS {
            let (scan, robot) = world.scan(k);
            pipeline.step(&scan, &robot, &mut obstacles, &mut command);
            let v = command.v_wmr_m_s;
            if command.command_status() != CommandStatus::Drive || v <= 0.0 {
                continue;
            }
            prop_assert!(
                v <= command.v_cap_m_s + 1e-9,
                "scan {}: commanded {} m/s over the cap {} m/s", k, v, command.v_cap_m_s
            );
            prop_assert!(
                pipeline.controller().supervisor().is_safe(&robot, v),
                "scan {}: commanded {} m/s, from which the supervisor says the robot cannot stop", k, v
            );
        }
    }
}

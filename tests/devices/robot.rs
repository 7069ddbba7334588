//! The whole robot through real protocol bytes (issue 10's target): the
//! paper's scenario scanned by `dodger emulate lidar` as an RPLIDAR on one
//! pty, its wheels driven through `dodger emulate wheels` as a RoboClaw on
//! another, and `dodger run` with `lidar.driver = "rplidar"` and
//! `actuator.backend = "roboclaw"` in place of the sim driver and wheels.
//! The two emulators meet over the sim topics (the lidar emulator hosts
//! the world, the wheel emulator bridges its wheels); the set itself only
//! sees the devices. With both drivers on hardware the set takes the robot,
//! the path and the controller from `[robot]`, `path` and `[controller]`,
//! whose defaults are the paper scenario's.

use crate::support::emulators::{WheelEmulator, logged_count};
use crate::support::{RunSlot, TestSet, path_setting};
use crate::{PAPER, assert_goal_without_contact, assert_scanned_by, paper_run};

#[test]
fn the_paper_scenario_through_the_emulated_rplidar_and_roboclaw_reaches_the_goal_without_contact() {
    let _slot = RunSlot::take();
    let mut set = TestSet::new("robotemu");
    let lidar = set.dir.path().join("ttyRPLIDAR");
    let wheels_link = set.dir.path().join("roboclaw");
    let wheels = WheelEmulator::start(&set, "roboclaw", &wheels_link);
    set.start_rplidar_emulator(PAPER, &lidar);
    let lidar_port = path_setting("lidar.port", &lidar);
    let wheel_port = path_setting("actuator.port", &wheels_link);
    let summary = paper_run(
        &mut set,
        &[
            "lidar.driver=\"rplidar\"",
            &lidar_port,
            "actuator.backend=\"roboclaw\"",
            &wheel_port,
        ],
    );
    // As for each device alone (`lidar.rs`, `wheels.rs`): no contact of
    // the robot's making.
    assert_goal_without_contact(&summary);
    assert_scanned_by(&summary, "rplidar");
    // The wheels went through the RoboClaw's bytes, none refused.
    let log = wheels.stop();
    assert!(logged_count(&log, "packets") > 1000, "{log}");
    assert!(log.contains("crc_errors=0"), "{log}");
    set.assert_stops_clean();
    assert!(!lidar.exists(), "the lidar emulator removed its link");
}

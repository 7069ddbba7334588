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

use std::time::Duration;

use crate::support::emulators::{WheelEmulator, logged_count};
use crate::support::{RunSlot, TestSet, path_setting};

#[test]
fn the_paper_scenario_through_the_emulated_rplidar_and_roboclaw_reaches_the_goal_without_contact() {
    let _slot = RunSlot::take();
    let mut set = TestSet::new("robotemu");
    let lidar = set.dir.path().join("ttyRPLIDAR");
    let wheels_link = set.dir.path().join("roboclaw");
    let wheels = WheelEmulator::start(&set, "roboclaw", &wheels_link);
    set.start_rplidar_emulator("scenarios/paper-crossing.toml", &lidar);
    let lidar_port = path_setting("lidar.port", &lidar);
    let wheel_port = path_setting("actuator.port", &wheels_link);
    let summary = set.run_summary(
        &[
            "--set",
            "lidar.driver=\"rplidar\"",
            "--set",
            &lidar_port,
            "--set",
            "actuator.backend=\"roboclaw\"",
            "--set",
            &wheel_port,
        ],
        Duration::from_secs(120),
    );
    let run = &summary["run"];
    assert_eq!(run["driver"], "rplidar", "{summary:#}");
    assert_eq!(run["ended_by"], "goal", "{summary:#}");
    assert_eq!(run["sim"]["goal_reached"], true, "{summary:#}");
    // As for each device alone (`lidar.rs`, `wheels.rs`): no
    // contact of the robot's making.
    assert_eq!(run["sim"]["robot_fault_collisions"], 0, "{summary:#}");
    assert!(
        run["sim"]["scans"].as_u64().is_some_and(|n| n > 100),
        "{summary:#}"
    );
    // The wheels went through the RoboClaw's bytes, none refused.
    let log = wheels.stop();
    assert!(logged_count(&log, "packets") > 1000, "{log}");
    assert!(log.contains("crc_errors=0"), "{log}");
    assert!(
        set.stop_companions(Duration::from_secs(5)),
        "the lidar emulator stops on SIGTERM"
    );
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    assert!(!lidar.exists(), "the lidar emulator removed its link");
    set.assert_no_shm_left();
}

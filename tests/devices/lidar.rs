//! The service set on a device-paced lidar driver: `dodger emulate lidar`
//! serves the simulated world of the paper's scenario as RPLIDAR bytes on a
//! pseudo-terminal (or as Hokuyo SCIP 2.0 bytes on a loopback TCP port),
//! and `dodger run` with `lidar.driver = "rplidar"` (`"hokuyo"`) drives the
//! simulated robot through them.

use std::time::Duration;

use crate::support::{RunSlot, TestSet, path_setting};

/// The scenario every run here drives.
const PAPER: &str = "scenarios/paper-crossing.toml";

#[test]
fn the_paper_scenario_through_the_emulated_rplidar_reaches_the_goal_without_contact() {
    let _slot = RunSlot::take();
    let mut set = TestSet::new("rplidar");
    let link = set.dir.path().join("ttyRPLIDAR");
    set.start_rplidar_emulator(PAPER, &link);
    let port = path_setting("lidar.port", &link);
    let summary = set.run_summary(
        &["--set", "lidar.driver=\"rplidar\"", "--set", &port],
        Duration::from_secs(120),
    );
    let run = &summary["run"];
    assert_eq!(run["driver"], "rplidar", "{summary:#}");
    assert_eq!(run["ended_by"], "goal", "{summary:#}");
    assert_eq!(run["sim"]["goal_reached"], true, "{summary:#}");
    // The criterion of the sim driver's run (`service_set.rs`): no contact
    // of the robot's making. A walker may still walk into the robot while
    // it stands and waits; the scans reach the controller a revolution
    // (50 ms) later than the sim driver's, as a real sensor's do.
    assert_eq!(run["sim"]["robot_fault_collisions"], 0, "{summary:#}");
    assert!(
        run["sim"]["scans"].as_u64().is_some_and(|n| n > 100),
        "{summary:#}"
    );
    assert!(
        set.stop_companions(Duration::from_secs(5)),
        "the emulator stops on SIGTERM"
    );
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    assert!(!link.exists(), "the emulator removed its link");
    set.assert_no_shm_left();
}

#[test]
fn the_paper_scenario_through_the_emulated_hokuyo_over_tcp_reaches_the_goal_without_contact() {
    let _slot = RunSlot::take();
    let mut set = TestSet::new("hokuyo");
    let address = set.start_hokuyo_emulator(PAPER);
    let address_setting = format!("lidar.address={address:?}");
    let summary = set.run_summary(
        &[
            "--set",
            "lidar.driver=\"hokuyo\"",
            "--set",
            &address_setting,
        ],
        Duration::from_secs(120),
    );
    let run = &summary["run"];
    assert_eq!(run["driver"], "hokuyo", "{summary:#}");
    assert_eq!(run["ended_by"], "goal", "{summary:#}");
    assert_eq!(run["sim"]["goal_reached"], true, "{summary:#}");
    // As with the RPLIDAR: no contact of the robot's making. The UST-10LX
    // sees 270 degrees, not the sim driver's 360.
    assert_eq!(run["sim"]["robot_fault_collisions"], 0, "{summary:#}");
    assert!(
        run["sim"]["scans"].as_u64().is_some_and(|n| n > 100),
        "{summary:#}"
    );
    assert!(
        set.stop_companions(Duration::from_secs(5)),
        "the emulator stops on SIGTERM"
    );
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

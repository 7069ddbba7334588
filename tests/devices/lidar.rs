//! The service set on a device-paced lidar driver: `dodger emulate lidar`
//! serves the simulated world of the paper's scenario as RPLIDAR bytes on a
//! pseudo-terminal (or as Hokuyo SCIP 2.0 bytes on a loopback TCP port),
//! and `dodger run` with `lidar.driver = "rplidar"` (`"hokuyo"`) drives the
//! simulated robot through them.

mod support;

use std::time::Duration;

use support::TestSet;

#[test]
fn the_paper_scenario_through_the_emulated_rplidar_reaches_the_goal_without_contact() {
    let mut set = TestSet::new("rplidar");
    let link = set.dir.path().join("ttyRPLIDAR");
    let link_arg = link.to_str().expect("utf-8 path").to_string();
    set.start_rplidar_emulator("scenarios/paper-crossing.toml", &link);
    let summary_path = set.dir.path().join("summary.json");
    let port = format!("lidar.port={link_arg:?}");
    let output = set.run(
        &[
            "run",
            "--set",
            "lidar.driver=\"rplidar\"",
            "--set",
            &port,
            "--summary-json",
            summary_path.to_str().expect("utf-8 path"),
        ],
        Duration::from_secs(120),
    );
    assert!(
        output.status.success(),
        "dodger run failed: {}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(&summary_path).expect("summary written");
    let summary: serde_json::Value = serde_json::from_str(&text).expect("summary is JSON");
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
    let mut set = TestSet::new("hokuyo");
    let address = set.start_hokuyo_emulator("scenarios/paper-crossing.toml");
    let summary_path = set.dir.path().join("summary.json");
    let address_setting = format!("lidar.address={address:?}");
    let output = set.run(
        &[
            "run",
            "--set",
            "lidar.driver=\"hokuyo\"",
            "--set",
            &address_setting,
            "--summary-json",
            summary_path.to_str().expect("utf-8 path"),
        ],
        Duration::from_secs(120),
    );
    assert!(
        output.status.success(),
        "dodger run failed: {}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(&summary_path).expect("summary written");
    let summary: serde_json::Value = serde_json::from_str(&text).expect("summary is JSON");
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

//! The service set on a device-paced lidar driver: `dodger emulate lidar`
//! serves the simulated world of the paper's scenario as RPLIDAR bytes on a
//! pseudo-terminal (or as Hokuyo SCIP 2.0 bytes on a loopback TCP port),
//! and `dodger run` with `lidar.driver = "rplidar"` (`"hokuyo"`) drives the
//! simulated robot through them. The RPLIDAR here is an emulated S1 in its
//! dense-capsule mode (the legacy express scan of an A2 drives the whole
//! robot in `robot.rs`).

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use crate::support::emulators::wait_for_link;
use crate::support::{RunSlot, TestSet, dodger, output_within, path_setting};
use crate::{PAPER, assert_goal_without_contact, assert_scanned_by, paper_run};

/// Starts `dodger emulate lidar --driver rplidar --rplidar-model <model>`
/// on the paper's world at `link`, as a companion of `set`.
fn start_rplidar_model(set: &mut TestSet, model: &str, link: &Path) {
    set.spawn_companion(&[
        "emulate",
        "lidar",
        "--driver",
        "rplidar",
        "--rplidar-model",
        model,
        "--scenario",
        PAPER,
        "--pty-link",
        link.to_str().expect("utf-8 path"),
    ]);
    wait_for_link(link);
}

/// `dodger lidar probe --driver rplidar --port <link> <extra>`.
fn probe_rplidar(link: &Path, extra: &[&str]) -> std::process::Output {
    let mut command = Command::new(dodger());
    command
        .args(["lidar", "probe", "--driver", "rplidar", "--port"])
        .arg(link)
        .args(extra);
    output_within(command, Duration::from_secs(20))
}

#[test]
fn the_probe_prints_the_scan_modes_and_an_unknown_mode_is_exit_1_listing_them() {
    let mut set = TestSet::new("rplprobe");
    let link = set.dir.path().join("ttyRPLIDAR");
    start_rplidar_model(&mut set, "a3", &link);
    let output = probe_rplidar(&link, &[]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("RPLIDAR A3"), "{stdout}");
    assert!(
        stdout.contains("scan modes      the sensor's table"),
        "{stdout}"
    );
    assert!(stdout.contains("mode \"Sensitivity\", ultra"), "{stdout}");
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains(" answer 0x"))
        .collect();
    assert_eq!(rows.len(), 5, "{stdout}");
    assert!(
        rows[3].contains("Sensitivity") && rows[3].contains("0x84") && rows[3].ends_with("typical"),
        "{stdout}"
    );

    let output = probe_rplidar(&link, &["--rplidar-mode", "Turbo"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("--rplidar-mode \"Turbo\""), "{stderr}");
    assert!(
        stderr.contains("\"Boost\", \"Sensitivity\", \"Stability\""),
        "{stderr}"
    );
    set.assert_stops_clean();
}

#[test]
fn the_paper_scenario_through_the_emulated_rplidar_dense_capsules_reaches_the_goal_without_contact()
{
    let _slot = RunSlot::take();
    let mut set = TestSet::new("rplidar");
    let link = set.dir.path().join("ttyRPLIDAR");
    start_rplidar_model(&mut set, "s1", &link);
    let port = path_setting("lidar.port", &link);
    // Named, so that a sensor without the dense mode fails the start.
    let summary = paper_run(
        &mut set,
        &[
            "lidar.driver=\"rplidar\"",
            "lidar.rplidar_mode=\"DenseBoost\"",
            &port,
        ],
    );
    // The criterion of the sim driver's run (`service_set.rs`): no contact
    // of the robot's making. A walker may still walk into the robot while
    // it stands and waits; the scans reach the controller a revolution
    // (50 ms) later than the sim driver's, as a real sensor's do.
    assert_goal_without_contact(&summary);
    assert_scanned_by(&summary, "rplidar");
    set.assert_stops_clean();
    assert!(!link.exists(), "the emulator removed its link");
}

#[test]
fn the_paper_scenario_through_the_emulated_hokuyo_over_tcp_reaches_the_goal_without_contact() {
    let _slot = RunSlot::take();
    let mut set = TestSet::new("hokuyo");
    let address = set.start_hokuyo_emulator(PAPER);
    let address_setting = format!("lidar.address={address:?}");
    let summary = paper_run(&mut set, &["lidar.driver=\"hokuyo\"", &address_setting]);
    // As with the RPLIDAR: no contact of the robot's making. The UST-10LX
    // sees 270 degrees, not the sim driver's 360.
    assert_goal_without_contact(&summary);
    assert_scanned_by(&summary, "hokuyo");
    set.assert_stops_clean();
}

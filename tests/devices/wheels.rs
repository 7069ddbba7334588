//! The wheels through real RoboClaw and ODrive bytes: `dodger emulate
//! wheels` on a pty drives the simulated robot for a whole `dodger run`,
//! and `dodger wheels probe` reads a board or names why it cannot. Each
//! test has its own prefix and folder, and leaves no process and nothing in
//! `/dev/shm`.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::support::emulators::{WheelEmulator, logged_count};
use crate::support::{RunSlot, TestSet, dodger, output_within, path_setting};
use crate::{assert_goal_without_contact, paper_run};

fn probe(port: &Path, extra: &[&str]) -> std::process::Output {
    probe_as("roboclaw", port, extra)
}

fn probe_as(backend: &str, port: &Path, extra: &[&str]) -> std::process::Output {
    let mut command = Command::new(dodger());
    command
        .args(["wheels", "probe", "--backend", backend, "--port"])
        .arg(port)
        .args(extra);
    output_within(command, Duration::from_secs(20))
}

/// Drives the set on the paper crossing through an emulated board of
/// `backend` (as the emulator's protocol) on a pty, and returns the run
/// summary and the emulator's log.
fn paper_run_through(set: &mut TestSet, backend: &str) -> (serde_json::Value, String) {
    let link = set.dir.path().join(backend);
    let emulator = WheelEmulator::start(set, backend, &link);
    let backend_setting = format!("actuator.backend={backend:?}");
    let port = path_setting("actuator.port", &link);
    let summary = paper_run(set, &[&backend_setting, &port]);
    (summary, emulator.stop())
}

/// Probes as `backend` a pty nobody answers on (a wrong device, or a board
/// in another mode): exit 1; returns what it said.
fn probe_of_silence(backend: &str) -> String {
    let dir = tempfile::tempdir().expect("a folder");
    let link = dir.path().join("silent");
    let _silent = wheel_backends::emulator::Pty::create(&link).expect("a pty");
    let output = probe_as(backend, &link, &[]);
    assert_eq!(output.status.code(), Some(1));
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn paper_crossing_through_the_emulated_roboclaw_reaches_the_goal_without_a_robot_fault_collision() {
    let _slot = RunSlot::take();
    let mut set = TestSet::new("roboclawrun");
    let (summary, log) = paper_run_through(&mut set, "roboclaw");
    // As for the sim backend (tests/service_set.rs): no collision of the
    // robot's making. On this loaded machine one run in four so far had a
    // walker walk into the robot while it stood waiting (collisions 2,
    // robot_fault_collisions 0); see the report of issue 10.
    assert_goal_without_contact(&summary);
    // The wheels were driven through the pty: thousands of packets, none
    // refused.
    let packets = logged_count(&log, "packets");
    assert!(packets > 1000, "{packets} packets\n{log}");
    assert!(log.contains("crc_errors=0"), "{log}");
    set.assert_stops_clean();
}

#[test]
fn the_probe_reads_the_emulated_board_and_moves_nothing() {
    let set = TestSet::new("roboclawprobe");
    let link = set.dir.path().join("roboclaw");
    let emulator = WheelEmulator::start(&set, "roboclaw", &link);
    let output = probe(&link, &["--json"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).expect("JSON");
    assert_eq!(report["backend"], "roboclaw");
    assert!(
        report["firmware"]
            .as_str()
            .is_some_and(|f| f.contains("Roboclaw")),
        "{report:#}"
    );
    assert_eq!(report["speeds_counts_s"], serde_json::json!([0, 0]));
    // Nothing was driven: only reads reached the board.
    let log = emulator.stop();
    assert!(log.contains("packets=5 "), "{log}");
    set.assert_no_shm_left();
}

#[test]
fn a_probe_of_a_device_that_does_not_answer_is_exit_1_naming_it() {
    let stderr = probe_of_silence("roboclaw");
    assert!(stderr.contains("no RoboClaw answered"), "{stderr}");
    assert!(
        stderr.contains("reply timeout") || stderr.contains("no reply"),
        "{stderr}"
    );
}

#[test]
fn a_probe_of_a_missing_device_is_exit_1_naming_the_port() {
    let dir = tempfile::tempdir().expect("a folder");
    let port = dir.path().join("ttyACM9");
    let output = probe(&port, &[]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("ttyACM9"), "{stderr}");
}

#[test]
fn the_odrive_probe_reads_version_and_encoders_and_moves_nothing() {
    let set = TestSet::new("odriveprobe");
    let link = set.dir.path().join("odrive");
    let emulator = WheelEmulator::start(&set, "odrive", &link);
    let started = Instant::now();
    let output = probe_as("odrive", &link, &["--json"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).expect("JSON");
    assert_eq!(report["backend"], "odrive");
    assert!(
        report["firmware"]
            .as_str()
            .is_some_and(|f| f.starts_with("0.5.")),
        "{report:#}"
    );
    assert_eq!(
        report["axes"].as_array().map(Vec::len),
        Some(2),
        "{report:#}"
    );
    for axis in report["axes"].as_array().expect("axes") {
        assert_eq!(axis["velocity_turns_s"], 0.0, "{report:#}");
        assert_eq!(axis["state"], 1, "idle, as found: {report:#}");
    }
    assert!(started.elapsed() < Duration::from_secs(20));
    // Only reads reached the board: no setpoint, no state, no watchdog.
    let log = emulator.stop();
    assert!(log.contains("checksum_errors=0"), "{log}");
    assert!(logged_count(&log, "lines") >= 10, "{log}");
    set.assert_no_shm_left();
}

#[test]
fn an_odrive_probe_of_a_device_that_does_not_answer_is_exit_1_naming_it() {
    let stderr = probe_of_silence("odrive");
    assert!(stderr.contains("no ODrive answered"), "{stderr}");
    assert!(stderr.contains("no reply"), "{stderr}");
}

#[test]
fn an_odrive_probe_of_another_board_is_exit_1_naming_it() {
    // A RoboClaw answers nothing to ASCII lines.
    let set = TestSet::new("odriveother");
    let link = set.dir.path().join("roboclaw");
    let emulator = WheelEmulator::start(&set, "roboclaw", &link);
    let output = probe_as("odrive", &link, &[]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no ODrive answered"), "{stderr}");
    emulator.stop();
    set.assert_no_shm_left();
}

#[test]
fn paper_crossing_through_the_emulated_odrive_reaches_the_goal_without_a_robot_fault_collision() {
    let _slot = RunSlot::take();
    let mut set = TestSet::new("odriverun");
    let (summary, log) = paper_run_through(&mut set, "odrive");
    assert_goal_without_contact(&summary);
    assert!(logged_count(&log, "lines") > 1000, "{log}");
    assert!(log.contains("checksum_errors=0"), "{log}");
    set.assert_stops_clean();
}

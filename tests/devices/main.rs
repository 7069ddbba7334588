//! The service set through real device bytes, in one test binary (they
//! share their set-up, and one binary links once): the emulated lidars
//! ([`lidar`]), the emulated wheel boards and their probe ([`wheels`]), and
//! the whole robot on both ([`robot`]). Tests that drive a whole run take a
//! [`support::RunSlot`] first, so they run one at a time.

#[path = "../support/mod.rs"]
mod support;

mod lidar;
mod robot;
mod wheels;

use std::time::Duration;

use support::TestSet;

/// The scenario every whole run here drives.
const PAPER: &str = "scenarios/paper-crossing.toml";

/// Runs the set on [`PAPER`] with `settings` (each a `--set key=value`)
/// and returns the run summary.
fn paper_run(set: &mut TestSet, settings: &[&str]) -> serde_json::Value {
    let mut args = vec!["--scenario", PAPER];
    for setting in settings {
        args.extend(["--set", setting]);
    }
    set.run_summary(&args, Duration::from_secs(120))
}

/// What every whole run through emulated devices must show: it ended at
/// the goal, reached, with no contact of the robot's making.
fn assert_goal_without_contact(summary: &serde_json::Value) {
    let run = &summary["run"];
    assert_eq!(run["ended_by"], "goal", "{summary:#}");
    assert_eq!(run["sim"]["goal_reached"], true, "{summary:#}");
    assert_eq!(run["sim"]["robot_fault_collisions"], 0, "{summary:#}");
}

/// Besides: the run read its scans from `driver`, more than 100 of them.
fn assert_scanned_by(summary: &serde_json::Value, driver: &str) {
    let run = &summary["run"];
    assert_eq!(run["driver"], driver, "{summary:#}");
    assert!(
        run["sim"]["scans"].as_u64().is_some_and(|n| n > 100),
        "{summary:#}"
    );
}

//! The deployment files: `dodger install` writes units that systemd accepts.

use std::process::Command;

#[test]
fn installed_units_pass_systemd_analyze_verify() {
    let Ok(version) = Command::new("systemd-analyze").arg("--version").output() else {
        eprintln!("skipped: systemd-analyze is not installed");
        return;
    };
    assert!(version.status.success());
    let dir = tempfile::tempdir().expect("a temporary folder");
    let prefix = dir.path().join("usr");
    let units = dir.path().join("units");
    let output = Command::new(crate::support::dodger())
        .args(["install", "--prefix"])
        .arg(&prefix)
        .arg("--config-dir")
        .arg(dir.path().join("etc"))
        .arg("--unit-dir")
        .arg(&units)
        .output()
        .expect("dodger install runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(prefix.join("bin/dodger").is_file());
    assert!(
        prefix
            .join("share/dodger/scenarios/paper-crossing.toml")
            .is_file()
    );
    assert!(dir.path().join("etc/dodger.toml").is_file());

    let mut files: Vec<_> = std::fs::read_dir(&units)
        .expect("units written")
        .flatten()
        .map(|e| e.path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 7, "{files:?}");
    let verify = Command::new("systemd-analyze")
        .arg("verify")
        .args(&files)
        .output()
        .expect("systemd-analyze runs");
    let messages = String::from_utf8_lossy(&verify.stderr);
    assert!(
        verify.status.success() && messages.trim().is_empty(),
        "{messages}"
    );
    let unit = std::fs::read_to_string(units.join("dodger-actuator.service")).expect("unit");
    assert!(unit.contains("Type=notify") && unit.contains("WatchdogSec="));
    assert!(unit.contains("LimitRTPRIO=") && unit.contains("LimitMEMLOCK="));
}

#[test]
fn the_installed_configuration_file_is_valid() {
    let config = services::config::Layers::new()
        .file(&crate::support::root().join("dodger.toml"))
        .and_then(|l| l.build());
    assert!(config.is_ok(), "{config:?}");
}

#[test]
fn dodger_plan_writes_the_plan_the_services_read_and_names_a_bad_key() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let out = dir.path().join("run/plan.json");
    let output = Command::new(crate::support::dodger())
        .args(["plan", "--scenario", "scenarios/head-on.toml", "--out"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("dodger plan runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let plan = services::plan::RunPlan::read(&out).expect("the plan reads back");
    assert!(plan.config.lidar.scenario.is_absolute());
    assert!(
        plan.config
            .lidar
            .scenario
            .ends_with("scenarios/head-on.toml")
    );
    assert!(plan.scenario.is_some());

    let bad = Command::new(crate::support::dodger())
        .args(["plan", "--set", "timing.command_timeout_ms=-5"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("dodger plan runs");
    let message = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{message}");
    assert!(message.contains("timing.command_timeout_ms"), "{message}");
}

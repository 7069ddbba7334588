//! Bad scenario files: each error names the file and the key, and says what
//! was wrong or what is allowed.

use lidar_driver_sim::Scenario;

/// The error message for the base scenario with `from` replaced by `to`.
fn error_replacing(from: &str, to: &str) -> String {
    assert!(common::BASE.contains(from), "{from}");
    let text = common::BASE.replacen(from, to, 1);
    error_for(&text)
}

fn error_for(text: &str) -> String {
    match Scenario::parse(text, "bad.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn assert_contains(message: &str, parts: &[&str]) {
    for part in parts {
        assert!(message.contains(part), "`{part}` missing in: {message}");
    }
}

#[test]
fn the_base_scenario_is_valid() {
    Scenario::parse(common::BASE, "base.toml").expect("valid");
}

#[test]
fn a_missing_key_is_named() {
    let message = error_replacing("radius_m = 0.2\n", "");
    assert_contains(
        &message,
        &["bad.toml", "key `robot`", "missing field `radius_m`"],
    );
}

#[test]
fn an_unknown_key_is_named_with_the_allowed_keys() {
    let message = error_replacing("rate_hz = 20.0", "rate_hz = 20.0\nrpm = 600");
    assert_contains(
        &message,
        &[
            "bad.toml",
            "key `lidar.rpm`",
            "unknown field `rpm`",
            "noise_std_m",
        ],
    );
}

#[test]
fn a_wrong_type_is_named() {
    let message = error_replacing("beams = 360", "beams = \"many\"");
    assert_contains(
        &message,
        &["bad.toml", "key `lidar.beams`", "expected usize"],
    );
}

#[test]
fn a_negative_radius_is_out_of_range() {
    let message = error_replacing("radius_m = 0.2", "radius_m = -0.2");
    assert_contains(
        &message,
        &[
            "bad.toml",
            "key `robot.radius_m` = -0.2",
            "allowed 0 < value",
        ],
    );
}

#[test]
fn a_zero_field_of_view_is_out_of_range() {
    let message = error_replacing("fov_deg = 360.0", "fov_deg = 0.0");
    assert_contains(
        &message,
        &["key `lidar.fov_deg` = 0", "allowed 0 < value <= 360"],
    );
}

#[test]
fn a_zero_duration_is_out_of_range() {
    let message = error_replacing("duration_s = 60.0", "duration_s = 0.0");
    assert_contains(&message, &["key `duration_s` = 0", "allowed 0 < value"]);
}

#[test]
fn a_physics_step_longer_than_the_scan_period_is_rejected() {
    let message = error_replacing("physics_dt_s = 0.005", "physics_dt_s = 0.1");
    assert_contains(
        &message,
        &["key `physics_dt_s` = 0.1", "scan period", "0.05 s"],
    );
}

#[test]
fn more_beams_than_a_scan_holds_are_rejected() {
    let message = error_replacing("beams = 360", "beams = 4096");
    assert_contains(
        &message,
        &["key `lidar.beams` = 4096", "allowed 2 <= value <= 2048"],
    );
}

#[test]
fn a_maximum_range_below_the_minimum_is_rejected() {
    let message = error_replacing("range_max_m = 8.0", "range_max_m = 0.01");
    assert_contains(
        &message,
        &["key `lidar.range_max_m` = 0.01", "greater than range_min_m"],
    );
}

#[test]
fn an_obstacle_path_with_one_point_is_rejected() {
    let text = format!(
        "{}\n[[obstacles]]\nradius_m = 0.2\nspeed_m_s = 0.5\npath = [[1.0, 1.0]]\nmode = \"once\"\n",
        common::BASE
    );
    let message = error_for(&text);
    assert_contains(
        &message,
        &[
            "key `obstacles[0].path` = 1 point(s)",
            "allowed at least 2 points",
        ],
    );
}

#[test]
fn an_obstacle_path_of_zero_length_is_rejected() {
    let text = format!(
        "{}\n[[obstacles]]\nradius_m = 0.2\nspeed_m_s = 0.5\npath = [[1.0, 1.0], [1.0, 1.0]]\nmode = \"loop\"\n",
        common::BASE
    );
    assert_contains(
        &error_for(&text),
        &["key `obstacles[0].path`", "positive length"],
    );
}

#[test]
fn an_unknown_path_mode_lists_the_allowed_modes() {
    let text = format!(
        "{}\n[[obstacles]]\nradius_m = 0.2\nspeed_m_s = 0.5\npath = [[1.0, 1.0], [2.0, 1.0]]\nmode = \"bounce\"\n",
        common::BASE
    );
    assert_contains(
        &error_for(&text),
        &[
            "key `obstacles[0].mode`",
            "unknown variant `bounce`",
            "`ping-pong`, `loop`, `once`",
        ],
    );
}

#[test]
fn an_empty_robot_path_is_rejected() {
    let message = error_replacing("path = [[6.0, 0.0]]", "path = []");
    assert_contains(
        &message,
        &["key `robot.path` = []", "allowed at least 1 waypoint"],
    );
}

#[test]
fn a_non_finite_coordinate_is_rejected() {
    let message = error_replacing("start = [0.0, 0.0, 0.0]", "start = [0.0, nan, 0.0]");
    assert_contains(&message, &["key `robot.start[1]` = NaN"]);
}

#[test]
fn a_wall_with_a_short_point_is_named() {
    let text = format!(
        "{}\n[[walls]]\nfrom = [0.0]\nto = [1.0, 1.0]\n",
        common::BASE
    );
    assert_contains(
        &error_for(&text),
        &["key `walls[0].from`", "expected an array of length 2"],
    );
}

#[test]
fn loading_a_missing_file_names_it() {
    let message = Scenario::load(std::path::Path::new("/no/such/scenario.toml"))
        .expect_err("missing")
        .to_string();
    assert_contains(&message, &["/no/such/scenario.toml", "cannot read"]);
}

mod common;

#[test]
fn the_filter_mode_in_a_scenario_is_refused_naming_controller_mode() {
    // Lockstep has no outside planner whose velocity it could limit.
    let text = format!("{}\n[controller]\nmode = \"filter\"\n", common::BASE);
    let message = error_for(&text);
    assert_contains(&message, &["bad.toml", "controller.mode", "\"route\""]);
}

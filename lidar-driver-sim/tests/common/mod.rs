//! What the tests share: a small valid scenario to start from.

// Each test binary uses only part of this module.
#![allow(dead_code)]

use lidar_driver_sim::Scenario;

/// A valid scenario text with an empty world and no noise; tests append
/// tables to it or replace lines in it.
pub const BASE: &str = r#"
name = "base"
duration_s = 60.0
physics_dt_s = 0.005
seed = 1

[robot]
start = [0.0, 0.0, 0.0]
radius_m = 0.2
wheel_base_m = 0.3
max_wheel_speed_m_s = 1.0
max_accel_m_s2 = 1.0
path = [[6.0, 0.0]]

[lidar]
beams = 360
fov_deg = 360.0
range_min_m = 0.05
range_max_m = 8.0
rate_hz = 20.0
noise_std_m = 0.0
dropout_probability = 0.0
"#;

/// The base scenario with `extra` appended, parsed.
pub fn scenario_with(extra: &str) -> Scenario {
    Scenario::parse(&format!("{BASE}\n{extra}"), "test.toml").expect("a valid test scenario")
}

//! What the tests share: a small valid scenario to start from.

// Each test binary uses only part of this module.
#![allow(dead_code)]

use lidar_driver_sim::Scenario;

/// The empty world every test starts from (the library's, so the tests of
/// other crates start from the same).
pub const BASE: &str = lidar_driver_sim::scenario::EMPTY_WORLD;

/// The base scenario with `extra` appended, parsed.
pub fn scenario_with(extra: &str) -> Scenario {
    Scenario::parse(&format!("{BASE}\n{extra}"), "test.toml").expect("a valid test scenario")
}

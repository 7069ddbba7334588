//! Scenario files through `lidar_driver_sim::Scenario::parse`: an error or a
//! valid scenario, from which the world is then built, never a panic.

#![no_main]

use libfuzzer_sys::fuzz_target;
use lidar_driver_sim::{Scenario, World};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Scenario::parse(text, "fuzz.toml") {
        Ok(scenario) => {
            let _ = World::new(&scenario);
        }
        Err(error) => {
            let _ = error.to_string();
        }
    }
});

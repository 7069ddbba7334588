//! ROS 1 bag bytes: `Recording::from_bag_bytes` must return an error or a
//! recording whose events come out in time order, never panic. The first
//! byte chooses whether the topics are named (so the topic lookup is fuzzed
//! too); the rest is the bag.

#![no_main]

mod recording_check;

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use services::replay::{Recording, ReplayOptions};

fuzz_target!(|data: &[u8]| {
    let Some((&choice, bag)) = data.split_first() else {
        return;
    };
    let options = ReplayOptions {
        scan_topic: (choice & 1 != 0).then(|| "/scan".to_string()),
        odometry_topic: (choice & 2 != 0).then(|| "odom".to_string()),
    };
    match Recording::from_bag_bytes(Path::new("fuzz.bag"), bag, &options) {
        Ok(recording) => recording_check::check(recording),
        Err(error) => {
            let _ = error.to_string();
        }
    }
});

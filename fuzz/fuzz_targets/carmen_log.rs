//! CARMEN log text: `Recording::from_carmen_log` must return an error or a
//! recording whose events come out in time order, never panic.

#![no_main]

mod recording_check;

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use services::replay::Recording;

fuzz_target!(|data: &[u8]| {
    if let Ok(recording) = Recording::from_carmen_log(Path::new("fuzz.log"), data) {
        recording_check::check(recording);
    }
});

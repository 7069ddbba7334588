//! CARMEN log text: `Recording::from_carmen_log` must return an error or a
//! recording whose events come out in time order, never panic.

#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use services::replay::Recording;

fuzz_target!(|data: &[u8]| {
    if let Ok(recording) = Recording::from_carmen_log(Path::new("fuzz.log"), data) {
        let _ = recording.summary().to_string();
        let mut last_ns = 0;
        for event in recording {
            match event {
                Ok(event) => {
                    assert!(event.time_ns() >= last_ns, "time went backwards");
                    last_ns = event.time_ns();
                }
                Err(error) => {
                    let _ = error.to_string();
                }
            }
        }
    }
});

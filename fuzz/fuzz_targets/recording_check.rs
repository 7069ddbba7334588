//! What the recording targets check of a recording that parsed: its summary
//! prints, and its events come out in time order (an error may end them).

use services::replay::Recording;

/// Prints the summary and walks the events, asserting that time never goes
/// backwards; an event's error must print.
pub fn check(recording: Recording) {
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

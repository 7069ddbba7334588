//! RPLIDAR scan bytes: the decoder of every format must take any stream
//! without panicking, emit only angles within 8 degrees of [0, 360) and non-negative
//! distances, and the revolution grid must take every sample it emits.

#![no_main]

use libfuzzer_sys::fuzz_target;
use lidar_drivers::grid::RevolutionGrid;
use lidar_drivers::rplidar::{ScanDecoder, ScanFormat};

fuzz_target!(|data: &[u8]| {
    for format in [
        ScanFormat::Standard,
        ScanFormat::Express,
        ScanFormat::Dense,
        ScanFormat::Ultra,
    ] {
        let mut decoder = ScanDecoder::new(format);
        let mut grid = RevolutionGrid::new(360);
        // Split the input as reads of a serial port would.
        for chunk in data.chunks(7) {
            decoder.push(chunk, |s| {
                // Corrected capsule angles stay within 8 degrees of the
                // head's, which is in [0, 360).
                assert!((-8.0..364.0).contains(&s.angle_deg), "angle {}", s.angle_deg);
                assert!(s.distance_mm >= 0.0);
                grid.push(s.angle_deg, s.distance_mm, s.start);
            });
        }
        let stats = decoder.stats();
        assert!(stats.skipped_bytes <= data.len() as u64);
    }
});

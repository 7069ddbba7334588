//! Lidar wire protocols for dodger, as pure code testable without a
//! device, and emulators of the devices.
//!
//! - [`rplidar`]: the Slamtec RPLIDAR serial protocol: requests,
//!   descriptors, device info and health, the scan-mode table
//!   (GET_LIDAR_CONF), and the [`rplidar::ScanDecoder`] of the standard
//!   scan and the legacy express, dense and ultra capsules
//!   (resynchronising after garbage, counting checksum errors).
//! - [`hokuyo`]: Hokuyo's SCIP 2.0 (URG, UST, UTM): commands, the VV/PP/II
//!   replies, and the [`hokuyo::ScanStreamDecoder`] of the MD, ME and MS
//!   scan frames (resynchronising after garbage, counting checksum errors).
//! - [`grid`]: a revolution of samples binned into the fixed beams of the
//!   `scan` topic, and masks for the robot's own body.
//! - [`emulator`]: the sensors' side of the protocols on a pseudo-terminal
//!   pair or a loopback TCP port, fed with the scans of a scene.
//!
//! Nothing on the per-scan path allocates: decoders and grids are sized
//! when they are made.
//!
//! ```
//! use lidar_drivers::rplidar::{ScanDecoder, ScanFormat, encode_node};
//! use lidar_drivers::grid::RevolutionGrid;
//!
//! let mut decoder = ScanDecoder::new(ScanFormat::Standard);
//! let mut grid = RevolutionGrid::new(360);
//! let mut bytes = Vec::new();
//! for sweep in 0..2 {
//!     for k in 0..360 {
//!         bytes.extend(encode_node(k as f32, 1500.0, 40, k == 0));
//!     }
//! }
//! bytes.extend(encode_node(0.0, 1500.0, 40, true));
//! let mut revolutions = 0;
//! decoder.push(&bytes, |s| {
//!     if grid.push(s.angle_deg, s.distance_mm, s.start) {
//!         revolutions += 1;
//!     }
//! });
//! assert_eq!(revolutions, 2);
//! let (ranges, samples) = grid.take_finished().unwrap();
//! assert_eq!((ranges[180], samples), (1.5, 360));
//! ```

pub mod emulator;
pub mod grid;
pub mod hokuyo;
pub mod rplidar;

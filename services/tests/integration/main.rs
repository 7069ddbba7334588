//! The integration tests of the `services` package, in one binary: the
//! lidar drivers against emulated sensors, the wheel backends against
//! emulated boards, sequence numbers over shared memory, the replay
//! readers, offline tracking on the recordings, and the allocation counts
//! of the hot paths. What they share is in [`support`].

mod allocation;
mod hokuyo;
mod replay;
mod rplidar;
mod sequence_gaps;
mod support;
mod tracking_bags;
mod wheels;

//! `sensor_msgs/LaserScan`.

use serde::{Deserialize, Serialize};

use super::ros_type;
use super::std_msgs::Header;

/// `sensor_msgs/LaserScan`: one sweep of a planar range finder, beams
/// counter-clockwise from `angle_min` (REP-103).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    /// Time of the first beam; frame of the sensor (`laser`).
    pub header: Header,
    /// Angle of the first beam, rad.
    pub angle_min: f32,
    /// Angle of the last beam, rad.
    pub angle_max: f32,
    /// Angle between beams, rad.
    pub angle_increment: f32,
    /// Time between beams, s.
    pub time_increment: f32,
    /// Time between scans, s.
    pub scan_time: f32,
    /// Shortest valid range, m.
    pub range_min: f32,
    /// Longest valid range, m.
    pub range_max: f32,
    /// Ranges, m; out of `[range_min, range_max]` means no return.
    pub ranges: Vec<f32>,
    /// Intensities, device units (may be empty).
    pub intensities: Vec<f32>,
}
ros_type!(LaserScan, "sensor_msgs", "LaserScan");

/// `sensor_msgs/CompressedImage` (here only as a field of
/// [`super::visualization::Marker`], left empty).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// When, and the camera's frame.
    pub header: Header,
    /// `jpeg` or `png`.
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

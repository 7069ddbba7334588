//! `builtin_interfaces/Time` and `Duration`, `std_msgs/Header`,
//! `ColorRGBA` and `String`.

use serde::{Deserialize, Serialize};

use super::ros_type;

/// `builtin_interfaces/Time`: a time since the publisher's clock epoch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second, below 1e9.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the epoch (saturating at the
    /// message's range, year 2038).
    pub fn from_ns(ns: u64) -> Self {
        let sec = (ns / 1_000_000_000).min(i32::MAX as u64) as i32;
        Self {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds after the epoch; `None` for a time before it or a
    /// nanosecond field out of range.
    pub fn to_ns(self) -> Option<u64> {
        if self.sec < 0 || self.nanosec >= 1_000_000_000 {
            return None;
        }
        Some(self.sec as u64 * 1_000_000_000 + u64::from(self.nanosec))
    }
}

/// `std_msgs/Header`: when and in which frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The coordinate frame (REP-105 names: `base_link`, `odom`, `laser`).
    pub frame_id: String,
}

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second, below 1e9.
    pub nanosec: u32,
}

impl Duration {
    /// A duration of `ns` nanoseconds (saturating at the message's range).
    pub fn from_ns(ns: u64) -> Self {
        let time = Time::from_ns(ns);
        Self {
            sec: time.sec,
            nanosec: time.nanosec,
        }
    }
}

/// `std_msgs/ColorRGBA`: red, green, blue, opacity, each 0 to 1.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRgba {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity.
    pub a: f32,
}

/// `std_msgs/String`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMessage {
    /// The text.
    pub data: String,
}
ros_type!(StringMessage, "std_msgs", "String");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_time_round_trips_through_nanoseconds() {
        let t = Time::from_ns(12_345_678_901);
        assert_eq!((t.sec, t.nanosec), (12, 345_678_901));
        assert_eq!(t.to_ns(), Some(12_345_678_901));
    }

    #[test]
    fn a_negative_or_malformed_time_has_no_nanoseconds() {
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .to_ns(),
            None
        );
        assert_eq!(
            Time {
                sec: 1,
                nanosec: 1_000_000_000
            }
            .to_ns(),
            None
        );
    }
}

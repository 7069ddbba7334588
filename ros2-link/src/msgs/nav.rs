//! `nav_msgs/Odometry` and `nav_msgs/Path`.

use serde::{Deserialize, Serialize};

use super::geometry::{PoseStamped, PoseWithCovariance, TwistWithCovariance};
use super::ros_type;
use super::std_msgs::Header;

/// `nav_msgs/Odometry`: the pose in `header.frame_id` (`odom`) and the
/// velocity in `child_frame_id` (`base_link`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// When, and the pose's frame.
    pub header: Header,
    /// The frame of the twist: the robot's base.
    pub child_frame_id: String,
    /// The robot's pose.
    pub pose: PoseWithCovariance,
    /// The robot's velocity, in the child frame.
    pub twist: TwistWithCovariance,
}
ros_type!(Odometry, "nav_msgs", "Odometry");

/// `nav_msgs/Path`: poses in `header.frame_id`, the last one the goal (as
/// Nav2's planner publishes on `/plan`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// When, and the poses' frame.
    pub header: Header,
    /// The poses, in order.
    pub poses: Vec<PoseStamped>,
}
ros_type!(Path, "nav_msgs", "Path");

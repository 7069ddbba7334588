//! The ROS 2 messages dodger exchanges, as serde structs whose fields are
//! in the order of their `.msg` definitions, so that the CDR encoding of
//! the DDS layer lays them out as a ROS 2 node does (OMG "Extensible and
//! Dynamic Topic Types for DDS" 1.3, plain CDR, as ROS 2's rmw uses).
//! Each type's [`RosType::TYPE_NAME`] is its ROS name (`package`, `Type`).

pub mod covariance;
pub mod diagnostic;
pub mod geometry;
pub mod nav;
pub mod sensor;
pub mod std_msgs;
pub mod visualization;

/// A message type with its ROS 2 name.
pub trait RosType: ros2_client::Message {
    /// The ROS package and type name, e.g. `("sensor_msgs", "LaserScan")`.
    const TYPE_NAME: (&'static str, &'static str);
}

/// Implements [`RosType`] (and `ros2_client::Message`) for a message type.
macro_rules! ros_type {
    ($ty:ty, $package:literal, $name:literal) => {
        impl ros2_client::Message for $ty {}
        impl $crate::msgs::RosType for $ty {
            const TYPE_NAME: (&'static str, &'static str) = ($package, $name);
        }
    };
}
pub(crate) use ros_type;

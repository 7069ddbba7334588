//! Planar frame geometry: poses, headings from quaternions, and the tree of transforms a bag's
//! `/tf` carries, from which the laser's mounting on the robot is read.

use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

/// How many parent links a frame lookup follows before it gives up (a guard against cycles).
const MAX_FRAME_DEPTH: usize = 32;

/// A planar rigid transform: where a child frame sits in its parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose2 {
    /// Origin of the child in the parent, x, m.
    pub x_m: f64,
    /// Origin of the child in the parent, y, m.
    pub y_m: f64,
    /// Heading of the child's x axis in the parent, rad.
    pub yaw_rad: f64,
}

impl Pose2 {
    /// The child frame coincides with its parent.
    pub const IDENTITY: Self = Self {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.0,
    };

    /// `self` is parent <- child; `inner` is child <- frame; the result is parent <- frame.
    pub fn compose(self, inner: Pose2) -> Pose2 {
        let (sin, cos) = self.yaw_rad.sin_cos();
        Pose2 {
            x_m: self.x_m + cos * inner.x_m - sin * inner.y_m,
            y_m: self.y_m + sin * inner.x_m + cos * inner.y_m,
            yaw_rad: wrap_angle(self.yaw_rad + inner.yaw_rad),
        }
    }
}

/// The rotation about z of the quaternion `(x, y, z, w)`, rad; roll and pitch are ignored.
pub(crate) fn yaw_from_quaternion(x: f64, y: f64, z: f64, w: f64) -> f64 {
    wrap_angle((2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)))
}

/// `angle_rad` brought into (-pi, pi].
pub(crate) fn wrap_angle(angle_rad: f64) -> f64 {
    let wrapped = (angle_rad + PI).rem_euclid(TAU) - PI;
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

/// A frame name without the leading slashes that older tf publishers put in front of it.
pub(crate) fn normalise_frame(name: &str) -> &str {
    name.trim_start_matches('/')
}

/// Parent links between frames, as first seen: a mounting is static, so a later transform with
/// the same child (a moving frame such as `odom -> base_link`) never replaces the first one.
#[derive(Debug, Default)]
pub(crate) struct FrameTree {
    parent_of: HashMap<String, (String, Pose2)>,
}

impl FrameTree {
    /// Records that `child` sits at `pose` in `parent`, unless `child` already has a parent.
    pub fn add(&mut self, parent: &str, child: &str, pose: Pose2) {
        let child = normalise_frame(child);
        if !self.parent_of.contains_key(child) {
            let parent = normalise_frame(parent).to_owned();
            self.parent_of.insert(child.to_owned(), (parent, pose));
        }
    }

    /// Where `frame` sits in `base`, following parent links; `None` when they never reach `base`.
    pub fn pose_in(&self, frame: &str, base: &str) -> Option<Pose2> {
        let base = normalise_frame(base);
        let mut current = normalise_frame(frame);
        let mut pose = Pose2::IDENTITY;
        for _ in 0..MAX_FRAME_DEPTH {
            if current == base {
                return Some(pose);
            }
            let (parent, step) = self.parent_of.get(current)?;
            pose = step.compose(pose);
            current = parent;
        }
        None
    }
}

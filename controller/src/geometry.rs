//! Planar geometry shared by the algorithms: poses, robot state, angle wrapping.

use nalgebra::{Point2, Vector2};

/// A pose in the plane: position (m) and heading (rad, counter-clockwise from x).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pose2 {
    /// Position x, m.
    pub x_m: f64,
    /// Position y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub yaw_rad: f64,
}

impl Pose2 {
    /// A pose from its parts.
    pub fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, yaw_rad }
    }

    /// The position as a point, m.
    pub fn position(&self) -> Point2<f64> {
        Point2::new(self.x_m, self.y_m)
    }

    /// Maps a point given in this pose's frame into the parent frame.
    pub fn transform_point(&self, local: Point2<f64>) -> Point2<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        Point2::new(
            self.x_m + c * local.x - s * local.y,
            self.y_m + s * local.x + c * local.y,
        )
    }

    /// Maps a point given in the parent frame into this pose's frame.
    pub fn inverse_transform_point(&self, world: Point2<f64>) -> Point2<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        let d = world - self.position();
        Point2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }

    /// This pose followed by `local` (a pose given in this pose's frame).
    pub fn compose(&self, local: &Pose2) -> Pose2 {
        let p = self.transform_point(local.position());
        Pose2::new(p.x, p.y, wrap_angle(self.yaw_rad + local.yaw_rad))
    }

    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.yaw_rad.is_finite()
    }
}

/// Where the robot is and how it moves, at one instant, in the odometry frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RobotState {
    /// Pose in the odometry frame.
    pub pose: Pose2,
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Turn rate, rad/s.
    pub omega_rad_s: f64,
}

impl RobotState {
    /// The robot's velocity vector in the odometry frame, m/s.
    pub fn velocity(&self) -> Vector2<f64> {
        let (s, c) = self.pose.yaw_rad.sin_cos();
        Vector2::new(c * self.v_m_s, s * self.v_m_s)
    }

    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.pose.is_finite() && self.v_m_s.is_finite() && self.omega_rad_s.is_finite()
    }
}

/// Wraps an angle to (-pi, pi], rad.
pub fn wrap_angle(angle_rad: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let wrapped = angle_rad - TAU * ((angle_rad + PI) / TAU).floor();
    // `floor` maps exactly pi to -pi; the interval is open at -pi.
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

/// `sin` and `cos` of an angle of at most a quarter turn or so (one
/// roll-out step of turning), by their Taylor series to the 11th and 10th
/// powers: within 1e-6 up to 1.6 rad, and much cheaper than the library's.
pub fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > 1.6 {
        return x.sin_cos();
    }
    let x2 = x * x;
    let sin = x
        * (1.0
            - x2 / 6.0
                * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0 * (1.0 - x2 / 110.0)))));
    let cos = 1.0
        - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0 * (1.0 - x2 / 90.0))));
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_small_angle_sine_and_cosine_match_the_library() {
        for k in -40..=40 {
            let x = f64::from(k) * 0.04;
            let (s, c) = small_sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 1e-6 && (c - x.cos()).abs() < 1e-6,
                "{x}"
            );
        }
    }

    use std::f64::consts::PI;

    #[test]
    fn wrap_angle_maps_into_the_half_open_interval() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5 - 4.0 * PI) - 0.5).abs() < 1e-12);
        assert_eq!(wrap_angle(0.0), 0.0);
    }

    #[test]
    fn transform_and_inverse_transform_are_inverse() {
        let pose = Pose2::new(1.0, -2.0, 0.7);
        let p = Point2::new(0.3, 4.0);
        let back = pose.inverse_transform_point(pose.transform_point(p));
        assert!((back - p).norm() < 1e-12);
    }

    #[test]
    fn a_quarter_turn_maps_forward_to_left() {
        let pose = Pose2::new(0.0, 0.0, PI / 2.0);
        let p = pose.transform_point(Point2::new(1.0, 0.0));
        assert!((p - Point2::new(0.0, 1.0)).norm() < 1e-12);
    }
}

//! Dead reckoning from wheel speeds, as a robot's base controller does it:
//! the actuator service integrates what its backend reports, and the
//! lockstep simulation integrates the simulated encoders the same way.

use crate::geometry::{Pose2, RobotState, wrap_angle};

/// Integrates wheel speeds into a pose in the odometry frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryIntegrator {
    state: RobotState,
    wheel_base_m: f64,
}

impl OdometryIntegrator {
    /// Starts at `start` (usually the origin of the odometry frame).
    pub fn new(start: Pose2, wheel_base_m: f64) -> Self {
        Self {
            state: RobotState {
                pose: start,
                v_m_s: 0.0,
                omega_rad_s: 0.0,
            },
            wheel_base_m,
        }
    }

    /// Advances by `dt_s` with the wheels at `left_m_s`, `right_m_s` over the
    /// interval (exact arc for constant speeds). Non-finite speeds or a
    /// non-positive interval leave the pose unchanged and report standing still.
    pub fn update(&mut self, left_m_s: f64, right_m_s: f64, dt_s: f64) -> RobotState {
        if !(left_m_s.is_finite() && right_m_s.is_finite() && dt_s > 0.0 && dt_s.is_finite()) {
            self.state.v_m_s = 0.0;
            self.state.omega_rad_s = 0.0;
            return self.state;
        }
        let v = 0.5 * (left_m_s + right_m_s);
        let omega = (right_m_s - left_m_s) / self.wheel_base_m;
        let pose = &mut self.state.pose;
        let dtheta = omega * dt_s;
        // Along the chord of the arc: exact for a constant-curvature step.
        let (dx, dy) = if dtheta.abs() < 1e-9 {
            (v * dt_s, 0.0)
        } else {
            let r = v / omega;
            (r * dtheta.sin(), r * (1.0 - dtheta.cos()))
        };
        let (s, c) = pose.yaw_rad.sin_cos();
        pose.x_m += c * dx - s * dy;
        pose.y_m += s * dx + c * dy;
        pose.yaw_rad = wrap_angle(pose.yaw_rad + dtheta);
        self.state.v_m_s = v;
        self.state.omega_rad_s = omega;
        self.state
    }

    /// The state after the last update.
    pub fn state(&self) -> RobotState {
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn equal_wheels_drive_straight_ahead() {
        let mut odom = OdometryIntegrator::new(Pose2::new(1.0, 1.0, PI / 2.0), 0.3);
        for _ in 0..100 {
            odom.update(0.5, 0.5, 0.01);
        }
        let pose = odom.state().pose;
        assert!(
            (pose.x_m - 1.0).abs() < 1e-12 && (pose.y_m - 1.5).abs() < 1e-12,
            "{pose:?}"
        );
    }

    #[test]
    fn opposite_wheels_spin_on_the_spot() {
        let mut odom = OdometryIntegrator::new(Pose2::default(), 0.3);
        // omega = 2 * 0.15 / 0.3 = 1 rad/s for 1 s.
        for _ in 0..1000 {
            odom.update(-0.15, 0.15, 0.001);
        }
        let pose = odom.state().pose;
        assert!(
            (pose.yaw_rad - 1.0).abs() < 1e-9 && pose.x_m.abs() < 1e-12,
            "{pose:?}"
        );
    }

    #[test]
    fn a_nan_wheel_speed_leaves_the_pose_alone() {
        let mut odom = OdometryIntegrator::new(Pose2::default(), 0.3);
        let before = odom.state().pose;
        let state = odom.update(f64::NAN, 0.2, 0.01);
        assert_eq!(state.pose, before);
        assert_eq!(state.v_m_s, 0.0);
    }
}

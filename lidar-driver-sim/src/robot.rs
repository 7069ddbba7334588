//! The simulated differential-drive robot: wheel-speed and acceleration
//! limits, optional wheel slip, encoder noise, and exact arc integration.

use controller::geometry::{Pose2, RobotState, wrap_angle};
use controller::robot::RobotParams;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::scenario::RobotSpec;

/// A differential-drive robot with a circular footprint.
///
/// Each step the wheels move towards the commanded speeds by at most
/// `max_accel_m_s2 * dt`, a random fraction (up to `slip_max_fraction`) of
/// each wheel's speed is lost to slip, and the pose follows the arc that the
/// two ground speeds describe. The encoders report the wheels' own speeds,
/// which slip does not lower (so odometry overestimates the distance, as on
/// a real robot), plus Gaussian noise.
#[derive(Debug, Clone)]
pub struct DiffDrive {
    params: RobotParams,
    slip_max_fraction: f64,
    encoder_noise_std_m_s: f64,
    rng: ChaCha8Rng,
    /// True pose and the ground speeds of the last step.
    state: RobotState,
    /// Wheel speeds after acceleration limiting (left, right), m/s.
    wheels_m_s: [f64; 2],
    /// What the encoders report (left, right), m/s.
    measured_m_s: [f64; 2],
}

impl DiffDrive {
    /// The robot a validated scenario entry describes, at its start pose and
    /// at rest; `rng` draws slip and encoder noise.
    pub(crate) fn new(spec: &RobotSpec, rng: ChaCha8Rng) -> Self {
        let [x, y, yaw] = spec.start;
        Self {
            params: spec.params(),
            slip_max_fraction: spec.slip_max_fraction,
            encoder_noise_std_m_s: spec.encoder_noise_std_m_s,
            rng,
            state: RobotState {
                pose: Pose2::new(x, y, wrap_angle(yaw)),
                v_m_s: 0.0,
                omega_rad_s: 0.0,
            },
            wheels_m_s: [0.0; 2],
            measured_m_s: [0.0; 2],
        }
    }

    /// Footprint and drive limits.
    pub fn params(&self) -> &RobotParams {
        &self.params
    }

    /// True pose, and the forward speed (m/s) and turn rate (rad/s) over
    /// the last step.
    pub fn state(&self) -> RobotState {
        self.state
    }

    /// Wheel speeds the encoders report (left, right), m/s.
    pub fn measured_wheel_speeds_m_s(&self) -> [f64; 2] {
        self.measured_m_s
    }

    /// Advances the robot by `dt_s` with the commanded wheel speeds (m/s).
    /// Commands beyond the wheel-speed limit are clamped; a non-finite
    /// command stops that wheel.
    pub(crate) fn step(&mut self, left_m_s: f64, right_m_s: f64, dt_s: f64) {
        let max_speed = self.params.max_wheel_speed_m_s;
        let max_change = self.params.max_accel_m_s2 * dt_s;
        let mut ground_m_s = [0.0; 2];
        for (wheel, command) in [left_m_s, right_m_s].into_iter().enumerate() {
            let target = if command.is_finite() {
                command.clamp(-max_speed, max_speed)
            } else {
                0.0
            };
            let before = self.wheels_m_s[wheel];
            let after = before + (target - before).clamp(-max_change, max_change);
            self.wheels_m_s[wheel] = after;
            // The speed ramps linearly within the step: its mean over the
            // step is the mean of both ends.
            let slip = if self.slip_max_fraction > 0.0 {
                self.rng.random_range(0.0..self.slip_max_fraction)
            } else {
                0.0
            };
            ground_m_s[wheel] = 0.5 * (before + after) * (1.0 - slip);
            let noise: f64 = if self.encoder_noise_std_m_s > 0.0 {
                self.encoder_noise_std_m_s * self.rng.sample::<f64, _>(StandardNormal)
            } else {
                0.0
            };
            self.measured_m_s[wheel] = after + noise;
        }
        let v = 0.5 * (ground_m_s[0] + ground_m_s[1]);
        let omega = (ground_m_s[1] - ground_m_s[0]) / self.params.wheel_base_m;
        self.state.pose = integrate_arc(self.state.pose, v, omega, dt_s);
        self.state.v_m_s = v;
        self.state.omega_rad_s = omega;
    }
}

/// The pose after driving at constant `v` (m/s) and `omega` (rad/s) for
/// `dt_s`: exact on the arc, and on the straight line as its limit.
fn integrate_arc(pose: Pose2, v: f64, omega: f64, dt_s: f64) -> Pose2 {
    let turn = omega * dt_s;
    let (dx, dy) = if turn.abs() < 1e-9 {
        let (sin, cos) = (pose.yaw_rad + 0.5 * turn).sin_cos();
        (v * dt_s * cos, v * dt_s * sin)
    } else {
        let radius = v / omega;
        let (sin0, cos0) = pose.yaw_rad.sin_cos();
        let (sin1, cos1) = (pose.yaw_rad + turn).sin_cos();
        (radius * (sin1 - sin0), radius * (cos0 - cos1))
    };
    Pose2::new(
        pose.x_m + dx,
        pose.y_m + dy,
        wrap_angle(pose.yaw_rad + turn),
    )
}

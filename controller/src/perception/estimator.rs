//! Velocity estimators (ALGORITHM.md section 1.7): the paper's finite difference
//! (Eq. 3) and a constant-velocity Kalman filter, both on the stack.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Point2, Vector2, Vector4};

use super::{Estimator, TrackingConfig};

/// Standard deviation of a new track's unknown velocity, m/s: about the
/// fastest obstacle ALGORITHM.md 2b expects, so the filter trusts its first
/// measurements over the zero it starts from.
const INITIAL_SPEED_STD_M_S: f64 = 1.5;

/// Position and velocity of one track in the odometry frame.
#[derive(Debug, Clone, Copy)]
pub(super) enum Kinematics {
    /// Paper Eq. 3.
    FiniteDifference(FiniteDifference),
    /// Constant-velocity Kalman filter.
    Kalman(ConstantVelocityKalman),
}

impl Kinematics {
    /// A track first seen at `position`, standing still.
    pub(super) fn start(position: Point2<f64>, config: &TrackingConfig) -> Self {
        match config.estimator {
            Estimator::Fd => Self::FiniteDifference(FiniteDifference::start(position)),
            Estimator::Kf => Self::Kalman(ConstantVelocityKalman::start(position, config)),
        }
    }

    /// Moves the estimate `dt_s` ahead at the estimated velocity.
    pub(super) fn predict(&mut self, dt_s: f64, config: &TrackingConfig) {
        match self {
            Self::FiniteDifference(fd) => fd.predict(dt_s),
            Self::Kalman(kf) => kf.predict(dt_s, config),
        }
    }

    /// Takes in a measured centre at the time of the last prediction.
    pub(super) fn update(&mut self, measured: Point2<f64>, config: &TrackingConfig) {
        match self {
            Self::FiniteDifference(fd) => fd.update(measured),
            Self::Kalman(kf) => kf.update(measured, config),
        }
    }

    /// Estimated centre, m.
    pub(super) fn position(&self) -> Point2<f64> {
        match self {
            Self::FiniteDifference(fd) => fd.position,
            Self::Kalman(kf) => Point2::new(kf.state.x, kf.state.y),
        }
    }

    /// Estimated velocity, m/s.
    pub(super) fn velocity(&self) -> Vector2<f64> {
        match self {
            Self::FiniteDifference(fd) => fd.velocity,
            Self::Kalman(kf) => Vector2::new(kf.state.z, kf.state.w),
        }
    }
}

/// Velocity as the difference of the last two measured centres over the time
/// between them; between measurements the position coasts at that velocity.
#[derive(Debug, Clone, Copy)]
pub(super) struct FiniteDifference {
    position: Point2<f64>,
    velocity: Vector2<f64>,
    last_measured: Point2<f64>,
    since_measured_s: f64,
}

impl FiniteDifference {
    fn start(position: Point2<f64>) -> Self {
        Self {
            position,
            velocity: Vector2::zeros(),
            last_measured: position,
            since_measured_s: 0.0,
        }
    }

    fn predict(&mut self, dt_s: f64) {
        self.position += self.velocity * dt_s;
        self.since_measured_s += dt_s;
    }

    fn update(&mut self, measured: Point2<f64>) {
        if self.since_measured_s > 0.0 {
            self.velocity = (measured - self.last_measured) / self.since_measured_s;
        }
        self.position = measured;
        self.last_measured = measured;
        self.since_measured_s = 0.0;
    }
}

/// Kalman filter over the state (x, y, vx, vy) with white-noise acceleration.
#[derive(Debug, Clone, Copy)]
pub(super) struct ConstantVelocityKalman {
    state: Vector4<f64>,
    covariance: Matrix4<f64>,
}

impl ConstantVelocityKalman {
    fn start(position: Point2<f64>, config: &TrackingConfig) -> Self {
        let position_var = config.kf_measurement_std_m.powi(2);
        let velocity_var = INITIAL_SPEED_STD_M_S.powi(2);
        Self {
            state: Vector4::new(position.x, position.y, 0.0, 0.0),
            covariance: Matrix4::from_diagonal(&Vector4::new(
                position_var,
                position_var,
                velocity_var,
                velocity_var,
            )),
        }
    }

    fn predict(&mut self, dt_s: f64, config: &TrackingConfig) {
        let mut transition = Matrix4::identity();
        transition[(0, 2)] = dt_s;
        transition[(1, 3)] = dt_s;
        // Discretised white-noise acceleration, per axis [dt^4/4, dt^3/2; dt^3/2, dt^2].
        let q = config.kf_accel_std_m_s2.powi(2);
        let (pp, pv, vv) = (
            q * dt_s.powi(4) / 4.0,
            q * dt_s.powi(3) / 2.0,
            q * dt_s * dt_s,
        );
        #[rustfmt::skip]
        let noise = Matrix4::new(
            pp, 0.0, pv, 0.0,
            0.0, pp, 0.0, pv,
            pv, 0.0, vv, 0.0,
            0.0, pv, 0.0, vv,
        );
        self.state = transition * self.state;
        self.covariance = transition * self.covariance * transition.transpose() + noise;
    }

    fn update(&mut self, measured: Point2<f64>, config: &TrackingConfig) {
        #[rustfmt::skip]
        let observe = Matrix2x4::new(
            1.0, 0.0, 0.0, 0.0,
            0.0, 1.0, 0.0, 0.0,
        );
        let noise = Matrix2::identity() * config.kf_measurement_std_m.powi(2);
        let innovation = measured.coords - observe * self.state;
        let mut innovation_cov = observe * self.covariance * observe.transpose() + noise;
        // Positive definite while the measurement noise is positive (validated),
        // so this fails only on overflow; the prediction then stands.
        let Some(mut innovation_inv) = innovation_cov.try_inverse() else {
            return;
        };
        // A measurement far outside what the filter expected means the
        // obstacle manoeuvred (a walker turning back): forget what the
        // velocity was, so that the filter follows within a few scans
        // instead of lagging for a second.
        let nis = (innovation.transpose() * innovation_inv * innovation)[(0, 0)];
        if config.kf_maneuver_nis > 0.0 && nis > config.kf_maneuver_nis {
            let extra = config.kf_maneuver_speed_std_m_s.powi(2);
            self.covariance[(2, 2)] += extra;
            self.covariance[(3, 3)] += extra;
            innovation_cov = observe * self.covariance * observe.transpose() + noise;
            let Some(inverse) = innovation_cov.try_inverse() else {
                return;
            };
            innovation_inv = inverse;
        }
        let gain = self.covariance * observe.transpose() * innovation_inv;
        self.state += gain * innovation;
        // Joseph form: keeps the covariance symmetric and positive definite.
        let keep = Matrix4::identity() - gain * observe;
        self.covariance =
            keep * self.covariance * keep.transpose() + gain * noise * gain.transpose();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(estimator: Estimator) -> TrackingConfig {
        TrackingConfig {
            estimator,
            ..TrackingConfig::default()
        }
    }

    /// Feeds centres moving at `velocity` every 50 ms and returns the estimate.
    fn track(estimator: Estimator, velocity: Vector2<f64>, scans: usize) -> Kinematics {
        let config = config(estimator);
        let start = Point2::new(1.0, 2.0);
        let mut kinematics = Kinematics::start(start, &config);
        for k in 1..scans {
            kinematics.predict(0.05, &config);
            kinematics.update(start + velocity * (0.05 * k as f64), &config);
        }
        kinematics
    }

    #[test]
    fn a_new_track_stands_still() {
        for estimator in [Estimator::Fd, Estimator::Kf] {
            let k = Kinematics::start(Point2::new(1.0, 2.0), &config(estimator));
            assert_eq!(k.velocity(), Vector2::zeros());
            assert_eq!(k.position(), Point2::new(1.0, 2.0));
        }
    }

    #[test]
    fn the_finite_difference_is_exact_on_a_straight_line() {
        let v = Vector2::new(0.4, -0.3);
        let k = track(Estimator::Fd, v, 2);
        assert!((k.velocity() - v).norm() < 1e-12);
    }

    #[test]
    fn the_finite_difference_spans_a_missed_scan() {
        let config = config(Estimator::Fd);
        let mut k = Kinematics::start(Point2::origin(), &config);
        k.predict(0.05, &config);
        k.predict(0.05, &config);
        k.update(Point2::new(0.1, 0.0), &config);
        assert!((k.velocity() - Vector2::new(1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn the_kalman_filter_converges_on_a_straight_line() {
        let v = Vector2::new(0.4, -0.3);
        let k = track(Estimator::Kf, v, 20);
        assert!(
            (k.velocity() - v).norm() < 0.01 * v.norm(),
            "{:?}",
            k.velocity()
        );
    }

    #[test]
    fn a_missed_scan_coasts_at_the_estimated_velocity() {
        for estimator in [Estimator::Fd, Estimator::Kf] {
            let v = Vector2::new(0.4, -0.3);
            let mut k = track(estimator, v, 20);
            let before = k.position();
            k.predict(0.05, &config(estimator));
            assert!((k.position() - (before + k.velocity() * 0.05)).norm() < 1e-12);
        }
    }
}

//! The last few odometry samples, to know where the robot was when a scan
//! was taken (it moved since: at 1 m/s, 10 ms are 1 cm).

use controller::geometry::{Pose2, RobotState, wrap_angle};
use ipc_types::Odometry;

/// Samples kept (at 100 Hz, 320 ms).
const CAPACITY: usize = 32;

/// A ring of recent odometry samples, in time order.
#[derive(Debug, Clone)]
pub struct OdometryHistory {
    samples: [Odometry; CAPACITY],
    len: usize,
    /// Index of the oldest sample.
    start: usize,
}

impl Default for OdometryHistory {
    fn default() -> Self {
        Self {
            samples: [Odometry::default(); CAPACITY],
            len: 0,
            start: 0,
        }
    }
}

impl OdometryHistory {
    /// Adds a sample; one not newer than the newest is ignored (a replayed
    /// or reordered message), as is one with non-finite fields.
    pub fn push(&mut self, sample: &Odometry) {
        let finite = [
            sample.x_m,
            sample.y_m,
            sample.yaw_rad,
            sample.v_m_s,
            sample.omega_rad_s,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite || self.newest().is_some_and(|n| sample.stamp_ns <= n.stamp_ns) {
            return;
        }
        if self.len == CAPACITY {
            self.start = (self.start + 1) % CAPACITY;
            self.len -= 1;
        }
        self.samples[(self.start + self.len) % CAPACITY] = *sample;
        self.len += 1;
    }

    /// Forgets every sample (after odometry jumped).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    fn get(&self, i: usize) -> &Odometry {
        &self.samples[(self.start + i) % CAPACITY]
    }

    /// The newest sample.
    pub fn newest(&self) -> Option<&Odometry> {
        (self.len > 0).then(|| self.get(self.len - 1))
    }

    /// The robot state at `time_ns`: interpolated between the samples
    /// around it, or extrapolated from the newest by at most `max_gap_ns`.
    /// `None` when no sample is that close (stale odometry).
    pub fn state_at(&self, time_ns: u64, max_gap_ns: u64) -> Option<RobotState> {
        let newest = *self.newest()?;
        if time_ns >= newest.stamp_ns {
            let dt = time_ns - newest.stamp_ns;
            return (dt <= max_gap_ns).then(|| extrapolate(&newest, dt as f64 * 1e-9));
        }
        // The last sample at or before `time_ns`, and the one after.
        let after = (0..self.len).find(|&i| self.get(i).stamp_ns > time_ns)?;
        if after == 0 {
            let oldest = self.get(0);
            let early = oldest.stamp_ns - time_ns;
            return (early <= max_gap_ns).then(|| state_of(oldest));
        }
        let (a, b) = (self.get(after - 1), self.get(after));
        let f = (time_ns - a.stamp_ns) as f64 / (b.stamp_ns - a.stamp_ns) as f64;
        let lerp = |x: f64, y: f64| x + (y - x) * f;
        Some(RobotState {
            pose: Pose2::new(
                lerp(a.x_m, b.x_m),
                lerp(a.y_m, b.y_m),
                wrap_angle(a.yaw_rad + wrap_angle(b.yaw_rad - a.yaw_rad) * f),
            ),
            v_m_s: lerp(a.v_m_s, b.v_m_s),
            omega_rad_s: lerp(a.omega_rad_s, b.omega_rad_s),
        })
    }
}

fn state_of(o: &Odometry) -> RobotState {
    RobotState {
        pose: Pose2::new(o.x_m, o.y_m, o.yaw_rad),
        v_m_s: o.v_m_s,
        omega_rad_s: o.omega_rad_s,
    }
}

fn extrapolate(o: &Odometry, dt_s: f64) -> RobotState {
    let mut state = state_of(o);
    let yaw = o.yaw_rad + 0.5 * o.omega_rad_s * dt_s;
    state.pose.x_m += o.v_m_s * dt_s * yaw.cos();
    state.pose.y_m += o.v_m_s * dt_s * yaw.sin();
    state.pose.yaw_rad = wrap_angle(o.yaw_rad + o.omega_rad_s * dt_s);
    state
}

#[cfg(test)]
mod tests {
    use super::*;

    fn odom(stamp_ns: u64, x: f64) -> Odometry {
        Odometry {
            stamp_ns,
            x_m: x,
            v_m_s: 1.0,
            ..Odometry::default()
        }
    }

    #[test]
    fn a_scan_between_two_samples_gets_the_interpolated_pose() {
        let mut h = OdometryHistory::default();
        h.push(&odom(1_000, 1.0));
        h.push(&odom(2_000, 2.0));
        let s = h.state_at(1_250, 10).unwrap();
        assert!((s.pose.x_m - 1.25).abs() < 1e-12);
    }

    #[test]
    fn a_scan_after_the_newest_sample_is_extrapolated_within_the_gap_only() {
        let mut h = OdometryHistory::default();
        h.push(&odom(1_000_000_000, 0.0));
        let s = h.state_at(1_010_000_000, 20_000_000).unwrap();
        assert!((s.pose.x_m - 0.01).abs() < 1e-9);
        assert!(h.state_at(1_100_000_000, 20_000_000).is_none());
    }

    #[test]
    fn old_or_non_finite_samples_are_ignored() {
        let mut h = OdometryHistory::default();
        h.push(&odom(2_000, 2.0));
        h.push(&odom(1_000, 1.0));
        let mut bad = odom(3_000, f64::NAN);
        h.push(&bad);
        bad.x_m = 3.0;
        h.push(&bad);
        assert_eq!(h.newest().unwrap().x_m, 3.0);
    }

    #[test]
    fn the_ring_keeps_the_newest_samples() {
        let mut h = OdometryHistory::default();
        for k in 0..100u64 {
            h.push(&odom(1_000 + k, k as f64));
        }
        assert_eq!(h.newest().unwrap().x_m, 99.0);
        assert!(h.state_at(1_000, 5).is_none());
        assert!(h.state_at(1_090, 0).is_some());
    }
}

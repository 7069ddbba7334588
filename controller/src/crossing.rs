//! The crossing check (beyond the paper): before the robot commits to a
//! speed along its chosen direction, it looks a few seconds ahead and keeps
//! to the fastest speed that does not meet any tracked obstacle's predicted
//! path, so it waits outside a walker's lane instead of stopping in it.
//!
//! The paper's controller reacts to the major obstacle's distance and
//! closing speed now; the safety supervisor guarantees a stop before any
//! obstacle can reach the robot. Neither asks *where* the robot will stand
//! when it stops, and in traffic that is most often inside the lane of the
//! obstacle it stopped for (SPEC.md 2b: "obstacles reverse without
//! warning"). This check is a velocity obstacle along the path: candidate
//! speeds from 0 to the allowed maximum are rolled out with the robot's
//! acceleration limit, obstacles at constant velocity, and the fastest
//! candidate that keeps `min_clearance_m` over `horizon_s` wins. When even
//! standing still is not clear (an obstacle walks at the robot), the
//! candidate with the most clearance is taken, which may mean moving on.

use ipc_types::Track;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::config::{InvalidValue, check_positive, check_range};
use crate::geometry::RobotState;
use crate::robot::RobotParams;

/// Section `[crossing]` of the controller configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrossingConfig {
    /// Whether the check applies; `false` leaves the speed to the fuzzy
    /// controller and the supervisor, as SPEC.md has it.
    pub enabled: bool,
    /// How far ahead the paths are rolled out, s.
    pub horizon_s: f64,
    /// Time step of the roll-out, s.
    pub step_s: f64,
    /// Clearance (surface to surface) a candidate must keep, m.
    pub min_clearance_m: f64,
    /// Number of candidate speeds above 0.
    pub speed_steps: u32,
}

impl Default for CrossingConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            horizon_s: 3.0,
            step_s: 0.1,
            min_clearance_m: 0.1,
            speed_steps: 10,
        }
    }
}

impl CrossingConfig {
    /// Checks every field; `prefix` is the keys' dotted path.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "horizon_s", self.horizon_s, 30.0)?;
        check_range(prefix, "step_s", self.step_s, 0.01, self.horizon_s)?;
        check_range(prefix, "min_clearance_m", self.min_clearance_m, 0.0, 5.0)?;
        check_range(prefix, "speed_steps", self.speed_steps, 1, 100)
    }
}

/// Rolls out candidate speeds against the tracks' predicted paths.
#[derive(Debug, Clone)]
pub struct CrossingCheck {
    config: CrossingConfig,
    robot_radius_m: f64,
    accel_m_s2: f64,
}

impl CrossingCheck {
    /// A check for `robot`.
    pub fn new(config: CrossingConfig, robot: &RobotParams) -> Self {
        Self {
            config,
            robot_radius_m: robot.radius_m,
            accel_m_s2: robot.max_accel_m_s2,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &CrossingConfig {
        &self.config
    }

    /// The speed to drive at along the unit vector `direction`, at most
    /// `v_max_m_s`, given the robot now and the tracks (odometry frame).
    /// Returns `v_max_m_s` unchanged when the check is off.
    pub fn speed(
        &self,
        robot: &RobotState,
        direction: Vector2<f64>,
        v_max_m_s: f64,
        tracks: &[Track],
    ) -> f64 {
        if !self.config.enabled || !(v_max_m_s > 0.0) {
            return v_max_m_s.max(0.0);
        }
        let steps = self.config.speed_steps;
        let mut best = (f64::NEG_INFINITY, 0.0);
        for k in (0..=steps).rev() {
            let v = v_max_m_s * f64::from(k) / f64::from(steps);
            let clearance = self.min_clearance(robot, direction, v, tracks);
            if clearance >= self.config.min_clearance_m {
                return v;
            }
            if clearance > best.0 {
                best = (clearance, v);
            }
        }
        best.1
    }

    /// Smallest clearance to any track over the horizon when the robot
    /// changes to `v_target_m_s` along `direction` as fast as it can, m.
    fn min_clearance(
        &self,
        robot: &RobotState,
        direction: Vector2<f64>,
        v_target_m_s: f64,
        tracks: &[Track],
    ) -> f64 {
        let dt = self.config.step_s;
        let steps = (self.config.horizon_s / dt).ceil() as usize;
        let start = robot.pose.position();
        let mut min_clearance = f64::INFINITY;
        for track in tracks {
            let center = Point2::new(track.x_m, track.y_m);
            let velocity = Vector2::new(track.vx_m_s, track.vy_m_s);
            let reach = self.robot_radius_m + track.radius_m;
            // Far enough that neither can close the gap within the horizon.
            let closing_bound =
                (v_target_m_s.max(robot.v_m_s) + velocity.norm()) * self.config.horizon_s;
            if (center - start).norm() - reach > closing_bound + self.config.min_clearance_m {
                continue;
            }
            let mut s = 0.0;
            let mut v = robot.v_m_s.max(0.0);
            for step in 0..=steps {
                let t = step as f64 * dt;
                let gap = (start + direction * s - (center + velocity * t)).norm() - reach;
                min_clearance = min_clearance.min(gap);
                let dv = (v_target_m_s - v).clamp(-self.accel_m_s2 * dt, self.accel_m_s2 * dt);
                s += (v + 0.5 * dv) * dt;
                v += dv;
            }
        }
        min_clearance
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;

    fn track(x: f64, y: f64, vx: f64, vy: f64) -> Track {
        Track {
            x_m: x,
            y_m: y,
            vx_m_s: vx,
            vy_m_s: vy,
            radius_m: 0.25,
            ..Track::default()
        }
    }

    fn check() -> CrossingCheck {
        CrossingCheck::new(CrossingConfig::default(), &RobotParams::default())
    }

    fn robot(v: f64) -> RobotState {
        RobotState {
            pose: Pose2::default(),
            v_m_s: v,
            omega_rad_s: 0.0,
        }
    }

    #[test]
    fn a_clear_road_keeps_the_full_speed() {
        let v = check().speed(&robot(0.5), Vector2::x(), 0.7, &[track(0.0, 3.0, 0.5, 0.0)]);
        assert_eq!(v, 0.7);
    }

    #[test]
    fn a_walker_about_to_cross_ahead_makes_the_robot_wait_before_its_lane() {
        // Crossing 1.5 m ahead from the right at 0.5 m/s: at full speed the
        // robot would meet it; standing still it would not.
        let walker = track(1.5, -1.5, 0.0, 0.5);
        let v = check().speed(&robot(0.0), Vector2::x(), 0.7, &[walker]);
        assert!(v < 0.7, "{v}");
        let clearance = check().min_clearance(&robot(0.0), Vector2::x(), v, &[walker]);
        assert!(clearance >= 0.1, "{clearance}");
    }

    #[test]
    fn a_walker_coming_at_a_standing_robot_makes_it_move_away() {
        // From behind, straight at the robot: standing still is not clear.
        let walker = track(-1.0, 0.0, 0.8, 0.0);
        let v = check().speed(&robot(0.0), Vector2::x(), 0.7, &[walker]);
        assert!(v > 0.0, "{v}");
    }

    #[test]
    fn the_check_switched_off_passes_the_speed_through() {
        let mut config = CrossingConfig::default();
        config.enabled = false;
        let check = CrossingCheck::new(config, &RobotParams::default());
        let v = check.speed(&robot(0.0), Vector2::x(), 0.4, &[track(0.5, 0.0, 0.0, 0.0)]);
        assert_eq!(v, 0.4);
    }
}

//! The safety supervisor (SPEC.md section 2b, beyond the paper): a speed cap
//! from which the robot can still stop before any tracked obstacle reaches it.
//!
//! For every track, the largest speed `v` with
//! `clearance > v*t_r + v^2/(2*a_brake) + v_obs*(t_r + v/a_brake)`,
//! where `t_r` is the reaction time, `a_brake` the braking deceleration and
//! `v_obs` the speed the obstacle could have towards the robot. The fuzzy
//! speed then passes through `min(v_fuzzy, v_cap)`.

use ipc_types::{Track, TrackedObstacles};
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::config::{InvalidValue, check_positive, check_range};
use crate::robot::RobotParams;

/// The speed a supervisor assumes for a moving obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObstacleSpeed {
    /// `v_obs_max_m_s` for every moving track (SPEC.md section 2b).
    WorstCase,
    /// The track's estimated speed plus `speed_margin_m_s`, at most `v_obs_max_m_s`.
    Estimated,
}

/// Section `[supervisor]` of the controller configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Whether the cap applies; `false` runs the paper as published.
    pub enabled: bool,
    /// Reaction time `t_r`: one control period plus actuation latency, s.
    pub reaction_time_s: f64,
    /// Braking deceleration `a_brake`, m/s^2; 0 takes the robot's `max_accel_m_s2`.
    pub brake_decel_m_s2: f64,
    /// Speed a moving obstacle may have towards the robot, worst case, m/s.
    pub v_obs_max_m_s: f64,
    /// How fast a classified moving obstacle may come at the robot: the
    /// worst case `v_obs_max_m_s` (SPEC.md), or its estimated speed plus
    /// `speed_margin_m_s` (never more than the worst case). Either way a
    /// track may turn: the bound is on its speed in any direction.
    pub obstacle_speed: ObstacleSpeed,
    /// Margin over the estimated speed for `obstacle_speed = "estimated"`, m/s.
    pub speed_margin_m_s: f64,
    /// Whether tracks not yet classified (not yet seen whole for a motion
    /// window) count as moving; `false` trusts the classification at once.
    pub unclassified_as_moving: bool,
    /// Clearance kept even when stopped, m.
    pub standoff_m: f64,
    /// When more than this share of a scan's beams read closer than the
    /// sensor can measure, something covers the sensor and the robot holds.
    pub max_near_fraction: f64,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            reaction_time_s: 0.1,
            brake_decel_m_s2: 0.0,
            v_obs_max_m_s: 1.5,
            obstacle_speed: ObstacleSpeed::WorstCase,
            speed_margin_m_s: 0.5,
            unclassified_as_moving: true,
            standoff_m: 0.0,
            max_near_fraction: 0.25,
        }
    }
}

impl SupervisorConfig {
    /// Checks every field; `prefix` is the keys' dotted path.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "reaction_time_s", self.reaction_time_s, 5.0)?;
        check_range(prefix, "brake_decel_m_s2", self.brake_decel_m_s2, 0.0, 50.0)?;
        check_range(prefix, "v_obs_max_m_s", self.v_obs_max_m_s, 0.0, 20.0)?;
        check_range(prefix, "speed_margin_m_s", self.speed_margin_m_s, 0.0, 20.0)?;
        check_range(prefix, "standoff_m", self.standoff_m, 0.0, 5.0)?;
        check_range(
            prefix,
            "max_near_fraction",
            self.max_near_fraction,
            0.0,
            1.0,
        )
    }
}

/// Computes the speed cap from the tracks.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    robot_radius_m: f64,
    brake_decel_m_s2: f64,
}

impl Supervisor {
    /// A supervisor for `robot`.
    pub fn new(config: SupervisorConfig, robot: &RobotParams) -> Self {
        let brake_decel_m_s2 = if config.brake_decel_m_s2 > 0.0 {
            config.brake_decel_m_s2
        } else {
            robot.max_accel_m_s2
        };
        Self {
            config,
            robot_radius_m: robot.radius_m,
            brake_decel_m_s2,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &SupervisorConfig {
        &self.config
    }

    /// Whether so many beams read too near that the sensor must be covered
    /// (see [`SupervisorConfig::max_near_fraction`]). This holds even with
    /// the cap switched off: it is perception failing, not a speed choice.
    pub fn sensor_blocked(&self, perception: &TrackedObstacles) -> bool {
        let beams = perception.free_space.beam_count.max(1);
        f64::from(perception.near_beams) > self.config.max_near_fraction * f64::from(beams)
    }

    /// The speed cap, m/s: infinite when the supervisor is off or nothing is
    /// tracked, 0 when an obstacle is already too close.
    pub fn speed_cap(&self, robot_position: Point2<f64>, tracks: &[Track]) -> f64 {
        if !self.config.enabled {
            return f64::INFINITY;
        }
        tracks
            .iter()
            .map(|track| {
                let center = Point2::new(track.x_m, track.y_m);
                let clearance = (center - robot_position).norm()
                    - self.robot_radius_m
                    - track.radius_m
                    - self.config.standoff_m;
                let unproven = self.config.unclassified_as_moving && !track.is_classified();
                let v_obs = if unproven {
                    self.config.v_obs_max_m_s
                } else if track.is_moving() {
                    self.moving_speed(track)
                } else {
                    0.0
                };
                self.cap_for(clearance, v_obs)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The speed a classified moving track may come at the robot with, m/s.
    fn moving_speed(&self, track: &Track) -> f64 {
        match self.config.obstacle_speed {
            ObstacleSpeed::WorstCase => self.config.v_obs_max_m_s,
            ObstacleSpeed::Estimated => {
                let estimated = track.vx_m_s.hypot(track.vy_m_s);
                (estimated + self.config.speed_margin_m_s).min(self.config.v_obs_max_m_s)
            }
        }
    }

    /// The largest `v >= 0` with `clearance > v*t + v^2/(2a) + v_obs*(t + v/a)`.
    ///
    /// The boundary is the positive root of
    /// `v^2/(2a) + (t + v_obs/a)*v + (v_obs*t - clearance) = 0`.
    pub fn cap_for(&self, clearance_m: f64, v_obs_m_s: f64) -> f64 {
        let t = self.config.reaction_time_s;
        let a = self.brake_decel_m_s2;
        let slack = clearance_m - v_obs_m_s * t;
        // NaN clearance counts as none.
        if slack.is_nan() || slack <= 0.0 {
            return 0.0;
        }
        let b = t + v_obs_m_s / a;
        a * (-b + (b * b + 2.0 * slack / a).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn supervisor() -> Supervisor {
        Supervisor::new(SupervisorConfig::default(), &RobotParams::default())
    }

    #[test]
    fn the_cap_stops_exactly_at_the_clearance() {
        let s = supervisor();
        let v = s.cap_for(1.2, 1.5);
        let (t, a) = (0.1, 1.0);
        let needed = v * t + v * v / (2.0 * a) + 1.5 * (t + v / a);
        assert!((needed - 1.2).abs() < 1e-12, "{needed}");
    }

    #[test]
    fn an_obstacle_inside_the_reaction_distance_gives_zero() {
        assert_eq!(supervisor().cap_for(0.1, 1.5), 0.0);
        assert_eq!(supervisor().cap_for(-0.3, 0.0), 0.0);
        assert_eq!(supervisor().cap_for(f64::NAN, 0.0), 0.0);
    }
}

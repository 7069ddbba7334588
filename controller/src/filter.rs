//! Collision-monitor mode (`controller.mode = "filter"`, beyond the paper):
//! another planner (Nav2, a joystick) sends the velocity, and the
//! controller passes it on limited by the fuzzy speed law and the safety
//! supervisor, as Nav2's Collision Monitor does with its zones.
//!
//! The limiting step is [`limit_request`], a pure function: the request is
//! scaled down as a whole, by one factor in `[0, 1]` for both its forward
//! speed and its yaw rate, so the robot keeps the planner's arc, is never
//! faster than asked and never turns the other way. The factor is the
//! smallest of: the fuzzy law's speed (with the supervisor's straight-line
//! cap) over the asked forward speed, and the largest wheel speed over the
//! fastest wheel. [`crate::velocity::VelocityController::filter_step`] then
//! applies the supervisor's check of the arc itself, again as one factor.
//!
//! The fuzzy law limits the speed in either direction (a reverse request is
//! no faster than a forward one would be); a turn on the spot is limited by
//! the wheels and the supervisor only, as a round footprint turning in
//! place sweeps nothing new. A request older than
//! [`FilterConfig::input_timeout_ms`], or none yet, is a stop.

use serde::{Deserialize, Serialize};

use crate::config::{InvalidValue, check_range};
use crate::robot::RobotParams;

/// What the fuzzy controller does: follow the route, or limit an outside
/// planner's commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerMode {
    /// Follow `path` (ALGORITHM.md sections 2, 2b and 3).
    #[default]
    Route,
    /// Pass another planner's velocity on, limited (this module).
    Filter,
}

/// Section `[controller.filter]`: the collision-monitor mode's settings.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterConfig {
    /// A request older than this is stale and the robot stops, ms (Nav2's
    /// planners send at 10-20 Hz; a joystick at 20-50 Hz).
    pub input_timeout_ms: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            input_timeout_ms: 250.0,
        }
    }
}

/// Smallest and largest [`FilterConfig::input_timeout_ms`], ms: below one
/// scan period of a 50 Hz planner the robot would stutter, above 2 s it
/// would follow a dead planner for too long.
pub const INPUT_TIMEOUT_RANGE_MS: (f64, f64) = (20.0, 2000.0);

impl FilterConfig {
    /// Checks the keys; `prefix` is the keys' dotted path
    /// (`controller.filter.`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        let (low, high) = INPUT_TIMEOUT_RANGE_MS;
        check_range(prefix, "input_timeout_ms", self.input_timeout_ms, low, high)
    }

    /// The timeout, ns.
    pub fn input_timeout_ns(&self) -> u64 {
        (self.input_timeout_ms * 1e6) as u64
    }
}

/// A planar motion: forward speed and yaw rate (REP-103 body frame).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Motion {
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Yaw rate, rad/s, counter-clockwise positive.
    pub omega_rad_s: f64,
}

impl Motion {
    /// The wheel speeds of this motion, m/s (left, right), for wheels
    /// `wheel_base_m` apart.
    pub fn wheels(&self, wheel_base_m: f64) -> (f64, f64) {
        let half = 0.5 * wheel_base_m * self.omega_rad_s;
        (self.v_m_s - half, self.v_m_s + half)
    }

    /// This motion scaled by `factor`.
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            v_m_s: self.v_m_s * factor,
            omega_rad_s: self.omega_rad_s * factor,
        }
    }
}

/// The request received at `received_ns`, if it is not older than
/// `timeout_ns` at `now_ns` (a request stamped after `now_ns` counts as
/// fresh: it arrived while this cycle began).
pub fn fresh_request(
    request: Option<(Motion, u64)>,
    now_ns: u64,
    timeout_ns: u64,
) -> Option<Motion> {
    let (motion, received_ns) = request?;
    (now_ns.saturating_sub(received_ns) <= timeout_ns).then_some(motion)
}

/// The request limited to `v_allowed_m_s` (the fuzzy law's speed, capped
/// by the supervisor, in either direction) and to the robot's largest
/// wheel speed, as one factor in `[0, 1]` on the whole motion; `None` for a
/// request that is not finite (a stop). See the module's documentation.
pub fn limit_request(request: Motion, v_allowed_m_s: f64, robot: &RobotParams) -> Option<Motion> {
    if !request.v_m_s.is_finite() || !request.omega_rad_s.is_finite() {
        return None;
    }
    let v_allowed = if v_allowed_m_s.is_nan() {
        0.0
    } else {
        v_allowed_m_s.max(0.0)
    };
    let speed = request.v_m_s.abs();
    let by_law = if speed > v_allowed {
        v_allowed / speed
    } else {
        1.0
    };
    let (left, right) = request.wheels(robot.wheel_base_m);
    let fastest = left.abs().max(right.abs());
    let by_wheels = if fastest > robot.max_wheel_speed_m_s {
        robot.max_wheel_speed_m_s / fastest
    } else {
        1.0
    };
    Some(request.scaled(by_law.min(by_wheels).clamp(0.0, 1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> RobotParams {
        RobotParams::default()
    }

    fn motion(v_m_s: f64, omega_rad_s: f64) -> Motion {
        Motion { v_m_s, omega_rad_s }
    }

    #[test]
    fn a_request_slower_than_the_law_passes_unchanged() {
        let request = motion(0.3, 0.2);
        assert_eq!(limit_request(request, 0.7, &robot()), Some(request));
    }

    #[test]
    fn a_request_faster_than_the_law_is_slowed_keeping_its_arc() {
        let out = limit_request(motion(0.6, 0.4), 0.3, &robot()).expect("finite");
        assert!((out.v_m_s - 0.3).abs() < 1e-12, "{out:?}");
        assert!((out.omega_rad_s - 0.2).abs() < 1e-12, "{out:?}");
    }

    #[test]
    fn a_fuzzy_stop_stops_the_robot_and_its_turn() {
        assert_eq!(
            limit_request(motion(0.5, -0.3), 0.0, &robot()),
            Some(motion(0.0, -0.0))
        );
    }

    #[test]
    fn reverse_is_limited_like_forward() {
        let out = limit_request(motion(-0.5, 0.0), 0.2, &robot()).expect("finite");
        assert!((out.v_m_s + 0.2).abs() < 1e-12, "{out:?}");
    }

    #[test]
    fn a_turn_on_the_spot_is_limited_by_the_wheels_only() {
        let robot = robot();
        // 10 rad/s on a 0.3 m base is 1.5 m/s at each wheel; the limit is 1.
        let out = limit_request(motion(0.0, 10.0), 0.0, &robot).expect("finite");
        let (left, right) = out.wheels(robot.wheel_base_m);
        assert!((right - 1.0).abs() < 1e-12 && (left + 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_request_that_is_not_finite_is_a_stop() {
        assert_eq!(limit_request(motion(f64::NAN, 0.0), 0.5, &robot()), None);
        assert_eq!(
            limit_request(motion(0.2, f64::INFINITY), 0.5, &robot()),
            None
        );
        // A law that is not a number allows nothing.
        assert_eq!(
            limit_request(motion(0.2, 0.1), f64::NAN, &robot()),
            Some(motion(0.0, 0.0))
        );
    }

    #[test]
    fn the_output_is_never_faster_nor_turning_the_other_way() {
        let robot = robot();
        let speeds = [-1.5, -0.7, -0.1, 0.0, 0.05, 0.4, 0.9, 2.0];
        let rates = [-4.0, -1.0, 0.0, 0.3, 2.5, 12.0];
        let laws = [0.0, 0.1, 0.35, 0.7, 5.0, f64::INFINITY];
        for v in speeds {
            for omega in rates {
                for law in laws {
                    let out = limit_request(motion(v, omega), law, &robot).expect("finite");
                    assert!(out.v_m_s.abs() <= v.abs() + 1e-12, "{v} {omega} {law}");
                    assert!(out.omega_rad_s.abs() <= omega.abs() + 1e-12);
                    assert!(out.v_m_s * v >= 0.0 && out.omega_rad_s * omega >= 0.0);
                    assert!(out.v_m_s.abs() <= law + 1e-12 || v == 0.0);
                    let (left, right) = out.wheels(robot.wheel_base_m);
                    assert!(left.abs().max(right.abs()) <= robot.max_wheel_speed_m_s + 1e-12);
                }
            }
        }
    }

    #[test]
    fn a_request_older_than_the_timeout_is_stale() {
        let request = Some((motion(0.5, 0.0), 1_000));
        assert_eq!(
            fresh_request(request, 1_000 + 250, 250),
            Some(motion(0.5, 0.0))
        );
        assert_eq!(fresh_request(request, 1_000 + 251, 250), None);
        assert_eq!(fresh_request(request, 500, 250), Some(motion(0.5, 0.0)));
        assert_eq!(fresh_request(None, 0, 250), None);
    }

    #[test]
    fn the_timeout_outside_its_range_names_the_key() {
        let config = FilterConfig {
            input_timeout_ms: 5.0,
        };
        let err = config
            .validate("controller.filter.")
            .expect_err("too short");
        assert!(
            err.to_string()
                .contains("controller.filter.input_timeout_ms"),
            "{err}"
        );
    }
}

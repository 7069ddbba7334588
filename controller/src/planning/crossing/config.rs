//! Section `[crossing]`: the planner's horizon, clearances, speeds and
//! detour settings, validated.

use serde::{Deserialize, Serialize};

use crate::config::{InvalidValue, check_positive, check_range};
use crate::planning::route::RouteParams;

use super::{MAX_HEADINGS, MAX_STEPS};

/// Section `[crossing]` of the controller configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrossingConfig {
    /// Whether the planner runs; `false` leaves direction and speed to the
    /// local target, the fuzzy controller and the supervisor, as ALGORITHM.md has it.
    pub enabled: bool,
    /// How far ahead the candidates are rolled out, s.
    pub horizon_s: f64,
    /// Time step of the roll-out, s.
    pub step_s: f64,
    /// Clearance (surface to surface) a clear candidate keeps, m.
    pub min_clearance_m: f64,
    /// Growth of the predicted obstacles' discs per second of look-ahead, m/s.
    pub clearance_growth_m_s: f64,
    /// Candidate speeds per heading above 0: equal steps up to the top
    /// fuzzy speed, besides the fuzzy speed itself.
    pub speed_steps: u32,
    /// Headings fanned out on either side of the local target's bearing.
    pub headings: u32,
    /// Angle between fanned-out headings, degrees.
    pub heading_step_deg: f64,
    /// Speed of the backing-off candidate, m/s; 0 never backs off.
    pub reverse_speed_m_s: f64,
    /// How long the place where a candidate stops must stay clear after the
    /// horizon, s.
    pub wait_horizon_s: f64,
    /// Cost of heading away from the local target, in metres of progress per radian.
    pub turn_cost_m_per_rad: f64,
    /// Whether the robot detours round the ends of lanes it would otherwise
    /// cross (see [`crate::planning::route`]).
    pub detours: bool,
    /// Price of crossing a lane when routes are compared, m of route.
    pub detour_crossing_cost_m: f64,
    /// A new detour must beat the route in use by this much, m.
    pub detour_hysteresis_m: f64,
    /// Time between pricings of the routes, s.
    pub detour_period_s: f64,
    /// Room kept beyond a lane's end when going round it, on top of both
    /// radii, m.
    pub detour_clearance_m: f64,
    /// A via point counts as reached within this distance, m.
    pub detour_reached_m: f64,
    /// Whether a candidate that would meet an obstacle while moving may
    /// still be taken as far as it can stop short of it, to wait there.
    pub stop_short: bool,
    /// Price of a plan in which a walker is predicted to walk into the
    /// standing robot (not its fault, but the sensor is blinded and it is
    /// no way to cross), in metres of progress.
    pub passive_contact_cost_m: f64,
    /// Price of a plan that waits inside a known lane (a walker will come
    /// back along it), in metres of progress.
    pub lane_wait_cost_m: f64,
    /// Bonus for keeping the last cycle's heading (or standing still), in
    /// metres of progress; changing between forward and backing off costs
    /// as much. Keeps the choice from flickering as the predictions move.
    pub commitment_m: f64,
    /// A static track (classified, never moved) wider than this radius is
    /// left to its scan points; a narrower one, which may be a person who
    /// has stood since first seen, keeps a mover's disc, m.
    pub static_track_radius_m: f64,
}

impl Default for CrossingConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            horizon_s: 3.0,
            step_s: 0.2,
            min_clearance_m: 0.1,
            clearance_growth_m_s: 0.1,
            speed_steps: 2,
            headings: 4,
            heading_step_deg: 30.0,
            reverse_speed_m_s: 0.3,
            wait_horizon_s: 6.0,
            turn_cost_m_per_rad: 0.3,
            commitment_m: 0.3,
            detours: true,
            detour_crossing_cost_m: 1.5,
            detour_hysteresis_m: 0.5,
            detour_period_s: 0.5,
            detour_clearance_m: 0.2,
            detour_reached_m: 0.4,
            stop_short: true,
            passive_contact_cost_m: 1.5,
            lane_wait_cost_m: 0.5,
            static_track_radius_m: 0.42,
        }
    }
}

impl CrossingConfig {
    /// The detour planner's parameters for a robot of `robot_radius_m`.
    pub fn route_params(&self, robot_radius_m: f64) -> RouteParams {
        RouteParams {
            enabled: self.enabled && self.detours,
            crossing_cost_m: self.detour_crossing_cost_m,
            hysteresis_m: self.detour_hysteresis_m,
            replan_period_s: self.detour_period_s,
            clearance_m: self.detour_clearance_m,
            reached_m: self.detour_reached_m,
            robot_radius_m,
        }
    }

    /// Checks every field; `prefix` is the keys' dotted path.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "horizon_s", self.horizon_s, 12.0)?;
        check_range(
            prefix,
            "step_s",
            self.step_s,
            self.horizon_s / MAX_STEPS as f64,
            self.horizon_s,
        )?;
        check_range(prefix, "min_clearance_m", self.min_clearance_m, 0.0, 5.0)?;
        check_range(
            prefix,
            "clearance_growth_m_s",
            self.clearance_growth_m_s,
            0.0,
            5.0,
        )?;
        check_range(prefix, "speed_steps", self.speed_steps, 1, 20)?;
        check_range(prefix, "headings", self.headings, 0, MAX_HEADINGS)?;
        check_range(
            prefix,
            "heading_step_deg",
            self.heading_step_deg,
            1.0,
            180.0,
        )?;
        check_range(
            prefix,
            "reverse_speed_m_s",
            self.reverse_speed_m_s,
            0.0,
            5.0,
        )?;
        check_range(prefix, "wait_horizon_s", self.wait_horizon_s, 0.0, 60.0)?;
        check_range(
            prefix,
            "turn_cost_m_per_rad",
            self.turn_cost_m_per_rad,
            0.0,
            10.0,
        )?;
        check_range(prefix, "commitment_m", self.commitment_m, 0.0, 10.0)?;
        check_range(
            prefix,
            "detour_crossing_cost_m",
            self.detour_crossing_cost_m,
            0.0,
            100.0,
        )?;
        check_range(
            prefix,
            "detour_hysteresis_m",
            self.detour_hysteresis_m,
            0.0,
            100.0,
        )?;
        check_positive(prefix, "detour_period_s", self.detour_period_s, 60.0)?;
        check_range(
            prefix,
            "detour_clearance_m",
            self.detour_clearance_m,
            0.0,
            5.0,
        )?;
        check_positive(prefix, "detour_reached_m", self.detour_reached_m, 10.0)?;
        check_range(
            prefix,
            "passive_contact_cost_m",
            self.passive_contact_cost_m,
            0.0,
            100.0,
        )?;
        check_range(
            prefix,
            "lane_wait_cost_m",
            self.lane_wait_cost_m,
            0.0,
            100.0,
        )?;
        check_range(
            prefix,
            "static_track_radius_m",
            self.static_track_radius_m,
            0.0,
            10.0,
        )
    }
}

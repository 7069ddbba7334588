//! Section `[supervisor]`: the reach model, braking, reaction time and the
//! lane memory's settings, validated.

use serde::{Deserialize, Serialize};

use crate::config::{InvalidValue, check_positive, check_range};
use crate::planning::traffic::TrafficParams;

/// Where a supervisor assumes a moving obstacle could go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObstacleSpeed {
    /// Anywhere within `v_obs_max_m_s` of where it is (ALGORITHM.md section 2b).
    WorstCase,
    /// Anywhere within its estimated speed plus `speed_margin_m_s` (at most
    /// `v_obs_max_m_s`).
    Estimated,
    /// Along its line of travel, either way, at its estimated speed, widening
    /// at `speed_margin_m_s`.
    Predicted,
}

/// Section `[supervisor]` of the controller configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Whether the cap applies; `false` runs the paper as published.
    pub enabled: bool,
    /// Reaction time `t_r`: one control period plus actuation latency, s.
    pub reaction_time_s: f64,
    /// Of the reaction time, how long the wheels keep their speeds before
    /// the command reaches them (the scan's age when the command is made
    /// plus the actuator's delay), s.
    pub command_latency_s: f64,
    /// Room kept between the robot's footprint and any scan point on its
    /// way (range noise), on top of `standoff_m`, m.
    pub static_margin_m: f64,
    /// Braking deceleration `a_brake`, m/s^2; 0 takes the robot's `max_accel_m_s2`.
    pub brake_decel_m_s2: f64,
    /// Speed a moving obstacle may have towards the robot, worst case, m/s.
    pub v_obs_max_m_s: f64,
    /// Where a classified moving obstacle may go (see [`ObstacleSpeed`]).
    pub obstacle_speed: ObstacleSpeed,
    /// Error allowed on an estimated velocity, m/s: added to the speed of
    /// the `estimated` disc, and the rate at which the `predicted` capsule
    /// widens.
    pub speed_margin_m_s: f64,
    /// Whether tracks not yet classified (not yet seen whole for a motion
    /// window) count as moving; `false` trusts the classification at once.
    pub unclassified_as_moving: bool,
    /// Scans a track must have been followed before its velocity is used;
    /// a younger track that may be moving gets the worst-case disc.
    pub min_track_age_scans: u32,
    /// Clearance kept even when stopped, m.
    pub standoff_m: f64,
    /// Whether lanes are learnt (see [`crate::planning::traffic`]): a track on a known
    /// lane moves along it, turning back at the ends seen, even when it is
    /// too young to have a velocity of its own.
    pub lanes: bool,
    /// A track belongs to a lane within this distance of its line, m.
    pub lane_width_m: f64,
    /// ... and within this angle of its direction, degrees.
    pub lane_angle_deg: f64,
    /// A lane not seen for this long is forgotten, s.
    pub lane_memory_s: f64,
    /// How far a lane is taken to go on beyond the stretch seen where
    /// nobody was seen to turn back, m.
    pub lane_extension_m: f64,
    /// Slowest track that teaches a lane, m/s.
    pub lane_min_speed_m_s: f64,
    /// Youngest track that teaches a lane, scans (never younger than
    /// `min_track_age_scans`).
    pub lane_min_age_scans: u32,
    /// When more than this share of a scan's beams read closer than the
    /// sensor can measure, something covers the sensor and the robot holds.
    pub max_near_fraction: f64,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            reaction_time_s: 0.1,
            command_latency_s: 0.02,
            static_margin_m: 0.03,
            brake_decel_m_s2: 0.0,
            v_obs_max_m_s: 1.5,
            obstacle_speed: ObstacleSpeed::Predicted,
            speed_margin_m_s: 0.3,
            unclassified_as_moving: true,
            min_track_age_scans: 4,
            standoff_m: 0.0,
            lanes: true,
            lane_width_m: 0.3,
            lane_angle_deg: 20.0,
            lane_memory_s: 30.0,
            lane_extension_m: 1.0,
            lane_min_speed_m_s: 0.2,
            lane_min_age_scans: 6,
            max_near_fraction: 0.25,
        }
    }
}

impl SupervisorConfig {
    /// The lane memory's parameters.
    pub fn traffic_params(&self) -> TrafficParams {
        TrafficParams {
            enabled: self.lanes,
            lane_width_m: self.lane_width_m,
            lane_angle_rad: self.lane_angle_deg.to_radians(),
            min_speed_m_s: self.lane_min_speed_m_s,
            min_age_scans: self.min_track_age_scans.max(self.lane_min_age_scans),
            memory_s: self.lane_memory_s,
            extension_m: self.lane_extension_m,
        }
    }

    /// Checks every field; `prefix` is the keys' dotted path.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "reaction_time_s", self.reaction_time_s, 5.0)?;
        check_range(
            prefix,
            "command_latency_s",
            self.command_latency_s,
            0.0,
            self.reaction_time_s,
        )?;
        check_range(prefix, "static_margin_m", self.static_margin_m, 0.0, 1.0)?;
        check_range(prefix, "brake_decel_m_s2", self.brake_decel_m_s2, 0.0, 50.0)?;
        check_range(prefix, "v_obs_max_m_s", self.v_obs_max_m_s, 0.0, 20.0)?;
        check_range(prefix, "speed_margin_m_s", self.speed_margin_m_s, 0.0, 20.0)?;
        check_range(
            prefix,
            "min_track_age_scans",
            self.min_track_age_scans,
            0,
            1000,
        )?;
        check_range(prefix, "standoff_m", self.standoff_m, 0.0, 5.0)?;
        check_positive(prefix, "lane_width_m", self.lane_width_m, 5.0)?;
        check_range(prefix, "lane_angle_deg", self.lane_angle_deg, 0.0, 90.0)?;
        check_range(prefix, "lane_memory_s", self.lane_memory_s, 0.0, 3600.0)?;
        check_range(
            prefix,
            "lane_extension_m",
            self.lane_extension_m,
            0.0,
            100.0,
        )?;
        check_range(
            prefix,
            "lane_min_speed_m_s",
            self.lane_min_speed_m_s,
            0.0,
            20.0,
        )?;
        check_range(
            prefix,
            "lane_min_age_scans",
            self.lane_min_age_scans,
            0,
            1000,
        )?;
        check_range(
            prefix,
            "max_near_fraction",
            self.max_near_fraction,
            0.0,
            1.0,
        )
    }
}

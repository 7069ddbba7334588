//! The major obstacle and the controller inputs (ALGORITHM.md sections 1.8 and 1.9).

use ipc_types::MajorObstacle;
use nalgebra::{Point2, Vector2};

use super::track::TrackState;
use super::{DistanceMetric, Selector, TrackingConfig};
use crate::geometry::RobotState;

/// What the selectors and the inputs need to know about the robot.
#[derive(Debug, Clone, Copy)]
pub(super) struct RobotNow {
    /// Centre at scan time, odometry frame, m.
    pub(super) position: Point2<f64>,
    /// Velocity at scan time, odometry frame, m/s.
    pub(super) velocity: Vector2<f64>,
    /// Radius of the footprint, m.
    pub(super) radius_m: f64,
}

impl RobotNow {
    /// The robot of `state` with footprint radius `radius_m`.
    pub(super) fn new(state: &RobotState, radius_m: f64) -> Self {
        Self {
            position: state.pose.position(),
            velocity: state.velocity(),
            radius_m,
        }
    }
}

/// Distance from the robot to an obstacle whose centre is `center_distance_m`
/// away, in the configured metric, before clamping at 0, m.
fn metric_distance_m(
    center_distance_m: f64,
    obstacle_radius_m: f64,
    robot: &RobotNow,
    config: &TrackingConfig,
) -> f64 {
    match config.distance_metric {
        DistanceMetric::Center => center_distance_m,
        DistanceMetric::Clearance => {
            center_distance_m - robot.radius_m - obstacle_radius_m - config.safety_margin_m
        }
    }
}

/// Distance at the next scan (Eq. 5: robot now, obstacle predicted), m.
fn predicted_distance_m(
    track: &TrackState,
    robot: &RobotNow,
    dt_s: f64,
    config: &TrackingConfig,
) -> f64 {
    let center = (track.predicted(dt_s) - robot.position).norm();
    metric_distance_m(center, track.radius_m, robot, config)
}

/// Distance at the closest point of approach within the horizon, both moving
/// at their current velocities, m.
fn closest_approach_distance_m(
    track: &TrackState,
    robot: &RobotNow,
    config: &TrackingConfig,
) -> f64 {
    let offset = track.position() - robot.position;
    let relative_velocity = track.velocity() - robot.velocity;
    let speed_sq = relative_velocity.norm_squared();
    let time_s = if speed_sq > 0.0 {
        (-offset.dot(&relative_velocity) / speed_sq).clamp(0.0, config.cpa_horizon_s)
    } else {
        0.0
    };
    let center = (offset + relative_velocity * time_s).norm();
    metric_distance_m(center, track.radius_m, robot, config)
}

/// Index of the major obstacle among `tracks`, if a moving track is in range.
/// Equal distances go to the older track (the lower id), for determinism.
pub(super) fn select_major(
    tracks: &[TrackState],
    robot: &RobotNow,
    dt_s: f64,
    config: &TrackingConfig,
) -> Option<usize> {
    let mut best: Option<(f64, u32, usize)> = None;
    for (index, track) in tracks.iter().enumerate() {
        if !track.moving {
            continue;
        }
        let distance_m = match config.selector {
            Selector::Paper => predicted_distance_m(track, robot, dt_s, config),
            Selector::Cpa => closest_approach_distance_m(track, robot, config),
        };
        let better = best.is_none_or(|(d, id, _)| (distance_m, track.id) < (d, id));
        if distance_m <= config.scanning_range_m && better {
            best = Some((distance_m, track.id, index));
        }
    }
    best.map(|(_, _, index)| index)
}

/// The inputs when there is no major obstacle: far away and not closing.
pub(super) fn nothing_near() -> MajorObstacle {
    MajorObstacle {
        present: 0,
        track_id: 0,
        distance_mm: 1000.0,
        closing_mm_s: 0.0,
        raw_distance_m: 0.0,
        predicted_distance_m: 0.0,
    }
}

/// The controller inputs from the major obstacle `track` (Eq. 6 as a rate),
/// or the "nothing near" inputs when there is none.
pub(super) fn controller_inputs(
    major: Option<&TrackState>,
    robot: &RobotNow,
    dt_s: f64,
    config: &TrackingConfig,
) -> MajorObstacle {
    let Some(track) = major else {
        return nothing_near();
    };
    let now_m = metric_distance_m(
        (track.position() - robot.position).norm(),
        track.radius_m,
        robot,
        config,
    );
    let next_m = predicted_distance_m(track, robot, dt_s, config);
    // From the unclamped distances, so closing does not vanish inside the margin.
    let closing_mm_s = if dt_s > 0.0 {
        (now_m - next_m) / dt_s * 1000.0
    } else {
        0.0
    };
    MajorObstacle {
        present: 1,
        track_id: track.id,
        distance_mm: now_m.max(0.0) * 1000.0,
        closing_mm_s,
        raw_distance_m: now_m,
        predicted_distance_m: next_m,
    }
}

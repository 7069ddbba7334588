//! Moving obstacles: discs that walk along waypoint paths at constant speed.
//!
//! The position is a closed-form function of time, so it is the same whether
//! the world is stepped finely, coarsely or queried out of order. Obstacles do
//! not react to the robot or to each other: they walk through whatever is in
//! their way, and the evaluation counts what they touch.

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::scenario::ObstacleSpec;

/// How an obstacle goes on when it reaches the end of its path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PathMode {
    /// Reverses at both ends and walks back (the paper's Figure 8).
    PingPong,
    /// Walks from the last waypoint straight back to the first, and round again.
    Loop,
    /// Stops at the last waypoint and stays there.
    Once,
}

/// A disc moving along a waypoint path.
#[derive(Debug, Clone, PartialEq)]
pub struct MovingObstacle {
    radius_m: f64,
    speed_m_s: f64,
    mode: PathMode,
    start_delay_s: f64,
    start_offset_m: f64,
    /// The path's corners; for [`PathMode::Loop`] the first one is repeated at the end.
    corners: Vec<Point2<f64>>,
    /// Path length from the first corner to each corner, m.
    arc_m: Vec<f64>,
}

impl MovingObstacle {
    /// An obstacle as a validated scenario entry describes it (a path of
    /// positive length).
    pub(crate) fn new(spec: &ObstacleSpec) -> Self {
        let mut corners: Vec<Point2<f64>> =
            spec.path.iter().map(|&[x, y]| Point2::new(x, y)).collect();
        if spec.mode == PathMode::Loop {
            corners.extend(corners.first().copied());
        }
        // Repeated waypoints would make zero-length segments without a direction.
        corners.dedup();
        debug_assert!(corners.len() >= 2, "a validated path has positive length");
        let mut arc_m = Vec::with_capacity(corners.len());
        let mut total = 0.0;
        for (i, corner) in corners.iter().enumerate() {
            if i > 0 {
                total += (corner - corners[i - 1]).norm();
            }
            arc_m.push(total);
        }
        Self {
            radius_m: spec.radius_m,
            speed_m_s: spec.speed_m_s,
            mode: spec.mode,
            start_delay_s: spec.start_delay_s,
            start_offset_m: spec.start_offset_m,
            corners,
            arc_m,
        }
    }

    /// Radius of the disc, m.
    pub fn radius_m(&self) -> f64 {
        self.radius_m
    }

    /// What the obstacle does at the end of its path.
    pub fn mode(&self) -> PathMode {
        self.mode
    }

    /// The points where the obstacle turns back (its path's ends), for
    /// [`PathMode::PingPong`] only.
    pub fn reversal_points(&self) -> Option<[Point2<f64>; 2]> {
        match (self.mode, self.corners.first(), self.corners.last()) {
            (PathMode::PingPong, Some(&first), Some(&last)) => Some([first, last]),
            _ => None,
        }
    }

    /// Centre of the disc at time `t_s` (s since the episode started), m.
    pub fn position_at(&self, t_s: f64) -> Point2<f64> {
        let (arc, _) = self.arc_and_direction(t_s);
        let (from, to, fraction) = self.segment_at(arc);
        from + (to - from) * fraction
    }

    /// Velocity of the disc at time `t_s`, m/s (zero while it waits for its
    /// start and after a [`PathMode::Once`] path ends).
    pub fn velocity_at(&self, t_s: f64) -> Vector2<f64> {
        let (arc, direction) = self.arc_and_direction(t_s);
        let (from, to, _) = self.segment_at(arc);
        (to - from).normalize() * (direction * self.speed_m_s)
    }

    /// Distance along the path (from the first waypoint) at `t_s`, m, and the
    /// direction of travel: 1 forward, -1 backward, 0 standing.
    fn arc_and_direction(&self, t_s: f64) -> (f64, f64) {
        let walking_s = t_s - self.start_delay_s;
        let length = self.arc_m.last().copied().unwrap_or(0.0);
        let travelled = self.start_offset_m + self.speed_m_s * walking_s.max(0.0);
        let moving = if walking_s > 0.0 && self.speed_m_s > 0.0 {
            1.0
        } else {
            0.0
        };
        match self.mode {
            PathMode::Once if travelled >= length => (length, 0.0),
            PathMode::Once => (travelled, moving),
            PathMode::Loop => (wrap(travelled, length), moving),
            PathMode::PingPong => {
                let lap = wrap(travelled, 2.0 * length);
                if lap <= length {
                    (lap, moving)
                } else {
                    (2.0 * length - lap, -moving)
                }
            }
        }
    }

    /// The segment holding path distance `arc` (its ends) and how far along
    /// it `arc` lies, 0 to 1.
    fn segment_at(&self, arc: f64) -> (Point2<f64>, Point2<f64>, f64) {
        let last = self.corners.len() - 1;
        let end = self.arc_m[1..last].iter().take_while(|&&a| a < arc).count() + 1;
        let (start_arc, end_arc) = (self.arc_m[end - 1], self.arc_m[end]);
        let fraction = ((arc - start_arc) / (end_arc - start_arc)).clamp(0.0, 1.0);
        (self.corners[end - 1], self.corners[end], fraction)
    }
}

/// `x` modulo `period`, in `[0, period]`. Unlike `rem_euclid` (a software
/// `fmod` whose cost grows with `x / period`), constant time.
fn wrap(x: f64, period: f64) -> f64 {
    (x - period * (x / period).floor()).clamp(0.0, period)
}

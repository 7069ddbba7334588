//! The scan's points near the robot, in the odometry frame: the end of every
//! beam of the free space that hit something (static structure, parked
//! clutter, people), for the checks that no motion reaches any of them
//! (the supervisor's swept footprint, the crossing planner's roll-outs, the
//! detours' via points).

use ipc_types::{FreeSpace, MAX_BEAMS};
use nalgebra::{Point2, Vector2};

use crate::geometry::Pose2;

/// The points of one scan within some distance of the robot; the buffer is
/// allocated once, in [`ScanPoints::new`].
#[derive(Debug, Clone)]
pub struct ScanPoints {
    points: Vec<Point2<f64>>,
}

impl Default for ScanPoints {
    fn default() -> Self {
        Self::new()
    }
}

impl ScanPoints {
    /// No points yet.
    pub fn new() -> Self {
        Self {
            points: Vec::with_capacity(MAX_BEAMS),
        }
    }

    /// Keeps the ends of the beams of `free_space` (seen from `scan_pose`)
    /// that hit something within `reach_m` of `position`.
    pub fn load(
        &mut self,
        free_space: &FreeSpace,
        scan_pose: &Pose2,
        position: Point2<f64>,
        reach_m: f64,
    ) {
        self.load_where(free_space, scan_pose, position, reach_m, |_| true);
    }

    /// [`ScanPoints::load`], keeping only the points for which `keep` holds.
    pub fn load_where(
        &mut self,
        free_space: &FreeSpace,
        scan_pose: &Pose2,
        position: Point2<f64>,
        reach_m: f64,
        keep: impl Fn(Point2<f64>) -> bool,
    ) {
        self.points.clear();
        let ranges = free_space.ranges();
        if ranges.is_empty() {
            return;
        }
        let sensor = scan_pose.compose(&Pose2::new(
            f64::from(free_space.sensor_x_m),
            f64::from(free_space.sensor_y_m),
            f64::from(free_space.sensor_yaw_rad),
        ));
        let limit = f64::from(free_space.range_max_m) * (1.0 - 1e-6);
        let first = sensor.yaw_rad + f64::from(free_space.angle_min_rad);
        let increment = f64::from(free_space.angle_increment_rad);
        // Directions by rotation, with no trigonometry per beam.
        let (step_sin, step_cos) = increment.sin_cos();
        let (mut sin, mut cos) = first.sin_cos();
        let from_sensor = (sensor.position() - position).norm();
        let reach_sq = reach_m * reach_m;
        for &range in ranges {
            let direction = Vector2::new(cos, sin);
            (sin, cos) = (
                sin * step_cos + cos * step_sin,
                cos * step_cos - sin * step_sin,
            );
            let range = f64::from(range);
            if !range.is_finite() || range >= limit || range > reach_m + from_sensor {
                continue;
            }
            let point = sensor.position() + direction * range;
            if (point - position).norm_squared() <= reach_sq && keep(point) {
                self.points.push(point);
            }
        }
    }

    /// The points kept, m.
    pub fn points(&self) -> &[Point2<f64>] {
        &self.points
    }
}

/// Whether a disc of `clear_m` swept along the polyline `path` comes nearer
/// to any of `points` than `clear_m`, or, for a point already nearer than
/// that at the start, nearer than it is now (so the robot may move away from
/// what it already touches, or turn in place beside it).
pub fn swept_path_touches(path: &[Point2<f64>], points: &[Point2<f64>], clear_m: f64) -> bool {
    let Some(&start) = path.first() else {
        return false;
    };
    let travel = path.iter().map(|p| (p - start).norm()).fold(0.0, f64::max);
    points.iter().any(|&point| {
        let now = (point - start).norm();
        if now > travel + clear_m {
            return false;
        }
        let limit = clear_m.min(now - 1e-3);
        if limit <= 0.0 {
            // At the robot's centre: no return a sensor on the robot gives.
            return false;
        }
        let limit_sq = limit * limit;
        path.windows(2).any(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let length_sq = ab.norm_squared();
            let along = if length_sq > 0.0 {
                ((point - a).dot(&ab) / length_sq).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (point - (a + ab * along)).norm_squared() < limit_sq
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Zeroable;

    #[test]
    fn beam_ends_are_placed_in_the_odometry_frame_and_open_beams_dropped() {
        let mut fs = FreeSpace::zeroed();
        fs.beam_count = 4;
        fs.angle_min_rad = 0.0;
        fs.angle_increment_rad = std::f32::consts::FRAC_PI_2;
        fs.range_max_m = 8.0;
        fs.free_range_m[..4].copy_from_slice(&[1.0, 8.0, 2.0, 5.0]);
        let pose = Pose2::new(1.0, 1.0, std::f64::consts::FRAC_PI_2);
        let mut points = ScanPoints::new();
        points.load(&fs, &pose, pose.position(), 3.0);
        // Beam 0 points along +y in the odometry frame, beam 2 along -y;
        // beam 1 is open, beam 3 beyond the reach.
        assert_eq!(points.points().len(), 2);
        assert!((points.points()[0] - Point2::new(1.0, 2.0)).norm() < 1e-6);
        assert!((points.points()[1] - Point2::new(1.0, -1.0)).norm() < 1e-6);
    }
}

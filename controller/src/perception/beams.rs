//! Scan geometry (ALGORITHM.md section 1.1): which beams are valid returns, where
//! their points are in the sensor frame, and the sensor frame itself.

use std::f64::consts::TAU;
use std::ops::Range;

use ipc_types::{LaserScan, MAX_BEAMS};
use nalgebra::Point2;

use crate::geometry::{Pose2, RobotState};

/// Relative slack on "one full turn", for angle increments rounded to f32.
const FULL_TURN_TOLERANCE: f64 = 1e-4;

/// Whether a scan's geometry can be used: finite angles, a non-zero increment,
/// at most one turn of beams, finite ordered range limits and a finite mounting.
pub(super) fn scan_geometry_is_usable(scan: &LaserScan) -> bool {
    let increment_abs = f64::from(scan.angle_increment_rad).abs();
    let beams = scan.ranges().len();
    let span = increment_abs * beams.saturating_sub(1) as f64;
    [
        scan.angle_min_rad,
        scan.range_min_m,
        scan.range_max_m,
        scan.sensor_x_m,
        scan.sensor_y_m,
        scan.sensor_yaw_rad,
    ]
    .iter()
    .all(|v| v.is_finite())
        && increment_abs.is_finite()
        && increment_abs > 0.0
        && span <= TAU * (1.0 + FULL_TURN_TOLERANCE)
        && scan.range_max_m > 0.0
        && scan.range_min_m <= scan.range_max_m
}

/// The beams `first ..` (`count` of them, wrapping past the last of `n`
/// beams to beam 0) as at most two ascending ranges.
pub(super) fn wrapping_span(first: usize, count: usize, n: usize) -> [Range<usize>; 2] {
    let end = first + count;
    if end <= n {
        [first..end, 0..0]
    } else {
        [first..n, 0..end - n]
    }
}

/// How many beams of a scan were not valid returns, and how many of those
/// read closer than the sensor's minimum range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct BeamCounts {
    /// Beams that are not valid returns.
    pub(super) invalid: u32,
    /// Beams with a finite reading in `[0, range_min)`.
    pub(super) near: u32,
}

/// A rigid transform with its rotation precomputed, so mapping many points
/// costs no trigonometry.
#[derive(Debug, Clone, Copy)]
pub(super) struct Frame {
    origin: Point2<f64>,
    cos: f64,
    sin: f64,
}

impl Frame {
    /// The sensor's frame in the odometry frame: the robot pose composed with the mounting.
    pub(super) fn sensor_in_odom(scan: &LaserScan, robot: &RobotState) -> Self {
        let mounting = Pose2::new(
            f64::from(scan.sensor_x_m),
            f64::from(scan.sensor_y_m),
            f64::from(scan.sensor_yaw_rad),
        );
        let pose = robot.pose.compose(&mounting);
        let (sin, cos) = pose.yaw_rad.sin_cos();
        Self {
            origin: pose.position(),
            cos,
            sin,
        }
    }

    /// Maps a point of this frame into the parent frame.
    pub(super) fn local_to_parent(&self, local: Point2<f64>) -> Point2<f64> {
        Point2::new(
            self.origin.x + self.cos * local.x - self.sin * local.y,
            self.origin.y + self.sin * local.x + self.cos * local.y,
        )
    }

    /// Maps a point of the parent frame into this frame.
    pub(super) fn parent_to_local(&self, parent: Point2<f64>) -> Point2<f64> {
        let d = parent - self.origin;
        Point2::new(
            self.cos * d.x + self.sin * d.y,
            -self.sin * d.x + self.cos * d.y,
        )
    }
}

/// The beams of the current scan: direction table, validity and points in the
/// sensor frame, all sized for [`MAX_BEAMS`] once.
#[derive(Debug, Clone)]
pub(super) struct Beams {
    /// Angle of beam 0, increment and count the direction table was built for.
    table_key: Option<(u32, u32, usize)>,
    cos: Vec<f64>,
    sin: Vec<f64>,
    angle_min_rad: f64,
    increment_rad: f64,
    count: usize,
    wraps: bool,
    /// Whether beam i is a valid return.
    pub(super) valid: Vec<bool>,
    /// Range of beam i, m (meaningful where valid).
    pub(super) range_m: Vec<f64>,
    /// Point of beam i in the sensor frame, m (meaningful where valid).
    pub(super) point: Vec<Point2<f64>>,
}

impl Beams {
    /// Buffers for [`MAX_BEAMS`] beams.
    pub(super) fn new() -> Self {
        Self {
            table_key: None,
            cos: vec![0.0; MAX_BEAMS],
            sin: vec![0.0; MAX_BEAMS],
            angle_min_rad: 0.0,
            increment_rad: 0.0,
            count: 0,
            wraps: false,
            valid: vec![false; MAX_BEAMS],
            range_m: vec![0.0; MAX_BEAMS],
            point: vec![Point2::origin(); MAX_BEAMS],
        }
    }

    /// Takes in a scan whose geometry is usable; returns the number of invalid beams.
    pub(super) fn load(&mut self, scan: &LaserScan) -> BeamCounts {
        let ranges = scan.ranges();
        self.count = ranges.len();
        self.angle_min_rad = f64::from(scan.angle_min_rad);
        self.increment_rad = f64::from(scan.angle_increment_rad);
        let increment_abs = self.increment_rad.abs();
        // A sweep that closes on itself lets a cluster run across the seam.
        self.wraps =
            self.count >= 2 && self.count as f64 * increment_abs >= TAU - 0.5 * increment_abs;
        let key = (
            scan.angle_min_rad.to_bits(),
            scan.angle_increment_rad.to_bits(),
            self.count,
        );
        if self.table_key != Some(key) {
            for i in 0..self.count {
                let (sin, cos) = self.angle_rad(i).sin_cos();
                self.cos[i] = cos;
                self.sin[i] = sin;
            }
            self.table_key = Some(key);
        }

        let range_min = f64::from(scan.range_min_m).max(0.0);
        let range_max = f64::from(scan.range_max_m);
        let mut valid_count = 0;
        let mut near_count = 0;
        let n = self.count;
        let (valid, range_m, point) = (
            &mut self.valid[..n],
            &mut self.range_m[..n],
            &mut self.point[..n],
        );
        let (cos, sin) = (&self.cos[..n], &self.sin[..n]);
        // Without branches, so that the loop vectorises: an invalid beam gets
        // a meaningless point that only `valid` guards.
        for i in 0..n {
            let r = f64::from(ranges[i]);
            // NaN fails both comparisons, so it is invalid too.
            valid[i] = r >= range_min && r <= range_max;
            range_m[i] = r;
            point[i] = Point2::new(r * cos[i], r * sin[i]);
            valid_count += u32::from(valid[i]);
            near_count += u32::from(r >= 0.0 && r < range_min);
        }
        BeamCounts {
            invalid: self.count as u32 - valid_count,
            near: near_count,
        }
    }

    /// Number of beams in the current scan.
    pub(super) fn len(&self) -> usize {
        self.count
    }

    /// Whether the current scan covers a full turn, so its last beam neighbours its first.
    pub(super) fn wraps(&self) -> bool {
        self.wraps
    }

    /// Angle between consecutive beams, without its sign, rad.
    pub(super) fn increment_abs_rad(&self) -> f64 {
        self.increment_rad.abs()
    }

    /// Unit direction of beam i in the sensor frame.
    pub(super) fn direction(&self, i: usize) -> (f64, f64) {
        (self.cos[i], self.sin[i])
    }

    fn angle_rad(&self, i: usize) -> f64 {
        self.angle_min_rad + i as f64 * self.increment_rad
    }

    /// Calls `f` once for every beam whose direction may lie within
    /// `half_width_rad` of `bearing_rad` (sensor frame), with a beam of slack
    /// on either side; the caller tests each beam exactly.
    pub(super) fn for_each_near(
        &self,
        bearing_rad: f64,
        half_width_rad: f64,
        mut f: impl FnMut(usize),
    ) {
        let n = self.count;
        if n == 0 {
            return;
        }
        let increment_abs = self.increment_abs_rad();
        // Fractional beam index of the bearing, counted in the scan's direction
        // from beam 0 and taken into [0, one turn).
        let turn = TAU / increment_abs;
        let relative = (bearing_rad - self.angle_min_rad) * self.increment_rad.signum();
        let centre = relative.rem_euclid(TAU) / increment_abs;
        let half_width = half_width_rad / increment_abs + 1.0;
        if self.wraps {
            let first = (centre - half_width).floor();
            let last = (centre + half_width).ceil();
            let count = (last - first + 1.0).min(n as f64) as usize;
            // `first` lies within a turn (n beams) and a half width of 0, so it fits.
            let mut i = (first as isize).rem_euclid(n as isize) as usize;
            for _ in 0..count {
                f(i);
                i = if i + 1 == n { 0 } else { i + 1 };
            }
        } else {
            // The span may also reach beam 0 from just below one full turn.
            for shift in [0.0, turn] {
                let low = (centre - shift - half_width).ceil().max(0.0);
                let high = (centre - shift + half_width).floor().min((n - 1) as f64);
                if low <= high {
                    for i in low as usize..=high as usize {
                        f(i);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Zeroable;
    use std::f64::consts::PI;

    fn scan(angle_min: f32, increment: f32, ranges: &[f32]) -> LaserScan {
        let mut scan = LaserScan::zeroed();
        scan.angle_min_rad = angle_min;
        scan.angle_increment_rad = increment;
        scan.range_min_m = 0.05;
        scan.range_max_m = 10.0;
        scan.set_ranges(ranges);
        scan
    }

    fn near(beams: &Beams, bearing: f64, half_width: f64) -> Vec<usize> {
        let mut found = Vec::new();
        beams.for_each_near(bearing, half_width, |i| found.push(i));
        found
    }

    #[test]
    fn invalid_returns_are_counted_and_flagged() {
        let mut beams = Beams::new();
        let s = scan(
            0.0,
            0.1,
            &[1.0, f32::NAN, f32::INFINITY, -1.0, 0.01, 11.0, 2.0],
        );
        // -1.0 is not a reading at all; 0.01 is below the 0.05 m minimum.
        assert_eq!(
            beams.load(&s),
            BeamCounts {
                invalid: 5,
                near: 1
            }
        );
        assert_eq!(
            &beams.valid[..7],
            &[true, false, false, false, false, false, true]
        );
        assert!(
            (beams.point[6] - Point2::new(2.0 * 0.6f64.cos(), 2.0 * 0.6f64.sin())).norm() < 1e-6
        );
    }

    #[test]
    fn a_full_turn_wraps_and_a_partial_one_does_not() {
        let mut beams = Beams::new();
        beams.load(&scan(-PI as f32, (TAU / 360.0) as f32, &[1.0; 360]));
        assert!(beams.wraps());
        beams.load(&scan(-PI as f32, (TAU / 360.0) as f32, &[1.0; 300]));
        assert!(!beams.wraps());
    }

    #[test]
    fn beams_near_a_bearing_wrap_across_the_seam_of_a_full_turn() {
        let mut beams = Beams::new();
        beams.load(&scan(-PI as f32, (TAU / 360.0) as f32, &[1.0; 360]));
        // Beam 0 points straight behind, beam 359 one degree before it.
        let found = near(&beams, (179.5f64).to_radians(), 1.2f64.to_radians());
        assert_eq!(found, vec![357, 358, 359, 0, 1, 2]);
    }

    #[test]
    fn beams_near_a_bearing_are_clipped_to_a_partial_scan() {
        let mut beams = Beams::new();
        // Beams at 0, 10, ..., 90 degrees, clockwise from 90.
        let increment = -(10f64.to_radians()) as f32;
        beams.load(&scan(90f64.to_radians() as f32, increment, &[1.0; 10]));
        assert_eq!(
            near(&beams, 85f64.to_radians(), 2f64.to_radians()),
            vec![0, 1]
        );
        assert_eq!(near(&beams, -5f64.to_radians(), 2f64.to_radians()), vec![9]);
        assert!(near(&beams, PI, 0.1).is_empty());
    }

    #[test]
    fn frames_map_there_and_back() {
        let mut s = scan(0.0, 0.1, &[]);
        s.sensor_x_m = 0.1;
        s.sensor_yaw_rad = 0.5;
        let robot = RobotState {
            pose: Pose2::new(1.0, 2.0, -0.3),
            ..RobotState::default()
        };
        let frame = Frame::sensor_in_odom(&s, &robot);
        let p = Point2::new(0.7, -0.2);
        assert!((frame.parent_to_local(frame.local_to_parent(p)) - p).norm() < 1e-12);
        let expected = robot
            .pose
            .transform_point(Point2::new(f64::from(0.1f32), 0.0));
        assert!((frame.local_to_parent(Point2::origin()) - expected).norm() < 1e-12);
    }
}

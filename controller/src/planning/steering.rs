//! Steering (ALGORITHM.md section 3, paper 2.1 and Eq. 1): choose a local target,
//! the waypoint itself when the straight line to it is free, else the
//! cheapest point of a free gap, and turn the speed command into wheel speeds.
//!
//! The free space comes from the tracker ([`ipc_types::FreeSpace`]): one free
//! range per beam with moving obstacles already drawn at their predicted
//! positions, so a gap the obstacle is about to close is not taken.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use ipc_types::FreeSpace;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::config::{InvalidValue, check_positive, check_range};
use crate::geometry::{Pose2, wrap_angle};
use crate::robot::RobotParams;

/// Section `[steering]` of the controller configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteeringConfig {
    /// A waypoint is reached within this distance, m.
    pub waypoint_tolerance_m: f64,
    /// Clearance added on each side of the robot for the free line and the
    /// gap width, m.
    pub margin_m: f64,
    /// A gap is a run of beams whose free range exceeds this, m.
    pub gap_depth_m: f64,
    /// Weight of the distance to the waypoint in a gap point's cost, rad/m.
    pub w_dist_rad_per_m: f64,
    /// How far ahead the straight line to the waypoint must be free, m: an
    /// obstacle further away does not make the robot leave its line.
    pub line_check_range_m: f64,
    /// Gain `k` of Eq. 1.
    pub k: f64,
}

impl Default for SteeringConfig {
    fn default() -> Self {
        Self {
            waypoint_tolerance_m: 0.15,
            margin_m: 0.10,
            gap_depth_m: 1.0,
            w_dist_rad_per_m: 0.5,
            line_check_range_m: 2.0,
            k: 1.0,
        }
    }
}

impl SteeringConfig {
    /// Checks every field; `prefix` is the keys' dotted path.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(
            prefix,
            "waypoint_tolerance_m",
            self.waypoint_tolerance_m,
            10.0,
        )?;
        check_range(prefix, "margin_m", self.margin_m, 0.0, 2.0)?;
        check_positive(prefix, "gap_depth_m", self.gap_depth_m, 50.0)?;
        check_range(
            prefix,
            "w_dist_rad_per_m",
            self.w_dist_rad_per_m,
            0.0,
            100.0,
        )?;
        check_positive(
            prefix,
            "line_check_range_m",
            self.line_check_range_m,
            1000.0,
        )?;
        check_range(prefix, "k", self.k, 0.0, 10.0)
    }
}

/// How the local target was found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LocalTarget {
    /// The straight line to the waypoint is free.
    Waypoint(Point2<f64>),
    /// The line is blocked; the cheapest point of a free gap (odometry frame).
    Gap(Point2<f64>),
    /// The line is blocked and no gap is wide enough: wait.
    Blocked,
}

/// Wheel speeds from Eq. 1, m/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelCommand {
    /// Heading error `phi_current - phi_next`, wrapped to (-pi, pi], rad.
    pub phi_err_rad: f64,
    /// Left wheel, m/s.
    pub left_m_s: f64,
    /// Right wheel, m/s.
    pub right_m_s: f64,
}

/// The steering stage: local target selection and Eq. 1.
#[derive(Debug, Clone)]
pub struct Steering {
    config: SteeringConfig,
    robot: RobotParams,
}

impl Steering {
    /// A steering stage for `robot`.
    pub fn new(config: SteeringConfig, robot: RobotParams) -> Self {
        Self { config, robot }
    }

    /// The configuration in use.
    pub fn config(&self) -> &SteeringConfig {
        &self.config
    }

    /// Half the width of the corridor the robot needs, m.
    fn half_width_m(&self) -> f64 {
        self.robot.radius_m + self.config.margin_m
    }

    /// The local target towards `waypoint` (odometry frame), given the free
    /// space seen from `scan_pose` (the robot pose at the scan's time).
    pub fn local_target(
        &self,
        free_space: &FreeSpace,
        scan_pose: &Pose2,
        waypoint: Point2<f64>,
    ) -> LocalTarget {
        let waypoint_base = scan_pose.inverse_transform_point(waypoint);
        let beams = Beams::new(free_space);
        if self.line_is_free(&beams, waypoint_base) {
            return LocalTarget::Waypoint(waypoint);
        }
        match self.best_gap_point(&beams, waypoint_base) {
            Some(point_base) => LocalTarget::Gap(scan_pose.transform_point(point_base)),
            None => LocalTarget::Blocked,
        }
    }

    /// Whether no obstacle point lies in the corridor from the robot towards
    /// the waypoint, up to the waypoint or `line_check_range_m`.
    fn line_is_free(&self, beams: &Beams, waypoint_base: Point2<f64>) -> bool {
        let distance = waypoint_base.coords.norm();
        if distance < 1e-9 {
            return true;
        }
        let along = waypoint_base.coords / distance;
        let length = distance.min(self.config.line_check_range_m);
        let half_width = self.half_width_m();
        !beams.points().any(|p| {
            let t = p.coords.dot(&along);
            let lateral = p.coords.x * along.y - p.coords.y * along.x;
            t > 0.0 && t < length && lateral.abs() < half_width
        })
    }

    /// The cost of heading for the gap point `gap_depth_m` out along beam
    /// `beam` (taken modulo the beam count), and that point, in the robot's
    /// base frame: its bearing's angle from the waypoint's, rad, plus
    /// `w_dist_rad_per_m` times its distance from the waypoint.
    fn price_gap_point(
        &self,
        beams: &Beams,
        beam: usize,
        waypoint_base: Point2<f64>,
    ) -> (f64, Point2<f64>) {
        let sensor = beams.sensor_origin;
        let to_waypoint = waypoint_base - sensor;
        let waypoint_bearing = to_waypoint.y.atan2(to_waypoint.x);
        let (bearing, direction) = beams.direction(beam % beams.count);
        let point = sensor + direction * self.config.gap_depth_m;
        let cost = wrap_angle(bearing - waypoint_bearing).abs()
            + self.config.w_dist_rad_per_m * (point - waypoint_base).norm();
        (cost, point)
    }

    /// The cheapest point over all gaps wide enough for the robot, in the
    /// robot's base frame.
    fn best_gap_point(&self, beams: &Beams, waypoint_base: Point2<f64>) -> Option<Point2<f64>> {
        let depth = self.config.gap_depth_m;
        let half_width = self.half_width_m();
        let needed_chord = 2.0 * half_width;
        // Beams to keep clear of each gap's edge so the robot's body fits.
        let inset_rad = (half_width / depth).min(1.0).asin();
        let inset_beams = (inset_rad / beams.increment_abs).ceil() as usize;
        let sensor = beams.sensor_origin;
        let to_waypoint = waypoint_base - sensor;
        let waypoint_bearing = to_waypoint.y.atan2(to_waypoint.x);

        let mut best: Option<(f64, Point2<f64>)> = None;
        for gap in beams.gaps(depth) {
            let width_rad = gap.len as f64 * beams.increment_abs;
            let chord = 2.0 * depth * (width_rad.min(PI) / 2.0).sin();
            if chord <= needed_chord {
                continue;
            }
            let (low, high) = if gap.len > 2 * inset_beams {
                (inset_beams, gap.len - inset_beams)
            } else {
                (gap.len / 2, gap.len / 2 + 1)
            };
            // The cost grows with the angle between a gap point's bearing
            // and the waypoint's (both its terms do), so over a run of beams
            // it is least at the beam nearest that bearing or at an end of
            // the run: only those are priced.
            let (start_bearing, _) = beams.direction(gap.start);
            let beams_per_turn = TAU / beams.increment_abs;
            let nearest = wrap_angle(waypoint_bearing - start_bearing) / beams.increment_rad;
            let clamp = |x: f64| -> usize {
                if x <= low as f64 {
                    low
                } else if x >= (high - 1) as f64 {
                    high - 1
                } else {
                    x as usize
                }
            };
            let mut offsets = [low, high - 1, 0, 0, 0, 0, 0, 0];
            for (k, fractional) in [nearest, nearest + beams_per_turn, nearest - beams_per_turn]
                .into_iter()
                .enumerate()
            {
                offsets[2 + 2 * k] = clamp(fractional.floor());
                offsets[3 + 2 * k] = clamp(fractional.ceil());
            }
            offsets.sort_unstable();
            for (i, &offset) in offsets.iter().enumerate() {
                if i > 0 && offsets[i - 1] == offset {
                    continue;
                }
                let priced = self.price_gap_point(beams, gap.start + offset, waypoint_base);
                if best.is_none_or(|(c, _)| priced.0 < c) {
                    best = Some(priced);
                }
            }
        }
        best.map(|(_, point)| point)
    }

    /// Eq. 1 with sin: wheel speeds that turn the robot at `pose` towards
    /// `target` while its centre moves at `v_wmr_m_s`.
    ///
    /// Two choices where the paper is silent: beyond a quarter turn of error
    /// the turn term saturates (sin would fall back to 0 with the target
    /// behind the robot, which then drives away from it), and wheel speeds
    /// over the limit are scaled down together, which keeps the curvature,
    /// rather than clipped one by one.
    pub fn wheels(&self, pose: &Pose2, target: Point2<f64>, v_wmr_m_s: f64) -> WheelCommand {
        let to_target: Vector2<f64> = target - pose.position();
        let phi_next = to_target.y.atan2(to_target.x);
        let phi_err_rad = wrap_angle(pose.yaw_rad - phi_next);
        let turn = if phi_err_rad.abs() > FRAC_PI_2 {
            phi_err_rad.signum()
        } else {
            phi_err_rad.sin()
        };
        let mut left_m_s = v_wmr_m_s * (1.0 + self.config.k * turn);
        let mut right_m_s = v_wmr_m_s * (1.0 - self.config.k * turn);
        let fastest = left_m_s.abs().max(right_m_s.abs());
        if fastest > self.robot.max_wheel_speed_m_s {
            let scale = self.robot.max_wheel_speed_m_s / fastest;
            left_m_s *= scale;
            right_m_s *= scale;
        }
        WheelCommand {
            phi_err_rad,
            left_m_s,
            right_m_s,
        }
    }
}

/// A run of consecutive beams whose free range exceeds the gap depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Gap {
    /// First beam.
    start: usize,
    /// Number of beams (a gap can wrap past the last beam of a full turn).
    len: usize,
}

/// The free-space beams as directions and points in the robot's base frame.
struct Beams<'a> {
    ranges: &'a [f32],
    count: usize,
    range_max_m: f64,
    /// Direction of beam 0 in the base frame (cos, sin).
    first: Vector2<f64>,
    /// Rotation by one beam (cos, sin of the increment).
    step: Vector2<f64>,
    angle_first_rad: f64,
    increment_rad: f64,
    increment_abs: f64,
    sensor_origin: Point2<f64>,
    full_turn: bool,
}

impl<'a> Beams<'a> {
    fn new(free_space: &'a FreeSpace) -> Self {
        let ranges = free_space.ranges();
        let increment_rad = f64::from(free_space.angle_increment_rad);
        let angle_first_rad =
            f64::from(free_space.sensor_yaw_rad) + f64::from(free_space.angle_min_rad);
        let (s0, c0) = angle_first_rad.sin_cos();
        let (si, ci) = increment_rad.sin_cos();
        let increment_abs = increment_rad.abs().max(f64::MIN_POSITIVE);
        Self {
            ranges,
            count: ranges.len(),
            range_max_m: f64::from(free_space.range_max_m),
            first: Vector2::new(c0, s0),
            step: Vector2::new(ci, si),
            angle_first_rad,
            increment_rad,
            increment_abs,
            sensor_origin: Point2::new(
                f64::from(free_space.sensor_x_m),
                f64::from(free_space.sensor_y_m),
            ),
            full_turn: ranges.len() as f64 * increment_abs >= TAU - 1e-3,
        }
    }

    /// Bearing (rad, base frame, from the sensor) and unit direction of a beam.
    fn direction(&self, beam: usize) -> (f64, Vector2<f64>) {
        let bearing = self.angle_first_rad + beam as f64 * self.increment_rad;
        let (s, c) = bearing.sin_cos();
        (bearing, Vector2::new(c, s))
    }

    /// The obstacle points (beams whose free range ends before the maximum),
    /// in the base frame. Directions advance by rotation, with no
    /// trigonometry per beam.
    fn points(&self) -> impl Iterator<Item = Point2<f64>> + '_ {
        let limit = self.range_max_m * (1.0 - 1e-6);
        self.ranges
            .iter()
            .scan(self.first, move |direction, &range| {
                let current = *direction;
                *direction = Vector2::new(
                    current.x * self.step.x - current.y * self.step.y,
                    current.x * self.step.y + current.y * self.step.x,
                );
                Some((current, f64::from(range)))
            })
            .filter(move |&(_, range)| range < limit)
            .map(move |(direction, range)| self.sensor_origin + direction * range)
    }

    /// Maximal runs of beams freer than `depth`; for a full turn a run may
    /// wrap around from the last beam to the first.
    fn gaps(&self, depth: f64) -> impl Iterator<Item = Gap> + '_ {
        let open = move |i: usize| f64::from(self.ranges[i]) > depth;
        let all_open = self.count > 0 && (0..self.count).all(open);
        // Start scanning just after a closed beam so wrapped runs stay whole.
        let offset = if self.full_turn {
            (0..self.count).find(|&i| !open(i)).map_or(0, |i| i + 1)
        } else {
            0
        };
        let count = self.count;
        let mut position = 0;
        std::iter::from_fn(move || {
            if all_open {
                // Everything is free: one gap, reported once.
                return (std::mem::replace(&mut position, count + 1) == 0).then_some(Gap {
                    start: 0,
                    len: count,
                });
            }
            while position < count && !open((offset + position) % count) {
                position += 1;
            }
            if position >= count {
                return None;
            }
            let start = position;
            while position < count && open((offset + position) % count) {
                position += 1;
            }
            Some(Gap {
                start: (offset + start) % count,
                len: position - start,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Zeroable;

    /// A 360-beam full-turn free space with every beam free to `range`.
    fn open_space(range: f32) -> FreeSpace {
        let mut fs = FreeSpace::zeroed();
        fs.beam_count = 360;
        fs.angle_min_rad = -std::f32::consts::PI;
        fs.angle_increment_rad = std::f32::consts::TAU / 360.0;
        fs.range_max_m = 8.0;
        fs.free_range_m[..360].fill(range);
        fs
    }

    #[test]
    fn gaps_wrap_around_a_full_turn() {
        let mut fs = open_space(8.0);
        fs.free_range_m[100..110].fill(0.5);
        let beams = Beams::new(&fs);
        let gaps: Vec<Gap> = beams.gaps(1.0).collect();
        assert_eq!(
            gaps,
            vec![Gap {
                start: 110,
                len: 350
            }]
        );
    }

    /// The gap point by pricing every beam of every gap, as ALGORITHM.md words it.
    fn brute_force_gap_point(
        steering: &Steering,
        beams: &Beams,
        waypoint_base: Point2<f64>,
    ) -> Option<Point2<f64>> {
        let depth = steering.config.gap_depth_m;
        let half_width = steering.half_width_m();
        let inset_beams =
            ((half_width / depth).min(1.0).asin() / beams.increment_abs).ceil() as usize;
        let mut best: Option<(f64, Point2<f64>)> = None;
        for gap in beams.gaps(depth) {
            let width_rad = gap.len as f64 * beams.increment_abs;
            if 2.0 * depth * (width_rad.min(PI) / 2.0).sin() <= 2.0 * half_width {
                continue;
            }
            let candidates = if gap.len > 2 * inset_beams {
                inset_beams..gap.len - inset_beams
            } else {
                gap.len / 2..gap.len / 2 + 1
            };
            for offset in candidates {
                let priced = steering.price_gap_point(beams, gap.start + offset, waypoint_base);
                if best.is_none_or(|(c, _)| priced.0 < c) {
                    best = Some(priced);
                }
            }
        }
        best.map(|(_, point)| point)
    }

    #[test]
    fn pricing_only_the_nearest_beams_finds_the_same_gap_point_as_pricing_all() {
        let steering = Steering::new(SteeringConfig::default(), RobotParams::default());
        let mut seed = 12345u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as f64 / (1u64 << 31) as f64
        };
        for _ in 0..300 {
            let mut fs = open_space(8.0);
            for _ in 0..(next() * 6.0) as usize {
                let from = (next() * 360.0) as usize;
                let len = 1 + (next() * 60.0) as usize;
                let range = (0.3 + next() * 3.0) as f32;
                for k in from..from + len {
                    fs.free_range_m[k % 360] = range;
                }
            }
            let beams = Beams::new(&fs);
            let angle = next() * TAU;
            let distance = 0.5 + next() * 6.0;
            let waypoint = Point2::new(distance * angle.cos(), distance * angle.sin());
            assert_eq!(
                steering.best_gap_point(&beams, waypoint),
                brute_force_gap_point(&steering, &beams, waypoint)
            );
        }
    }

    #[test]
    fn an_all_free_scan_is_one_gap() {
        let fs = open_space(8.0);
        let gaps: Vec<Gap> = Beams::new(&fs).gaps(1.0).collect();
        assert_eq!(gaps, vec![Gap { start: 0, len: 360 }]);
    }
}

//! Detours round traffic (beyond the paper): a via point that takes the
//! robot round the ends of the lanes it would otherwise have to cross.
//!
//! ALGORITHM.md section 3 chooses a local target from the free space of one
//! scan; ALGORITHM.md 2b notes that waiting for crossing traffic freezes the
//! robot once there is enough of it, and that detours are the way out. The
//! lanes of [`crate::planning::traffic`] say where the traffic is: each is a stretch
//! of line that walkers walk back and forth, so a route that passes beyond
//! a lane's end never meets its walkers, while one that crosses it has to
//! find a moment when the walker is elsewhere. So the route to the waypoint
//! is priced as its length plus `crossing_cost_m` for every lane it crosses,
//! and the candidates are the straight line and the lines through a point
//! just beyond each end of each lane. The cheapest becomes the target the
//! robot heads for instead of the waypoint (until it gets there), when it
//! beats the route in use by `hysteresis_m`; it is priced again every
//! `replan_period_s`.
//!
//! A via point in or behind a wall, a box or anything else the scan sees
//! would be no detour: one is taken only if the scan sees past it and the
//! robot's footprint, driven straight there, keeps `clearance_m` from every
//! scan point on the way and at the via point itself. A via point in use is
//! checked again on every scan; once it is blocked it is dropped and the
//! routes are priced again at once, so another detour (or the straight
//! route) replaces it.

use ipc_types::FreeSpace;
use nalgebra::{Point2, Vector2};

use crate::geometry::{Pose2, wrap_angle};
use crate::planning::traffic::{Lane, Traffic};
use crate::scan_points::ScanPoints;
use crate::scan_points::swept_path_touches;

/// Parameters of the detour planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteParams {
    /// Whether detours are planned at all.
    pub enabled: bool,
    /// Price of crossing one lane, in metres of route.
    pub crossing_cost_m: f64,
    /// A new route must be cheaper than the one in use by this much, m.
    pub hysteresis_m: f64,
    /// Time between pricings, s.
    pub replan_period_s: f64,
    /// Room kept between the robot and a lane's walkers when passing its
    /// end, on top of both radii, m.
    pub clearance_m: f64,
    /// A via point counts as reached within this distance, m.
    pub reached_m: f64,
    /// Radius of the robot, m.
    pub robot_radius_m: f64,
}

/// The detour in use, if any.
#[derive(Debug, Clone)]
pub struct Route {
    params: RouteParams,
    via: Option<Point2<f64>>,
    waypoint: Option<Point2<f64>>,
    last_priced_s: Option<f64>,
    /// This scan's points, for the checks that a via point is free.
    scan_points: ScanPoints,
}

impl Route {
    /// No detour yet.
    pub fn new(params: RouteParams) -> Self {
        Self {
            params,
            via: None,
            waypoint: None,
            last_priced_s: None,
            scan_points: ScanPoints::new(),
        }
    }

    /// The via point in use, if any.
    pub fn via(&self) -> Option<Point2<f64>> {
        self.via
    }

    /// Where to head for now on the way to `waypoint`: the via point of the
    /// cheapest route, or the waypoint itself. `free_space` was seen from
    /// `scan_pose`; `time_s` is the scan's time.
    pub fn target(
        &mut self,
        position: Point2<f64>,
        waypoint: Point2<f64>,
        traffic: &Traffic,
        free_space: &FreeSpace,
        scan_pose: &Pose2,
        time_s: f64,
    ) -> Point2<f64> {
        if !self.params.enabled {
            return waypoint;
        }
        if self.waypoint != Some(waypoint) {
            self.waypoint = Some(waypoint);
            self.via = None;
            self.last_priced_s = None;
        }
        if self
            .via
            .is_some_and(|via| (via - position).norm() <= self.params.reached_m)
        {
            self.via = None;
            self.last_priced_s = None;
        }
        let range_m = f64::from(free_space.range_max_m);
        self.scan_points.load(
            free_space,
            scan_pose,
            position,
            range_m.min(MAX_CHECK_RANGE_M),
        );
        if self
            .via
            .is_some_and(|via| !self.is_free_to(free_space, scan_pose, position, via))
        {
            // Blocked now: another route replaces it at once.
            self.via = None;
            self.last_priced_s = None;
        }
        let due = self
            .last_priced_s
            .is_none_or(|last| time_s - last >= self.params.replan_period_s);
        if due {
            self.last_priced_s = Some(time_s);
            self.price(position, waypoint, traffic, free_space, scan_pose);
        }
        self.via.unwrap_or(waypoint)
    }

    /// Prices the routes and keeps the cheapest, if it beats the one in use.
    fn price(
        &mut self,
        position: Point2<f64>,
        waypoint: Point2<f64>,
        traffic: &Traffic,
        free_space: &FreeSpace,
        scan_pose: &Pose2,
    ) {
        let lanes = traffic.lanes();
        let extension = traffic.params().extension_m;
        let cost_via = |via: Option<Point2<f64>>| -> f64 {
            match via {
                None => self.leg_cost(position, waypoint, lanes, extension),
                Some(via) => {
                    self.leg_cost(position, via, lanes, extension)
                        + self.leg_cost(via, waypoint, lanes, extension)
                }
            }
        };
        let current = cost_via(self.via);
        let mut best: (f64, Option<Point2<f64>>) = (cost_via(None), None);
        for lane in lanes.iter().filter(|lane| lane.is_established()) {
            let margin = lane.radius_m + self.params.robot_radius_m + self.params.clearance_m;
            for (end, outward) in [
                (lane.low_limit_m(extension), -1.0),
                (lane.high_limit_m(extension), 1.0),
            ] {
                let via = lane.point_at(end + outward * margin);
                if (via - position).norm() <= self.params.reached_m
                    || !self.is_free_to(free_space, scan_pose, position, via)
                {
                    continue;
                }
                let cost = cost_via(Some(via));
                if cost < best.0 {
                    best = (cost, Some(via));
                }
            }
        }
        if best.0 < current - self.params.hysteresis_m {
            self.via = best.1;
        }
    }

    /// Whether the robot at `position` can drive straight to `via`: the scan
    /// sees past it, and the footprint, swept there, keeps `clearance_m`
    /// from every scan point (see [`swept_path_touches`]).
    fn is_free_to(
        &self,
        free_space: &FreeSpace,
        scan_pose: &Pose2,
        position: Point2<f64>,
        via: Point2<f64>,
    ) -> bool {
        let clear = self.params.robot_radius_m + self.params.clearance_m;
        sees_free_to(free_space, scan_pose, via, clear)
            && !swept_path_touches(&[position, via], self.scan_points.points(), clear)
    }

    /// Length of the leg from `from` to `to` plus the price of the lanes it
    /// crosses (not those `from` already stands in).
    fn leg_cost(&self, from: Point2<f64>, to: Point2<f64>, lanes: &[Lane], extension: f64) -> f64 {
        let crossings = lanes
            .iter()
            .filter(|lane| lane.is_established())
            .filter(|lane| {
                let reach = lane.radius_m + self.params.robot_radius_m + self.params.clearance_m;
                let low = lane.point_at(lane.low_limit_m(extension));
                let high = lane.point_at(lane.high_limit_m(extension));
                segment_distance(from, to, low, high) < reach
                    && point_segment_distance(from, low, high) >= reach
            })
            .count();
        (to - from).norm() + self.params.crossing_cost_m * crossings as f64
    }
}

/// Farthest a scan point is kept for the via-point checks, m.
const MAX_CHECK_RANGE_M: f64 = 10.0;

/// Whether the scan sees free space from the robot out to `beyond_m` past
/// `point` (the widest of the beams within a few degrees of its bearing
/// reaches so far): a via point must be seen, not guessed behind a wall.
fn sees_free_to(
    free_space: &FreeSpace,
    scan_pose: &Pose2,
    point: Point2<f64>,
    beyond_m: f64,
) -> bool {
    let ranges = free_space.ranges();
    let n = ranges.len();
    let increment = f64::from(free_space.angle_increment_rad);
    if n == 0 || increment == 0.0 {
        return false;
    }
    let sensor = scan_pose.compose(&Pose2::new(
        f64::from(free_space.sensor_x_m),
        f64::from(free_space.sensor_y_m),
        f64::from(free_space.sensor_yaw_rad),
    ));
    let offset = point - sensor.position();
    let distance = offset.norm();
    let bearing = offset.y.atan2(offset.x) - sensor.yaw_rad - f64::from(free_space.angle_min_rad);
    let full_turn = n as f64 * increment.abs() >= std::f64::consts::TAU - 1e-3;
    let relative = if full_turn {
        wrap_angle(bearing).rem_euclid(std::f64::consts::TAU)
    } else {
        wrap_angle(bearing)
    };
    let centre = (relative / increment).round() as i64;
    let spread = (3f64.to_radians() / increment.abs()).ceil() as i64;
    (centre - spread..=centre + spread)
        .filter_map(|i| {
            if full_turn {
                Some(i.rem_euclid(n as i64) as usize)
            } else {
                usize::try_from(i).ok().filter(|&i| i < n)
            }
        })
        .any(|i| f64::from(ranges[i]) >= distance + beyond_m)
}

/// Distance from `p` to the segment `a`-`b`, m.
fn point_segment_distance(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    let ab: Vector2<f64> = b - a;
    let length_sq = ab.norm_squared();
    let t = if length_sq > 0.0 {
        ((p - a).dot(&ab) / length_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Distance between the segments `a`-`b` and `c`-`d`, m.
fn segment_distance(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>, d: Point2<f64>) -> f64 {
    let cross = |o: Point2<f64>, p: Point2<f64>, q: Point2<f64>| {
        (p - o).x * (q - o).y - (p - o).y * (q - o).x
    };
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    point_segment_distance(a, c, d)
        .min(point_segment_distance(b, c, d))
        .min(point_segment_distance(c, a, b))
        .min(point_segment_distance(d, a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_segments_are_at_distance_zero() {
        let d = segment_distance(
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(1.0, -1.0),
            Point2::new(1.0, 1.0),
        );
        assert_eq!(d, 0.0);
        let apart = segment_distance(
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(3.0, -1.0),
            Point2::new(3.0, 1.0),
        );
        assert!((apart - 1.0).abs() < 1e-12);
    }
}

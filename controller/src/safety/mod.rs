//! The safety supervisor (ALGORITHM.md section 2b, beyond the paper): only speeds
//! from which the robot can still stop before any tracked obstacle could
//! reach it.
//!
//! This is passive safety: if a contact comes, the robot is standing when it
//! does (ALGORITHM.md section 4 counts that as the obstacle's doing). A speed `v`
//! is safe when the robot, holding `v` for the reaction time `t_r` and then
//! braking at `a_brake`, stays clear of every place each obstacle could be
//! at each instant of that manoeuvre. Where an obstacle could be is its
//! *reach*, one of three models ([`ObstacleSpeed`]):
//!
//! - `worst-case` (ALGORITHM.md): a disc growing at `v_obs_max` in every
//!   direction for every moving track;
//! - `estimated`: the same disc growing at the track's estimated speed plus
//!   `speed_margin_m_s`;
//! - `predicted` (the default): a capsule along the track's line of travel:
//!   it may keep going at its estimated speed or turn back at any moment
//!   (walkers on straight paths reverse without warning), and it widens at
//!   `speed_margin_m_s` for the error in speed and heading. An obstacle
//!   cannot be anywhere in a 1.5 m/s disc at once; along its line, it can.
//!
//! For the disc models the bound has the closed form of ALGORITHM.md 2b,
//! `clearance > v*t_r + v^2/(2*a_brake) + v_obs*(t_r + v/a_brake)`; the
//! capsule is checked at instants of the manoeuvre. Tracks too young to have
//! a velocity, and (with `unclassified_as_moving`) tracks not yet seen whole
//! for a motion window with no usable velocity, get the worst-case disc;
//! a walker who stopped stands still, as a disc. A track known to be static
//! (classified, never moved) has no reach of its own: it is the scan points
//! it is made of, checked like every other piece of structure below. A disc
//! round a thin wall stub or a box's side would reach half its length out
//! from it, across the doorway beside it.
//!
//! Static structure bounds the speed too, whether or not it became a track
//! (ALGORITHM.md 2b): every point of the scan's free space (its nearest return
//! per beam) is an obstacle the robot's footprint, swept along the
//! manoeuvre, must not reach. The manoeuvre is the command itself: the
//! wheels keep their speeds for `command_latency_s` (the scan's age when the
//! command reaches them), then take the commanded wheel speeds until
//! `reaction_time_s`, then brake, each wheel at `a_brake`, so an arc keeps
//! turning while it stops ([`Supervisor::is_safe_wheels`];
//! [`Supervisor::is_safe`] for straight motion). The path comes from the one
//! forward model of [`crate::drive`].

mod config;
mod reach;

use ipc_types::{Track, TrackedObstacles};
use nalgebra::{Point2, Vector2};

use crate::drive::DriveModel;
use crate::geometry::{Pose2, RobotState};
use crate::planning::traffic::Traffic;
use crate::robot::RobotParams;
use crate::scan_points::{ScanPoints, swept_path_touches};

pub use config::{ObstacleSpeed, SupervisorConfig};
pub use reach::Reach;
use reach::lane_reach;

/// Below this forward speed the robot stands (ALGORITHM.md section 4), m/s.
pub const STANDING_M_S: f64 = 0.02;
/// Time step of the braking path, s.
const BRAKE_SAMPLE_S: f64 = 0.05;
/// Most samples of a braking path: enough to stop from any wheel speed the
/// drive allows at any braking deceleration and reaction time it validates.
const BRAKE_SAMPLES: usize = 128;

/// The speeds the supervisor allows.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    robot_radius_m: f64,
    brake_decel_m_s2: f64,
    drive: DriveModel,
    /// This cycle's reach of every track that has one (see
    /// [`Supervisor::reach`]).
    reach: Vec<Reach>,
    /// This cycle's scan points near the robot (odometry frame).
    scan_points: ScanPoints,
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
            drive: DriveModel::new(robot, brake_decel_m_s2),
            reach: Vec::with_capacity(ipc_types::MAX_TRACKS),
            scan_points: ScanPoints::new(),
        }
    }

    /// Keeps this cycle's scan points (the free space's ends, seen from
    /// `scan_pose`) within what any manoeuvre of the drive could reach from
    /// `position`; call with [`Supervisor::update`].
    pub fn update_scan(
        &mut self,
        free_space: &ipc_types::FreeSpace,
        scan_pose: &Pose2,
        position: Point2<f64>,
    ) {
        let v = self.drive.max_wheel_speed_m_s;
        let reach = v * self.config.reaction_time_s
            + v * v / (2.0 * self.brake_decel_m_s2)
            + self.robot_radius_m
            + self.config.standoff_m
            + self.config.static_margin_m
            + 0.2;
        self.scan_points
            .load(free_space, scan_pose, position, reach);
    }

    /// The scan points of the last [`Supervisor::update_scan`], m.
    pub fn scan_points(&self) -> &[Point2<f64>] {
        self.scan_points.points()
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

    /// Where `track` may get to, by the configured model, knowing the lanes
    /// of `traffic`; `None` for a track known to be static (classified and
    /// never moved), which is only its scan points.
    pub fn reach(&self, track: &Track, traffic: &Traffic) -> Option<Reach> {
        self.reach_on(track, traffic, traffic.lane_of(track))
    }

    /// [`Supervisor::reach`] with the track's lane already found.
    fn reach_on(&self, track: &Track, traffic: &Traffic, lane: Option<usize>) -> Option<Reach> {
        let young = track.age_scans < self.config.min_track_age_scans;
        let unproven = self.config.unclassified_as_moving && !track.is_classified();
        if !track.is_moving() && !unproven {
            let center = Point2::new(track.x_m, track.y_m);
            return track
                .is_walker()
                .then(|| Reach::disc(center, track.radius_m, 0.0));
        }
        Some(self.moving_reach(track, lane, traffic, young))
    }

    /// The reach of a track that may move.
    fn moving_reach(
        &self,
        track: &Track,
        lane: Option<usize>,
        traffic: &Traffic,
        young: bool,
    ) -> Reach {
        let center = Point2::new(track.x_m, track.y_m);
        let velocity = Vector2::new(track.vx_m_s, track.vy_m_s);
        let speed = velocity.norm();
        let radius = track.radius_m;
        let margin = self.config.speed_margin_m_s;
        let v_max = self.config.v_obs_max_m_s;
        match self.config.obstacle_speed {
            ObstacleSpeed::WorstCase => Reach::disc(center, radius, v_max),
            _ if young && lane.is_none() => Reach::disc(center, radius, v_max),
            ObstacleSpeed::Estimated => Reach::disc(center, radius, (speed + margin).min(v_max)),
            ObstacleSpeed::Predicted => match lane {
                Some(index) => {
                    let lane = &traffic.lanes()[index];
                    lane_reach(lane, track, margin, v_max, young)
                }
                None => match velocity.try_normalize(1e-9) {
                    Some(direction) => {
                        Reach::line(center, radius, direction, speed.min(v_max), margin)
                    }
                    None => Reach::disc(center, radius, margin),
                },
            },
        }
    }

    /// Computes this cycle's reach of every track (`traffic` updated with
    /// the same tracks); call before [`Supervisor::is_safe`].
    pub fn update(&mut self, tracks: &[Track], traffic: &Traffic) {
        self.reach.clear();
        for (index, track) in tracks.iter().enumerate() {
            if let Some(reach) = self.reach_on(track, traffic, traffic.lane_of_track(index)) {
                self.reach.push(reach);
            }
        }
    }

    /// The reach of every track that has one, as computed by the last
    /// [`Supervisor::update`].
    pub fn reaches(&self) -> &[Reach] {
        &self.reach
    }

    /// Whether commanding the signed speed `v_m_s` along the robot's heading
    /// (both wheels at `v_m_s`) is safe; see [`Supervisor::is_safe_wheels`].
    pub fn is_safe(&self, robot: &RobotState, v_m_s: f64) -> bool {
        self.is_safe_wheels(robot, v_m_s, v_m_s)
    }

    /// Whether commanding the wheel speeds `left_m_s`, `right_m_s` is safe:
    /// the wheels keeping their speeds for the command latency, then
    /// taking the command until the reaction time, then braking until the
    /// robot stands keeps the robot clear of every reach of the last
    /// [`Supervisor::update`] at each instant, and its swept footprint
    /// clear of every point of the last [`Supervisor::update_scan`] (a point
    /// already nearer than that may not come nearer). Always true when the
    /// supervisor is off.
    pub fn is_safe_wheels(&self, robot: &RobotState, left_m_s: f64, right_m_s: f64) -> bool {
        if !self.config.enabled {
            return true;
        }
        let (times, positions, count) = self.braking_path(robot, left_m_s, right_m_s);
        let stop_s = times[count - 1];
        let start = robot.pose.position();
        let max_travel = positions[..count]
            .iter()
            .map(|p| (p - start).norm())
            .fold(0.0, f64::max);
        let reach_robot = self.robot_radius_m + self.config.standoff_m;
        for reach in &self.reach {
            // Skip what cannot get near during the manoeuvre.
            let far = (reach.center - start).norm()
                - reach.radius_m
                - reach_robot
                - max_travel
                - reach.top_speed_m_s() * stop_s;
            if far > 0.0 {
                continue;
            }
            for (&t, &position) in times[..count].iter().zip(&positions[..count]) {
                if reach.clearance_at(position, t) <= reach_robot {
                    return false;
                }
            }
        }
        let clear = reach_robot + self.config.static_margin_m;
        !swept_path_touches(&positions[..count], self.scan_points.points(), clear)
    }

    /// The robot's path when its wheels keep their speeds for the command
    /// latency, take `left_m_s`, `right_m_s` until the reaction time and
    /// then brake until it stands (forward speed at most [`STANDING_M_S`]):
    /// times and positions, every [`BRAKE_SAMPLE_S`], and how many. Each
    /// wheel changes speed at `a_brake` at most, so a robot braking out of a
    /// turn takes as long as its faster wheel, and it keeps turning on the way.
    fn braking_path(
        &self,
        robot: &RobotState,
        left_m_s: f64,
        right_m_s: f64,
    ) -> ([f64; BRAKE_SAMPLES], [Point2<f64>; BRAKE_SAMPLES], usize) {
        let t_r = self.config.reaction_time_s;
        let latency = self.config.command_latency_s;
        let dt = BRAKE_SAMPLE_S;
        let mut state = self.drive.start(robot);
        let (kept_left, kept_right) = (state.left_m_s, state.right_m_s);
        let mut times = [0.0; BRAKE_SAMPLES];
        let mut positions = [state.position; BRAKE_SAMPLES];
        let mut count = 1;
        let mut t = 0.0;
        while count < BRAKE_SAMPLES {
            let holding = t < t_r - 1e-9;
            if !holding && state.v_m_s().abs() <= STANDING_M_S {
                break;
            }
            // A step never straddles the end of the latency or of the
            // reaction time.
            let (step, left, right) = if t < latency - 1e-9 {
                ((latency - t).min(dt), kept_left, kept_right)
            } else if holding {
                ((t_r - t).min(dt), left_m_s, right_m_s)
            } else {
                (dt, 0.0, 0.0)
            };
            self.drive.step(&mut state, left, right, step);
            t += step;
            times[count] = t;
            positions[count] = state.position;
            count += 1;
        }
        (times, positions, count)
    }

    /// The largest forward speed, at most `v_max_m_s`, that
    /// [`Supervisor::is_safe`] allows, to the nearest of `steps` equal steps
    /// (0 when none is safe); infinite when the supervisor is off.
    pub fn forward_cap(&self, robot: &RobotState, v_max_m_s: f64, steps: u32) -> f64 {
        if !self.config.enabled {
            return f64::INFINITY;
        }
        (0..=steps)
            .rev()
            .map(|k| v_max_m_s * f64::from(k) / f64::from(steps.max(1)))
            .find(|&v| self.is_safe(robot, v))
            .unwrap_or(0.0)
    }

    /// The largest speed up to `v_max_m_s` the supervisor allows straight
    /// ahead, m/s (`v_max_m_s` itself when it is off): ALGORITHM.md 2b's closed
    /// form for the disc models, the capsule checked by bisection for
    /// `predicted`, against the tracks the last [`Supervisor::update`] saw.
    pub fn cap(&self, robot: &RobotState, v_max_m_s: f64) -> f64 {
        if !self.config.enabled {
            return v_max_m_s;
        }
        match self.config.obstacle_speed {
            ObstacleSpeed::WorstCase | ObstacleSpeed::Estimated => {
                self.speed_cap(robot.pose.position()).min(v_max_m_s)
            }
            ObstacleSpeed::Predicted => {
                if self.is_safe(robot, v_max_m_s) {
                    return v_max_m_s;
                }
                let (mut low, mut high) = (0.0, v_max_m_s);
                for _ in 0..6 {
                    let mid = 0.5 * (low + high);
                    if self.is_safe(robot, mid) {
                        low = mid;
                    } else {
                        high = mid;
                    }
                }
                low
            }
        }
    }

    /// The speed cap of ALGORITHM.md 2b in its closed form for the disc models, m/s:
    /// infinite when the supervisor is off or nothing is tracked, 0 when an
    /// obstacle is already too close. Uses the disc of [`Supervisor::reach`]
    /// (a line counts as a disc growing at its top speed) of the tracks the
    /// last [`Supervisor::update`] saw; static structure is left to the
    /// swept check of [`Supervisor::is_safe_wheels`].
    pub fn speed_cap(&self, robot_position: Point2<f64>) -> f64 {
        if !self.config.enabled {
            return f64::INFINITY;
        }
        self.reach
            .iter()
            .map(|reach| {
                let clearance = (reach.center - robot_position).norm()
                    - self.robot_radius_m
                    - reach.radius_m
                    - self.config.standoff_m;
                self.cap_for(clearance, reach.top_speed_m_s())
            })
            .fold(f64::INFINITY, f64::min)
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
    use ipc_types::TRACK_SEEN;

    fn supervisor() -> Supervisor {
        Supervisor::new(SupervisorConfig::default(), &RobotParams::default())
    }

    fn no_lanes() -> Traffic {
        Traffic::new(SupervisorConfig::default().traffic_params())
    }

    fn walker(x: f64, y: f64, vx: f64, vy: f64) -> Track {
        crate::test_support::walker(x, y, vx, vy, 50)
    }

    fn robot(v: f64) -> RobotState {
        crate::test_support::robot_at_origin(v)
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

    #[test]
    fn a_walker_passing_beside_the_line_does_not_stop_the_robot() {
        // 1.2 m to the left, walking parallel at 1.5 m/s: its line never comes near.
        let mut s = supervisor();
        s.update(&[walker(0.5, 1.2, 1.5, 0.0)], &no_lanes());
        assert!(s.is_safe(&robot(0.5), 0.7));
        // The worst-case disc would have stopped it.
        let mut worst = Supervisor::new(
            SupervisorConfig {
                obstacle_speed: ObstacleSpeed::WorstCase,
                ..SupervisorConfig::default()
            },
            &RobotParams::default(),
        );
        worst.update(&[walker(0.5, 1.2, 1.5, 0.0)], &no_lanes());
        assert!(!worst.is_safe(&robot(0.5), 0.7));
    }

    #[test]
    fn a_walker_that_just_crossed_may_turn_back_so_the_robot_waits_behind_it() {
        // Crossed the robot's line 0.2 m ahead and walks away to the left:
        // it may reverse into the robot's way.
        let mut s = supervisor();
        s.update(&[walker(0.6, 0.5, 0.0, 1.0)], &no_lanes());
        assert!(!s.is_safe(&robot(0.5), 0.7));
        assert!(s.is_safe(&robot(0.0), 0.0));
    }

    #[test]
    fn a_young_track_gets_the_worst_case_disc() {
        let mut young = walker(1.5, 0.0, 0.0, 0.0);
        young.age_scans = 1;
        young.flags = TRACK_SEEN;
        let s = supervisor();
        assert_eq!(
            s.reach(&young, &no_lanes()).map(|r| r.growth_m_s),
            Some(1.5)
        );
    }

    /// A full-turn scan of 360 beams from the origin of a wall along x = `x_m`.
    fn wall_ahead(x_m: f64) -> ipc_types::FreeSpace {
        use ipc_types::Zeroable;
        let mut fs = ipc_types::FreeSpace::zeroed();
        fs.beam_count = 360;
        fs.angle_min_rad = -std::f32::consts::PI;
        fs.angle_increment_rad = std::f32::consts::TAU / 360.0;
        fs.range_max_m = 8.0;
        for (i, range) in fs.free_range_m[..360].iter_mut().enumerate() {
            let angle = -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 360.0;
            let cos = angle.cos();
            *range = if cos > 1e-3 {
                (x_m / cos).min(8.0) as f32
            } else {
                8.0
            };
        }
        fs
    }

    fn with_wall(x_m: f64) -> Supervisor {
        let mut s = supervisor();
        s.update(&[], &no_lanes());
        s.update_scan(&wall_ahead(x_m), &Pose2::default(), Point2::origin());
        s
    }

    #[test]
    fn a_wall_ahead_bounds_the_speed_so_the_robot_stops_before_it() {
        // From 0.7 m/s: 0.07 m of reaction and 0.245 m of braking, plus the
        // 0.2 m radius and 0.03 m margin, is more than 0.5 m; braking at
        // once (after the 0.02 s latency) is not.
        let s = with_wall(0.5);
        assert!(!s.is_safe(&robot(0.7), 0.7));
        assert!(s.is_safe(&robot(0.7), 0.0));
        assert!(with_wall(3.0).is_safe(&robot(0.7), 0.7));
    }

    #[test]
    fn an_arc_into_a_wall_is_capped_but_turning_in_place_beside_it_is_not() {
        // Heading along the wall at x = 0.3, arcing right towards it: the
        // arc, braked, ends 0.13 m to the right, its edge beyond the wall.
        let arcing = RobotState {
            pose: Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            v_m_s: 0.7,
            omega_rad_s: -2.0,
        };
        assert!(!with_wall(0.3).is_safe_wheels(&arcing, 1.0, 0.4));
        assert!(with_wall(3.0).is_safe_wheels(&arcing, 1.0, 0.4));
        // Already nearer than the clearance: turning in place and backing
        // away are allowed, creeping on is not.
        let close = with_wall(0.22);
        assert!(close.is_safe_wheels(&robot(0.0), -0.3, 0.3));
        assert!(close.is_safe_wheels(&robot(0.0), -0.2, -0.2));
        assert!(!close.is_safe_wheels(&robot(0.0), 0.2, 0.2));
    }

    #[test]
    fn switched_off_every_speed_is_safe() {
        let mut s = Supervisor::new(
            SupervisorConfig {
                enabled: false,
                ..SupervisorConfig::default()
            },
            &RobotParams::default(),
        );
        s.update(&[walker(0.5, 0.0, -1.0, 0.0)], &no_lanes());
        assert!(s.is_safe(&robot(0.7), 0.7));
        assert_eq!(s.forward_cap(&robot(0.7), 0.7, 10), f64::INFINITY);
    }
}

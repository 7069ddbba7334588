//! The crossing planner (beyond the paper): before the robot commits to a
//! direction and a speed, it rolls a handful of candidate motions a few
//! seconds ahead against the tracked obstacles' predicted paths and keeps
//! the best one that stays clear, so that it crosses traffic behind the
//! walkers, goes round them, or waits outside their lanes instead of
//! stopping in them.
//!
//! The paper's controller reacts to the major obstacle's distance and
//! closing speed now; the safety supervisor guarantees a stop before any
//! obstacle can reach the robot. Neither asks *where* the robot will stand
//! when it stops, and in traffic that is most often inside the lane of the
//! obstacle it stopped for, where the walker comes back through it.
//!
//! The candidates are the paper's own choice first (the local target of
//! ALGORITHM.md section 3 at the fuzzy speed), then headings fanned out around it
//! at a few speeds, standing still, and backing off. Each is rolled out with
//! the drive's wheel-speed and acceleration limits and Eq. 1's steering over
//! `horizon_s`, the obstacles moving at their estimated velocities, their
//! discs growing at `clearance_growth_m_s` for the error of the prediction.
//! A candidate is *clear* when it keeps `min_clearance_m` over the horizon,
//! its swept footprint reaches no point of the scan that is not a moving
//! obstacle (walls, boxes, pillars, anything standing, tracked or not), and,
//! if it ends standing, its place stays clear for `wait_horizon_s` more. A
//! candidate that would reach such a point is taken at most as far as it
//! can brake and stand short of it, like one that would meet a walker;
//! where a walker is predicted to walk into it standing there, only as far
//! as the earliest place from which it can brake and stand out of every
//! walker's predicted way (it gets out of the way: on, back or along). The
//! roll-outs and the braking paths use the drive's forward model of
//! [`crate::drive`], the supervisor's. A candidate the supervisor does not
//! allow is never taken; the supervisor judges the candidate's own first
//! command (Eq. 1's wheel speeds towards its heading), so a turn away from
//! what is ahead is not refused for what driving straight on would meet.
//!
//! The choice, in order: the clear candidates no faster than the fuzzy speed
//! (so the paper's speed law stays an upper bound wherever it is safe), then
//! any clear candidate, each by progress towards the waypoint less a cost
//! for turning away from the local target; when none is clear, the one that
//! meets an obstacle latest. Every buffer is sized in [`Crossing::new`].

mod config;
mod movers;
mod rollout;

use std::f64::consts::PI;

use ipc_types::{FreeSpace, MAX_TRACKS, Track};
use nalgebra::{Point2, Vector2};

use crate::drive::DriveModel;
use crate::geometry::{Pose2, RobotState, wrap_angle};
use crate::planning::traffic::Traffic;
use crate::robot::RobotParams;
use crate::safety::{STANDING_M_S, Supervisor};
use crate::scan_points::ScanPoints;

pub use config::CrossingConfig;
use movers::{Mover, MoverFrame};
use rollout::Wait;

/// Longest roll-out, in steps.
const MAX_STEPS: usize = 64;
/// Most headings fanned out around the local target.
const MAX_HEADINGS: u32 = 32;
/// Speeds whose safety one cycle remembers: standing, backing off, the
/// fuzzy speed and up to 21 steps.
const SAFE_SLOTS: usize = 24;
/// Most candidates a cycle tries.
const MAX_CANDIDATES: usize = 160;

/// What the planner chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The point to steer towards (odometry frame), m.
    pub target: Point2<f64>,
    /// Signed speed, m/s: negative backs off straight along the heading.
    pub v_m_s: f64,
    /// Whether this is the paper's own choice (local target, fuzzy speed or slower).
    pub nominal: bool,
    /// Whether the choice is clear over the horizon (else it is the one
    /// that meets an obstacle latest).
    pub clear: bool,
    /// The fastest forward candidate the supervisor allowed (of those
    /// tried, on any heading), m/s.
    pub v_cap_m_s: f64,
    /// When the choice is predicted to meet an obstacle, s (infinite if
    /// never within the horizon).
    pub hit_s: f64,
}

/// A motion to try: steer towards `heading_rad` at `v_m_s` (backing off
/// straight when negative).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    heading_rad: f64,
    /// Where to steer (the local target itself for the paper's heading).
    target: Point2<f64>,
    v_m_s: f64,
    /// Which of [`Search::safe`] holds the supervisor's word on `v_m_s`.
    slot: usize,
    /// How far it turns from the local target's bearing, rad.
    turn_rad: f64,
    /// Whether it is the paper's choice (local target, fuzzy speed or less).
    nominal: bool,
}

/// One cycle's search: what it needs, and the best so far.
struct Search<'a> {
    robot: &'a RobotState,
    waypoint: Point2<f64>,
    /// Bearing of the waypoint from the robot, rad.
    waypoint_heading_rad: f64,
    distance_now: f64,
    supervisor: &'a Supervisor,
    traffic: &'a Traffic,
    /// The fuzzy speed, m/s.
    v_pref_m_s: f64,
    /// The supervisor's word on standing and on backing off (slots 0 and
    /// 1), and for the forward slots (the fuzzy speed, then the speed
    /// steps) whether some heading at that speed was allowed.
    safe: [Option<bool>; SAFE_SLOTS],
    /// Tier (0: clear and no faster than the fuzzy speed, 1: clear, 2: not
    /// clear), cost and plan of the best candidate.
    best: Option<(u8, f64, Plan)>,
}

impl Search<'_> {
    /// The supervisor's word on `candidate`'s first command: the wheel
    /// speeds Eq. 1 steers with towards its heading now (straight back when
    /// it backs off). A turn away from what is ahead is judged as the turn
    /// it is, not as driving straight on.
    fn is_safe(&mut self, candidate: &Candidate, drive: &DriveModel) -> bool {
        let (supervisor, robot) = (self.supervisor, self.robot);
        let v_m_s = candidate.v_m_s;
        if v_m_s <= 0.0 {
            return *self.safe[candidate.slot]
                .get_or_insert_with(|| supervisor.is_safe(robot, v_m_s));
        }
        let (sin, cos) = robot.pose.yaw_rad.sin_cos();
        let (left_m_s, right_m_s) = drive.steer(
            Vector2::new(cos, sin),
            Vector2::new(candidate.heading_rad.cos(), candidate.heading_rad.sin()),
            v_m_s,
        );
        let safe = supervisor.is_safe_wheels(robot, left_m_s, right_m_s);
        let slot = &mut self.safe[candidate.slot];
        *slot = Some(safe || *slot == Some(true));
        safe
    }

    /// The fastest a candidate may go and still honour the fuzzy speed.
    fn v_pref_bound(&self) -> f64 {
        self.v_pref_m_s + 1e-9
    }
}

/// The crossing planner.
#[derive(Debug, Clone)]
pub struct Crossing {
    config: CrossingConfig,
    robot: RobotParams,
    drive: DriveModel,
    steps: usize,
    movers: Vec<Mover>,
    /// Where each mover may be at each roll-out step: step-major, with
    /// room for [`MAX_TRACKS`] movers per step.
    frames: Vec<MoverFrame>,
    /// The scan's points that are no moving obstacle, near the robot.
    static_points: ScanPoints,
    /// Heading chosen in the last cycle, if the planner chose.
    last_heading_rad: Option<f64>,
    /// Youngest track whose direction along a lane is trusted, scans.
    min_age_scans: u32,
    /// Speed chosen in the last cycle, m/s.
    last_v_m_s: f64,
    /// Whether the last cycle took the paper's choice (or stood).
    last_nominal: bool,
}

impl Crossing {
    /// A planner for `robot` that trusts the direction of tracks at least
    /// `min_age_scans` old; every buffer is allocated here.
    pub fn new(config: CrossingConfig, robot: &RobotParams, min_age_scans: u32) -> Self {
        let steps = ((config.horizon_s / config.step_s).ceil() as usize).clamp(1, MAX_STEPS);
        Self {
            config,
            robot: *robot,
            drive: DriveModel::new(robot, robot.max_accel_m_s2),
            steps,
            movers: Vec::with_capacity(MAX_TRACKS),
            frames: vec![MoverFrame::default(); (steps + 1) * MAX_TRACKS],
            static_points: ScanPoints::new(),
            last_heading_rad: None,
            min_age_scans,
            last_v_m_s: 0.0,
            last_nominal: true,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &CrossingConfig {
        &self.config
    }

    /// Chooses where to steer and how fast.
    ///
    /// `nominal` is the local target of ALGORITHM.md section 3 (none when it
    /// found the way blocked), `waypoint` the waypoint it leads to, `v_pref`
    /// the fuzzy speed and `v_top` the fastest the fuzzy controller ever asks
    /// for (m/s). `free_space` was seen from `scan_pose`; `supervisor` has
    /// been updated with `tracks`, and `traffic` has learnt from them.
    #[allow(clippy::too_many_arguments)]
    pub fn plan(
        &mut self,
        robot: &RobotState,
        tracks: &[Track],
        free_space: &FreeSpace,
        scan_pose: &Pose2,
        waypoint: Point2<f64>,
        nominal: Option<Point2<f64>>,
        v_pref: f64,
        v_top: f64,
        supervisor: &Supervisor,
        traffic: &Traffic,
    ) -> Plan {
        let position = robot.pose.position();
        let v_pref = v_pref.clamp(0.0, v_top);
        let nominal_target = nominal.unwrap_or(waypoint);
        let to_nominal = nominal_target - position;
        let nominal_heading = if to_nominal.norm() > 1e-6 {
            to_nominal.y.atan2(to_nominal.x)
        } else {
            robot.pose.yaw_rad
        };
        self.load_movers(robot, tracks, traffic, v_top);
        self.load_static_points(free_space, scan_pose, tracks, position, v_top);
        let to_waypoint = waypoint - position;
        let waypoint_heading = if to_waypoint.norm() > 1e-6 {
            to_waypoint.y.atan2(to_waypoint.x)
        } else {
            robot.pose.yaw_rad
        };
        let mut search = Search {
            robot,
            waypoint,
            waypoint_heading_rad: waypoint_heading,
            distance_now: to_waypoint.norm(),
            supervisor,
            traffic,
            v_pref_m_s: v_pref,
            safe: [None; SAFE_SLOTS],
            best: None,
        };

        // The paper's own choice, kept whenever it is clear and the robot
        // was not set on another course.
        let nominal_candidate = Candidate {
            heading_rad: nominal_heading,
            target: nominal_target,
            v_m_s: v_pref,
            slot: if v_pref > 0.0 { 2 } else { 0 },
            turn_rad: wrap_angle(nominal_heading - waypoint_heading).abs(),
            nominal: nominal.is_some(),
        };
        let evaluated = self.evaluate(&mut search, &nominal_candidate);
        let chosen = match evaluated {
            Some(plan) if plan.clear && nominal.is_some() && self.last_nominal => plan,
            _ => {
                self.search(&mut search, &nominal_candidate, v_top);
                search.best.map(|(_, _, plan)| plan).unwrap_or(Plan {
                    target: nominal_target,
                    v_m_s: 0.0,
                    nominal: true,
                    clear: false,
                    v_cap_m_s: 0.0,
                    hit_s: 0.0,
                })
            }
        };
        let speeds = self.config.speed_steps;
        let v_cap_m_s = search.safe[2..]
            .iter()
            .enumerate()
            .filter(|(_, safe)| **safe == Some(true))
            .map(|(slot, _)| match slot {
                0 => v_pref,
                k => v_top * k as f64 / f64::from(speeds),
            })
            .fold(0.0, f64::max);
        let plan = Plan {
            v_cap_m_s,
            ..chosen
        };
        self.last_heading_rad = if plan.v_m_s > 0.0 {
            let to = plan.target - position;
            Some(to.y.atan2(to.x))
        } else {
            None
        };
        self.last_v_m_s = plan.v_m_s;
        self.last_nominal = plan.nominal || plan.v_m_s == 0.0;
        plan
    }

    /// Every candidate but the paper's own: headings fanned out round the
    /// waypoint's bearing (and the last cycle's heading) at a few speeds,
    /// standing still, backing off. They are tried most promising first,
    /// and one that could not beat the best clear candidate even if it were
    /// clear is not rolled out.
    fn search(&self, search: &mut Search, nominal: &Candidate, v_top: f64) {
        let position = search.robot.pose.position();
        let v_pref = nominal.v_m_s;
        let speeds = self.config.speed_steps;
        let fan = self.config.headings as i32;
        let step_rad = self.config.heading_step_deg.to_radians();
        let mut candidates = [*nominal; MAX_CANDIDATES];
        let mut count = 0;
        let mut push = |candidate: Candidate| {
            if count < MAX_CANDIDATES {
                candidates[count] = candidate;
                count += 1;
            }
        };
        if nominal.v_m_s > 0.0 {
            push(Candidate {
                v_m_s: 0.0,
                slot: 0,
                ..*nominal
            });
        }
        if self.config.reverse_speed_m_s > 0.0 {
            push(Candidate {
                heading_rad: search.robot.pose.yaw_rad,
                target: nominal.target,
                v_m_s: -self.config.reverse_speed_m_s,
                slot: 1,
                turn_rad: PI,
                nominal: false,
            });
        }
        let base = search.waypoint_heading_rad;
        let mut headings = [0.0; 2 * MAX_HEADINGS as usize + 3];
        let mut heading_count = 0;
        for h in -fan..=fan {
            let offset = f64::from(h) * step_rad;
            if offset.abs() <= PI + 1e-9 {
                headings[heading_count] = wrap_angle(base + offset);
                heading_count += 1;
            }
        }
        for extra in [Some(nominal.heading_rad), self.last_heading_rad]
            .into_iter()
            .flatten()
        {
            let known = headings[..heading_count]
                .iter()
                .any(|&h| wrap_angle(h - extra).abs() < 2f64.to_radians());
            if !known {
                headings[heading_count] = extra;
                heading_count += 1;
            }
        }
        for &heading_rad in &headings[..heading_count] {
            let is_nominal_heading = wrap_angle(heading_rad - nominal.heading_rad).abs() < 1e-9;
            let target = if is_nominal_heading {
                nominal.target
            } else {
                position + Vector2::new(heading_rad.cos(), heading_rad.sin())
            };
            for k in 0..=speeds {
                let (v, slot) = if k == 0 {
                    (v_pref, 2)
                } else {
                    (v_top * f64::from(k) / f64::from(speeds), 2 + k as usize)
                };
                // The paper's choice was tried first; no speed twice.
                if v <= 0.0
                    || (is_nominal_heading && k == 0)
                    || (k > 0 && (v - v_pref).abs() < 1e-3)
                {
                    continue;
                }
                push(Candidate {
                    heading_rad,
                    target,
                    v_m_s: v,
                    slot,
                    turn_rad: wrap_angle(heading_rad - base).abs(),
                    nominal: is_nominal_heading && v <= v_pref + 1e-9 && nominal.nominal,
                });
            }
        }
        let horizon_s = self.steps as f64 * self.config.step_s;
        let (v_pref_m_s, distance_now) = (search.v_pref_m_s, search.distance_now);
        let bound = |c: &Candidate| -> (u8, f64) {
            let tier = u8::from(c.v_m_s > v_pref_m_s + 1e-9);
            let progress = (c.v_m_s.max(0.0) * horizon_s).min(distance_now);
            let cost = -progress - 0.01 * c.v_m_s + self.config.turn_cost_m_per_rad * c.turn_rad
                - self.config.commitment_m;
            (tier, cost)
        };
        let candidates = &mut candidates[..count];
        candidates.sort_unstable_by(|a, b| {
            let (ta, ca) = bound(a);
            let (tb, cb) = bound(b);
            ta.cmp(&tb).then(ca.total_cmp(&cb))
        });
        for candidate in candidates.iter() {
            if let Some((tier, cost, _)) = search.best
                && tier < 2
                && bound(candidate) >= (tier, cost)
            {
                // Sorted by bound: nothing after this can win either.
                break;
            }
            self.evaluate(search, candidate);
        }
    }

    /// Rolls `candidate` out and offers it to `search`; returns its plan if
    /// the supervisor and the static structure allow it.
    fn evaluate(&self, search: &mut Search, candidate: &Candidate) -> Option<Plan> {
        let v = candidate.v_m_s;
        let robot = search.robot;
        if candidate.slot >= SAFE_SLOTS || !search.is_safe(candidate, &self.drive) {
            return None;
        }
        let reverse = v < 0.0;
        let outcome = self.roll_out(robot, candidate.heading_rad, v, reverse, search.waypoint);
        let switch = self.switch_cost(candidate);
        let turn_cost = self.config.turn_cost_m_per_rad * candidate.turn_rad;
        let hit_s = outcome.hit_s(self.config.step_s);
        let plan = |v_m_s: f64, clear: bool| Plan {
            target: candidate.target,
            v_m_s,
            nominal: candidate.nominal || v_m_s == 0.0,
            clear,
            v_cap_m_s: 0.0,
            hit_s,
        };
        // Tiers: 0 no contact and no faster than the fuzzy speed, 1 no
        // contact, 2 walked into while standing, 3 a contact while moving.
        let speed_tier = if v <= search.v_pref_bound() { 0 } else { 1 };
        let standing = v <= 0.0;
        let with_wait = |cost: f64, wait: Wait| match wait {
            Wait::Contact => (2, cost + self.config.passive_contact_cost_m),
            Wait::InLane => (speed_tier, cost + self.config.lane_wait_cost_m),
            Wait::Clear => (speed_tier, cost),
        };
        let choice = match outcome.hit {
            // Never meets anything: drive on (standing or backing off: and
            // wait where it ends up).
            None => {
                let progress = search.distance_now - outcome.closest_m[outcome.last];
                let wait = if standing {
                    self.waiting_at(outcome.positions[outcome.last], self.steps, search.traffic)
                } else {
                    Wait::Clear
                };
                let (tier, cost) = with_wait(-progress - 0.01 * v + turn_cost + switch, wait);
                Some((tier, cost, plan(v, wait == Wait::Clear)))
            }
            // Walked into while standing: allowed, at a price.
            Some((_, speed)) if speed.abs() <= STANDING_M_S => {
                let progress = search.distance_now - outcome.closest_m[outcome.last];
                let (tier, cost) = with_wait(-progress + turn_cost + switch, Wait::Contact);
                Some((tier, cost, plan(v, false)))
            }
            // Would meet it while moving: drive on only as far as it can
            // still stop short, and wait there; if a walker would walk
            // into it there, only as far as it takes to get out of the
            // way (see `escape_stop`).
            Some(_) if self.config.stop_short => {
                let latest = self
                    .stop_before_hit(&outcome)
                    .map(|(k, stand, stand_step)| {
                        (
                            k,
                            stand,
                            stand_step,
                            self.waiting_at(stand, stand_step, search.traffic),
                        )
                    });
                let stop = match latest {
                    Some(stop) if stop.3 != Wait::Contact => Some(stop),
                    _ => self.escape_stop(&outcome, search.traffic).or(latest),
                };
                stop.map(|(k, stand, _, wait)| {
                    let progress = search.distance_now
                        - outcome.closest_m[k].min((search.waypoint - stand).norm());
                    let (tier, cost) = with_wait(-progress - 0.01 * v + turn_cost + switch, wait);
                    // From step 0 the stop begins now.
                    (tier, cost, plan(if k == 0 { 0.0 } else { v }, false))
                })
            }
            Some(_) => None,
        };
        let (tier, cost, chosen) = choice.unwrap_or((3, -hit_s + 0.5 * switch, plan(v, false)));
        if search.best.is_none_or(|(t, c, _)| (tier, cost) < (t, c)) {
            search.best = Some((tier, cost, chosen));
        }
        Some(chosen)
    }

    /// Cost of changing from last cycle's choice, less the commitment bonus
    /// for keeping it: a candidate on the last heading (or standing, after
    /// standing) gains `commitment_m`; going from forward to backing off or
    /// back costs it.
    fn switch_cost(&self, candidate: &Candidate) -> f64 {
        let commitment = self.config.commitment_m;
        let reversing = |v: f64| v < 0.0;
        if self.last_v_m_s != 0.0 && reversing(self.last_v_m_s) != reversing(candidate.v_m_s) {
            return commitment;
        }
        let keeps = match self.last_heading_rad {
            Some(last) => {
                candidate.v_m_s > 0.0
                    && wrap_angle(candidate.heading_rad - last).abs()
                        < 0.5 * self.config.heading_step_deg.to_radians()
            }
            None => candidate.v_m_s <= 0.0 && self.last_v_m_s == 0.0,
        };
        if keeps { -commitment } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::SupervisorConfig;
    use ipc_types::Zeroable;

    fn track(x: f64, y: f64, vx: f64, vy: f64) -> Track {
        crate::test_support::walker(x, y, vx, vy, 100)
    }

    fn robot(v: f64) -> RobotState {
        crate::test_support::robot_at_origin(v)
    }

    fn open_space() -> FreeSpace {
        let mut fs = FreeSpace::zeroed();
        fs.beam_count = 360;
        fs.angle_min_rad = -std::f32::consts::PI;
        fs.angle_increment_rad = std::f32::consts::TAU / 360.0;
        fs.range_max_m = 8.0;
        fs.free_range_m[..360].fill(8.0);
        fs
    }

    fn plan(robot: &RobotState, tracks: &[Track], v_pref: f64) -> Plan {
        let params = RobotParams::default();
        let config = SupervisorConfig::default();
        let traffic = Traffic::new(config.traffic_params());
        let mut supervisor = Supervisor::new(config, &params);
        supervisor.update(tracks, &traffic);
        let mut crossing = Crossing::new(CrossingConfig::default(), &params, 4);
        let goal = Point2::new(6.0, 0.0);
        crossing.plan(
            robot,
            tracks,
            &open_space(),
            &robot.pose,
            goal,
            Some(goal),
            v_pref,
            0.7,
            &supervisor,
            &traffic,
        )
    }

    #[test]
    fn a_clear_road_keeps_the_paper_choice() {
        let p = plan(&robot(0.5), &[track(0.0, 3.0, 0.5, 0.0)], 0.7);
        assert!(p.nominal && p.clear, "{p:?}");
        assert_eq!(p.v_m_s, 0.7);
    }

    #[test]
    fn a_robot_waits_before_the_lane_of_a_walker_about_to_cross() {
        // Crossing 1.2 m ahead from the right at 0.8 m/s.
        let p = plan(&robot(0.0), &[track(1.2, -1.0, 0.0, 0.8)], 0.7);
        assert!(p.clear, "{p:?}");
        assert!(p.v_m_s < 0.7, "{p:?}");
    }

    #[test]
    fn every_plan_that_drives_starts_with_a_command_the_supervisor_allows() {
        // Walkers round the robot's way, crossing it or coming at it; the
        // first command of the chosen plan (Eq. 1 towards its target) must
        // pass the supervisor's check, whichever heading the plan took.
        let params = RobotParams::default();
        let drive = DriveModel::new(&params, params.max_accel_m_s2);
        let robot = robot(0.6);
        let goal = Point2::new(6.0, 0.0);
        let mut driving = 0;
        for i in 0..8 {
            for j in 0..7 {
                for (vx, vy) in [(0.0, 0.8), (0.0, -0.8), (-0.8, 0.0), (-0.6, 0.6)] {
                    let (x, y) = (0.6 + 0.2 * f64::from(i), -0.9 + 0.3 * f64::from(j));
                    let tracks = [track(x, y, vx, vy)];
                    let config = SupervisorConfig::default();
                    let traffic = Traffic::new(config.traffic_params());
                    let mut supervisor = Supervisor::new(config, &params);
                    supervisor.update(&tracks, &traffic);
                    let mut crossing = Crossing::new(CrossingConfig::default(), &params, 4);
                    let p = crossing.plan(
                        &robot,
                        &tracks,
                        &open_space(),
                        &robot.pose,
                        goal,
                        Some(goal),
                        0.7,
                        0.7,
                        &supervisor,
                        &traffic,
                    );
                    if p.v_m_s <= 0.0 {
                        continue;
                    }
                    driving += 1;
                    let to = p.target - robot.pose.position();
                    let (left, right) =
                        drive.steer(Vector2::new(1.0, 0.0), to / to.norm(), p.v_m_s);
                    assert!(
                        supervisor.is_safe_wheels(&robot, left, right),
                        "walker at ({x}, {y}) going ({vx}, {vy}): {p:?}"
                    );
                }
            }
        }
        assert!(driving > 0, "no plan drove");
    }

    #[test]
    fn a_robot_standing_in_a_walkers_way_gets_out_of_it() {
        // Coming straight from the left at 1 m/s; standing still is a hit.
        let p = plan(&robot(0.0), &[track(0.0, 2.0, 0.0, -1.0)], 0.0);
        assert!(p.v_m_s != 0.0, "{p:?}");
    }
}

//! Rolling one candidate motion out against the movers and the static
//! structure, and where it can brake and stand.

use ipc_types::{FreeSpace, MAX_TRACKS, Track};
use nalgebra::{Point2, Vector2};

use crate::drive::DriveState;
use crate::geometry::{Pose2, RobotState};
use crate::planning::traffic::Traffic;
use crate::safety::STANDING_M_S;
use crate::scan_points::swept_path_touches;

use super::{Crossing, MAX_STEPS};

/// Room kept between the robot's footprint and static structure in the
/// roll-outs (range noise, the roll-out's chords), m.
pub(super) const STATIC_MARGIN_M: f64 = 0.05;

/// One rolled-out candidate: where the robot is at each step, and the
/// first step at which it meets a mover.
#[derive(Debug, Clone, Copy)]
pub(super) struct Outcome {
    /// First step with a predicted contact, and the robot's forward speed
    /// then (`None`: clear over the horizon).
    pub(super) hit: Option<(usize, f64)>,
    /// Robot centre at each step (step 0: now).
    pub(super) positions: [Point2<f64>; MAX_STEPS + 1],
    /// The drive's state at each step.
    pub(super) states: [DriveState; MAX_STEPS + 1],
    /// Nearest the roll-out comes to the waypoint up to each step, m.
    pub(super) closest_m: [f64; MAX_STEPS + 1],
    /// Steps rolled out (up to the hit, or the horizon).
    pub(super) last: usize,
}

impl Outcome {
    /// Time of the first predicted contact, s (infinite if none).
    pub(super) fn hit_s(&self, step_s: f64) -> f64 {
        self.hit.map_or(f64::INFINITY, |(k, _)| k as f64 * step_s)
    }
}

impl Crossing {
    /// Keeps the static structure near the robot: the free-space ends that
    /// are no moving (or not yet classified) track, now or predicted.
    pub(super) fn load_static_points(
        &mut self,
        free_space: &FreeSpace,
        scan_pose: &Pose2,
        tracks: &[Track],
        position: Point2<f64>,
        v_top: f64,
    ) {
        let horizon = self.steps as f64 * self.config.step_s;
        let reach = v_top.max(self.config.reverse_speed_m_s) * horizon
            + self.robot.radius_m
            + STATIC_MARGIN_M
            + 0.2;
        let moving = |t: &&Track| t.is_moving() || !t.is_classified();
        let keep = |point: Point2<f64>| {
            !tracks.iter().filter(moving).any(|t| {
                let r = t.radius_m + 0.05;
                (point - Point2::new(t.x_m, t.y_m)).norm_squared() < r * r
                    || (point - Point2::new(t.predicted_x_m, t.predicted_y_m)).norm_squared()
                        < r * r
            })
        };
        self.static_points
            .load_where(free_space, scan_pose, position, reach, keep);
    }

    /// Whether the robot's footprint, moving from `from` to `to`, reaches
    /// static structure.
    pub(super) fn touches_static(&self, from: Point2<f64>, to: Point2<f64>) -> bool {
        swept_path_touches(
            &[from, to],
            self.static_points.points(),
            self.robot.radius_m + STATIC_MARGIN_M,
        )
    }

    /// Rolls the robot out from `robot` steering towards `heading_rad` at
    /// `v_m_s` (straight back at `-v_m_s` when `reverse`), with the drive's
    /// limits, against the movers and the static structure.
    pub(super) fn roll_out(
        &self,
        robot: &RobotState,
        heading_rad: f64,
        v_m_s: f64,
        reverse: bool,
        waypoint: Point2<f64>,
    ) -> Outcome {
        let dt = self.config.step_s;
        let target = Vector2::new(heading_rad.cos(), heading_rad.sin());
        let mut state = self.drive.start(robot);
        let start = state.position;
        let mut closest = (start - waypoint).norm();
        let mut outcome = Outcome {
            hit: None,
            positions: [start; MAX_STEPS + 1],
            states: [state; MAX_STEPS + 1],
            closest_m: [closest; MAX_STEPS + 1],
            last: 0,
        };
        for step in 1..=self.steps {
            let (left, right) = if reverse || v_m_s == 0.0 {
                (v_m_s, v_m_s)
            } else {
                self.drive.steer(state.heading, target, v_m_s)
            };
            let from = state.position;
            self.drive.step(&mut state, left, right, dt);
            let point = state.position;
            closest = closest.min((point - waypoint).norm());
            outcome.positions[step] = point;
            outcome.states[step] = state;
            outcome.closest_m[step] = closest;
            outcome.last = step;
            if self.touches_any(point, step) || self.touches_static(from, point) {
                outcome.hit = Some((step, state.v_m_s()));
                break;
            }
        }
        outcome
    }

    /// Whether a robot centred at `point` at roll-out step `step` touches a mover.
    pub(super) fn touches_any(&self, point: Point2<f64>, step: usize) -> bool {
        let frames = &self.frames[step * MAX_TRACKS..step * MAX_TRACKS + self.movers.len()];
        self.movers
            .iter()
            .zip(frames)
            .any(|(mover, frame)| step >= mover.first_step && frame.touches(point))
    }

    /// For a roll-out that meets a mover or static structure while moving:
    /// the latest step from which the robot can brake and stand before it
    /// does (and not touch anything while braking, its wheels braking at
    /// the drive's deceleration, so an arc keeps turning), with where it
    /// then stands and from which step. `None` if even braking at once is
    /// too late.
    pub(super) fn stop_before_hit(&self, outcome: &Outcome) -> Option<(usize, Point2<f64>, usize)> {
        let (hit_step, _) = outcome.hit?;
        for k in (0..hit_step).rev() {
            if let Some((stand, step)) = self.brake_from(outcome, k)
                && (step < hit_step || k == 0)
            {
                return Some((k, stand, step.min(self.steps)));
            }
        }
        None
    }

    /// For a roll-out that meets a mover or static structure while moving,
    /// when standing where it could stop short would be walked into: the
    /// earliest step from which the robot can brake (touching nothing on
    /// the way) and then stand where no mover is predicted to reach it
    /// for the rest of the horizon; with where it then stands, from which
    /// step, and what waiting there meets. This is the motion that gets
    /// the robot out of a walker's way soonest along this candidate (on
    /// across the lane, back out of it, or along it). `None` if no such
    /// stop exists before the contact.
    pub(super) fn escape_stop(
        &self,
        outcome: &Outcome,
        traffic: &Traffic,
    ) -> Option<(usize, Point2<f64>, usize, Wait)> {
        let (hit_step, _) = outcome.hit?;
        (1..hit_step).find_map(|k| {
            let (stand, step) = self.brake_from(outcome, k)?;
            let step = step.min(self.steps);
            let wait = self.waiting_at(stand, step, traffic);
            (wait != Wait::Contact).then_some((k, stand, step, wait))
        })
    }

    /// Brakes the roll-out's robot from step `k` (both wheels to zero at the
    /// drive's deceleration, so an arc keeps turning): where it stands and
    /// at which step, or `None` if it touches a mover or static structure
    /// on the way.
    pub(super) fn brake_from(&self, outcome: &Outcome, k: usize) -> Option<(Point2<f64>, usize)> {
        let dt = self.config.step_s;
        let mut state = outcome.states[k];
        let mut step = k;
        while state.v_m_s().abs() > STANDING_M_S && step < k + MAX_STEPS {
            let from = state.position;
            self.drive.step(&mut state, 0.0, 0.0, dt);
            step += 1;
            if self.touches_any(state.position, step.min(self.steps))
                || self.touches_static(from, state.position)
            {
                return None;
            }
        }
        Some((state.position, step))
    }

    /// What waiting at `place` from step `from_step` on would meet: a
    /// mover predicted to walk into the robot within the horizon, or a known
    /// lane (or a mover's way for `wait_horizon_s` past the horizon), where
    /// a walker would come later.
    pub(super) fn waiting_at(
        &self,
        place: Point2<f64>,
        from_step: usize,
        traffic: &Traffic,
    ) -> Wait {
        if (from_step.max(1)..=self.steps).any(|step| self.touches_any(place, step)) {
            return Wait::Contact;
        }
        let t0 = self.steps as f64 * self.config.step_s;
        let t1 = t0 + self.config.wait_horizon_s;
        let growth = self.config.clearance_growth_m_s;
        let in_lane = traffic.blocks(place, self.robot.radius_m, self.config.min_clearance_m)
            || self
                .movers
                .iter()
                .filter(|m| m.lane.is_none())
                .any(|mover| {
                    let from = mover.center + mover.velocity * t0;
                    let path = mover.velocity * (t1 - t0);
                    let offset = place - from;
                    let length_sq = path.norm_squared();
                    let along = if length_sq > 0.0 {
                        (offset.dot(&path) / length_sq).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    (offset - path * along).norm() < mover.reach_m + growth * t0
                });
        if in_lane { Wait::InLane } else { Wait::Clear }
    }
}

/// What a robot waiting somewhere would meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Wait {
    /// Nothing.
    Clear,
    /// A known lane or a mover's way, later.
    InLane,
    /// A mover walking into it within the horizon.
    Contact,
}

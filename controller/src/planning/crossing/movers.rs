//! The tracked obstacles as the roll-outs see them: where each may be at
//! every step, on its lane or straight on.

use ipc_types::{MAX_TRACKS, Track};
use nalgebra::{Point2, Vector2};

use crate::geometry::RobotState;
use crate::planning::traffic::{Lane, Traffic};

use super::Crossing;

/// An obstacle as the roll-out sees it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Mover {
    pub(super) center: Point2<f64>,
    pub(super) velocity: Vector2<f64>,
    /// Obstacle radius plus robot radius plus the clearance kept, m.
    pub(super) reach_m: f64,
    /// First roll-out step at which it could touch the robot.
    pub(super) first_step: usize,
    /// How it moves when it walks a known lane.
    pub(super) lane: Option<LaneMotion>,
}

/// A mover on a known lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct LaneMotion {
    pub(super) lane: Lane,
    /// Its distance along the lane now, m.
    pub(super) along_m: f64,
    /// Its offset from the lane's line.
    pub(super) offset: Vector2<f64>,
    /// Signed speed along the lane, m/s.
    pub(super) speed_m_s: f64,
    /// Whether its direction is unknown (a young track): it may then be
    /// anywhere within `speed_m_s * t` either way.
    pub(super) either_way: bool,
}

impl Mover {
    /// Where the mover may be `t_s` from now, its disc grown at `growth_m_s`.
    pub(super) fn frame(&self, t_s: f64, growth_m_s: f64) -> MoverFrame {
        let reach = self.reach_m + growth_m_s * t_s;
        let (center, direction, spread_m) = match &self.lane {
            None => (self.center + self.velocity * t_s, Vector2::zeros(), 0.0),
            Some(motion) if motion.either_way => (
                self.center,
                motion.lane.direction,
                motion.speed_m_s.abs() * t_s,
            ),
            Some(motion) => {
                let s = motion
                    .lane
                    .position_after(motion.along_m, motion.speed_m_s, t_s);
                (
                    motion.lane.point_at(s) + motion.offset,
                    Vector2::zeros(),
                    0.0,
                )
            }
        };
        MoverFrame {
            center,
            direction,
            spread_m,
            reach_sq: reach * reach,
        }
    }
}

/// Where a mover may be at one roll-out step: on the stretch of half
/// length `spread_m` along `direction` through `center` (a point when 0),
/// and how near the robot's centre may come, squared.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct MoverFrame {
    pub(super) center: Point2<f64>,
    pub(super) direction: Vector2<f64>,
    pub(super) spread_m: f64,
    pub(super) reach_sq: f64,
}

impl MoverFrame {
    /// Whether the robot centred at `point` touches the mover.
    #[inline(always)]
    pub(super) fn touches(&self, point: Point2<f64>) -> bool {
        let offset = point - self.center;
        let along = offset
            .dot(&self.direction)
            .clamp(-self.spread_m, self.spread_m);
        (offset - self.direction * along).norm_squared() < self.reach_sq
    }
}

impl Crossing {
    /// Keeps the tracks that may move (walkers, tracks not yet classified,
    /// static ones of a person's size) and could come near within the
    /// horizon, with the first step at which each could.
    pub(super) fn load_movers(
        &mut self,
        robot: &RobotState,
        tracks: &[Track],
        traffic: &Traffic,
        v_top: f64,
    ) {
        self.movers.clear();
        let position = robot.pose.position();
        let horizon = self.steps as f64 * self.config.step_s;
        let robot_speed = v_top
            .max(robot.v_m_s.abs())
            .max(self.config.reverse_speed_m_s);
        for (index, track) in tracks.iter().enumerate() {
            // Known to be static and wider than a person: only its scan
            // points, which the roll-outs check as structure. Its disc would
            // reach half its length out from a wall stub, across the doorway
            // beside it. A narrower one may be a person standing since first
            // seen, who may walk off: it keeps its disc.
            if track.is_classified()
                && !track.is_moving()
                && !track.is_walker()
                && track.radius_m > self.config.static_track_radius_m
            {
                continue;
            }
            let center = Point2::new(track.x_m, track.y_m);
            let velocity = if track.is_moving() || !track.is_classified() {
                Vector2::new(track.vx_m_s, track.vy_m_s)
            } else {
                Vector2::zeros()
            };
            let reach_m = track.radius_m + self.robot.radius_m + self.config.min_clearance_m;
            let lane = (track.is_moving() || !track.is_classified())
                .then(|| traffic.lane_of_track(index))
                .flatten()
                .map(|index| {
                    let lane = traffic.lanes()[index];
                    let along_m = lane.along_m(center);
                    let signed = velocity.dot(&lane.direction);
                    let young = track.age_scans < self.min_age_scans || !track.is_moving();
                    let either_way = young || signed.abs() < 0.5 * lane.speed_m_s;
                    let speed = lane.speed_m_s.max(velocity.norm());
                    LaneMotion {
                        lane,
                        along_m,
                        offset: center - lane.point_at(along_m),
                        speed_m_s: if signed >= 0.0 { speed } else { -speed },
                        either_way,
                    }
                });
            let speed = lane.map_or(velocity.norm(), |m| m.speed_m_s.abs());
            let gap = (center - position).norm() - reach_m;
            let closing = robot_speed + speed + self.config.clearance_growth_m_s;
            let first_s = (gap / closing).max(0.0);
            if first_s > horizon {
                continue;
            }
            self.movers.push(Mover {
                center,
                velocity,
                reach_m,
                first_step: (first_s / self.config.step_s) as usize,
                lane,
            });
        }
        let growth = self.config.clearance_growth_m_s;
        for (index, mover) in self.movers.iter().enumerate() {
            for step in mover.first_step.max(1)..=self.steps {
                let t = step as f64 * self.config.step_s;
                self.frames[step * MAX_TRACKS + index] = mover.frame(t, growth);
            }
        }
    }
}

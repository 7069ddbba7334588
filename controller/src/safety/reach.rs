//! Where a tracked obstacle may get to while the robot stops: a disc, or a
//! capsule along its line of travel or its lane.

use ipc_types::Track;
use nalgebra::{Point2, Vector2};

use crate::planning::traffic::Lane;

/// How far an obstacle may get from where it is now (see [`ObstacleSpeed`]):
/// its centre stays on a stretch of a line through `center` that grows at
/// `forward_m_s` ahead (up to `forward_limit_m`) and at `back_m_s` behind
/// (once it has had time to walk `back_delay_m` first: to an end where it
/// turns, and back), its radius growing at `growth_m_s`. A disc has neither.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    /// Centre now, m.
    pub center: Point2<f64>,
    /// Radius now, m.
    pub radius_m: f64,
    /// Unit direction of travel (zero for a disc).
    pub direction: Vector2<f64>,
    /// Speed ahead, m/s.
    pub forward_m_s: f64,
    /// Farthest ahead it can get, m (infinite if no end is known).
    pub forward_limit_m: f64,
    /// Speed back (after turning), m/s.
    pub back_m_s: f64,
    /// Distance it walks before it can be coming back past `center`, m
    /// (twice the way to an end seen ahead; 0 when it may turn at once).
    pub back_delay_m: f64,
    /// Rate at which the radius grows, m/s.
    pub growth_m_s: f64,
}

impl Reach {
    /// A disc growing at `growth_m_s`.
    pub fn disc(center: Point2<f64>, radius_m: f64, growth_m_s: f64) -> Self {
        Self {
            center,
            radius_m,
            direction: Vector2::zeros(),
            forward_m_s: 0.0,
            forward_limit_m: f64::INFINITY,
            back_m_s: 0.0,
            back_delay_m: 0.0,
            growth_m_s,
        }
    }

    /// Along the line `direction` either way at `speed_m_s`, turning at once.
    pub fn line(
        center: Point2<f64>,
        radius_m: f64,
        direction: Vector2<f64>,
        speed_m_s: f64,
        growth_m_s: f64,
    ) -> Self {
        Self {
            center,
            radius_m,
            direction,
            forward_m_s: speed_m_s,
            forward_limit_m: f64::INFINITY,
            back_m_s: speed_m_s,
            back_delay_m: 0.0,
            growth_m_s,
        }
    }

    /// Fastest the reach can grow towards anything, m/s.
    pub fn top_speed_m_s(&self) -> f64 {
        self.forward_m_s.max(self.back_m_s) + self.growth_m_s
    }

    /// Distance from `point` to the nearest place the obstacle's surface may
    /// be `t_s` from now (negative inside), m.
    pub fn clearance_at(&self, point: Point2<f64>, t_s: f64) -> f64 {
        let offset = point - self.center;
        let ahead = (self.forward_m_s * t_s).min(self.forward_limit_m);
        let behind = (self.back_m_s * t_s - self.back_delay_m).max(0.0);
        let along = offset.dot(&self.direction).clamp(-behind, ahead);
        (offset - self.direction * along).norm() - self.radius_m - self.growth_m_s * t_s
    }
}

/// The reach of a walker on `lane`: along the lane at the faster of its own
/// and the lane's speed. With a trustworthy direction (an old track moving
/// along the lane) it goes ahead, turning back only at an end seen (if
/// any); a young one may go either way at once.
pub(super) fn lane_reach(
    lane: &Lane,
    track: &Track,
    margin_m_s: f64,
    v_max_m_s: f64,
    young: bool,
) -> Reach {
    let center = Point2::new(track.x_m, track.y_m);
    let velocity = Vector2::new(track.vx_m_s, track.vy_m_s);
    let signed = velocity.dot(&lane.direction);
    let speed = lane.speed_m_s.max(velocity.norm()).min(v_max_m_s);
    let steady = !young && track.is_moving() && signed.abs() >= 0.5 * lane.speed_m_s;
    if !steady {
        return Reach::line(center, track.radius_m, lane.direction, speed, margin_m_s);
    }
    let direction = if signed >= 0.0 {
        lane.direction
    } else {
        -lane.direction
    };
    let along = lane.along_m(center);
    let (to_end_m, end_seen) = if signed >= 0.0 {
        (lane.high_m - along, lane.high_confirmed)
    } else {
        (along - lane.low_m, lane.low_confirmed)
    };
    // It turns back at the end seen ahead (give or take where exactly that
    // is), so it cannot come back past here before it has been there.
    const END_MARGIN_M: f64 = 0.2;
    let back_delay_m = if end_seen {
        2.0 * (to_end_m - END_MARGIN_M).max(0.0)
    } else {
        0.0
    };
    Reach {
        center,
        radius_m: track.radius_m,
        direction,
        forward_m_s: speed,
        forward_limit_m: f64::INFINITY,
        back_m_s: speed,
        back_delay_m,
        growth_m_s: margin_m_s,
    }
}

//! Lane memory (beyond the paper): the straight lines moving obstacles have
//! been seen walking along, how far along them, and where they turned back.
//!
//! Walkers in the paper's scene, and people in corridors, keep to lanes: a
//! straight path walked back and forth. A track is short-lived (it ends when
//! the obstacle is hidden, merges with another or walks through the robot,
//! and a new one starts with no velocity), but its lane is not. So every
//! moving track with a steady velocity is matched to a lane (near its line
//! and parallel to it) or starts one; the lane keeps the extent its walkers
//! covered, their top speed and size, and each end at which one was seen to
//! reverse. The safety supervisor and the crossing planner then ask:
//!
//! - [`Traffic::lane_of`]: is this track (even a young one) on a known lane?
//!   Then it moves along that line at the lane's speed;
//! - [`Lane::position_after`]: where is a walker on it `t` from now, turning
//!   back at the ends seen;
//! - [`Traffic::blocks`]: would a robot standing here be in some lane's way?
//!
//! The memory holds [`MAX_LANES`] lanes, forgets one not seen for
//! `lane_memory_s`, and allocates nothing after [`Traffic::new`].

use ipc_types::{MAX_TRACKS, Track};
use nalgebra::{Point2, Vector2};

/// Most lanes remembered.
pub const MAX_LANES: usize = 32;

/// Parameters of the lane memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrafficParams {
    /// Whether lanes are learnt at all.
    pub enabled: bool,
    /// A track belongs to a lane when its centre is within this of the lane's line, m.
    pub lane_width_m: f64,
    /// ... and its direction within this angle of the line's, rad.
    pub lane_angle_rad: f64,
    /// Slowest track that teaches a lane, m/s.
    pub min_speed_m_s: f64,
    /// Youngest track that teaches a lane, scans.
    pub min_age_scans: u32,
    /// A lane not seen for this long is forgotten, s.
    pub memory_s: f64,
    /// How far beyond the extent seen a lane is taken to go on where no
    /// walker was seen to turn back, m.
    pub extension_m: f64,
}

/// A straight lane walked back and forth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lane {
    /// A point on the line (the mean of the walkers' centres seen), m.
    pub origin: Point2<f64>,
    /// Unit direction of the line.
    pub direction: Vector2<f64>,
    /// Extent walked, as distances along `direction` from `origin`: low end, m.
    pub low_m: f64,
    /// High end, m.
    pub high_m: f64,
    /// Whether a walker was seen to turn back at the low end.
    pub low_confirmed: bool,
    /// ... at the high end.
    pub high_confirmed: bool,
    /// Speed of its walkers, m/s (quick to rise, slow to fall).
    pub speed_m_s: f64,
    /// Size of its walkers, m.
    pub radius_m: f64,
    /// Sums of the centres seen, for the line's fit: count, x, y, xx, xy, yy
    /// (about the first centre, for precision).
    moments: [f64; 6],
    first: Point2<f64>,
    /// The track last seen on it, and which way it walked then (+1 along
    /// `direction`, -1 against).
    last_track: Option<(u32, i8)>,
    /// When it was last seen, s.
    last_seen_s: f64,
}

/// Scans of sight before a lane is believed.
const MIN_OBSERVATIONS: f64 = 10.0;
/// Shortest stretch walked before a lane is believed, m.
const MIN_EXTENT_M: f64 = 0.3;
/// A lane seen fewer times than it takes to be believed is forgotten after this, s.
const TENTATIVE_MEMORY_S: f64 = 2.0;
/// A turn within this of an end of the extent marks that end, m.
const NEAR_END_M: f64 = 0.5;

impl Lane {
    /// A lane with one walker seen on it.
    fn start(
        track_id: u32,
        center: Point2<f64>,
        heading: Vector2<f64>,
        speed: f64,
        radius_m: f64,
        time_s: f64,
    ) -> Self {
        // One sign for a line, so that two walkers on it agree.
        let direction = if heading.x > 0.0 || (heading.x == 0.0 && heading.y > 0.0) {
            heading
        } else {
            -heading
        };
        Self {
            origin: center,
            direction,
            low_m: 0.0,
            high_m: 0.0,
            low_confirmed: false,
            high_confirmed: false,
            speed_m_s: speed,
            radius_m,
            moments: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            first: center,
            last_track: Some((track_id, if heading.dot(&direction) > 0.0 { 1 } else { -1 })),
            last_seen_s: time_s,
        }
    }

    /// Whether enough was seen of it to believe in it.
    pub fn is_established(&self) -> bool {
        self.moments[0] >= MIN_OBSERVATIONS && self.high_m - self.low_m >= MIN_EXTENT_M
    }

    /// Distance of `point` from the line, m.
    pub fn lateral_m(&self, point: Point2<f64>) -> f64 {
        let d = point - self.origin;
        (d.x * self.direction.y - d.y * self.direction.x).abs()
    }

    /// Distance of `point` along the line from `origin`, m.
    pub fn along_m(&self, point: Point2<f64>) -> f64 {
        (point - self.origin).dot(&self.direction)
    }

    /// The low end the lane may reach: the end seen, or the extent seen
    /// plus `extension_m` where nobody turned back yet.
    pub fn low_limit_m(&self, extension_m: f64) -> f64 {
        if self.low_confirmed {
            self.low_m
        } else {
            self.low_m - extension_m
        }
    }

    /// The high end the lane may reach.
    pub fn high_limit_m(&self, extension_m: f64) -> f64 {
        if self.high_confirmed {
            self.high_m
        } else {
            self.high_m + extension_m
        }
    }

    /// Where a walker at distance `along_m` moving at signed speed
    /// `speed_m_s` along the lane is `t_s` from now: it turns back at each
    /// end seen and goes on past an end not seen, m along the line.
    pub fn position_after(&self, along_m: f64, speed_m_s: f64, t_s: f64) -> f64 {
        let mut s = along_m + speed_m_s * t_s;
        let (low, high) = (self.low_m, self.high_m);
        // At most a few reflections within any horizon the planner uses.
        for _ in 0..4 {
            if self.high_confirmed && s > high && high > low {
                s = 2.0 * high - s;
            } else if self.low_confirmed && s < low && high > low {
                s = 2.0 * low - s;
            } else {
                break;
            }
        }
        s
    }

    /// The point at distance `along_m` on the line.
    pub fn point_at(&self, along_m: f64) -> Point2<f64> {
        self.origin + self.direction * along_m
    }

    /// Takes in one scan's sight of track `track_id` walking on the lane.
    fn learn(
        &mut self,
        track_id: u32,
        center: Point2<f64>,
        velocity: Vector2<f64>,
        radius_m: f64,
        time_s: f64,
    ) {
        // The line: principal axis of the centres seen; until they spread
        // out, the walkers' headings.
        let d = center - self.first;
        let m = &mut self.moments;
        m[0] += 1.0;
        m[1] += d.x;
        m[2] += d.y;
        m[3] += d.x * d.x;
        m[4] += d.x * d.y;
        m[5] += d.y * d.y;
        let n = m[0];
        let (mx, my) = (m[1] / n, m[2] / n);
        let (sxx, sxy, syy) = (m[3] / n - mx * mx, m[4] / n - mx * my, m[5] / n - my * my);
        let old_direction = self.direction;
        if sxx + syy > 0.05 {
            let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
            let axis = Vector2::new(angle.cos(), angle.sin());
            self.direction = if axis.dot(&old_direction) >= 0.0 {
                axis
            } else {
                -axis
            };
        } else if let Some(heading) = velocity.try_normalize(1e-9) {
            let aligned = if heading.dot(&old_direction) >= 0.0 {
                heading
            } else {
                -heading
            };
            self.direction = (old_direction * 0.9 + aligned * 0.1)
                .try_normalize(1e-9)
                .unwrap_or(old_direction);
        }
        // Keep the extent where it was on the old line.
        let (low_point, high_point) = (self.point_at(self.low_m), self.point_at(self.high_m));
        self.origin = self.first + Vector2::new(mx, my);
        self.low_m = self.along_m(low_point);
        self.high_m = self.along_m(high_point);
        let along = self.along_m(center);

        // A track seen to turn near an end marks that end.
        let speed = velocity.norm();
        let signed = velocity.dot(&self.direction);
        let sign: i8 = if signed > 0.0 { 1 } else { -1 };
        let steady = signed.abs() > 0.5 * self.speed_m_s;
        if let Some((last_id, last_sign)) = self.last_track
            && last_id == track_id
            && steady
            && sign != last_sign
        {
            if last_sign > 0 && self.high_m - along < NEAR_END_M {
                self.high_confirmed = true;
            } else if last_sign < 0 && along - self.low_m < NEAR_END_M {
                self.low_confirmed = true;
            }
        }
        if steady || self.last_track.is_none_or(|(id, _)| id != track_id) {
            self.last_track = Some((track_id, sign));
        }
        // Walking on past an end seen means it was no end.
        if along > self.high_m {
            self.high_confirmed &= along - self.high_m < NEAR_END_M;
            self.high_m = along;
        }
        if along < self.low_m {
            self.low_confirmed &= self.low_m - along < NEAR_END_M;
            self.low_m = along;
        }
        // Quick to rise, so that no walker is faster than its lane for long.
        let rate = if speed > self.speed_m_s { 0.3 } else { 0.02 };
        self.speed_m_s += rate * (speed - self.speed_m_s);
        self.radius_m += 0.05 * (radius_m - self.radius_m);
        self.last_seen_s = time_s;
    }
}

/// The lanes learnt so far.
#[derive(Debug, Clone)]
pub struct Traffic {
    params: TrafficParams,
    lanes: Vec<Lane>,
    /// The lane of each track of the last update, in track order.
    assigned: [Option<u8>; MAX_TRACKS],
}

impl Traffic {
    /// An empty memory with room for [`MAX_LANES`] lanes.
    pub fn new(params: TrafficParams) -> Self {
        Self {
            params,
            lanes: Vec::with_capacity(MAX_LANES),
            assigned: [None; MAX_TRACKS],
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &TrafficParams {
        &self.params
    }

    /// The lanes remembered (established or not).
    pub fn lanes(&self) -> &[Lane] {
        &self.lanes
    }

    /// The lane of track `index` of the last [`Traffic::update`], as
    /// [`Traffic::lane_of`] finds it.
    pub fn lane_of_track(&self, index: usize) -> Option<usize> {
        self.assigned.get(index).copied().flatten().map(usize::from)
    }

    /// Learns from this cycle's tracks, seen at `time_s`, then finds the
    /// lane of each ([`Traffic::lane_of_track`]).
    pub fn update(&mut self, tracks: &[Track], time_s: f64) {
        self.assigned = [None; MAX_TRACKS];
        if !self.params.enabled {
            return;
        }
        self.learn(tracks, time_s);
        let mut assigned = [None; MAX_TRACKS];
        for (slot, track) in assigned.iter_mut().zip(tracks) {
            *slot = self.lane_of(track).map(|index| index as u8);
        }
        self.assigned = assigned;
    }

    fn learn(&mut self, tracks: &[Track], time_s: f64) {
        let memory_s = self.params.memory_s;
        self.lanes.retain(|lane| {
            let since = time_s - lane.last_seen_s;
            since <= memory_s && (lane.is_established() || since <= TENTATIVE_MEMORY_S)
        });
        for track in tracks {
            let velocity = Vector2::new(track.vx_m_s, track.vy_m_s);
            let speed = velocity.norm();
            if !track.is_moving()
                || track.missed_scans > 0
                || track.age_scans < self.params.min_age_scans
                || speed < self.params.min_speed_m_s
            {
                continue;
            }
            let center = Point2::new(track.x_m, track.y_m);
            let heading = velocity / speed;
            match self.matching_lane(center, Some(heading), false) {
                Some(index) => {
                    self.lanes[index].learn(track.id, center, velocity, track.radius_m, time_s)
                }
                None => {
                    let lane =
                        Lane::start(track.id, center, heading, speed, track.radius_m, time_s);
                    if self.lanes.len() < MAX_LANES {
                        self.lanes.push(lane);
                    } else if let Some(oldest) = self
                        .lanes
                        .iter_mut()
                        .min_by(|a, b| a.last_seen_s.total_cmp(&b.last_seen_s))
                    {
                        *oldest = lane;
                    }
                }
            }
        }
    }

    /// Index of the established lane `track` walks on, if any: near its
    /// line, within its reach, and parallel to it (of several such, the one
    /// seen longest). A track too slow to show
    /// a direction (just started, or turning at an end) is on a lane only
    /// if exactly one lane passes there.
    pub fn lane_of(&self, track: &Track) -> Option<usize> {
        if !self.params.enabled {
            return None;
        }
        let center = Point2::new(track.x_m, track.y_m);
        let velocity = Vector2::new(track.vx_m_s, track.vy_m_s);
        match velocity
            .try_normalize(1e-9)
            .filter(|_| velocity.norm() >= self.params.min_speed_m_s)
        {
            Some(heading) => self.matching_lane(center, Some(heading), true),
            None => {
                let index = self.matching_lane(center, None, true)?;
                let others = self
                    .lanes
                    .iter()
                    .enumerate()
                    .filter(|&(i, lane)| {
                        i != index
                            && lane.is_established()
                            && self.within(lane, center, self.params.lane_width_m)
                    })
                    .count();
                (others == 0).then_some(index)
            }
        }
    }

    /// Whether a robot of radius `robot_radius_m` standing at `place`
    /// would be in some established lane's way, with `clearance_m` kept.
    pub fn blocks(&self, place: Point2<f64>, robot_radius_m: f64, clearance_m: f64) -> bool {
        let extension = self.params.extension_m;
        self.lanes
            .iter()
            .filter(|lane| lane.is_established())
            .any(|lane| {
                let reach = lane.radius_m + robot_radius_m + clearance_m;
                let along = lane.along_m(place);
                lane.lateral_m(place) < reach
                    && along > lane.low_limit_m(extension) - reach
                    && along < lane.high_limit_m(extension) + reach
            })
    }

    /// Whether `center` lies within `width` of `lane`'s line, along the
    /// stretch it may reach.
    fn within(&self, lane: &Lane, center: Point2<f64>, width: f64) -> bool {
        let extension = self.params.extension_m;
        let along = lane.along_m(center);
        lane.lateral_m(center) < width
            && along > lane.low_limit_m(extension) - width
            && along < lane.high_limit_m(extension) + width
    }

    fn matching_lane(
        &self,
        center: Point2<f64>,
        heading: Option<Vector2<f64>>,
        established: bool,
    ) -> Option<usize> {
        let cos_max = self.params.lane_angle_rad.cos();
        let width = self.params.lane_width_m;
        self.lanes
            .iter()
            .enumerate()
            .filter(|(_, lane)| {
                (!established || lane.is_established())
                    && self.within(lane, center, width)
                    && heading.is_none_or(|h| h.dot(&lane.direction).abs() >= cos_max)
            })
            .min_by(|(_, a), (_, b)| {
                if established {
                    // Of the lanes a walker may be on (pieces of one line,
                    // started where its velocity was off by more than the
                    // angle allowed), the one seen longest, whose direction
                    // is the best estimate: a short piece's may point
                    // across the line.
                    b.moments[0].total_cmp(&a.moments[0])
                } else {
                    a.lateral_m(center).total_cmp(&b.lateral_m(center))
                }
            })
            .map(|(index, _)| index)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::TRACK_SEEN;

    fn params() -> TrafficParams {
        TrafficParams {
            enabled: true,
            lane_width_m: 0.3,
            lane_angle_rad: 20f64.to_radians(),
            min_speed_m_s: 0.2,
            min_age_scans: 5,
            memory_s: 30.0,
            extension_m: 1.0,
        }
    }

    fn walker(x: f64, y: f64, vx: f64, vy: f64) -> Track {
        crate::test_support::walker(x, y, vx, vy, 20)
    }

    /// A walker going back and forth on x = 1 between y = -1 and y = 2 at 1 m/s.
    fn learn_ping_pong(traffic: &mut Traffic, seconds: f64) {
        let mut t = 0.0;
        while t < seconds {
            let phase = t % 6.0;
            let (y, vy) = if phase < 3.0 {
                (-1.0 + phase, 1.0)
            } else {
                (2.0 - (phase - 3.0), -1.0)
            };
            traffic.update(&[walker(1.0, y, 0.0, vy)], t);
            t += 0.05;
        }
    }

    #[test]
    fn a_walker_going_back_and_forth_teaches_one_lane_with_both_ends() {
        let mut traffic = Traffic::new(params());
        learn_ping_pong(&mut traffic, 13.0);
        assert_eq!(traffic.lanes().len(), 1);
        let lane = traffic.lanes()[0];
        assert!(lane.low_confirmed && lane.high_confirmed, "{lane:?}");
        let (low, high) = (lane.point_at(lane.low_m), lane.point_at(lane.high_m));
        assert!(
            (low.y + 1.0).abs() < 0.1 && (high.y - 2.0).abs() < 0.1,
            "{low} {high}"
        );
    }

    #[test]
    fn a_walker_is_predicted_to_turn_back_at_an_end_seen() {
        let mut traffic = Traffic::new(params());
        learn_ping_pong(&mut traffic, 13.0);
        let lane = traffic.lanes()[0];
        let along = lane.along_m(Point2::new(1.0, 1.5));
        let speed = if lane.direction.y > 0.0 { 1.0 } else { -1.0 };
        // 0.5 m before the end at y = 2, walking to it: 1 s later it is back at 1.5.
        let back = lane.point_at(lane.position_after(along, speed, 1.0));
        assert!((back.y - 1.5).abs() < 0.1, "{back}");
    }

    #[test]
    fn a_young_track_on_a_known_lane_is_found_on_it() {
        let mut traffic = Traffic::new(params());
        learn_ping_pong(&mut traffic, 7.0);
        let mut young = walker(1.05, 0.3, 0.0, 0.0);
        young.age_scans = 1;
        young.flags = TRACK_SEEN;
        assert_eq!(traffic.lane_of(&young), Some(0));
        assert_eq!(traffic.lane_of(&walker(2.0, 0.3, 0.0, 0.0)), None);
    }

    #[test]
    fn standing_in_a_lane_blocks_it_and_beside_it_does_not() {
        let mut traffic = Traffic::new(params());
        learn_ping_pong(&mut traffic, 13.0);
        assert!(traffic.blocks(Point2::new(1.2, 0.5), 0.2, 0.1));
        assert!(!traffic.blocks(Point2::new(1.7, 0.5), 0.2, 0.1));
        // Beyond an end seen, with room for both bodies.
        assert!(!traffic.blocks(Point2::new(1.0, 2.7), 0.2, 0.1));
    }

    #[test]
    fn a_lane_not_seen_for_its_memory_is_forgotten() {
        let mut traffic = Traffic::new(params());
        learn_ping_pong(&mut traffic, 2.0);
        traffic.update(&[], 40.0);
        assert!(traffic.lanes().is_empty());
    }
}

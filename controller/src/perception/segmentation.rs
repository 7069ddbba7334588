//! Segmentation (ALGORITHM.md sections 1.2 to 1.4): runs of neighbouring points
//! become clusters; small ones are noise, wide ones structure, the rest
//! obstacle candidates with a centre (paper Eq. 2) and a radius.

use ipc_types::MAX_BEAMS;
use nalgebra::{Point2, Vector2};

use std::f64::consts::{FRAC_PI_2, PI};

use super::TrackingConfig;
use super::beams::{Beams, Frame, wrapping_span};
use super::config::CentreEstimate;
use super::static_cells::StaticCells;
use super::static_map::{Ground, StaticMap};

/// A cluster wider than an obstacle is a wall when its points lie this
/// close to the chord between its ends, m.
const WALL_TOLERANCE_M: f64 = 0.05;
/// A cluster wider than an obstacle is structure seen from inside (a
/// corner, a corridor's end, a niche) when a point lies this far behind
/// the chord between its ends, on the side away from the sensor, m.
/// Obstacles side by side bulge towards the sensor; where two touch, the
/// notch between them lies a few centimetres behind the chord at most.
const CONCAVE_TOLERANCE_M: f64 = 0.15;

/// An obstacle candidate: a cluster that is neither noise nor structure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Cluster {
    /// Index of its first beam; its beams run on from there, across the seam of a full turn.
    pub(super) first_beam: usize,
    /// Number of its beams, all valid.
    pub(super) beam_count: usize,
    /// Mean of its points, in the odometry frame, m.
    pub(super) center: Point2<f64>,
    /// Largest distance from the centre to a point, at least the configured minimum, m.
    pub(super) radius_m: f64,
    /// Whether an end of the cluster may be hidden: the beam beyond it hit
    /// something nearer, or the field of view ends there. The centre of such a
    /// cluster moves with the shadow, not with the object.
    pub(super) occluded: bool,
    /// What its points lie on in the static map (set by the tracker).
    pub(super) ground: Ground,
    /// Whether it is two legs joined into one person.
    pub(super) legs: bool,
}

/// The obstacle candidates of the current scan, and the per-beam buffer that
/// finds them; sized once for [`MAX_BEAMS`] beams.
#[derive(Debug, Clone)]
pub(super) struct Segmentation {
    /// Whether beam i continues the cluster of the beam before it (for beam
    /// 0 in a full turn: the last beam).
    linked: Vec<bool>,
    clusters: Vec<Cluster>,
}

impl Segmentation {
    /// Buffers for a scan of [`MAX_BEAMS`] beams cut into clusters of at
    /// least `min_points` points.
    pub(super) fn new(min_points: u32) -> Self {
        Self {
            linked: vec![false; MAX_BEAMS],
            clusters: Vec::with_capacity(max_clusters(min_points)),
        }
    }

    /// Most clusters a scan can hold.
    pub(super) fn max_clusters(&self) -> usize {
        self.clusters.capacity()
    }

    /// The obstacle candidates found by the last [`run`](Self::run).
    pub(super) fn clusters(&self) -> &[Cluster] {
        &self.clusters
    }

    /// Joins the two legs of a person into one cluster: two clusters next
    /// to each other in the list (in beam order), each no wider than
    /// `leg_radius_max_m`, whose centres are at most `leg_pair_m` apart.
    /// The person is between the legs; its beams run from the first leg's
    /// first to the second leg's last (the background seen between them
    /// included).
    fn pair_legs(&mut self, n: usize, config: &TrackingConfig) {
        if config.leg_radius_max_m <= 0.0 {
            return;
        }
        let is_leg = |c: &Cluster| c.radius_m <= config.leg_radius_max_m;
        let mut kept = 0;
        let mut i = 0;
        while i < self.clusters.len() {
            let a = self.clusters[i];
            let pair = self.clusters.get(i + 1).copied().filter(|b| {
                is_leg(&a) && is_leg(b) && (a.center - b.center).norm() <= config.leg_pair_m
            });
            self.clusters[kept] = match pair {
                Some(b) => {
                    let gap_m = (a.center - b.center).norm();
                    i += 2;
                    Cluster {
                        first_beam: a.first_beam,
                        beam_count: (b.first_beam + b.beam_count + n - a.first_beam) % n,
                        center: nalgebra::center(&a.center, &b.center),
                        radius_m: 0.5 * gap_m + a.radius_m.max(b.radius_m),
                        occluded: a.occluded || b.occluded,
                        ground: Ground::weighted(&a.ground, a.beam_count, &b.ground, b.beam_count),
                        legs: true,
                    }
                }
                None => {
                    i += 1;
                    a
                }
            };
            kept += 1;
        }
        self.clusters.truncate(kept);
    }

    /// Cuts the loaded scan into clusters and keeps the obstacle candidates,
    /// their centres mapped into the odometry frame by `sensor_in_odom`.
    pub(super) fn run(&mut self, beams: &Beams, config: &TrackingConfig, sensor_in_odom: &Frame) {
        self.clusters.clear();
        let n = beams.len();
        if n == 0 {
            return;
        }
        self.link(beams, config);
        let linked = &self.linked[..n];
        let mut keep = |first_beam, beam_count| {
            keep_if_candidate(
                first_beam,
                beam_count,
                beams,
                config,
                sensor_in_odom,
                &mut self.clusters,
            );
        };
        // Walking from a break (beams start..n, then 0..start) keeps a cluster
        // that spans the seam whole; with no break at all, every beam is one
        // cluster.
        let start = linked.iter().position(|&l| !l).unwrap_or(0);
        let mut taken_after_seam = 0;
        let mut i = start;
        while i < n {
            if !beams.valid[i] {
                i += 1;
                continue;
            }
            let mut beam_count = 1 + linked_run(&linked[i + 1..]);
            if i + beam_count == n {
                // Beam 0 is linked only in a full turn.
                taken_after_seam = linked_run(&linked[..start]);
                beam_count += taken_after_seam;
            }
            keep(i, beam_count);
            i += beam_count;
        }
        let mut i = taken_after_seam;
        while i < start {
            if !beams.valid[i] {
                i += 1;
                continue;
            }
            let beam_count = 1 + linked_run(&linked[i + 1..start]);
            keep(i, beam_count);
            i += beam_count;
        }
    }

    /// Finds what each candidate lies on in `map` (or, with the map off,
    /// on the static `cells`), then pairs legs.
    pub(super) fn place_and_pair(
        &mut self,
        map: &StaticMap,
        cells: &StaticCells,
        beams: &Beams,
        frame: &Frame,
        config: &TrackingConfig,
    ) {
        for cluster in &mut self.clusters {
            let (first, count) = (cluster.first_beam, cluster.beam_count);
            if config.static_map {
                cluster.ground = map.ground(beams, first, count, frame, config);
            } else if config.static_cells {
                cluster.ground = Ground {
                    static_fraction: cells.static_fraction(beams, first, count, frame, config),
                    free_fraction: 0.0,
                };
            }
        }
        self.pair_legs(beams.len(), config);
    }

    /// Fills `linked` in one pass with no branches on the data, so that the
    /// per-beam work of segmentation stays cheap.
    fn link(&mut self, beams: &Beams, config: &TrackingConfig) {
        let n = beams.len();
        let breakpoint = Breakpoint {
            abs_m: config.break_abs_m,
            per_range: config.break_rel * beams.increment_abs_rad(),
        };
        let linked = &mut self.linked[..n];
        linked[0] = beams.wraps() && breakpoint.joins(beams, n - 1, 0);
        for (i, link) in linked.iter_mut().enumerate().skip(1) {
            *link = breakpoint.joins(beams, i - 1, i);
        }
    }
}

/// Number of leading `true`s: how many beams continue a cluster.
fn linked_run(linked: &[bool]) -> usize {
    linked.iter().position(|&l| !l).unwrap_or(linked.len())
}

/// The adaptive breakpoint `max(break_abs, break_rel * r * angle_increment)`.
struct Breakpoint {
    abs_m: f64,
    /// `break_rel * angle_increment`, m per m of range.
    per_range: f64,
}

impl Breakpoint {
    /// Whether beams `a` and `b` are both valid and their points within the
    /// breakpoint. The nearer range sets it, so that the test does not depend
    /// on the direction of the sweep.
    #[inline(always)]
    fn joins(&self, beams: &Beams, a: usize, b: usize) -> bool {
        let (ra, rb) = (beams.range_m[a], beams.range_m[b]);
        let adaptive_m = self.per_range * if ra < rb { ra } else { rb };
        let breakpoint_m = if adaptive_m > self.abs_m {
            adaptive_m
        } else {
            self.abs_m
        };
        let gap_sq = (beams.point[b] - beams.point[a]).norm_squared();
        beams.valid[a] & beams.valid[b] & (gap_sq <= breakpoint_m * breakpoint_m)
    }
}

/// Keeps the cluster of `beam_count` beams from `first_beam` (wrapping) if
/// it is an obstacle candidate: neither noise nor structure.
fn keep_if_candidate(
    first_beam: usize,
    beam_count: usize,
    beams: &Beams,
    config: &TrackingConfig,
    frame: &Frame,
    clusters: &mut Vec<Cluster>,
) {
    if beam_count < config.min_points as usize {
        return;
    }
    let n = beams.len();
    let last_beam = (first_beam + beam_count - 1) % n;
    // The chord measures a straight or convex cluster (and rules out most
    // walls before any work per point); the radius catches a concave one
    // whose ends meet (a room around the robot).
    let chord = (beams.point[last_beam] - beams.point[first_beam]).norm();
    let blob_extent = config.max_blob_extent_m.max(config.max_obstacle_extent_m);
    if chord > blob_extent {
        return;
    }
    let span = wrapping_span(first_beam, beam_count, n);
    // Wider than an obstacle: a wall, unless it bulges towards the sensor
    // (obstacles side by side, or walking through each other, seen as one
    // cluster). Straight, two straight pieces (a wall's corner seen from
    // outside), hollow as seen from the sensor (a corner seen from inside,
    // a corridor's end) or round the sensor: structure.
    if chord > config.max_obstacle_extent_m
        && (is_straight(
            beams,
            span.clone(),
            (first_beam, last_beam),
            chord,
            WALL_TOLERANCE_M,
        ) || beam_count as f64 * beams.increment_abs_rad() >= PI
            || is_hollow(beams, span.clone(), (first_beam, last_beam), chord)
            || is_corner(beams, span.clone(), (first_beam, last_beam), chord))
    {
        return;
    }
    // Narrower than that limit, a straight run longer than any walker's
    // visible side can be (a wall stub, a box's side), or a corner with such
    // a run in it, is structure too.
    if config.wall_min_chord_m > 0.0
        && chord <= config.max_obstacle_extent_m
        && (chord >= config.wall_min_chord_m
            && is_straight(
                beams,
                span.clone(),
                (first_beam, last_beam),
                chord,
                WALL_TOLERANCE_M,
            )
            || corner_longest_piece_m(beams, span.clone(), (first_beam, last_beam), chord)
                .is_some_and(|piece_m| piece_m >= config.wall_min_chord_m))
    {
        return;
    }
    // Across the seam of a full turn every beam has neighbours; a partial
    // scan has none beyond its first and last beams.
    let before = (first_beam > 0 || beams.wraps()).then(|| (first_beam + n - 1) % n);
    let after = (last_beam + 1 < n || beams.wraps()).then(|| (last_beam + 1) % n);
    if config.grazing_angle_deg > 0.0
        && beam_count < n
        && is_grazing_piece(
            beams,
            span.clone(),
            (first_beam, last_beam),
            chord,
            (before, after),
            config.grazing_angle_deg.to_radians().cos(),
        )
    {
        return;
    }
    let sum: Vector2<f64> = span
        .clone()
        .into_iter()
        .flatten()
        .map(|i| beams.point[i].coords)
        .sum();
    let mean = Point2::from(sum / beam_count as f64);
    let (radius_sq, nearest_m) = span
        .into_iter()
        .flatten()
        .map(|i| ((beams.point[i] - mean).norm_squared(), beams.range_m[i]))
        .fold((0.0_f64, f64::INFINITY), |(r, d), (ri, di)| {
            (r.max(ri), d.min(di))
        });
    let radius = radius_sq.sqrt();
    if radius > blob_extent {
        return;
    }
    let occluded = beam_count < n
        && (hidden_beyond(beams, first_beam, before) || hidden_beyond(beams, last_beam, after));
    let (center, radius) = match config.centre {
        CentreEstimate::Mean => (mean, radius),
        CentreEstimate::Disc => disc_fit(beams, first_beam, last_beam, nearest_m)
            .filter(|&(_, r)| r <= blob_extent)
            .unwrap_or((mean, radius)),
    };
    debug_assert!(
        clusters.len() < clusters.capacity(),
        "sized in Segmentation::new"
    );
    clusters.push(Cluster {
        first_beam,
        beam_count,
        center: frame.local_to_parent(center),
        radius_m: radius.max(config.min_obstacle_radius_m),
        occluded,
        ground: Ground::default(),
        legs: false,
    });
}

/// The disc that a whole cluster is the near side of, in the sensor frame:
/// centre and radius, or `None` when the geometry says it is no disc.
///
/// A disc of radius `r` whose centre is `D` away fills the half angle
/// `beta = asin(r / D)` as seen from the sensor, and its nearest point is
/// `D - r` away; from the angle between the cluster's end beams (plus the
/// half beam on either side that the ends may reach into) and the nearest
/// range, `D = nearest / (1 - sin beta)` and `r = D sin beta`, with the centre
/// on the bisector of the end beams. The mean of the points (paper Eq. 2)
/// lies between the centre and the sensor, by about `0.8 r` (the visible
/// half of a disc seen from afar): a bias that makes every obstacle look
/// nearer and slides as the robot drives round it.
fn disc_fit(
    beams: &Beams,
    first_beam: usize,
    last_beam: usize,
    nearest_m: f64,
) -> Option<(Point2<f64>, f64)> {
    let first = beams.point[first_beam].coords / beams.range_m[first_beam];
    let last = beams.point[last_beam].coords / beams.range_m[last_beam];
    let bisector = (first + last).try_normalize(1e-9)?;
    let spread_rad = first.dot(&last).clamp(-1.0, 1.0).acos();
    let half_angle_rad = 0.5 * (spread_rad + beams.increment_abs_rad());
    if half_angle_rad.is_nan() || half_angle_rad >= FRAC_PI_2 - 0.05 {
        return None;
    }
    let sin_half = half_angle_rad.sin();
    let distance_m = nearest_m / (1.0 - sin_half);
    Some((Point2::from(bisector * distance_m), distance_m * sin_half))
}

/// Whether every point of the cluster lies within `tolerance_m` of the
/// chord between its ends (a wall or a box's side seen edge to edge).
fn is_straight(
    beams: &Beams,
    span: [std::ops::Range<usize>; 2],
    (first_beam, last_beam): (usize, usize),
    chord_m: f64,
    tolerance_m: f64,
) -> bool {
    let from = beams.point[first_beam];
    let along = (beams.point[last_beam] - from) / chord_m;
    span.into_iter().flatten().all(|i| {
        let d = beams.point[i] - from;
        (d.x * along.y - d.y * along.x).abs() <= tolerance_m
    })
}

/// Whether some point of the cluster lies more than
/// [`CONCAVE_TOLERANCE_M`] behind the chord between its ends, on the side
/// away from the sensor (the sensor frame's origin): the inside of a corner
/// or of a corridor's end, which no group of convex obstacles shows.
fn is_hollow(
    beams: &Beams,
    span: [std::ops::Range<usize>; 2],
    (first_beam, last_beam): (usize, usize),
    chord_m: f64,
) -> bool {
    let from = beams.point[first_beam];
    let along = (beams.point[last_beam] - from) / chord_m;
    let side = |d: Vector2<f64>| d.x * along.y - d.y * along.x;
    // The sensor's side of the chord; positive beyond it.
    let sensor_side = side(Point2::origin() - from);
    let away = if sensor_side > 0.0 { -1.0 } else { 1.0 };
    span.into_iter()
        .flatten()
        .any(|i| away * side(beams.point[i] - from) > CONCAVE_TOLERANCE_M)
}

/// Whether the cluster is two straight pieces meeting at the point
/// farthest from the chord between its ends (each within
/// [`WALL_TOLERANCE_M`] of its own chord): the corner of a wall or of a
/// large box. Obstacles side by side are arcs, far from straight.
fn is_corner(
    beams: &Beams,
    span: [std::ops::Range<usize>; 2],
    ends: (usize, usize),
    chord_m: f64,
) -> bool {
    corner_longest_piece_m(beams, span, ends, chord_m).is_some()
}

/// For a cluster that [`is_corner`]: the length of its longer straight
/// piece, m; `None` for any other cluster.
fn corner_longest_piece_m(
    beams: &Beams,
    span: [std::ops::Range<usize>; 2],
    (first_beam, last_beam): (usize, usize),
    chord_m: f64,
) -> Option<f64> {
    let from = beams.point[first_beam];
    let along = (beams.point[last_beam] - from) / chord_m;
    let off_chord = |i: usize| {
        let d = beams.point[i] - from;
        (d.x * along.y - d.y * along.x).abs()
    };
    let (corner_order, corner_beam) = span
        .clone()
        .into_iter()
        .flatten()
        .enumerate()
        .max_by(|&(_, a), &(_, b)| off_chord(a).total_cmp(&off_chord(b)))?;
    let corner = beams.point[corner_beam];
    let off_piece =
        |a: Point2<f64>, b: Point2<f64>, p: Point2<f64>| match (b - a).try_normalize(1e-9) {
            Some(u) => {
                let d = p - a;
                (d.x * u.y - d.y * u.x).abs()
            }
            None => (p - a).norm(),
        };
    let last = beams.point[last_beam];
    let straight_pieces = span.into_iter().flatten().enumerate().all(|(order, i)| {
        let p = beams.point[i];
        let off_m = if order <= corner_order {
            off_piece(from, corner, p)
        } else {
            off_piece(corner, last, p)
        };
        off_m <= WALL_TOLERANCE_M
    });
    straight_pieces.then(|| (corner - from).norm().max((last - corner).norm()))
}

/// Whether the cluster is a piece of a longer straight surface seen at
/// grazing incidence: its points lie within [`WALL_TOLERANCE_M`] of the
/// chord, the chord lies within the angle whose cosine is `cos_max` of the
/// line of sight to its middle, and the return beyond one of its ends
/// (`beyond`: before the first beam, after the last) lies on the chord's
/// line past that end. Along a wall seen at a flat angle the gaps between
/// neighbouring returns grow past the adaptive breakpoint, which cuts the
/// wall into such pieces; their centres slide as the robot drives. The
/// visible side of a walker faces the sensor, across the line of sight.
fn is_grazing_piece(
    beams: &Beams,
    span: [std::ops::Range<usize>; 2],
    (first_beam, last_beam): (usize, usize),
    chord_m: f64,
    (before, after): (Option<usize>, Option<usize>),
    cos_max: f64,
) -> bool {
    if chord_m <= 1e-6 {
        return false;
    }
    let from = beams.point[first_beam];
    let along = (beams.point[last_beam] - from) / chord_m;
    let middle = from + along * (0.5 * chord_m);
    let Some(sight) = middle.coords.try_normalize(1e-9) else {
        return false;
    };
    if along.dot(&sight).abs() < cos_max {
        return false;
    }
    let continues = |beyond: Option<usize>, past_last: bool| {
        beyond.is_some_and(|b| {
            let d = beams.point[b] - from;
            let ahead = d.dot(&along);
            beams.valid[b]
                && (d.x * along.y - d.y * along.x).abs() <= WALL_TOLERANCE_M
                && if past_last {
                    ahead > chord_m
                } else {
                    ahead < 0.0
                }
        })
    };
    (continues(before, false) || continues(after, true))
        && is_straight(
            beams,
            span,
            (first_beam, last_beam),
            chord_m,
            WALL_TOLERANCE_M,
        )
}

/// Most clusters a scan can hold with `min_points` points each.
fn max_clusters(min_points: u32) -> usize {
    MAX_BEAMS.div_ceil(min_points.max(1) as usize)
}

/// Whether the object seen by the end beam `end` may continue unseen past
/// it: the beam beyond is a nearer return, or there is none (the field of
/// view ends).
fn hidden_beyond(beams: &Beams, end: usize, beyond: Option<usize>) -> bool {
    beyond.is_none_or(|b| beams.valid[b] && beams.range_m[b] < beams.range_m[end])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::RobotState;
    use ipc_types::{LaserScan, Zeroable};
    use std::f64::consts::{PI, TAU};

    fn clusters_of(angle_min: f64, increment: f64, ranges: &[f32]) -> Vec<Cluster> {
        clusters_with(&TrackingConfig::default(), angle_min, increment, ranges)
    }

    fn clusters_with(
        config: &TrackingConfig,
        angle_min: f64,
        increment: f64,
        ranges: &[f32],
    ) -> Vec<Cluster> {
        let mut scan = LaserScan::zeroed();
        scan.angle_min_rad = angle_min as f32;
        scan.angle_increment_rad = increment as f32;
        scan.range_min_m = 0.05;
        scan.range_max_m = 20.0;
        scan.set_ranges(ranges);
        let mut beams = Beams::new();
        beams.load(&scan);
        let frame = Frame::sensor_in_odom(&scan, &RobotState::default());
        let mut segmentation = Segmentation::new(1);
        segmentation.run(&beams, config, &frame);
        segmentation.clusters().to_vec()
    }

    /// 360 beams at 1 degree, all without return except `hits` (beam, range).
    fn full_turn(hits: &[(usize, f32)]) -> Vec<f32> {
        let mut ranges = vec![f32::INFINITY; 360];
        for &(i, r) in hits {
            ranges[i] = r;
        }
        ranges
    }

    #[test]
    fn neighbouring_points_at_one_range_form_one_cluster() {
        let ranges = full_turn(&[(10, 2.0), (11, 2.0), (12, 2.0), (13, 2.0)]);
        let clusters = clusters_of(0.0, TAU / 360.0, &ranges);
        assert_eq!(clusters.len(), 1);
        assert_eq!((clusters[0].first_beam, clusters[0].beam_count), (10, 4));
        // Mean of four points on an arc of radius 2 around 11.5 degrees.
        let bearing = clusters[0].center.y.atan2(clusters[0].center.x);
        assert!((bearing - 11.5f64.to_radians()).abs() < 1e-6);
    }

    #[test]
    fn a_jump_in_range_beyond_the_breakpoint_splits_a_cluster() {
        let ranges = full_turn(&[
            (10, 2.0),
            (11, 2.0),
            (12, 2.0),
            (13, 2.5),
            (14, 2.5),
            (15, 2.5),
        ]);
        let clusters = clusters_of(0.0, TAU / 360.0, &ranges);
        assert_eq!(clusters.len(), 2);
    }

    #[test]
    fn the_breakpoint_grows_with_range() {
        // A 0.15 m step in range breaks a cluster at 1 m (breakpoint 0.10 m)
        // but not at 4 m (breakpoint 3 * 4 m * 1 degree = 0.21 m).
        let near = full_turn(&[(10, 1.0), (11, 1.15), (12, 1.3)]);
        assert_eq!(clusters_of(0.0, TAU / 360.0, &near).len(), 0);
        let far = full_turn(&[(10, 4.0), (11, 4.15), (12, 4.3)]);
        assert_eq!(clusters_of(0.0, TAU / 360.0, &far).len(), 1);
    }

    #[test]
    fn an_invalid_beam_breaks_a_cluster() {
        let mut ranges = full_turn(&[
            (10, 2.0),
            (11, 2.0),
            (12, 2.0),
            (14, 2.0),
            (15, 2.0),
            (16, 2.0),
        ]);
        ranges[13] = f32::NAN;
        assert_eq!(clusters_of(0.0, TAU / 360.0, &ranges).len(), 2);
    }

    /// Ranges of a full turn at 1 degree seeing only a straight wall along
    /// y = 0.8 m from x = 0.5 to 8 m, with a fixed pattern of range noise
    /// within 2 cm (which decides where the breakpoint cuts it).
    fn wall_along_the_sight() -> Vec<f32> {
        let hits: Vec<(usize, f32)> = (1..60)
            .filter_map(|i| {
                let angle = f64::from(i as u32).to_radians();
                let noise_m = 0.02 * (f64::from((i as u32 * 7919) % 13) / 6.0 - 1.0);
                let range = 0.8 / angle.sin() + noise_m;
                let x = range * angle.cos();
                (0.5..=8.0).contains(&x).then_some((i, range as f32))
            })
            .collect();
        full_turn(&hits)
    }

    #[test]
    fn a_wall_seen_at_a_flat_angle_gives_no_candidate() {
        // The breakpoint cuts the wall into straight pieces of a few points
        // each, every one continuing its neighbours' line.
        let ranges = wall_along_the_sight();
        let old = TrackingConfig {
            grazing_angle_deg: 0.0,
            ..TrackingConfig::default()
        };
        assert!(
            !clusters_with(&old, 0.0, TAU / 360.0, &ranges).is_empty(),
            "the scene cuts the wall into pieces"
        );
        assert_eq!(clusters_of(0.0, TAU / 360.0, &ranges), vec![]);
    }

    #[test]
    fn a_disc_beside_a_wall_seen_at_a_flat_angle_stays_a_candidate() {
        // A walker of radius 0.25 m at 2 m straight ahead, the wall beside it.
        let wall = wall_along_the_sight();
        let disc = disc_ahead(2.0, 0.25);
        let ranges: Vec<f32> = wall.iter().zip(&disc).map(|(w, d)| w.min(*d)).collect();
        let clusters = clusters_of(0.0, TAU / 360.0, &ranges);
        assert!(
            clusters
                .iter()
                .any(|c| (c.center - Point2::new(1.8, 0.0)).norm() < 0.1),
            "{clusters:?}"
        );
    }

    /// Ranges of a full turn at 1 degree seeing a disc of `radius_m` whose
    /// centre is `distance_m` straight ahead, and nothing else.
    fn disc_ahead(distance_m: f64, radius_m: f64) -> Vec<f32> {
        (0..360)
            .map(|i| {
                let angle = f64::from(i as u32).to_radians();
                let along = distance_m * angle.cos();
                let miss_sq = distance_m * distance_m - along * along;
                if along > 0.0 && miss_sq < radius_m * radius_m {
                    (along - (radius_m * radius_m - miss_sq).sqrt()) as f32
                } else {
                    f32::INFINITY
                }
            })
            .collect()
    }

    #[test]
    fn a_wall_stub_narrower_than_an_obstacle_is_structure() {
        // A 0.8 m piece of wall along x = 1.2 m, seen face on, whole.
        let hits: Vec<(usize, f32)> = (0..360)
            .filter_map(|i| {
                let angle = f64::from(i as u32).to_radians();
                let range = 1.2 / angle.cos();
                let y = range * angle.sin();
                (angle.cos() > 0.0 && y.abs() <= 0.4).then_some((i, range as f32))
            })
            .collect();
        let ranges = full_turn(&hits);
        let off = TrackingConfig::default();
        assert_eq!(clusters_with(&off, 0.0, TAU / 360.0, &ranges).len(), 1);
        assert_eq!(
            clusters_with(&wall_stubs_on(), 0.0, TAU / 360.0, &ranges),
            vec![]
        );
    }

    fn wall_stubs_on() -> TrackingConfig {
        TrackingConfig {
            wall_min_chord_m: 0.5,
            ..TrackingConfig::default()
        }
    }

    #[test]
    fn the_largest_walker_stays_a_candidate_with_wall_stubs_on() {
        // Radius 0.4 m, the generator's largest, near and far.
        for distance_m in [0.8, 1.5, 3.0] {
            let ranges = disc_ahead(distance_m, 0.4);
            let clusters = clusters_with(&wall_stubs_on(), 0.0, TAU / 360.0, &ranges);
            assert_eq!(clusters.len(), 1, "at {distance_m} m");
        }
    }

    #[test]
    fn fewer_than_min_points_is_noise() {
        let ranges = full_turn(&[(10, 2.0), (11, 2.0)]);
        assert!(clusters_of(0.0, TAU / 360.0, &ranges).is_empty());
    }

    #[test]
    fn a_cluster_wider_than_the_extent_limit_is_structure_as_spec_has_it() {
        // 40 degrees at 2 m: a chord of 1.4 m.
        let hits: Vec<(usize, f32)> = (100..140).map(|i| (i, 2.0)).collect();
        let config = TrackingConfig {
            max_blob_extent_m: 1.0,
            ..TrackingConfig::default()
        };
        assert!(clusters_with(&config, 0.0, TAU / 360.0, &full_turn(&hits)).is_empty());
    }

    #[test]
    fn a_straight_wall_wider_than_the_extent_limit_is_structure() {
        // A wall 2 m ahead (x = 2), seen from -20 to +20 degrees.
        let hits: Vec<(usize, f32)> = (160..201)
            .map(|i| (i, (2.0 / ((i as f64 - 180.0).to_radians()).cos()) as f32))
            .collect();
        assert!(clusters_of(-PI, TAU / 360.0, &full_turn(&hits)).is_empty());
    }

    #[test]
    fn two_obstacles_side_by_side_are_one_candidate_not_a_wall() {
        // Two discs of radius 0.4 walking through each other 2 m ahead: a
        // bulging cluster 1.2 m wide.
        let shapes = [
            lidar_driver_sim::raycast::Shape::Circle {
                center: Point2::new(2.0, -0.2),
                radius: 0.4,
            },
            lidar_driver_sim::raycast::Shape::Circle {
                center: Point2::new(2.0, 0.2),
                radius: 0.4,
            },
        ];
        let ranges: Vec<f32> = (0..360)
            .map(|i| {
                let a = -PI + f64::from(i) * TAU / 360.0;
                let dir = Vector2::new(a.cos(), a.sin());
                lidar_driver_sim::raycast::cast(&shapes, Point2::origin(), dir)
                    .map_or(f32::INFINITY, |r| r as f32)
            })
            .collect();
        let clusters = clusters_of(-PI, TAU / 360.0, &ranges);
        assert_eq!(clusters.len(), 1, "{clusters:?}");
    }

    /// Ranges of a full turn at 1 degree from `origin` against `walls`.
    fn seen_from(origin: Point2<f64>, walls: &[(Point2<f64>, Point2<f64>)]) -> Vec<f32> {
        let shapes: Vec<_> = walls
            .iter()
            .map(|&(a, b)| lidar_driver_sim::raycast::Shape::Segment { from: a, to: b })
            .collect();
        (0..360)
            .map(|i| {
                let a = -PI + f64::from(i) * TAU / 360.0;
                let dir = Vector2::new(a.cos(), a.sin());
                lidar_driver_sim::raycast::cast(&shapes, origin, dir)
                    .map_or(f32::INFINITY, |r| r as f32)
            })
            .collect()
    }

    #[test]
    fn a_corridors_end_round_the_robot_is_structure() {
        // A dead end 1.8 m wide, the robot 0.7 m from its end wall: the end
        // wall and 1.2 m of each side wall are one cluster round the robot.
        let p = Point2::new;
        let walls = [
            (p(-0.7, -0.9), p(-0.7, 0.9)),
            (p(-0.7, 0.9), p(0.5, 0.9)),
            (p(-0.7, -0.9), p(0.5, -0.9)),
        ];
        let ranges = seen_from(Point2::origin(), &walls);
        assert!(clusters_of(-PI, TAU / 360.0, &ranges).is_empty());
    }

    #[test]
    fn an_inside_corner_is_structure() {
        // Two walls 1 m long meeting in a corner 1.5 m ahead, seen from inside.
        let p = Point2::new;
        let walls = [(p(1.5, 0.0), p(0.8, 0.7)), (p(1.5, 0.0), p(0.8, -0.7))];
        let ranges = seen_from(Point2::origin(), &walls);
        assert!(clusters_of(-PI, TAU / 360.0, &ranges).is_empty());
    }

    #[test]
    fn a_walls_corner_seen_from_outside_is_structure() {
        // The end of a corridor's wall at a junction: 1.5 m of wall seen
        // along, 0.8 m of its end face, the corner 1.2 m away.
        let p = Point2::new;
        let walls = [(p(1.0, 0.8), p(1.0, -0.7)), (p(1.0, -0.7), p(1.8, -0.7))];
        let ranges = seen_from(Point2::origin(), &walls);
        assert!(clusters_of(-PI, TAU / 360.0, &ranges).is_empty());
    }

    #[test]
    fn a_cluster_across_the_seam_of_a_full_turn_is_one_cluster() {
        let ranges = full_turn(&[(358, 2.0), (359, 2.0), (0, 2.0), (1, 2.0)]);
        let clusters = clusters_of(-PI, TAU / 360.0, &ranges);
        assert_eq!(clusters.len(), 1);
        assert_eq!((clusters[0].first_beam, clusters[0].beam_count), (358, 4));
        // Beams 358 to 1 point at 178 to 181 degrees.
        let bearing = clusters[0].center.y.atan2(clusters[0].center.x);
        assert!((bearing - 179.5f64.to_radians()).abs() < 1e-6, "{bearing}");
    }

    #[test]
    fn a_partial_scan_does_not_join_its_ends() {
        // 350 degrees: the ends are 10 degrees apart and do not meet.
        let mut ranges = vec![f32::INFINITY; 350];
        for i in [0, 1, 348, 349] {
            ranges[i] = 2.0;
        }
        assert!(clusters_of(0.0, TAU / 360.0, &ranges).is_empty());
    }

    #[test]
    fn a_room_around_the_robot_is_structure() {
        assert!(clusters_of(0.0, TAU / 360.0, &[3.0; 360]).is_empty());
    }

    #[test]
    fn a_cluster_beside_a_nearer_one_is_occluded_and_beside_a_farther_one_is_not() {
        let mut hits: Vec<(usize, f32)> = (10..15).map(|i| (i, 1.0)).collect();
        hits.extend((15..20).map(|i| (i, 2.0)));
        hits.extend((20..25).map(|i| (i, 3.0)));
        let clusters = clusters_of(0.0, TAU / 360.0, &full_turn(&hits));
        let occluded: Vec<bool> = clusters.iter().map(|c| c.occluded).collect();
        assert_eq!(occluded, vec![false, true, true]);
    }

    #[test]
    fn a_cluster_at_the_edge_of_a_partial_scan_is_occluded() {
        let mut ranges = vec![f32::INFINITY; 100];
        ranges[..4].fill(2.0);
        ranges[50..54].fill(2.0);
        let occluded: Vec<bool> = clusters_of(0.0, TAU / 360.0, &ranges)
            .iter()
            .map(|c| c.occluded)
            .collect();
        assert_eq!(occluded, vec![true, false]);
    }

    #[test]
    fn a_small_cluster_gets_the_minimum_radius() {
        let ranges = full_turn(&[(10, 8.0), (11, 8.0), (12, 8.0)]);
        let clusters = clusters_of(0.0, 0.001, &ranges);
        assert_eq!(
            clusters[0].radius_m,
            TrackingConfig::default().min_obstacle_radius_m
        );
    }
}

//! Obstacle tracking (ALGORITHM.md section 1, steps 1 to 9): from a lidar scan and
//! the robot's odometry to tracks, the major obstacle with the fuzzy
//! controller's inputs, and the free space for the steering.
//!
//! [`Tracker::step`] runs once per scan:
//!
//! 1. **Points**: valid returns become points in the sensor frame, from a
//!    direction table rebuilt only when the scan geometry changes.
//! 2. **Segmentation**: neighbouring points within the adaptive breakpoint form
//!    clusters, across the seam of a full turn; small clusters are noise, wide
//!    ones structure (kept in the free space, never tracked).
//! 3. **Centre and radius** of each remaining cluster (paper Eq. 2), and
//! 4. **ego-motion**: centres move into the odometry frame with the robot pose.
//! 5. **Association**: nearest track-cluster pairs first within the gate;
//!    leftover clusters start tracks, nearest to the robot first; a track missed
//!    `max_misses` scans in a row is dropped. A dropped walker is remembered
//!    `reacquire_scans` scans (`lost`): a track starting near where it was
//!    going takes up its id and stays a walker. Other ids are never reused,
//!    not even across [`Tracker::reset`].
//! 6. **Moving, stopped or static**: displacement over the motion window and
//!    speed, with hysteresis. A track must also have been seen whole (no end
//!    of its cluster hidden behind something nearer or beyond the field of
//!    view) over the whole window before it can become moving: the centre of
//!    a partly hidden object, such as a piece of wall in the shadow of a
//!    passing obstacle, slides with the shadow. With the static map, a
//!    track that came into free space moves at once when it is a pair of
//!    legs or has moved `free_start_m`, unless it lies beside a walker (its
//!    other leg). A walker standing is `stopped`; one that never moved `static`.
//! 7. **Velocity and prediction**: finite difference (paper Eq. 3) or a
//!    constant-velocity Kalman filter ([`Estimator`]); `p^(n+1) = p^n + v * dt`
//!    (Eq. 4) with `dt` the time since the previous scan (0 for a first scan,
//!    whose tracks are all new and standing still).
//! 8. **Major obstacle** among the moving tracks in range ([`Selector`]: Eq. 5
//!    or closest point of approach), and
//! 9. **controller inputs**: distance ([`DistanceMetric`]) and closing speed.
//!
//! The free space holds the measured ranges, with every moving obstacle moved
//! from where it was seen to where it is predicted at the next scan.
//!
//! The configuration is [`TrackingConfig`], the `[tracking]` section. All
//! buffers are sized in [`Tracker::new`] for [`MAX_BEAMS`](ipc_types::MAX_BEAMS)
//! beams and [`MAX_TRACKS`] tracks; `step` does not allocate. A scan that cannot be used
//! (bad geometry, a non-finite robot state, time not moving forward) gives
//! [`PerceptionStatus::Fault`] with no tracks and leaves the tracker as it was;
//! a gap longer than `max_scan_gap_s` restarts the tracks.
//!
//! ```
//! use controller::geometry::RobotState;
//! use controller::robot::RobotParams;
//! use controller::perception::{Tracker, TrackingConfig};
//! use ipc_types::{LaserScan, PerceptionStatus, TrackedObstacles, Zeroable};
//!
//! let mut tracker = Tracker::new(TrackingConfig::default(), RobotParams::default());
//! let mut scan = LaserScan::zeroed();
//! scan.header.origin_scan_time_ns = 1_000_000_000;
//! scan.angle_min_rad = -0.1;
//! scan.angle_increment_rad = 0.01;
//! scan.range_min_m = 0.05;
//! scan.range_max_m = 10.0;
//! scan.set_ranges(&[2.0; 21]); // a small object 2 m ahead
//! let mut out = TrackedObstacles::zeroed();
//! tracker.step(&scan, &RobotState::default(), &mut out);
//! assert_eq!(out.perception_status(), PerceptionStatus::Ok);
//! assert_eq!(out.track_count, 1);
//! assert!((out.tracks[0].x_m - 2.0).abs() < 0.01);
//! assert_eq!(out.major.present, 0); // a new track is not moving yet
//! ```

mod association;
mod beams;
mod config;
mod estimator;
mod free_space;
mod lost;
mod motion;
mod segmentation;
mod selection;
mod static_cells;
mod static_map;
mod torus;
mod track;

pub use config::{
    CentreEstimate, DistanceMetric, Estimator, MAX_MOTION_WINDOW, Selector, TrackingConfig,
};

use ipc_types::{
    FreeSpace, LaserScan, MAX_TRACKS, PerceptionStatus, TRACK_MAJOR, TrackedObstacles,
};

use crate::geometry::RobotState;
use crate::robot::RobotParams;
use association::Association;
use beams::{Beams, Frame};
use lost::LostWalkers;
use segmentation::Segmentation;
use selection::RobotNow;
use static_cells::StaticCells;
use static_map::StaticMap;
use track::TrackState;

/// The obstacle tracker: one [`step`](Tracker::step) per scan.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackingConfig,
    robot: RobotParams,
    beams: Beams,
    segmentation: Segmentation,
    association: Association,
    static_map: StaticMap,
    static_cells: StaticCells,
    tracks: Vec<TrackState>,
    lost: LostWalkers,
    next_id: u32,
    last_scan_time_ns: Option<u64>,
}

impl Tracker {
    /// A tracker with no tracks and every buffer allocated. `config` and
    /// `robot` are expected to have passed their `validate`.
    pub fn new(config: TrackingConfig, robot: RobotParams) -> Self {
        debug_assert!(config.validate("tracking.").is_ok(), "{config:?}");
        let segmentation = Segmentation::new(config.min_points);
        let association = Association::new(segmentation.max_clusters());
        Self {
            static_map: StaticMap::new(&config),
            static_cells: StaticCells::new(&config),
            config,
            robot,
            beams: Beams::new(),
            segmentation,
            association,
            tracks: Vec::with_capacity(MAX_TRACKS),
            lost: LostWalkers::new(),
            next_id: 0,
            last_scan_time_ns: None,
        }
    }

    /// The configuration the tracker runs with.
    pub fn config(&self) -> &TrackingConfig {
        &self.config
    }

    /// Forgets every track and the previous scan's time; the next scan is a
    /// first scan. Ids keep counting, so none is ever reused.
    pub fn reset(&mut self) {
        self.tracks.clear();
        self.lost.clear();
        self.static_map.clear();
        self.static_cells.clear();
        self.last_scan_time_ns = None;
    }

    /// Processes one scan; `robot` is the robot state (odometry frame) at the
    /// scan's timestamp. Fills every field of `out` but `header.seq` and
    /// `header.publish_time_ns`, which are the publisher's.
    pub fn step(&mut self, scan: &LaserScan, robot: &RobotState, out: &mut TrackedObstacles) {
        out.header.origin_scan_seq = scan.header.origin_scan_seq;
        out.header.origin_scan_time_ns = scan.header.origin_scan_time_ns;
        if !beams::scan_geometry_is_usable(scan) || !robot.is_finite() {
            write_fault(out);
            return;
        }
        let now_ns = scan.header.origin_scan_time_ns;
        let dt_s = match self.last_scan_time_ns {
            None => 0.0,
            Some(last_ns) if now_ns <= last_ns => {
                write_fault(out);
                return;
            }
            Some(last_ns) => {
                let dt_s = (now_ns - last_ns) as f64 * 1e-9;
                if dt_s > self.config.max_scan_gap_s {
                    // Positions and velocities from before the gap mean nothing now.
                    self.tracks.clear();
                    self.lost.clear();
                    self.static_map.clear();
                    self.static_cells.clear();
                    0.0
                } else {
                    dt_s
                }
            }
        };
        self.last_scan_time_ns = Some(now_ns);

        let counts = self.beams.load(scan);
        let sensor_in_odom = Frame::sensor_in_odom(scan, robot);
        self.segmentation
            .run(&self.beams, &self.config, &sensor_in_odom);
        self.static_map.advance(dt_s);
        self.static_cells.advance(dt_s);
        self.segmentation.place_and_pair(
            &self.static_map,
            &self.static_cells,
            &self.beams,
            &sensor_in_odom,
            &self.config,
        );
        let truncated_tracks = self.update_tracks(dt_s, robot);
        // This scan's points go into the map only after its clusters were
        // placed on it: a walker's cells were free before it came.
        if self.config.static_map {
            self.static_map
                .update(&self.beams, &sensor_in_odom, &self.config);
        } else if self.config.static_cells {
            self.static_cells
                .update(&self.beams, &sensor_in_odom, &self.config);
        }

        let robot_now = RobotNow::new(robot, self.robot.radius_m);
        let major = selection::select_major(&self.tracks, &robot_now, dt_s, &self.config);
        out.major = selection::controller_inputs(
            major.map(|i| &self.tracks[i]),
            &robot_now,
            dt_s,
            &self.config,
        );

        out.status = PerceptionStatus::Ok as u32;
        out.track_count = self.tracks.len() as u32;
        out.truncated_tracks = truncated_tracks;
        out.invalid_beams = counts.invalid;
        out.near_beams = counts.near;
        out.robot_x_m = robot.pose.x_m;
        out.robot_y_m = robot.pose.y_m;
        out.robot_yaw_rad = robot.pose.yaw_rad;
        out.dt_s = dt_s;
        for (index, (message, track)) in out.tracks.iter_mut().zip(&self.tracks).enumerate() {
            *message = track.message(dt_s);
            if major == Some(index) {
                message.flags |= TRACK_MAJOR;
            }
        }
        self.write_free_space(scan, &sensor_in_odom, dt_s, &mut out.free_space);
    }

    /// Steps 5 to 7 on the clusters of this scan; returns how many clusters
    /// found no room for a track.
    fn update_tracks(&mut self, dt_s: f64, robot: &RobotState) -> u32 {
        let config = &self.config;
        let clusters = self.segmentation.clusters();
        for track in &mut self.tracks {
            track.predict(dt_s, config);
        }
        self.association.run(&self.tracks, clusters, config.gate_m);
        // A cluster much larger or smaller than its track is another object
        // (two walkers merged, or one walking out of a group): a new track,
        // whose velocity is not the old one's.
        for (index, track) in self.tracks.iter().enumerate() {
            if let Some(c) = self.association.cluster_of(index)
                && track.changed_size(clusters[c].radius_m, config)
            {
                self.association.release(index);
            }
        }
        for (index, track) in self.tracks.iter_mut().enumerate() {
            match self.association.cluster_of(index) {
                Some(c) => track.observe(c, &clusters[c], config),
                None => track.miss(),
            }
        }
        self.lost.advance(dt_s, config);
        for track in self
            .tracks
            .iter()
            .filter(|t| t.missed_scans >= config.max_misses)
        {
            self.lost.remember(track, config);
        }
        self.tracks.retain(|t| t.missed_scans < config.max_misses);

        let mut truncated = 0;
        let unmatched = self
            .association
            .unmatched_nearest_first(clusters, robot.pose.position());
        for &c in unmatched {
            if self.tracks.len() < MAX_TRACKS {
                let mut track = TrackState::start(self.next_id, c, &clusters[c], config);
                match self.lost.take_up(clusters[c].center, config) {
                    Some(id) => {
                        track.id = id;
                        track.has_moved = true;
                    }
                    None => self.next_id = self.next_id.wrapping_add(1),
                }
                self.tracks.push(track);
            } else {
                truncated += 1;
            }
        }
        mark_beside_walkers(&mut self.tracks, config);
        for track in &mut self.tracks {
            track.classify(config);
        }
        truncated
    }

    fn write_free_space(
        &self,
        scan: &LaserScan,
        sensor_in_odom: &Frame,
        dt_s: f64,
        free: &mut FreeSpace,
    ) {
        free_space::measured(free, scan, &self.beams);
        let moving = || self.tracks.iter().filter(|t| t.moving);
        // Clear every moving obstacle before drawing any, so one's old place
        // cannot erase another's predicted one.
        for cluster in moving().filter_map(|t| t.cluster) {
            let cluster = &self.segmentation.clusters()[cluster];
            free_space::clear(free, cluster.first_beam, cluster.beam_count);
        }
        for track in moving() {
            let center = sensor_in_odom.parent_to_local(track.predicted(dt_s));
            free_space::draw_disc(free, &self.beams, center, track.radius_m);
        }
    }
}

/// Marks the tracks that never moved and lie within `walker_exclusion_m`
/// of a walker (with leg pairing on): a walker's other leg, not a second
/// walker. Quadratic in the tracks, no allocation.
fn mark_beside_walkers(tracks: &mut [TrackState], config: &TrackingConfig) {
    let on = config.leg_radius_max_m > 0.0 && config.walker_exclusion_m > 0.0;
    let limit_sq = config.walker_exclusion_m * config.walker_exclusion_m;
    for i in 0..tracks.len() {
        let track = &tracks[i];
        let beside = on
            && !track.has_moved
            && tracks.iter().any(|other| {
                other.has_moved && (other.position() - track.position()).norm_squared() <= limit_sq
            });
        tracks[i].beside_walker = beside;
    }
}

/// The output for a scan that could not be used: no tracks, nothing near, no
/// free space, every number finite.
fn write_fault(out: &mut TrackedObstacles) {
    out.status = PerceptionStatus::Fault as u32;
    out.track_count = 0;
    out.truncated_tracks = 0;
    out.invalid_beams = 0;
    out.near_beams = 0;
    out.robot_x_m = 0.0;
    out.robot_y_m = 0.0;
    out.robot_yaw_rad = 0.0;
    out.dt_s = 0.0;
    out.major = selection::nothing_near();
    free_space::empty(&mut out.free_space);
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use segmentation::Cluster;

    fn track_at(id: u32, x: f64, walker: bool, config: &TrackingConfig) -> TrackState {
        let cluster = Cluster {
            first_beam: 0,
            beam_count: 3,
            center: Point2::new(x, 0.0),
            radius_m: 0.05,
            occluded: false,
            ground: Default::default(),
            legs: false,
        };
        let mut track = TrackState::start(id, 0, &cluster, config);
        track.has_moved = walker;
        track
    }

    #[test]
    fn the_other_leg_of_a_walker_is_marked_only_with_leg_pairing() {
        let mut config = TrackingConfig {
            leg_radius_max_m: 0.15,
            ..TrackingConfig::default()
        };
        let mut tracks = [
            track_at(0, 1.0, true, &config),
            track_at(1, 1.3, false, &config),
            track_at(2, 3.0, false, &config),
        ];
        mark_beside_walkers(&mut tracks, &config);
        let marked: Vec<bool> = tracks.iter().map(|t| t.beside_walker).collect();
        assert_eq!(marked, [false, true, false]);

        config.leg_radius_max_m = 0.0;
        mark_beside_walkers(&mut tracks, &config);
        assert!(tracks.iter().all(|t| !t.beside_walker));
    }
}

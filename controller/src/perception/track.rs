//! One tracked obstacle: its estimator, its motion history and its bookkeeping
//! through a scan (predict, then observe or miss, then classify).

use ipc_types::{MotionState, TRACK_CLASSIFIED, TRACK_MOVING, TRACK_SEEN, Track};
use nalgebra::{Point2, Vector2};

use super::TrackingConfig;
use super::estimator::Kinematics;
use super::motion::{MotionHistory, is_moving};
use super::segmentation::Cluster;
use super::static_map::Ground;

/// The tracker's state of one obstacle.
#[derive(Debug, Clone)]
pub(super) struct TrackState {
    /// Track id, never reused within a run.
    pub(super) id: u32,
    /// Scans since the track started.
    pub(super) age_scans: u32,
    /// Scans in a row the track went unmatched.
    pub(super) missed_scans: u32,
    /// Whether the track is classified as moving.
    pub(super) moving: bool,
    /// Whether the track has ever been moving: standing now, it is a
    /// walker who stopped.
    pub(super) has_moved: bool,
    /// Radius of the last cluster matched, m.
    pub(super) radius_m: f64,
    /// Radius smoothed over the clusters matched, m.
    mean_radius_m: f64,
    /// Index of the cluster matched in this scan.
    pub(super) cluster: Option<usize>,
    /// Scans in a row the track was matched to a cluster with no hidden end.
    whole_view_scans: u32,
    /// Whether the track has once been seen whole for a full window, so its
    /// moving/stationary classification means something.
    classified: bool,
    /// What the last matched cluster lay on in the static map.
    ground: Ground,
    /// Whether the last matched cluster was a pair of legs.
    legs: bool,
    /// Observations in a row whose cluster lay on free space.
    free_scans: u32,
    /// Whether the track lies within `walker_exclusion_m` of a walker (set
    /// by the tracker before [`classify`](Self::classify)).
    pub(super) beside_walker: bool,
    /// Where the track began, odometry frame, m.
    start: Point2<f64>,
    kinematics: Kinematics,
    history: MotionHistory,
}

impl TrackState {
    /// A tentative track on `cluster` (index `index`), standing still.
    pub(super) fn start(id: u32, index: usize, cluster: &Cluster, config: &TrackingConfig) -> Self {
        Self {
            id,
            age_scans: 0,
            missed_scans: 0,
            moving: false,
            has_moved: false,
            radius_m: cluster.radius_m,
            mean_radius_m: cluster.radius_m,
            cluster: Some(index),
            whole_view_scans: u32::from(!cluster.occluded),
            classified: false,
            ground: cluster.ground,
            legs: cluster.legs,
            free_scans: 0,
            beside_walker: false,
            start: cluster.center,
            kinematics: Kinematics::start(cluster.center, config),
            history: MotionHistory::new(),
        }
    }

    /// Begins a scan `dt_s` after the previous one: the estimate moves to now.
    pub(super) fn predict(&mut self, dt_s: f64, config: &TrackingConfig) {
        self.age_scans = self.age_scans.saturating_add(1);
        self.cluster = None;
        self.kinematics.predict(dt_s, config);
    }

    /// The track was matched to `cluster` (index `index`).
    pub(super) fn observe(&mut self, index: usize, cluster: &Cluster, config: &TrackingConfig) {
        self.cluster = Some(index);
        self.missed_scans = 0;
        self.whole_view_scans = if cluster.occluded {
            0
        } else {
            self.whole_view_scans.saturating_add(1)
        };
        self.radius_m = cluster.radius_m;
        self.ground = cluster.ground;
        self.legs = cluster.legs;
        self.mean_radius_m += 0.2 * (cluster.radius_m - self.mean_radius_m);
        self.kinematics.update(cluster.center, config);
    }

    /// Whether a cluster of `radius_m` is too unlike this track in size to
    /// be the same object (see `TrackingConfig::max_size_change`).
    pub(super) fn changed_size(&self, radius_m: f64, config: &TrackingConfig) -> bool {
        let limit = config
            .max_size_change_m
            .max(config.max_size_change * self.mean_radius_m);
        // One person seen as one leg, then as a pair of legs, is one object.
        let person_m = config.leg_radius_max_m + 0.5 * config.leg_pair_m;
        let both_person_sized =
            config.leg_radius_max_m > 0.0 && radius_m <= person_m && self.mean_radius_m <= person_m;
        config.max_size_change_m > 0.0
            && !both_person_sized
            && (radius_m - self.mean_radius_m).abs() > limit
    }

    /// The track went unmatched; it coasts on its prediction.
    pub(super) fn miss(&mut self) {
        self.missed_scans = self.missed_scans.saturating_add(1);
        self.whole_view_scans = 0;
        self.free_scans = 0;
    }

    /// Ends a scan: records the position and classifies the track.
    ///
    /// A walker who stopped (has moved before) moves again as soon as it
    /// has moved `restart_threshold_m` over `restart_window` scans. A track
    /// that never moved starts moving when its cluster came into free
    /// space (`free_scans_moving` observations in a row) and has moved
    /// `free_start_m` since it began, unless it is `beside_walker`; or by
    /// the motion test of [`is_moving`] unless its cluster lies on static
    /// structure.
    pub(super) fn classify(&mut self, config: &TrackingConfig) {
        self.history.push(self.position());
        if self.cluster.is_some() {
            // Only something of a person's size: a piece of wall in free
            // space is a grazing beam's error more often than not.
            let person_sized = self.radius_m <= config.leg_radius_max_m + 0.5 * config.leg_pair_m;
            let on_free = config.free_fraction_moving > 0.0
                && person_sized
                && self.ground.free_fraction >= config.free_fraction_moving;
            self.free_scans = if on_free { self.free_scans + 1 } else { 0 };
        }
        let window = config.motion_window as usize;
        let displacement_m = self.history.displacement_m(window);
        let speed_m_s = self.velocity().norm();
        // Every position of the window, one more than its scans, seen whole.
        let seen_whole = self.whole_view_scans as usize > window;
        // Lying on static structure, a track that never moved is known to
        // be static without a window's wait.
        let on_static = !self.has_moved
            && self.cluster.is_some()
            && self.ground.static_fraction >= config.static_fraction_classified;
        self.classified |= seen_whole || on_static;
        let moving_by_motion =
            is_moving(self.moving, displacement_m, speed_m_s, seen_whole, config);
        let restart_m = self
            .history
            .displacement_m(config.restart_window as usize)
            .unwrap_or(0.0);
        // A walker who stopped moves again by this short test.
        let quick_motion =
            restart_m > config.restart_threshold_m && speed_m_s > config.min_speed_m_s;
        self.moving = if self.moving {
            // Found moving before its window filled: the speed alone holds it.
            moving_by_motion
                || (displacement_m.is_none()
                    && speed_m_s >= config.motion_hysteresis * config.min_speed_m_s)
        } else if self.has_moved {
            moving_by_motion || quick_motion
        } else {
            let on_structure = self.ground.static_fraction > config.static_fraction_max;
            let walked_m = (self.position() - self.start).norm();
            // A pair of legs is a person: it need not show its walk first.
            let came_into_free_space = self.free_scans >= config.free_scans_moving
                && (walked_m >= config.free_start_m || (self.legs && self.cluster.is_some()))
                && !self.beside_walker;
            came_into_free_space || (moving_by_motion && !on_structure)
        };
        self.has_moved |= self.moving;
    }

    /// Estimated centre now, m.
    pub(super) fn position(&self) -> Point2<f64> {
        self.kinematics.position()
    }

    /// Estimated velocity, m/s.
    pub(super) fn velocity(&self) -> Vector2<f64> {
        self.kinematics.velocity()
    }

    /// Predicted centre at the next scan, `dt_s` ahead (paper Eq. 4), m.
    pub(super) fn predicted(&self, dt_s: f64) -> Point2<f64> {
        self.position() + self.velocity() * dt_s
    }

    /// What the track is: moving, a walker standing, or static.
    pub(super) fn motion_state(&self) -> MotionState {
        if self.moving {
            MotionState::Moving
        } else if self.has_moved {
            MotionState::Stopped
        } else {
            MotionState::Static
        }
    }

    /// The track as the message carries it, without the major flag.
    pub(super) fn message(&self, dt_s: f64) -> Track {
        let position = self.position();
        let velocity = self.velocity();
        let predicted = self.predicted(dt_s);
        let mut flags = 0;
        if self.moving {
            flags |= TRACK_MOVING;
        }
        if self.cluster.is_some() {
            flags |= TRACK_SEEN;
        }
        if self.classified {
            flags |= TRACK_CLASSIFIED;
        }
        Track {
            id: self.id,
            flags,
            age_scans: self.age_scans,
            missed_scans: self.missed_scans,
            x_m: position.x,
            y_m: position.y,
            vx_m_s: velocity.x,
            vy_m_s: velocity.y,
            radius_m: self.radius_m,
            predicted_x_m: predicted.x,
            predicted_y_m: predicted.y,
            state: self.motion_state() as u32,
            reserved: 0,
        }
    }
}

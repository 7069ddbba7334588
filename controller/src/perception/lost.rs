//! Walkers lost from view (issue 13): a walker whose track was dropped is
//! remembered for `reacquire_scans` scans, coasting at its last velocity,
//! so that when it steps out from behind another person or an obstacle the
//! new track takes up its id and stays a walker, instead of starting over
//! as a static object that must walk a whole motion window again.

use ipc_types::MAX_TRACKS;
use nalgebra::{Point2, Vector2};

use super::TrackingConfig;
use super::track::TrackState;

/// One remembered walker.
#[derive(Debug, Clone, Copy)]
struct Lost {
    id: u32,
    /// Predicted centre now, odometry frame, m.
    position: Point2<f64>,
    velocity: Vector2<f64>,
    /// Scans since it was dropped.
    scans: u32,
}

/// The remembered walkers, at most [`MAX_TRACKS`], in a fixed array.
#[derive(Debug, Clone)]
pub(super) struct LostWalkers {
    slots: [Option<Lost>; MAX_TRACKS],
}

impl LostWalkers {
    /// Nobody remembered.
    pub(super) fn new() -> Self {
        Self {
            slots: [None; MAX_TRACKS],
        }
    }

    /// Forgets everyone.
    pub(super) fn clear(&mut self) {
        self.slots.fill(None);
    }

    /// One scan on, `dt_s` later: every walker coasts; the oldest are forgotten.
    pub(super) fn advance(&mut self, dt_s: f64, config: &TrackingConfig) {
        for slot in &mut self.slots {
            if let Some(lost) = slot {
                lost.scans += 1;
                lost.position += lost.velocity * dt_s;
                if lost.scans > config.reacquire_scans {
                    *slot = None;
                }
            }
        }
    }

    /// Remembers `track` if it is a walker being dropped. With no room the
    /// walker remembered longest is forgotten.
    pub(super) fn remember(&mut self, track: &TrackState, config: &TrackingConfig) {
        if config.reacquire_scans == 0 || !track.has_moved {
            return;
        }
        let lost = Lost {
            id: track.id,
            position: track.position(),
            velocity: track.velocity(),
            scans: 0,
        };
        let slot = match self.slots.iter().position(Option::is_none) {
            Some(free) => free,
            None => self
                .slots
                .iter()
                .enumerate()
                .max_by_key(|(_, s)| s.map_or(0, |l| l.scans))
                .map_or(0, |(i, _)| i),
        };
        self.slots[slot] = Some(lost);
    }

    /// The id of the remembered walker nearest to `center` within
    /// `reacquire_m`, forgotten as it is taken up.
    pub(super) fn take_up(&mut self, center: Point2<f64>, config: &TrackingConfig) -> Option<u32> {
        if config.reacquire_scans == 0 {
            return None;
        }
        let limit_sq = config.reacquire_m * config.reacquire_m;
        let (slot, _) = self
            .slots
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|l| (i, (l.position - center).norm_squared())))
            .filter(|&(_, d)| d <= limit_sq)
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        self.slots[slot].take().map(|l| l.id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::segmentation::Cluster;

    fn walker(id: u32, x: f64, config: &TrackingConfig) -> TrackState {
        let cluster = Cluster {
            first_beam: 0,
            beam_count: 3,
            center: Point2::new(x, 0.0),
            radius_m: 0.1,
            occluded: false,
            ground: Default::default(),
            legs: false,
        };
        let mut track = TrackState::start(id, 0, &cluster, config);
        track.has_moved = true;
        track
    }

    fn config() -> TrackingConfig {
        TrackingConfig {
            reacquire_scans: 5,
            ..TrackingConfig::default()
        }
    }

    #[test]
    fn a_walker_back_near_where_it_was_lost_keeps_its_id() {
        let config = config();
        let mut lost = LostWalkers::new();
        lost.remember(&walker(7, 1.0, &config), &config);
        lost.advance(0.1, &config);
        assert_eq!(lost.take_up(Point2::new(3.0, 0.0), &config), None);
        assert_eq!(lost.take_up(Point2::new(1.2, 0.0), &config), Some(7));
        // Taken up once only.
        assert_eq!(lost.take_up(Point2::new(1.2, 0.0), &config), None);
    }

    #[test]
    fn a_walker_is_forgotten_after_reacquire_scans() {
        let config = config();
        let mut lost = LostWalkers::new();
        lost.remember(&walker(7, 1.0, &config), &config);
        for _ in 0..6 {
            lost.advance(0.1, &config);
        }
        assert_eq!(lost.take_up(Point2::new(1.0, 0.0), &config), None);
    }

    #[test]
    fn a_track_that_never_moved_is_not_remembered() {
        let config = config();
        let mut lost = LostWalkers::new();
        let mut track = walker(7, 1.0, &config);
        track.has_moved = false;
        lost.remember(&track, &config);
        assert_eq!(lost.take_up(Point2::new(1.0, 0.0), &config), None);
    }
}

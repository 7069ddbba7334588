//! Association (ALGORITHM.md section 1.5): tracks and clusters are paired greedily,
//! nearest pairs first, within the gate; the clusters left over are offered
//! for new tracks nearest to the robot first.

use std::cmp::Ordering;

use ipc_types::MAX_TRACKS;
use nalgebra::Point2;

use super::segmentation::Cluster;
use super::track::TrackState;

/// A track and a cluster within the gate of each other.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    distance_sq: f64,
    track: usize,
    cluster: usize,
}

impl Candidate {
    /// Nearest first; equal distances by track, then cluster, so the result
    /// does not depend on the sort.
    fn order(&self, other: &Self) -> Ordering {
        self.distance_sq
            .total_cmp(&other.distance_sq)
            .then(self.track.cmp(&other.track))
            .then(self.cluster.cmp(&other.cluster))
    }
}

/// Buffers and result of one scan's association.
#[derive(Debug, Clone)]
pub(super) struct Association {
    candidates: Vec<Candidate>,
    cluster_taken: Vec<bool>,
    track_cluster: [Option<usize>; MAX_TRACKS],
    unmatched: Vec<usize>,
}

impl Association {
    /// Buffers for [`MAX_TRACKS`] tracks and `max_clusters` clusters.
    pub(super) fn new(max_clusters: usize) -> Self {
        Self {
            candidates: Vec::with_capacity(MAX_TRACKS * max_clusters),
            cluster_taken: vec![false; max_clusters],
            track_cluster: [None; MAX_TRACKS],
            unmatched: Vec::with_capacity(max_clusters),
        }
    }

    /// Matches each track (at its predicted centre) to at most one cluster.
    pub(super) fn run(&mut self, tracks: &[TrackState], clusters: &[Cluster], gate_m: f64) {
        debug_assert!(tracks.len() <= MAX_TRACKS && clusters.len() <= self.cluster_taken.len());
        self.candidates.clear();
        let gate_sq = gate_m * gate_m;
        for (t, track) in tracks.iter().enumerate() {
            let position = track.position();
            for (c, cluster) in clusters.iter().enumerate() {
                let distance_sq = (cluster.center - position).norm_squared();
                if distance_sq <= gate_sq {
                    debug_assert!(self.candidates.len() < self.candidates.capacity());
                    self.candidates.push(Candidate {
                        distance_sq,
                        track: t,
                        cluster: c,
                    });
                }
            }
        }
        // In place: `sort_by` would allocate a merge buffer.
        self.candidates.sort_unstable_by(Candidate::order);

        self.track_cluster.fill(None);
        self.cluster_taken[..clusters.len()].fill(false);
        for candidate in &self.candidates {
            if self.track_cluster[candidate.track].is_none()
                && !self.cluster_taken[candidate.cluster]
            {
                self.track_cluster[candidate.track] = Some(candidate.cluster);
                self.cluster_taken[candidate.cluster] = true;
            }
        }

        self.unmatched.clear();
        self.unmatched
            .extend((0..clusters.len()).filter(|&c| !self.cluster_taken[c]));
    }

    /// Undoes the match of track `track`: its cluster is left over, for a
    /// new track.
    pub(super) fn release(&mut self, track: usize) {
        if let Some(cluster) = self.track_cluster[track].take() {
            self.cluster_taken[cluster] = false;
            debug_assert!(self.unmatched.len() < self.unmatched.capacity());
            self.unmatched.push(cluster);
        }
    }

    /// The cluster matched to track `track`, if any.
    pub(super) fn cluster_of(&self, track: usize) -> Option<usize> {
        self.track_cluster[track]
    }

    /// The clusters no track matched, nearest to `robot` first (ties by index).
    pub(super) fn unmatched_nearest_first(
        &mut self,
        clusters: &[Cluster],
        robot: Point2<f64>,
    ) -> &[usize] {
        let distance_sq = |c: usize| (clusters[c].center - robot).norm_squared();
        self.unmatched
            .sort_unstable_by(|&a, &b| distance_sq(a).total_cmp(&distance_sq(b)).then(a.cmp(&b)));
        &self.unmatched
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::TrackingConfig;

    fn cluster(x: f64, y: f64) -> Cluster {
        Cluster {
            first_beam: 0,
            beam_count: 3,
            center: Point2::new(x, y),
            radius_m: 0.1,
            occluded: false,
            ground: Default::default(),
            legs: false,
        }
    }

    fn tracks_at(points: &[(f64, f64)]) -> Vec<TrackState> {
        let config = TrackingConfig::default();
        points
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| TrackState::start(i as u32, i, &cluster(x, y), &config))
            .collect()
    }

    #[test]
    fn the_nearest_pair_is_matched_first() {
        // Track 0 is nearer to cluster 1 than track 1 is; track 1 then takes cluster 0.
        let tracks = tracks_at(&[(0.0, 0.0), (0.3, 0.0)]);
        let clusters = [cluster(0.0, 0.35), cluster(0.1, 0.0)];
        let mut association = Association::new(8);
        association.run(&tracks, &clusters, 0.5);
        assert_eq!(association.cluster_of(0), Some(1));
        assert_eq!(association.cluster_of(1), Some(0));
    }

    #[test]
    fn a_cluster_outside_the_gate_is_not_matched() {
        let tracks = tracks_at(&[(0.0, 0.0)]);
        let clusters = [cluster(0.6, 0.0)];
        let mut association = Association::new(8);
        association.run(&tracks, &clusters, 0.5);
        assert_eq!(association.cluster_of(0), None);
        assert_eq!(
            association.unmatched_nearest_first(&clusters, Point2::origin()),
            &[0]
        );
    }

    #[test]
    fn unmatched_clusters_come_nearest_first() {
        let clusters = [cluster(3.0, 0.0), cluster(1.0, 0.0), cluster(0.0, -2.0)];
        let mut association = Association::new(8);
        association.run(&[], &clusters, 0.5);
        assert_eq!(
            association.unmatched_nearest_first(&clusters, Point2::origin()),
            &[1, 2, 0]
        );
    }
}

//! The CLEAR MOT figures (Bernardin and Stiefelhagen, "Evaluating Multiple
//! Object Tracking Performance: The CLEAR MOT Metrics", EURASIP Journal on
//! Image and Video Processing, 2008) of tracked people against annotated ones,
//! under the protocol of the leg_tracker benchmarks by default (Leigh,
//! Pineau, Olmedo, Zhang, "Person Tracking and Following with 2D Laser
//! Scanners", ICRA 2015, and its published scorer):
//!
//! - **frames**: one per scan; the annotations recorded after a scan and
//!   before the next one belong to it, and so do the tracks the tracker
//!   gave for that scan. A scan without annotations still counts its tracks
//!   as false positives. Positions are compared in the laser's frame.
//! - **gate**: a track and a person match when less than 0.75 m apart.
//! - **matching** ([`Matching::KeepThenOptimal`]): a pair matched in the
//!   previous frame stays matched while both are present and within the
//!   gate; the rest are paired by a minimum-total-distance assignment over
//!   their distances, and pairs of that assignment beyond the gate dropped.
//! - **identity switches** ([`IdSwitchRule::Either`]): a match is a switch when
//!   its track was last matched to another person, or when its track was
//!   never matched and its person was last matched to another track; the
//!   last match of a track or a person is kept until either is matched anew.
//! - **field of view**: for the moving-robot recordings
//!   (`general_tracking_moving_*`) the authors count only people and tracks
//!   at bearings from -80 to +12 degrees in the laser frame; for the
//!   person-following ones the whole view.
//!
//! MOTA is `1 - (misses + false positives + switches) / annotated people`,
//! MOTP the mean distance of the matches.

use std::collections::HashMap;

use crate::replay::PersonAnnotation;

/// The annotated people of each scan: those recorded at or after its record
/// time and before the next scan's (the authors' frames); annotations
/// before the first scan belong to none. `scan_record_times_ns` ascend.
pub fn people_per_scan(
    people: &[PersonAnnotation],
    scan_record_times_ns: &[u64],
) -> Vec<Vec<Person>> {
    let mut people = people.to_vec();
    people.sort_by_key(|p| p.record_time_ns);
    let mut next =
        people.partition_point(|p| Some(&p.record_time_ns) < scan_record_times_ns.first());
    (0..scan_record_times_ns.len())
        .map(|k| {
            let end_ns = scan_record_times_ns.get(k + 1).copied().unwrap_or(u64::MAX);
            let count = people[next..].partition_point(|p| p.record_time_ns < end_ns);
            let frame = people[next..next + count]
                .iter()
                .map(|p| Person {
                    id: p.id,
                    x_m: p.x_m,
                    y_m: p.y_m,
                })
                .collect();
            next += count;
            frame
        })
        .collect()
}

/// A tracked or an annotated person in one frame, in the laser's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Person {
    /// Track id or annotation id.
    pub id: u32,
    /// Position x, m.
    pub x_m: f64,
    /// Position y, m.
    pub y_m: f64,
}

impl Person {
    fn distance_m(&self, other: &Self) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m)
    }

    fn bearing_rad(&self) -> f64 {
        self.y_m.atan2(self.x_m)
    }
}

/// How tracks and people are paired in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Matching {
    /// The authors': last frame's pairs kept while within the gate, then a
    /// minimum-distance assignment of the rest.
    #[default]
    KeepThenOptimal,
    /// A minimum-distance assignment in every frame, forgetting the last.
    Optimal,
}

/// When a match counts as an identity switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IdSwitchRule {
    /// The authors': the track was last matched to another person, or the
    /// track is new to matching and the person was last matched to another.
    #[default]
    Either,
    /// Bernardin and Stiefelhagen's: the person was last matched to another track.
    Person,
}

/// The scoring protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protocol {
    /// Farthest apart a match may be (strictly less), m.
    pub gate_m: f64,
    /// How pairs are made.
    pub matching: Matching,
    /// What a switch is.
    pub id_switch: IdSwitchRule,
    /// Only people and tracks at bearings within this window count (laser
    /// frame, rad, from and to); `None`: all.
    pub bearing_window_rad: Option<(f64, f64)>,
}

impl Protocol {
    /// The authors' protocol, with their field-of-view window if `window_deg` is given.
    pub fn authors(window_deg: Option<(f64, f64)>) -> Self {
        Self {
            gate_m: 0.75,
            matching: Matching::KeepThenOptimal,
            id_switch: IdSwitchRule::Either,
            bearing_window_rad: window_deg.map(|(a, b)| (a.to_radians(), b.to_radians())),
        }
    }

    /// The authors' window for a recording: -80 to +12 degrees for their
    /// moving-robot general tracking bags, none for the others.
    pub fn authors_window_deg(recording_name: &str) -> Option<(f64, f64)> {
        recording_name
            .contains("general_tracking_moving")
            .then_some((-80.0, 12.0))
    }

    fn counts(&self, person: &Person) -> bool {
        self.bearing_window_rad
            .is_none_or(|(from, to)| (from..=to).contains(&person.bearing_rad()))
    }
}

/// The totals of a scoring run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Scores {
    /// Frames scored.
    pub frames: usize,
    /// Annotated people summed over the frames.
    pub objects: usize,
    /// Matches summed over the frames (correct ones and switches).
    pub matches: usize,
    /// Matches that were identity switches.
    pub id_switches: usize,
    /// Annotated people left unmatched.
    pub misses: usize,
    /// Tracks left unmatched.
    pub false_positives: usize,
    /// Sum of the matches' distances, m.
    pub distance_sum_m: f64,
}

impl Scores {
    /// Multiple object tracking accuracy, a fraction (may be negative).
    pub fn mota(&self) -> f64 {
        1.0 - (self.misses + self.false_positives + self.id_switches) as f64
            / self.objects.max(1) as f64
    }

    /// Multiple object tracking precision: the mean distance of the matches, m.
    pub fn motp_m(&self) -> f64 {
        self.distance_sum_m / self.matches.max(1) as f64
    }

    /// Matched people over annotated people.
    pub fn recall(&self) -> f64 {
        self.matches as f64 / self.objects.max(1) as f64
    }

    /// Matched tracks over tracks.
    pub fn precision(&self) -> f64 {
        self.matches as f64 / (self.matches + self.false_positives).max(1) as f64
    }
}

/// A scoring run, frame by frame.
#[derive(Debug, Clone)]
pub struct ClearMot {
    protocol: Protocol,
    /// Track id to person id of the last match of each.
    last_match: HashMap<u32, u32>,
    scores: Scores,
    /// Frame buffers, kept to spare allocations.
    truth: Vec<Person>,
    tracks: Vec<Person>,
}

/// A pair made in a frame, for plots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMatch {
    /// The track.
    pub track: Person,
    /// The person.
    pub truth: Person,
    /// Whether the match was an identity switch.
    pub switch: bool,
}

impl ClearMot {
    /// A run under `protocol`.
    pub fn new(protocol: Protocol) -> Self {
        Self {
            protocol,
            last_match: HashMap::new(),
            scores: Scores::default(),
            truth: Vec::new(),
            tracks: Vec::new(),
        }
    }

    /// The totals so far.
    pub fn scores(&self) -> Scores {
        self.scores
    }

    /// The annotated people the last [`frame`](Self::frame) counted (those
    /// in the field-of-view window).
    pub fn counted_truth(&self) -> &[Person] {
        &self.truth
    }

    /// The tracks the last [`frame`](Self::frame) counted.
    pub fn counted_tracks(&self) -> &[Person] {
        &self.tracks
    }

    /// Scores one frame: the annotated people and the tracks; returns its matches.
    pub fn frame(&mut self, truth: &[Person], tracks: &[Person]) -> Vec<FrameMatch> {
        let protocol = self.protocol;
        self.truth.clear();
        self.truth
            .extend(truth.iter().copied().filter(|p| protocol.counts(p)));
        self.tracks.clear();
        self.tracks
            .extend(tracks.iter().copied().filter(|p| protocol.counts(p)));
        let (truth, tracks) = (&self.truth, &self.tracks);
        self.scores.frames += 1;
        self.scores.objects += truth.len();

        // (track index, truth index)
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        if protocol.matching == Matching::KeepThenOptimal {
            for (&track_id, &truth_id) in &self.last_match {
                let track = tracks.iter().position(|t| t.id == track_id);
                let person = truth.iter().position(|p| p.id == truth_id);
                if let (Some(t), Some(p)) = (track, person)
                    && tracks[t].distance_m(&truth[p]) < protocol.gate_m
                {
                    pairs.push((t, p));
                }
            }
            pairs.sort_unstable();
        }
        let free_tracks: Vec<usize> = (0..tracks.len())
            .filter(|t| pairs.iter().all(|&(pt, _)| pt != *t))
            .collect();
        let free_truth: Vec<usize> = (0..truth.len())
            .filter(|p| pairs.iter().all(|&(_, pp)| pp != *p))
            .collect();
        let costs: Vec<Vec<f64>> = free_tracks
            .iter()
            .map(|&t| {
                free_truth
                    .iter()
                    .map(|&p| tracks[t].distance_m(&truth[p]))
                    .collect()
            })
            .collect();
        for (row, column) in min_cost_assignment(&costs) {
            if costs[row][column] < protocol.gate_m {
                pairs.push((free_tracks[row], free_truth[column]));
            }
        }

        self.scores.false_positives += tracks.len() - pairs.len();
        self.scores.misses += truth.len() - pairs.len();
        let mut matches = Vec::with_capacity(pairs.len());
        for &(t, p) in &pairs {
            let (track, person) = (tracks[t], truth[p]);
            let track_last = self.last_match.get(&track.id).copied();
            let person_last = self
                .last_match
                .iter()
                .find(|&(_, &truth_id)| truth_id == person.id)
                .map(|(&track_id, _)| track_id);
            let switch = match protocol.id_switch {
                IdSwitchRule::Either => match track_last {
                    Some(truth_id) => truth_id != person.id,
                    None => person_last.is_some(),
                },
                IdSwitchRule::Person => person_last.is_some_and(|id| id != track.id),
            };
            self.scores.matches += 1;
            self.scores.id_switches += usize::from(switch);
            self.scores.distance_sum_m += track.distance_m(&person);
            matches.push(FrameMatch {
                track,
                truth: person,
                switch,
            });
        }
        // A track's or a person's last match is replaced by this frame's.
        self.last_match.retain(|track_id, truth_id| {
            !matches
                .iter()
                .any(|m| m.track.id == *track_id || m.truth.id == *truth_id)
        });
        for m in &matches {
            self.last_match.insert(m.track.id, m.truth.id);
        }
        matches
    }
}

/// The assignment of rows to columns (each used at most once, as many pairs
/// as the smaller side has) with the least total cost; `costs` is
/// rectangular. The Hungarian method with potentials (Kuhn 1955, Munkres
/// 1957), O(n^2 m); the matrices here are a few tracks by a few people.
pub fn min_cost_assignment(costs: &[Vec<f64>]) -> Vec<(usize, usize)> {
    let rows = costs.len();
    let columns = costs.first().map_or(0, Vec::len);
    if rows == 0 || columns == 0 {
        return Vec::new();
    }
    // The method wants no more rows than columns: transpose if needed.
    let transposed = rows > columns;
    let (n, m) = if transposed {
        (columns, rows)
    } else {
        (rows, columns)
    };
    let cost = |i: usize, j: usize| {
        if transposed { costs[j][i] } else { costs[i][j] }
    };
    // 1-based with a virtual column 0, as the method is usually written.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut row_of_column = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        row_of_column[0] = i;
        let mut j0 = 0;
        let mut min_to = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = row_of_column[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=m {
                if !used[j] {
                    let reduced = cost(i0 - 1, j - 1) - u[i0] - v[j];
                    if reduced < min_to[j] {
                        min_to[j] = reduced;
                        way[j] = j0;
                    }
                    if min_to[j] < delta {
                        delta = min_to[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[row_of_column[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_to[j] -= delta;
                }
            }
            j0 = j1;
            if row_of_column[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of_column[j0] = row_of_column[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    (1..=m)
        .filter(|&j| row_of_column[j] != 0)
        .map(|j| {
            let (i, j) = (row_of_column[j] - 1, j - 1);
            if transposed { (j, i) } else { (i, j) }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(id: u32, x: f64, y: f64) -> Person {
        Person { id, x_m: x, y_m: y }
    }

    #[test]
    fn the_assignment_minimises_the_total_not_the_first_pick() {
        // Greedy would take (0, 0) at 1.0 and leave (1, 1) at 10.
        let costs = vec![vec![1.0, 2.0], vec![1.5, 10.0]];
        let mut pairs = min_cost_assignment(&costs);
        pairs.sort_unstable();
        assert_eq!(pairs, vec![(0, 1), (1, 0)]);
        let tall = vec![vec![5.0], vec![1.0], vec![3.0]];
        assert_eq!(min_cost_assignment(&tall), vec![(1, 0)]);
    }

    #[test]
    fn misses_false_positives_and_matches_add_up() {
        let mut mot = ClearMot::new(Protocol::authors(None));
        mot.frame(
            &[p(1, 1.0, 0.0), p(2, 5.0, 0.0)],
            &[p(10, 1.1, 0.0), p(11, 3.0, 3.0)],
        );
        let s = mot.scores();
        assert_eq!(
            (s.objects, s.matches, s.misses, s.false_positives),
            (2, 1, 1, 1)
        );
        assert!((s.motp_m() - 0.1).abs() < 1e-12);
        assert!((s.mota() - 0.0).abs() < 1e-12);
    }

    #[test]
    fn the_gate_is_strict() {
        let mut mot = ClearMot::new(Protocol::authors(None));
        mot.frame(&[p(1, 0.0, 0.0)], &[p(10, 0.75, 0.0)]);
        assert_eq!(mot.scores().matches, 0);
    }

    #[test]
    fn a_kept_pair_wins_over_a_nearer_newcomer_and_a_new_track_on_a_known_person_switches() {
        let mut mot = ClearMot::new(Protocol::authors(None));
        mot.frame(&[p(1, 1.0, 0.0)], &[p(10, 1.0, 0.0)]);
        // Track 11 is nearer now, but the pair (10, 1) is kept.
        let m = mot.frame(&[p(1, 1.0, 0.0)], &[p(10, 1.5, 0.0), p(11, 1.0, 0.0)]);
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].track.id, 10);
        assert_eq!(mot.scores().id_switches, 0);
        // Track 10 is gone; track 11 takes person 1: a switch.
        let m = mot.frame(&[p(1, 1.0, 0.0)], &[p(11, 1.0, 0.0)]);
        assert!(m[0].switch);
        assert_eq!(mot.scores().id_switches, 1);
    }

    #[test]
    fn the_window_drops_people_and_tracks_outside_it() {
        let mut mot = ClearMot::new(Protocol::authors(Some((-80.0, 12.0))));
        // At +45 degrees: outside.
        mot.frame(&[p(1, 1.0, 1.0)], &[p(10, 1.0, 1.0), p(11, 1.0, -1.0)]);
        let s = mot.scores();
        assert_eq!((s.objects, s.false_positives), (0, 1));
    }
}

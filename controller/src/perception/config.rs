//! The `[tracking]` configuration section: ALGORITHM.md section 1 defaults and their checks.

use serde::{Deserialize, Serialize};

use crate::config::{InvalidValue, check_positive, check_range};
use ipc_types::MAX_BEAMS;

/// Longest motion window, scans: the length of a track's fixed history ring minus one.
pub const MAX_MOTION_WINDOW: u32 = 63;

/// Where a cluster's centre is taken to be (ALGORITHM.md section 1.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CentreEstimate {
    /// The mean of the cluster's points (paper Eq. 2): on the near side of a
    /// round obstacle, about 0.8 of its radius short of its centre.
    #[default]
    Mean,
    /// The disc whose near side the cluster is, from the angle it fills and
    /// its nearest range; a cluster with a hidden end keeps the mean. Not
    /// the default: a box's flat side seen from close by fits a disc whose
    /// centre slides as the robot drives past, so a parked box can seem to
    /// move.
    Disc,
}

/// How a track's velocity is estimated (ALGORITHM.md section 1.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// The paper's finite difference of the last two centres (Eq. 3).
    #[default]
    Fd,
    /// A constant-velocity Kalman filter over position and velocity.
    Kf,
}

/// How the major obstacle is chosen among the moving tracks (ALGORITHM.md section 1.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Selector {
    /// The paper's Eq. 5: the smallest predicted distance at the next scan.
    Paper,
    /// The smallest distance at the closest point of approach within
    /// `cpa_horizon_s`: the default, the best of the variants in the
    /// simulated batches (BENCHMARKS.md).
    #[default]
    Cpa,
}

/// What "distance" between the robot and an obstacle means (ALGORITHM.md section 1.9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistanceMetric {
    /// Surface to surface, less the safety margin.
    #[default]
    Clearance,
    /// Centre to centre, as the paper has it.
    Center,
}

/// Section `[tracking]` of the controller configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    /// Smallest breakpoint between consecutive points of one cluster, m.
    pub break_abs_m: f64,
    /// Breakpoint as a multiple of the beam spacing at the point's range.
    pub break_rel: f64,
    /// Fewest points of a cluster; smaller ones are noise.
    pub min_points: u32,
    /// Widest cluster that can be an obstacle; wider ones are structure, m.
    pub max_obstacle_extent_m: f64,
    /// Widest cluster that can be an obstacle when it is not straight, m:
    /// obstacles side by side (or walking through each other) seen as one
    /// cluster, which must not pass for a wall. Straight clusters wider
    /// than `max_obstacle_extent_m` stay structure; at or below
    /// `max_obstacle_extent_m` every wider cluster is (ALGORITHM.md).
    pub max_blob_extent_m: f64,
    /// A straight cluster whose chord lies within this angle of the line
    /// of sight, and whose neighbouring return beyond a break continues
    /// its line, is a piece of one surface seen at grazing incidence (the
    /// adaptive breakpoint cuts such a wall into pieces), so structure,
    /// degrees; 0 keeps every such piece a candidate.
    pub grazing_angle_deg: f64,
    /// A cluster no wider than `max_obstacle_extent_m` is structure when it
    /// is straight (within 0.05 m of its chord) over at least this chord,
    /// or a corner with a straight piece this long: longer than a walker's
    /// visible side can be straight (a disc of 0.4 m radius is within
    /// 0.05 m of its chord over 0.39 m at most), m; 0 (the default) keeps
    /// them candidates. Off by default: at 0.5 it cost robot-fault
    /// contacts in the corridor and clutter batches (ALGORITHM.md 5.1).
    pub wall_min_chord_m: f64,
    /// Smallest radius given to an obstacle, m.
    pub min_obstacle_radius_m: f64,
    /// Where a cluster's centre is: the paper's mean of its points, or the
    /// centre of the disc it is the near side of.
    pub centre: CentreEstimate,
    /// Farthest a cluster may be from a track's predicted centre to match it, m.
    pub gate_m: f64,
    /// A cluster whose radius differs from its track's (smoothed) radius by
    /// more than the larger of this and `max_size_change` times that
    /// radius is another object, m: two walkers merged into one cluster,
    /// or one walking out of it. The track misses the scan and the cluster
    /// starts a new one, so that no velocity is carried across; 0 never.
    pub max_size_change_m: f64,
    /// The relative part of that limit.
    pub max_size_change: f64,
    /// Scans in a row a track may go unmatched; at this count it is dropped.
    pub max_misses: u32,
    /// Scans over which the displacement of a track is measured.
    pub motion_window: u32,
    /// Displacement over the motion window above which a track may be moving, m.
    pub motion_threshold_m: f64,
    /// Speed estimate above which a track may be moving, m/s.
    pub min_speed_m_s: f64,
    /// A moving track stays moving until both its displacement and its speed
    /// fall below this fraction of their thresholds.
    pub motion_hysteresis: f64,
    /// The velocity estimator.
    pub estimator: Estimator,
    /// Kalman filter: standard deviation of the obstacles' acceleration, m/s^2.
    pub kf_accel_std_m_s2: f64,
    /// Kalman filter: standard deviation of a measured cluster centre, m.
    pub kf_measurement_std_m: f64,
    /// Kalman filter: a measurement whose normalised innovation squared
    /// exceeds this is a manoeuvre (an obstacle turning back), and the
    /// velocity's uncertainty is raised before it is taken in; 0 never.
    pub kf_maneuver_nis: f64,
    /// Kalman filter: standard deviation added to the velocity on a manoeuvre, m/s.
    pub kf_maneuver_speed_std_m_s: f64,
    /// The major-obstacle selector.
    pub selector: Selector,
    /// Longest look-ahead of the `cpa` selector, s.
    pub cpa_horizon_s: f64,
    /// The distance the selectors and the controller inputs use.
    pub distance_metric: DistanceMetric,
    /// Scanning range `R`: moving tracks farther than this are ignored, m.
    pub scanning_range_m: f64,
    /// Clearance kept on top of the robot's and the obstacle's radii, m.
    pub safety_margin_m: f64,
    /// Longest time between two scans that is not a discontinuity, s.
    pub max_scan_gap_s: f64,
    /// Two neighbouring clusters no wider than this radius each are the
    /// two legs of one person when their centres are at most `leg_pair_m`
    /// apart: one cluster, centred between them, m; 0 never (the default:
    /// the simulated walkers are discs; 0.15 for real people).
    pub leg_radius_max_m: f64,
    /// Farthest apart the centres of two legs of one person are, m.
    pub leg_pair_m: f64,
    /// Whether the tracker keeps the local map of static points (see
    /// `map_*`, `static_fraction_max`, `free_fraction_moving`). Off by
    /// default: in the simulated batches it cost 45x in throughput and did
    /// not improve the rates yet (BENCHMARKS.md, issue 13).
    pub static_map: bool,
    /// Whether the tracker keeps the light grid of static cells (see
    /// `static_cell_*`): a track that never moved cannot start moving
    /// while more than `static_fraction_max` of its cluster lies on
    /// static cells, and one with at least `static_fraction_classified`
    /// of it there is classified static at once. Ignored with
    /// `static_map`, which does the same with its own evidence. Off by
    /// default: in the corridor batches it raised the contacts while the
    /// robot stood (BENCHMARKS.md, issue 9).
    pub static_cells: bool,
    /// A cell hit in every stretch of `static_cell_gap_s` for this long is
    /// static structure, s.
    pub static_cell_after_s: f64,
    /// Longest break in a cell's hits that does not start its stretch afresh, s.
    pub static_cell_gap_s: f64,
    /// A track that never moved is classified static when at least this
    /// fraction of its cluster lies on static cells (so the supervisor does
    /// not take it for a walker that may be moving); above 1 never.
    pub static_fraction_classified: f64,
    /// Perception faults in a row (scans without a pose at their time, time
    /// gone backwards) after which the tracker starts afresh.
    pub reset_after_faults: u32,
    /// Side of a cell of the local map of static points (and of the static
    /// cells), m.
    pub map_cell_m: f64,
    /// Farthest the map takes returns and traces free space, m.
    pub map_range_m: f64,
    /// Free space is traced to this short of each return, m.
    pub map_ray_margin_m: f64,
    /// Half life of the map's evidence, s.
    pub map_half_life_s: f64,
    /// A cell hit this often (decayed), and more often than seen free, is static structure.
    pub map_static_hits: f64,
    /// A cell seen free this often (decayed), and hit at most a quarter as often, is free space.
    pub map_free_passes: f64,
    /// A track that never moved cannot start moving while more than this
    /// fraction of its cluster lies on static structure.
    pub static_fraction_max: f64,
    /// A track that never moved is moving at once when at least this
    /// fraction of its cluster lies on free space in `free_scans_moving`
    /// scans in a row: something came where beams passed before; 0 never.
    pub free_fraction_moving: f64,
    /// Scans in a row of that test.
    pub free_scans_moving: u32,
    /// A walker who stopped moves again when it has moved more than
    /// `restart_threshold_m` over this many scans and its speed is above
    /// `min_speed_m_s`: at once, not after a whole motion window.
    pub restart_window: u32,
    /// The displacement of that test, m.
    pub restart_threshold_m: f64,
    /// A track that came into free space starts moving only once its
    /// centre is this far from where the track began: a walker shows its
    /// walk within a scan or two, a piece of structure on cells the map
    /// wrongly holds free does not move, m; 0 at once.
    pub free_start_m: f64,
    /// With leg pairing on (`leg_radius_max_m` above 0), a track that never
    /// moved and lies within this distance of a walker (a moving or
    /// stopped track) is that walker's other leg or its split body, not a
    /// second walker: it cannot start moving by the free-space test, m; 0 never.
    pub walker_exclusion_m: f64,
    /// A walker (moving or stopped track) dropped after `max_misses` is
    /// remembered this many scans: a new track starting within
    /// `reacquire_m` of where it was going is that walker back from an
    /// occlusion, with its id and still a walker; 0 never (the default:
    /// in the simulated batches of seed 1 it cost goals, BENCHMARKS.md;
    /// 5 for real people).
    pub reacquire_scans: u32,
    /// How near a new track must start to a remembered walker's predicted
    /// centre to take it up, m.
    pub reacquire_m: f64,
}

impl Default for TrackingConfig {
    /// The defaults of ALGORITHM.md section 1.
    fn default() -> Self {
        Self {
            break_abs_m: 0.10,
            break_rel: 3.0,
            min_points: 3,
            max_obstacle_extent_m: 1.0,
            max_blob_extent_m: 2.5,
            grazing_angle_deg: 45.0,
            wall_min_chord_m: 0.0,
            min_obstacle_radius_m: 0.05,
            centre: CentreEstimate::Mean,
            gate_m: 0.5,
            max_size_change_m: 0.12,
            max_size_change: 0.4,
            max_misses: 3,
            motion_window: 10,
            motion_threshold_m: 0.08,
            min_speed_m_s: 0.15,
            motion_hysteresis: 0.5,
            estimator: Estimator::Fd,
            kf_accel_std_m_s2: 1.0,
            kf_measurement_std_m: 0.03,
            kf_maneuver_nis: 12.0,
            kf_maneuver_speed_std_m_s: 1.0,
            selector: Selector::Cpa,
            cpa_horizon_s: 2.0,
            distance_metric: DistanceMetric::Clearance,
            scanning_range_m: 1.0,
            safety_margin_m: 0.10,
            max_scan_gap_s: 1.0,
            leg_radius_max_m: 0.0,
            leg_pair_m: 0.45,
            static_map: false,
            static_cells: false,
            static_cell_after_s: 2.0,
            static_cell_gap_s: 1.0,
            static_fraction_classified: 0.5,
            reset_after_faults: 5,
            map_cell_m: 0.1,
            map_range_m: 15.0,
            map_ray_margin_m: 0.2,
            map_half_life_s: 5.0,
            map_static_hits: 3.0,
            map_free_passes: 2.0,
            static_fraction_max: 0.3,
            free_fraction_moving: 0.5,
            free_scans_moving: 3,
            restart_window: 3,
            restart_threshold_m: 0.1,
            free_start_m: 0.15,
            walker_exclusion_m: 0.6,
            reacquire_scans: 0,
            reacquire_m: 0.5,
        }
    }
}

impl TrackingConfig {
    /// Checks every field; `prefix` is the keys' dotted path (e.g. `tracking.`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "break_abs_m", self.break_abs_m, 10.0)?;
        check_range(prefix, "break_rel", self.break_rel, 0.0, 100.0)?;
        check_range(prefix, "min_points", self.min_points, 1, MAX_BEAMS as u32)?;
        check_positive(
            prefix,
            "max_obstacle_extent_m",
            self.max_obstacle_extent_m,
            100.0,
        )?;
        check_range(
            prefix,
            "max_blob_extent_m",
            self.max_blob_extent_m,
            0.0,
            100.0,
        )?;
        check_range(prefix, "wall_min_chord_m", self.wall_min_chord_m, 0.0, 10.0)?;
        check_range(
            prefix,
            "grazing_angle_deg",
            self.grazing_angle_deg,
            0.0,
            90.0,
        )?;
        check_range(
            prefix,
            "min_obstacle_radius_m",
            self.min_obstacle_radius_m,
            0.0,
            10.0,
        )?;
        check_positive(prefix, "gate_m", self.gate_m, 10.0)?;
        check_range(
            prefix,
            "max_size_change_m",
            self.max_size_change_m,
            0.0,
            10.0,
        )?;
        check_range(prefix, "max_size_change", self.max_size_change, 0.0, 10.0)?;
        check_range(prefix, "max_misses", self.max_misses, 1, 1000)?;
        check_range(
            prefix,
            "motion_window",
            self.motion_window,
            1,
            MAX_MOTION_WINDOW,
        )?;
        check_range(
            prefix,
            "motion_threshold_m",
            self.motion_threshold_m,
            0.0,
            10.0,
        )?;
        check_range(prefix, "min_speed_m_s", self.min_speed_m_s, 0.0, 20.0)?;
        check_range(
            prefix,
            "motion_hysteresis",
            self.motion_hysteresis,
            0.0,
            1.0,
        )?;
        check_positive(prefix, "kf_accel_std_m_s2", self.kf_accel_std_m_s2, 100.0)?;
        check_positive(
            prefix,
            "kf_measurement_std_m",
            self.kf_measurement_std_m,
            10.0,
        )?;
        check_range(prefix, "kf_maneuver_nis", self.kf_maneuver_nis, 0.0, 1e6)?;
        check_range(
            prefix,
            "kf_maneuver_speed_std_m_s",
            self.kf_maneuver_speed_std_m_s,
            0.0,
            100.0,
        )?;
        check_range(prefix, "cpa_horizon_s", self.cpa_horizon_s, 0.0, 60.0)?;
        check_positive(prefix, "scanning_range_m", self.scanning_range_m, 100.0)?;
        check_range(prefix, "safety_margin_m", self.safety_margin_m, 0.0, 10.0)?;
        check_positive(prefix, "max_scan_gap_s", self.max_scan_gap_s, 60.0)?;
        check_range(prefix, "leg_radius_max_m", self.leg_radius_max_m, 0.0, 1.0)?;
        check_range(prefix, "leg_pair_m", self.leg_pair_m, 0.0, 2.0)?;
        check_range(
            prefix,
            "static_cell_after_s",
            self.static_cell_after_s,
            0.0,
            600.0,
        )?;
        check_range(
            prefix,
            "static_cell_gap_s",
            self.static_cell_gap_s,
            0.0,
            600.0,
        )?;
        check_range(
            prefix,
            "static_fraction_classified",
            self.static_fraction_classified,
            0.0,
            2.0,
        )?;
        check_range(
            prefix,
            "reset_after_faults",
            self.reset_after_faults,
            1,
            1000,
        )?;
        check_range(prefix, "map_cell_m", self.map_cell_m, 0.02, 1.0)?;
        check_range(prefix, "map_range_m", self.map_range_m, 0.0, 25.0)?;
        check_range(prefix, "map_ray_margin_m", self.map_ray_margin_m, 0.0, 5.0)?;
        check_positive(prefix, "map_half_life_s", self.map_half_life_s, 3600.0)?;
        check_positive(prefix, "map_static_hits", self.map_static_hits, 1000.0)?;
        check_positive(prefix, "map_free_passes", self.map_free_passes, 1000.0)?;
        check_range(
            prefix,
            "static_fraction_max",
            self.static_fraction_max,
            0.0,
            1.0,
        )?;
        check_range(
            prefix,
            "free_fraction_moving",
            self.free_fraction_moving,
            0.0,
            1.0,
        )?;
        check_range(prefix, "free_scans_moving", self.free_scans_moving, 1, 100)?;
        check_range(
            prefix,
            "restart_window",
            self.restart_window,
            1,
            MAX_MOTION_WINDOW,
        )?;
        check_range(
            prefix,
            "restart_threshold_m",
            self.restart_threshold_m,
            0.0,
            10.0,
        )?;
        check_range(prefix, "free_start_m", self.free_start_m, 0.0, 10.0)?;
        check_range(
            prefix,
            "walker_exclusion_m",
            self.walker_exclusion_m,
            0.0,
            10.0,
        )?;
        check_range(prefix, "reacquire_scans", self.reacquire_scans, 0, 1000)?;
        check_positive(prefix, "reacquire_m", self.reacquire_m, 10.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse_toml;

    #[test]
    fn the_defaults_are_valid() {
        assert_eq!(TrackingConfig::default().validate("tracking."), Ok(()));
    }

    #[test]
    fn toml_names_the_variants_in_lower_case() {
        let text = "estimator = \"kf\"\nselector = \"paper\"\ndistance_metric = \"center\"\n";
        let config: TrackingConfig = parse_toml(text, "x.toml").unwrap();
        assert_eq!(config.estimator, Estimator::Kf);
        assert_eq!(config.selector, Selector::Paper);
        assert_eq!(config.distance_metric, DistanceMetric::Center);
        assert_eq!(config.gate_m, 0.5);
    }

    #[test]
    fn an_unknown_key_is_rejected() {
        let err = parse_toml::<TrackingConfig>("gate = 1.0\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("key `gate`"), "{err}");
    }

    #[test]
    fn a_too_long_motion_window_names_its_key() {
        let config = TrackingConfig {
            motion_window: MAX_MOTION_WINDOW + 1,
            ..TrackingConfig::default()
        };
        let err = config.validate("tracking.").unwrap_err();
        assert_eq!(err.key, "tracking.motion_window");
    }
}

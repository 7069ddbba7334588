//! The obstacle tracker (ALGORITHM.md section 1) on synthetic ray-cast scans.

mod support;

use controller::geometry::{Pose2, RobotState};
use controller::perception::{DistanceMetric, Estimator, Selector, Tracker, TrackingConfig};
use controller::robot::RobotParams;
use ipc_types::{
    LaserScan, MotionState, PerceptionStatus, TRACK_MAJOR, Track, TrackedObstacles, Zeroable,
};
use lidar_driver_sim::raycast::Shape;
use lidar_driver_sim::raycast::ray_circle;
use nalgebra::{Point2, Vector2};
use proptest::prelude::*;
use support::{Disc, Drive, Lidar, PERIOD_S, World, scan_time_ns, wall};

fn tracker(config: TrackingConfig) -> Tracker {
    Tracker::new(config, RobotParams::default())
}

fn with_estimator(estimator: Estimator) -> TrackingConfig {
    TrackingConfig {
        estimator,
        ..TrackingConfig::default()
    }
}

fn moving(out: &TrackedObstacles) -> Vec<Track> {
    out.tracks()
        .iter()
        .copied()
        .filter(Track::is_moving)
        .collect()
}

fn velocity(track: &Track) -> Vector2<f64> {
    Vector2::new(track.vx_m_s, track.vy_m_s)
}

fn position(track: &Track) -> Point2<f64> {
    Point2::new(track.x_m, track.y_m)
}

/// The track nearest to `point`.
fn nearest(out: &TrackedObstacles, point: Point2<f64>) -> Track {
    *out.tracks()
        .iter()
        .min_by(|a, b| {
            let da = (position(a) - point).norm();
            let db = (position(b) - point).norm();
            da.total_cmp(&db)
        })
        .expect("at least one track")
}

/// Runs `world` for `scans` scans and returns the last output.
fn last_output(world: &World, tracker: &mut Tracker, scans: u64) -> TrackedObstacles {
    let mut last = TrackedObstacles::zeroed();
    world.run(tracker, scans, |_, out| last = *out);
    last
}

/// A robot driving and turning, its lidar mounted off-centre and yawed, a
/// wall beside the path and a disc crossing ahead at 0.8 m/s.
fn crossing_world() -> (World, Disc) {
    let mut world = World::new();
    world.lidar.mounting = Pose2::new(0.1, 0.05, 0.3);
    world.drive = Drive {
        start: Pose2::default(),
        v_m_s: 0.3,
        omega_rad_s: 0.1,
    };
    world.walls.push(wall(-1.0, 3.0, 6.0, 3.0));
    let disc = Disc::moving(3.0, 1.5, 0.0, -0.8, 0.15);
    world.discs.push(disc);
    (world, disc)
}

#[test]
fn a_wall_and_a_moving_disc_seen_while_driving_give_one_moving_track_at_the_true_kf_velocity() {
    // At 360 beams the worst error in this scene is 9.3 %, most of it the
    // bias of the mean of the visible arc (paper Eq. 2); at 1024 beams 5.4 %.
    let (world, disc) = crossing_world();
    let mut tracker = tracker(with_estimator(Estimator::Kf));
    let window = tracker.config().motion_window as u64;
    world.run(&mut tracker, 40, |k, out| {
        if k >= window {
            let moving = moving(out);
            assert_eq!(moving.len(), 1, "scan {k}: {moving:?}");
            let error = (velocity(&moving[0]) - disc.velocity).norm();
            assert!(
                error <= 0.1 * disc.velocity.norm(),
                "scan {k}: {:?}",
                velocity(&moving[0])
            );
        }
    });
}

#[test]
fn the_finite_difference_velocity_averaged_over_the_motion_window_is_within_10_percent() {
    // Per scan, Eq. 3 is off by up to 71 % at 360 beams, 29 % at 1024 and
    // 16 % at 2048 in this scene (the centre jumps as beams enter and leave
    // the disc). Averaged over the window it is off by up to 10.4 % at 360
    // beams and 5.8 % at 1024.
    let (mut world, disc) = crossing_world();
    world.lidar = Lidar {
        mounting: world.lidar.mounting,
        ..Lidar::full_turn(1024)
    };
    let mut tracker = tracker(with_estimator(Estimator::Fd));
    let window = tracker.config().motion_window as usize;
    let mut velocities = Vec::new();
    world.run(&mut tracker, 40, |k, out| {
        let moving = moving(out);
        if k as usize >= window {
            assert_eq!(moving.len(), 1, "scan {k}: {moving:?}");
            velocities.push(velocity(&moving[0]));
        }
        if velocities.len() >= window {
            let recent = &velocities[velocities.len() - window..];
            let mean = recent.iter().sum::<Vector2<f64>>() / window as f64;
            let error = (mean - disc.velocity).norm();
            assert!(error <= 0.1 * disc.velocity.norm(), "scan {k}: {mean:?}");
        }
    });
    assert_eq!(velocities.len(), 30);
}

#[test]
fn a_walker_at_0_3_m_s_is_classified_moving() {
    let mut world = World::new();
    world.walls.push(wall(-2.0, 3.0, 8.0, 3.0));
    world.discs.push(Disc::moving(2.0, -1.0, 0.0, 0.3, 0.2));
    for estimator in [Estimator::Fd, Estimator::Kf] {
        let mut tracker = tracker(with_estimator(estimator));
        let window = tracker.config().motion_window as u64;
        world.run(&mut tracker, 100, |k, out| {
            let moving = moving(out);
            if k >= window {
                assert_eq!(moving.len(), 1, "{estimator:?}, scan {k}");
            }
        });
    }
}

#[test]
fn parked_objects_never_become_moving_while_the_robot_drives_past_them() {
    let mut world = World::new();
    world.drive = Drive::straight(0.5);
    world.walls.push(wall(-2.0, -2.0, 8.0, -2.0));
    // A box, seen from one face, then from a corner, then from another face.
    world.walls.extend([
        wall(3.5, -1.0, 3.9, -1.0),
        wall(3.9, -1.0, 3.9, -1.3),
        wall(3.9, -1.3, 3.5, -1.3),
        wall(3.5, -1.3, 3.5, -1.0),
    ]);
    // Discs from 0.1 to 0.3 m radius, passed with 0.3 m or more to spare.
    for (x, y, radius_m) in [
        (1.0, 0.6, 0.1),
        (2.0, -0.8, 0.25),
        (3.0, 1.0, 0.2),
        (4.0, 0.7, 0.15),
        (5.5, -0.9, 0.3),
        (6.5, 0.6, 0.1),
    ] {
        world.discs.push(Disc::parked(x, y, radius_m));
    }
    for estimator in [Estimator::Fd, Estimator::Kf] {
        let mut tracker = tracker(with_estimator(estimator));
        let mut tracked = 0;
        world.run(&mut tracker, 280, |k, out| {
            assert!(
                moving(out).is_empty(),
                "{estimator:?}, scan {k}: {:?}",
                moving(out)
            );
            tracked = tracked.max(out.track_count);
        });
        assert!(tracked >= 6, "{estimator:?}: {tracked}");
    }
}

#[test]
fn a_box_half_hidden_by_a_walker_while_the_robot_drives_past_is_static_not_moving() {
    // A box 1.0 m by 0.4 m beside the path; a walker keeps pace with the
    // robot between the two, hiding a changing part of the box's near side.
    let mut world = World::new();
    world.drive = Drive::straight(0.3);
    world.walls.extend([
        wall(2.0, -1.2, 3.0, -1.2),
        wall(3.0, -1.2, 3.0, -1.6),
        wall(3.0, -1.6, 2.0, -1.6),
        wall(2.0, -1.6, 2.0, -1.2),
    ]);
    world.discs.push(Disc::moving(1.0, -0.6, 0.35, 0.0, 0.15));
    let box_centre = Point2::new(2.5, -1.4);
    let mut tracker = tracker(TrackingConfig {
        static_cells: true,
        ..TrackingConfig::default()
    });
    let mut box_classified_at = None;
    world.run(&mut tracker, 140, |k, out| {
        for track in out.tracks() {
            let on_box = (position(track) - box_centre).norm() < 0.7;
            assert!(!(on_box && track.is_moving()), "scan {k}: {track:?}");
            if on_box && track.is_classified() && box_classified_at.is_none() {
                box_classified_at = Some(k);
            }
        }
    });
    // Static cells say what the box is while the walker still hides part
    // of it (scan 98 of 140 when written).
    let at = box_classified_at.expect("the box is classified");
    assert!(at <= 110, "classified at scan {at}");
}

#[test]
fn nan_inf_negative_and_over_range_beams_are_ignored() {
    let mut world = World::new();
    world.discs.push(Disc::parked(2.0, 0.0, 0.2));
    let (mut scan, robot) = world.scan(0);
    let bad = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        -1.0,
        0.01, // below range_min
        10.5, // above range_max
    ];
    let mut replaced = 0;
    let count = scan.beam_count as usize;
    for (i, r) in scan.ranges_m[..count].iter_mut().enumerate() {
        if !r.is_finite() {
            *r = bad[i % bad.len()];
            replaced += 1;
        }
    }
    let mut out = TrackedObstacles::zeroed();
    tracker(TrackingConfig::default()).step(&scan, &robot, &mut out);
    assert_eq!(out.perception_status(), PerceptionStatus::Ok);
    assert_eq!(out.invalid_beams, replaced);
    assert_eq!(out.track_count, 1);
    assert!((position(&out.tracks[0]) - Point2::new(2.0, 0.0)).norm() < 0.2);
    for (i, &r) in scan.ranges().iter().enumerate() {
        if !(0.05..=10.0).contains(&r) {
            assert_eq!(out.free_space.ranges()[i], 10.0, "beam {i}");
        }
    }
}

/// A full 2048-beam turn with `count` discs 6 cm in radius on a circle of
/// 3 m around the robot, all circling the same way at 0.5 m/s.
fn ring_world(count: usize) -> World {
    let mut world = World::new();
    world.lidar = Lidar::full_turn(2048);
    for k in 0..count {
        let angle = k as f64 / count as f64 * std::f64::consts::TAU;
        let (sin, cos) = angle.sin_cos();
        world.discs.push(Disc::moving(
            3.0 * cos,
            3.0 * sin,
            -0.5 * sin,
            0.5 * cos,
            0.06,
        ));
    }
    world
}

#[test]
fn a_full_2048_beam_scan_with_64_moving_obstacles_tracks_them_all() {
    let world = ring_world(64);
    let mut tracker = tracker(TrackingConfig::default());
    let out = last_output(&world, &mut tracker, 15);
    let t_s = 14.0 * PERIOD_S;
    assert_eq!(out.truncated_tracks, 0);
    assert_eq!(out.track_count, 64);
    assert_eq!(moving(&out).len(), 64);
    for disc in &world.discs {
        let track = nearest(&out, disc.center_at(t_s));
        // The mean of the points seen lies between the disc's centre and the sensor.
        assert!((position(&track) - disc.center_at(t_s)).norm() < disc.radius_m);
        assert!((velocity(&track) - disc.velocity).norm() < 0.5 * disc.velocity.norm());
    }
}

#[test]
fn obstacles_beyond_the_track_capacity_are_counted_and_the_nearest_are_kept() {
    let mut world = ring_world(64);
    // Eight more, 5 m out, seen through the gaps of the ring.
    for k in 0..8 {
        let angle = (k as f64 * 8.0 + 0.5) / 64.0 * std::f64::consts::TAU;
        world
            .discs
            .push(Disc::parked(5.0 * angle.cos(), 5.0 * angle.sin(), 0.08));
    }
    let mut tracker = tracker(TrackingConfig::default());
    world.run(&mut tracker, 3, |k, out| {
        assert_eq!(out.track_count, 64, "scan {k}");
        assert_eq!(out.truncated_tracks, 8, "scan {k}");
        for track in out.tracks() {
            assert!(position(track).coords.norm() < 3.2, "scan {k}: {track:?}");
        }
    });
}

/// The robot drives at 0.3 m/s; 0.7 s in (scan 14), obstacle A is 0.75 m to
/// its left moving away at 0.4 m/s, obstacle B 2 m ahead coming at 1.2 m/s.
fn selection_world() -> (World, Disc, Disc, u64) {
    let scan = 14;
    let t_s = scan as f64 * PERIOD_S;
    let robot = Point2::new(0.3 * t_s, 0.0);
    let away = Vector2::new(0.0, 0.4);
    let head_on = Vector2::new(-1.2, 0.0);
    let a_at = robot + Vector2::new(0.1, 0.75) - away * t_s;
    let b_at = robot + Vector2::new(2.0, 0.0) - head_on * t_s;
    let a = Disc::moving(a_at.x, a_at.y, away.x, away.y, 0.1);
    let b = Disc::moving(b_at.x, b_at.y, head_on.x, head_on.y, 0.1);
    let mut world = World::new();
    world.drive = Drive::straight(0.3);
    world.discs.extend([a, b]);
    (world, a, b, scan)
}

/// The id of the major obstacle, checking that it is the only track flagged.
fn major_id(out: &TrackedObstacles) -> u32 {
    assert_eq!(out.major.present, 1);
    let flagged: Vec<u32> = out
        .tracks()
        .iter()
        .filter(|t| t.flags & TRACK_MAJOR != 0)
        .map(|t| t.id)
        .collect();
    assert_eq!(flagged, vec![out.major.track_id]);
    out.major.track_id
}

#[test]
fn the_cpa_selector_picks_a_fast_obstacle_on_a_collision_course_over_a_nearer_one_moving_away() {
    let (world, _, b, scan) = selection_world();
    let mut tracker = tracker(TrackingConfig {
        selector: Selector::Cpa,
        ..TrackingConfig::default()
    });
    let out = last_output(&world, &mut tracker, scan + 1);
    assert_eq!(moving(&out).len(), 2);
    let b_track = nearest(&out, b.center_at(scan as f64 * PERIOD_S));
    assert_eq!(major_id(&out), b_track.id);
}

#[test]
fn the_paper_selector_picks_the_nearer_obstacle_moving_away() {
    let (world, a, _, scan) = selection_world();
    let mut tracker = tracker(TrackingConfig {
        selector: Selector::Paper,
        ..TrackingConfig::default()
    });
    let out = last_output(&world, &mut tracker, scan + 1);
    assert_eq!(moving(&out).len(), 2);
    let a_track = nearest(&out, a.center_at(scan as f64 * PERIOD_S));
    assert_eq!(major_id(&out), a_track.id);
    // Moving away: the distance grows.
    assert!(out.major.closing_mm_s < 0.0, "{:?}", out.major);
}

/// A standing robot and one disc crossing 1.5 m ahead.
fn one_mover() -> World {
    let mut world = World::new();
    world.discs.push(Disc::moving(1.5, -0.5, 0.0, 0.6, 0.15));
    world
}

/// Checks an output is the empty fault output.
fn assert_fault(out: &TrackedObstacles) {
    assert_eq!(out.perception_status(), PerceptionStatus::Fault);
    assert_eq!(out.track_count, 0);
    assert_eq!(out.major.present, 0);
    assert_eq!(out.major.distance_mm, 1000.0);
    assert_eq!(out.major.closing_mm_s, 0.0);
    assert_eq!(out.free_space.beam_count, 0);
}

/// Runs `one_mover` for 15 scans, calling `disturb(tracker, scan 12, robot)`
/// just before scan 12, and checks every output equals an undisturbed run's.
fn assert_unchanged_by(mut disturb: impl FnMut(&mut Tracker, &LaserScan, &RobotState)) {
    let world = one_mover();
    let mut reference = tracker(TrackingConfig::default());
    let mut disturbed = tracker(TrackingConfig::default());
    let (mut expected, mut got) = (TrackedObstacles::zeroed(), TrackedObstacles::zeroed());
    for k in 0..15 {
        let (scan, robot) = world.scan(k);
        if k == 12 {
            disturb(&mut disturbed, &scan, &robot);
        }
        reference.step(&scan, &robot, &mut expected);
        disturbed.step(&scan, &robot, &mut got);
        assert_eq!(got.perception_status(), PerceptionStatus::Ok);
        assert_eq!(got.tracks(), expected.tracks(), "scan {k}");
        assert_eq!(got.major, expected.major, "scan {k}");
        assert_eq!(got.free_space.ranges(), expected.free_space.ranges());
    }
}

#[test]
fn time_that_does_not_move_forward_is_a_fault_and_changes_nothing() {
    let world = one_mover();
    assert_unchanged_by(|tracker, scan, robot| {
        let mut out = TrackedObstacles::zeroed();
        let (mut repeated, _) = world.scan(11);
        repeated.header.origin_scan_seq = 99;
        tracker.step(&repeated, robot, &mut out);
        assert_fault(&out);
        assert_eq!(out.header.origin_scan_seq, 99);
        let mut backwards = *scan;
        backwards.header.origin_scan_time_ns = scan_time_ns(3);
        tracker.step(&backwards, robot, &mut out);
        assert_fault(&out);
    });
}

#[test]
fn bad_scan_geometry_is_a_fault_and_changes_nothing() {
    let breakages: [fn(&mut LaserScan); 9] = [
        |s| s.angle_increment_rad = f32::NAN,
        |s| s.angle_increment_rad = 0.0,
        |s| s.angle_increment_rad = f32::INFINITY,
        |s| s.angle_increment_rad = 0.1, // 360 beams: almost six turns
        |s| s.angle_min_rad = f32::NAN,
        |s| s.range_max_m = f32::INFINITY,
        |s| s.range_min_m = 20.0, // above range_max
        |s| s.sensor_yaw_rad = f32::NAN,
        |s| s.sensor_x_m = f32::NEG_INFINITY,
    ];
    for (i, breakage) in breakages.iter().enumerate() {
        assert_unchanged_by(|tracker, scan, robot| {
            let mut broken = *scan;
            breakage(&mut broken);
            let mut out = TrackedObstacles::zeroed();
            tracker.step(&broken, robot, &mut out);
            assert_fault(&out);
            assert!(out.dt_s == 0.0, "breakage {i}");
        });
    }
}

#[test]
fn a_non_finite_robot_state_is_a_fault_and_changes_nothing() {
    let breakages: [fn(&mut RobotState); 3] = [
        |r| r.pose.x_m = f64::NAN,
        |r| r.pose.yaw_rad = f64::INFINITY,
        |r| r.v_m_s = f64::NAN,
    ];
    for breakage in breakages {
        assert_unchanged_by(|tracker, scan, robot| {
            let mut broken = *robot;
            breakage(&mut broken);
            let mut out = TrackedObstacles::zeroed();
            tracker.step(scan, &broken, &mut out);
            assert_fault(&out);
        });
    }
}

#[test]
fn a_clock_jump_restarts_the_tracks() {
    let world = one_mover();
    let mut tracker = tracker(TrackingConfig::default());
    let before = last_output(&world, &mut tracker, 15);
    assert_eq!(moving(&before).len(), 1);
    let (mut scan, robot) = world.scan(15);
    scan.header.origin_scan_time_ns += 2_000_000_000; // 2 s late
    let mut out = TrackedObstacles::zeroed();
    tracker.step(&scan, &robot, &mut out);
    assert_eq!(out.perception_status(), PerceptionStatus::Ok);
    assert_eq!(out.dt_s, 0.0);
    assert_eq!(out.track_count, 1);
    let track = out.tracks[0];
    assert!(track.id > before.tracks[0].id);
    assert_eq!(
        (track.age_scans, track.flags & ipc_types::TRACK_MOVING),
        (0, 0)
    );
    assert_eq!(velocity(&track), Vector2::zeros());
}

#[test]
fn track_ids_are_never_reused() {
    let mut world = World::new();
    world.discs.push(Disc::parked(2.0, 0.5, 0.2));
    let empty = World::new();
    let mut tracker = tracker(TrackingConfig::default());
    let mut out = TrackedObstacles::zeroed();
    let mut ids_per_phase = Vec::new();
    // Seen, gone long enough to be dropped, seen again, then after a reset.
    for (phase, range) in [0..5, 5..10, 10..15, 15..20].into_iter().enumerate() {
        if phase == 3 {
            tracker.reset();
        }
        let mut ids = Vec::new();
        for k in range {
            let source = if phase == 1 { &empty } else { &world };
            let (scan, robot) = source.scan(k);
            tracker.step(&scan, &robot, &mut out);
            ids.extend(out.tracks().iter().map(|t| t.id));
        }
        ids.dedup();
        ids_per_phase.push(ids);
    }
    assert_eq!(ids_per_phase, vec![vec![0], vec![0], vec![1], vec![2]]);
}

#[test]
fn a_track_missed_max_misses_scans_in_a_row_is_dropped() {
    let mut world = World::new();
    world.discs.push(Disc::parked(2.0, 0.5, 0.2));
    let empty = World::new();
    let mut tracker = tracker(TrackingConfig::default());
    let mut out = TrackedObstacles::zeroed();
    for k in 0..5 {
        let (scan, robot) = world.scan(k);
        tracker.step(&scan, &robot, &mut out);
    }
    let mut missed = Vec::new();
    for k in 5..9 {
        let (scan, robot) = empty.scan(k);
        tracker.step(&scan, &robot, &mut out);
        missed.push(
            out.tracks()
                .iter()
                .map(|t| t.missed_scans)
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(missed, vec![vec![1], vec![2], vec![], vec![]]);
}

#[test]
fn a_cluster_across_the_seam_of_a_full_turn_is_one_track() {
    let mut world = World::new();
    // Beam 0 points straight behind; the disc sits on the seam.
    world.discs.push(Disc::parked(-1.5, 0.0, 0.15));
    let mut tracker = tracker(TrackingConfig::default());
    let out = last_output(&world, &mut tracker, 1);
    assert_eq!(out.track_count, 1);
    assert!((position(&out.tracks[0]) - Point2::new(-1.5, 0.0)).norm() < 0.15);
    assert!(out.tracks[0].y_m.abs() < 0.01);
}

#[test]
fn free_space_shows_a_moving_obstacle_at_its_predicted_position() {
    let mut world = World::new();
    world.lidar = Lidar::full_turn(720);
    let disc = Disc::moving(1.5, -0.6, 0.0, 1.5, 0.1);
    world.discs.push(disc);
    let mut tracker = tracker(TrackingConfig::default());
    let mut last_scan = LaserScan::zeroed();
    let mut out = TrackedObstacles::zeroed();
    for k in 0..13 {
        let (scan, robot) = world.scan(k);
        tracker.step(&scan, &robot, &mut out);
        last_scan = scan;
    }
    let track = moving(&out)[0];
    let predicted = Point2::new(track.predicted_x_m, track.predicted_y_m);
    assert!((predicted - position(&track)).norm() > 0.05, "{track:?}");
    let sensor = Point2::new(0.1, 0.0); // the robot stands at the origin
    let lidar = &world.lidar;
    let (mut vacated, mut entered) = (0, 0);
    for (i, &free_m) in out.free_space.ranges().iter().enumerate() {
        let angle = lidar.angle_min_rad + i as f64 * lidar.angle_increment_rad;
        let dir = Vector2::new(angle.cos(), angle.sin());
        let expected = ray_circle(sensor, dir, predicted, track.radius_m).unwrap_or(10.0);
        assert!((f64::from(free_m) - expected).abs() < 1e-4, "beam {i}");
        let measured = last_scan.ranges()[i];
        vacated += usize::from(measured.is_finite() && free_m == 10.0);
        entered += usize::from(!measured.is_finite() && free_m < 10.0);
    }
    assert!(vacated > 0 && entered > 0, "{vacated} {entered}");
}

#[test]
fn a_long_wall_is_never_a_track_but_stays_in_the_free_space() {
    let mut world = World::new();
    world.drive = Drive::straight(0.5);
    world.walls.push(wall(-3.0, 1.0, 9.0, 1.0));
    let mut tracker = tracker(TrackingConfig::default());
    let mut last = TrackedObstacles::zeroed();
    world.run(&mut tracker, 60, |k, out| {
        assert_eq!(out.track_count, 0, "scan {k}");
        last = *out;
    });
    // Straight left of the sensor (beam 270 of 360) the wall is 1 m away.
    assert!((last.free_space.ranges()[270] - 1.0).abs() < 1e-3);
}

/// Runs a disc that approaches the standing robot head-on at 0.5 m/s.
fn approach(config: TrackingConfig, each: impl FnMut(u64, &TrackedObstacles)) {
    let mut world = World::new();
    world.discs.push(Disc::moving(1.6, 0.0, -0.5, 0.0, 0.1));
    world.run(&mut tracker(config), 50, each);
}

#[test]
fn the_center_metric_gives_the_centre_distance() {
    let config = TrackingConfig {
        distance_metric: DistanceMetric::Center,
        ..with_estimator(Estimator::Kf)
    };
    let mut checked = 0;
    approach(config, |_, out| {
        if out.major.present == 1 {
            let track = out.tracks()[0];
            let robot = Point2::new(out.robot_x_m, out.robot_y_m);
            let now = (position(&track) - robot).norm();
            let next = (Point2::new(track.predicted_x_m, track.predicted_y_m) - robot).norm();
            assert!((out.major.raw_distance_m - now).abs() < 1e-12);
            assert!((out.major.predicted_distance_m - next).abs() < 1e-12);
            assert!((out.major.distance_mm - now * 1000.0).abs() < 1e-9);
            checked += 1;
        }
    });
    assert!(checked > 10, "{checked}");
}

#[test]
fn the_clearance_metric_subtracts_both_radii_and_the_margin() {
    let mut checked = 0;
    approach(with_estimator(Estimator::Kf), |_, out| {
        if out.major.present == 1 {
            let track = out.tracks()[0];
            let robot = Point2::new(out.robot_x_m, out.robot_y_m);
            let center = (position(&track) - robot).norm();
            let clearance = center - 0.2 - track.radius_m - 0.1;
            assert!((out.major.raw_distance_m - clearance).abs() < 1e-12);
            assert_eq!(out.major.distance_mm, clearance.max(0.0) * 1000.0);
            checked += 1;
        }
    });
    assert!(checked > 10, "{checked}");
}

#[test]
fn the_closing_speed_stays_positive_inside_the_safety_margin() {
    let mut inside = 0;
    approach(with_estimator(Estimator::Kf), |k, out| {
        if out.major.present == 1 {
            let closing = out.major.closing_mm_s;
            assert!((closing - 500.0).abs() < 75.0, "scan {k}: {:?}", out.major);
            if out.major.raw_distance_m < 0.0 {
                assert_eq!(out.major.distance_mm, 0.0);
                inside += 1;
            }
        }
    });
    assert!(inside > 0);
}

#[test]
fn no_major_obstacle_gives_1000_mm_and_0_mm_s() {
    let mut world = World::new();
    world.walls.push(wall(-1.0, 1.0, 5.0, 1.0));
    world.discs.push(Disc::parked(0.8, -0.4, 0.1));
    // A mover beyond the scanning range.
    world.discs.push(Disc::moving(-4.0, -2.0, 0.0, 0.5, 0.2));
    let mut tracker = tracker(TrackingConfig::default());
    let out = last_output(&world, &mut tracker, 20);
    assert_eq!(moving(&out).len(), 1);
    assert_eq!(
        out.major,
        ipc_types::MajorObstacle {
            distance_mm: 1000.0,
            ..Default::default()
        }
    );
    assert!(out.tracks().iter().all(|t| t.flags & TRACK_MAJOR == 0));
}

#[test]
fn an_empty_scan_is_ok_with_no_clusters() {
    let world = one_mover();
    let mut tracker = tracker(TrackingConfig::default());
    let before = last_output(&world, &mut tracker, 5);
    let (mut scan, robot) = world.scan(5);
    scan.set_ranges(&[]);
    let mut out = TrackedObstacles::zeroed();
    tracker.step(&scan, &robot, &mut out);
    assert_eq!(out.perception_status(), PerceptionStatus::Ok);
    assert_eq!(out.free_space.beam_count, 0);
    assert_eq!(out.invalid_beams, 0);
    assert_eq!(out.track_count, 1);
    assert_eq!(out.tracks[0].id, before.tracks[0].id);
    assert_eq!(out.tracks[0].missed_scans, 1);
}

#[test]
fn the_output_carries_the_scans_origin_and_leaves_seq_to_the_publisher() {
    let (mut scan, robot) = one_mover().scan(0);
    scan.header.origin_scan_seq = 41;
    let mut out = TrackedObstacles::zeroed();
    out.header.seq = 7;
    out.header.publish_time_ns = 8;
    tracker(TrackingConfig::default()).step(&scan, &robot, &mut out);
    assert_eq!(out.header.origin_scan_seq, 41);
    assert_eq!(
        out.header.origin_scan_time_ns,
        scan.header.origin_scan_time_ns
    );
    assert_eq!((out.header.seq, out.header.publish_time_ns), (7, 8));
}

#[test]
fn the_same_scans_give_the_same_output() {
    let (world, _) = crossing_world();
    let run = || {
        let mut outputs = Vec::new();
        world.run(&mut tracker(with_estimator(Estimator::Kf)), 30, |_, out| {
            outputs.push(format!("{out:?}"));
        });
        outputs
    };
    assert_eq!(run(), run());
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(0.0f32),
        Just(f32::MAX),
        Just(f32::MIN_POSITIVE),
        -10.0f32..10.0,
    ]
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(1e300),
        Just(-1e300),
        -100.0f64..100.0,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn any_input_gives_a_finite_output_without_panicking(
        geometry in proptest::collection::vec(any_f32(), 8),
        ranges in proptest::collection::vec(prop_oneof![any_f32(), 0.0f32..12.0], 0..400),
        pose in proptest::collection::vec(any_f64(), 5),
        gaps_ns in proptest::collection::vec(0u64..2_000_000_000, 3),
    ) {
        let mut scan = LaserScan::zeroed();
        scan.angle_min_rad = geometry[0];
        scan.angle_increment_rad = if geometry[1].is_finite() && geometry[1] != 0.0 {
            // Mostly a usable increment, so that the scans get processed.
            geometry[1] * 0.001
        } else {
            geometry[1]
        };
        scan.range_min_m = geometry[2];
        scan.range_max_m = geometry[3].abs() + 1.0;
        scan.sensor_x_m = geometry[4];
        scan.sensor_y_m = geometry[5];
        scan.sensor_yaw_rad = geometry[6];
        scan.scan_period_s = geometry[7];
        scan.set_ranges(&ranges);
        let robot = RobotState {
            pose: Pose2::new(pose[0], pose[1], pose[2]),
            v_m_s: pose[3],
            omega_rad_s: pose[4],
        };
        let mut tracker = tracker(TrackingConfig::default());
        let mut out = TrackedObstacles::zeroed();
        let mut time_ns = 0;
        for gap_ns in gaps_ns {
            time_ns += gap_ns;
            scan.header.origin_scan_time_ns = time_ns;
            tracker.step(&scan, &robot, &mut out);
            let numbers = [
                out.robot_x_m, out.robot_y_m, out.robot_yaw_rad, out.dt_s,
                out.major.distance_mm, out.major.closing_mm_s,
                out.major.raw_distance_m, out.major.predicted_distance_m,
            ];
            prop_assert!(numbers.iter().all(|v| v.is_finite()), "{:?}", out.major);
            for t in out.tracks() {
                let numbers = [
                    t.x_m, t.y_m, t.vx_m_s, t.vy_m_s, t.radius_m, t.predicted_x_m, t.predicted_y_m,
                ];
                prop_assert!(numbers.iter().all(|v| v.is_finite()), "{:?}", t);
            }
            prop_assert!(out.free_space.ranges().iter().all(|r| r.is_finite()));
        }
    }
}

/// The state of the track nearest `point`.
fn state_near(out: &TrackedObstacles, point: Point2<f64>) -> MotionState {
    nearest(out, point).track_state()
}

#[test]
fn a_wall_end_and_a_door_frame_stay_static_while_the_robot_drives_past_turns_and_a_walker_hides_them()
 {
    // A corridor wall that ends at x = 3 (a doorway from 3 to 4), its door
    // frame a short post at x = 4, then the wall again; the robot drives
    // along at 0.6 m/s and turns a little; a walker crosses between the
    // robot and the wall end, hiding half of it for a while.
    let mut world = World::new();
    world.drive = Drive {
        start: Pose2::new(0.0, 0.0, 0.0),
        v_m_s: 0.6,
        omega_rad_s: 0.08,
    };
    world.walls.extend([
        wall(-2.0, 1.2, 3.0, 1.2),
        wall(4.0, 1.2, 4.0, 1.35),
        wall(4.0, 1.35, 4.15, 1.35),
        wall(4.15, 1.35, 4.15, 1.2),
        wall(4.15, 1.2, 9.0, 1.2),
        wall(-2.0, -1.5, 9.0, -1.5),
    ]);
    // The walker crosses x = 2.6 from y = -1.2 to y = 1.0 at 0.5 m/s.
    let walker = Disc::moving(2.6, -1.2, 0.0, 0.5, 0.2);
    world.discs.push(walker);
    // The local map of static points is what keeps them static.
    let mut tracker = tracker(TrackingConfig {
        static_map: true,
        ..TrackingConfig::default()
    });
    let mut walker_moving = 0;
    world.run(&mut tracker, 160, |k, out| {
        let walker_now = walker.center_at(k as f64 * PERIOD_S);
        for track in moving(out) {
            let near_walker = (position(&track) - walker_now).norm() < 0.5;
            assert!(near_walker, "scan {k}: {track:?} moves but is structure");
            walker_moving += 1;
        }
    });
    assert!(walker_moving > 0, "the walker was never moving");
}

#[test]
fn a_walker_who_stops_stays_stopped_and_is_moving_again_at_once() {
    // A walker crossing ahead at 0.8 m/s, standing for 3 s, then walking on.
    let lidar = Lidar::full_turn(360);
    let walls = vec![wall(-2.0, -3.0, 8.0, -3.0), wall(-2.0, 3.0, 8.0, 3.0)];
    let walk_s = 2.0;
    let stand_s = 3.0;
    let walker_at = |t_s: f64| {
        let walked_s = if t_s < walk_s {
            t_s
        } else if t_s < walk_s + stand_s {
            walk_s
        } else {
            t_s - stand_s
        };
        Point2::new(3.0, -1.5 + 0.8 * walked_s)
    };
    let robot = RobotState::default();
    let mut tracker = tracker(TrackingConfig::default());
    let mut out = TrackedObstacles::zeroed();
    let mut states = Vec::new();
    for k in 0..((walk_s + stand_s + 1.5) / PERIOD_S) as u64 {
        let t_s = k as f64 * PERIOD_S;
        let mut shapes = walls.clone();
        shapes.push(Shape::Circle {
            center: walker_at(t_s),
            radius: 0.2,
        });
        tracker.step(&lidar.scan(&robot.pose, &shapes, k), &robot, &mut out);
        states.push((
            t_s,
            nearest(&out, walker_at(t_s)).id,
            state_near(&out, walker_at(t_s)),
        ));
    }
    let id = states[(walk_s / PERIOD_S) as usize].1;
    assert!(
        states.iter().all(|s| s.1 == id || s.0 < 0.5),
        "the walker changed id: {states:?}"
    );
    let at = |t_s: f64| states[(t_s / PERIOD_S).round() as usize].2;
    assert_eq!(at(walk_s - 0.1), MotionState::Moving);
    // Standing: stopped from a second after the stop until walking again.
    for tenth in 0..20 {
        let t_s = walk_s + 1.0 + 0.1 * f64::from(tenth);
        assert_eq!(at(t_s), MotionState::Stopped, "at {t_s} s: {states:?}");
    }
    // Walking again: moving within 0.25 s (5 scans).
    let restart = walk_s + stand_s;
    assert_eq!(at(restart + 0.25), MotionState::Moving, "{states:?}");
    for tenth in 3..12 {
        assert_eq!(at(restart + 0.1 * f64::from(tenth)), MotionState::Moving);
    }
}

#[test]
fn every_track_in_the_message_carries_its_state_and_the_moving_flag_means_moving_now() {
    let (world, _) = crossing_world();
    let mut tracker = tracker(TrackingConfig::default());
    let mut seen_moving = false;
    world.run(&mut tracker, 60, |_, out| {
        for track in &out.tracks[..out.track_count as usize] {
            assert_eq!(
                track.is_moving(),
                track.track_state() == MotionState::Moving,
                "{track:?}"
            );
            seen_moving |= track.is_moving();
        }
    });
    assert!(seen_moving);
}

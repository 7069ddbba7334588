//! The simulated lidar: ranges, no-return beams, dropouts, mounting, header.

use std::f64::consts::PI;

use ipc_types::{LaserScan, Zeroable};
use lidar_driver_sim::{Scenario, World};

const WALL_AT_2_M: &str = "[[walls]]\nfrom = [2.0, -3.0]\nto = [2.0, 3.0]\n";

fn first_scan(scenario: &Scenario) -> LaserScan {
    let mut world = World::new(scenario).expect("builds");
    let mut scan = LaserScan::zeroed();
    world.scan(&mut scan);
    scan
}

fn beam_angle(scan: &LaserScan, i: usize) -> f64 {
    f64::from(scan.angle_min_rad) + i as f64 * f64::from(scan.angle_increment_rad)
}

#[test]
fn beams_towards_a_known_wall_read_its_range() {
    let scan = first_scan(&common::scenario_with(WALL_AT_2_M));
    assert_eq!(scan.ranges().len(), 360);
    let mut hits = 0;
    for (i, &range) in scan.ranges().iter().enumerate() {
        let angle = beam_angle(&scan, i);
        if angle.cos() > 0.0 && (2.0 * angle.tan()).abs() < 3.0 {
            let expected = 2.0 / angle.cos();
            assert!(
                (f64::from(range) - expected).abs() < 1e-5,
                "beam {i}: {range} vs {expected}"
            );
            hits += 1;
        } else if angle.cos() < 0.0 {
            assert_eq!(range, f32::INFINITY, "beam {i}");
        }
    }
    assert_eq!(hits, 113);
}

#[test]
fn beams_that_hit_nothing_within_range_read_infinity_and_the_robot_is_not_seen() {
    let far_wall = "[[walls]]\nfrom = [9.0, -3.0]\nto = [9.0, 3.0]\n";
    let scan = first_scan(&common::scenario_with(far_wall));
    assert!(scan.ranges().iter().all(|&r| r == f32::INFINITY));
}

#[test]
fn dropouts_read_nan_at_about_their_probability() {
    let mut scenario = common::scenario_with(WALL_AT_2_M);
    scenario.lidar.dropout_probability = 0.1;
    let mut world = World::new(&scenario).expect("builds");
    let mut scan = LaserScan::zeroed();
    let mut dropouts = 0;
    for _ in 0..20 {
        world.scan(&mut scan);
        dropouts += scan.ranges().iter().filter(|r| r.is_nan()).count();
    }
    // 7200 beams at 10 %: 720 expected, the standard deviation is 25.
    assert!((620..820).contains(&dropouts), "{dropouts}");
}

#[test]
fn a_dropout_probability_of_one_drops_every_beam() {
    let mut scenario = common::scenario_with(WALL_AT_2_M);
    scenario.lidar.dropout_probability = 1.0;
    assert!(first_scan(&scenario).ranges().iter().all(|r| r.is_nan()));
}

#[test]
fn range_noise_has_the_configured_spread() {
    let mut scenario = common::scenario_with(WALL_AT_2_M);
    scenario.lidar.noise_std_m = 0.01;
    let scan = first_scan(&scenario);
    let errors: Vec<f64> = scan
        .ranges()
        .iter()
        .enumerate()
        .filter(|(_, r)| r.is_finite())
        .map(|(i, &r)| f64::from(r) - 2.0 / beam_angle(&scan, i).cos())
        .collect();
    let std = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!((std - 0.01).abs() < 0.003, "{std}");
}

#[test]
fn the_mounting_pose_moves_and_turns_the_sensor() {
    let mut scenario = common::scenario_with(WALL_AT_2_M);
    // 0.1 m forward, turned to look left: the wall is now at -90 degrees.
    scenario.lidar.mount = [0.1, 0.0, PI / 2.0];
    let scan = first_scan(&scenario);
    let right = 90; // angle -pi/2
    assert!((beam_angle(&scan, right) + PI / 2.0).abs() < 1e-6);
    assert!(
        (scan.ranges()[right] - 1.9).abs() < 1e-6,
        "{}",
        scan.ranges()[right]
    );
    assert_eq!(
        (scan.sensor_x_m, scan.sensor_yaw_rad),
        (0.1, (PI / 2.0) as f32)
    );
}

#[test]
fn a_partial_field_of_view_spans_its_edges() {
    let mut scenario = common::scenario_with(WALL_AT_2_M);
    scenario.lidar.fov_deg = 90.0;
    scenario.lidar.beams = 91;
    let scan = first_scan(&scenario);
    assert!((beam_angle(&scan, 0) + PI / 4.0).abs() < 1e-6);
    assert!((beam_angle(&scan, 90) - PI / 4.0).abs() < 1e-6);
    assert!((scan.ranges()[0] - 2.0 * 2f32.sqrt()).abs() < 1e-5);
    assert!((scan.ranges()[45] - 2.0).abs() < 1e-6);
}

#[test]
fn circles_and_boxes_are_seen_at_their_near_surface() {
    let shapes = "[[circles]]\ncenter = [3.0, 0.0]\nradius_m = 0.5\n\
                  [[boxes]]\ncenter = [0.0, 4.0]\nsize = [1.0, 2.0]\n";
    let scan = first_scan(&common::scenario_with(shapes));
    assert!((scan.ranges()[180] - 2.5).abs() < 1e-6); // ahead
    assert!((scan.ranges()[270] - 3.0).abs() < 1e-6); // left
}

#[test]
fn the_header_carries_the_sim_time_and_the_scan_number() {
    let mut world = World::new(&common::scenario_with(WALL_AT_2_M)).expect("builds");
    let mut scan = LaserScan::zeroed();
    let mut stamps = Vec::new();
    for _ in 0..100 {
        if world.scan_due() {
            world.scan(&mut scan);
            stamps.push((scan.header.origin_scan_seq, scan.header.origin_scan_time_ns));
        }
        world.step(0.0, 0.0);
    }
    // 0.5 s at 20 Hz: scans at 0, 50, ..., 450 ms.
    let expected: Vec<(u64, u64)> = (0..10).map(|n| (n, n * 50_000_000)).collect();
    assert_eq!(stamps, expected);
    assert_eq!(world.outcome().scans, 10);
    assert_eq!(
        (scan.scan_period_s, scan.range_max_m, scan.beam_count),
        (0.05, 8.0, 360)
    );
}

#[test]
fn the_culled_scan_equals_casting_every_beam_against_every_shape() {
    for seed in 0..20 {
        let mut scenario = lidar_driver_sim::random_scenario(15, seed);
        scenario.lidar.noise_std_m = 0.0;
        scenario.lidar.dropout_probability = 0.0;
        scenario.lidar.mount = [0.1, -0.05, 0.3];
        if seed % 2 == 1 {
            scenario.lidar.fov_deg = 270.0;
            scenario.lidar.beams = 811;
        }
        let extra = common::scenario_with(
            "[[boxes]]\ncenter = [1.0, 2.0]\nsize = [2.0, 0.3]\nyaw_rad = 0.7\n\
             [[circles]]\ncenter = [-2.0, -1.0]\nradius_m = 0.6\n",
        );
        scenario.boxes = extra.boxes;
        scenario.circles = extra.circles;
        let mut world = World::new(&scenario).expect("builds");
        let mut scan = LaserScan::zeroed();
        for step in 0..400 {
            if world.scan_due() {
                world.scan(&mut scan);
                assert_eq!(
                    scan.ranges(),
                    brute_force(&world, &scenario),
                    "seed {seed} step {step}"
                );
            }
            world.step(0.6, 0.4 + 0.001 * f64::from(step % 300));
        }
    }
}

/// Every beam cast against every shape, with the lidar's own beam directions.
fn brute_force(world: &World, scenario: &Scenario) -> Vec<f32> {
    let [x, y, yaw] = scenario.lidar.mount;
    let sensor = world
        .robot_state()
        .pose
        .compose(&controller::geometry::Pose2::new(x, y, yaw));
    let (sin, cos) = sensor.yaw_rad.sin_cos();
    (0..scenario.lidar.beams)
        .map(|i| {
            let angle =
                world.lidar().angle_min_rad() + i as f64 * world.lidar().angle_increment_rad();
            let (ls, lc) = angle.sin_cos();
            let dir = nalgebra::Vector2::new(cos * lc - sin * ls, sin * lc + cos * ls);
            match lidar_driver_sim::raycast::cast(world.shapes(), sensor.position(), dir) {
                Some(r) if r <= scenario.lidar.range_max_m => r as f32,
                _ => f32::INFINITY,
            }
        })
        .collect()
}

mod common;

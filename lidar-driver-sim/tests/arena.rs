//! Random arenas for batches.

use lidar_driver_sim::{World, random_scenario};
use nalgebra::{Point2, Vector2};

fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Whether segments `a0-a1` and `b0-b1` intersect.
fn segments_cross(a0: Point2<f64>, a1: Point2<f64>, b0: Point2<f64>, b1: Point2<f64>) -> bool {
    let (da, db) = (a1 - a0, b1 - b0);
    let denom = cross(da, db);
    if denom == 0.0 {
        return false;
    }
    let t = cross(b0 - a0, db) / denom;
    let u = cross(b0 - a0, da) / denom;
    (0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)
}

fn point([x, y]: [f64; 2]) -> Point2<f64> {
    Point2::new(x, y)
}

#[test]
fn the_same_seed_gives_the_same_arena() {
    assert_eq!(random_scenario(8, 42), random_scenario(8, 42));
    assert_ne!(random_scenario(8, 42), random_scenario(8, 43));
}

#[test]
fn every_obstacle_path_crosses_the_robots_path() {
    for seed in 0..50 {
        let scenario = random_scenario(10, seed);
        let start = point([scenario.robot.start[0], scenario.robot.start[1]]);
        let goal = point(scenario.robot.path[0]);
        assert!((goal - start).norm() >= 6.0, "seed {seed}");
        for obstacle in &scenario.obstacles {
            let (from, to) = (point(obstacle.path[0]), point(obstacle.path[1]));
            assert!(
                segments_cross(start, goal, from, to),
                "seed {seed}: {obstacle:?}"
            );
            assert!((0.2..1.5).contains(&obstacle.speed_m_s));
            assert!((0.15..0.4).contains(&obstacle.radius_m));
        }
    }
}

#[test]
fn random_arenas_are_valid_and_nothing_starts_on_the_robot() {
    for seed in 0..50 {
        let scenario = random_scenario(20, seed);
        let world = World::new(&scenario).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_eq!(world.outcome().collisions, 0, "seed {seed}");
        assert_eq!(world.obstacles().len(), 20);
    }
}

#[test]
fn no_obstacle_comes_near_the_start_or_the_goal() {
    for seed in 0..50 {
        let scenario = random_scenario(10, seed);
        let world = World::new(&scenario).expect("valid");
        let start = point([scenario.robot.start[0], scenario.robot.start[1]]);
        let goal = point(scenario.robot.path[0]);
        for obstacle in world.obstacles() {
            // Sample a full back-and-forth cycle.
            for i in 0..400 {
                let p = obstacle.position_at(f64::from(i) * 0.05);
                let keep_out = obstacle.radius_m() + 0.2;
                assert!(
                    (p - start).norm() > keep_out && (p - goal).norm() > keep_out,
                    "seed {seed}"
                );
            }
        }
    }
}

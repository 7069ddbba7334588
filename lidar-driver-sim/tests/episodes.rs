//! Lockstep episodes: the paper's run, determinism of timelines and
//! batches, and the baselines' behaviour.

use std::path::{Path, PathBuf};

use controller::perception::Selector;
use lidar_driver_sim::batch::{BatchOptions, run_batch};
use lidar_driver_sim::generate::{WalkerKind, WorldKind};
use lidar_driver_sim::{Episode, Policy, Scenario};

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    Scenario::load(&path).expect("the scenario parses")
}

fn run(scenario: &Scenario, policy: Policy) -> lidar_driver_sim::EpisodeResult {
    Episode::new(scenario, policy, Path::new("."))
        .expect("the episode builds")
        .record_timeline()
        .run()
}

#[test]
fn the_paper_controller_as_published_reaches_the_goal_without_fault_after_stopping_for_the_obstacle()
 {
    let mut paper = scenario("paper-crossing.toml");
    paper.controller.supervisor.enabled = false;
    paper.controller.crossing.enabled = false;
    paper.controller.tracking.selector = Selector::Paper;
    let result = run(&paper, Policy::Fuzzy);
    let outcome = &result.outcome;
    assert!(outcome.goal_reached, "{outcome:?}");
    assert_eq!(outcome.robot_fault_collisions, 0, "{outcome:?}");
    // It stopped for the obstacle: standing still while a moving obstacle
    // was the major one, within a metre.
    let timeline = result.timeline.expect("recorded");
    let stopped_for_it = timeline.rows.iter().any(|r| {
        r.speed_m_s < 0.02 && r.major_id.is_some() && r.distance_mm < 1000.0 && r.time_s > 1.0
    });
    assert!(stopped_for_it, "never stopped for the obstacle");
}

#[test]
fn the_default_controller_reaches_the_paper_goal_without_touching_the_obstacle() {
    // The crossing planner goes round behind the walker instead of
    // stopping in its lane, as the paper's controller does.
    let result = run(&scenario("paper-crossing.toml"), Policy::Fuzzy);
    let outcome = &result.outcome;
    assert!(outcome.goal_reached, "{outcome:?}");
    assert_eq!(outcome.collisions, 0, "{outcome:?}");
    assert!(outcome.min_moving_clearance_m > 0.2, "{outcome:?}");
}

#[test]
fn the_same_scenario_gives_a_byte_identical_timeline() {
    let s = scenario("two-crossing.toml");
    let csv = |result: lidar_driver_sim::EpisodeResult| {
        let mut out = Vec::new();
        result
            .timeline
            .expect("recorded")
            .write_csv(&mut out)
            .expect("written");
        out
    };
    let a = csv(run(&s, Policy::Fuzzy));
    let b = csv(run(&s, Policy::Fuzzy));
    assert!(a.len() > 1000);
    assert!(a == b, "two runs of one scenario differ");
}

#[test]
fn a_robot_that_ignores_the_obstacle_collides_in_the_head_on_scenario() {
    let outcome = run(&scenario("head-on.toml"), Policy::Constant).outcome;
    assert!(outcome.collisions > 0, "{outcome:?}");
}

#[test]
fn the_same_batch_seed_gives_the_same_figures() {
    let options = BatchOptions {
        obstacles: 3,
        world: WorldKind::Mixed,
        walkers: WalkerKind::Mixed,
        pedestrians_dir: PathBuf::new(),
        episodes: 12,
        seed: 7,
        policy: Policy::Fuzzy,
        controller: Default::default(),
        save_failures: None,
    };
    let a = run_batch(&options, || {}).expect("batch runs");
    let b = run_batch(&options, || {}).expect("batch runs");
    assert_eq!(
        (
            a.goal_rate,
            a.robot_fault_collision_rate,
            a.static_fault_collision_rate,
            a.passive_collision_rate,
            a.collision_rate,
            a.mean_time_to_goal_s,
            a.p5_min_clearance_m
        ),
        (
            b.goal_rate,
            b.robot_fault_collision_rate,
            b.static_fault_collision_rate,
            b.passive_collision_rate,
            b.collision_rate,
            b.mean_time_to_goal_s,
            b.p5_min_clearance_m
        )
    );
}

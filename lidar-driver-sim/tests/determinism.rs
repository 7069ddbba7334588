//! The world is deterministic from its seed, bit for bit.

use ipc_types::{LaserScan, WheelSpeeds, Zeroable};
use lidar_driver_sim::{Scenario, World};

/// A busy world with every source of randomness switched on.
fn noisy_scenario(seed: u64) -> Scenario {
    let mut scenario = lidar_driver_sim::random_scenario(10, seed);
    scenario.lidar.dropout_probability = 0.01;
    scenario.robot.slip_max_fraction = 0.1;
    scenario.robot.encoder_noise_std_m_s = 0.02;
    scenario
}

/// Every scan's ranges and every step's pose and encoder reading, as bits.
fn record(scenario: &Scenario) -> Vec<u64> {
    let mut world = World::new(scenario).expect("builds");
    let mut scan = LaserScan::zeroed();
    let mut wheels = WheelSpeeds::default();
    let mut bits = Vec::new();
    for step in 0..400 {
        if world.scan_due() {
            world.scan(&mut scan);
            bits.extend(scan.ranges().iter().map(|r| u64::from(r.to_bits())));
        }
        let turn = if step % 100 < 50 { 0.1 } else { -0.1 };
        world.step(0.5 - turn, 0.5 + turn);
        world.write_wheel_state(&mut wheels);
        let pose = world.robot_state().pose;
        bits.extend(
            [
                pose.x_m,
                pose.y_m,
                pose.yaw_rad,
                wheels.left_m_s,
                wheels.right_m_s,
            ]
            .map(f64::to_bits),
        );
    }
    bits
}

#[test]
fn the_same_seed_gives_identical_scans_and_motion() {
    let scenario = noisy_scenario(5);
    let first = record(&scenario);
    assert!(first.len() > 40 * 360);
    assert_eq!(first, record(&scenario));
}

#[test]
fn another_seed_gives_other_noise() {
    let mut other = noisy_scenario(5);
    other.seed = 6;
    assert_ne!(record(&noisy_scenario(5)), record(&other));
}

#[test]
fn a_world_run_on_another_thread_gives_the_same_result() {
    let scenario = noisy_scenario(8);
    let here = record(&scenario);
    let there = std::thread::spawn(move || record(&scenario))
        .join()
        .expect("no panic");
    assert_eq!(here, there);
}

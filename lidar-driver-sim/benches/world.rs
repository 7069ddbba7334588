//! Cost of the simulated world: one scan, one physics step, one simulated
//! second (200 steps and 20 scans, no controller), and a rayon batch.
//!
//! `cargo bench -p lidar-driver-sim --bench world`

use std::hint::black_box;
use std::path::Path;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use ipc_types::{LaserScan, Zeroable};
use lidar_driver_sim::{Scenario, World, random_scenario};
use rayon::prelude::*;

fn example(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}.toml"));
    Scenario::load(&path).expect("the example scenario parses")
}

/// A world a few seconds in, so that the obstacles are spread out.
fn warmed_up(scenario: &Scenario) -> World {
    let mut world = World::new(scenario).expect("valid");
    for _ in 0..1000 {
        world.step(0.3, 0.3);
    }
    world
}

fn scan(c: &mut Criterion) {
    let mut scan = LaserScan::zeroed();
    for (name, scenario) in [
        ("paper-crossing", example("paper-crossing")),
        ("plaza-20", example("plaza-20")),
        ("random-20", random_scenario(20, 1)),
    ] {
        let mut world = warmed_up(&scenario);
        c.bench_function(&format!("scan/{name}"), |b| {
            b.iter(|| {
                world.scan(&mut scan);
                black_box(&scan);
            })
        });
    }
}

fn step(c: &mut Criterion) {
    let mut world = warmed_up(&example("plaza-20"));
    c.bench_function("step/plaza-20", |b| {
        b.iter(|| world.step(black_box(0.3), 0.3))
    });
}

fn simulated_second(c: &mut Criterion) {
    let start = warmed_up(&random_scenario(20, 1));
    let mut scan = LaserScan::zeroed();
    c.bench_function("simulated-second/random-20", |b| {
        // From the same state every time: the robot must not drive away.
        b.iter_batched(
            || start.clone(),
            |mut world| {
                for _ in 0..200 {
                    if world.scan_due() {
                        world.scan(&mut scan);
                    }
                    world.step(0.3, 0.3);
                }
                world
            },
            BatchSize::SmallInput,
        )
    });
}

/// 40 random arenas with 20 obstacles, 10 s each, on every core: divide 400
/// simulated seconds by the time per iteration.
fn batch(c: &mut Criterion) {
    let scenarios: Vec<Scenario> = (0..40).map(|seed| random_scenario(20, seed)).collect();
    let mut group = c.benchmark_group("batch");
    group.sample_size(10);
    group.bench_function("400-simulated-seconds/random-20", |b| {
        b.iter(|| {
            scenarios.par_iter().for_each(|scenario| {
                let mut world = World::new(scenario).expect("valid");
                let mut scan = LaserScan::zeroed();
                for _ in 0..2000 {
                    if world.scan_due() {
                        world.scan(&mut scan);
                    }
                    world.step(0.3, 0.3);
                }
                black_box(world.outcome());
            })
        })
    });
    group.finish();
}

criterion_group!(benches, scan, step, simulated_second, batch);
criterion_main!(benches);

//! Tracker step and whole pipeline step on a crowded synthetic scene, at 360
//! and 2048 beams with 1, 5, 20 and 64 moving obstacles.
//!
//! `cargo bench -p controller --bench pipeline`

#[path = "../tests/support/mod.rs"]
mod support;

use std::hint::black_box;

use controller::geometry::RobotState;
use controller::perception::Tracker;
use controller::pipeline::{ControllerConfig, Pipeline, ScanController};
use controller::robot::RobotParams;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use ipc_types::{LaserScan, TrackedObstacles, VelocityCommand, Zeroable};
use nalgebra::Point2;

/// Scans cycled through per configuration (10 s at 20 Hz).
const SCANS: u64 = 200;

/// A sequence of scans whose time stamps keep increasing as it is cycled.
struct Sequence {
    scans: Vec<(LaserScan, RobotState)>,
    next: usize,
    time_ns: u64,
}

impl Sequence {
    fn new(beams: usize, movers: usize) -> Self {
        let world = support::crowd(beams, movers);
        Self {
            scans: (0..SCANS).map(|k| world.scan(k)).collect(),
            next: 0,
            time_ns: support::START_NS,
        }
    }

    fn next(&mut self) -> (&LaserScan, &RobotState) {
        let index = self.next;
        self.next = (self.next + 1) % self.scans.len();
        self.time_ns += (support::PERIOD_S * 1e9) as u64;
        let (scan, robot) = &mut self.scans[index];
        scan.header.origin_scan_time_ns = self.time_ns;
        (scan, robot)
    }
}

fn bench_pipeline(c: &mut Criterion) {
    let config = ControllerConfig::default();
    let mut tracker_group = c.benchmark_group("tracker_step");
    for beams in [360, 2048] {
        for movers in [1, 5, 20, 64] {
            let mut sequence = Sequence::new(beams, movers);
            let mut tracker = Tracker::new(config.tracking.clone(), RobotParams::default());
            let mut out = Box::new(TrackedObstacles::zeroed());
            tracker_group.bench_function(BenchmarkId::new(format!("{beams}_beams"), movers), |b| {
                b.iter(|| {
                    let (scan, robot) = sequence.next();
                    tracker.step(black_box(scan), robot, &mut out);
                    black_box(out.track_count)
                })
            });
        }
    }
    tracker_group.finish();

    let mut pipeline_group = c.benchmark_group("pipeline_step");
    for beams in [360, 2048] {
        for movers in [1, 5, 20, 64] {
            let mut sequence = Sequence::new(beams, movers);
            let velocity = config
                .velocity(RobotParams::default(), std::path::Path::new("."), "<bench>")
                .expect("the default configuration is valid");
            let mut pipeline =
                Pipeline::new(config.tracking.clone(), velocity, &[Point2::new(6.0, 0.5)]);
            let mut obstacles = Box::new(TrackedObstacles::zeroed());
            let mut command = Box::new(VelocityCommand::zeroed());
            pipeline_group.bench_function(
                BenchmarkId::new(format!("{beams}_beams"), movers),
                |b| {
                    b.iter(|| {
                        let (scan, robot) = sequence.next();
                        pipeline.step(black_box(scan), robot, &mut obstacles, &mut command);
                        black_box(command.v_wmr_m_s)
                    })
                },
            );
        }
    }
    pipeline_group.finish();
}

criterion_group!(benches, bench_pipeline);
criterion_main!(benches);

//! The per-scan pipeline allocates nothing after construction: proved with a
//! counting global allocator over hundreds of scans of a crowded scene, for
//! every estimator and selector.
//!
//! This file holds one test so no other test's allocations are counted.

// Counting allocations means implementing `GlobalAlloc`, whose methods the
// standard library declares `unsafe`; each just forwards to the system
// allocator.
#![allow(unsafe_code)]

mod support;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use controller::pipeline::{ControllerConfig, Pipeline};
use controller::robot::RobotParams;
use controller::tracking::{Estimator, Selector};
use ipc_types::{TrackedObstacles, VelocityCommand, Zeroable};
use nalgebra::Point2;

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every method forwards its arguments unchanged to `System`, which
// upholds the `GlobalAlloc` contract; the counter is a relaxed atomic.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract for `alloc` is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract for `dealloc` is passed on.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract for `realloc` is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_pipeline_allocates_nothing_per_scan_after_warm_up() {
    let world = support::crowd(2048, 20);
    let scans: Vec<_> = (0..300).map(|k| world.scan(k)).collect();
    for (estimator, selector) in [
        (Estimator::Fd, Selector::Paper),
        (Estimator::Kf, Selector::Cpa),
    ] {
        let mut config = ControllerConfig::default();
        config.tracking.estimator = estimator;
        config.tracking.selector = selector;
        let velocity = config
            .velocity(RobotParams::default(), std::path::Path::new("."), "<test>")
            .unwrap();
        let mut pipeline =
            Pipeline::new(config.tracking.clone(), velocity, &[Point2::new(6.0, 0.5)]);
        let mut obstacles = Box::new(TrackedObstacles::zeroed());
        let mut command = Box::new(VelocityCommand::zeroed());

        let (warm_up, measured) = scans.split_at(20);
        for (scan, robot) in warm_up {
            pipeline.step(scan, robot, &mut obstacles, &mut command);
        }
        let mut moving_seen = 0;
        ALLOCATIONS.store(0, Ordering::Relaxed);
        COUNTING.store(true, Ordering::Relaxed);
        for (scan, robot) in measured {
            pipeline.step(scan, robot, &mut obstacles, &mut command);
            moving_seen += obstacles.tracks().iter().filter(|t| t.is_moving()).count();
        }
        COUNTING.store(false, Ordering::Relaxed);
        assert_eq!(
            ALLOCATIONS.load(Ordering::Relaxed),
            0,
            "{estimator:?}/{selector:?} allocated during {} steps",
            measured.len()
        );
        // The scene really exercised the tracker.
        assert!(moving_seen > 1000, "only {moving_seen} moving track-scans");
    }
}

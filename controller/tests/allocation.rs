//! The per-scan pipeline allocates nothing after construction: proved with a
//! counting global allocator (`allocation-counter`) over hundreds of scans of
//! a crowded scene, for every estimator and selector, and with the people
//! settings (static map, leg pairing, lost walkers).

mod support;

use controller::perception::{Estimator, Selector};
use controller::pipeline::{ControllerConfig, Pipeline, ScanController};
use controller::robot::RobotParams;
use ipc_types::{TrackedObstacles, VelocityCommand, Zeroable};
use nalgebra::Point2;

#[test]
fn the_pipeline_allocates_nothing_per_scan_after_warm_up() {
    let one_box = allocation_counter::measure(|| drop(std::hint::black_box(Box::new(1u8))));
    assert_eq!(
        one_box.count_total, 1,
        "the counting allocator is installed"
    );
    let world = support::crowd(2048, 20);
    let scans: Vec<_> = (0..300).map(|k| world.scan(k)).collect();
    // The last: the people settings of BENCHMARKS.md (issue 13): static
    // map, leg pairing, lost walkers taken up again.
    for (estimator, selector, people) in [
        (Estimator::Fd, Selector::Paper, false),
        (Estimator::Kf, Selector::Cpa, false),
        (Estimator::Kf, Selector::Cpa, true),
    ] {
        let mut config = ControllerConfig::default();
        config.tracking.estimator = estimator;
        config.tracking.selector = selector;
        if people {
            config.tracking.static_map = true;
            config.tracking.leg_radius_max_m = 0.15;
            config.tracking.free_start_m = 0.25;
            config.tracking.reacquire_scans = 5;
        }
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
        let counted = allocation_counter::measure(|| {
            for (scan, robot) in measured {
                pipeline.step(scan, robot, &mut obstacles, &mut command);
                moving_seen += obstacles.tracks().iter().filter(|t| t.is_moving()).count();
            }
        });
        assert_eq!(
            counted.count_total,
            0,
            "{estimator:?}/{selector:?}/people {people} allocated during {} steps",
            measured.len()
        );
        // The scene really exercised the tracker.
        assert!(moving_seen > 1000, "only {moving_seen} moving track-scans");
    }
}

#[test]
fn the_filter_mode_and_a_route_replacement_allocate_nothing_after_warm_up() {
    use controller::filter::Motion;
    use controller::perception::Tracker;
    use controller::velocity::VelocityController;

    let world = support::crowd(2048, 20);
    let scans: Vec<_> = (0..200).map(|k| world.scan(k)).collect();
    let config = ControllerConfig::default();
    let robot = RobotParams::default();
    let velocity = config
        .velocity(robot, std::path::Path::new("."), "<test>")
        .unwrap();
    let mut tracker = Tracker::new(config.tracking.clone(), robot);
    let mut controller = VelocityController::new(velocity, &[Point2::new(6.0, 0.5)]);
    controller.reserve_path(ipc_types::MAX_ROUTE_WAYPOINTS);
    let long_route: Vec<Point2<f64>> = (0..ipc_types::MAX_ROUTE_WAYPOINTS)
        .map(|i| Point2::new(i as f64 * 0.1, 0.5))
        .collect();
    let mut obstacles = Box::new(TrackedObstacles::zeroed());
    let mut command = Box::new(VelocityCommand::zeroed());
    let request = Some(Motion {
        v_m_s: 0.7,
        omega_rad_s: 0.1,
    });

    let (warm_up, measured) = scans.split_at(20);
    for (scan, state) in warm_up {
        tracker.step(scan, state, &mut obstacles);
        controller.filter_step(&obstacles, state, request, &mut command);
        controller.step(&obstacles, state, &mut command);
    }
    let counted = allocation_counter::measure(|| {
        for (k, (scan, state)) in measured.iter().enumerate() {
            tracker.step(scan, state, &mut obstacles);
            if k % 10 == 0 {
                controller.set_path(&long_route[..(k % ipc_types::MAX_ROUTE_WAYPOINTS).max(1)]);
            }
            controller.filter_step(&obstacles, state, request, &mut command);
            controller.step(&obstacles, state, &mut command);
        }
    });
    assert_eq!(
        counted.count_total,
        0,
        "allocated during {} steps",
        measured.len()
    );
}

//! The four stages of the service set, one process each.

pub mod actuator;
pub mod fuzzy_controller;
pub mod input_driven;
pub mod lidar;
pub mod tracker;

use std::path::{Path, PathBuf};

use controller::geometry::Pose2;
use controller::pipeline::ControllerConfig;
use controller::robot::RobotParams;
use lidar_driver_sim::Scenario;
use nalgebra::Point2;

use crate::config::{Service, ServiceConfig};
use crate::stage::{Ports, StageError};

/// The topics `service` declares under `config`: the one list the wiring
/// check and the launcher read.
pub fn ports(service: Service, config: &ServiceConfig) -> Ports {
    match service {
        Service::Lidar => lidar::ports(config),
        Service::Tracker => tracker::ports(),
        Service::FuzzyController => fuzzy_controller::ports(config),
        Service::Actuator => actuator::ports(config),
    }
}

/// Where odometry starts: the sim robot's start pose (so odometry and the
/// world agree, as on a robot localised at its start), else the origin.
pub fn start_pose(config: &ServiceConfig) -> Result<Pose2, StageError> {
    Ok(if config.simulated_world() {
        Scenario::load(&config.lidar.scenario)?.robot.start_pose()
    } else {
        Pose2::default()
    })
}

/// The robot the set drives: the sim scenario's, or the configured one.
pub fn robot_params(config: &ServiceConfig) -> Result<RobotParams, StageError> {
    Ok(if config.simulated_world() {
        Scenario::load(&config.lidar.scenario)?.robot.params()
    } else {
        config.robot
    })
}

/// The controller settings and route of a run, resolved one way for every
/// process that needs them (tracker and fuzzy controller alike).
pub struct ControllerPlan {
    /// Tracking, speed law, supervisor and planner settings.
    pub config: ControllerConfig,
    /// The route, m; the last waypoint is the goal.
    pub waypoints: Vec<Point2<f64>>,
    /// The folder relative paths in `config` (a rule base) start from.
    pub base_dir: PathBuf,
}

/// The plan of a run: a simulated world's scenario gives its `[controller]`
/// and route, as lockstep runs it; otherwise `dodger.toml`'s `[controller]`
/// and `path`.
pub fn controller_plan(config: &ServiceConfig) -> Result<ControllerPlan, StageError> {
    Ok(if config.simulated_world() {
        let scenario = Scenario::load(&config.lidar.scenario)?;
        ControllerPlan {
            config: scenario.controller.clone(),
            waypoints: scenario.waypoints(),
            base_dir: config
                .lidar
                .scenario
                .parent()
                .unwrap_or(Path::new("."))
                .to_path_buf(),
        }
    } else {
        ControllerPlan {
            config: config.controller.clone(),
            waypoints: config
                .path
                .iter()
                .map(|p| Point2::new(p[0], p[1]))
                .collect(),
            base_dir: PathBuf::from("."),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{BackendKind, DriverKind};
    use runtime::ipc::{Bus, OpenedPort};

    /// The default set on the repository's paper scenario.
    fn config() -> ServiceConfig {
        let mut config = ServiceConfig::default();
        config.lidar.scenario =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-crossing.toml");
        config
    }

    /// Topics as (subscribed, published), sorted, without repeats.
    type Topics = (Vec<String>, Vec<String>);

    /// The ports a stage opened on `bus`.
    fn opened(bus: &Bus) -> Topics {
        let (mut subscribes, mut publishes) = (Vec::new(), Vec::new());
        for port in bus.opened() {
            match port {
                OpenedPort::Subscriber(t) => subscribes.push(t),
                OpenedPort::Publisher(t) => publishes.push(t),
            }
        }
        sorted(subscribes, publishes)
    }

    /// The ports `ports` declares.
    fn declared(ports: Ports) -> Topics {
        let owned = |list: Vec<&str>| list.into_iter().map(String::from).collect();
        sorted(owned(ports.subscribes), owned(ports.publishes))
    }

    fn sorted(mut subscribes: Vec<String>, mut publishes: Vec<String>) -> Topics {
        for list in [&mut subscribes, &mut publishes] {
            list.sort_unstable();
            list.dedup();
        }
        (subscribes, publishes)
    }

    fn bus(name: &str) -> Bus {
        Bus::open(&format!("unit-ports-{name}-{}", std::process::id()), "test").unwrap()
    }

    #[test]
    fn each_stage_opens_exactly_the_ports_it_declares() {
        let config = config();
        let now = runtime::clock::monotonic_ns();
        let b = bus("tracker");
        let _tracker =
            input_driven::InputStage::new(tracker::logic(&config).unwrap(), &b, &config, now)
                .unwrap();
        assert_eq!(opened(&b), declared(ports(Service::Tracker, &config)));
        let b = bus("controller");
        let _controller = input_driven::InputStage::new(
            fuzzy_controller::logic(&config).unwrap(),
            &b,
            &config,
            now,
        )
        .unwrap();
        assert_eq!(
            opened(&b),
            declared(ports(Service::FuzzyController, &config))
        );
        for backend in [BackendKind::Sim, BackendKind::None] {
            let mut config = config.clone();
            config.actuator.backend = backend;
            let b = bus(&format!("actuator-{backend:?}"));
            let _actuator = actuator::ActuatorStage::new(&config, &b).unwrap();
            assert_eq!(
                opened(&b),
                declared(ports(Service::Actuator, &config)),
                "{backend:?}"
            );
        }
        assert_eq!(config.lidar.driver, DriverKind::Sim);
        let b = bus("lidar");
        let _lidar = lidar::LidarStage::new(&config, &b).unwrap();
        assert_eq!(opened(&b), declared(ports(Service::Lidar, &config)));
        // The bridge's bus side (its ROS side is no port of the bus).
        let b = bus("bridge");
        let _bridge = crate::bridge::BusSide::open(&b).unwrap();
        assert_eq!(opened(&b), declared(crate::bridge::ports()));
    }
}

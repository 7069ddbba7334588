//! The four stages of the service set, one process each.

pub mod actuator;
pub mod fuzzy_controller;
pub mod input_driven;
pub mod lidar;
pub mod tracker;

use crate::config::{Service, ServiceConfig};
use crate::stage::Ports;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{BackendKind, DriverKind};
    use crate::plan::RunPlan;
    use runtime::ipc::{Bus, OpenedPort};
    use std::path::Path;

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
        let plan = RunPlan::resolve(config.clone()).unwrap();
        let now = runtime::clock::monotonic_ns();
        let b = bus("tracker");
        let _tracker =
            input_driven::InputStage::new(tracker::logic(&plan), &b, &config, now).unwrap();
        assert_eq!(opened(&b), declared(ports(Service::Tracker, &config)));
        let b = bus("controller");
        let _controller = input_driven::InputStage::new(
            fuzzy_controller::logic(&plan).unwrap(),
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
            let plan = RunPlan::resolve(config.clone()).unwrap();
            let _actuator = actuator::ActuatorStage::new(&plan, &b).unwrap();
            assert_eq!(
                opened(&b),
                declared(ports(Service::Actuator, &config)),
                "{backend:?}"
            );
        }
        assert_eq!(config.lidar.driver, DriverKind::Sim);
        let b = bus("lidar");
        let _lidar = lidar::LidarStage::new(&plan, &b).unwrap();
        assert_eq!(opened(&b), declared(ports(Service::Lidar, &config)));
        // The bridge's bus side (its ROS side is no port of the bus).
        let b = bus("bridge");
        let _bridge = crate::bridge::BusSide::open(&b).unwrap();
        assert_eq!(opened(&b), declared(crate::bridge::ports()));
    }
}

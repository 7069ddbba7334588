//! The services of the set, the topics each subscribes to and publishes
//! under a configuration, and the wiring check over them.

use std::collections::BTreeMap;

use controller::config::InvalidValue;
use ipc_types::topic;

use super::{BackendKind, DriverKind, ServiceConfig};

/// A service of the set, and what it subscribes to and publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Service {
    /// Lidar acquisition.
    Lidar,
    /// Obstacle tracking.
    Tracker,
    /// Fuzzy velocity control.
    FuzzyController,
    /// Wheel actuation.
    Actuator,
}

impl Service {
    /// The four stages, in pipeline order.
    pub const ALL: [Service; 4] = [
        Service::Lidar,
        Service::Tracker,
        Service::FuzzyController,
        Service::Actuator,
    ];

    /// The process name (`dodger service <name>`).
    pub fn name(self) -> &'static str {
        match self {
            Service::Lidar => "lidar",
            Service::Tracker => "tracker",
            Service::FuzzyController => "fuzzy-controller",
            Service::Actuator => "actuator",
        }
    }

    /// The service a process name stands for.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The id its timing messages carry.
    pub fn id(self) -> ipc_types::ServiceId {
        match self {
            Service::Lidar => ipc_types::ServiceId::Lidar,
            Service::Tracker => ipc_types::ServiceId::Tracker,
            Service::FuzzyController => ipc_types::ServiceId::FuzzyController,
            Service::Actuator => ipc_types::ServiceId::Actuator,
        }
    }

    /// The topics it subscribes to under `config`: what its stage declares
    /// ([`crate::stages::ports`]).
    pub fn subscribes(self, config: &ServiceConfig) -> Vec<&'static str> {
        crate::stages::ports(self, config).subscribes
    }

    /// The topics it publishes under `config`: what its stage declares.
    pub fn publishes(self, config: &ServiceConfig) -> Vec<&'static str> {
        crate::stages::ports(self, config).publishes
    }
}

impl ServiceConfig {
    /// Topics published from outside the set, by the device emulators that
    /// host or bridge the simulated world: with a hardware lidar driver and
    /// the sim wheels, `dodger emulate lidar` publishes the wheel state the
    /// sim backend reads; with the sim driver and a hardware wheel backend,
    /// `dodger emulate wheels` publishes the wheel commands the sim driver
    /// reads.
    pub fn external_topics(&self) -> Vec<&'static str> {
        let mut topics = Vec::new();
        if self.lidar.driver.is_hardware() && self.actuator.backend == BackendKind::Sim {
            topics.push(topic::SIM_WHEEL_STATE);
        }
        if self.lidar.driver == DriverKind::Sim && self.actuator.backend.is_hardware() {
            topics.push(topic::SIM_WHEEL_CMD);
        }
        if self.bridge.enabled {
            // The bridge, a companion process like the monitor.
            topics.extend(crate::bridge::ports().publishes);
        }
        topics
    }

    /// Every topic a service subscribes to has a publisher in the set (or
    /// outside it, [`Self::external_topics`]), and no topic has two.
    pub fn check_wiring(&self) -> Result<(), InvalidValue> {
        let mut publishers: BTreeMap<&str, Service> = BTreeMap::new();
        for service in Service::ALL {
            for t in service.publishes(self) {
                if let Some(other) = publishers.insert(t, service) {
                    return Err(InvalidValue::new(
                        "",
                        "actuator.backend",
                        format!("{:?}", self.actuator.backend),
                        format!(
                            "a set where one service publishes `{t}` (now {} and {})",
                            other.name(),
                            service.name()
                        ),
                    ));
                }
            }
        }
        for service in Service::ALL {
            for t in service.subscribes(self) {
                if !publishers.contains_key(t) && !self.external_topics().contains(&t) {
                    return Err(InvalidValue::new(
                        "",
                        "lidar.driver",
                        format!(
                            "{:?} with actuator.backend {:?}",
                            self.lidar.driver, self.actuator.backend
                        ),
                        format!(
                            "a set where some service publishes `{t}`, which {} reads",
                            service.name()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::topic;
    use crate::config::DriverKind;
    use crate::config::layers::build_from as build;

    #[test]
    fn a_sim_driver_without_the_sim_backend_fails_the_wiring_check() {
        let err = build(Some("[actuator]\nbackend = \"none\"\n"), &[], &[]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("publishes `sim/wheel_cmd`, which lidar reads"),
            "{text}"
        );
    }

    #[test]
    fn two_publishers_of_odometry_fail_the_wiring_check() {
        let err = build(
            Some("[lidar]\ndriver = \"replay\"\nlog = \"x.bag\"\n"),
            &[],
            &[],
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("one service publishes `odom`"),
            "{err}"
        );
    }

    #[test]
    fn a_roboclaw_in_the_simulated_world_is_wired_through_the_emulator() {
        let config = build(
            None,
            &[],
            &[
                "actuator.backend=\"roboclaw\"",
                "actuator.port=\"/tmp/roboclaw\"",
            ],
        )
        .unwrap();
        assert_eq!(config.external_topics(), vec![topic::SIM_WHEEL_CMD]);
    }

    #[test]
    fn the_ros2_driver_takes_the_ros2_backend_and_refuses_the_sim_wheels() {
        let ros2 = ["lidar.driver=\"ros2\"", "actuator.backend=\"ros2\""];
        let config = build(None, &[], &ros2).unwrap();
        assert!(config.check_wiring().is_ok());
        assert!(!config.simulated_world());
        // The sim backend's odometry beside the driver's: two publishers.
        let err = build(None, &[], &["lidar.driver=\"ros2\""]).unwrap_err();
        assert!(err.to_string().contains("`odom`"), "{err}");
    }

    #[test]
    fn the_defaults_are_a_valid_wired_sim_set() {
        let config = build(None, &[], &[]).unwrap();
        assert_eq!(config.lidar.driver, DriverKind::Sim);
        assert!(config.check_wiring().is_ok());
    }
}

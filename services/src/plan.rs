//! The run plan: the set's configuration and, on the simulated world, its
//! scenario, resolved once by the launcher (layers, environment, flags, the
//! scenario file and its recorded scenes) and handed to every process as
//! one JSON file (`dodger-service NAME --plan F`), so that every process
//! runs on the same values and none parses TOML again. A process started
//! with `--config F` (a systemd unit) resolves the same plan itself.

use std::path::{Path, PathBuf};

use controller::config::{ConfigError, InvalidValue};
use controller::geometry::Pose2;
use controller::pipeline::ControllerConfig;
use controller::robot::RobotParams;
use lidar_driver_sim::Scenario;
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::config::ServiceConfig;

/// What every process of a run works from.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunPlan {
    /// The set's configuration, layers merged and validated.
    pub config: ServiceConfig,
    /// The simulated world's scenario (`lidar.scenario`), when the set
    /// drives one ([`ServiceConfig::simulated_world`]).
    pub scenario: Option<Scenario>,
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

impl RunPlan {
    /// The plan of `config`: its scenario read when it drives the simulated
    /// world, its path made absolute so that the plan means the same from
    /// any working folder.
    pub fn resolve(mut config: ServiceConfig) -> Result<Self, ConfigError> {
        let scenario = if config.simulated_world() {
            if let Ok(absolute) = std::path::absolute(&config.lidar.scenario) {
                config.lidar.scenario = absolute;
            }
            Some(Scenario::load(&config.lidar.scenario)?)
        } else {
            None
        };
        Ok(Self { config, scenario })
    }

    /// Writes the plan to `path` as JSON.
    pub fn write(&self, path: &Path) -> Result<(), std::io::Error> {
        let text = serde_json::to_string(self).map_err(std::io::Error::other)?;
        std::fs::write(path, text)
    }

    /// Reads a plan [`RunPlan::write`] wrote: the configuration validated
    /// again, the scenario's recorded scenes read from their files.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            file: file.clone(),
            source,
        })?;
        let mut plan: RunPlan = serde_json::from_str(&text).map_err(|e| ConfigError::Parse {
            file: file.clone(),
            key: ".".to_string(),
            message: e.to_string(),
        })?;
        plan.config
            .validate()
            .map_err(|invalid| ConfigError::invalid(file.clone(), invalid))?;
        match (&mut plan.scenario, plan.config.simulated_world()) {
            (Some(scenario), true) => {
                let dir = plan
                    .config
                    .lidar
                    .scenario
                    .parent()
                    .unwrap_or(Path::new("."));
                let label = plan.config.lidar.scenario.display().to_string();
                scenario.read_recorded(dir, &label)?;
            }
            (None, false) => {}
            (held, _) => {
                let state = if held.is_some() {
                    "holds one"
                } else {
                    "holds none"
                };
                return Err(ConfigError::invalid(
                    file,
                    InvalidValue::new(
                        "",
                        "scenario",
                        state,
                        "a scenario exactly when the set drives the simulated world",
                    ),
                ));
            }
        }
        Ok(plan)
    }

    /// Where odometry starts: the sim robot's start pose (so odometry and
    /// the world agree, as on a robot localised at its start), else the
    /// origin.
    pub fn start_pose(&self) -> Pose2 {
        self.scenario
            .as_ref()
            .map_or_else(Pose2::default, |s| s.robot.start_pose())
    }

    /// The robot the set drives: the sim scenario's, or the configured one.
    pub fn robot_params(&self) -> RobotParams {
        self.scenario
            .as_ref()
            .map_or(self.config.robot, |s| s.robot.params())
    }

    /// The controller settings and route: a simulated world's scenario
    /// gives its `[controller]` and route, as lockstep runs it; otherwise
    /// `dodger.toml`'s `[controller]` and `path`.
    pub fn controller_plan(&self) -> ControllerPlan {
        match &self.scenario {
            Some(scenario) => ControllerPlan {
                config: scenario.controller.clone(),
                waypoints: scenario.waypoints(),
                base_dir: self
                    .config
                    .lidar
                    .scenario
                    .parent()
                    .unwrap_or(Path::new("."))
                    .to_path_buf(),
            },
            None => ControllerPlan {
                config: self.config.controller.clone(),
                waypoints: self
                    .config
                    .path
                    .iter()
                    .map(|p| Point2::new(p[0], p[1]))
                    .collect(),
                base_dir: PathBuf::from("."),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::DriverKind;

    fn scenarios() -> Vec<PathBuf> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        files
    }

    #[test]
    fn every_scenario_goes_through_the_plan_file_unchanged() {
        let dir = tempfile::tempdir().unwrap();
        let files = scenarios();
        assert!(files.len() >= 5, "{files:?}");
        for file in files {
            let mut config = ServiceConfig::default();
            config.lidar.scenario = file.clone();
            let plan = RunPlan::resolve(config).unwrap();
            let path = dir.path().join("plan.json");
            plan.write(&path).unwrap();
            let read = RunPlan::read(&path).unwrap();
            let json = |p: &RunPlan| serde_json::to_string(p).unwrap();
            assert_eq!(json(&read), json(&plan), "{}", file.display());
            let (a, b) = (read.scenario.unwrap(), plan.scenario.as_ref().unwrap());
            // The recorded people are read again from their files.
            assert_eq!(a.recorded_people.len(), b.recorded_people.len());
            assert_eq!(a.waypoints(), b.waypoints());
        }
    }

    #[test]
    fn a_hardware_set_has_no_scenario_and_its_own_robot_and_route() {
        let mut config = ServiceConfig::default();
        config.lidar.driver = DriverKind::Replay;
        config.actuator.backend = crate::config::BackendKind::None;
        config.path = vec![[1.0, 2.0], [3.0, 4.0]];
        let plan = RunPlan::resolve(config.clone()).unwrap();
        assert!(plan.scenario.is_none());
        assert_eq!(plan.robot_params(), config.robot);
        assert_eq!(plan.start_pose(), Pose2::default());
        let route = plan.controller_plan().waypoints;
        assert_eq!(route, [Point2::new(1.0, 2.0), Point2::new(3.0, 4.0)]);
    }

    #[test]
    fn a_broken_or_inconsistent_plan_file_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plan.json");
        std::fs::write(&path, "{\"config\": ").unwrap();
        let error = RunPlan::read(&path).unwrap_err().to_string();
        assert!(error.contains("plan.json"), "{error}");
        // A sim set whose plan lost its scenario.
        let mut config = ServiceConfig::default();
        config.lidar.scenario = scenarios()[0].clone();
        let mut plan = RunPlan::resolve(config).unwrap();
        plan.scenario = None;
        plan.write(&path).unwrap();
        let error = RunPlan::read(&path).unwrap_err().to_string();
        assert!(
            error.contains("plan.json") && error.contains("scenario"),
            "{error}"
        );
        assert!(RunPlan::read(&dir.path().join("none.json")).is_err());
    }
}

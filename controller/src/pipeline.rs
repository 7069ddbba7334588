//! The whole per-scan algorithm in one call, as the lockstep simulation runs
//! it, and the controller configuration every stage is built from.
//!
//! `(scan, robot state at scan time) -> (tracks, major obstacle, controller
//! inputs, memberships, wheel command)`. The service set runs the same two
//! stages, [`Tracker`] and [`VelocityController`], in separate processes;
//! here they are chained directly. Every buffer is allocated in
//! [`Pipeline::new`]; [`Pipeline::step`] allocates nothing.

use std::path::Path;

use ipc_types::{LaserScan, TrackedObstacles, VelocityCommand};
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, InvalidValue};
use crate::geometry::RobotState;
use crate::perception::{Tracker, TrackingConfig};
use crate::planning::crossing::CrossingConfig;
use crate::planning::steering::SteeringConfig;
use crate::robot::RobotParams;
use crate::safety::SupervisorConfig;
use crate::velocity::{FuzzyConfig, VelocityConfig, VelocityController};

/// The controller's parameters (ALGORITHM.md): the `[controller]` table of a
/// scenario or of `dodger.toml`. Every key is optional; the defaults are
/// ALGORITHM.md's.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Obstacle tracking (ALGORITHM.md section 1).
    pub tracking: TrackingConfig,
    /// The fuzzy velocity controller (section 2).
    pub fuzzy: FuzzyConfig,
    /// Steering (section 3).
    pub steering: SteeringConfig,
    /// The safety supervisor (section 2b).
    pub supervisor: SupervisorConfig,
    /// The crossing check (beyond ALGORITHM.md; see [`crate::planning::crossing`]).
    pub crossing: CrossingConfig,
    /// Follow the route, or limit an outside planner's velocity (the
    /// service set only; see [`crate::filter`]).
    pub mode: crate::filter::ControllerMode,
    /// The filter mode's settings.
    pub filter: crate::filter::FilterConfig,
}

impl ControllerConfig {
    /// Checks every section; `prefix` is the keys' dotted path (e.g. `controller.`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        self.tracking.validate(&format!("{prefix}tracking."))?;
        self.fuzzy.validate(&format!("{prefix}fuzzy."))?;
        self.steering.validate(&format!("{prefix}steering."))?;
        self.supervisor.validate(&format!("{prefix}supervisor."))?;
        self.crossing.validate(&format!("{prefix}crossing."))?;
        self.filter.validate(&format!("{prefix}filter."))
    }

    /// The velocity stage's configuration: loads the rule base, with a
    /// relative `fuzzy.rules` path taken from `base_dir`.
    pub fn velocity(
        &self,
        robot: RobotParams,
        base_dir: &Path,
        file_label: &str,
    ) -> Result<VelocityConfig, ConfigError> {
        Ok(VelocityConfig {
            engine: self.fuzzy.engine(base_dir, file_label)?,
            speed_scale: self.fuzzy.speed_scale,
            steering: self.steering.clone(),
            supervisor: self.supervisor.clone(),
            crossing: self.crossing.clone(),
            robot,
        })
    }
}

/// Anything that turns a scan and the robot's state into a wheel command:
/// the fuzzy [`Pipeline`] and the baselines of [`crate::baseline`], so the
/// simulation can run any of them.
pub trait ScanController {
    /// One scan; fills `obstacles` (what was perceived) and `command` (all
    /// fields but `header.seq` and `header.publish_time_ns`). `robot` is the
    /// robot state at the scan's time.
    fn step(
        &mut self,
        scan: &LaserScan,
        robot: &RobotState,
        obstacles: &mut TrackedObstacles,
        command: &mut VelocityCommand,
    );
}

impl ScanController for Pipeline {
    fn step(
        &mut self,
        scan: &LaserScan,
        robot: &RobotState,
        obstacles: &mut TrackedObstacles,
        command: &mut VelocityCommand,
    ) {
        self.tracker.step(scan, robot, obstacles);
        self.controller.step(obstacles, robot, command);
    }
}

/// Tracker and velocity controller chained, for one process.
#[derive(Debug)]
pub struct Pipeline {
    tracker: Tracker,
    controller: VelocityController,
}

impl Pipeline {
    /// A pipeline following `waypoints` (odometry frame, m).
    pub fn new(
        tracking: TrackingConfig,
        velocity: VelocityConfig,
        waypoints: &[Point2<f64>],
    ) -> Self {
        Self {
            tracker: Tracker::new(tracking, velocity.robot),
            controller: VelocityController::new(velocity, waypoints),
        }
    }

    /// The tracking stage.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The velocity stage.
    pub fn controller(&self) -> &VelocityController {
        &self.controller
    }
}

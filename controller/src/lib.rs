//! The algorithms of dodger (ALGORITHM.md), pure and deterministic, with no IPC.
//!
//! - [`perception`]: scan to tracks, the major obstacle and the controller
//!   inputs (ALGORITHM.md section 1), and the free space for steering;
//! - [`fuzzy`]: a general Sugeno engine whose default rule base is the
//!   paper's (section 2);
//! - [`safety`]: the supervisor's stopping-distance speed cap (section 2b);
//! - [`planning`]: the crossing planner, lane memory, detours round lane
//!   ends (beyond ALGORITHM.md), the local target and Eq. 1 (section 3);
//! - [`velocity`]: the fuzzy velocity controller stage built from those;
//! - [`pipeline`]: both stages in one call, and [`pipeline::ControllerConfig`],
//!   the configuration every stage is built from;
//! - [`baseline`]: constant speed and speed zones, for comparison;
//! - the models every part shares: [`geometry`] (poses and states),
//!   [`robot`] (its size and limits), [`drive`] (the differential drive's
//!   forward model every look-ahead uses), [`odometry`] (dead reckoning from
//!   wheel speeds), [`scan_points`] (the scan's points near the robot, which
//!   no motion may reach).
//!
//! Messages in and out are the fixed-size structs of `ipc-types`, so the
//! services write them straight into shared memory. Every stage allocates in
//! `new` and never in `step`.
//!
//! ```
//! use controller::fuzzy::FuzzyEngine;
//! use controller::pipeline::{ControllerConfig, Pipeline, ScanController};
//! use controller::robot::RobotParams;
//! use controller::geometry::RobotState;
//! use ipc_types::{LaserScan, TrackedObstacles, VelocityCommand, Zeroable};
//! use nalgebra::Point2;
//!
//! let config = ControllerConfig::default();
//! let velocity = config
//!     .velocity(RobotParams::default(), std::path::Path::new("."), "<doc>")
//!     .unwrap();
//! let mut pipeline = Pipeline::new(config.tracking.clone(), velocity, &[Point2::new(5.0, 0.0)]);
//!
//! // An empty 360-degree scan: nothing in sight, so the robot drives fast.
//! let mut scan = LaserScan::zeroed();
//! scan.angle_min_rad = -std::f32::consts::PI;
//! scan.angle_increment_rad = std::f32::consts::TAU / 360.0;
//! scan.range_min_m = 0.05;
//! scan.range_max_m = 8.0;
//! scan.set_ranges(&[f32::INFINITY; 360]);
//! let mut obstacles = TrackedObstacles::zeroed();
//! let mut command = VelocityCommand::zeroed();
//! pipeline.step(&scan, &RobotState::default(), &mut obstacles, &mut command);
//! assert_eq!(command.fuzzy_output, 7.0);
//! assert!((command.v_wmr_m_s - 0.7).abs() < 1e-12);
//! ```

pub mod baseline;
pub mod config;
pub mod drive;
pub mod filter;
pub mod fuzzy;
pub mod geometry;
pub mod odometry;
pub mod perception;
pub mod pipeline;
pub mod planning;
pub mod robot;
pub mod safety;
pub mod scan_points;
#[cfg(test)]
mod test_support;
pub mod velocity;

//! Topic names. A service's full iceoryx2 name is `<prefix>/<topic>`; the
//! prefix ([`DEFAULT_PREFIX`] unless configured) keeps test runs and a running
//! robot apart. Each data topic has an event service of the same name that
//! wakes its subscribers.

/// The prefix of every service name unless configured otherwise.
pub const DEFAULT_PREFIX: &str = "dodger";

/// [`crate::LaserScan`], published by the lidar process.
pub const SCAN: &str = "scan";
/// [`crate::Odometry`], published by the actuator (or a replay driver).
pub const ODOM: &str = "odom";
/// [`crate::TrackedObstacles`], published by the tracker.
pub const OBSTACLES: &str = "obstacles";
/// [`crate::VelocityCommand`], published by the fuzzy controller.
pub const CMD: &str = "cmd";
/// [`crate::PlannerRequest`], published by the `ros2` lidar driver in
/// filter mode, read by the fuzzy controller.
pub const CMD_IN: &str = "cmd_in";
/// [`crate::RouteUpdate`], published by the bridge when a route or goal
/// comes in over ROS 2, read by the fuzzy controller (route mode).
pub const ROUTE: &str = "route";
/// [`crate::ActuatorState`], published by the actuator.
pub const ACTUATOR: &str = "actuator";
/// [`crate::StageTiming`], published by every service once per cycle.
pub const TIMING: &str = "timing";
/// [`crate::WheelSpeeds`] the actuator's sim backend sends to the simulated world.
pub const SIM_WHEEL_CMD: &str = "sim/wheel_cmd";
/// [`crate::WheelSpeeds`] the simulated world reports as measured (encoders).
pub const SIM_WHEEL_STATE: &str = "sim/wheel_state";

/// [`crate::WheelSpeeds`] the simulated motors actually run at (the
/// actuator's command, or zero once the motors' own watchdog fired).
pub const SIM_MOTOR: &str = "sim/motor";
/// [`crate::SimStatus`], published by the simulated world.
pub const SIM_STATUS: &str = "sim/status";

/// The topics a user inspects, in pipeline order.
pub const USER_TOPICS: [&str; 5] = [SCAN, ODOM, OBSTACLES, CMD, ACTUATOR];

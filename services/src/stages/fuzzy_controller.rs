//! The `fuzzy-controller` process: an [`InputDriven`] stage woken by each
//! obstacle list. It takes the odometry at the list's scan time and runs
//! [`VelocityController::step`] into the command; an obstacle list overdue,
//! or odometry older than `odometry_timeout_ms`, makes it command zero
//! speed.
//!
//! In filter mode (`controller.mode = "filter"`) it also reads the outside
//! planner's requests (`cmd_in`, which the `ros2` lidar driver forwards
//! from its ROS topic), keeps the newest, and passes it on limited
//! ([`VelocityController::filter_step`]); a request older than
//! `controller.filter.input_timeout_ms` is a stop.
//!
//! In route mode with the bridge on (`[bridge] enabled = true`) it reads
//! `route` too: a new route (from a `nav_msgs/Path` or a goal pose)
//! replaces the one followed, before the next step, into buffers sized at
//! start ([`ipc_types::MAX_ROUTE_WAYPOINTS`]), so nothing is allocated in
//! the loop.

use controller::filter::{ControllerMode, Motion, fresh_request};
use controller::velocity::VelocityController;
use ipc_types::{
    CommandStatus, MAX_ROUTE_WAYPOINTS, Odometry, PlannerRequest, RouteUpdate, TrackedObstacles,
    VelocityCommand, topic,
};
use nalgebra::Point2;

use runtime::clock::{monotonic_ns, s_to_ns};
use runtime::ipc::{Bus, TopicSubscriber};

use super::input_driven::{self, InputDriven};
use super::{controller_plan, robot_params};
use crate::LogDrops;
use crate::config::{Service, ServiceConfig};
use crate::odometry_history::OdometryHistory;
use crate::stage::StageError;

/// Scan period the deadline is measured in, s (the tracker publishes once per scan).
const SCAN_PERIOD_S: f64 = 0.05;

/// Runs the fuzzy controller until SIGINT or SIGTERM.
pub fn run(config: &ServiceConfig, log_drops: LogDrops) -> Result<(), StageError> {
    let robot = robot_params(config)?;
    let plan = controller_plan(config)?;
    let velocity = plan
        .config
        .velocity(robot, &plan.base_dir, "[controller]")?;
    let filter_mode = plan.config.mode == ControllerMode::Filter;
    let mut controller = VelocityController::new(velocity, &plan.waypoints);
    let routes = (config.bridge.enabled && !filter_mode).then(|| {
        controller.reserve_path(MAX_ROUTE_WAYPOINTS);
        Routes {
            updates: None,
            points: Vec::with_capacity(MAX_ROUTE_WAYPOINTS),
            refused: 0,
        }
    });
    let stage = ControllerStage {
        controller,
        history: OdometryHistory::default(),
        odometry_gap_ns: s_to_ns(config.timing.odometry_timeout_ms * 1e-3),
        routes,
        filter: filter_mode.then(|| Filter {
            requests: None,
            newest: None,
            timeout_ns: plan.config.filter.input_timeout_ns(),
        }),
    };
    input_driven::run(stage, config, log_drops)
}

/// The fuzzy-controller process's step: obstacle lists in, commands out.
struct ControllerStage {
    controller: VelocityController,
    history: OdometryHistory,
    odometry_gap_ns: u64,
    /// Routes from the bridge, in route mode with the bridge on.
    routes: Option<Routes>,
    /// The outside planner's requests, in filter mode.
    filter: Option<Filter>,
}

/// Route mode's further input: routes that replace the one followed.
struct Routes {
    updates: Option<TopicSubscriber<RouteUpdate>>,
    /// The newest route's waypoints, sized for the largest at start.
    points: Vec<Point2<f64>>,
    refused: u64,
}

impl Routes {
    /// The newest route received since the last cycle, if any and usable.
    fn newest(&mut self) -> Option<&[Point2<f64>]> {
        let sample = match self.updates.as_mut()?.latest() {
            Ok(sample) => sample?,
            Err(e) => {
                tracing::warn!("routes: {e}");
                return None;
            }
        };
        if load_route(sample.message(), &mut self.points) {
            Some(&self.points)
        } else {
            self.refused += 1;
            tracing::warn!(
                refused = self.refused,
                "a route with no waypoint or a non-finite one: ignored"
            );
            None
        }
    }
}

/// Copies the waypoints of `update` into `points` (its capacity is kept);
/// false, leaving `points` empty, for a route with no waypoint or a
/// waypoint that is not finite.
fn load_route(update: &RouteUpdate, points: &mut Vec<Point2<f64>>) -> bool {
    points.clear();
    let waypoints = update.waypoints();
    if waypoints.is_empty() || waypoints.iter().flatten().any(|v| !v.is_finite()) {
        return false;
    }
    points.extend(waypoints.iter().map(|&[x, y]| Point2::new(x, y)));
    true
}

/// Filter mode's input: the newest request and when it arrived.
struct Filter {
    requests: Option<TopicSubscriber<PlannerRequest>>,
    newest: Option<(Motion, u64)>,
    timeout_ns: u64,
}

impl Filter {
    /// Takes the requests received since the last cycle; the newest one if
    /// it is fresh at `now_ns`.
    fn request(&mut self, now_ns: u64) -> Option<Motion> {
        if let Some(requests) = &mut self.requests {
            match requests.latest() {
                Ok(Some(sample)) => {
                    let r = sample.message();
                    let motion = Motion {
                        v_m_s: r.v_m_s,
                        omega_rad_s: r.omega_rad_s,
                    };
                    self.newest = Some((motion, r.received_ns));
                }
                Ok(None) => {}
                // The newest request is kept; it goes stale if this lasts.
                Err(e) => tracing::warn!("planner requests: {e}"),
            }
        }
        fresh_request(self.newest, now_ns, self.timeout_ns)
    }
}

impl InputDriven for ControllerStage {
    type Input = TrackedObstacles;
    type Output = VelocityCommand;
    const SERVICE: Service = Service::FuzzyController;
    const INPUT_TOPIC: &'static str = topic::OBSTACLES;
    const OUTPUT_TOPIC: &'static str = topic::CMD;

    fn push_odometry(&mut self, sample: &Odometry) {
        self.history.push(sample);
    }

    fn on_input(&mut self, list: &TrackedObstacles, out: &mut VelocityCommand) -> u64 {
        if let Some(route) = self.routes.as_mut().and_then(Routes::newest) {
            self.controller.set_path(route);
            tracing::info!(waypoints = route.len(), "route replaced");
        }
        // The robot at the scan's time: the list's geometry is tied to it,
        // and it keeps replayed data (whose clock may run ahead of this
        // one) consistent.
        match self
            .history
            .state_at(list.header.origin_scan_time_ns, self.odometry_gap_ns)
        {
            Some(state) => match &mut self.filter {
                None => self.controller.step(list, &state, out),
                Some(filter) => {
                    let request = filter.request(monotonic_ns());
                    self.controller.filter_step(list, &state, request, out);
                }
            },
            None => hold(out, list, CommandStatus::StaleOdometry),
        }
        0
    }

    fn on_deadline(&mut self, _overdue_ns: u64, out: &mut VelocityCommand) {
        out.status = CommandStatus::StalePerception as u32;
        tracing::warn!("no obstacle list: holding");
    }

    fn input_period_ns(&self) -> u64 {
        s_to_ns(SCAN_PERIOD_S)
    }

    fn open_inputs(&mut self, bus: &Bus) -> Result<(), StageError> {
        if let Some(filter) = &mut self.filter {
            filter.requests = Some(bus.subscriber(topic::CMD_IN)?);
        }
        if let Some(routes) = &mut self.routes {
            routes.updates = Some(bus.subscriber(topic::ROUTE)?);
        }
        Ok(())
    }
}

/// A zero command for the list `perception`, with `status`.
fn hold(out: &mut VelocityCommand, perception: &TrackedObstacles, status: CommandStatus) {
    out.header.origin_scan_seq = perception.header.origin_scan_seq;
    out.header.origin_scan_time_ns = perception.header.origin_scan_time_ns;
    out.status = status as u32;
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Zeroable;

    fn update(waypoints: &[[f64; 2]]) -> RouteUpdate {
        let mut update = RouteUpdate::zeroed();
        update.waypoint_count = waypoints.len() as u32;
        update.waypoints_m[..waypoints.len()].copy_from_slice(waypoints);
        update
    }

    #[test]
    fn a_route_is_loaded_into_the_buffer_without_growing_it() {
        let mut points = Vec::with_capacity(MAX_ROUTE_WAYPOINTS);
        let full: Vec<[f64; 2]> = (0..MAX_ROUTE_WAYPOINTS).map(|i| [i as f64, 1.0]).collect();
        assert!(load_route(&update(&full), &mut points));
        assert_eq!(points.len(), MAX_ROUTE_WAYPOINTS);
        assert_eq!(points.capacity(), MAX_ROUTE_WAYPOINTS);
        assert_eq!(points[3], Point2::new(3.0, 1.0));
    }

    #[test]
    fn an_empty_or_non_finite_route_is_refused() {
        let mut points = Vec::with_capacity(MAX_ROUTE_WAYPOINTS);
        assert!(!load_route(&update(&[]), &mut points));
        assert!(!load_route(
            &update(&[[1.0, 2.0], [f64::NAN, 0.0]]),
            &mut points
        ));
        assert!(points.is_empty());
        // A count beyond the capacity reads no further than the capacity.
        let mut over = update(&[[1.0, 1.0]]);
        over.waypoint_count = u32::MAX;
        assert!(load_route(&over, &mut points));
        assert_eq!(points.len(), MAX_ROUTE_WAYPOINTS);
    }
}

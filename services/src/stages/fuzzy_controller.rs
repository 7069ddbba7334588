//! The `fuzzy-controller` process: an [`InputDriven`] stage woken by each
//! obstacle list, its deadline counted in the scan period the lists carry
//! (learnt as the tracker learns it from the scans). It takes the odometry
//! at the list's scan time and runs [`VelocityController::step`] into the
//! command; an obstacle list overdue, or odometry older than
//! `odometry_timeout_ms`, makes it command zero speed.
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

use runtime::clock::s_to_ns;
use runtime::ipc::{Bus, TopicSubscriber};

use super::input_driven::{self, InputDriven};
use crate::LogDrops;
use crate::config::{Service, ServiceConfig};
use crate::odometry_history::OdometryHistory;
use crate::plan::RunPlan;
use crate::stage::{Ports, StageError};

/// Runs the fuzzy controller until SIGINT or SIGTERM.
pub fn run(plan: &RunPlan, log_drops: LogDrops) -> Result<(), StageError> {
    input_driven::run(logic(plan)?, &plan.config, log_drops)
}

/// The controller's logic under `config`: the run's plan (speed law,
/// supervisor, planner, route) for the run's robot.
pub fn logic(run_plan: &RunPlan) -> Result<ControllerStage, StageError> {
    let config = &run_plan.config;
    let robot = run_plan.robot_params();
    let plan = run_plan.controller_plan();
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
    Ok(ControllerStage {
        controller,
        history: OdometryHistory::default(),
        odometry_gap_ns: s_to_ns(config.timing.odometry_timeout_ms * 1e-3),
        routes,
        filter: filter_mode.then(|| Filter {
            requests: None,
            newest: None,
            timeout_ns: plan.config.filter.input_timeout_ns(),
        }),
    })
}

/// The fuzzy controller's topics: obstacle lists and odometry in, commands
/// out; the outside planner's requests in filter mode, the bridge's routes
/// in route mode with the bridge on.
pub fn ports(config: &ServiceConfig) -> Ports {
    let mut ports = input_driven::ports::<ControllerStage>();
    if config.filter_mode() {
        ports.subscribes.push(topic::CMD_IN);
    } else if config.bridge.enabled {
        ports.subscribes.push(topic::ROUTE);
    }
    ports
}

/// The fuzzy-controller process's step: obstacle lists in, commands out.
pub struct ControllerStage {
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

    fn carried_period_s(list: &TrackedObstacles) -> f64 {
        f64::from(list.scan_period_s)
    }

    fn push_odometry(&mut self, sample: &Odometry) {
        self.history.push(sample);
    }

    fn on_input(&mut self, list: &TrackedObstacles, now_ns: u64, out: &mut VelocityCommand) -> u64 {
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
                    let request = filter.request(now_ns);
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
    use crate::stages::input_driven::InputStage;
    use ipc_types::ServiceId;
    use ipc_types::Zeroable;
    use runtime::clock::{Clock, ManualClock};
    use runtime::cycle::CycleStats;
    use runtime::stage::{Cx, KeptCycles, Stage};

    const MS: u64 = 1_000_000;

    /// The controller stage of the default settings on a bus of the test's
    /// own (shared memory in this process, no other process).
    fn controller_stage(bus: &Bus, now_ns: u64) -> InputStage<ControllerStage> {
        stage_of(bus, now_ns, None)
    }

    /// [`controller_stage`] in filter mode, the outside planner's requests
    /// stale after the default `controller.filter.input_timeout_ms`.
    fn filter_stage(bus: &Bus, now_ns: u64) -> InputStage<ControllerStage> {
        let timeout_ns = ServiceConfig::default()
            .controller
            .filter
            .input_timeout_ns();
        let filter = Filter {
            requests: None,
            newest: None,
            timeout_ns,
        };
        stage_of(bus, now_ns, Some(filter))
    }

    fn stage_of(bus: &Bus, now_ns: u64, filter: Option<Filter>) -> InputStage<ControllerStage> {
        let config = ServiceConfig::default();
        let velocity = config
            .controller
            .velocity(config.robot, std::path::Path::new("."), "<test>")
            .unwrap();
        let waypoints: Vec<_> = config
            .path
            .iter()
            .map(|p| Point2::new(p[0], p[1]))
            .collect();
        let logic = ControllerStage {
            controller: VelocityController::new(velocity, &waypoints),
            history: OdometryHistory::default(),
            odometry_gap_ns: 100 * MS,
            routes: None,
            filter,
        };
        InputStage::new(logic, bus, &config, now_ns).unwrap()
    }

    fn bus(name: &str) -> Bus {
        Bus::open(&format!("unit-{name}-{}", std::process::id()), "test").unwrap()
    }

    #[test]
    fn the_controller_learns_its_input_period_from_the_obstacle_lists() {
        let bus = bus("period");
        let clock = ManualClock::at(1_000 * MS);
        let mut stage = controller_stage(&bus, clock.now_ns());
        let mut lists = bus.publisher::<TrackedObstacles>(topic::OBSTACLES).unwrap();
        // Assumed until the first list says: three 50 ms periods.
        assert_eq!(stage.next_deadline_ns(), Some(1_150 * MS));
        lists
            .publish(|list| {
                list.scan_period_s = 0.125;
                list.header.origin_scan_time_ns = 1_000 * MS;
            })
            .unwrap();
        clock.advance(10 * MS);
        let mut stats = CycleStats::new(ServiceId::FuzzyController, 50 * MS);
        let mut kept = KeptCycles::default();
        stage
            .on_input(&mut Cx::new(&clock, &mut stats, &mut kept))
            .unwrap();
        assert_eq!(kept.0.len(), 1, "one cycle per list");
        // Three of the lists' own 125 ms periods after the list was handled.
        assert_eq!(stage.next_deadline_ns(), Some(1_385 * MS));
    }

    #[test]
    fn an_overdue_obstacle_list_makes_a_stale_command_once_per_period() {
        let bus = bus("stale");
        let clock = ManualClock::at(1_000 * MS);
        let mut stage = controller_stage(&bus, clock.now_ns());
        let mut commands = bus.subscriber::<VelocityCommand>(topic::CMD).unwrap();
        let mut stats = CycleStats::new(ServiceId::FuzzyController, 50 * MS);
        let mut kept = KeptCycles::default();
        for k in 0..2 {
            let due = stage.next_deadline_ns().unwrap();
            assert_eq!(due, 1_150 * MS + k * 50 * MS);
            clock.set(due);
            let mut cx = Cx::new(&clock, &mut stats, &mut kept);
            cx.begin(due);
            stage.on_deadline(due, &mut cx).unwrap();
            let command = commands.receive().unwrap().expect("a stale command");
            assert_eq!(
                command.message().command_status(),
                CommandStatus::StalePerception
            );
            assert_eq!(command.message().left_m_s, 0.0);
        }
        assert_eq!(kept.0.len(), 2);
        assert_eq!(kept.0[1].deadline_misses, 2);
    }

    /// Publishes an outside planner's request that arrived at
    /// `received_ns`, then an obstacle list (nothing near) of a scan taken
    /// at `scan_ns` with the robot's odometry at that time, and has the
    /// filter stage handle the list at the clock's time; the command it
    /// published.
    fn filter_command(
        bus: &Bus,
        stage: &mut InputStage<ControllerStage>,
        clock: &ManualClock,
        received_ns: u64,
        scan_ns: u64,
    ) -> VelocityCommand {
        let mut requests = bus.publisher::<PlannerRequest>(topic::CMD_IN).unwrap();
        let mut odometry = bus.publisher::<Odometry>(topic::ODOM).unwrap();
        let mut lists = bus.publisher::<TrackedObstacles>(topic::OBSTACLES).unwrap();
        let mut commands = bus.subscriber::<VelocityCommand>(topic::CMD).unwrap();
        requests
            .publish(|r| {
                r.received_ns = received_ns;
                r.v_m_s = 0.2;
            })
            .unwrap();
        odometry.publish(|o| o.stamp_ns = scan_ns).unwrap();
        lists
            .publish(|list| {
                list.scan_period_s = 0.05;
                list.header.origin_scan_time_ns = scan_ns;
                list.major.distance_mm = 1000.0;
            })
            .unwrap();
        let mut stats = CycleStats::new(ServiceId::FuzzyController, 50 * MS);
        let mut kept = KeptCycles::default();
        stage
            .on_input(&mut Cx::new(clock, &mut stats, &mut kept))
            .unwrap();
        *commands
            .receive()
            .unwrap()
            .expect("a command for the list")
            .message()
    }

    /// The command of a filter stage for a list handled on the loop's
    /// clock when the newest request is `age_ns` old against the default
    /// `controller.filter.input_timeout_ms`. The clock is set far beyond
    /// the machine's own, so a stage reading the machine's clock would take
    /// an old request for a fresh one.
    fn command_for_request(name: &str, age_ns: impl Fn(u64) -> u64) -> VelocityCommand {
        let bus = bus(name);
        let clock = ManualClock::at(1_000_000_000 * 1_000_000_000);
        let mut stage = filter_stage(&bus, clock.now_ns());
        let timeout_ns = ServiceConfig::default()
            .controller
            .filter
            .input_timeout_ns();
        let received_ns = clock.now_ns() - age_ns(timeout_ns);
        filter_command(&bus, &mut stage, &clock, received_ns, clock.now_ns())
    }

    #[test]
    fn a_request_older_than_the_filter_timeout_on_the_loops_clock_is_a_stop() {
        let command = command_for_request("filter-stale", |timeout_ns| timeout_ns + MS);
        assert_eq!(command.command_status(), CommandStatus::StaleRequest);
        assert_eq!((command.left_m_s, command.right_m_s), (0.0, 0.0));
    }

    #[test]
    fn a_request_within_the_filter_timeout_on_the_loops_clock_is_passed_on() {
        let command = command_for_request("filter-fresh", |timeout_ns| timeout_ns - MS);
        assert_eq!(command.command_status(), CommandStatus::Drive);
        assert!(command.left_m_s > 0.0 && command.right_m_s > 0.0);
    }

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

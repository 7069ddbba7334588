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

use controller::filter::{ControllerMode, Motion, fresh_request};
use controller::velocity::VelocityController;
use ipc_types::{
    CommandStatus, Odometry, PlannerRequest, TrackedObstacles, VelocityCommand, topic,
};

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
    let stage = ControllerStage {
        controller: VelocityController::new(velocity, &plan.waypoints),
        history: OdometryHistory::default(),
        odometry_gap_ns: s_to_ns(config.timing.odometry_timeout_ms * 1e-3),
        filter: (plan.config.mode == ControllerMode::Filter).then(|| Filter {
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
    /// The outside planner's requests, in filter mode.
    filter: Option<Filter>,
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
        Ok(())
    }
}

/// A zero command for the list `perception`, with `status`.
fn hold(out: &mut VelocityCommand, perception: &TrackedObstacles, status: CommandStatus) {
    out.header.origin_scan_seq = perception.header.origin_scan_seq;
    out.header.origin_scan_time_ns = perception.header.origin_scan_time_ns;
    out.status = status as u32;
}

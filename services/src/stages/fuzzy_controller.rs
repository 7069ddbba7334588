//! The `fuzzy-controller` process: an [`InputDriven`] stage woken by each
//! obstacle list, its deadline counted in the scan period the lists carry
//! (learnt as the tracker learns it from the scans). It takes the odometry
//! at the list's scan time and runs [`VelocityController::step`] into the
//! command; an obstacle list overdue, or odometry older than
//! `odometry_timeout_ms`, makes it command zero speed.

use controller::velocity::VelocityController;
use ipc_types::{CommandStatus, Odometry, TrackedObstacles, VelocityCommand, topic};

use runtime::clock::s_to_ns;

use super::input_driven::{self, InputDriven};
use super::{controller_plan, robot_params};
use crate::LogDrops;
use crate::config::{Service, ServiceConfig};
use crate::odometry_history::OdometryHistory;
use crate::stage::{Ports, StageError};

/// Runs the fuzzy controller until SIGINT or SIGTERM.
pub fn run(config: &ServiceConfig, log_drops: LogDrops) -> Result<(), StageError> {
    input_driven::run(logic(config)?, config, log_drops)
}

/// The controller's logic under `config`: the run's plan (speed law,
/// supervisor, planner, route) for the run's robot.
pub fn logic(config: &ServiceConfig) -> Result<ControllerStage, StageError> {
    let robot = robot_params(config)?;
    let plan = controller_plan(config)?;
    let velocity = plan
        .config
        .velocity(robot, &plan.base_dir, "[controller]")?;
    Ok(ControllerStage {
        controller: VelocityController::new(velocity, &plan.waypoints),
        history: OdometryHistory::default(),
        odometry_gap_ns: s_to_ns(config.timing.odometry_timeout_ms * 1e-3),
    })
}

/// The fuzzy controller's topics: obstacle lists and odometry in, commands
/// out.
pub fn ports() -> Ports {
    input_driven::ports::<ControllerStage>()
}

/// The fuzzy-controller process's step: obstacle lists in, commands out.
pub struct ControllerStage {
    controller: VelocityController,
    history: OdometryHistory,
    odometry_gap_ns: u64,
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

    fn on_input(&mut self, list: &TrackedObstacles, out: &mut VelocityCommand) -> u64 {
        // The robot at the scan's time: the list's geometry is tied to it,
        // and it keeps replayed data (whose clock may run ahead of this
        // one) consistent.
        match self
            .history
            .state_at(list.header.origin_scan_time_ns, self.odometry_gap_ns)
        {
            Some(state) => self.controller.step(list, &state, out),
            None => hold(out, list, CommandStatus::StaleOdometry),
        }
        0
    }

    fn on_deadline(&mut self, _overdue_ns: u64, out: &mut VelocityCommand) {
        out.status = CommandStatus::StalePerception as u32;
        tracing::warn!("no obstacle list: holding");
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
    use ipc_types::{ServiceId, StageTiming};
    use nalgebra::Point2;
    use runtime::clock::{Clock, ManualClock};
    use runtime::cycle::CycleStats;
    use runtime::ipc::Bus;
    use runtime::stage::{Cx, CycleSink, LoopError, Stage};

    const MS: u64 = 1_000_000;

    /// Keeps every cycle's timing message.
    #[derive(Default)]
    struct Kept(Vec<StageTiming>);

    impl CycleSink for Kept {
        fn finished(&mut self, timing: &StageTiming) -> Result<(), LoopError> {
            self.0.push(*timing);
            Ok(())
        }
    }

    /// The controller stage of the default settings on a bus of the test's
    /// own (shared memory in this process, no other process).
    fn controller_stage(bus: &Bus, now_ns: u64) -> InputStage<ControllerStage> {
        let config = ServiceConfig::default();
        let velocity = config
            .controller
            .velocity(config.robot.params(), std::path::Path::new("."), "<test>")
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
        let mut kept = Kept::default();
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
        let mut kept = Kept::default();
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
}

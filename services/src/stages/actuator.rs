//! The `actuator` process: the last line of defence. It runs at a fixed rate
//! (100 Hz) and at once on each new command, limits the wheels'
//! acceleration, drives its backend, integrates odometry from the wheel
//! speeds the backend reports, and publishes [`Odometry`] and
//! [`ActuatorState`].
//!
//! The watchdog: when the newest command's originating scan is older than
//! `command_timeout_ms` (a dead or hung upstream stage, a dead lidar, a
//! stale shared-memory peer), the wheels are set to zero at once, whatever
//! happened upstream; they move again only on a fresh command. The stage's
//! deadline is the newest command's expiry ([`Watchdog::expires_ns`]), so
//! the loop wakes exactly then, not at the next tick. A command
//! with non-finite or over-limit wheel speeds is refused the same way.

use controller::odometry::OdometryIntegrator;
use ipc_types::{
    ActuatorState, CommandStatus, Odometry, StopReason, VelocityCommand, WheelSpeeds, topic,
};

use crate::LogDrops;
use crate::backends::odrive::OdriveBackend;
use crate::backends::roboclaw::RoboClawBackend;
use crate::backends::ros2::Ros2Backend;
use crate::config::{BackendKind, Service, ServiceConfig};
use crate::stage::{Ports, StageError, StageRuntime};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use runtime::clock::s_to_ns;
use runtime::ipc::{Bus, TopicPublisher, TopicSubscriber};
use runtime::stage::{Cx, Stage, Tick};

use crate::plan::RunPlan;

/// Where the wheel speeds go: one implementation per kind of robot base.
pub trait WheelBackend {
    /// Sends wheel speeds, m/s, at `now_ns`.
    fn apply(&mut self, left_m_s: f64, right_m_s: f64, now_ns: u64) -> Result<(), StageError>;
    /// The wheel speeds measured since the last call, oldest first, each
    /// with its time (ns): the encoders.
    fn measured(&mut self, each: &mut dyn FnMut(f64, f64, u64)) -> Result<(), StageError>;
    /// Whether the measurements make odometry worth publishing.
    fn has_odometry(&self) -> bool;
    /// The fault that keeps the wheels from being driven now (a lost link
    /// to a motor controller), by name; `None` while they are driven.
    fn fault(&self) -> Option<&'static str> {
        None
    }
}

/// The simulated robot of the sim lidar driver, over shared memory.
pub struct SimBackend {
    commands: TopicPublisher<WheelSpeeds>,
    state: TopicSubscriber<WheelSpeeds>,
}

impl SimBackend {
    /// Opens the sim wheel topics.
    pub fn new(bus: &Bus) -> Result<Self, StageError> {
        Ok(Self {
            commands: bus.publisher(topic::SIM_WHEEL_CMD)?,
            state: bus.subscriber(topic::SIM_WHEEL_STATE)?,
        })
    }
}

impl WheelBackend for SimBackend {
    fn apply(&mut self, left_m_s: f64, right_m_s: f64, now_ns: u64) -> Result<(), StageError> {
        self.commands.publish(|w| {
            w.stamp_ns = now_ns;
            w.left_m_s = left_m_s;
            w.right_m_s = right_m_s;
        })?;
        Ok(())
    }

    fn measured(&mut self, each: &mut dyn FnMut(f64, f64, u64)) -> Result<(), StageError> {
        while let Some(sample) = self.state.receive()? {
            let w = sample.message();
            each(w.left_m_s, w.right_m_s, w.stamp_ns);
        }
        Ok(())
    }

    fn has_odometry(&self) -> bool {
        true
    }
}

/// No wheels (replay): commands go nowhere and nothing is measured.
pub struct NoBackend;

impl WheelBackend for NoBackend {
    fn apply(&mut self, _left_m_s: f64, _right_m_s: f64, _now_ns: u64) -> Result<(), StageError> {
        Ok(())
    }

    fn measured(&mut self, _each: &mut dyn FnMut(f64, f64, u64)) -> Result<(), StageError> {
        Ok(())
    }

    fn has_odometry(&self) -> bool {
        false
    }
}

/// The newest command, as the watchdog sees it.
#[derive(Debug, Clone, Copy)]
struct Command {
    seq: u64,
    origin_scan_seq: u64,
    origin_scan_time_ns: u64,
    left_m_s: f64,
    right_m_s: f64,
    drive: bool,
    /// Whether its wheel speeds were finite and within the limit.
    valid: bool,
    /// Whether it was applied once already (for the sensor-to-actuator latency).
    applied: bool,
}

/// Wheel-speed limiting and the watchdog, without any I/O.
#[derive(Debug, Clone)]
pub struct Watchdog {
    timeout_ns: u64,
    max_wheel_speed_m_s: f64,
    max_accel_m_s2: f64,
    command: Option<Command>,
    applied: (f64, f64),
    last_control_ns: Option<u64>,
    stop_reason: StopReason,
    stops: u64,
}

impl Watchdog {
    /// A watchdog for wheels limited to `max_wheel_speed_m_s` and
    /// `max_accel_m_s2`, stopping on commands older than `timeout_ns`.
    pub fn new(timeout_ns: u64, max_wheel_speed_m_s: f64, max_accel_m_s2: f64) -> Self {
        Self {
            timeout_ns,
            max_wheel_speed_m_s,
            max_accel_m_s2,
            command: None,
            applied: (0.0, 0.0),
            last_control_ns: None,
            stop_reason: StopReason::NoCommandYet,
            stops: 0,
        }
    }

    /// Takes a new command; returns whether it is acceptable (finite, within
    /// the wheel limit). A refused command stops the wheels.
    pub fn command(&mut self, message: &VelocityCommand) -> bool {
        let limit = self.max_wheel_speed_m_s * 1.001;
        let ok = [message.left_m_s, message.right_m_s]
            .iter()
            .all(|v| v.is_finite() && v.abs() <= limit);
        let drive = message.command_status() == CommandStatus::Drive;
        self.command = Some(Command {
            seq: message.header.seq,
            origin_scan_seq: message.header.origin_scan_seq,
            origin_scan_time_ns: message.header.origin_scan_time_ns,
            left_m_s: if ok { message.left_m_s } else { 0.0 },
            right_m_s: if ok { message.right_m_s } else { 0.0 },
            drive,
            valid: ok,
            applied: false,
        });
        ok
    }

    /// One control step at `now_ns`: the wheel speeds to apply, m/s.
    pub fn control(&mut self, now_ns: u64) -> (f64, f64) {
        let dt_s = self
            .last_control_ns
            .map_or(0.0, |last| now_ns.saturating_sub(last) as f64 * 1e-9);
        self.last_control_ns = Some(now_ns);
        let Some(command) = self.command else {
            self.stop_reason = StopReason::NoCommandYet;
            self.applied = (0.0, 0.0);
            return self.applied;
        };
        let age_ns = now_ns.saturating_sub(command.origin_scan_time_ns);
        if age_ns > self.timeout_ns {
            if self.stop_reason != StopReason::CommandTimeout {
                self.stops += 1;
            }
            // At once, not ramped: the timeout already used the reaction budget.
            self.stop_reason = StopReason::CommandTimeout;
            self.applied = (0.0, 0.0);
            return self.applied;
        }
        if !command.valid {
            self.stop_reason = StopReason::InvalidCommand;
            self.applied = (0.0, 0.0);
            return self.applied;
        }
        let target = if command.drive {
            (command.left_m_s, command.right_m_s)
        } else {
            (0.0, 0.0)
        };
        self.stop_reason = if target == (0.0, 0.0) {
            StopReason::CommandedStop
        } else {
            StopReason::None
        };
        let step = self.max_accel_m_s2 * dt_s;
        let ramp = |from: f64, to: f64| from + (to - from).clamp(-step, step);
        self.applied = (
            ramp(self.applied.0, target.0),
            ramp(self.applied.1, target.1),
        );
        self.applied
    }

    /// Why the wheels are held, if they are.
    pub fn stop_reason(&self) -> StopReason {
        self.stop_reason
    }

    /// Watchdog stops so far.
    pub fn stops(&self) -> u64 {
        self.stops
    }

    /// The wheel speeds applied last, m/s.
    pub fn applied(&self) -> (f64, f64) {
        self.applied
    }

    /// When the newest command times out, monotonic ns: the first moment
    /// its scan is older than the timeout, where the wheels must stop if no
    /// fresher command came. None without a command, or once stopped for it.
    pub fn expires_ns(&self) -> Option<u64> {
        let command = self.command?;
        (self.stop_reason != StopReason::CommandTimeout)
            .then(|| command.origin_scan_time_ns + self.timeout_ns + 1)
    }

    /// Marks the newest command applied; returns its origin scan `(seq,
    /// time_ns)` the first time only.
    fn first_application(&mut self) -> Option<(u64, u64)> {
        let command = self.command.as_mut()?;
        if command.applied || self.stop_reason == StopReason::CommandTimeout {
            return None;
        }
        command.applied = true;
        Some((command.origin_scan_seq, command.origin_scan_time_ns))
    }
}

/// The actuator's topics under `config`, its backend's included: the sim
/// backend drives the sim driver's robot over the wheel topics; a hardware
/// backend's encoders give odometry; no wheels, or a ROS 2 base that
/// publishes its own odometry, give none.
pub fn ports(config: &ServiceConfig) -> Ports {
    match config.actuator.backend {
        BackendKind::Sim => Ports {
            subscribes: vec![topic::CMD, topic::SIM_WHEEL_STATE],
            publishes: vec![topic::ODOM, topic::ACTUATOR, topic::SIM_WHEEL_CMD],
        },
        BackendKind::None | BackendKind::Ros2 => Ports {
            subscribes: vec![topic::CMD],
            publishes: vec![topic::ACTUATOR],
        },
        BackendKind::RoboClaw | BackendKind::Odrive => Ports {
            subscribes: vec![topic::CMD],
            publishes: vec![topic::ODOM, topic::ACTUATOR],
        },
    }
}

/// Runs the actuator until SIGINT or SIGTERM; on the way out the wheels
/// are set to zero.
pub fn run(plan: &RunPlan, log_drops: LogDrops) -> Result<(), StageError> {
    let mut rt = StageRuntime::start(Service::Actuator, &plan.config, log_drops)?;
    let mut stage = ActuatorStage::new(plan, &rt.bus)?;
    let period_ns = stage.period_ns;
    rt.run(&mut stage, period_ns)?;
    tracing::info!("wheels set to zero");
    Ok(())
}

/// The actuator process's stage: the watchdog and the wheels, at a fixed
/// rate and at once on each new command.
pub struct ActuatorStage {
    commands: TopicSubscriber<VelocityCommand>,
    /// Odometry out, if the backend measures the wheels.
    odometry: Option<TopicPublisher<Odometry>>,
    states: TopicPublisher<ActuatorState>,
    backend: Box<dyn WheelBackend>,
    period_ns: u64,
    integrator: OdometryIntegrator,
    last_measured_ns: Option<u64>,
    watchdog: Watchdog,
    /// The wheel speeds measured last, m/s.
    measured: (f64, f64),
}

impl ActuatorStage {
    /// Opens the ports on `bus` and connects the backend the plan configures.
    pub fn new(plan: &RunPlan, bus: &Bus) -> Result<Self, StageError> {
        let config = &plan.config;
        let commands = bus.subscriber::<VelocityCommand>(topic::CMD)?;
        let states = bus.publisher::<ActuatorState>(topic::ACTUATOR)?;
        let robot = plan.robot_params();
        let backend: Box<dyn WheelBackend> = match config.actuator.backend {
            BackendKind::Sim => Box::new(SimBackend::new(bus)?),
            BackendKind::None => Box::new(NoBackend),
            BackendKind::RoboClaw => Box::new(RoboClawBackend::new(&config.actuator)),
            BackendKind::Odrive => Box::new(OdriveBackend::new(&config.actuator)),
            BackendKind::Ros2 => {
                Box::new(Ros2Backend::new(&config.actuator.ros2, robot.wheel_base_m)?)
            }
        };
        // Only a backend that measures the wheels gives odometry: with
        // none (replay, a ROS 2 base) another process publishes it.
        let odometry = if backend.has_odometry() {
            Some(bus.publisher::<Odometry>(topic::ODOM)?)
        } else {
            None
        };
        let timeout_ns = s_to_ns(config.timing.command_timeout_ms * 1e-3);
        Ok(Self {
            commands,
            odometry,
            states,
            backend,
            period_ns: s_to_ns(1.0 / config.actuator.rate_hz),
            integrator: OdometryIntegrator::new(plan.start_pose(), robot.wheel_base_m),
            last_measured_ns: None,
            watchdog: Watchdog::new(timeout_ns, robot.max_wheel_speed_m_s, robot.max_accel_m_s2),
            measured: (0.0, 0.0),
        })
    }

    /// One control cycle at the clock's now: the watchdog's wheel speeds to
    /// the backend, odometry from what it measured, the actuator's state;
    /// `input_latency_ns` is the new command's hop, 0 on a tick.
    fn control(&mut self, input_latency_ns: u64, cx: &mut Cx<'_>) -> Result<(), StageError> {
        let now = cx.now_ns();
        let stops_before = self.watchdog.stops();
        let (left, right) = self.watchdog.control(now);
        if self.watchdog.stops() > stops_before {
            cx.stats().watchdog_stop();
            tracing::warn!("command timeout: wheels stopped");
        }
        self.backend.apply(left, right, now)?;
        let origin = self.watchdog.first_application();

        let (integrator, last_measured_ns, measured) = (
            &mut self.integrator,
            &mut self.last_measured_ns,
            &mut self.measured,
        );
        self.backend.measured(&mut |l, r, stamp| {
            if let Some(last) = *last_measured_ns {
                integrator.update(l, r, stamp.saturating_sub(last) as f64 * 1e-9);
            }
            *last_measured_ns = Some(stamp);
            *measured = (l, r);
        })?;
        if let Some(odometry) = &mut self.odometry {
            let state = self.integrator.state();
            let stamp_ns = self.last_measured_ns.unwrap_or(now);
            odometry.publish(|o| {
                o.stamp_ns = stamp_ns;
                o.x_m = state.pose.x_m;
                o.y_m = state.pose.y_m;
                o.yaw_rad = state.pose.yaw_rad;
                o.v_m_s = state.v_m_s;
                o.omega_rad_s = state.omega_rad_s;
            })?;
        }
        let command = self.watchdog.command;
        // A lost link to the motor controller overrides the command's
        // state: the wheels are not driven, whatever it asks.
        let stop_reason = match self.backend.fault() {
            Some(_) => StopReason::BackendFault,
            None => self.watchdog.stop_reason(),
        };
        let (watchdog_stops, measured) = (self.watchdog.stops(), self.measured);
        self.states.publish(|s| {
            if let Some(c) = &command {
                s.header.origin_scan_seq = c.origin_scan_seq;
                s.header.origin_scan_time_ns = c.origin_scan_time_ns;
                s.command_seq = c.seq;
                s.command_age_ns = now.saturating_sub(c.origin_scan_time_ns);
                s.commanded_left_m_s = c.left_m_s;
                s.commanded_right_m_s = c.right_m_s;
            }
            s.stop_reason = stop_reason as u32;
            s.watchdog_stops = watchdog_stops;
            s.applied_left_m_s = left;
            s.applied_right_m_s = right;
            s.measured_left_m_s = measured.0;
            s.measured_right_m_s = measured.1;
        })?;
        cx.stats().set_input_gaps(self.commands.gaps());
        let (origin_latency, origin_scan) = match origin {
            Some((seq, time)) => (now.saturating_sub(time), (seq, time)),
            None => (0, (0, 0)),
        };
        cx.end(input_latency_ns, origin_latency, origin_scan)?;
        Ok(())
    }
}

impl Stage for ActuatorStage {
    type Error = StageError;

    fn input(&self) -> Option<&Listener<ipc::Service>> {
        Some(self.commands.listener())
    }

    fn tick_period_ns(&self) -> Option<u64> {
        Some(self.period_ns)
    }

    /// The newest command's expiry: the stop does not wait for the next
    /// tick.
    fn next_deadline_ns(&self) -> Option<u64> {
        self.watchdog.expires_ns()
    }

    fn on_input(&mut self, cx: &mut Cx<'_>) -> Result<(), StageError> {
        self.commands.clear_events();
        let Some(latest) = self.commands.latest()? else {
            return Ok(());
        };
        cx.begin(latest.message().header.publish_time_ns);
        if !self.watchdog.command(latest.message()) {
            tracing::warn!(
                seq = latest.message().header.seq,
                "refused a command with invalid wheel speeds"
            );
        }
        self.control(latest.latency_ns(), cx)
    }

    fn on_tick(&mut self, _tick: Tick, cx: &mut Cx<'_>) -> Result<(), StageError> {
        self.control(0, cx)
    }

    fn on_deadline(&mut self, _deadline_ns: u64, cx: &mut Cx<'_>) -> Result<(), StageError> {
        self.control(0, cx)
    }

    fn stop(&mut self, cx: &mut Cx<'_>) -> Result<(), StageError> {
        self.backend.apply(0.0, 0.0, cx.now_ns())?;
        self.states
            .publish(|s| s.stop_reason = StopReason::Shutdown as u32)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive(seq: u64, origin_ns: u64, left: f64, right: f64) -> VelocityCommand {
        let mut c = <VelocityCommand as ipc_types::Zeroable>::zeroed();
        c.header.seq = seq;
        c.header.origin_scan_time_ns = origin_ns;
        c.status = CommandStatus::Drive as u32;
        c.left_m_s = left;
        c.right_m_s = right;
        c
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn wheels_ramp_at_the_acceleration_limit() {
        let mut w = Watchdog::new(150 * MS, 1.0, 1.0);
        w.command(&drive(0, 0, 0.5, 0.5));
        w.control(0);
        let (l, _) = w.control(100 * MS);
        assert!((l - 0.1).abs() < 1e-12, "{l}");
        assert_eq!(w.stop_reason(), StopReason::None);
    }

    #[test]
    fn a_command_older_than_the_timeout_stops_the_wheels_at_once() {
        let mut w = Watchdog::new(150 * MS, 1.0, 1.0);
        w.command(&drive(0, 0, 0.5, 0.5));
        for t in 0..10 {
            w.control(t * 10 * MS);
        }
        assert!(w.applied().0 > 0.05);
        assert_eq!(w.control(151 * MS), (0.0, 0.0));
        assert_eq!(w.stop_reason(), StopReason::CommandTimeout);
        assert_eq!(w.stops(), 1);
        // Still stopped, still one stop.
        w.control(200 * MS);
        assert_eq!(w.stops(), 1);
    }

    #[test]
    fn only_a_fresh_command_moves_the_wheels_again() {
        let mut w = Watchdog::new(150 * MS, 1.0, 1.0);
        w.command(&drive(0, 0, 0.5, 0.5));
        w.control(200 * MS);
        // A resumed stage sends a command from its old scan: refused by age.
        w.command(&drive(1, 10 * MS, 0.5, 0.5));
        assert_eq!(w.control(210 * MS), (0.0, 0.0));
        w.command(&drive(2, 205 * MS, 0.5, 0.5));
        let (l, _) = w.control(220 * MS);
        assert!(l > 0.0);
        assert_eq!(w.stop_reason(), StopReason::None);
    }

    #[test]
    fn a_nan_or_over_limit_command_is_refused() {
        let mut w = Watchdog::new(150 * MS, 1.0, 1.0);
        assert!(!w.command(&drive(0, 0, f64::NAN, 0.2)));
        assert_eq!(w.control(10 * MS), (0.0, 0.0));
        assert!(!w.command(&drive(1, 0, 3.0, 0.2)));
        assert_eq!(w.control(20 * MS), (0.0, 0.0));
        assert_eq!(w.stop_reason(), StopReason::InvalidCommand);
    }

    #[test]
    fn a_command_expires_when_its_scan_is_older_than_the_timeout() {
        let mut w = Watchdog::new(150 * MS, 1.0, 1.0);
        assert_eq!(w.expires_ns(), None);
        w.command(&drive(0, 20 * MS, 0.5, 0.5));
        let expiry = w.expires_ns().unwrap();
        assert_eq!(expiry, 170 * MS + 1);
        w.control(expiry - 1);
        assert_eq!(w.stop_reason(), StopReason::None);
        assert_eq!(w.control(expiry), (0.0, 0.0));
        assert_eq!(w.stop_reason(), StopReason::CommandTimeout);
        // Stopped for it: nothing more to wake for until a fresh command.
        assert_eq!(w.expires_ns(), None);
    }

    #[test]
    fn the_actuator_stops_the_wheels_at_the_expiry_of_the_last_command() {
        use runtime::clock::{Clock, ManualClock};
        // A bus of the test's own, shared memory in this process; no wheels.
        let bus = Bus::open(&format!("unit-actuator-{}", std::process::id()), "test").unwrap();
        let mut config = ServiceConfig::default();
        config.lidar.scenario = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/paper-crossing.toml");
        config.actuator.backend = BackendKind::None;
        let plan = crate::plan::RunPlan::resolve(config).unwrap();
        let mut stage = ActuatorStage::new(&plan, &bus).unwrap();
        let mut commands = bus.publisher::<VelocityCommand>(topic::CMD).unwrap();
        let mut states = bus.subscriber::<ActuatorState>(topic::ACTUATOR).unwrap();
        let clock = ManualClock::at(1_000 * MS);
        let mut stats = runtime::cycle::CycleStats::new(ipc_types::ServiceId::Actuator, 10 * MS);
        let mut kept = runtime::stage::KeptCycles::default();

        // Commands every 50 ms, each from a scan taken 10 ms before.
        for k in 0..4 {
            commands
                .publish(|c| *c = drive(k, clock.now_ns() - 10 * MS, 0.3, 0.3))
                .unwrap();
            stage
                .on_input(&mut Cx::new(&clock, &mut stats, &mut kept))
                .unwrap();
            clock.advance(50 * MS);
        }
        let last_scan_ns = 1_000 * MS + 150 * MS - 10 * MS;
        // Then they stop: the stage asks to be woken at the last one's expiry.
        let expiry = stage.next_deadline_ns().unwrap();
        assert_eq!(expiry, last_scan_ns + 150 * MS + 1);
        clock.set(expiry);
        let mut cx = Cx::new(&clock, &mut stats, &mut kept);
        cx.begin(expiry);
        stage.on_deadline(expiry, &mut cx).unwrap();
        let mut newest = None;
        while let Some(state) = states.receive().unwrap() {
            newest = Some(*state.message());
        }
        let state = newest.expect("an actuator state per cycle");
        assert_eq!(state.stop_reason, StopReason::CommandTimeout as u32);
        assert_eq!(
            (state.applied_left_m_s, state.applied_right_m_s),
            (0.0, 0.0)
        );
        assert_eq!(state.watchdog_stops, 1);
        assert_eq!(kept.0.last().unwrap().watchdog_stops, 1);
        assert_eq!(stage.next_deadline_ns(), None);
    }

    #[test]
    fn before_any_command_the_wheels_stay_still() {
        let mut w = Watchdog::new(150 * MS, 1.0, 1.0);
        assert_eq!(w.control(0), (0.0, 0.0));
        assert_eq!(w.stop_reason(), StopReason::NoCommandYet);
    }
}

//! The fuzzy velocity controller stage: from the tracker's obstacle list and
//! the robot's state to a wheel command (ALGORITHM.md sections 2, 2b and 3).
//!
//! Per call: follow the path to the current waypoint; evaluate the fuzzy
//! rule base on the major obstacle's distance and closing speed; cap the
//! speed with the safety supervisor; choose the local target (waypoint or
//! gap); turn the speed into wheel speeds with Eq. 1. Every fault (stale or
//! faulty perception, a non-finite state, a blocked way) gives zero speed.

use std::path::{Path, PathBuf};

use ipc_types::{
    CommandStatus, MAX_FUZZY_INPUTS, MAX_FUZZY_TERMS, PerceptionStatus, TargetKind,
    TrackedObstacles, VelocityCommand,
};
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, InvalidValue, check_positive};
use crate::filter::{Motion, limit_request};
use crate::fuzzy::{Aggregation, AndOperator, Evaluation, FuzzyEngine};
use crate::geometry::{Pose2, RobotState};
use crate::planning::crossing::{Crossing, CrossingConfig};
use crate::planning::path::PathFollower;
use crate::planning::route::Route;
use crate::planning::steering::{LocalTarget, Steering, SteeringConfig, WheelCommand};
use crate::planning::traffic::Traffic;
use crate::robot::RobotParams;
use crate::safety::{Supervisor, SupervisorConfig};

/// Section `[fuzzy]` of the controller configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyConfig {
    /// A rule-base file (relative to the configuration file); none takes the
    /// built-in paper rule base.
    pub rules: Option<PathBuf>,
    /// Overrides the rule base's AND operator.
    pub and: Option<AndOperator>,
    /// Overrides the rule base's aggregation.
    pub aggregation: Option<Aggregation>,
    /// The speed command is `speed_scale` times the defuzzified output, (m/s) per unit.
    pub speed_scale: f64,
}

impl Default for FuzzyConfig {
    fn default() -> Self {
        Self {
            rules: None,
            and: None,
            aggregation: None,
            speed_scale: 0.1,
        }
    }
}

/// Name of the distance input the controller feeds (mm).
pub const DISTANCE_INPUT: &str = "distance";
/// Name of the closing-speed input the controller feeds (mm/s).
pub const CLOSING_INPUT: &str = "closing";

impl FuzzyConfig {
    /// Checks the plain fields; `prefix` is the keys' dotted path.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "speed_scale", self.speed_scale, 10.0)
    }

    /// Loads the rule base (`rules` resolved against `base_dir`), applies the
    /// operator overrides and checks that it has the two inputs the
    /// controller feeds and fits the command message.
    pub fn engine(&self, base_dir: &Path, file_label: &str) -> Result<FuzzyEngine, ConfigError> {
        let engine = match &self.rules {
            Some(rules) => FuzzyEngine::load(&base_dir.join(rules))?,
            None => FuzzyEngine::paper(),
        };
        let and = self.and.unwrap_or(engine.and_operator());
        let aggregation = self.aggregation.unwrap_or(engine.aggregation());
        let engine = engine.with_operators(and, aggregation);
        let invalid = |key: &str, value: String, allowed: &str| {
            ConfigError::invalid(file_label, InvalidValue::new("fuzzy.", key, value, allowed))
        };
        let shown = self
            .rules
            .as_ref()
            .map_or_else(|| "<built-in>".to_string(), |p| p.display().to_string());
        if engine.input_count() != 2
            || engine.input_index(DISTANCE_INPUT) != Some(0)
            || engine.input_index(CLOSING_INPUT) != Some(1)
        {
            return Err(invalid(
                "rules",
                shown,
                "a rule base whose inputs are `distance` (mm) then `closing` (mm/s)",
            ));
        }
        let widest = (0..2)
            .map(|i| engine.term_names(i).len())
            .max()
            .unwrap_or(0);
        if widest > MAX_FUZZY_TERMS || engine.output_names().len() > MAX_FUZZY_TERMS {
            return Err(invalid(
                "rules",
                shown,
                "at most 8 terms per input and 8 output terms (the command message's capacity)",
            ));
        }
        Ok(engine)
    }
}

/// Everything the velocity controller stage needs besides the path.
#[derive(Debug, Clone)]
pub struct VelocityConfig {
    /// The fuzzy rule base, loaded.
    pub engine: FuzzyEngine,
    /// Speed per unit of fuzzy output, (m/s) per unit.
    pub speed_scale: f64,
    /// Steering parameters.
    pub steering: SteeringConfig,
    /// Supervisor parameters.
    pub supervisor: SupervisorConfig,
    /// Crossing-check parameters.
    pub crossing: CrossingConfig,
    /// The robot.
    pub robot: RobotParams,
}

/// The fuzzy velocity controller stage.
#[derive(Debug, Clone)]
pub struct VelocityController {
    engine: FuzzyEngine,
    evaluation: Evaluation,
    speed_scale: f64,
    steering: Steering,
    supervisor: Supervisor,
    crossing: Crossing,
    traffic: Traffic,
    route: Route,
    last_plan: Option<crate::planning::crossing::Plan>,
    path: PathFollower,
    /// The fastest speed the fuzzy controller asks for, m/s.
    v_top_m_s: f64,
    robot: RobotParams,
}

impl VelocityController {
    /// A controller following `waypoints` (odometry frame, m); all buffers
    /// are allocated here.
    pub fn new(config: VelocityConfig, waypoints: &[Point2<f64>]) -> Self {
        let evaluation = config.engine.evaluation();
        let traffic = Traffic::new(config.supervisor.traffic_params());
        let route = Route::new(config.crossing.route_params(config.robot.radius_m));
        let min_age_scans = config.supervisor.min_track_age_scans;
        Self {
            path: PathFollower::new(waypoints, config.steering.waypoint_tolerance_m),
            steering: Steering::new(config.steering, config.robot),
            supervisor: Supervisor::new(config.supervisor, &config.robot),
            crossing: Crossing::new(config.crossing, &config.robot, min_age_scans),
            traffic,
            route,
            last_plan: None,
            v_top_m_s: config.speed_scale
                * config
                    .engine
                    .output_values()
                    .iter()
                    .copied()
                    .fold(0.0, f64::max),
            engine: config.engine,
            evaluation,
            speed_scale: config.speed_scale,
            robot: config.robot,
        }
    }

    /// The path being followed.
    pub fn path(&self) -> &PathFollower {
        &self.path
    }

    /// Makes room for paths of up to `waypoints` waypoints (see
    /// [`PathFollower::reserve`]).
    pub fn reserve_path(&mut self, waypoints: usize) {
        self.path.reserve(waypoints);
    }

    /// Replaces the path (no allocation if it is no longer than before).
    pub fn set_path(&mut self, waypoints: &[Point2<f64>]) {
        self.path.set_path(waypoints);
    }

    /// The lanes learnt so far (see [`crate::planning::traffic`]).
    pub fn traffic(&self) -> &Traffic {
        &self.traffic
    }

    /// The crossing planner's choice in the last cycle (none when it did
    /// not run).
    pub fn last_plan(&self) -> Option<crate::planning::crossing::Plan> {
        self.last_plan
    }

    /// The safety supervisor, with this cycle's reach of every track.
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// The fuzzy engine in use.
    pub fn engine(&self) -> &FuzzyEngine {
        &self.engine
    }

    /// One cycle: writes every field of `out` except `header.seq` and
    /// `header.publish_time_ns` (the publisher's). `robot` is the newest
    /// robot state; the perception's geometry is tied to its scan pose.
    pub fn step(
        &mut self,
        perception: &TrackedObstacles,
        robot: &RobotState,
        out: &mut VelocityCommand,
    ) {
        let scan_pose = match self.check_inputs(perception, robot, out) {
            Ok(scan_pose) => scan_pose,
            Err(status) => {
                self.hold(out, status);
                return;
            }
        };

        let Some(waypoint) = self.path.advance(robot.pose.position()) else {
            self.hold(out, CommandStatus::GoalReached);
            return;
        };
        out.waypoint_index = self.path.next_index() as u32;

        let v_fuzzy = self.speed_law(perception, robot, &scan_pose, out);
        let tracks = perception.tracks();
        let time_s = perception.header.origin_scan_time_ns as f64 * 1e-9;
        // A detour round the lanes in the way, if one pays (else the waypoint).
        let waypoint = self.route.target(
            robot.pose.position(),
            waypoint,
            &self.traffic,
            &perception.free_space,
            &scan_pose,
            time_s,
        );

        let local = self
            .steering
            .local_target(&perception.free_space, &scan_pose, waypoint);
        let v_limit = self.robot.max_wheel_speed_m_s;
        let (target, kind, v_wmr) = if self.crossing.config().enabled {
            let (nominal, nominal_kind) = match local {
                LocalTarget::Waypoint(target) => (Some(target), TargetKind::Waypoint),
                LocalTarget::Gap(target) => (Some(target), TargetKind::Gap),
                LocalTarget::Blocked => (None, TargetKind::None),
            };
            let plan = self.crossing.plan(
                robot,
                tracks,
                &perception.free_space,
                &scan_pose,
                waypoint,
                nominal,
                v_fuzzy.min(v_limit),
                self.v_top_m_s.min(v_limit),
                &self.supervisor,
                &self.traffic,
            );
            out.v_cap_m_s = plan.v_cap_m_s;
            self.last_plan = Some(plan);
            if nominal.is_none() && plan.nominal && plan.v_m_s == 0.0 {
                out.target_x_m = waypoint.x;
                out.target_y_m = waypoint.y;
                self.stop(out, CommandStatus::Blocked);
                return;
            }
            let kind = if plan.nominal {
                nominal_kind
            } else {
                TargetKind::Gap
            };
            (plan.target, kind, plan.v_m_s)
        } else {
            let (target, kind) = match local {
                LocalTarget::Waypoint(target) => (target, TargetKind::Waypoint),
                LocalTarget::Gap(target) => (target, TargetKind::Gap),
                LocalTarget::Blocked => {
                    out.target_x_m = waypoint.x;
                    out.target_y_m = waypoint.y;
                    self.stop(out, CommandStatus::Blocked);
                    return;
                }
            };
            let v_allowed = v_fuzzy.min(v_limit).max(0.0);
            let v_cap = self.supervisor.cap(robot, v_allowed);
            out.v_cap_m_s = v_cap;
            (target, kind, v_allowed.min(v_cap))
        };
        let wheels = if v_wmr < 0.0 {
            // Backing off: straight back along the heading.
            WheelCommand {
                phi_err_rad: 0.0,
                left_m_s: v_wmr,
                right_m_s: v_wmr,
            }
        } else {
            self.steering.wheels(&robot.pose, target, v_wmr)
        };
        // The supervisor's last word, on the wheel speeds themselves: an arc
        // (or a turn) must stop short of every scan point and reach too.
        let (wheels, v_safe) = self.safe_wheels(robot, wheels, v_wmr);
        if v_safe != v_wmr {
            out.v_cap_m_s = out.v_cap_m_s.min(v_safe.abs());
        }
        let v_wmr = v_safe;
        out.capped = u32::from(v_wmr < v_fuzzy);
        out.status = CommandStatus::Drive as u32;
        out.target_kind = kind as u32;
        out.target_x_m = target.x;
        out.target_y_m = target.y;
        out.v_wmr_m_s = v_wmr;
        out.phi_err_rad = wheels.phi_err_rad;
        out.left_m_s = wheels.left_m_s;
        out.right_m_s = wheels.right_m_s;
    }

    /// Collision-monitor mode (see [`crate::filter`]): one cycle that
    /// passes `request` (the outside planner's velocity, `None` when it is
    /// stale) on limited by the fuzzy speed law and the supervisor, with
    /// the same perception checks and supervisor as [`Self::step`]. Writes
    /// every field of `out` except `header.seq` and
    /// `header.publish_time_ns`; the target is the request's arc end one
    /// second ahead, for the record.
    pub fn filter_step(
        &mut self,
        perception: &TrackedObstacles,
        robot: &RobotState,
        request: Option<Motion>,
        out: &mut VelocityCommand,
    ) {
        let scan_pose = match self.check_inputs(perception, robot, out) {
            Ok(scan_pose) => scan_pose,
            Err(status) => {
                self.hold(out, status);
                return;
            }
        };
        let v_fuzzy = self.speed_law(perception, robot, &scan_pose, out);
        let Some(request) = request else {
            self.stop(out, CommandStatus::StaleRequest);
            return;
        };
        let v_limit = self.robot.max_wheel_speed_m_s;
        let v_law = v_fuzzy.min(v_limit).max(0.0);
        let v_cap = self.supervisor.cap(robot, v_law);
        out.v_cap_m_s = v_cap;
        let Some(limited) = limit_request(request, v_law.min(v_cap), &self.robot) else {
            self.stop(out, CommandStatus::Fault);
            return;
        };
        let (left_m_s, right_m_s) = limited.wheels(self.robot.wheel_base_m);
        let wheels = WheelCommand {
            phi_err_rad: 0.0,
            left_m_s,
            right_m_s,
        };
        let (wheels, v_safe) = self.safe_wheels(robot, wheels, limited.v_m_s);
        if v_safe != limited.v_m_s {
            out.v_cap_m_s = out.v_cap_m_s.min(v_safe.abs());
        }
        let pose = robot.pose;
        out.capped = u32::from(v_safe.abs() < request.v_m_s.abs());
        out.status = CommandStatus::Drive as u32;
        out.target_kind = TargetKind::None as u32;
        out.target_x_m = pose.x_m + v_safe * pose.yaw_rad.cos();
        out.target_y_m = pose.y_m + v_safe * pose.yaw_rad.sin();
        out.v_wmr_m_s = v_safe;
        out.phi_err_rad = 0.0;
        out.left_m_s = wheels.left_m_s;
        out.right_m_s = wheels.right_m_s;
    }

    /// The per-cycle fields both modes write first, and the checks of
    /// their inputs: the scan pose when perception and state are usable,
    /// else the status to hold with.
    fn check_inputs(
        &mut self,
        perception: &TrackedObstacles,
        robot: &RobotState,
        out: &mut VelocityCommand,
    ) -> Result<Pose2, CommandStatus> {
        out.header.origin_scan_seq = perception.header.origin_scan_seq;
        out.header.origin_scan_time_ns = perception.header.origin_scan_time_ns;
        out.distance_mm = perception.major.distance_mm;
        out.closing_mm_s = perception.major.closing_mm_s;
        out.v_cap_m_s = f64::INFINITY;
        out.capped = 0;
        out.waypoint_index = self.path.next_index() as u32;

        let status = match perception.perception_status() {
            PerceptionStatus::Ok => None,
            PerceptionStatus::Stale => Some(CommandStatus::StalePerception),
            PerceptionStatus::Fault => Some(CommandStatus::Fault),
        };
        let scan_pose = Pose2::new(
            perception.robot_x_m,
            perception.robot_y_m,
            perception.robot_yaw_rad,
        );
        let status = status
            .or_else(|| {
                (!robot.is_finite() || !scan_pose.is_finite()).then_some(CommandStatus::Fault)
            })
            .or_else(|| {
                self.supervisor
                    .sensor_blocked(perception)
                    .then_some(CommandStatus::SensorBlocked)
            });
        match status {
            Some(status) => Err(status),
            None => Ok(scan_pose),
        }
    }

    /// The fuzzy speed law on the major obstacle (memberships and output
    /// written to `out`), and the lanes and supervisor brought up to this
    /// perception; the law's speed, m/s.
    fn speed_law(
        &mut self,
        perception: &TrackedObstacles,
        robot: &RobotState,
        scan_pose: &Pose2,
        out: &mut VelocityCommand,
    ) -> f64 {
        let fuzzy_output = self.engine.evaluate(
            &[perception.major.distance_mm, perception.major.closing_mm_s],
            &mut self.evaluation,
        );
        self.write_memberships(out);
        let v_fuzzy = self.speed_scale * fuzzy_output;
        out.fuzzy_output = fuzzy_output;
        out.v_fuzzy_m_s = v_fuzzy;
        let tracks = perception.tracks();
        let time_s = perception.header.origin_scan_time_ns as f64 * 1e-9;
        self.traffic.update(tracks, time_s);
        self.supervisor.update(tracks, &self.traffic);
        self.supervisor
            .update_scan(&perception.free_space, scan_pose, robot.pose.position());
        v_fuzzy
    }

    /// `wheels` (for the centre speed `v_wmr_m_s`) scaled down together,
    /// keeping the curvature, to the fastest the supervisor allows (to the
    /// nearest 1/64th; zero when nothing but braking is), with the centre
    /// speed scaled alike.
    fn safe_wheels(
        &self,
        robot: &RobotState,
        wheels: WheelCommand,
        v_wmr_m_s: f64,
    ) -> (WheelCommand, f64) {
        let scaled = |scale: f64| WheelCommand {
            left_m_s: wheels.left_m_s * scale,
            right_m_s: wheels.right_m_s * scale,
            ..wheels
        };
        let safe = |scale: f64| {
            let w = scaled(scale);
            self.supervisor
                .is_safe_wheels(robot, w.left_m_s, w.right_m_s)
        };
        if safe(1.0) {
            return (wheels, v_wmr_m_s);
        }
        let (mut low, mut high) = (0.0, 1.0);
        for _ in 0..6 {
            let mid = 0.5 * (low + high);
            if safe(mid) {
                low = mid;
            } else {
                high = mid;
            }
        }
        (scaled(low), v_wmr_m_s * low)
    }

    /// Zero speed with `status`, and no fuzzy evaluation this cycle.
    fn hold(&self, out: &mut VelocityCommand, status: CommandStatus) {
        out.fuzzy_output = 0.0;
        out.v_fuzzy_m_s = 0.0;
        out.fuzzy_input_count = 0;
        out.fuzzy_output_count = 0;
        out.input_memberships = [[0.0; MAX_FUZZY_TERMS]; MAX_FUZZY_INPUTS];
        out.output_strengths = [0.0; MAX_FUZZY_TERMS];
        out.target_x_m = 0.0;
        out.target_y_m = 0.0;
        self.stop(out, status);
    }

    /// Zero speed with `status`, keeping what was computed so far.
    fn stop(&self, out: &mut VelocityCommand, status: CommandStatus) {
        out.status = status as u32;
        out.target_kind = TargetKind::None as u32;
        out.v_wmr_m_s = 0.0;
        out.phi_err_rad = 0.0;
        out.left_m_s = 0.0;
        out.right_m_s = 0.0;
    }

    fn write_memberships(&self, out: &mut VelocityCommand) {
        let mu = self.evaluation.memberships();
        out.fuzzy_input_count = self.engine.input_count() as u32;
        out.input_memberships = [[0.0; MAX_FUZZY_TERMS]; MAX_FUZZY_INPUTS];
        for (input, row) in out
            .input_memberships
            .iter_mut()
            .enumerate()
            .take(self.engine.input_count())
        {
            for (slot, &value) in row.iter_mut().zip(&mu[self.engine.term_range(input)]) {
                *slot = value as f32;
            }
        }
        let strengths = self.evaluation.strengths();
        out.fuzzy_output_count = strengths.len() as u32;
        out.output_strengths = [0.0; MAX_FUZZY_TERMS];
        for (slot, &value) in out.output_strengths.iter_mut().zip(strengths) {
            *slot = value as f32;
        }
    }
}

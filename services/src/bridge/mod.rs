//! The `bridge` process (`[bridge] enabled = true`): the set seen from
//! ROS 2, off the real-time path. It publishes the tracker's obstacle lists
//! as RViz markers, each command's speed decision, and the monitor's
//! latency figures as diagnostics, and turns a `nav_msgs/Path` or a goal
//! pose (RViz's goal tool) into a `route` for the fuzzy controller.
//!
//! | ROS topic (key) | type | direction | QoS |
//! |---|---|---|---|
//! | `bridge.markers_topic` (`/dodger/tracks`) | `visualization_msgs/MarkerArray` | out | reliable, keep last 10, volatile |
//! | `bridge.decision_topic` (`/dodger/speed_decision`) | `std_msgs/String` (JSON) | out | same |
//! | `bridge.diagnostics_topic` (`/diagnostics`) | `diagnostic_msgs/DiagnosticArray` | out | same |
//! | `bridge.path_topic` (`/dodger/path`) | `nav_msgs/Path` | in | same (reliable writers, as Nav2 and RViz are) |
//! | `bridge.goal_topic` (`/goal_pose`) | `geometry_msgs/PoseStamped` | in | same |
//!
//! It is a [`Stage`] on the runtime's [`StageLoop`] like every process:
//! woken by each obstacle list (its input) and each command (a further
//! input), by the ROS readers' descriptor (its device) and by a 10 Hz tick
//! that drains the timing topic; its ports are declared once ([`ports`]).
//! Unlike the stages on the real-time path it hands no cycle on (its loop's
//! sink keeps nothing, as the monitor's does), takes no real-time settings
//! and allocates freely (ROS messages hold strings and vectors); the stages
//! never wait for it. What it converts is in [`convert`], pure functions;
//! this module only moves messages.

pub mod convert;

use ipc_types::{RouteUpdate, StageTiming, TrackedObstacles, VelocityCommand, Zeroable, topic};
use ros2_client::{Publisher, Subscription};
use ros2_link::msgs::diagnostic::DiagnosticArray;
use ros2_link::msgs::geometry::PoseStamped;
use ros2_link::msgs::nav::Path;
use ros2_link::msgs::std_msgs::{StringMessage, Time};
use ros2_link::msgs::visualization::MarkerArray;
use ros2_link::node::{LinkError, RosNode, domain_id_from_env};
use ros2_link::qos;
use ros2_link::readiness::Readiness;
use runtime::clock::{MonotonicClock, monotonic_ns};
use runtime::cycle::CycleStats;
use runtime::ipc::{Bus, TopicPublisher, TopicSubscriber};
use runtime::stage::{Cx, NoSink, Stage, StageLoop, Tick};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use std::os::fd::BorrowedFd;

use crate::config::ServiceConfig;
use crate::config::bridge::BridgeConfig;
use crate::stage::{Ports, StageError};

/// The further input of the commands ([`Stage::further_input`]).
const COMMANDS: usize = 0;
/// The timing topic is drained this often, ns (its queue holds 256).
const DRAIN_PERIOD_NS: u64 = 100_000_000;
/// Most samples taken from one ROS reader per wake-up.
const MAX_TAKES: usize = 16;
const PATHS: usize = 1;
const GOALS: usize = 2;

/// Now since the Unix epoch, ns, as ROS stamps are.
fn system_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(u128::from(u64::MAX)) as u64)
}

/// The ROS time of the monotonic instant `then_ns`.
fn stamp_of(then_ns: u64) -> Time {
    convert::ros_time(then_ns, monotonic_ns(), system_now_ns())
}

/// The bridge's ROS side.
struct RosSide {
    readiness: Readiness,
    markers: Publisher<MarkerArray>,
    decisions: Publisher<StringMessage>,
    diagnostics: Publisher<DiagnosticArray>,
    paths: Subscription<Path>,
    goals: Subscription<PoseStamped>,
    // Last, so the readers and writers above go before their participant.
    node: RosNode,
}

impl RosSide {
    fn new(config: &BridgeConfig) -> Result<Self, LinkError> {
        let mut node = RosNode::new("dodger_bridge", domain_id_from_env()?)?;
        let q = qos::commands();
        let mut paths = node.subscription::<Path>(&config.path_topic, &q)?;
        let mut goals = node.subscription::<PoseStamped>(&config.goal_topic, &q)?;
        let readiness = Readiness::new(4)?;
        readiness.register(&mut paths, PATHS)?;
        readiness.register(&mut goals, GOALS)?;
        Ok(Self {
            readiness,
            markers: node.publisher(&config.markers_topic, &q)?,
            decisions: node.publisher(&config.decision_topic, &q)?,
            diagnostics: node.publisher(&config.diagnostics_topic, &q)?,
            paths,
            goals,
            node,
        })
    }
}

/// What the bridge counted, logged as it stops.
#[derive(Debug, Default)]
struct Counts {
    marker_arrays: u64,
    decisions: u64,
    routes: u64,
    refused_routes: u64,
    diagnostics: u64,
    /// Writes the DDS layer refused.
    dropped_writes: u64,
}

/// The bridge's topics on the bus: obstacle lists, commands and timing
/// in, routes out (ROS topics are not the bus's).
pub fn ports() -> Ports {
    Ports {
        subscribes: vec![topic::OBSTACLES, topic::CMD, topic::TIMING],
        publishes: vec![topic::ROUTE],
    }
}

/// The bridge's ports on the bus.
pub(crate) struct BusSide {
    obstacles: TopicSubscriber<TrackedObstacles>,
    commands: TopicSubscriber<VelocityCommand>,
    timing: TopicSubscriber<StageTiming>,
    routes: TopicPublisher<RouteUpdate>,
}

impl BusSide {
    /// Opens on `bus` the ports [`ports`] declares.
    pub(crate) fn open(bus: &Bus) -> Result<Self, StageError> {
        Ok(Self {
            obstacles: bus.subscriber(topic::OBSTACLES)?,
            commands: bus.subscriber(topic::CMD)?,
            timing: bus.subscriber(topic::TIMING)?,
            routes: bus.publisher(topic::ROUTE)?,
        })
    }
}

/// The bridge process's stage: the set's messages out to ROS, routes in.
pub struct BridgeStage {
    config: BridgeConfig,
    hardware_id: String,
    bus: BusSide,
    ros: RosSide,
    collector: monitor::Collector,
    ticks_per_report: u64,
    ticks: u64,
    route: Box<RouteUpdate>,
    counts: Counts,
}

impl BridgeStage {
    /// Opens the bridge's ports on `bus` and its ROS node under `config`.
    pub fn new(config: &ServiceConfig, bus: &Bus) -> Result<Self, StageError> {
        let bridge = &config.bridge;
        let bus = BusSide::open(bus)?;
        let ros = RosSide::new(bridge)?;
        tracing::info!(
            domain = ros.node.domain_id(),
            markers = %bridge.markers_topic,
            goals = %bridge.goal_topic,
            path = %bridge.path_topic,
            "ROS 2 bridge up"
        );
        Ok(Self {
            config: bridge.clone(),
            hardware_id: format!("dodger/{}", config.prefix),
            bus,
            ros,
            collector: monitor::Collector::default(),
            ticks_per_report: ((bridge.diagnostics_period_ms * 1e6) as u64 / DRAIN_PERIOD_NS)
                .max(1),
            ticks: 0,
            route: Box::new(RouteUpdate::zeroed()),
            counts: Counts::default(),
        })
    }

    /// Takes the paths and goals received and publishes each usable one
    /// as the route.
    fn take_routes(&mut self) -> Result<(), StageError> {
        take_routes(
            &mut self.ros,
            &self.config,
            &mut self.route,
            &mut self.bus.routes,
            &mut self.counts,
        )
    }
}

impl Stage for BridgeStage {
    type Error = StageError;

    fn input(&self) -> Option<&Listener<ipc::Service>> {
        Some(self.bus.obstacles.listener())
    }

    fn further_input(&self, index: usize) -> Option<&Listener<ipc::Service>> {
        (index == COMMANDS).then(|| self.bus.commands.listener())
    }

    fn tick_period_ns(&self) -> Option<u64> {
        Some(DRAIN_PERIOD_NS)
    }

    fn device(&self) -> Option<BorrowedFd<'_>> {
        Some(self.ros.readiness.fd())
    }

    fn on_input(&mut self, _cx: &mut Cx<'_>) -> Result<(), StageError> {
        self.bus.obstacles.clear_events();
        if let Some(list) = self.bus.obstacles.latest()? {
            let list = list.message();
            let stamp = stamp_of(list.header.origin_scan_time_ns);
            let markers = convert::track_markers(list, &self.config.frame_id, stamp);
            count_write(self.ros.markers.publish(markers).is_ok(), &mut self.counts);
            self.counts.marker_arrays += 1;
        }
        Ok(())
    }

    fn on_further_input(&mut self, index: usize, _cx: &mut Cx<'_>) -> Result<(), StageError> {
        if index != COMMANDS {
            return Ok(());
        }
        self.bus.commands.clear_events();
        while let Some(command) = self.bus.commands.receive()? {
            let decision = convert::speed_decision(command.message());
            let data = serde_json::to_string(&decision).unwrap_or_default();
            count_write(
                self.ros.decisions.publish(StringMessage { data }).is_ok(),
                &mut self.counts,
            );
            self.counts.decisions += 1;
        }
        Ok(())
    }

    fn on_device(&mut self, _cx: &mut Cx<'_>) -> Result<(), StageError> {
        self.ros.readiness.clear().map_err(LinkError::from)?;
        self.take_routes()
    }

    fn on_tick(&mut self, _tick: Tick, _cx: &mut Cx<'_>) -> Result<(), StageError> {
        let second = self.collector.second();
        while let Some(t) = self.bus.timing.receive()? {
            self.collector.record(t.message(), second);
        }
        self.ticks += 1;
        if self.ticks.is_multiple_of(self.ticks_per_report) {
            let report = self.collector.report();
            let array = convert::diagnostics(&report, stamp_of(monotonic_ns()), &self.hardware_id);
            count_write(
                self.ros.diagnostics.publish(array).is_ok(),
                &mut self.counts,
            );
            self.counts.diagnostics += 1;
        }
        // A backstop for a readiness edge missed.
        self.take_routes()
    }

    fn stop(&mut self, _cx: &mut Cx<'_>) -> Result<(), StageError> {
        tracing::info!(counts = ?self.counts, "bridge stopping");
        Ok(())
    }
}

/// Runs the bridge until SIGINT or SIGTERM.
pub fn run(config: &ServiceConfig) -> Result<(), StageError> {
    let bus = Bus::open(&config.prefix, "bridge")?;
    let mut stage = BridgeStage::new(config, &bus)?;
    // The bridge, a companion like the monitor, hands no cycle on (no
    // sink), so the id its counters carry is never seen.
    let stats = CycleStats::new(ipc_types::ServiceId::Monitor, DRAIN_PERIOD_NS);
    StageLoop::new(stats, None)?.run(&mut stage, &MonotonicClock, &mut NoSink)
}

fn count_write(sent: bool, counts: &mut Counts) {
    if !sent {
        counts.dropped_writes += 1;
        if counts.dropped_writes.is_power_of_two() {
            tracing::warn!(
                dropped = counts.dropped_writes,
                "writes the DDS layer refused"
            );
        }
    }
}

/// Takes the paths and goals received and publishes each usable one as
/// the route.
fn take_routes(
    ros: &mut RosSide,
    bridge: &BridgeConfig,
    route: &mut RouteUpdate,
    routes: &mut TopicPublisher<RouteUpdate>,
    counts: &mut Counts,
) -> Result<(), StageError> {
    let mut incoming = Vec::new();
    for _ in 0..MAX_TAKES {
        match ros.paths.take() {
            Ok(Some((path, _))) => incoming
                .push(convert::route_from_path(&path, &bridge.frame_id, route).map(|()| *route)),
            Ok(None) => break,
            Err(e) => tracing::warn!("a path that does not decode: {e}"),
        }
    }
    for _ in 0..MAX_TAKES {
        match ros.goals.take() {
            Ok(Some((goal, _))) => incoming
                .push(convert::route_from_goal(&goal, &bridge.frame_id, route).map(|()| *route)),
            Ok(None) => break,
            Err(e) => tracing::warn!("a goal that does not decode: {e}"),
        }
    }
    for result in incoming {
        match result {
            Ok(update) => {
                routes.publish(|out| {
                    let header = out.header;
                    *out = update;
                    out.header = header;
                })?;
                counts.routes += 1;
                tracing::info!(
                    waypoints = update.waypoint_count,
                    thinned = update.thinned,
                    goal = ?update.waypoints().last(),
                    "new route"
                );
            }
            Err(reason) => {
                counts.refused_routes += 1;
                tracing::warn!(%reason, "a route or goal refused");
            }
        }
    }
    Ok(())
}

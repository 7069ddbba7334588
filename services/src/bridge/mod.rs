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
//! It is a plain loop on the set's waiter (the obstacle and command
//! listeners, the ROS readers' descriptor, a tick that drains the timing
//! topic), not a stage: it publishes no timing of its own, takes no
//! real-time settings and allocates freely (ROS messages hold strings and
//! vectors); the stages never wait for it. What it converts is in
//! [`convert`], pure functions; this module only moves messages.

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
use runtime::clock::monotonic_ns;
use runtime::ipc::{Bus, TopicPublisher};
use runtime::ticker::Ticker;
use runtime::waiter::{Waiter, Wake};

use crate::config::ServiceConfig;
use crate::config::bridge::BridgeConfig;
use crate::stage::StageError;

const OBSTACLES: u64 = 1;
const COMMANDS: u64 = 2;
const ROS: u64 = 3;
const TICK: u64 = 4;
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

/// Runs the bridge until SIGINT or SIGTERM.
pub fn run(config: &ServiceConfig) -> Result<(), StageError> {
    let bridge = &config.bridge;
    let bus = Bus::open(&config.prefix, "bridge")?;
    let mut obstacles = bus.subscriber::<TrackedObstacles>(topic::OBSTACLES)?;
    let mut commands = bus.subscriber::<VelocityCommand>(topic::CMD)?;
    let mut timing = bus.subscriber::<StageTiming>(topic::TIMING)?;
    let mut routes: TopicPublisher<RouteUpdate> = bus.publisher(topic::ROUTE)?;
    let mut ros = RosSide::new(bridge)?;
    tracing::info!(
        domain = ros.node.domain_id(),
        markers = %bridge.markers_topic,
        goals = %bridge.goal_topic,
        path = %bridge.path_topic,
        "ROS 2 bridge up"
    );
    let mut waiter = Waiter::new()?;
    let mut ticker = Ticker::new(DRAIN_PERIOD_NS)?;
    waiter.watch(obstacles.listener(), OBSTACLES)?;
    waiter.watch(commands.listener(), COMMANDS)?;
    waiter.watch_fd(ros.readiness.fd(), ROS)?;
    waiter.watch(&ticker, TICK)?;

    let mut collector = monitor::Collector::default();
    let ticks_per_report = ((bridge.diagnostics_period_ms * 1e6) as u64 / DRAIN_PERIOD_NS).max(1);
    let hardware_id = format!("dodger/{}", config.prefix);
    let mut route = Box::new(RouteUpdate::zeroed());
    let mut counts = Counts::default();
    let mut ticks = 0u64;
    loop {
        match waiter.wait()? {
            Wake::Terminate => break,
            Wake::Ready(OBSTACLES) => {
                obstacles.clear_events();
                if let Some(list) = obstacles.latest()? {
                    let list = list.message();
                    let stamp = stamp_of(list.header.origin_scan_time_ns);
                    let markers = convert::track_markers(list, &bridge.frame_id, stamp);
                    count_write(ros.markers.publish(markers).is_ok(), &mut counts);
                    counts.marker_arrays += 1;
                }
            }
            Wake::Ready(COMMANDS) => {
                commands.clear_events();
                while let Some(command) = commands.receive()? {
                    let decision = convert::speed_decision(command.message());
                    let data = serde_json::to_string(&decision).unwrap_or_default();
                    count_write(
                        ros.decisions.publish(StringMessage { data }).is_ok(),
                        &mut counts,
                    );
                    counts.decisions += 1;
                }
            }
            Wake::Ready(ROS) => {
                ros.readiness.clear().map_err(LinkError::from)?;
                take_routes(&mut ros, bridge, &mut route, &mut routes, &mut counts)?;
            }
            Wake::Ready(TICK) => {
                let _ = ticker.take();
                let second = collector.second();
                while let Some(t) = timing.receive()? {
                    collector.record(t.message(), second);
                }
                ticks += 1;
                if ticks.is_multiple_of(ticks_per_report) {
                    let report = collector.report();
                    let array =
                        convert::diagnostics(&report, stamp_of(monotonic_ns()), &hardware_id);
                    count_write(ros.diagnostics.publish(array).is_ok(), &mut counts);
                    counts.diagnostics += 1;
                }
                // A backstop for a readiness edge missed.
                take_routes(&mut ros, bridge, &mut route, &mut routes, &mut counts)?;
            }
            Wake::Ready(_) => {}
        }
    }
    tracing::info!(?counts, "bridge stopping");
    Ok(())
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

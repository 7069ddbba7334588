//! The service set next to a ROS 2 robot, without ROS: `dodger emulate
//! ros2` is the robot (another process, another DDS participant) in the
//! paper's world, publishing `/scan` and `/odom` and driven by `/cmd_vel`;
//! the set runs `lidar.driver = "ros2"` and `actuator.backend = "ros2"`.
//! Each test has its own DDS domain (`ROS_DOMAIN_ID`) and shared-memory
//! prefix, and leaves nothing in `/dev/shm`.

mod support;

use std::sync::atomic::{AtomicU16, Ordering};
use std::time::{Duration, Instant};

use ipc_types::{ActuatorState, PerceptionStatus, StopReason, TrackedObstacles, topic};
use ros2_link::msgs::geometry::Twist;
use ros2_link::node::RosNode;
use ros2_link::qos;
use runtime::ipc::Bus;
use support::TestSet;

const ROS_UP: [&str; 5] = [
    "up",
    "--set",
    "lidar.driver=\"ros2\"",
    "--set",
    "actuator.backend=\"ros2\"",
];

const ROS_SET: [&str; 4] = [
    "--set",
    "lidar.driver=\"ros2\"",
    "--set",
    "actuator.backend=\"ros2\"",
];

/// A set with a DDS domain no other test of this run uses.
fn ros_set(name: &str) -> (TestSet, u16) {
    static NEXT: AtomicU16 = AtomicU16::new(0);
    let domain =
        1 + ((std::process::id() as u16 % 40) * 5 + NEXT.fetch_add(1, Ordering::Relaxed)) % 200;
    let mut set = TestSet::new(name);
    set.env.push(("ROS_DOMAIN_ID".into(), domain.to_string()));
    (set, domain)
}

fn emulated_robot(set: &mut TestSet, extra: &[&str]) {
    let mut args = vec![
        "emulate",
        "ros2",
        "--scenario",
        "scenarios/paper-crossing.toml",
    ];
    args.extend_from_slice(extra);
    set.spawn_companion(&args);
}

fn run_summary(set: &mut TestSet) -> (serde_json::Value, String) {
    run_summary_with(set, &[])
}

fn run_summary_with(set: &mut TestSet, extra: &[&str]) -> (serde_json::Value, String) {
    let summary_path = set.dir.path().join("summary.json");
    let path = summary_path.to_str().expect("utf-8 path").to_string();
    let mut args = vec!["run"];
    args.extend_from_slice(&ROS_SET);
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--summary-json", &path]);
    let output = set.run(&args, Duration::from_secs(120));
    let stderr = String::from_utf8_lossy(&output.stderr).to_string();
    assert!(
        output.status.success(),
        "dodger run failed: {}\n{stderr}",
        output.status
    );
    let text = std::fs::read_to_string(&summary_path).expect("summary written");
    (
        serde_json::from_str(&text).expect("summary is JSON"),
        stderr,
    )
}

#[test]
fn the_paper_scenario_over_ros2_reaches_the_goal_without_contact_of_its_making() {
    let (mut set, _) = ros_set("ros2paper");
    emulated_robot(&mut set, &[]);
    let (summary, _) = run_summary(&mut set);
    let run = &summary["run"];
    assert_eq!(run["driver"], "ros2", "{summary:#}");
    assert_eq!(run["ended_by"], "goal", "{summary:#}");
    assert_eq!(run["sim"]["goal_reached"], true, "{summary:#}");
    assert_eq!(run["sim"]["robot_fault_collisions"], 0, "{summary:#}");
    assert!(
        set.stop_companions(Duration::from_secs(5)),
        "the robot did not stop on SIGTERM"
    );
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

#[test]
fn malformed_scans_are_counted_and_dropped_and_the_robot_still_reaches_the_goal() {
    let (mut set, _) = ros_set("ros2bad");
    // Every 10th scan malformed: no beams, all NaN, a wrong increment.
    emulated_robot(&mut set, &["--malformed-every", "10"]);
    let (summary, stderr) = run_summary(&mut set);
    assert_eq!(summary["run"]["ended_by"], "goal", "{summary:#}");
    // The driver's warnings carry the running counts of what it refused.
    let malformed = stderr
        .lines()
        .filter_map(|l| l.split("malformed_scans: ").nth(1))
        .filter_map(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .filter_map(|n| n.parse::<u64>().ok())
        .max()
        .unwrap_or(0);
    assert!(
        malformed >= 3,
        "{malformed} malformed scans counted:\n{stderr}"
    );
    assert!(set.stop_companions(Duration::from_secs(5)));
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

fn wait_until(limit: Duration, mut done: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if done() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

#[test]
fn a_lost_ros_robot_is_stale_perception_and_zero_velocity_until_shutdown() {
    let (mut set, domain) = ros_set("ros2lost");
    emulated_robot(&mut set, &[]);
    set.spawn(&[&["up"][..], &ROS_SET[..]].concat());
    // The test listens to /cmd_vel as the base does.
    let mut node = RosNode::new("test_listener", domain).expect("node");
    let cmd_vel = node
        .subscription::<Twist>("/cmd_vel", &qos::commands())
        .expect("reader");
    let bus = Bus::open(&set.prefix, "test").expect("bus");
    let mut actuator = bus
        .subscriber::<ActuatorState>(topic::ACTUATOR)
        .expect("actuator");
    let mut obstacles = bus
        .subscriber::<TrackedObstacles>(topic::OBSTACLES)
        .expect("obstacles");

    let driving = wait_until(Duration::from_secs(30), || {
        let mut fast = false;
        while let Ok(Some((t, _))) = cmd_vel.take() {
            fast = t.linear.x > 0.2;
        }
        fast
    });
    assert!(driving, "no forward velocity on /cmd_vel");
    set.kill_companions();

    let (mut stale, mut stopped) = (false, false);
    let lost = wait_until(Duration::from_secs(3), || {
        while let Ok(Some(o)) = obstacles.receive() {
            stale |= PerceptionStatus::from_code(o.message().status) == PerceptionStatus::Stale;
        }
        while let Ok(Some(a)) = actuator.receive() {
            let s = a.message();
            stopped = s.applied_left_m_s == 0.0
                && s.applied_right_m_s == 0.0
                && StopReason::from_code(s.stop_reason) != StopReason::None;
        }
        stale && stopped
    });
    assert!(lost, "stale perception {stale}, wheels stopped {stopped}");
    // From now on only zero velocities go out.
    while cmd_vel.take().ok().flatten().is_some() {}
    let mut zeros = 0;
    wait_until(Duration::from_millis(500), || {
        while let Ok(Some((t, _))) = cmd_vel.take() {
            assert_eq!(t, Twist::default(), "a moving velocity after the loss");
            zeros += 1;
        }
        false
    });
    assert!(zeros > 10, "{zeros} zero velocities in 0.5 s");
    drop((actuator, obstacles, bus));
    assert!(
        set.stop(Duration::from_secs(10)),
        "the launcher did not stop on SIGTERM"
    );
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

/// What the base saw on `/cmd_vel` during a run.
#[derive(Debug, Default)]
struct VelocitySeen {
    count: u64,
    fastest_m_s: f64,
    largest_turn_rad_s: f64,
    /// Velocities below half the planner's after one at its speed.
    slowed: u64,
}

/// Listens to `/cmd_vel` on `domain` until `stop`, on its own thread.
fn watch_cmd_vel(
    domain: u16,
    planner_m_s: f64,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> std::thread::JoinHandle<VelocitySeen> {
    std::thread::spawn(move || {
        let mut node = RosNode::new("test_base", domain).expect("node");
        let cmd_vel = node
            .subscription::<Twist>("/cmd_vel", &qos::commands())
            .expect("reader");
        let mut seen = VelocitySeen::default();
        let mut at_speed = false;
        while !stop.load(Ordering::Relaxed) {
            while let Ok(Some((t, _))) = cmd_vel.take() {
                seen.count += 1;
                seen.fastest_m_s = seen.fastest_m_s.max(t.linear.x.abs());
                seen.largest_turn_rad_s = seen.largest_turn_rad_s.max(t.angular.z.abs());
                at_speed |= t.linear.x > 0.9 * planner_m_s;
                if at_speed && t.linear.x < 0.5 * planner_m_s {
                    seen.slowed += 1;
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        seen
    })
}

#[test]
fn filter_mode_passes_the_planners_velocity_on_never_faster_and_slows_for_the_walker() {
    let (mut set, domain) = ros_set("ros2filter");
    // The planner: 0.7 m/s straight ahead, through the walker's lane, at 20 Hz.
    let planner_m_s = 0.7;
    emulated_robot(&mut set, &["--cmd-vel-in", "0.7"]);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watcher = watch_cmd_vel(domain, planner_m_s, std::sync::Arc::clone(&stop));
    let (summary, _) = run_summary_with(&mut set, &["--set", "controller.mode=\"filter\""]);
    stop.store(true, Ordering::Relaxed);
    let seen = watcher.join().expect("watcher");
    let run = &summary["run"];
    assert_eq!(run["ended_by"], "goal", "{summary:#}");
    assert_eq!(run["sim"]["robot_fault_collisions"], 0, "{summary:#}");
    assert!(seen.count > 100, "{seen:?}");
    assert!(
        seen.fastest_m_s <= planner_m_s + 1e-9 && seen.largest_turn_rad_s == 0.0,
        "faster than asked, or turning: {seen:?}"
    );
    assert!(seen.slowed > 0, "never slowed for the walker: {seen:?}");
    assert!(set.stop_companions(Duration::from_secs(5)));
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

#[test]
fn filter_mode_stops_when_the_planner_falls_silent() {
    let (mut set, _) = ros_set("ros2silent");
    // A robot but no planner: every request is missing, so nothing moves.
    emulated_robot(&mut set, &[]);
    set.spawn(&[&ROS_UP[..], &["--set", "controller.mode=\"filter\""][..]].concat());
    let bus = Bus::open(&set.prefix, "test").expect("bus");
    let mut commands = bus
        .subscriber::<ipc_types::VelocityCommand>(topic::CMD)
        .expect("cmd");
    let mut stale = 0;
    let mut moving = 0;
    wait_until(Duration::from_secs(20), || {
        while let Ok(Some(c)) = commands.receive() {
            let c = c.message();
            if c.command_status() == ipc_types::CommandStatus::StaleRequest {
                stale += 1;
            }
            if c.left_m_s != 0.0 || c.right_m_s != 0.0 {
                moving += 1;
            }
        }
        stale >= 20
    });
    assert!(stale >= 20, "{stale} stale-request commands");
    assert_eq!(moving, 0, "commands that move the wheels without a planner");
    drop((commands, bus));
    assert!(set.stop(Duration::from_secs(10)));
    assert!(set.stop_companions(Duration::from_secs(5)));
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

/// `dodger up` over ROS 2 with the bridge on.
fn start_with_bridge(set: &mut TestSet) {
    set.spawn(&[&ROS_UP[..], &["--set", "bridge.enabled=true"][..]].concat());
}

#[test]
fn the_bridge_shows_every_track_as_a_marker_with_the_speed_decision_and_diagnostics() {
    use ros2_link::msgs::diagnostic::DiagnosticArray;
    use ros2_link::msgs::std_msgs::StringMessage;
    use ros2_link::msgs::visualization::MarkerArray;
    use std::collections::BTreeSet;

    let (mut set, domain) = ros_set("ros2markers");
    emulated_robot(&mut set, &[]);
    start_with_bridge(&mut set);
    let mut node = RosNode::new("test_rviz", domain).expect("node");
    let markers = node
        .subscription::<MarkerArray>("/dodger/tracks", &qos::commands())
        .expect("markers");
    let decisions = node
        .subscription::<StringMessage>("/dodger/speed_decision", &qos::commands())
        .expect("decisions");
    let diagnostics = node
        .subscription::<DiagnosticArray>("/diagnostics", &qos::commands())
        .expect("diagnostics");
    let bus = Bus::open(&set.prefix, "test").expect("bus");
    let mut obstacles = bus
        .subscriber::<TrackedObstacles>(topic::OBSTACLES)
        .expect("obstacles");

    let mut lists: Vec<BTreeSet<u32>> = Vec::new();
    let mut arrays: Vec<(BTreeSet<u32>, bool)> = Vec::new();
    let (mut reasons, mut latency_rows) = (BTreeSet::new(), 0);
    wait_until(Duration::from_secs(25), || {
        while let Ok(Some(list)) = obstacles.receive() {
            lists.push(list.message().tracks().iter().map(|t| t.id).collect());
        }
        while let Ok(Some((array, _))) = markers.take() {
            let discs = array.markers.iter().filter(|m| m.ns == "dodger_tracks");
            let major = discs.clone().any(|m| m.color.r == 1.0 && m.color.g < 0.2);
            arrays.push((discs.map(|m| m.id as u32).collect(), major));
        }
        while let Ok(Some((decision, _))) = decisions.take() {
            let json: serde_json::Value =
                serde_json::from_str(&decision.data).expect("the decision is JSON");
            assert!(json["v_fuzzy_m_s"].is_number(), "{json}");
            reasons.insert(json["reason"].as_str().expect("a reason").to_string());
        }
        while let Ok(Some((array, _))) = diagnostics.take() {
            latency_rows += array
                .status
                .iter()
                .filter(|s| s.name.contains("sensor-to-actuator"))
                .count();
        }
        arrays.len() >= 100 && latency_rows > 0 && reasons.len() >= 2
    });
    let matching = arrays.iter().filter(|(ids, _)| lists.contains(ids)).count();
    assert!(
        arrays.len() >= 100 && matching * 10 >= arrays.len() * 9,
        "{matching} of {} marker arrays have a disc per track of some obstacle list ({} lists)",
        arrays.len(),
        lists.len()
    );
    assert!(
        arrays.iter().any(|(ids, major)| !ids.is_empty() && *major),
        "no major obstacle highlighted"
    );
    assert!(reasons.contains("fuzzy"), "reasons {reasons:?}");
    assert!(latency_rows > 0, "no sensor-to-actuator diagnostics");
    drop((obstacles, bus));
    assert!(set.stop(Duration::from_secs(10)));
    assert!(set.stop_companions(Duration::from_secs(5)));
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

#[test]
fn a_goal_sent_mid_run_makes_the_robot_go_there() {
    use ipc_types::{CommandStatus, Odometry, RouteUpdate, VelocityCommand};
    use ros2_link::msgs::geometry::PoseStamped;
    use ros2_link::msgs::std_msgs::Header;

    let (mut set, domain) = ros_set("ros2goal");
    emulated_robot(&mut set, &[]);
    start_with_bridge(&mut set);
    let mut node = RosNode::new("test_rviz_goal", domain).expect("node");
    let goals = node
        .publisher::<PoseStamped>("/goal_pose", &qos::commands())
        .expect("goal writer");
    let bus = Bus::open(&set.prefix, "test").expect("bus");
    let mut odometry = bus.subscriber::<Odometry>(topic::ODOM).expect("odom");
    let mut routes = bus.subscriber::<RouteUpdate>(topic::ROUTE).expect("route");
    let mut commands = bus.subscriber::<VelocityCommand>(topic::CMD).expect("cmd");
    let mut position = (0.0, 0.0);
    let mut furthest_x: f64 = 0.0;
    let mut track = |odometry: &mut runtime::ipc::TopicSubscriber<Odometry>| {
        while let Ok(Some(o)) = odometry.receive() {
            position = (o.message().x_m, o.message().y_m);
            furthest_x = furthest_x.max(position.0);
        }
        (position, furthest_x)
    };
    // The robot sets off for the configured goal, 6 m ahead.
    assert!(
        wait_until(Duration::from_secs(30), || track(&mut odometry).0.0 > 0.3),
        "the robot did not set off"
    );
    // RViz's goal tool: one pose, behind and to the right of the walker's lane.
    let goal = (1.5, -1.2);
    let mut message = PoseStamped {
        header: Header {
            frame_id: "odom".into(),
            ..Header::default()
        },
        ..PoseStamped::default()
    };
    message.pose.position.x = goal.0;
    message.pose.position.y = goal.1;
    let taken = wait_until(Duration::from_secs(10), || {
        let _ = goals.publish(message.clone());
        std::thread::sleep(Duration::from_millis(200));
        matches!(routes.receive(), Ok(Some(r)) if r.message().waypoints() == [[goal.0, goal.1]])
    });
    assert!(taken, "the goal never became the route");
    let mut reached = false;
    wait_until(Duration::from_secs(30), || {
        let ((x, y), _) = track(&mut odometry);
        while let Ok(Some(c)) = commands.receive() {
            reached |= c.message().command_status() == CommandStatus::GoalReached
                && (x - goal.0).hypot(y - goal.1) < 0.3;
        }
        reached
    });
    let ((x, y), furthest) = track(&mut odometry);
    assert!(reached, "not at the goal: at ({x:.2}, {y:.2})");
    assert!(
        furthest < 2.5,
        "went on towards the old goal: x {furthest:.2}"
    );
    drop((odometry, routes, commands, bus));
    assert!(set.stop(Duration::from_secs(10)));
    assert!(set.stop_companions(Duration::from_secs(5)));
    assert!(set.wait_for_no_processes(Duration::from_secs(5)).is_empty());
    set.assert_no_shm_left();
}

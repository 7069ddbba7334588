//! `dodger emulate ros2`: a ROS 2 robot for the set's `ros2` driver and
//! backend, in another process and over DDS as a real one would be. It
//! hosts the simulated world of a scenario (the sim driver's own,
//! [`SimWorld`], on the set's shared memory, so the launcher sees the
//! episode's status), publishes its scans as `sensor_msgs/LaserScan` on
//! `/scan` and the odometry its wheels measure as `nav_msgs/Odometry` on
//! `/odom`, and drives its wheels with the `geometry_msgs/Twist` it
//! receives on `/cmd_vel`.
//!
//! As a real base does, it stops the wheels when no velocity arrives for
//! [`services::drivers::sim::MOTOR_TIMEOUT_NS`]. With `--malformed-every N`
//! every N-th scan is replaced by a malformed one (no beams, all NaN, a
//! wrong angle increment, in turn), for the tests of the driver's checks.
//!
//! With `--cmd-vel-in V` it is also the outside planner of filter mode: it
//! publishes a constant `geometry_msgs/Twist` of `V` m/s straight ahead on
//! `/cmd_vel_in` every [`PLANNER_PERIOD_NS`], as a planner or joystick
//! would.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use clap::Args;
use controller::odometry::OdometryIntegrator;
use ipc_types::{LaserScan, WheelSpeeds, Zeroable, topic};
use lidar_driver_sim::{Scenario, World};
use ros2_link::msgs::geometry::{Quaternion, Twist};
use ros2_link::msgs::nav::Odometry as RosOdometry;
use ros2_link::msgs::sensor::LaserScan as RosScan;
use ros2_link::msgs::std_msgs::{Header, Time};
use ros2_link::node::{RosNode, domain_id_from_env};
use ros2_link::qos;
use runtime::clock::monotonic_ns;
use runtime::ipc::Bus;
use runtime::logging;
use runtime::waiter::{self, Termination};
use services::drivers::sim::SimWorld;

/// Odometry is published at most this often, ns (a base's usual 50 Hz).
const ODOMETRY_PERIOD_NS: u64 = 20_000_000;

/// The planner's velocity goes out this often, ns (20 Hz, as Nav2's
/// controller server sends).
pub const PLANNER_PERIOD_NS: u64 = 50_000_000;

/// `dodger emulate ros2`
#[derive(Debug, Args)]
pub struct EmulateRos2Args {
    /// The scenario whose world the robot lives in.
    #[arg(long, value_name = "F")]
    pub scenario: PathBuf,
    /// The shared-memory prefix of the set (for the episode's status).
    #[arg(long, default_value = ipc_types::topic::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Replace every N-th scan by a malformed one (0: never).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub malformed_every: u64,
    /// Also be a planner sending this forward speed on `/cmd_vel_in`, m/s
    /// (the set's filter mode).
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub cmd_vel_in: Option<f64>,
}

/// Now on the system clock, as a ROS 2 driver stamps.
fn system_time() -> Time {
    let since_epoch = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    Time::from_ns(since_epoch.as_nanos().min(u128::from(u64::MAX)) as u64)
}

/// The set's scan as a ROS message; the `n`-th malformed one instead when
/// `malformed` is `Some(n)`.
fn ros_scan(scan: &LaserScan, malformed: Option<u64>) -> RosScan {
    let ranges = scan.ranges();
    let increment = scan.angle_increment_rad;
    let mut message = RosScan {
        header: Header {
            stamp: system_time(),
            frame_id: "laser".into(),
        },
        angle_min: scan.angle_min_rad,
        angle_max: scan.angle_min_rad + increment * (ranges.len().max(1) - 1) as f32,
        angle_increment: increment,
        time_increment: 0.0,
        scan_time: scan.scan_period_s,
        range_min: scan.range_min_m,
        range_max: scan.range_max_m,
        ranges: ranges.to_vec(),
        intensities: Vec::new(),
    };
    match malformed.map(|n| n % 3) {
        Some(0) => message.ranges.clear(),
        Some(1) => message.ranges.fill(f32::NAN),
        Some(_) => message.angle_increment *= 3.0,
        None => {}
    }
    message
}

/// Runs the emulated robot until SIGINT or SIGTERM.
pub fn ros2(args: &EmulateRos2Args) -> Result<()> {
    waiter::block_termination_signals()?;
    let _log = logging::init(super::log_level());
    let mut termination = Termination::new()?;
    let scenario = Scenario::load(&args.scenario)?;
    let robot = scenario.robot.params();
    let bus = Bus::open(&args.prefix, "ros2-emulator")?;
    let mut world = SimWorld::new(&scenario, &bus)?;
    let mut wheel_commands = bus.publisher::<WheelSpeeds>(topic::SIM_WHEEL_CMD)?;
    let mut wheel_state = bus.subscriber::<WheelSpeeds>(topic::SIM_WHEEL_STATE)?;

    let mut node = RosNode::new("emulated_robot", domain_id_from_env()?)?;
    let scans_out = node.publisher::<RosScan>("/scan", &qos::sensor_data())?;
    let odometry_out = node.publisher::<RosOdometry>("/odom", &qos::commands())?;
    let cmd_vel = node.subscription::<Twist>("/cmd_vel", &qos::commands())?;
    let planner = match args.cmd_vel_in {
        Some(v) if v.is_finite() => {
            Some((node.publisher::<Twist>("/cmd_vel_in", &qos::commands())?, v))
        }
        Some(v) => anyhow::bail!("--cmd-vel-in {v}: allowed is a finite speed, m/s"),
        None => None,
    };
    let mut last_planner_ns = 0;
    tracing::info!(
        domain = node.domain_id(),
        scenario = %scenario.name,
        "emulated ROS 2 robot ready"
    );

    let mut integrator = OdometryIntegrator::new(scenario.robot.start_pose(), robot.wheel_base_m);
    let mut last_wheel_ns: Option<u64> = None;
    let mut last_odometry_ns = 0;
    let mut velocity: Option<(Twist, u64)> = None;
    let mut scan = Box::new(LaserScan::zeroed());
    let mut scans = 0u64;
    let half_base = 0.5 * robot.wheel_base_m;
    while !termination.requested() {
        let now = monotonic_ns();
        if let Some((publisher, v)) = &planner
            && now.saturating_sub(last_planner_ns) >= PLANNER_PERIOD_NS
        {
            last_planner_ns = now;
            if publisher.publish(Twist::planar(*v, 0.0)).is_err() {
                tracing::warn!("a planner velocity could not be written");
            }
        }
        while let Ok(Some((twist, _))) = cmd_vel.take() {
            velocity = Some((twist, now));
        }
        // The wheels follow the newest velocity, stamped when it arrived:
        // the world's motors stop it when it gets old.
        if let Some((twist, arrived_ns)) = velocity {
            let (v, omega) = (twist.linear.x, twist.angular.z);
            wheel_commands.publish(|w| {
                w.stamp_ns = arrived_ns;
                w.left_m_s = v - omega * half_base;
                w.right_m_s = v + omega * half_base;
            })?;
        }
        world.advance(now, |world: &mut World, _origin| {
            world.scan(&mut scan);
            scans += 1;
            let malformed = (args.malformed_every > 0
                && scans.is_multiple_of(args.malformed_every))
            .then(|| scans / args.malformed_every);
            if scans_out.publish(ros_scan(&scan, malformed)).is_err() {
                tracing::warn!("a scan could not be written");
            }
            Ok(())
        })?;
        while let Some(sample) = wheel_state.receive()? {
            let w = sample.message();
            if let Some(last) = last_wheel_ns {
                integrator.update(
                    w.left_m_s,
                    w.right_m_s,
                    w.stamp_ns.saturating_sub(last) as f64 * 1e-9,
                );
            }
            last_wheel_ns = Some(w.stamp_ns);
        }
        if now.saturating_sub(last_odometry_ns) >= ODOMETRY_PERIOD_NS {
            last_odometry_ns = now;
            let state = integrator.state();
            let mut odometry = RosOdometry {
                header: Header {
                    stamp: system_time(),
                    frame_id: "odom".into(),
                },
                child_frame_id: "base_link".into(),
                ..RosOdometry::default()
            };
            odometry.pose.pose.position.x = state.pose.x_m;
            odometry.pose.pose.position.y = state.pose.y_m;
            odometry.pose.pose.orientation = Quaternion::from_yaw(state.pose.yaw_rad);
            odometry.twist.twist = Twist::planar(state.v_m_s, state.omega_rad_s);
            if odometry_out.publish(odometry).is_err() {
                tracing::warn!("an odometry could not be written");
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    tracing::info!(scans, "stopping");
    drop(world);
    drop(wheel_commands);
    drop(wheel_state);
    drop(bus);
    let _ = runtime::ipc::remove_global_segment_if_unused(&args.prefix);
    Ok(())
}

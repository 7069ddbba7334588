//! Hostile input to the whole per-scan pipeline (tracker and velocity
//! controller chained, as the lockstep simulation runs them): broken ranges,
//! broken scan geometry, a corrupted beam count, time that stands still,
//! steps back or jumps, odometry that teleports, and random everything.
//!
//! Whatever comes in: nothing panics, every number that goes out is finite
//! (but `v_cap_m_s`, which is `+inf` when nothing caps the speed, as
//! `VelocityCommand` documents), the wheels stay within the robot's limit,
//! and a scan the tracker cannot use stops them.
//!
//! The tracker's own reaction to most of these inputs is tested in
//! `tracking.rs` (fault output, state unchanged); here the point is what
//! reaches the wheels.

mod support;

use std::f64::consts::{FRAC_PI_2, TAU};

use controller::geometry::{Pose2, RobotState};
use controller::pipeline::{ControllerConfig, Pipeline, ScanController};
use controller::robot::RobotParams;
use ipc_types::{
    CommandStatus, LaserScan, MAX_BEAMS, PerceptionStatus, TrackedObstacles, VelocityCommand,
    Zeroable,
};
use nalgebra::Point2;
use proptest::prelude::*;
use support::{Disc, Lidar, World, wall};

/// The goal of every pipeline here: 6 m ahead of the robot's start.
const GOAL: [f64; 2] = [6.0, 0.0];

fn pipeline_for(robot: RobotParams) -> Pipeline {
    let config = ControllerConfig::default();
    let velocity = config
        .velocity(robot, std::path::Path::new("."), "<test>")
        .expect("the default configuration is valid");
    Pipeline::new(config.tracking, velocity, &[Point2::new(GOAL[0], GOAL[1])])
}

fn pipeline() -> Pipeline {
    pipeline_for(RobotParams::default())
}

/// The two messages one step writes.
struct Outputs {
    obstacles: Box<TrackedObstacles>,
    command: Box<VelocityCommand>,
}

impl Outputs {
    fn new() -> Self {
        Self {
            obstacles: Box::new(TrackedObstacles::zeroed()),
            command: Box::new(VelocityCommand::zeroed()),
        }
    }

    fn step(&mut self, pipeline: &mut Pipeline, scan: &LaserScan, robot: &RobotState) {
        pipeline.step(scan, robot, &mut self.obstacles, &mut self.command);
    }

    fn perception(&self) -> PerceptionStatus {
        self.obstacles.perception_status()
    }

    fn status(&self) -> CommandStatus {
        self.command.command_status()
    }

    fn wheels(&self) -> (f64, f64) {
        (self.command.left_m_s, self.command.right_m_s)
    }
}

/// Everything the outputs promise, whatever the input; the first broken
/// promise, if any.
fn broken_promise(out: &Outputs, max_wheel_speed_m_s: f64) -> Option<String> {
    let o = &*out.obstacles;
    let c = &*out.command;
    let mut numbers = vec![
        ("robot_x_m", o.robot_x_m),
        ("robot_y_m", o.robot_y_m),
        ("robot_yaw_rad", o.robot_yaw_rad),
        ("dt_s", o.dt_s),
        ("major.distance_mm", o.major.distance_mm),
        ("major.closing_mm_s", o.major.closing_mm_s),
        ("major.raw_distance_m", o.major.raw_distance_m),
        ("major.predicted_distance_m", o.major.predicted_distance_m),
        ("v_wmr_m_s", c.v_wmr_m_s),
        ("phi_err_rad", c.phi_err_rad),
        ("left_m_s", c.left_m_s),
        ("right_m_s", c.right_m_s),
        ("fuzzy_output", c.fuzzy_output),
        ("v_fuzzy_m_s", c.v_fuzzy_m_s),
        ("distance_mm", c.distance_mm),
        ("closing_mm_s", c.closing_mm_s),
        ("target_x_m", c.target_x_m),
        ("target_y_m", c.target_y_m),
    ];
    for t in o.tracks() {
        numbers.extend([
            ("track.x_m", t.x_m),
            ("track.y_m", t.y_m),
            ("track.vx_m_s", t.vx_m_s),
            ("track.vy_m_s", t.vy_m_s),
            ("track.radius_m", t.radius_m),
            ("track.predicted_x_m", t.predicted_x_m),
            ("track.predicted_y_m", t.predicted_y_m),
        ]);
    }
    let fs = &o.free_space;
    let singles = [
        fs.angle_min_rad,
        fs.angle_increment_rad,
        fs.range_max_m,
        fs.sensor_x_m,
        fs.sensor_y_m,
        fs.sensor_yaw_rad,
    ];
    numbers.extend(
        singles
            .iter()
            .map(|&v| ("free_space geometry", f64::from(v))),
    );
    numbers.extend(
        fs.ranges()
            .iter()
            .map(|&v| ("free_space range", f64::from(v))),
    );
    numbers.extend(
        c.input_memberships
            .iter()
            .flatten()
            .chain(&c.output_strengths)
            .map(|&v| ("membership or strength", f64::from(v))),
    );
    if let Some((name, value)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
        return Some(format!("{name} = {value}"));
    }
    // +inf is "no cap"; NaN or -inf would be a bug.
    if c.v_cap_m_s.is_nan() || c.v_cap_m_s < 0.0 {
        return Some(format!("v_cap_m_s = {}", c.v_cap_m_s));
    }
    // Negative when the crossing planner backs off.
    if !(-max_wheel_speed_m_s..=max_wheel_speed_m_s).contains(&c.v_wmr_m_s) {
        return Some(format!("v_wmr_m_s = {} out of limits", c.v_wmr_m_s));
    }
    // Scaling both wheels down to the limit can round one a unit in the last
    // place above it (0.30000000000000004 for 0.3, found by this test); the
    // actuator accepts 0.1 % over the limit, so only more than rounding counts.
    let limit = max_wheel_speed_m_s * (1.0 + 1e-12);
    let (left, right) = out.wheels();
    if left.abs() > limit || right.abs() > limit {
        return Some(format!(
            "wheels ({left}, {right}) over {max_wheel_speed_m_s}"
        ));
    }
    let stopped = left == 0.0 && right == 0.0 && c.v_wmr_m_s == 0.0;
    if out.perception() != PerceptionStatus::Ok
        && !(stopped && out.status() != CommandStatus::Drive)
    {
        return Some(format!(
            "perception {:?} but command {:?} with wheels ({left}, {right})",
            out.perception(),
            out.status()
        ));
    }
    if out.status() != CommandStatus::Drive && !stopped {
        return Some(format!(
            "command {:?} with wheels ({left}, {right})",
            out.status()
        ));
    }
    None
}

fn assert_promises_kept(out: &Outputs) {
    let max = RobotParams::default().max_wheel_speed_m_s;
    if let Some(broken) = broken_promise(out, max) {
        panic!("{broken}");
    }
}

/// A robot driving towards the goal between two walls, a parked box-sized
/// disc beside its path: a scene in which it drives at a good speed.
fn corridor() -> World {
    let mut world = World::new();
    world.drive = support::Drive::straight(0.3);
    world.walls.push(wall(-1.0, 2.0, 8.0, 2.0));
    world.walls.push(wall(-1.0, -2.0, 8.0, -2.0));
    world.discs.push(Disc::parked(3.0, 1.2, 0.2));
    world
}

/// Runs `scans` scans of `world` through `pipeline`, checking every output.
fn drive(world: &World, pipeline: &mut Pipeline, out: &mut Outputs, scans: std::ops::Range<u64>) {
    for k in scans {
        let (scan, robot) = world.scan(k);
        out.step(pipeline, &scan, &robot);
        assert_promises_kept(out);
    }
}

/// The corridor driven for 12 scans: the robot is moving when this returns.
fn driving() -> (World, Pipeline, Outputs) {
    let world = corridor();
    let mut pipeline = pipeline();
    let mut out = Outputs::new();
    drive(&world, &mut pipeline, &mut out, 0..12);
    assert_eq!(out.status(), CommandStatus::Drive);
    assert!(out.command.v_wmr_m_s > 0.1, "{}", out.command.v_wmr_m_s);
    (world, pipeline, out)
}

/// Checks that `out` is the safe stop for an unusable scan.
fn assert_fault_stop(out: &Outputs) {
    assert_promises_kept(out);
    assert_eq!(out.perception(), PerceptionStatus::Fault);
    assert_eq!(out.status(), CommandStatus::Fault);
    assert_eq!(out.wheels(), (0.0, 0.0));
}

// --- Ranges ---------------------------------------------------------------

#[test]
fn nan_inf_negative_and_over_range_readings_are_invalid_beams_and_the_robot_drives_on() {
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    let hostile = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1.0, 50.0];
    let count = scan.beam_count as usize;
    let mut replaced = 0;
    for (i, r) in scan.ranges_m[..count].iter_mut().enumerate() {
        // Only beams that saw nothing, so the scene itself is unchanged.
        if !r.is_finite() && i % 2 == 0 {
            *r = hostile[i % hostile.len()];
            replaced += 1;
        }
    }
    assert!(replaced > 50, "{replaced}");
    out.step(&mut pipeline, &scan, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.perception(), PerceptionStatus::Ok);
    assert!(out.obstacles.invalid_beams >= replaced);
    assert_eq!(out.obstacles.near_beams, 0);
    assert_eq!(out.status(), CommandStatus::Drive);
}

#[test]
fn a_few_zero_readings_count_as_near_beams_and_the_robot_drives_on() {
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    // 10 % of the beams, below the supervisor's 25 % "covered sensor" share.
    for r in scan.ranges_m[..scan.beam_count as usize]
        .iter_mut()
        .step_by(10)
    {
        *r = 0.0;
    }
    out.step(&mut pipeline, &scan, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.obstacles.near_beams, 36);
    assert_eq!(out.status(), CommandStatus::Drive);
}

#[test]
fn a_scan_of_only_zero_readings_holds_the_robot_as_sensor_blocked() {
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.set_ranges(&[0.0; 360]);
    out.step(&mut pipeline, &scan, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.perception(), PerceptionStatus::Ok);
    assert_eq!(out.obstacles.near_beams, 360);
    assert_eq!(out.status(), CommandStatus::SensorBlocked);
    assert_eq!(out.wheels(), (0.0, 0.0));
}

#[test]
fn a_scan_of_only_dropouts_is_read_as_open_space_and_the_robot_drives_on() {
    // What the code does today, recorded so that a change is deliberate: a
    // NaN reading is a dropout, and a beam without a valid return counts as
    // free up to range_max, so a scan of nothing but dropouts looks empty.
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.set_ranges(&[f32::NAN; 360]);
    out.step(&mut pipeline, &scan, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.perception(), PerceptionStatus::Ok);
    assert_eq!(out.obstacles.invalid_beams, 360);
    assert!(
        out.obstacles
            .free_space
            .ranges()
            .iter()
            .all(|&r| r == scan.range_max_m)
    );
    assert_eq!(out.status(), CommandStatus::Drive);
}

#[test]
fn a_scan_with_no_beams_is_read_as_open_space_and_the_robot_drives_on() {
    // Recorded as it is, like the scan of dropouts above: no beam, no
    // obstacle, and the steering finds its line to the waypoint free.
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.set_ranges(&[]);
    out.step(&mut pipeline, &scan, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.perception(), PerceptionStatus::Ok);
    assert_eq!(out.obstacles.free_space.beam_count, 0);
    assert_eq!(out.status(), CommandStatus::Drive);
}

// --- Beam count -----------------------------------------------------------

#[test]
fn a_beam_count_corrupted_above_capacity_is_read_as_max_beams() {
    let mut world = corridor();
    world.lidar = Lidar::full_turn(MAX_BEAMS);
    let mut pipeline = pipeline();
    let mut out = Outputs::new();
    drive(&world, &mut pipeline, &mut out, 0..3);
    let (mut scan, robot) = world.scan(3);
    scan.beam_count = u32::MAX;
    assert_eq!(scan.ranges().len(), MAX_BEAMS);
    out.step(&mut pipeline, &scan, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.perception(), PerceptionStatus::Ok);
    assert_eq!(out.obstacles.free_space.beam_count as usize, MAX_BEAMS);
}

#[test]
fn a_beam_count_corrupted_above_capacity_whose_beams_span_more_than_a_turn_stops_the_wheels() {
    // 360 beams of 1 degree, with the count corrupted: 2048 degrees of beams.
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.beam_count = u32::MAX;
    out.step(&mut pipeline, &scan, &robot);
    assert_fault_stop(&out);
}

// --- Scan geometry --------------------------------------------------------

#[test]
fn a_zero_angle_increment_stops_the_wheels() {
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.angle_increment_rad = 0.0;
    out.step(&mut pipeline, &scan, &robot);
    assert_fault_stop(&out);
}

#[test]
fn a_nan_angle_increment_stops_the_wheels() {
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.angle_increment_rad = f32::NAN;
    out.step(&mut pipeline, &scan, &robot);
    assert_fault_stop(&out);
}

#[test]
fn the_robot_drives_again_on_the_first_good_scan_after_a_bad_one() {
    let (world, mut pipeline, mut out) = driving();
    let (mut bad, robot) = world.scan(12);
    bad.angle_increment_rad = f32::NAN;
    out.step(&mut pipeline, &bad, &robot);
    assert_fault_stop(&out);
    let (good, robot) = world.scan(13);
    out.step(&mut pipeline, &good, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.status(), CommandStatus::Drive);
    assert!(out.command.v_wmr_m_s > 0.0);
}

// --- Time -----------------------------------------------------------------

#[test]
fn a_scan_with_the_previous_scans_time_stops_the_wheels() {
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.header.origin_scan_time_ns = world.scan(11).0.header.origin_scan_time_ns;
    out.step(&mut pipeline, &scan, &robot);
    assert_fault_stop(&out);
}

#[test]
fn a_scan_time_going_backwards_stops_the_wheels() {
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.header.origin_scan_time_ns = world.scan(2).0.header.origin_scan_time_ns;
    out.step(&mut pipeline, &scan, &robot);
    assert_fault_stop(&out);
}

#[test]
fn a_clock_jump_forward_restarts_the_tracks_and_the_robot_drives_on() {
    let (world, mut pipeline, mut out) = driving();
    let ids_before: Vec<u32> = out.obstacles.tracks().iter().map(|t| t.id).collect();
    let (mut scan, robot) = world.scan(12);
    scan.header.origin_scan_time_ns += 3_600_000_000_000; // an hour late
    out.step(&mut pipeline, &scan, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.perception(), PerceptionStatus::Ok);
    assert_eq!(out.obstacles.dt_s, 0.0);
    assert!(out.obstacles.track_count > 0);
    for track in out.obstacles.tracks() {
        assert!(!ids_before.contains(&track.id), "{track:?}");
        assert_eq!(track.age_scans, 0);
        assert!(!track.is_moving());
    }
    assert_eq!(out.status(), CommandStatus::Drive);
}

#[test]
fn a_clock_at_the_end_of_its_range_gives_finite_outputs_within_the_limits() {
    let (world, mut pipeline, mut out) = driving();
    let (mut scan, robot) = world.scan(12);
    scan.header.origin_scan_time_ns = u64::MAX;
    out.step(&mut pipeline, &scan, &robot);
    assert_promises_kept(&out);
    assert_eq!(out.perception(), PerceptionStatus::Ok);
    // Nothing comes after u64::MAX: every later scan is a time fault.
    scan.header.origin_scan_time_ns = u64::MAX;
    out.step(&mut pipeline, &scan, &robot);
    assert_fault_stop(&out);
}

// --- Odometry -------------------------------------------------------------

/// A standing robot in a room of walls and parked discs; from scan 10 on,
/// its odometry is displaced by `jump` while the scans stay as they were.
fn run_with_odometry_jump(jump: Pose2) -> Vec<Outputs> {
    let mut world = World::new();
    world.walls.extend([
        wall(-3.0, -3.0, 8.0, -3.0),
        wall(-3.0, 3.0, 8.0, 3.0),
        wall(-3.0, -3.0, -3.0, 3.0),
    ]);
    world.discs.extend([
        Disc::parked(2.0, 1.5, 0.2),
        Disc::parked(4.0, -1.0, 0.25),
        Disc::parked(-1.5, 0.5, 0.15),
    ]);
    let mut pipeline = pipeline();
    let mut outputs = Vec::new();
    for k in 0..40 {
        let (scan, mut robot) = world.scan(k);
        if k >= 10 {
            robot.pose = robot.pose.compose(&jump);
        }
        let mut out = Outputs::new();
        out.step(&mut pipeline, &scan, &robot);
        outputs.push(out);
    }
    outputs
}

#[test]
fn an_odometry_jump_of_5_m_makes_no_parked_object_a_moving_obstacle() {
    let outputs = run_with_odometry_jump(Pose2::new(5.0, 0.0, 0.0));
    let ids_before: Vec<u32> = outputs[9].obstacles.tracks().iter().map(|t| t.id).collect();
    assert!(!ids_before.is_empty());
    for (k, out) in outputs.iter().enumerate() {
        assert_promises_kept(out);
        assert_eq!(out.perception(), PerceptionStatus::Ok, "scan {k}");
        assert!(
            out.obstacles.tracks().iter().all(|t| !t.is_moving()),
            "scan {k}: {:?}",
            out.obstacles.tracks()
        );
        assert_eq!(out.obstacles.major.present, 0, "scan {k}");
    }
    // The old tracks are left behind, 5 m away, and dropped.
    let after = outputs[20].obstacles.tracks();
    assert!(
        after.iter().all(|t| !ids_before.contains(&t.id)),
        "{after:?}"
    );
}

#[test]
fn an_odometry_heading_jump_of_90_degrees_makes_no_parked_object_a_moving_obstacle() {
    let outputs = run_with_odometry_jump(Pose2::new(0.0, 0.0, FRAC_PI_2));
    for (k, out) in outputs.iter().enumerate() {
        assert_promises_kept(out);
        assert!(
            out.obstacles.tracks().iter().all(|t| !t.is_moving()),
            "scan {k}: {:?}",
            out.obstacles.tracks()
        );
    }
}

// --- Random input ---------------------------------------------------------

/// Readings and geometry values a broken driver or a corrupted message could carry.
fn hostile_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(0.0f32),
        Just(-0.0f32),
        Just(f32::MAX),
        Just(f32::MIN),
        Just(f32::MIN_POSITIVE),
        Just(1.0e-30f32),
        -10.0f32..10.0,
    ]
}

/// A reading: mostly plausible, sometimes hostile.
fn reading() -> impl Strategy<Value = f32> {
    prop_oneof![3 => 0.05f32..12.0, 1 => hostile_f32()]
}

/// Robot state values: mostly plausible, sometimes non-finite or huge.
fn state_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        20 => -20.0f64..20.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1.0e300),
        1 => Just(-1.0e300),
        1 => Just(f64::MIN_POSITIVE),
    ]
}

/// The time from one scan to the next, ns: forward, standing, backwards, jumps.
fn time_step_ns() -> impl Strategy<Value = i64> {
    prop_oneof![
        6 => 10_000_000i64..200_000_000,
        1 => Just(0i64),
        1 => -2_000_000_000i64..0,
        1 => 1_000_000_000i64..100_000_000_000,
    ]
}

#[derive(Debug, Clone)]
struct Step {
    angle_min_rad: f32,
    /// A hostile increment; none: one that spreads the beams over a turn.
    increment_rad: Option<f32>,
    range_min_m: f32,
    range_max_m: f32,
    mounting: [f32; 3],
    ranges_m: Vec<f32>,
    beam_count: Option<u32>,
    robot: [f64; 5],
    time_step_ns: i64,
}

fn step() -> impl Strategy<Value = Step> {
    (
        (
            prop_oneof![8 => -3.2f32..3.2, 1 => hostile_f32()],
            prop::option::weighted(0.2, hostile_f32()),
            prop_oneof![8 => 0.0f32..0.5, 1 => hostile_f32()],
            prop_oneof![8 => 0.5f32..30.0, 1 => hostile_f32()],
            prop_oneof![
                8 => (-0.3f32..0.3, -0.3f32..0.3, -3.2f32..3.2).prop_map(|(x, y, w)| [x, y, w]),
                1 => (hostile_f32(), hostile_f32(), hostile_f32()).prop_map(|(x, y, w)| [x, y, w]),
            ],
        ),
        prop::collection::vec(reading(), 0..720),
        prop::option::weighted(0.1, any::<u32>()),
        [
            state_f64(),
            state_f64(),
            state_f64(),
            state_f64(),
            state_f64(),
        ],
        time_step_ns(),
    )
        .prop_map(
            |(
                (angle_min_rad, increment_rad, range_min_m, range_max_m, mounting),
                ranges_m,
                beam_count,
                robot,
                time_step_ns,
            )| Step {
                angle_min_rad,
                increment_rad,
                range_min_m,
                range_max_m,
                mounting,
                ranges_m,
                beam_count,
                robot,
                time_step_ns,
            },
        )
}

impl Step {
    fn scan(&self, time_ns: u64, seq: u64) -> LaserScan {
        let mut scan = LaserScan::zeroed();
        scan.header.origin_scan_seq = seq;
        scan.header.origin_scan_time_ns = time_ns;
        scan.angle_min_rad = self.angle_min_rad;
        // Without a hostile increment, one that spreads the beams over
        // at most a turn, so that most scans get past the geometry check.
        scan.angle_increment_rad = self
            .increment_rad
            .unwrap_or((TAU / self.ranges_m.len().max(1) as f64) as f32 * 0.999);
        scan.range_min_m = self.range_min_m;
        scan.range_max_m = self.range_max_m;
        scan.scan_period_s = 0.05;
        [scan.sensor_x_m, scan.sensor_y_m, scan.sensor_yaw_rad] = self.mounting;
        scan.set_ranges(&self.ranges_m);
        if let Some(count) = self.beam_count {
            scan.beam_count = count;
        }
        scan
    }

    fn robot(&self) -> RobotState {
        let [x, y, yaw, v, omega] = self.robot;
        RobotState {
            pose: Pose2::new(x, y, yaw),
            v_m_s: v,
            omega_rad_s: omega,
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn random_scans_and_robot_states_keep_every_output_finite_and_every_wheel_within_its_limit(
        max_wheel_speed_m_s in prop_oneof![Just(0.3f64), Just(1.0), Just(2.5)],
        steps in prop::collection::vec(step(), 1..8),
    ) {
        let robot = RobotParams { max_wheel_speed_m_s, ..RobotParams::default() };
        let mut pipeline = pipeline_for(robot);
        let mut out = Outputs::new();
        let mut time_ns: u64 = 1_000_000_000_000;
        for (k, step) in steps.iter().enumerate() {
            time_ns = time_ns.saturating_add_signed(step.time_step_ns);
            let scan = step.scan(time_ns, k as u64);
            out.step(&mut pipeline, &scan, &step.robot());
            if let Some(broken) = broken_promise(&out, max_wheel_speed_m_s) {
                prop_assert!(false, "step {}: {}", k, broken);
            }
            // The tracker says why it could not use a scan; the wheels stop.
            if !step.robot().is_finite() {
                prop_assert_eq!(out.perception(), PerceptionStatus::Fault);
            }
        }
    }
}

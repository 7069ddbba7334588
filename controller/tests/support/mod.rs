//! Synthetic scans for the tracker's tests: a lidar on a driving robot,

// Each test binary (and the benchmarks) uses a different part of this module.
#![allow(dead_code)]
//! ray casting a world of walls and discs moving at constant velocity.

use controller::geometry::{Pose2, RobotState};
use controller::perception::Tracker;
use ipc_types::{LaserScan, TrackedObstacles, Zeroable};
use lidar_driver_sim::raycast::{Shape, cast};
use nalgebra::{Point2, Vector2};

/// Scan period of the synthetic lidar, s (20 Hz).
pub const PERIOD_S: f64 = 0.05;
/// Time stamp of scan 0, ns.
pub const START_NS: u64 = 1_000_000_000;

/// Time stamp of scan `k`, ns.
pub fn scan_time_ns(k: u64) -> u64 {
    START_NS + k * (PERIOD_S * 1e9) as u64
}

/// A 2D lidar: beam layout, range limits and mounting on the robot.
#[derive(Debug, Clone, Copy)]
pub struct Lidar {
    /// Number of beams.
    pub beams: usize,
    /// Angle of beam 0 in the sensor frame, rad.
    pub angle_min_rad: f64,
    /// Angle between beams, rad.
    pub angle_increment_rad: f64,
    /// Range limits, m.
    pub range_min_m: f64,
    /// Range limits, m.
    pub range_max_m: f64,
    /// Pose of the sensor in the robot's base frame.
    pub mounting: Pose2,
}

impl Lidar {
    /// A full turn of `beams` beams starting straight behind, 0.05 to 10 m,
    /// mounted 10 cm ahead of the robot's centre.
    pub fn full_turn(beams: usize) -> Self {
        Self {
            beams,
            angle_min_rad: -std::f64::consts::PI,
            angle_increment_rad: std::f64::consts::TAU / beams as f64,
            range_min_m: 0.05,
            range_max_m: 10.0,
            mounting: Pose2::new(0.1, 0.0, 0.0),
        }
    }

    /// The scan seen from `robot` at scan number `k`: no return is `+inf`.
    pub fn scan(&self, robot: &Pose2, shapes: &[Shape], k: u64) -> LaserScan {
        let sensor = robot.compose(&self.mounting);
        let origin = sensor.position();
        let mut ranges = vec![f32::INFINITY; self.beams];
        for (i, range) in ranges.iter_mut().enumerate() {
            let angle = sensor.yaw_rad + self.angle_min_rad + i as f64 * self.angle_increment_rad;
            let dir = Vector2::new(angle.cos(), angle.sin());
            if let Some(r) = cast(shapes, origin, dir).filter(|&r| r <= self.range_max_m) {
                *range = r as f32;
            }
        }
        let mut scan = LaserScan::zeroed();
        scan.header.seq = k;
        scan.header.origin_scan_seq = k;
        scan.header.origin_scan_time_ns = scan_time_ns(k);
        scan.angle_min_rad = self.angle_min_rad as f32;
        scan.angle_increment_rad = self.angle_increment_rad as f32;
        scan.range_min_m = self.range_min_m as f32;
        scan.range_max_m = self.range_max_m as f32;
        scan.scan_period_s = PERIOD_S as f32;
        scan.sensor_x_m = self.mounting.x_m as f32;
        scan.sensor_y_m = self.mounting.y_m as f32;
        scan.sensor_yaw_rad = self.mounting.yaw_rad as f32;
        scan.set_ranges(&ranges);
        scan
    }
}

/// A disc moving at constant velocity.
#[derive(Debug, Clone, Copy)]
pub struct Disc {
    /// Centre at time 0, m.
    pub start: Point2<f64>,
    /// Velocity, m/s.
    pub velocity: Vector2<f64>,
    /// Radius, m.
    pub radius_m: f64,
}

impl Disc {
    /// A disc standing still.
    pub fn parked(x: f64, y: f64, radius_m: f64) -> Self {
        Self::moving(x, y, 0.0, 0.0, radius_m)
    }

    /// A disc at (x, y) at time 0 moving at (vx, vy).
    pub fn moving(x: f64, y: f64, vx: f64, vy: f64, radius_m: f64) -> Self {
        Self {
            start: Point2::new(x, y),
            velocity: Vector2::new(vx, vy),
            radius_m,
        }
    }

    /// Centre at time `t_s`, m.
    pub fn center_at(&self, t_s: f64) -> Point2<f64> {
        self.start + self.velocity * t_s
    }
}

/// A wall from (x0, y0) to (x1, y1).
pub fn wall(x0: f64, y0: f64, x1: f64, y1: f64) -> Shape {
    Shape::Segment {
        from: Point2::new(x0, y0),
        to: Point2::new(x1, y1),
    }
}

/// A robot driving at constant speed and turn rate from `start`.
#[derive(Debug, Clone, Copy)]
pub struct Drive {
    /// Pose at time 0.
    pub start: Pose2,
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Turn rate, rad/s.
    pub omega_rad_s: f64,
}

impl Drive {
    /// A robot standing at the origin, facing +x.
    pub fn standing() -> Self {
        Self::straight(0.0)
    }

    /// A robot leaving the origin along +x at `v_m_s`.
    pub fn straight(v_m_s: f64) -> Self {
        Self {
            start: Pose2::default(),
            v_m_s,
            omega_rad_s: 0.0,
        }
    }

    /// The robot state at time `t_s` (exact unicycle motion).
    pub fn state_at(&self, t_s: f64) -> RobotState {
        let yaw0 = self.start.yaw_rad;
        let yaw = yaw0 + self.omega_rad_s * t_s;
        let (dx, dy) = if self.omega_rad_s.abs() < 1e-12 {
            (self.v_m_s * t_s * yaw0.cos(), self.v_m_s * t_s * yaw0.sin())
        } else {
            let r = self.v_m_s / self.omega_rad_s;
            (r * (yaw.sin() - yaw0.sin()), -r * (yaw.cos() - yaw0.cos()))
        };
        RobotState {
            pose: Pose2::new(self.start.x_m + dx, self.start.y_m + dy, yaw),
            v_m_s: self.v_m_s,
            omega_rad_s: self.omega_rad_s,
        }
    }
}

/// A lidar on a driving robot among walls and discs.
#[derive(Debug, Clone)]
pub struct World {
    /// The sensor.
    pub lidar: Lidar,
    /// How the robot moves.
    pub drive: Drive,
    /// Static shapes.
    pub walls: Vec<Shape>,
    /// Discs, parked or moving.
    pub discs: Vec<Disc>,
}

impl World {
    /// A standing robot with a 360-beam full-turn lidar and nothing around it.
    pub fn new() -> Self {
        Self {
            lidar: Lidar::full_turn(360),
            drive: Drive::standing(),
            walls: Vec::new(),
            discs: Vec::new(),
        }
    }

    /// The scan number `k` and the robot state at its time.
    pub fn scan(&self, k: u64) -> (LaserScan, RobotState) {
        let t_s = k as f64 * PERIOD_S;
        let robot = self.drive.state_at(t_s);
        let mut shapes = self.walls.clone();
        shapes.extend(self.discs.iter().map(|d| Shape::Circle {
            center: d.center_at(t_s),
            radius: d.radius_m,
        }));
        (self.lidar.scan(&robot.pose, &shapes, k), robot)
    }

    /// Feeds scans `0..scans` to `tracker`, calling `each(k, output)` after each.
    pub fn run(
        &self,
        tracker: &mut Tracker,
        scans: u64,
        mut each: impl FnMut(u64, &TrackedObstacles),
    ) {
        let mut out = TrackedObstacles::zeroed();
        for k in 0..scans {
            let (scan, robot) = self.scan(k);
            tracker.step(&scan, &robot, &mut out);
            each(k, &out);
        }
    }
}

/// A 16 m square room with a robot driving slowly through its middle and
/// `movers` discs walking about (0.3 to 1.0 m/s, radius 0.15 to 0.3 m),
/// seen by a full-turn lidar of `beams` beams: the scene of the benchmarks
/// and the allocation test.
pub fn crowd(beams: usize, movers: usize) -> World {
    let mut world = World::new();
    world.lidar = Lidar::full_turn(beams);
    world.drive = Drive::straight(0.3);
    world.drive.start = Pose2::new(-3.0, 0.0, 0.0);
    world.walls = vec![
        wall(-8.0, -8.0, 8.0, -8.0),
        wall(8.0, -8.0, 8.0, 8.0),
        wall(8.0, 8.0, -8.0, 8.0),
        wall(-8.0, 8.0, -8.0, -8.0),
    ];
    // Discs on rings around the room's centre, each walking across it; a
    // golden-angle spiral keeps them apart without randomness.
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    world.discs = (0..movers)
        .map(|i| {
            let k = i as f64;
            let angle = k * golden;
            let ring = 1.5 + 5.0 * ((k + 0.5) / movers.max(1) as f64).sqrt();
            let speed = 0.3 + 0.7 * ((k * 0.618_034) % 1.0);
            let heading = angle + std::f64::consts::FRAC_PI_2 + 0.3 * (k % 3.0 - 1.0);
            Disc::moving(
                ring * angle.cos(),
                ring * angle.sin(),
                speed * heading.cos(),
                speed * heading.sin(),
                0.15 + 0.15 * ((k * 0.381_966) % 1.0),
            )
        })
        .collect();
    world
}

/// A 360-beam scan of `shapes` from `pose` (the sensor at the robot's
/// centre), as the tracker's free space: what the supervisor and the
/// crossing planner take in the closed-loop tests.
pub fn free_space(pose: &Pose2, shapes: &[Shape]) -> ipc_types::FreeSpace {
    let mut fs = ipc_types::FreeSpace::zeroed();
    fs.beam_count = 360;
    fs.angle_min_rad = -std::f32::consts::PI;
    fs.angle_increment_rad = std::f32::consts::TAU / 360.0;
    fs.range_max_m = 8.0;
    fs.sensor_x_m = pose.x_m as f32;
    fs.sensor_y_m = pose.y_m as f32;
    fs.sensor_yaw_rad = pose.yaw_rad as f32;
    for (i, range) in fs.free_range_m[..360].iter_mut().enumerate() {
        let angle = pose.yaw_rad - std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 360.0;
        let direction = Vector2::new(angle.cos(), angle.sin());
        *range = cast(shapes, pose.position(), direction).map_or(8.0, |r| r.min(8.0)) as f32;
    }
    fs
}

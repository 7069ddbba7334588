//! The simulated world: static shapes, moving obstacles, the robot and its
//! lidar, stepped at a fixed physics rate and evaluated at every step.

use controller::config::InvalidValue;
use controller::geometry::RobotState;
use ipc_types::{LaserScan, WheelSpeeds};
use nalgebra::{Point2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::evaluation::{EpisodeOutcome, Evaluator};
use crate::lidar::Lidar;
use crate::obstacle::MovingObstacle;
use crate::raycast::Shape;
use crate::robot::DiffDrive;
use crate::scenario::{Scenario, static_shapes};
use crate::social::{self, Body, SOCIAL_STEP_S};

// Random streams drawn from the scenario's seed, one per source of noise, so
// that changing one source (say, more beams) leaves the others as they were.
const LIDAR_STREAM: u64 = 1;
const ROBOT_STREAM: u64 = 2;

/// A world built from a [`Scenario`], deterministic from its seed.
///
/// Time is kept in whole nanoseconds (`step` adds `physics_dt_s`, rounded to
/// ns), so it does not drift over long episodes. Scans fall on a fixed grid of
/// the lidar's period: [`World::scan_due`] turns true at the first step at or
/// after each grid time, starting at 0.
///
/// ```text
/// while !world.done() {
///     if world.scan_due() { world.scan(&mut scan); /* controller -> command */ }
///     world.step(command.left_m_s, command.right_m_s);
/// }
/// ```
#[derive(Debug, Clone)]
pub struct World {
    time_ns: u64,
    dt_ns: u64,
    duration_ns: u64,
    scan_period_ns: u64,
    next_scan_ns: u64,
    /// Every shape the lidar sees: the static ones, then the moving
    /// obstacles present at the current time.
    shapes: Vec<Shape>,
    static_count: usize,
    obstacles: Vec<MovingObstacle>,
    /// Each moving obstacle's shape now, `None` while it is absent.
    moving_shapes: Vec<Option<Shape>>,
    /// Each moving obstacle as the social walkers see it (`None` while absent).
    bodies: Vec<Option<Body>>,
    /// Whether any obstacle is a social walker, and the next force update.
    social: bool,
    next_social_ns: u64,
    robot: DiffDrive,
    lidar: Lidar,
    waypoints: Vec<Point2<f64>>,
    evaluator: Evaluator,
}

impl World {
    /// Validates `scenario` and builds its world at time 0.
    pub fn new(scenario: &Scenario) -> Result<World, InvalidValue> {
        scenario.validate()?;
        let rng = |stream| {
            let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
            rng.set_stream(stream);
            rng
        };
        let mut shapes = static_shapes(&scenario.walls, &scenario.circles, &scenario.boxes);
        let static_count = shapes.len();
        let mut obstacles: Vec<MovingObstacle> = scenario
            .obstacles
            .iter()
            .map(MovingObstacle::new)
            .chain(
                scenario
                    .recorded_people
                    .iter()
                    .map(|p| MovingObstacle::recorded(p.radius_m, p.samples.clone())),
            )
            .collect();
        for obstacle in &mut obstacles {
            if let Some(state) = obstacle.social_mut() {
                state.reserve_history(scenario.duration_s);
            }
        }
        shapes.reserve(obstacles.len());
        let social = obstacles.iter().any(MovingObstacle::is_social);

        let waypoints = scenario.waypoints();
        let start = scenario.robot.start_pose().position();
        let evaluator = Evaluator::new(
            scenario.robot.radius_m,
            start,
            &waypoints,
            scenario.goal_tolerance_m,
        );
        let mut world = World {
            time_ns: 0,
            dt_ns: seconds_to_ns(scenario.physics_dt_s),
            duration_ns: seconds_to_ns(scenario.duration_s),
            scan_period_ns: seconds_to_ns(1.0 / scenario.lidar.rate_hz),
            next_scan_ns: 0,
            shapes,
            static_count,
            moving_shapes: vec![None; obstacles.len()],
            bodies: vec![None; obstacles.len()],
            obstacles,
            social,
            next_social_ns: 0,
            robot: DiffDrive::new(&scenario.robot, rng(ROBOT_STREAM)),
            lidar: Lidar::new(&scenario.lidar, rng(LIDAR_STREAM)),
            waypoints,
            evaluator,
        };
        world.update_social();
        world.place_obstacles();
        world.observe(0.0);
        Ok(world)
    }

    /// Advances the world by one physics step with the commanded wheel speeds
    /// (m/s): moves the robot, then the obstacles, then evaluates.
    pub fn step(&mut self, left_m_s: f64, right_m_s: f64) {
        let dt_s = ns_to_seconds(self.dt_ns);
        self.robot.step(left_m_s, right_m_s, dt_s);
        self.time_ns += self.dt_ns;
        if self.social {
            for obstacle in &mut self.obstacles {
                if let Some(state) = obstacle.social_mut() {
                    state.advance(dt_s);
                }
            }
            self.update_social();
        }
        self.place_obstacles();
        self.observe(dt_s);
    }

    /// At each social step due: samples the social walkers' history and
    /// updates their velocities from the forces on them now.
    fn update_social(&mut self) {
        if !self.social {
            return;
        }
        let t_s = self.time_s();
        while self.time_ns >= self.next_social_ns {
            for (body, obstacle) in self.bodies.iter_mut().zip(&self.obstacles) {
                *body = obstacle.present_at(t_s).then(|| Body {
                    position: obstacle.position_at(t_s),
                    velocity: obstacle.velocity_at(t_s),
                    radius_m: obstacle.radius_m(),
                });
            }
            let state = self.robot.state();
            let (sin, cos) = state.pose.yaw_rad.sin_cos();
            let robot = Body {
                position: state.pose.position(),
                velocity: Vector2::new(cos, sin) * state.v_m_s,
                radius_m: self.robot.params().radius_m,
            };
            if self.next_social_ns > 0 {
                for obstacle in &mut self.obstacles {
                    if let Some(social) = obstacle.social_mut() {
                        social.record();
                    }
                }
            }
            social::update(
                &mut self.obstacles,
                &self.bodies,
                &robot,
                &self.shapes[..self.static_count],
                t_s,
            );
            self.next_social_ns += seconds_to_ns(SOCIAL_STEP_S);
        }
    }

    /// Puts the moving obstacles present now into the lidar's shapes.
    fn place_obstacles(&mut self) {
        let t_s = self.time_s();
        self.shapes.truncate(self.static_count);
        for (slot, obstacle) in self.moving_shapes.iter_mut().zip(&self.obstacles) {
            *slot = obstacle.present_at(t_s).then(|| Shape::Circle {
                center: obstacle.position_at(t_s),
                radius: obstacle.radius_m(),
            });
            self.shapes.extend(*slot);
        }
    }

    /// Whether a scan is due (its time on the lidar's grid has come).
    pub fn scan_due(&self) -> bool {
        self.time_ns >= self.next_scan_ns
    }

    /// Takes a scan now into `out` and schedules the next one a period later
    /// on the grid. The header carries the sim time (ns, also as publish
    /// time, which a publishing service overwrites) and the scan's number.
    ///
    /// A beam that hits nothing within `range_max_m` reads `+inf`, a dropout
    /// `NaN`; the others read the true range plus Gaussian noise, never below
    /// 0. Readings outside the range limits are left for the consumer to
    /// reject, as with a real sensor. The robot does not see itself; the scan
    /// is instantaneous (no motion during the sweep).
    pub fn scan(&mut self, out: &mut LaserScan) {
        let pose = self.robot.state().pose;
        self.lidar.scan(&pose, &self.shapes, self.time_ns, out);
        self.evaluator.record_scan();
        self.next_scan_ns = (self.time_ns / self.scan_period_ns + 1) * self.scan_period_ns;
    }

    /// Whether the episode is over: the goal reached or the time limit passed.
    pub fn done(&self) -> bool {
        self.evaluator.outcome().goal_reached || self.time_ns >= self.duration_ns
    }

    /// Writes what the wheel encoders report into `out`, stamped with the sim
    /// time; the header is left to the publisher.
    pub fn write_wheel_state(&self, out: &mut WheelSpeeds) {
        let [left_m_s, right_m_s] = self.robot.measured_wheel_speeds_m_s();
        out.stamp_ns = self.time_ns;
        out.left_m_s = left_m_s;
        out.right_m_s = right_m_s;
    }

    /// True clearance from the robot to the nearest moving obstacle now, m.
    pub fn moving_clearance_m(&self) -> f64 {
        self.evaluator.moving_clearance_m()
    }

    /// Sim time since the start, ns.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// Sim time since the start, s.
    pub fn time_s(&self) -> f64 {
        ns_to_seconds(self.time_ns)
    }

    /// The physics step, s (the scenario's, rounded to whole ns).
    pub fn physics_dt_s(&self) -> f64 {
        ns_to_seconds(self.dt_ns)
    }

    /// The robot's true state.
    pub fn robot_state(&self) -> RobotState {
        self.robot.state()
    }

    /// The robot.
    pub fn robot(&self) -> &DiffDrive {
        &self.robot
    }

    /// The lidar.
    pub fn lidar(&self) -> &Lidar {
        &self.lidar
    }

    /// The robot's waypoints; the last one is the goal.
    pub fn waypoints(&self) -> &[Point2<f64>] {
        &self.waypoints
    }

    /// The moving obstacles (the scenario's, then its recorded people); ask
    /// them for their position and velocity at [`World::time_s`] (or earlier).
    pub fn obstacles(&self) -> &[MovingObstacle] {
        &self.obstacles
    }

    /// Every shape the lidar sees now: walls, static circles and boxes, then
    /// the moving obstacles present now (in scenario order, then the
    /// recorded people) where they are now.
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// The static shapes: walls, then static circles, then boxes.
    pub fn static_shapes(&self) -> &[Shape] {
        &self.shapes[..self.static_count]
    }

    /// The episode's outcome so far.
    pub fn outcome(&self) -> &EpisodeOutcome {
        self.evaluator.outcome()
    }

    fn observe(&mut self, dt_s: f64) {
        let state = self.robot.state();
        self.evaluator.observe(
            self.time_s(),
            dt_s,
            state.pose.position(),
            state.v_m_s,
            &self.shapes[..self.static_count],
            &self.moving_shapes,
        );
    }
}

fn seconds_to_ns(seconds: f64) -> u64 {
    (seconds * 1.0e9).round() as u64
}

fn ns_to_seconds(ns: u64) -> f64 {
    ns as f64 / 1.0e9
}

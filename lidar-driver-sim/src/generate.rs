//! The wider evaluation world for batches: random layouts (open arena,
//! clutter, corridors) and random walkers of several models, the same for
//! the same seed.
//!
//! Layouts:
//! - **open**: the 12 m walled square of [`crate::arena`] and its 6-9 m route.
//! - **clutter**: the same square with boxes (0.3-1.2 m sides, any
//!   rotation) and pillars (radius 0.1-0.35 m) covering 5-20 % of its floor.
//!   None lies within 0.6 m of the start or the goal (surface to robot
//!   surface) nor on a walker's path; they are not kept off the straight
//!   route, but a route from start to goal stays passable (0.25 m clear of
//!   everything; items are removed, last placed first, until it is).
//! - **corridors**: corridors 1.6-3 m wide (walls on a 0.1 m grid), the
//!   route running through them: a first leg of 4-7 m to a junction, then a
//!   second of 3-5 m ahead, left or right; side corridors branch off at the
//!   junction and at a second junction along the first leg; 1-2 doorways
//!   (0.1 m thick frames, gaps 1.0-1.6 m, the route through them at least
//!   0.3 m from the frames) cross the legs. The whole layout is turned and
//!   moved at random.
//!
//! Walkers (radius 0.15-0.4 m):
//! - **straight**: [`crate::arena`]'s ping-pong walkers crossing the route
//!   at 35-145 degrees, 0.2-1.5 m/s.
//! - **turning**: ping-pong or loop paths of 3-4 corners, each within 1.5 m
//!   of the route (the first 1-2.5 m off it), 0.2-1.5 m/s.
//! - **stop-go**: crossing (70 %) or along-route walkers that stand 1-10 s,
//!   once while within 1.2 m of the route and once more at random.
//! - **runner**: crossing (70 %) or along-route walkers at 1.5-3 m/s, above
//!   the controller's `v_obs_max_m_s`.
//! - **social**: social force walkers ([`crate::social`]) heading back and
//!   forth between two goals, crossing (60 %) or along the route, desired
//!   speed 0.5-1.5 m/s.
//! - **recorded**: real people ([`crate::pedestrians`]): a 60 s window of a
//!   recorded scene, turned at random and centred on the route's middle,
//!   keeping (up to K of) the people who come within 1 m of the route.
//! - **mixed**: per walker one of straight, turning, stop-go, social.
//!
//! Every model but straight and recorded sends a share of its walkers
//! along the route (head-on or overtaking, ping-pong along a line within
//! 0.8 m of the route) instead of across it. No walker starts within 0.3 m
//! (surface to surface) of the robot's start or of the goal, and every path
//! walker's path stays inside the layout, 0.05 m clear of structure.
//!
//! Batch episodes drive with odometry slip and encoder noise on
//! ([`ODOMETRY_SLIP_MAX_FRACTION`], [`ENCODER_NOISE_STD_M_S`]).

use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Point2, Rotation2, Vector2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::arena::{ARENA_SIZE_M, random_scenario};
use crate::obstacle::{MovingObstacle, PathMode, WalkerModel};
use crate::pedestrians::{self, Person, TrackFileError};
use crate::raycast::{Shape, point_segment_distance};
use crate::scenario::{
    BoxSpec, CircleSpec, ObstacleSpec, RecordedPerson, RecordedSpec, Scenario, StopSpec, WallSpec,
    static_shapes,
};

/// Largest fraction of a wheel's speed lost to slip per step in batches
/// (uniform per wheel and step, so 0.5 % on average).
pub const ODOMETRY_SLIP_MAX_FRACTION: f64 = 0.01;
/// Standard deviation of the encoders' speed noise in batches, m/s.
pub const ENCODER_NOISE_STD_M_S: f64 = 0.01;

/// Which layout a batch draws (`dodger sim --world`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum WorldKind {
    /// The open 12 m walled square.
    Open,
    /// The square with boxes and pillars on 5-20 % of its floor.
    Clutter,
    /// Corridors 1.6-3 m wide with doorways and junctions.
    Corridors,
    /// One of the three, drawn per episode.
    Mixed,
}

/// Which walkers a batch draws (`dodger sim --walkers`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum WalkerKind {
    /// Straight ping-pong paths across the route.
    Straight,
    /// Paths that turn inside the robot's corridor.
    Turning,
    /// Walkers who stand 1-10 s mid-path.
    StopGo,
    /// 1.5-3 m/s, above the supervisor's `v_obs_max_m_s`.
    Runner,
    /// Social force walkers who steer round the robot and each other.
    Social,
    /// Real people replayed from the ETH / UCY files.
    Recorded,
    /// Straight, turning, stop-go or social, drawn per walker.
    Mixed,
}

/// A recorded scene, read once for a whole batch.
#[derive(Debug, Clone)]
pub struct RecordedScene {
    /// The file it came from (absolute, so saved scenarios find it).
    pub file: PathBuf,
    /// Seconds per sample step.
    pub sample_step_s: f64,
    /// Its people, in scene coordinates and time.
    pub people: Vec<Person>,
    /// Its length, s.
    pub duration_s: f64,
}

/// The recorded scenes a batch replays: the four ETH / UCY obsmat files
/// (`eth`, `hotel`, `zara01`, `zara02`, 0.4 s per sample step) in `dir`.
pub fn load_recorded_scenes(dir: &Path) -> Result<Vec<RecordedScene>, TrackFileError> {
    const FILES: [&str; 4] = [
        "eth_obsmat.txt",
        "hotel_obsmat.txt",
        "zara01_obsmat.txt",
        "zara02_obsmat.txt",
    ];
    FILES
        .iter()
        .map(|name| {
            let joined = dir.join(name);
            let file = std::fs::canonicalize(&joined).unwrap_or(joined);
            let people = pedestrians::load(&file, 0.4)?;
            let duration_s = people
                .iter()
                .filter_map(|p| p.samples.last().map(|s| s.0))
                .fold(0.0, f64::max);
            Ok(RecordedScene {
                file,
                sample_step_s: 0.4,
                people,
                duration_s,
            })
        })
        .collect()
}

/// What to generate.
#[derive(Debug, Clone, Copy)]
pub struct WorldOptions<'a> {
    /// The layout.
    pub world: WorldKind,
    /// The walkers.
    pub walkers: WalkerKind,
    /// Walkers per episode (for recorded scenes, the most people kept).
    pub obstacles: usize,
    /// The controller's assumed largest walker speed, m/s (runners exceed it).
    pub v_obs_max_m_s: f64,
    /// The recorded scenes (needed for [`WalkerKind::Recorded`]).
    pub scenes: &'a [RecordedScene],
}

/// An episode's scenario, the same for the same `seed`; odometry slip and
/// encoder noise on. `open` with `straight` walkers is [`random_scenario`]'s
/// arena exactly.
pub fn generate(options: &WorldOptions, seed: u64) -> Scenario {
    let mut scenario = random_scenario(options.obstacles, seed);
    scenario.robot.slip_max_fraction = ODOMETRY_SLIP_MAX_FRACTION;
    scenario.robot.encoder_noise_std_m_s = ENCODER_NOISE_STD_M_S;
    let mut rng = Draw::new(seed);
    let world = match options.world {
        WorldKind::Mixed => {
            [WorldKind::Open, WorldKind::Clutter, WorldKind::Corridors][rng.index(3)]
        }
        kind => kind,
    };
    scenario.name = format!(
        "{}-{}-{}-walkers-seed-{seed}",
        world.name(),
        options.walkers.name(),
        options.obstacles
    );
    if world == WorldKind::Open && options.walkers == WalkerKind::Straight {
        return scenario;
    }
    let mut layout = match world {
        WorldKind::Corridors => corridors(&mut rng),
        _ => open_layout(&scenario),
    };
    scenario.robot.start = layout.start;
    scenario.robot.path = layout.route[1..].iter().map(|p| [p.x, p.y]).collect();
    let radius = scenario.robot.radius_m;
    match options.walkers {
        WalkerKind::Straight if world != WorldKind::Corridors => {}
        WalkerKind::Recorded => {
            scenario.obstacles.clear();
            place_recorded(&mut scenario, options, &layout, &mut rng);
        }
        kind => {
            scenario.obstacles = (0..options.obstacles)
                .filter_map(|_| walker(kind, options, &layout, radius, &mut rng))
                .collect();
        }
    }
    if world == WorldKind::Clutter {
        add_clutter(&mut layout, &scenario, &mut rng);
    }
    scenario.walls = layout.walls.clone();
    scenario.circles = layout.circles.clone();
    scenario.boxes = layout.boxes.clone();
    scenario
}

impl WorldKind {
    /// The name batches and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            WorldKind::Open => "open",
            WorldKind::Clutter => "clutter",
            WorldKind::Corridors => "corridors",
            WorldKind::Mixed => "mixed",
        }
    }
}

impl WalkerKind {
    /// The name batches and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            WalkerKind::Straight => "straight",
            WalkerKind::Turning => "turning",
            WalkerKind::StopGo => "stop-go",
            WalkerKind::Runner => "runner",
            WalkerKind::Social => "social",
            WalkerKind::Recorded => "recorded",
            WalkerKind::Mixed => "mixed",
        }
    }
}

/// A layout: structure, the route, and where walkers may walk.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Start pose (x m, y m, heading rad).
    pub start: [f64; 3],
    /// The route: the start position, then the waypoints; the last is the goal.
    pub route: Vec<Point2<f64>>,
    /// Walls.
    pub walls: Vec<WallSpec>,
    /// Pillars.
    pub circles: Vec<CircleSpec>,
    /// Boxes.
    pub boxes: Vec<BoxSpec>,
    /// Where walkers and the robot may be.
    pub floor: Floor,
}

/// The walkable floor: a square, or a grid of free cells in a turned frame.
#[derive(Debug, Clone)]
pub enum Floor {
    /// Inside `|x|, |y| <= half_side_m` (world frame).
    Square {
        /// Half the side, m.
        half_side_m: f64,
    },
    /// Cells of a grid in a local frame: world = `origin + R(yaw) local`.
    Grid(FreeGrid),
}

/// Free cells of a square grid laid in a local frame.
#[derive(Debug, Clone)]
pub struct FreeGrid {
    /// Local coordinates of the grid's lower-left corner, m.
    corner: Point2<f64>,
    cell_m: f64,
    columns: usize,
    rows: usize,
    free: Vec<bool>,
    /// Local to world: rotation, then translation.
    rotation: Rotation2<f64>,
    translation: Vector2<f64>,
}

impl FreeGrid {
    fn cell_of_local(&self, local: Point2<f64>) -> Option<usize> {
        let i = ((local.x - self.corner.x) / self.cell_m).floor();
        let j = ((local.y - self.corner.y) / self.cell_m).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.columns && (j as usize) < self.rows)
            .then(|| j as usize * self.columns + i as usize)
    }

    fn is_free_local(&self, local: Point2<f64>) -> bool {
        self.cell_of_local(local).is_some_and(|c| self.free[c])
    }

    fn to_world(&self, local: Point2<f64>) -> Point2<f64> {
        self.rotation * local + self.translation
    }

    fn to_local(&self, world: Point2<f64>) -> Point2<f64> {
        self.rotation.inverse() * (world - self.translation)
    }
}

impl Floor {
    /// Whether `p` (world frame) is on the floor.
    pub fn contains(&self, p: Point2<f64>) -> bool {
        match self {
            Floor::Square { half_side_m } => p.x.abs() <= *half_side_m && p.y.abs() <= *half_side_m,
            Floor::Grid(grid) => grid.is_free_local(grid.to_local(p)),
        }
    }
}

impl Layout {
    /// The static shapes of the layout.
    pub fn shapes(&self) -> Vec<Shape> {
        static_shapes(&self.walls, &self.circles, &self.boxes)
    }

    /// Whether a disc of `radius_m` at `p` is on the floor and clear of every
    /// shape in `shapes` by `margin_m`.
    fn clear(&self, shapes: &[Shape], p: Point2<f64>, radius_m: f64, margin_m: f64) -> bool {
        self.floor.contains(p)
            && shapes
                .iter()
                .all(|s| s.distance_to(p) >= radius_m + margin_m)
    }

    /// Whether the segment `a`-`b` is [`Layout::clear`] all along (sampled every 5 cm).
    fn segment_clear(
        &self,
        shapes: &[Shape],
        a: Point2<f64>,
        b: Point2<f64>,
        radius_m: f64,
        margin_m: f64,
    ) -> bool {
        let steps = ((b - a).norm() / 0.05).ceil().max(1.0) as usize;
        (0..=steps).all(|k| {
            self.clear(
                shapes,
                a + (b - a) * (k as f64 / steps as f64),
                radius_m,
                margin_m,
            )
        })
    }

    /// The route's total length, m.
    fn route_length_m(&self) -> f64 {
        self.route.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }

    /// The point at distance `s` along the route and the route's direction
    /// there (before the start and past the goal, on the first and last
    /// segment's extensions).
    fn along(&self, s: f64) -> (Point2<f64>, Vector2<f64>) {
        let mut left = s;
        let last = self.route.len() - 2;
        for (i, w) in self.route.windows(2).enumerate() {
            let d = w[1] - w[0];
            let length = d.norm();
            let dir = d / length;
            if left <= length || i == last {
                return (w[0] + dir * left, dir);
            }
            left -= length;
        }
        (self.route[0], Vector2::x())
    }

    /// Shortest distance from `p` to the route, m.
    fn distance_to_route(&self, p: Point2<f64>) -> f64 {
        self.route
            .windows(2)
            .map(|w| point_segment_distance(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether a route 0.25 m clear of everything joins the start and the
    /// goal (a search over a 0.1 m grid).
    pub fn passable(&self, shapes: &[Shape], robot_radius_m: f64) -> bool {
        const CELL_M: f64 = 0.1;
        let clearance = robot_radius_m + 0.05;
        let (start, goal) = (self.route[0], self.route[self.route.len() - 1]);
        let (lo, hi) = self.route.iter().fold(
            (
                Point2::new(f64::INFINITY, f64::INFINITY),
                Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let corner = lo - Vector2::new(8.0, 8.0);
        let columns = ((hi.x - lo.x + 16.0) / CELL_M).ceil() as usize;
        let rows = ((hi.y - lo.y + 16.0) / CELL_M).ceil() as usize;
        let centre = |c: usize| {
            corner
                + Vector2::new(
                    ((c % columns) as f64 + 0.5) * CELL_M,
                    ((c / columns) as f64 + 0.5) * CELL_M,
                )
        };
        let cell = |p: Point2<f64>| {
            let i = ((p.x - corner.x) / CELL_M) as usize;
            let j = ((p.y - corner.y) / CELL_M) as usize;
            j * columns + i
        };
        let mut seen = vec![false; columns * rows];
        let mut queue = std::collections::VecDeque::from([cell(start)]);
        seen[cell(start)] = true;
        let target = cell(goal);
        while let Some(c) = queue.pop_front() {
            if c == target {
                return true;
            }
            let (i, j) = (c % columns, c / columns);
            let neighbours = [
                (i > 0).then(|| c - 1),
                (i + 1 < columns).then_some(c + 1),
                (j > 0).then(|| c - columns),
                (j + 1 < rows).then_some(c + columns),
            ];
            for n in neighbours.into_iter().flatten() {
                if !seen[n] {
                    seen[n] = true;
                    let p = centre(n);
                    if n == target || self.clear(shapes, p, clearance, 0.0) {
                        queue.push_back(n);
                    }
                }
            }
        }
        false
    }
}

/// The open square of `scenario` (a [`random_scenario`]) as a layout.
fn open_layout(scenario: &Scenario) -> Layout {
    let [x, y, _] = scenario.robot.start;
    Layout {
        start: scenario.robot.start,
        route: std::iter::once(Point2::new(x, y))
            .chain(scenario.waypoints())
            .collect(),
        walls: scenario.walls.clone(),
        circles: Vec::new(),
        boxes: Vec::new(),
        floor: Floor::Square {
            half_side_m: 0.5 * ARENA_SIZE_M,
        },
    }
}

/// Axis-aligned free rectangle in the corridor frame: x0, y0, x1, y1 (m).
type Rect = [f64; 4];

/// A random corridor layout (see the module documentation).
pub fn corridors(rng: &mut Draw) -> Layout {
    let snap = |v: f64| (v * 10.0).round() / 10.0;
    let width = |rng: &mut Draw| snap(rng.uniform(1.6, 3.0));
    let w1 = width(rng);
    let l1 = snap(rng.uniform(4.0, 7.0));
    let w2 = width(rng);
    let l2 = snap(rng.uniform(3.0, 5.0));
    // -1: right, 0: straight on, 1: left.
    let turn = [-1.0, 0.0, 1.0][rng.index(3)];
    let mut free: Vec<Rect> = vec![[-1.5, -w1 / 2.0, l1 + w2 / 2.0, w1 / 2.0]];
    let junction = Point2::new(l1, 0.0);
    let goal = if turn == 0.0 {
        free.push([l1 - 0.1, -w2 / 2.0, l1 + l2 + 1.5, w2 / 2.0]);
        // A crossing corridor at the junction.
        let wc = width(rng);
        let (below, above) = (snap(rng.uniform(1.5, 4.0)), snap(rng.uniform(1.5, 4.0)));
        free.push([
            l1 - wc / 2.0,
            -w1 / 2.0 - below,
            l1 + wc / 2.0,
            w1 / 2.0 + above,
        ]);
        Point2::new(l1 + l2, 0.0)
    } else {
        let reach = snap(rng.uniform(1.5, 4.0));
        // The second leg, and the junction's stub on the other side (a T) or none (an L).
        let stub = if rng.index(2) == 0 { reach } else { 0.0 };
        let (lo, hi) = if turn > 0.0 {
            (-w1 / 2.0 - stub, l2 + 1.5)
        } else {
            (-(l2 + 1.5), w1 / 2.0 + stub)
        };
        free.push([l1 - w2 / 2.0, lo, l1 + w2 / 2.0, hi]);
        Point2::new(l1, turn * l2)
    };
    // A side corridor crossing the first leg.
    let ws = width(rng);
    let xs = snap(rng.uniform(
        1.5 + ws / 2.0,
        (l1 - w2 / 2.0 - ws / 2.0 - 0.5).max(1.6 + ws / 2.0),
    ));
    let (below, above) = (snap(rng.uniform(1.0, 3.5)), snap(rng.uniform(1.0, 3.5)));
    free.push([
        xs - ws / 2.0,
        -w1 / 2.0 - below,
        xs + ws / 2.0,
        w1 / 2.0 + above,
    ]);

    // Doorways: frames across a leg, the route through the gap.
    let mut frames: Vec<Rect> = Vec::new();
    let doors = 1 + rng.index(2);
    for _ in 0..doors {
        let gap = rng.uniform(1.0, 1.6);
        let thickness = 0.1;
        let on_first_leg = rng.index(2) == 0 || l2 < 2.5;
        if on_first_leg {
            // Away from the start, the side corridor and the junction.
            let x = snap(rng.uniform(1.0, l1 - w2 / 2.0 - 0.4));
            if (x - xs).abs() < ws / 2.0 + 0.3 {
                continue;
            }
            let low = snap(rng.uniform(-gap + 0.3, -0.3));
            frames.push([x, -w1 / 2.0, x + thickness, low]);
            frames.push([x, low + snap(gap), x + thickness, w1 / 2.0]);
        } else {
            let along = snap(rng.uniform(w1 / 2.0 + 0.6, l2 - 0.8));
            let low = snap(rng.uniform(-gap + 0.3, -0.3));
            let (lo, hi) = (low, low + snap(gap));
            if turn == 0.0 {
                let x = l1 + along;
                frames.push([x, -w2 / 2.0, x + thickness, lo]);
                frames.push([x, hi, x + thickness, w2 / 2.0]);
            } else {
                let y = turn * along;
                frames.push([l1 - w2 / 2.0, y, l1 + lo, y + thickness]);
                frames.push([l1 + hi, y, l1 + w2 / 2.0, y + thickness]);
            }
        }
    }

    let grid = rasterise(&free, &frames, rng.uniform(-PI, PI), rng);
    let walls = grid_walls(&grid);
    let route: Vec<Point2<f64>> = if turn == 0.0 {
        vec![Point2::origin(), goal]
    } else {
        vec![Point2::origin(), junction, goal]
    };
    let route: Vec<Point2<f64>> = route.iter().map(|&p| grid.to_world(p)).collect();
    let heading = {
        let d = route[1] - route[0];
        d.y.atan2(d.x)
    };
    Layout {
        start: [route[0].x, route[0].y, heading],
        route,
        walls,
        circles: Vec::new(),
        boxes: Vec::new(),
        floor: Floor::Grid(grid),
    }
}

/// The free rectangles less the door frames on a 0.1 m grid, laid in a
/// frame turned by `yaw_rad` and moved so that the route's start lands
/// within 1 m of the origin.
fn rasterise(free: &[Rect], frames: &[Rect], yaw_rad: f64, rng: &mut Draw) -> FreeGrid {
    const CELL_M: f64 = 0.1;
    let lo = free.iter().fold(Point2::new(0.0, 0.0), |lo, r| {
        lo.inf(&Point2::new(r[0], r[1]))
    });
    let hi = free.iter().fold(Point2::new(0.0, 0.0), |hi, r| {
        hi.sup(&Point2::new(r[2], r[3]))
    });
    let corner = Point2::new(
        (lo.x / CELL_M).floor() * CELL_M - 0.5,
        (lo.y / CELL_M).floor() * CELL_M - 0.5,
    );
    let columns = ((hi.x - corner.x) / CELL_M).ceil() as usize + 6;
    let rows = ((hi.y - corner.y) / CELL_M).ceil() as usize + 6;
    let inside = |r: &Rect, p: Point2<f64>| r[0] < p.x && p.x < r[2] && r[1] < p.y && p.y < r[3];
    let free_cells = (0..rows * columns)
        .map(|c| {
            let p = corner
                + Vector2::new(
                    ((c % columns) as f64 + 0.5) * CELL_M,
                    ((c / columns) as f64 + 0.5) * CELL_M,
                );
            free.iter().any(|r| inside(r, p)) && !frames.iter().any(|r| inside(r, p))
        })
        .collect();
    let rotation = Rotation2::new(yaw_rad);
    let translation = Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0))
        - rotation * Vector2::new(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y));
    FreeGrid {
        corner,
        cell_m: CELL_M,
        columns,
        rows,
        free: free_cells,
        rotation,
        translation,
    }
}

/// The walls between free and blocked cells, merged along rows and columns,
/// in the world frame.
fn grid_walls(grid: &FreeGrid) -> Vec<WallSpec> {
    let free = |i: isize, j: isize| {
        i >= 0
            && j >= 0
            && (i as usize) < grid.columns
            && (j as usize) < grid.rows
            && grid.free[j as usize * grid.columns + i as usize]
    };
    let local = |i: isize, j: isize| {
        grid.corner + Vector2::new(i as f64 * grid.cell_m, j as f64 * grid.cell_m)
    };
    let mut walls = Vec::new();
    let mut push = |a: Point2<f64>, b: Point2<f64>| {
        let (a, b) = (grid.to_world(a), grid.to_world(b));
        walls.push(WallSpec {
            from: [a.x, a.y],
            to: [b.x, b.y],
        });
    };
    let (columns, rows) = (grid.columns as isize, grid.rows as isize);
    // Edges along x between rows j-1 and j.
    for j in 0..=rows {
        let mut run: Option<isize> = None;
        for i in 0..=columns {
            let edge = i < columns && free(i, j - 1) != free(i, j);
            match (edge, run) {
                (true, None) => run = Some(i),
                (false, Some(from)) => {
                    push(local(from, j), local(i, j));
                    run = None;
                }
                _ => {}
            }
        }
    }
    // Edges along y between columns i-1 and i.
    for i in 0..=columns {
        let mut run: Option<isize> = None;
        for j in 0..=rows {
            let edge = j < rows && free(i - 1, j) != free(i, j);
            match (edge, run) {
                (true, None) => run = Some(j),
                (false, Some(from)) => {
                    push(local(i, from), local(i, j));
                    run = None;
                }
                _ => {}
            }
        }
    }
    walls
}

/// Boxes and pillars over 5-20 % of the square's floor (see the module
/// documentation).
fn add_clutter(layout: &mut Layout, scenario: &Scenario, rng: &mut Draw) {
    let robot_radius = scenario.robot.radius_m;
    let half = 0.5 * ARENA_SIZE_M;
    let target_m2 = rng.uniform(0.05, 0.20) * ARENA_SIZE_M * ARENA_SIZE_M;
    let walker_paths: Vec<(Point2<f64>, Point2<f64>, f64)> = scenario
        .obstacles
        .iter()
        .flat_map(|o| {
            o.path
                .windows(2)
                .map(|w| {
                    (
                        Point2::new(w[0][0], w[0][1]),
                        Point2::new(w[1][0], w[1][1]),
                        o.radius_m,
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let (start, goal) = (layout.route[0], layout.route[layout.route.len() - 1]);
    // Items in placement order: (is a box, index in its list).
    let mut placed: Vec<bool> = Vec::new();
    let mut area_m2 = 0.0;
    let mut shapes = layout.shapes();
    for _ in 0..3000 {
        if area_m2 >= target_m2 {
            break;
        }
        let centre = Point2::new(
            rng.uniform(-half + 0.2, half - 0.2),
            rng.uniform(-half + 0.2, half - 0.2),
        );
        let is_box = rng.index(10) < 6;
        let (shape, item_area) = if is_box {
            let size = [rng.uniform(0.3, 1.2), rng.uniform(0.3, 1.2)];
            let yaw = rng.uniform(-PI, PI);
            (
                Shape::rectangle(centre, Vector2::new(size[0], size[1]), yaw),
                size[0] * size[1],
            )
        } else {
            let radius = rng.uniform(0.1, 0.35);
            (
                Shape::Circle {
                    center: centre,
                    radius,
                },
                PI * radius * radius,
            )
        };
        let off_ends = shape.distance_to(start) >= robot_radius + 0.6
            && shape.distance_to(goal) >= robot_radius + 0.6;
        let off_walkers = walker_paths.iter().all(|&(a, b, r)| {
            let steps = ((b - a).norm() / 0.05).ceil().max(1.0) as usize;
            (0..=steps)
                .all(|k| shape.distance_to(a + (b - a) * (k as f64 / steps as f64)) >= r + 0.1)
        });
        let apart = shapes.iter().all(|s| match *s {
            Shape::Segment { .. } => true,
            _ => shape_gap(s, &shape) > 0.05,
        });
        if !(off_ends && off_walkers && apart) {
            continue;
        }
        match shape {
            Shape::Box { .. } => {
                let Shape::Box {
                    center,
                    half_extents,
                    axis,
                } = shape
                else {
                    continue;
                };
                layout.boxes.push(BoxSpec {
                    center: [center.x, center.y],
                    size: [2.0 * half_extents.x, 2.0 * half_extents.y],
                    yaw_rad: axis.y.atan2(axis.x),
                });
            }
            Shape::Circle { center, radius } => layout.circles.push(CircleSpec {
                center: [center.x, center.y],
                radius_m: radius,
            }),
            Shape::Segment { .. } => {}
        }
        placed.push(is_box);
        shapes.push(shape);
        area_m2 += item_area;
    }
    while !layout.passable(&layout.shapes(), robot_radius) {
        match placed.pop() {
            Some(true) => {
                layout.boxes.pop();
            }
            Some(false) => {
                layout.circles.pop();
            }
            None => break,
        }
    }
}

/// A lower bound of the gap between two solid shapes (boxes or circles),
/// m: the distance between their centres less their bounding radii, or the
/// exact distance for two circles.
fn shape_gap(a: &Shape, b: &Shape) -> f64 {
    let bound = |s: &Shape| match *s {
        Shape::Circle { center, radius } => (center, radius),
        Shape::Box {
            center,
            half_extents,
            ..
        } => (center, half_extents.norm()),
        Shape::Segment { from, to } => (from + (to - from) * 0.5, 0.5 * (to - from).norm()),
    };
    let ((ca, ra), (cb, rb)) = (bound(a), bound(b));
    (ca - cb).norm() - ra - rb
}

/// One walker of `kind`, or `None` if no valid one was found in 50 tries.
fn walker(
    kind: WalkerKind,
    options: &WorldOptions,
    layout: &Layout,
    robot_radius_m: f64,
    rng: &mut Draw,
) -> Option<ObstacleSpec> {
    let shapes = layout.shapes();
    let kind = match kind {
        WalkerKind::Mixed => [
            WalkerKind::Straight,
            WalkerKind::Turning,
            WalkerKind::StopGo,
            WalkerKind::Social,
        ][rng.index(4)],
        kind => kind,
    };
    for _ in 0..50 {
        let radius_m = rng.uniform(0.15, 0.4);
        let candidate = match kind {
            WalkerKind::Straight => crossing(layout, &shapes, radius_m, rng.uniform(0.2, 1.5), rng),
            WalkerKind::Turning => turning(layout, radius_m, rng),
            WalkerKind::StopGo | WalkerKind::Runner | WalkerKind::Social => {
                let speed = match kind {
                    WalkerKind::Runner => {
                        let low = options.v_obs_max_m_s.max(1.5) + 0.01;
                        rng.uniform(low, low.max(3.0) + 0.01)
                    }
                    WalkerKind::Social => rng.uniform(0.5, 1.5),
                    _ => rng.uniform(0.2, 1.5),
                };
                let across =
                    rng.uniform(0.0, 1.0) < if kind == WalkerKind::Social { 0.6 } else { 0.7 };
                if across {
                    crossing(layout, &shapes, radius_m, speed, rng)
                } else {
                    along(layout, radius_m, speed, rng)
                }
            }
            WalkerKind::Recorded | WalkerKind::Mixed => None,
        };
        let Some(mut spec) = candidate else {
            continue;
        };
        if kind == WalkerKind::Social {
            spec.model = WalkerModel::Social;
        }
        if kind == WalkerKind::StopGo {
            add_stops(&mut spec, layout, rng);
        }
        let path_clear = spec.model == WalkerModel::Social
            || spec.path.windows(2).all(|w| {
                layout.segment_clear(
                    &shapes,
                    Point2::new(w[0][0], w[0][1]),
                    Point2::new(w[1][0], w[1][1]),
                    radius_m,
                    0.05,
                )
            });
        let at_start = MovingObstacle::new(&spec).position_at(0.0);
        let (start, goal) = (layout.route[0], layout.route[layout.route.len() - 1]);
        let clear_of_ends = (at_start - start).norm() >= radius_m + robot_radius_m + 0.3
            && (at_start - goal).norm() >= radius_m + robot_radius_m + 0.3;
        if path_clear && clear_of_ends {
            return Some(spec);
        }
    }
    None
}

fn spec(
    radius_m: f64,
    speed_m_s: f64,
    path: &[Point2<f64>],
    mode: PathMode,
    delay_s: f64,
    offset_m: f64,
) -> ObstacleSpec {
    ObstacleSpec {
        radius_m,
        speed_m_s,
        path: path.iter().map(|p| [p.x, p.y]).collect(),
        mode,
        start_delay_s: delay_s,
        start_offset_m: offset_m,
        model: WalkerModel::Path,
        stops: Vec::new(),
    }
}

/// A ping-pong path across the route at 35-145 degrees through a point of
/// its middle half, 2-5 m long, cut where the floor or structure ends.
fn crossing(
    layout: &Layout,
    shapes: &[Shape],
    radius_m: f64,
    speed_m_s: f64,
    rng: &mut Draw,
) -> Option<ObstacleSpec> {
    let length = layout.route_length_m();
    let (point, dir) = layout.along(rng.uniform(0.25, 0.75) * length);
    let angle = dir.y.atan2(dir.x) + rng.uniform(35.0, 145.0).to_radians();
    let across = Vector2::new(angle.cos(), angle.sin());
    let total = rng.uniform(2.0, 5.0);
    let share = rng.uniform(0.2, 0.8);
    let reach = |d: Vector2<f64>, limit: f64| {
        let mut r = 0.0;
        while r + 0.05 <= limit && layout.clear(shapes, point + d * (r + 0.05), radius_m, 0.05) {
            r += 0.05;
        }
        r
    };
    if !layout.clear(shapes, point, radius_m, 0.05) {
        return None;
    }
    let back = reach(-across, share * total);
    let ahead = reach(across, (1.0 - share) * total);
    if back + ahead < 0.5 {
        return None;
    }
    let path = [point - across * back, point + across * ahead];
    Some(spec(
        radius_m,
        speed_m_s,
        &path,
        PathMode::PingPong,
        rng.uniform(0.0, 2.0),
        rng.uniform(0.0, 2.0 * (back + ahead)),
    ))
}

/// A walker along the route within 0.8 m of it: head-on (from the far
/// part towards the start) or overtaking (from behind the start, ahead).
fn along(layout: &Layout, radius_m: f64, speed_m_s: f64, rng: &mut Draw) -> Option<ObstacleSpec> {
    let length = layout.route_length_m();
    let side = rng.uniform(-0.8, 0.8);
    let head_on = rng.index(2) == 0;
    let (from_s, to_s) = if head_on {
        (
            rng.uniform(0.6, 0.95) * length,
            rng.uniform(0.05, 0.3) * length,
        )
    } else {
        (-rng.uniform(0.5, 1.5), rng.uniform(0.6, 0.95) * length)
    };
    // Corners where the route turns, shifted sideways like the rest.
    let mut stations = vec![from_s];
    let mut s = 0.0;
    let corners: Vec<f64> = layout
        .route
        .windows(2)
        .map(|w| {
            s += (w[1] - w[0]).norm();
            s
        })
        .collect();
    let (lo, hi) = (from_s.min(to_s), from_s.max(to_s));
    let mut inner: Vec<f64> = corners[..corners.len() - 1]
        .iter()
        .copied()
        .filter(|c| lo < *c && *c < hi)
        .collect();
    if head_on {
        inner.reverse();
    }
    stations.extend(inner);
    stations.push(to_s);
    let path: Vec<Point2<f64>> = stations
        .iter()
        .map(|&s| {
            let (p, d) = layout.along(s);
            p + Vector2::new(-d.y, d.x) * side
        })
        .collect();
    let speed = if head_on {
        speed_m_s
    } else {
        speed_m_s.max(0.8)
    };
    Some(spec(
        radius_m,
        speed,
        &path,
        PathMode::PingPong,
        rng.uniform(0.0, 3.0),
        0.0,
    ))
}

/// A path of 3-4 corners within 1.5 m of the route (the first 1-2.5 m off it).
fn turning(layout: &Layout, radius_m: f64, rng: &mut Draw) -> Option<ObstacleSpec> {
    let length = layout.route_length_m();
    let corners = 3 + rng.index(2);
    let path: Vec<Point2<f64>> = (0..corners)
        .map(|k| {
            let (p, d) = layout.along(rng.uniform(0.15, 0.85) * length);
            let sign = if rng.index(2) == 0 { -1.0 } else { 1.0 };
            let side = if k == 0 {
                sign * rng.uniform(1.0, 2.5)
            } else {
                rng.uniform(-1.5, 1.5)
            };
            p + Vector2::new(-d.y, d.x) * side
        })
        .collect();
    if path.windows(2).any(|w| (w[1] - w[0]).norm() < 0.5) {
        return None;
    }
    let mode = if rng.index(2) == 0 {
        PathMode::PingPong
    } else {
        PathMode::Loop
    };
    Some(spec(
        radius_m,
        rng.uniform(0.2, 1.5),
        &path,
        mode,
        rng.uniform(0.0, 2.0),
        0.0,
    ))
}

/// Two stops of 1-10 s: the first when the walker is within 1.2 m of the
/// route (if it ever is in the first 40 s), the second at random after it.
fn add_stops(spec: &mut ObstacleSpec, layout: &Layout, rng: &mut Draw) {
    let walker = MovingObstacle::new(spec);
    let near: Vec<f64> = (0..400)
        .map(|k| spec.start_delay_s + 0.1 * k as f64)
        .filter(|&t| layout.distance_to_route(walker.position_at(t)) < 1.2)
        .collect();
    let first_at = if near.is_empty() {
        spec.start_delay_s + rng.uniform(1.0, 20.0)
    } else {
        near[rng.index(near.len())]
    };
    let first_for = rng.uniform(1.0, 10.0);
    let second_at = first_at + first_for + rng.uniform(2.0, 20.0);
    spec.stops = vec![
        StopSpec {
            at_s: first_at,
            for_s: first_for,
        },
        StopSpec {
            at_s: second_at,
            for_s: rng.uniform(1.0, 10.0),
        },
    ];
}

/// A recorded scene's window over the route: up to K of the people who
/// come within 1 m of it, none starting on the robot or the goal.
fn place_recorded(
    scenario: &mut Scenario,
    options: &WorldOptions,
    layout: &Layout,
    rng: &mut Draw,
) {
    if options.scenes.is_empty() {
        return;
    }
    let (start, goal) = (layout.route[0], layout.route[layout.route.len() - 1]);
    let middle = start + (goal - start) * 0.5;
    for _ in 0..30 {
        let scene = &options.scenes[rng.index(options.scenes.len())];
        let window_s = scenario.duration_s;
        let t0 = rng.uniform(0.0, (scene.duration_s - window_s).max(0.0));
        let rotation = rng.uniform(-PI, PI);
        let in_window: Vec<Point2<f64>> = scene
            .people
            .iter()
            .flat_map(|p| p.samples.iter())
            .filter(|s| s.0 >= t0 && s.0 <= t0 + window_s)
            .map(|s| s.1)
            .collect();
        if in_window.is_empty() {
            continue;
        }
        let centre = in_window
            .iter()
            .fold(Vector2::zeros(), |sum, p| sum + p.coords)
            / in_window.len() as f64;
        let offset = middle.coords - Rotation2::new(rotation) * centre;
        let mut spec = RecordedSpec {
            file: scene.file.clone(),
            sample_step_s: scene.sample_step_s,
            offset: [offset.x, offset.y],
            rotation_rad: rotation,
            time_offset_s: t0,
            radius_m: 0.25,
            ids: Vec::new(),
        };
        let mut crossing: Vec<(u32, Arc<[crate::obstacle::TrackSample]>)> = scene
            .people
            .iter()
            .filter_map(|p| pedestrians::place(p, &spec, window_s).map(|s| (p.id, s)))
            .filter(|(_, samples)| {
                let first = samples
                    .iter()
                    .find(|s| s.0 >= 0.0)
                    .map_or(samples[0].1, |s| s.1);
                let clear = scenario.robot.radius_m + spec.radius_m + 0.3;
                (first - start).norm() >= clear
                    && (first - goal).norm() >= clear
                    && samples
                        .iter()
                        .any(|s| point_segment_distance(s.1, start, goal) < 1.0)
            })
            .collect();
        if crossing.is_empty() {
            continue;
        }
        while crossing.len() > options.obstacles {
            crossing.remove(rng.index(crossing.len()));
        }
        spec.ids = crossing.iter().map(|(id, _)| *id).collect();
        scenario.recorded_people = crossing
            .into_iter()
            .map(|(_, samples)| RecordedPerson {
                radius_m: spec.radius_m,
                samples,
            })
            .collect();
        scenario.recorded = vec![spec];
        return;
    }
}

/// The generator's random draws.
pub struct Draw(ChaCha8Rng);

impl Draw {
    /// Draws seeded by `seed` (on their own stream, apart from [`random_scenario`]'s).
    pub fn new(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(7);
        Self(rng)
    }

    /// Uniform in `[lo, hi)` (`lo` when the range is empty).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        if hi > lo {
            self.0.random_range(lo..hi)
        } else {
            lo
        }
    }

    /// Uniform in `0..n` (0 when `n` is 0).
    fn index(&mut self, n: usize) -> usize {
        self.0.random_range(0..n.max(1))
    }
}

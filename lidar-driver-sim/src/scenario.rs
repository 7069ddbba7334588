//! Scenario files: the world, the robot, the lidar and the episode limits of
//! one simulated run, in TOML.
//!
//! A scenario is read in two stages: serde structs with `deny_unknown_fields`
//! (unknown keys, missing keys and wrong types are parse errors naming the
//! key), then [`Scenario::validate`] (ranges and cross-field rules, naming the
//! key and what it allows). [`crate::World::new`] builds the world from it.
//!
//! Coordinates are metres in the world frame, headings radians
//! counter-clockwise from x. Keys with a default may be left out.
//!
//! Tables: top-level keys ([`Scenario`]), `[robot]` ([`RobotSpec`], with
//! optional wheel slip and encoder noise), `[lidar]` ([`LidarSpec`]),
//! `[[walls]]`, `[[circles]]` (pillars), `[[boxes]]`, `[[obstacles]]`
//! (walkers, [`ObstacleSpec`]: a path, a walker model `path` or `social`,
//! optional `stops = [{ at_s, for_s }, ...]`), `[[recorded]]` (a scene of
//! real people from an ETH / UCY table, [`RecordedSpec`]: `file`,
//! `sample_step_s`, placement `offset`, `rotation_rad`, `time_offset_s`,
//! `radius_m`, `ids`) and `[controller]`. A recorded file that is missing,
//! has a malformed line or a person's rows out of time order is an error
//! naming the scenario, the key `recorded[i].file`, the data file and its
//! line.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use controller::config::{
    ConfigError, InvalidValue, check_positive, check_range, load_toml, parse_toml,
};
use controller::geometry::Pose2;
use controller::pipeline::ControllerConfig;
use controller::robot::RobotParams;
use ipc_types::MAX_BEAMS;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::obstacle::{PathMode, TrackSample, WalkerModel};
use crate::pedestrians;
use crate::raycast::Shape;

/// Largest coordinate a scenario may use, m.
const MAX_COORDINATE_M: f64 = 1.0e4;

/// One simulated run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name, for reports.
    pub name: String,
    /// Episode time limit, s.
    pub duration_s: f64,
    /// Physics step, s; at most the lidar's scan period.
    pub physics_dt_s: f64,
    /// Seed of every random draw in the world: noise, slip, dropouts.
    pub seed: u64,
    /// Distance to the last waypoint within which the goal counts as
    /// reached, m (default 0.15, the controller's waypoint tolerance).
    #[serde(default = "default_goal_tolerance_m")]
    pub goal_tolerance_m: f64,
    /// The robot.
    pub robot: RobotSpec,
    /// The lidar on the robot.
    pub lidar: LidarSpec,
    /// Walls, as line segments.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Static round obstacles.
    #[serde(default)]
    pub circles: Vec<CircleSpec>,
    /// Static rectangular obstacles.
    #[serde(default)]
    pub boxes: Vec<BoxSpec>,
    /// Moving round obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Scenes of recorded people (ETH / UCY files) placed in the world.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub recorded: Vec<RecordedSpec>,
    /// The people of the `recorded` scenes, read from their files and placed
    /// ([`Scenario::load`] and [`Scenario::parse`] fill it in; a scenario built
    /// in code calls [`Scenario::read_recorded`] or fills it itself).
    #[serde(skip)]
    pub recorded_people: Vec<RecordedPerson>,
    /// The controller's parameters for this scenario (every key optional,
    /// ALGORITHM.md's defaults otherwise).
    #[serde(default)]
    pub controller: ControllerConfig,
}

/// The `[robot]` table: body, drive limits, start, path, imperfections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Start pose: x m, y m, heading rad.
    pub start: [f64; 3],
    /// Radius of the circular footprint, m.
    pub radius_m: f64,
    /// Distance between the wheels, m.
    pub wheel_base_m: f64,
    /// Largest wheel speed, m/s.
    pub max_wheel_speed_m_s: f64,
    /// Largest wheel acceleration and deceleration, m/s^2.
    pub max_accel_m_s2: f64,
    /// Waypoints (x m, y m); the last one is the goal.
    pub path: Vec<[f64; 2]>,
    /// Largest fraction of a wheel's speed lost to slip, drawn uniformly per
    /// wheel and step, 0 to 0.9 (default 0: no slip).
    #[serde(default)]
    pub slip_max_fraction: f64,
    /// Standard deviation of the encoders' speed noise, m/s (default 0).
    #[serde(default)]
    pub encoder_noise_std_m_s: f64,
}

/// The `[lidar]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LidarSpec {
    /// Number of beams, 2 to [`MAX_BEAMS`].
    pub beams: usize,
    /// Field of view, degrees, centred on the sensor's x axis; 360 is a full circle.
    pub fov_deg: f64,
    /// Smallest valid range, m.
    pub range_min_m: f64,
    /// Largest range; a beam with no hit within it reads `+inf`, m.
    pub range_max_m: f64,
    /// Scans per second, Hz.
    pub rate_hz: f64,
    /// Standard deviation of the Gaussian range noise, m.
    pub noise_std_m: f64,
    /// Probability that a beam drops out and reads `NaN` (default 0.002).
    #[serde(default = "default_dropout_probability")]
    pub dropout_probability: f64,
    /// Sensor mounting on the robot: x m, y m, yaw rad (default at the centre,
    /// facing forward).
    #[serde(default)]
    pub mount: [f64; 3],
}

/// One `[[walls]]` entry: a line segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// One end (x m, y m).
    pub from: [f64; 2],
    /// The other end (x m, y m).
    pub to: [f64; 2],
}

/// One `[[circles]]` entry: a static disc.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircleSpec {
    /// Centre (x m, y m).
    pub center: [f64; 2],
    /// Radius, m.
    pub radius_m: f64,
}

/// One `[[boxes]]` entry: a static rectangle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Centre (x m, y m).
    pub center: [f64; 2],
    /// Side lengths along the box's own x and y axes, m.
    pub size: [f64; 2],
    /// Rotation of the box, rad (default 0).
    #[serde(default)]
    pub yaw_rad: f64,
}

/// The static shapes of walls, pillars and boxes, in that order, for the
/// ray caster and the contact checks.
pub fn static_shapes(walls: &[WallSpec], circles: &[CircleSpec], boxes: &[BoxSpec]) -> Vec<Shape> {
    let point = |[x, y]: [f64; 2]| Point2::new(x, y);
    walls
        .iter()
        .map(|wall| Shape::Segment {
            from: point(wall.from),
            to: point(wall.to),
        })
        .chain(circles.iter().map(|circle| Shape::Circle {
            center: point(circle.center),
            radius: circle.radius_m,
        }))
        .chain(boxes.iter().map(|boxed| {
            let [w, h] = boxed.size;
            Shape::rectangle(point(boxed.center), Vector2::new(w, h), boxed.yaw_rad)
        }))
        .collect()
}

/// One `[[recorded]]` entry: a scene of real people replayed from a file.
///
/// The file is an ETH / UCY pedestrian table: 8 columns (`frame id x z y vx
/// vz vy`, the "obsmat" format) or 4 columns (`frame id x y`), whitespace
/// separated, rows sorted by frame. A scene point `p` lands at `offset +
/// R(rotation_rad) p` in the world; scene time (s since the file's first
/// frame) is episode time plus `time_offset_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedSpec {
    /// The trajectory file; a relative path is taken from the scenario file's folder.
    pub file: PathBuf,
    /// Seconds per sample step of the file (0.4 for the ETH and UCY obsmat files).
    pub sample_step_s: f64,
    /// Where the scene's origin lands in the world (x m, y m) (default 0, 0).
    #[serde(default)]
    pub offset: [f64; 2],
    /// Rotation of the scene about its origin, rad (default 0).
    #[serde(default)]
    pub rotation_rad: f64,
    /// Scene time at the episode's start, s (default 0).
    #[serde(default)]
    pub time_offset_s: f64,
    /// Radius of each person's disc, m (default 0.25).
    #[serde(default = "default_person_radius_m")]
    pub radius_m: f64,
    /// The ids of the people to replay (default: everyone present during the episode).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ids: Vec<u32>,
}

/// One recorded person as placed in the world.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedPerson {
    /// Radius of the disc, m.
    pub radius_m: f64,
    /// Samples: episode time s, world position m; sorted by time.
    pub samples: Arc<[TrackSample]>,
}

/// One stop of a walker: it stands for `for_s` from `at_s` on, then goes on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopSpec {
    /// When the stop begins, s since the episode started.
    pub at_s: f64,
    /// How long the walker stands, s.
    pub for_s: f64,
}

/// One `[[obstacles]]` entry: a disc walking along a path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Radius, m.
    pub radius_m: f64,
    /// Walking speed, m/s.
    pub speed_m_s: f64,
    /// Waypoints (x m, y m), at least two.
    pub path: Vec<[f64; 2]>,
    /// What happens at the end of the path.
    pub mode: PathMode,
    /// Time it stands at its start before walking, s (default 0).
    #[serde(default)]
    pub start_delay_s: f64,
    /// Distance along its path it has already walked when the episode starts,
    /// m (default 0); with the delay, this sets its phase.
    #[serde(default)]
    pub start_offset_m: f64,
    /// How it moves: `"path"` (along its path, blind; the default) or
    /// `"social"` (towards its path's waypoints in turn, steering round the
    /// robot, the other walkers and static structure by the social force
    /// model, at `speed_m_s` as its desired speed; `start_offset_m` then
    /// counts along the path's first pass only).
    #[serde(default, skip_serializing_if = "is_default_model")]
    pub model: WalkerModel,
    /// Stops (stop-and-go walkers): `{ at_s, for_s }` tables, in time order,
    /// each beginning after the start delay and after the previous stop ends.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stops: Vec<StopSpec>,
}

fn is_default_model(model: &WalkerModel) -> bool {
    *model == WalkerModel::Path
}

fn default_person_radius_m() -> f64 {
    0.25
}

fn default_goal_tolerance_m() -> f64 {
    0.15
}

fn default_dropout_probability() -> f64 {
    0.002
}

impl Scenario {
    /// Reads, parses and validates a scenario file, and reads its recorded
    /// scenes (relative paths from the file's folder).
    pub fn load(path: &Path) -> Result<Scenario, ConfigError> {
        let mut scenario: Scenario = load_toml(path)?;
        let label = path.display().to_string();
        scenario
            .validate()
            .map_err(|invalid| ConfigError::invalid(&label, invalid))?;
        scenario.read_recorded(path.parent().unwrap_or(Path::new(".")), &label)?;
        Ok(scenario)
    }

    /// Parses and validates scenario text, and reads its recorded scenes
    /// (relative paths from the working directory); `file_label` names it in
    /// errors.
    pub fn parse(text: &str, file_label: &str) -> Result<Scenario, ConfigError> {
        let mut scenario: Scenario = parse_toml(text, file_label)?;
        scenario
            .validate()
            .map_err(|invalid| ConfigError::invalid(file_label, invalid))?;
        scenario.read_recorded(Path::new("."), file_label)?;
        Ok(scenario)
    }

    /// Reads the files of the `recorded` scenes (relative paths from
    /// `base_dir`) and places their people into `recorded_people`; an
    /// unreadable or malformed file is an error naming `file_label`, the
    /// key, the data file and its line.
    pub fn read_recorded(&mut self, base_dir: &Path, file_label: &str) -> Result<(), ConfigError> {
        self.recorded_people.clear();
        for (i, spec) in self.recorded.iter().enumerate() {
            let path = base_dir.join(&spec.file);
            let people =
                pedestrians::load(&path, spec.sample_step_s).map_err(|e| ConfigError::Parse {
                    file: file_label.to_string(),
                    key: format!("recorded[{i}].file"),
                    message: e.to_string(),
                })?;
            if let Some(missing) = spec
                .ids
                .iter()
                .find(|id| !people.iter().any(|p| p.id == **id))
            {
                return Err(ConfigError::invalid(
                    file_label,
                    InvalidValue::new(
                        &format!("recorded[{i}]."),
                        "ids",
                        missing,
                        format!("ids of people in {}", path.display()),
                    ),
                ));
            }
            let chosen = people
                .iter()
                .filter(|p| spec.ids.is_empty() || spec.ids.contains(&p.id));
            self.recorded_people.extend(
                chosen
                    .filter_map(|p| pedestrians::place(p, spec, self.duration_s))
                    .map(|samples| RecordedPerson {
                        radius_m: spec.radius_m,
                        samples,
                    }),
            );
        }
        Ok(())
    }

    /// Checks every value; the error names the first key out of range.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        if self.name.trim().is_empty() {
            return Err(InvalidValue::new("", "name", "\"\"", "a non-empty name"));
        }
        check_positive("", "duration_s", self.duration_s, 1.0e6)?;
        check_range("", "goal_tolerance_m", self.goal_tolerance_m, 0.01, 10.0)?;
        self.robot.validate("robot.")?;
        self.lidar.validate("lidar.")?;
        self.controller.validate("controller.")?;
        if self.controller.mode != controller::filter::ControllerMode::Route {
            // Lockstep has no outside planner to take velocities from.
            return Err(InvalidValue::new(
                "controller.",
                "mode",
                "\"filter\"",
                "\"route\" in a scenario (the filter mode limits an outside planner's commands: the service set with the ros2 driver)",
            ));
        }
        let scan_period_s = 1.0 / self.lidar.rate_hz;
        // At least a microsecond, so that sim time in whole ns stays accurate.
        if !(self.physics_dt_s >= 1.0e-6 && self.physics_dt_s <= scan_period_s) {
            return Err(InvalidValue::new(
                "",
                "physics_dt_s",
                self.physics_dt_s,
                format!(
                    "1e-6 <= value <= the lidar's scan period, 1 / lidar.rate_hz = {scan_period_s} s"
                ),
            ));
        }
        for (i, wall) in self.walls.iter().enumerate() {
            let prefix = format!("walls[{i}].");
            check_point(&prefix, "from", &wall.from)?;
            check_point(&prefix, "to", &wall.to)?;
        }
        for (i, circle) in self.circles.iter().enumerate() {
            let prefix = format!("circles[{i}].");
            check_point(&prefix, "center", &circle.center)?;
            check_positive(&prefix, "radius_m", circle.radius_m, 100.0)?;
        }
        for (i, boxed) in self.boxes.iter().enumerate() {
            let prefix = format!("boxes[{i}].");
            check_point(&prefix, "center", &boxed.center)?;
            check_positive(&prefix, "size[0]", boxed.size[0], 1000.0)?;
            check_positive(&prefix, "size[1]", boxed.size[1], 1000.0)?;
            check_range(&prefix, "yaw_rad", boxed.yaw_rad, -100.0, 100.0)?;
        }
        for (i, obstacle) in self.obstacles.iter().enumerate() {
            obstacle.validate(&format!("obstacles[{i}]."))?;
        }
        for (i, recorded) in self.recorded.iter().enumerate() {
            recorded.validate(&format!("recorded[{i}]."))?;
        }
        Ok(())
    }

    /// The robot's waypoints; the last one is the goal.
    pub fn waypoints(&self) -> Vec<Point2<f64>> {
        self.robot
            .path
            .iter()
            .map(|&[x, y]| Point2::new(x, y))
            .collect()
    }
}

/// A valid scenario of an empty world with no noise: the paper's robot at
/// the origin with one waypoint 6 m ahead, and a 20 Hz, 360-beam lidar.
/// Tests start from it and append tables (walls, walkers) or replace lines.
pub const EMPTY_WORLD: &str = r#"
name = "base"
duration_s = 60.0
physics_dt_s = 0.005
seed = 1

[robot]
start = [0.0, 0.0, 0.0]
radius_m = 0.2
wheel_base_m = 0.3
max_wheel_speed_m_s = 1.0
max_accel_m_s2 = 1.0
path = [[6.0, 0.0]]

[lidar]
beams = 360
fov_deg = 360.0
range_min_m = 0.05
range_max_m = 8.0
rate_hz = 20.0
noise_std_m = 0.0
dropout_probability = 0.0
"#;

impl RobotSpec {
    /// Footprint and drive limits, as the controller takes them.
    pub fn params(&self) -> RobotParams {
        RobotParams {
            radius_m: self.radius_m,
            wheel_base_m: self.wheel_base_m,
            max_wheel_speed_m_s: self.max_wheel_speed_m_s,
            max_accel_m_s2: self.max_accel_m_s2,
        }
    }

    /// The start pose.
    pub fn start_pose(&self) -> Pose2 {
        let [x, y, yaw] = self.start;
        Pose2::new(x, y, yaw)
    }

    /// Checks every value; `prefix` is the keys' dotted path (`robot.`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_point(prefix, "start", &self.start)?;
        self.params().validate(prefix)?;
        if self.path.is_empty() {
            return Err(InvalidValue::new(
                prefix,
                "path",
                "[]",
                "at least 1 waypoint (the goal)",
            ));
        }
        for (i, waypoint) in self.path.iter().enumerate() {
            check_point(prefix, &format!("path[{i}]"), waypoint)?;
        }
        check_range(
            prefix,
            "slip_max_fraction",
            self.slip_max_fraction,
            0.0,
            0.9,
        )?;
        check_range(
            prefix,
            "encoder_noise_std_m_s",
            self.encoder_noise_std_m_s,
            0.0,
            1.0,
        )
    }
}

impl LidarSpec {
    /// Checks every value; `prefix` is the keys' dotted path (`lidar.`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_range(prefix, "beams", self.beams, 2, MAX_BEAMS)?;
        check_positive(prefix, "fov_deg", self.fov_deg, 360.0)?;
        check_range(prefix, "range_min_m", self.range_min_m, 0.0, 10.0)?;
        check_positive(prefix, "range_max_m", self.range_max_m, 200.0)?;
        if self.range_max_m <= self.range_min_m {
            return Err(InvalidValue::new(
                prefix,
                "range_max_m",
                self.range_max_m,
                format!("greater than range_min_m = {}", self.range_min_m),
            ));
        }
        check_positive(prefix, "rate_hz", self.rate_hz, 1000.0)?;
        check_range(prefix, "noise_std_m", self.noise_std_m, 0.0, 1.0)?;
        check_range(
            prefix,
            "dropout_probability",
            self.dropout_probability,
            0.0,
            1.0,
        )?;
        check_range(prefix, "mount[0]", self.mount[0], -5.0, 5.0)?;
        check_range(prefix, "mount[1]", self.mount[1], -5.0, 5.0)?;
        check_range(prefix, "mount[2]", self.mount[2], -100.0, 100.0)
    }
}

impl ObstacleSpec {
    /// Checks every value; `prefix` is the keys' dotted path (`obstacles[0].`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "radius_m", self.radius_m, 10.0)?;
        check_range(prefix, "speed_m_s", self.speed_m_s, 0.0, 20.0)?;
        if self.path.len() < 2 {
            return Err(InvalidValue::new(
                prefix,
                "path",
                format!("{} point(s)", self.path.len()),
                "at least 2 points",
            ));
        }
        for (i, point) in self.path.iter().enumerate() {
            check_point(prefix, &format!("path[{i}]"), point)?;
        }
        if self.path.iter().all(|p| *p == self.path[0]) {
            return Err(InvalidValue::new(
                prefix,
                "path",
                "all points equal",
                "a path of positive length",
            ));
        }
        check_range(prefix, "start_delay_s", self.start_delay_s, 0.0, 1.0e6)?;
        check_range(prefix, "start_offset_m", self.start_offset_m, 0.0, 1.0e6)?;
        let mut free_from_s = self.start_delay_s;
        for (i, stop) in self.stops.iter().enumerate() {
            let stop_prefix = format!("{prefix}stops[{i}].");
            if !(stop.at_s >= free_from_s && stop.at_s <= 1.0e6) {
                return Err(InvalidValue::new(
                    &stop_prefix,
                    "at_s",
                    stop.at_s,
                    format!(
                        "{free_from_s} <= value <= 1e6 (stops in time order, after the start \
                         delay and the previous stop's end)"
                    ),
                ));
            }
            check_positive(&stop_prefix, "for_s", stop.for_s, 1.0e6)?;
            free_from_s = stop.at_s + stop.for_s;
        }
        Ok(())
    }
}

impl RecordedSpec {
    /// Checks every value; `prefix` is the keys' dotted path (`recorded[0].`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        check_positive(prefix, "sample_step_s", self.sample_step_s, 1000.0)?;
        check_point(prefix, "offset", &self.offset)?;
        check_range(prefix, "rotation_rad", self.rotation_rad, -100.0, 100.0)?;
        check_range(prefix, "time_offset_s", self.time_offset_s, 0.0, 1.0e6)?;
        check_positive(prefix, "radius_m", self.radius_m, 10.0)
    }
}

/// Checks that every coordinate of a point or pose is within
/// [`MAX_COORDINATE_M`] (which also rules out NaN and infinity).
fn check_point(prefix: &str, key: &str, coordinates: &[f64]) -> Result<(), InvalidValue> {
    for (i, &c) in coordinates.iter().enumerate() {
        check_range(
            prefix,
            &format!("{key}[{i}]"),
            c,
            -MAX_COORDINATE_M,
            MAX_COORDINATE_M,
        )?;
    }
    Ok(())
}

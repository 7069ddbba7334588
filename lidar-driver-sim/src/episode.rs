//! Lockstep episodes: the world and a controller (the same pipeline code the
//! services run, or a baseline) stepping together, the controller at the
//! lidar's rate and the physics at `physics_dt_s`.
//!
//! The controller sees what a robot would: the simulated scan and the pose
//! integrated from the simulated wheel encoders (so slip and encoder noise,
//! when a scenario has them, reach it as odometry drift). Its wheel command
//! holds until the next scan. Each scan can be recorded as a [`TimelineRow`].

use std::io::Write;
use std::path::Path;

use controller::baseline::Baseline;
use controller::config::ConfigError;
use controller::odometry::OdometryIntegrator;
use controller::pipeline::{Pipeline, ScanController};
use ipc_types::{
    CommandStatus, LaserScan, TargetKind, TrackedObstacles, VelocityCommand, Zeroable,
};
use serde::{Deserialize, Serialize};

use crate::evaluation::EpisodeOutcome;
use crate::scenario::Scenario;
use crate::world::World;

/// Which controller drives an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// The fuzzy scheme: tracker, fuzzy controller, supervisor, steering.
    Fuzzy,
    /// Baseline: the path at the "average" speed, no avoidance.
    Constant,
    /// Baseline: a collision monitor's stop and slow-down zones.
    Zones,
}

/// One scan of an episode, as the timeline CSV has it.
#[derive(Debug, Clone, PartialEq)]
pub struct TimelineRow {
    /// Sim time of the scan, s.
    pub time_s: f64,
    /// True robot pose: x, m.
    pub x_m: f64,
    /// True robot pose: y, m.
    pub y_m: f64,
    /// True robot heading, rad.
    pub yaw_rad: f64,
    /// True forward speed, m/s.
    pub speed_m_s: f64,
    /// True clearance to the nearest moving obstacle, m.
    pub clearance_m: f64,
    /// Wheel speeds the encoders report: left, m/s.
    pub left_m_s: f64,
    /// Right, m/s.
    pub right_m_s: f64,
    /// Tracks in the obstacle list.
    pub tracks: u32,
    /// Of which moving.
    pub moving_tracks: u32,
    /// Id of the major obstacle, if any.
    pub major_id: Option<u32>,
    /// Controller input: distance, mm.
    pub distance_mm: f64,
    /// Controller input: closing speed, mm/s.
    pub closing_mm_s: f64,
    /// Defuzzified output, paper units.
    pub fuzzy_output: f64,
    /// Speed the fuzzy controller asked for, m/s.
    pub v_fuzzy_m_s: f64,
    /// The supervisor's cap, m/s (infinite when none).
    pub v_cap_m_s: f64,
    /// Speed commanded, m/s.
    pub v_cmd_m_s: f64,
    /// Wheel speeds commanded: left, m/s.
    pub cmd_left_m_s: f64,
    /// Right, m/s.
    pub cmd_right_m_s: f64,
    /// Why the command drives or holds.
    pub status: CommandStatus,
    /// How the local target was chosen.
    pub target: TargetKind,
    /// Local target: x, m.
    pub target_x_m: f64,
    /// Local target: y, m.
    pub target_y_m: f64,
    /// Memberships of the inputs' terms then strengths of the output terms,
    /// in the order of [`Timeline::membership_names`].
    pub memberships: Vec<f32>,
}

/// Every scan of an episode.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Timeline {
    /// Column names of [`TimelineRow::memberships`], e.g. `mu_distance_low`, `out_stop`.
    pub membership_names: Vec<String>,
    /// The rows, one per scan.
    pub rows: Vec<TimelineRow>,
}

impl Timeline {
    /// Writes the timeline as CSV (one header line, one line per scan;
    /// numbers in their shortest exact form, so the same episode gives the
    /// same bytes).
    pub fn write_csv(&self, mut out: impl Write) -> std::io::Result<()> {
        write!(
            out,
            "time_s,x_m,y_m,yaw_rad,speed_m_s,clearance_m,left_m_s,right_m_s,tracks,moving_tracks,major_id,\
             distance_mm,closing_mm_s,fuzzy_output,v_fuzzy_m_s,v_cap_m_s,v_cmd_m_s,\
             cmd_left_m_s,cmd_right_m_s,status,target,target_x_m,target_y_m"
        )?;
        for name in &self.membership_names {
            write!(out, ",{name}")?;
        }
        writeln!(out)?;
        for r in &self.rows {
            let major = r.major_id.map(|id| id.to_string()).unwrap_or_default();
            write!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:?},{:?},{},{}",
                r.time_s,
                r.x_m,
                r.y_m,
                r.yaw_rad,
                r.speed_m_s,
                r.clearance_m,
                r.left_m_s,
                r.right_m_s,
                r.tracks,
                r.moving_tracks,
                major,
                r.distance_mm,
                r.closing_mm_s,
                r.fuzzy_output,
                r.v_fuzzy_m_s,
                r.v_cap_m_s,
                r.v_cmd_m_s,
                r.cmd_left_m_s,
                r.cmd_right_m_s,
                r.status,
                r.target,
                r.target_x_m,
                r.target_y_m,
            )?;
            for mu in &r.memberships {
                write!(out, ",{mu}")?;
            }
            writeln!(out)?;
        }
        out.flush()
    }
}

/// What an episode produced.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeResult {
    /// The evaluation (ALGORITHM.md section 4).
    pub outcome: EpisodeOutcome,
    /// The timeline, when it was recorded.
    pub timeline: Option<Timeline>,
}

/// A world and a controller, ready to run.
pub struct Episode {
    world: World,
    controller: Box<dyn ScanController + Send>,
    odometry: OdometryIntegrator,
    scan: Box<LaserScan>,
    obstacles: Box<TrackedObstacles>,
    command: Box<VelocityCommand>,
    /// Column names of the memberships, and how many terms each fuzzy input
    /// and the output have (none for the baselines).
    membership_names: Vec<String>,
    term_counts: Vec<usize>,
    output_count: usize,
    timeline: Option<Timeline>,
}

impl Episode {
    /// Builds the episode of `scenario` driven by `policy`; the scenario's
    /// `[controller]` table configures the fuzzy policy, with a relative
    /// rule-base path taken from `base_dir`.
    pub fn new(scenario: &Scenario, policy: Policy, base_dir: &Path) -> Result<Self, ConfigError> {
        let label = scenario.name.clone();
        let world = World::new(scenario).map_err(|e| ConfigError::invalid(&label, e))?;
        let robot = scenario.robot.params();
        let waypoints = scenario.waypoints();
        let mut membership_names = Vec::new();
        let mut term_counts = Vec::new();
        let mut output_count = 0;
        let controller: Box<dyn ScanController + Send> = match policy {
            Policy::Fuzzy => {
                let config = &scenario.controller;
                let velocity = config.velocity(robot, base_dir, &label)?;
                let engine = &velocity.engine;
                for input in 0..engine.input_count() {
                    let terms = engine.term_names(input);
                    term_counts.push(terms.len());
                    for term in terms {
                        membership_names.push(format!("mu_{}_{term}", engine.input_name(input)));
                    }
                }
                output_count = engine.output_names().len();
                for output in engine.output_names() {
                    membership_names.push(format!("out_{output}"));
                }
                Box::new(Pipeline::new(config.tracking.clone(), velocity, &waypoints))
            }
            Policy::Constant => Box::new(Baseline::constant_speed(robot, &waypoints)),
            Policy::Zones => Box::new(Baseline::speed_zones(robot, &waypoints)),
        };
        Ok(Self {
            odometry: OdometryIntegrator::new(scenario.robot.start_pose(), robot.wheel_base_m),
            world,
            controller,
            scan: Box::new(LaserScan::zeroed()),
            obstacles: Box::new(TrackedObstacles::zeroed()),
            command: Box::new(VelocityCommand::zeroed()),
            membership_names,
            term_counts,
            output_count,
            timeline: None,
        })
    }

    /// Records a [`TimelineRow`] per scan.
    pub fn record_timeline(mut self) -> Self {
        self.timeline = Some(Timeline {
            membership_names: self.membership_names.clone(),
            rows: Vec::new(),
        });
        self
    }

    /// The world, for inspection.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Runs to the goal or the time limit.
    pub fn run(self) -> EpisodeResult {
        self.run_keeping_world().0
    }

    /// Runs to the goal or the time limit, and hands back the world as it
    /// ended (its social walkers know where they walked).
    pub fn run_keeping_world(mut self) -> (EpisodeResult, World) {
        let dt_s = self.world.physics_dt_s();
        let (mut left_m_s, mut right_m_s) = (0.0, 0.0);
        while !self.world.done() {
            if self.world.scan_due() {
                self.world.scan(&mut self.scan);
                let robot = self.odometry.state();
                self.controller
                    .step(&self.scan, &robot, &mut self.obstacles, &mut self.command);
                left_m_s = self.command.left_m_s;
                right_m_s = self.command.right_m_s;
                self.record_row();
            }
            self.world.step(left_m_s, right_m_s);
            let [measured_left, measured_right] = self.world.robot().measured_wheel_speeds_m_s();
            self.odometry.update(measured_left, measured_right, dt_s);
        }
        let result = EpisodeResult {
            outcome: self.world.outcome().clone(),
            timeline: self.timeline,
        };
        (result, self.world)
    }

    fn record_row(&mut self) {
        let Some(timeline) = &mut self.timeline else {
            return;
        };
        let truth = self.world.robot().state();
        let [left_m_s, right_m_s] = self.world.robot().measured_wheel_speeds_m_s();
        let obstacles = &self.obstacles;
        let command = &self.command;
        let major = obstacles.major;
        // A command that held before the fuzzy evaluation carries no memberships.
        let evaluated = command.fuzzy_input_count as usize == self.term_counts.len();
        let memberships = self
            .term_counts
            .iter()
            .zip(&command.input_memberships)
            .flat_map(|(&count, row)| row[..count].iter())
            .chain(command.output_strengths[..self.output_count].iter())
            .map(|&mu| if evaluated { mu } else { 0.0 })
            .collect();
        timeline.rows.push(TimelineRow {
            time_s: self.world.time_s(),
            x_m: truth.pose.x_m,
            y_m: truth.pose.y_m,
            yaw_rad: truth.pose.yaw_rad,
            speed_m_s: truth.v_m_s,
            clearance_m: self.world.moving_clearance_m(),
            left_m_s,
            right_m_s,
            tracks: obstacles.track_count,
            moving_tracks: obstacles.tracks().iter().filter(|t| t.is_moving()).count() as u32,
            major_id: (major.present != 0).then_some(major.track_id),
            distance_mm: major.distance_mm,
            closing_mm_s: major.closing_mm_s,
            fuzzy_output: command.fuzzy_output,
            v_fuzzy_m_s: command.v_fuzzy_m_s,
            v_cap_m_s: command.v_cap_m_s,
            v_cmd_m_s: command.v_wmr_m_s,
            cmd_left_m_s: command.left_m_s,
            cmd_right_m_s: command.right_m_s,
            status: command.command_status(),
            target: TargetKind::from_code(command.target_kind),
            target_x_m: command.target_x_m,
            target_y_m: command.target_y_m,
            memberships,
        });
    }
}

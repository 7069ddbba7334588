//! The command line, as clap parses it.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use lidar_driver_sim::generate::{WalkerKind, WorldKind};

/// Moving-obstacle avoidance for a wheeled robot with a 2D lidar: a fuzzy
/// speed controller, obstacle tracking, steering through gaps.
#[derive(Debug, Parser)]
#[command(name = "dodger", version, about, long_about = None)]
pub struct Cli {
    /// What to do; with none, `dodger run`: the whole service set on the
    /// simulated lidar with the paper's scenario.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Start the whole service set, run one episode (to the goal, the time
    /// limit or the end of the log), stop it and print the outcome.
    Run(RunArgs),
    /// Start the whole service set and run it until SIGINT or SIGTERM.
    Up(SetArgs),
    /// Run one process of the set (the launcher and systemd start these).
    Service(ServiceArgs),
    /// Watch a running set's latencies live (a table refreshed once a
    /// second); with --report-dir, write the report and its figures.
    Monitor(MonitorArgs),
    /// List the set's topics with their publishers, subscribers and rate.
    Topics(TopicsArgs),
    /// Print a topic's messages as JSON lines.
    Echo(EchoArgs),
    /// Install the binary, scenarios, configuration and systemd units.
    Install(InstallArgs),
    /// Resolve the configuration (and the sim world's scenario) into the
    /// run plan every process of the set runs on, as JSON: what
    /// `dodger-service NAME --plan F` reads (the systemd units do).
    Plan(PlanArgs),
    /// Measure the running system: fault injection, latency, jitter.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Evaluate or draw the fuzzy velocity controller.
    #[command(subcommand)]
    Fuzzy(FuzzyCommand),
    /// Run the algorithm against the simulated world, in one process.
    #[command(subcommand)]
    Sim(SimCommand),
    /// Run the tracker over a recording as fast as it goes (lockstep) and
    /// write one CSV row per track per scan.
    Track(TrackArgs),
    /// Score a part of the algorithm against a recording's annotations.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// Talk to a lidar: `dodger lidar probe`.
    #[command(subcommand)]
    Lidar(LidarCommand),
    /// Talk to the robot's motor controller.
    #[command(subcommand)]
    Wheels(WheelsCommand),
    /// Emulate a device on a pseudo-terminal, fed by the simulated world.
    #[command(subcommand)]
    Emulate(EmulateCommand),
}

/// The recording and the tracker's settings of `dodger track` and `dodger eval`.
#[derive(Debug, Clone, Args)]
pub struct OfflineArgs {
    /// The recording (CARMEN log or ROS 1 bag, `.bag.zip` too).
    #[arg(long, value_name = "F")]
    pub log: PathBuf,
    /// The configuration file whose `[controller.tracking]` and `[robot]`
    /// are used (default: as for `dodger run`).
    #[arg(long, value_name = "F")]
    pub config: Option<PathBuf>,
    /// Override one configuration key (repeatable), e.g.
    /// `--set controller.tracking.gate_m=0.4`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
}

/// `dodger track`
#[derive(Debug, Args)]
pub struct TrackArgs {
    /// The recording and settings.
    #[command(flatten)]
    pub offline: OfflineArgs,
    /// The CSV file to write.
    #[arg(long, value_name = "F.csv")]
    pub out: PathBuf,
}

/// `dodger eval ...`
#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// CLEAR MOT figures of the tracker against the recording's annotated
    /// people (the leg_tracker benchmarks' protocol by default).
    Tracking(EvalTrackingArgs),
}

/// Which tracks are scored as people.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScoredTracks {
    /// Tracks moving now.
    Moving,
    /// Walkers: moving and stopped tracks.
    Walkers,
    /// Every track, static ones too.
    All,
}

/// How tracks and people are paired in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MatchingArg {
    /// Last frame's pairs kept within the gate, then a minimum-distance
    /// assignment (the authors').
    Keep,
    /// A minimum-distance assignment in every frame.
    Optimal,
}

/// When a match is an identity switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IdSwitchArg {
    /// The track was last matched to another person, or it is new and the
    /// person was last matched to another track (the authors').
    Either,
    /// The person was last matched to another track (Bernardin and Stiefelhagen).
    Person,
}

/// `dodger eval tracking`
#[derive(Debug, Args)]
pub struct EvalTrackingArgs {
    /// The recording and settings.
    #[command(flatten)]
    pub offline: OfflineArgs,
    /// Which tracks count as people.
    #[arg(long, value_enum, default_value_t = ScoredTracks::Walkers)]
    pub score: ScoredTracks,
    /// Farthest apart a match may be, m (the authors': 0.75).
    #[arg(long, value_name = "M", default_value_t = 0.75)]
    pub gate_m: f64,
    /// How tracks and people are paired.
    #[arg(long, value_enum, default_value_t = MatchingArg::Keep)]
    pub matching: MatchingArg,
    /// When a match is an identity switch.
    #[arg(long, value_enum, default_value_t = IdSwitchArg::Either)]
    pub id_switch: IdSwitchArg,
    /// Count only bearings from A to B degrees in the laser frame, e.g.
    /// `--window-deg=-80,12` (default: the authors' window for the
    /// recording: -80,12 for `general_tracking_moving_*`, none otherwise).
    #[arg(
        long,
        value_name = "A,B",
        value_delimiter = ',',
        num_args = 2,
        allow_hyphen_values = true
    )]
    pub window_deg: Option<Vec<f64>>,
    /// Count every bearing, whatever the recording.
    #[arg(long, conflicts_with = "window_deg")]
    pub no_window: bool,
    /// Only the annotated person with this id (a followed person).
    #[arg(long, value_name = "ID")]
    pub person: Option<u32>,
    /// Draw the tracks over the annotations to this PNG or SVG.
    #[arg(long, value_name = "F")]
    pub plot: Option<PathBuf>,
    /// Write how the scorer judged every track and person of every frame
    /// to this CSV (scan, time, match/switch/miss/fp, ids, laser-frame position).
    #[arg(long, value_name = "F")]
    pub dump: Option<PathBuf>,
    /// Print the figures as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `dodger wheels ...`
#[derive(Debug, Subcommand)]
pub enum WheelsCommand {
    /// Read the board's version and encoders; moves nothing.
    Probe(WheelsProbeArgs),
}

/// The motor-controller protocols.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WheelProtocol {
    /// Basicmicro RoboClaw, packet serial.
    Roboclaw,
    /// ODrive (firmware 0.5.x), ASCII protocol.
    Odrive,
}

/// `dodger wheels probe`
#[derive(Debug, Args)]
pub struct WheelsProbeArgs {
    /// The board's protocol.
    #[arg(long)]
    pub backend: WheelProtocol,
    /// Its serial device, e.g. /dev/ttyACM0.
    #[arg(long, value_name = "P")]
    pub port: PathBuf,
    /// Baud rate.
    #[arg(long, value_name = "B", default_value_t = 115_200)]
    pub baud: u32,
    /// The RoboClaw's packet-serial address (128 to 135).
    #[arg(long, value_name = "A", default_value_t = 128)]
    pub address: u8,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `dodger lidar ...`
#[derive(Debug, Subcommand)]
pub enum LidarCommand {
    /// Connect, print model, firmware, serial number, health, beams, rate
    /// and one scan's summary, and exit.
    Probe(crate::commands::lidar::ProbeArgs),
}

/// `dodger emulate ...`
#[derive(Debug, Subcommand)]
pub enum EmulateCommand {
    /// A lidar scanning a scenario's world in real time.
    Lidar(crate::commands::emulate::EmulateLidarArgs),
    /// A motor controller driving the sim driver's wheels.
    Wheels(EmulateWheelsArgs),
    /// A ROS 2 robot over DDS (scans, odometry, `cmd_vel`) in a
    /// scenario's world.
    Ros2(crate::commands::emulate_ros2::EmulateRos2Args),
}

/// `dodger emulate wheels`
#[derive(Debug, Args)]
pub struct EmulateWheelsArgs {
    /// The protocol the emulated board speaks.
    #[arg(long, visible_alias = "backend")]
    pub protocol: WheelProtocol,
    /// Where to link the pty's device (give it as `actuator.port`).
    #[arg(long, value_name = "PATH")]
    pub pty_link: PathBuf,
    /// The service set's shared-memory prefix.
    #[arg(long, default_value = "dodger")]
    pub prefix: String,
    /// Encoder counts per metre of wheel travel (as `actuator.counts_per_m`).
    #[arg(long, value_name = "N", default_value_t = 10_000.0)]
    pub counts_per_m: f64,
    /// ODrive: motor turns per metre of wheel travel (as
    /// `actuator.odrive.turns_per_m`).
    #[arg(long, value_name = "N", default_value_t = 2.0)]
    pub turns_per_m: f64,
    /// The RoboClaw's packet-serial address (128 to 135).
    #[arg(long, value_name = "A", default_value_t = 128)]
    pub address: u8,
}

/// Which configuration the service set runs with.
#[derive(Debug, Clone, Default, Args)]
pub struct SetArgs {
    /// The configuration file (default: `$DODGER_CONFIG`, `./dodger.toml`,
    /// `/etc/dodger/dodger.toml`, the first that exists).
    #[arg(long, value_name = "F")]
    pub config: Option<PathBuf>,
    /// Override one configuration key (repeatable), e.g.
    /// `--set timing.command_timeout_ms=200`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
    /// The sim driver's scenario (sets `lidar.scenario`).
    #[arg(long, value_name = "F")]
    pub scenario: Option<PathBuf>,
    /// The lidar driver (sets `lidar.driver`; `replay` also sets
    /// `actuator.backend = "none"`).
    #[arg(long, value_enum)]
    pub driver: Option<DriverArg>,
    /// The recording to replay (sets `lidar.log`).
    #[arg(long, value_name = "F")]
    pub log: Option<PathBuf>,
    /// Replay speed, 1 = recorded rate (sets `lidar.speed`).
    #[arg(long, value_name = "X")]
    pub speed: Option<f64>,
    /// The shared-memory prefix of the set (sets `prefix`).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Do not start the monitor process.
    #[arg(long)]
    pub no_monitor: bool,
    /// Write a CSV row per velocity command to this file (flushed every
    /// second, so even a killed launcher loses at most the last second).
    #[arg(long, value_name = "F.csv")]
    pub timeline: Option<PathBuf>,
}

/// `dodger run`
#[derive(Debug, Clone, Default, Args)]
pub struct RunArgs {
    /// The set's configuration.
    #[command(flatten)]
    pub set: SetArgs,
    /// Stop after this many seconds of wall-clock time at the latest.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Also write the summary as JSON to this file.
    #[arg(long, value_name = "F")]
    pub summary_json: Option<PathBuf>,
}

/// `dodger plan`
#[derive(Debug, Clone, Args)]
pub struct PlanArgs {
    /// The configuration to resolve.
    #[command(flatten)]
    pub set: SetArgs,
    /// Write the plan here (created with its folder; default: stdout).
    #[arg(long, value_name = "F")]
    pub out: Option<PathBuf>,
}

/// `dodger service`
#[derive(Debug, Args)]
pub struct ServiceArgs {
    /// The process: lidar, tracker, fuzzy-controller, actuator, monitor or
    /// bridge.
    pub name: String,
    /// The configuration file.
    #[arg(long, value_name = "F", conflicts_with = "plan")]
    pub config: Option<PathBuf>,
    /// Override one configuration key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with = "plan")]
    pub settings: Vec<String>,
    /// The run plan a launcher resolved (JSON), in place of the
    /// configuration.
    #[arg(long, value_name = "F")]
    pub plan: Option<PathBuf>,
}

/// `dodger monitor`
#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// The set's shared-memory prefix.
    #[arg(long, default_value = "dodger")]
    pub prefix: String,
    /// Write `report.json` (every second and on exit) and the figures here.
    #[arg(long, value_name = "D")]
    pub report_dir: Option<PathBuf>,
    /// Serve the figures in the Prometheus text format on this address.
    #[arg(long, value_name = "ADDR")]
    pub prometheus: Option<String>,
}

/// `dodger topics`
#[derive(Debug, Args)]
pub struct TopicsArgs {
    /// The set's shared-memory prefix.
    #[arg(long, default_value = "dodger")]
    pub prefix: String,
    /// How long each topic's rate is measured, s.
    #[arg(long, default_value_t = 1.0)]
    pub sample: f64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `dodger echo`
#[derive(Debug, Args)]
pub struct EchoArgs {
    /// scan, odom, obstacles, cmd, actuator, timing, sim/status, cmd_in (the
    /// outside planner's requests, filter mode) or route (the bridge's routes).
    pub topic: String,
    /// Stop after this many messages.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub timeout: Option<f64>,
    /// The set's shared-memory prefix.
    #[arg(long, default_value = "dodger")]
    pub prefix: String,
}

/// `dodger bench ...`
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// The fault-injection table: every service killed and hung while the
    /// robot drives; time to stopped wheels, recovery.
    Faults(crate::commands::faults::FaultsArgs),
    // -- bench latency / jitter (src/commands/bench/) --
    /// A bare iceoryx2 hop against our services' hops and sensor-to-actuator
    /// latency, under the same load, in alternating rounds.
    Latency(crate::commands::bench::LatencyArgs),
    /// Our fixed-rate loop's wake-up lateness against cyclictest (or a bare
    /// clock_nanosleep loop), measured in one run.
    Jitter(crate::commands::bench::JitterArgs),
    /// The receiving process of `bench latency`'s bare hop.
    #[command(hide = true)]
    Peer(crate::commands::bench::PeerArgs),
    /// A bare ticker beside `bench latency`'s bare hop.
    #[command(hide = true)]
    Ticker(crate::commands::bench::TickerArgs),
    // -- end bench latency / jitter --
    /// Resident memory of each service of `dodger up`, split by what is
    /// mapped (binary, libraries, shared memory, heap and stacks).
    Memory(crate::commands::bench::MemoryArgs),
    /// The lidar drivers (rplidar on a pty, hokuyo on loopback TCP) from
    /// the last byte of a scan to its publish on `scan`, against a bare
    /// read-and-publish loop on the same line, in alternating rounds.
    ScanLatency(crate::commands::bench::ScanLatencyArgs),
}

/// `dodger install`
#[derive(Debug, Args)]
pub struct InstallArgs {
    /// Installation prefix (`<P>/bin/dodger`, `<P>/share/dodger`).
    #[arg(long, value_name = "P", default_value = "/usr/local")]
    pub prefix: PathBuf,
    /// Folder of the configuration file.
    #[arg(long, value_name = "D", default_value = "/etc/dodger")]
    pub config_dir: PathBuf,
    /// Folder of the systemd units.
    #[arg(long, value_name = "D", default_value = "/etc/systemd/system")]
    pub unit_dir: PathBuf,
}

/// The lidar drivers `--driver` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DriverArg {
    /// The simulated world.
    Sim,
    /// A recorded log.
    Replay,
}

/// `dodger sim ...`
#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Run one scenario file in lockstep and print its outcome.
    Run(SimRunArgs),
    /// Run many random arenas in parallel and print the rates.
    Batch(SimBatchArgs),
}

/// Which controller drives, and how the fuzzy one is set up.
#[derive(Debug, Args)]
pub struct ControllerArgs {
    /// Controller parameters (a TOML file with `[tracking]`, `[fuzzy]`,
    /// `[steering]`, `[supervisor]`, `[crossing]` tables), replacing the
    /// scenario's `[controller]` table; the flags below apply on top.
    #[arg(long, value_name = "F")]
    pub controller_config: Option<PathBuf>,
    /// The controller: the fuzzy scheme or a baseline.
    #[arg(long, value_enum, default_value_t = PolicyArg::Fuzzy)]
    pub controller: PolicyArg,
    /// The fuzzy engine's operators.
    #[arg(long, value_enum)]
    pub fuzzy_variant: Option<FuzzyVariant>,
    /// The velocity estimator of the tracker.
    #[arg(long, value_enum)]
    pub estimator: Option<EstimatorArg>,
    /// The major-obstacle selector.
    #[arg(long, value_enum)]
    pub selector: Option<SelectorArg>,
    /// The safety supervisor (ALGORITHM.md section 2b); `off` together with
    /// `--crossing off --selector paper` runs the paper as published.
    #[arg(long, value_enum)]
    pub supervisor: Option<SupervisorArg>,
    /// The crossing planner and its detours round walkers' lanes (beyond
    /// ALGORITHM.md; see the controller crate's `crossing` and `route` modules).
    #[arg(long, value_enum)]
    pub crossing: Option<Switch>,
}

/// `dodger sim run`
#[derive(Debug, Args)]
pub struct SimRunArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// Print the outcome as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Draw the run (map and time series) to this `.png` or `.svg`.
    #[arg(long, value_name = "F.png|F.svg")]
    pub plot: Option<PathBuf>,
    /// Write one CSV row per scan to this file.
    #[arg(long, value_name = "F.csv")]
    pub timeline: Option<PathBuf>,
    /// The controller.
    #[command(flatten)]
    pub controller: ControllerArgs,
}

/// `dodger sim batch`
#[derive(Debug, Args)]
pub struct SimBatchArgs {
    /// Moving obstacles per arena (for recorded walkers, the most people kept).
    #[arg(long, default_value_t = 1)]
    pub obstacles: usize,
    /// The layout: the open walled square, the square with boxes and
    /// pillars, corridors with doorways and junctions, or one of them drawn
    /// per episode.
    #[arg(long, value_enum, default_value_t = WorldKind::Open)]
    pub world: WorldKind,
    /// The walkers' model.
    #[arg(long, value_enum, default_value_t = WalkerKind::Straight)]
    pub walkers: WalkerKind,
    /// The folder holding the ETH / UCY obsmat files that `--walkers
    /// recorded` replays.
    #[arg(long, value_name = "DIR", default_value = "../shared/data/pedestrians")]
    pub pedestrians: PathBuf,
    /// Number of episodes.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of the batch.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the figures as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write the scenario of every episode with a robot-fault collision or
    /// that missed the goal into this folder (`episode-N.toml`), to replay
    /// with `dodger sim run`.
    #[arg(long, value_name = "DIR")]
    pub save_failures: Option<PathBuf>,
    /// The controller.
    #[command(flatten)]
    pub controller: ControllerArgs,
}

/// The controllers `--controller` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PolicyArg {
    /// The fuzzy scheme.
    Fuzzy,
    /// Constant "average" speed, no avoidance.
    Constant,
    /// Collision-monitor stop and slow-down zones.
    Zones,
}

/// The estimators `--estimator` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EstimatorArg {
    /// Finite difference (paper Eq. 3).
    Fd,
    /// Constant-velocity Kalman filter.
    Kf,
}

/// The selectors `--selector` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SelectorArg {
    /// Smallest predicted distance (paper Eq. 5).
    Paper,
    /// Smallest distance at the closest point of approach.
    Cpa,
}

/// Which safety supervisor caps the speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SupervisorArg {
    /// On, with the configured reach model (by default walkers move along
    /// their line of travel, turning back at any moment).
    On,
    /// Off.
    Off,
    /// On, with ALGORITHM.md 2b's worst case: every moving track may come
    /// straight at the robot at `v_obs_max_m_s`.
    WorstCase,
}

/// On or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    /// On.
    On,
    /// Off.
    Off,
}

/// `dodger fuzzy ...`
#[derive(Debug, Subcommand)]
pub enum FuzzyCommand {
    /// Read `distance_mm,closing_mm` CSV rows on stdin and write
    /// `distance_mm,closing_mm,output,speed_mps` on stdout.
    Eval(FuzzyEvalArgs),
    /// Draw the control surface (output over distance and closing speed) as
    /// a heat map with contour lines.
    Surface(FuzzySurfaceArgs),
}

/// Which rule base and operators to use.
#[derive(Debug, Args)]
pub struct RuleBaseArgs {
    /// A rule-base TOML file (default: the paper's, ALGORITHM.md section 2).
    #[arg(long, value_name = "F")]
    pub config: Option<PathBuf>,
    /// Override the rule base's operators.
    #[arg(long, value_enum)]
    pub variant: Option<FuzzyVariant>,
    /// Speed per unit of output, (m/s) per unit.
    #[arg(long, default_value_t = 0.1)]
    pub speed_scale: f64,
}

/// `dodger fuzzy eval`
#[derive(Debug, Args)]
pub struct FuzzyEvalArgs {
    /// The rule base.
    #[command(flatten)]
    pub rules: RuleBaseArgs,
}

/// `dodger fuzzy surface`
#[derive(Debug, Args)]
pub struct FuzzySurfaceArgs {
    /// The figure to write: `.png` or `.svg`.
    #[arg(long, value_name = "F.png|F.svg")]
    pub out: PathBuf,
    /// The rule base.
    #[command(flatten)]
    pub rules: RuleBaseArgs,
}

/// The AND and aggregation operators of the fuzzy engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FuzzyVariant {
    /// min AND, max aggregation (the paper's).
    MinMax,
    /// product AND, sum aggregation (monotone in both inputs).
    ProductSum,
}

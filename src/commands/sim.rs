//! `dodger sim run` and `dodger sim batch`: the algorithm against the
//! simulated world, in one process, in lockstep.

use std::fs::File;
use std::io::{BufWriter, IsTerminal};
use std::path::Path;

use anyhow::{Context, Result};
use controller::config::{ConfigError, load_toml};
use controller::fuzzy::{Aggregation, AndOperator};
use controller::perception::{Estimator, Selector};
use controller::pipeline::ControllerConfig;
use controller::safety::ObstacleSpeed;
use indicatif::{ProgressBar, ProgressStyle};
use lidar_driver_sim::batch::{BatchOptions, BatchSummary, run_batch};
use lidar_driver_sim::{Episode, EpisodeOutcome, Policy, Scenario};

use crate::cli::{
    ControllerArgs, EstimatorArg, FuzzyVariant, PolicyArg, SelectorArg, SimCommand, SupervisorArg,
    Switch,
};
use crate::plot;

/// Runs a `dodger sim` subcommand.
pub fn run(command: SimCommand) -> Result<()> {
    match command {
        SimCommand::Run(args) => {
            let mut scenario = Scenario::load(&args.scenario)?;
            apply(&args.controller, &mut scenario.controller)?;
            let base_dir = args.scenario.parent().unwrap_or(Path::new("."));
            let mut episode =
                Episode::new(&scenario, policy(args.controller.controller), base_dir)?;
            let record = args.timeline.is_some() || args.plot.is_some();
            if record {
                episode = episode.record_timeline();
            }
            let (result, world) = episode.run_keeping_world();
            if let (Some(path), Some(timeline)) = (&args.timeline, &result.timeline) {
                let file = File::create(path)
                    .with_context(|| format!("cannot create {}", path.display()))?;
                timeline
                    .write_csv(BufWriter::new(file))
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            if let (Some(path), Some(timeline)) = (&args.plot, &result.timeline) {
                let figure =
                    plot::episode::EpisodeFigure::new(&scenario, &world, timeline, &result.outcome);
                plot::render(path, (1400, 800), &figure)?;
            }
            if args.json {
                println!("{}", serde_json::to_string(&result.outcome)?);
            } else {
                print_outcome(&scenario.name, &result.outcome);
            }
            Ok(())
        }
        SimCommand::Batch(args) => {
            let mut controller = ControllerConfig::default();
            apply(&args.controller, &mut controller)?;
            let options = BatchOptions {
                obstacles: args.obstacles,
                world: args.world,
                walkers: args.walkers,
                pedestrians_dir: args.pedestrians.clone(),
                episodes: args.episodes,
                seed: args.seed,
                policy: policy(args.controller.controller),
                controller,
                save_failures: args.save_failures.clone(),
            };
            let bar = if std::io::stderr().is_terminal() {
                let bar = ProgressBar::new(args.episodes as u64);
                bar.set_style(
                    ProgressStyle::with_template("{bar:40} {pos}/{len} episodes, {eta} left")
                        .unwrap_or_else(|_| ProgressStyle::default_bar()),
                );
                bar
            } else {
                ProgressBar::hidden()
            };
            let summary = run_batch(&options, || bar.inc(1))?;
            bar.finish_and_clear();
            if args.json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                print_summary(&summary);
            }
            Ok(())
        }
    }
}

fn policy(arg: PolicyArg) -> Policy {
    match arg {
        PolicyArg::Fuzzy => Policy::Fuzzy,
        PolicyArg::Constant => Policy::Constant,
        PolicyArg::Zones => Policy::Zones,
    }
}

/// Applies the command-line choices over a controller configuration.
fn apply(args: &ControllerArgs, config: &mut ControllerConfig) -> Result<()> {
    if let Some(path) = &args.controller_config {
        let loaded: ControllerConfig = load_toml(path)?;
        loaded
            .validate("")
            .map_err(|e| ConfigError::invalid(path.display().to_string(), e))?;
        *config = loaded;
    }
    match args.fuzzy_variant {
        Some(FuzzyVariant::MinMax) => {
            config.fuzzy.and = Some(AndOperator::Min);
            config.fuzzy.aggregation = Some(Aggregation::Max);
        }
        Some(FuzzyVariant::ProductSum) => {
            config.fuzzy.and = Some(AndOperator::Product);
            config.fuzzy.aggregation = Some(Aggregation::Sum);
        }
        None => {}
    }
    match args.estimator {
        Some(EstimatorArg::Fd) => config.tracking.estimator = Estimator::Fd,
        Some(EstimatorArg::Kf) => config.tracking.estimator = Estimator::Kf,
        None => {}
    }
    match args.selector {
        Some(SelectorArg::Paper) => config.tracking.selector = Selector::Paper,
        Some(SelectorArg::Cpa) => config.tracking.selector = Selector::Cpa,
        None => {}
    }
    match args.supervisor {
        Some(SupervisorArg::On) => config.supervisor.enabled = true,
        Some(SupervisorArg::Off) => config.supervisor.enabled = false,
        Some(SupervisorArg::WorstCase) => {
            config.supervisor.enabled = true;
            config.supervisor.obstacle_speed = ObstacleSpeed::WorstCase;
        }
        None => {}
    }
    if let Some(switch) = args.crossing {
        config.crossing.enabled = switch == Switch::On;
    }
    Ok(())
}

fn print_outcome(name: &str, o: &EpisodeOutcome) {
    println!("scenario            {name}");
    match o.time_to_goal_s {
        Some(t) => println!("goal                reached after {t:.2} s"),
        None => println!("goal                not reached in {:.1} s", o.sim_time_s),
    }
    println!(
        "collisions          {} ({} while the robot moved, {} of them with structure; {} while it stood)",
        o.collisions,
        o.robot_fault_collisions,
        o.static_fault_collisions(),
        o.passive_collisions()
    );
    print_motion(o);
}

/// The lines of an episode's outcome that `dodger sim` and `dodger run`
/// print alike: clearance, time stopped, path length, scans.
pub(crate) fn print_motion(o: &EpisodeOutcome) {
    println!(
        "min clearance       {:.3} m (moving obstacles: {:.3} m)",
        o.min_clearance_m, o.min_moving_clearance_m
    );
    println!("time stopped        {:.2} s", o.stopped_time_s);
    println!("path length         {:.2} m", o.path_length_m);
    println!("scans               {}", o.scans);
}

fn print_summary(s: &BatchSummary) {
    println!(
        "episodes                     {} with {} obstacles ({} world, {} walkers)",
        s.episodes,
        s.obstacles,
        s.world.name(),
        s.walkers.name()
    );
    println!("goal rate                    {:.3}", s.goal_rate);
    println!(
        "robot-fault collision rate   {:.3}",
        s.robot_fault_collision_rate
    );
    println!(
        "static-fault collision rate  {:.3}",
        s.static_fault_collision_rate
    );
    println!(
        "passive collision rate       {:.3}",
        s.passive_collision_rate
    );
    println!("collision rate               {:.3}", s.collision_rate);
    println!(
        "mean time stopped            {:.2} s",
        s.mean_stopped_time_s
    );
    match s.mean_time_to_goal_s {
        Some(t) => println!("mean time to goal            {t:.2} s"),
        None => println!("mean time to goal            (no episode reached it)"),
    }
    println!("p5 min clearance             {:.3} m", s.p5_min_clearance_m);
    println!(
        "throughput                   {:.1} episodes/s, {:.0} sim s per wall s ({} threads)",
        s.episodes_per_s, s.sim_seconds_per_wall_second, s.threads
    );
}

//! The launcher (`dodger run`, `dodger up`): starts the service set as
//! separate processes, supervises them (a service that dies is restarted
//! with bounded backoff while the others keep their fail-safe behaviour),
//! ends the episode at the goal, the time limit or the end of the log,
//! stops the set cleanly and reports what happened.
//!
//! Every child is the `dodger` binary itself (`dodger service <name>
//! --config <file>`), given the launcher's effective configuration as a
//! file, so all processes agree. Children die with the launcher (the kernel
//! sends them SIGTERM when it exits, see [`die_with_parent`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use std::io::Write;

use ipc_types::{SimStatus, TrackedObstacles, VelocityCommand, topic};
use lidar_driver_sim::EpisodeOutcome;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use serde::Serialize;

use crate::config::{DriverKind, Service};
use crate::plan::RunPlan;
use crate::process::ServiceProgram;
use runtime::clock::s_to_ns;
use runtime::ipc::{
    Bus, BusError, cleanup_dead_nodes, iceoryx2_config, remove_global_segment_if_unused,
};
use runtime::ticker::{Ticker, TickerError};
use runtime::waiter::{Waiter, WaiterError, Wake};

/// Why the launcher failed.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// A child could not be started.
    #[error("cannot start `{name}`: {source}")]
    Spawn {
        /// The process.
        name: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The run plan could not be written.
    #[error("cannot write the run plan {path}: {reason}")]
    PlanFile {
        /// Where.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// Shared memory failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The supervision loop's waiter failed.
    #[error(transparent)]
    Waiter(#[from] WaiterError),
    /// The supervision tick failed.
    #[error(transparent)]
    Ticker(#[from] TickerError),
    /// The timeline could not be written.
    #[error("cannot write the timeline {path}: {reason}")]
    Timeline {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
}

/// How long the set runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunMode {
    /// One episode: until the goal, the time limit or the end of the log,
    /// or `duration_s` if given (whichever comes first), or a signal.
    Episode {
        /// Wall-clock limit, s.
        duration_s: Option<f64>,
    },
    /// Until SIGINT or SIGTERM (`dodger up`).
    UntilSignal,
}

/// What to launch.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// The run's plan (configuration and scenario), handed to every child.
    pub plan: RunPlan,
    /// What the children run.
    pub program: ServiceProgram,
    /// How long to run.
    pub mode: RunMode,
    /// Write a CSV row per velocity command here (flushed every second and
    /// at the end, so a killed launcher loses at most the last second).
    pub timeline: Option<PathBuf>,
    /// Extra processes of the set to start with the stages, by name (the
    /// monitor, the bridge); they are stopped last.
    pub companions: Vec<String>,
}

/// How the episode went, as the launcher saw it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunSummary {
    /// The lidar driver.
    pub driver: String,
    /// Wall-clock time the set ran, s.
    pub wall_time_s: f64,
    /// Why the run ended.
    pub ended_by: String,
    /// The sim world's account (sim driver only; ALGORITHM.md section 4).
    pub sim: Option<EpisodeOutcome>,
    /// Obstacle lists seen.
    pub obstacle_lists: u64,
    /// Distinct track ids seen.
    pub tracks: u64,
    /// Distinct track ids ever classified moving.
    pub moving_tracks: u64,
    /// Lists with at least one moving track.
    pub lists_with_moving_tracks: u64,
    /// Moving tracks in the busiest list of each second of sensor time
    /// since the first list (for a replay: seconds into the recording).
    pub moving_tracks_by_second: Vec<u32>,
    /// Service restarts, by service.
    pub restarts: BTreeMap<String, u32>,
}

/// The sim world's account of the episode, as its last status message had it.
fn sim_outcome(s: &SimStatus) -> EpisodeOutcome {
    EpisodeOutcome {
        goal_reached: s.goal_reached != 0,
        time_to_goal_s: (s.time_to_goal_s >= 0.0).then_some(s.time_to_goal_s),
        collisions: s.collisions,
        robot_fault_collisions: s.robot_fault_collisions,
        min_clearance_m: s.min_clearance_m,
        min_moving_clearance_m: s.min_moving_clearance_m,
        stopped_time_s: s.stopped_time_s,
        path_length_m: s.path_length_m,
        scans: s.scans,
        sim_time_s: s.sim_time_s,
        // The status message carries counts, not the log of contacts.
        collision_log: Vec::new(),
    }
}

/// The environment variable through which a launcher tells its children
/// its process id.
pub const LAUNCHER_PID_ENV: &str = "DODGER_LAUNCHER_PID";

/// For a process started by a launcher: receive SIGTERM when the launcher
/// dies, and exit at once if it is already gone (it was killed before this
/// process got here). Services call this first thing; under systemd (no
/// launcher) it does nothing.
pub fn die_with_parent() {
    let Some(launcher) = std::env::var(LAUNCHER_PID_ENV)
        .ok()
        .and_then(|v| v.parse::<i32>().ok())
    else {
        return;
    };
    let _ = nix::sys::prctl::set_pdeathsig(Some(Signal::SIGTERM));
    if nix::unistd::getppid() != Pid::from_raw(launcher) {
        std::process::exit(0);
    }
}

/// One supervised child process.
struct Supervised {
    name: String,
    args: Vec<String>,
    child: Option<Child>,
    deaths_in_a_row: u32,
    restart_at: Option<Instant>,
    started_at: Instant,
}

impl Supervised {
    fn spawn(&mut self, executable: &Path) -> Result<(), LaunchError> {
        let child = Command::new(executable)
            .args(&self.args)
            .env(LAUNCHER_PID_ENV, std::process::id().to_string())
            .spawn()
            .map_err(|source| LaunchError::Spawn {
                name: self.name.clone(),
                source,
            })?;
        self.child = Some(child);
        self.started_at = Instant::now();
        self.restart_at = None;
        Ok(())
    }

    fn pid(&self) -> Option<Pid> {
        self.child.as_ref().map(|c| Pid::from_raw(c.id() as i32))
    }
}

/// Bounded exponential backoff: `min * 2^(deaths-1)`, at most `max`.
pub fn backoff(deaths_in_a_row: u32, min: Duration, max: Duration) -> Duration {
    let factor = 1u32 << deaths_in_a_row.saturating_sub(1).min(16);
    (min * factor).min(max)
}

/// A service that ran this long before dying counts as healthy again.
const HEALTHY_AFTER: Duration = Duration::from_secs(5);
/// How often the launcher looks at its children and the topics.
const SUPERVISION_PERIOD_NS: u64 = 20_000_000;
/// How long a child gets to stop after SIGTERM before SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// Starts the set, runs it as `options.mode` says, stops it and reports.
pub fn launch(options: &LaunchOptions) -> Result<RunSummary, LaunchError> {
    let config = &options.plan.config;
    let iox_config = iceoryx2_config(&config.prefix)?;
    let dead = cleanup_dead_nodes(&iox_config);
    if dead > 0 {
        tracing::warn!(dead, "removed what killed processes of an earlier run left");
    }
    let plan_file = write_plan(&options.plan)?;
    let _remove_plan = RemoveOnDrop(plan_file.clone());

    let bus = Bus::open(&config.prefix, "launcher")?;
    let mut status = bus.subscriber::<SimStatus>(topic::SIM_STATUS)?;
    let mut obstacles = bus.subscriber::<TrackedObstacles>(topic::OBSTACLES)?;
    let mut timeline = match &options.timeline {
        Some(path) => Some(Timeline::create(path, bus.subscriber(topic::CMD)?)?),
        None => None,
    };

    let plan_arg = plan_file.display().to_string();
    let mut children: Vec<Supervised> = options
        .companions
        .iter()
        .map(String::as_str)
        // Downstream first, so every listener exists before the first scan.
        .chain(Service::ALL.iter().rev().map(|s| s.name()))
        .map(|name| {
            let args = ["--plan".to_string(), plan_arg.clone()];
            (name.to_string(), options.program.args(name, args))
        })
        .map(|(name, args)| Supervised {
            name,
            args,
            child: None,
            deaths_in_a_row: 0,
            restart_at: None,
            started_at: Instant::now(),
        })
        .collect();
    for child in &mut children {
        child.spawn(&options.program.executable)?;
    }
    tracing::info!(processes = children.len(), driver = ?config.lidar.driver, "service set started");

    let mut waiter = Waiter::new()?;
    let mut ticker = Ticker::new(SUPERVISION_PERIOD_NS)?;
    waiter.watch(&ticker, 1)?;
    let started = Instant::now();
    let limit = match options.mode {
        RunMode::Episode {
            duration_s: Some(d),
        } => Some(Duration::from_nanos(s_to_ns(d))),
        _ => None,
    };
    let backoff_min = Duration::from_millis(config.launcher.restart_backoff_min_ms);
    let backoff_max = Duration::from_millis(config.launcher.restart_backoff_max_ms);
    let mut summary = RunSummary {
        driver: format!("{:?}", config.lidar.driver).to_lowercase(),
        ..RunSummary::default()
    };
    let mut track_ids = BTreeSet::new();
    let mut moving_ids = BTreeSet::new();
    let mut last_status: Option<SimStatus> = None;
    let mut first_list_ns: Option<u64> = None;

    let ended_by = loop {
        match waiter.wait()? {
            Wake::Terminate => break "signal".to_string(),
            Wake::Ready(_) => {
                let _ = ticker.take();
            }
        }
        while let Some(s) = status.receive()? {
            last_status = Some(*s.message());
        }
        while let Some(list) = obstacles.receive()? {
            let list = list.message();
            summary.obstacle_lists += 1;
            let mut moving = 0;
            for track in list.tracks() {
                track_ids.insert(track.id);
                if track.is_moving() {
                    moving_ids.insert(track.id);
                    moving += 1;
                }
            }
            summary.lists_with_moving_tracks += u64::from(moving > 0);
            let origin = list.header.origin_scan_time_ns;
            if origin > 0 {
                let first = *first_list_ns.get_or_insert(origin);
                let second = (origin.saturating_sub(first) / 1_000_000_000) as usize;
                let by_second = &mut summary.moving_tracks_by_second;
                if by_second.len() <= second {
                    by_second.resize(second + 1, 0);
                }
                by_second[second] = by_second[second].max(moving);
            }
        }
        if matches!(options.mode, RunMode::Episode { .. })
            && last_status.is_some_and(|s| s.done != 0)
        {
            break match config.lidar.driver {
                DriverKind::Replay => "end of the recording".to_string(),
                _ if last_status.is_some_and(|s| s.goal_reached != 0) => "goal".to_string(),
                _ => "time limit".to_string(),
            };
        }
        if let Some(timeline) = &mut timeline {
            timeline.record(last_status.as_ref())?;
        }
        if limit.is_some_and(|l| started.elapsed() >= l) {
            break "duration".to_string();
        }
        supervise(
            &mut children,
            &options.program.executable,
            backoff_min,
            backoff_max,
            &mut summary,
        )?;
    };

    stop_all(&mut children);
    if let Some(timeline) = &mut timeline {
        timeline.record(last_status.as_ref())?;
        timeline.flush()?;
    }
    drop(timeline);
    drop(status);
    drop(obstacles);
    drop(bus);
    cleanup_dead_nodes(&iox_config);
    let _ = remove_global_segment_if_unused(&config.prefix);

    summary.wall_time_s = started.elapsed().as_secs_f64();
    summary.ended_by = ended_by;
    // A hardware driver's world, when there is one, is an emulator's.
    summary.sim = match config.lidar.driver {
        DriverKind::Replay => None,
        _ => last_status.as_ref().map(sim_outcome),
    };
    summary.tracks = track_ids.len() as u64;
    summary.moving_tracks = moving_ids.len() as u64;
    Ok(summary)
}

/// Restarts children that died, with backoff.
fn supervise(
    children: &mut [Supervised],
    executable: &Path,
    backoff_min: Duration,
    backoff_max: Duration,
    summary: &mut RunSummary,
) -> Result<(), LaunchError> {
    for child in children.iter_mut() {
        if let Some(process) = child.child.as_mut()
            && let Ok(Some(exit)) = process.try_wait()
        {
            child.child = None;
            if child.started_at.elapsed() > HEALTHY_AFTER {
                child.deaths_in_a_row = 0;
            }
            child.deaths_in_a_row += 1;
            let delay = backoff(child.deaths_in_a_row, backoff_min, backoff_max);
            tracing::warn!(
                service = %child.name,
                %exit,
                restart_in_ms = delay.as_millis() as u64,
                "service died; the others hold the robot meanwhile"
            );
            child.restart_at = Some(Instant::now() + delay);
        }
        if child.child.is_none() && child.restart_at.is_some_and(|t| Instant::now() >= t) {
            child.spawn(executable)?;
            *summary.restarts.entry(child.name.clone()).or_insert(0) += 1;
            tracing::info!(service = %child.name, "service restarted");
        }
    }
    Ok(())
}

/// SIGTERM to every child (the stages first, companions last), then
/// SIGKILL to whatever has not exited within the grace period.
fn stop_all(children: &mut [Supervised]) {
    // Stages were started after the companions: stop them first, so the
    // monitor sees the set wind down.
    for child in children.iter().rev() {
        if let Some(pid) = child.pid() {
            let _ = kill(pid, Signal::SIGTERM);
        }
    }
    let deadline = Instant::now() + STOP_GRACE;
    for child in children.iter_mut().rev() {
        let Some(process) = child.child.as_mut() else {
            continue;
        };
        loop {
            match process.try_wait() {
                Ok(Some(_)) | Err(_) => break,
                Ok(None) if Instant::now() >= deadline => {
                    tracing::warn!(service = %child.name, "did not stop in time: killed");
                    let _ = process.kill();
                    let _ = process.wait();
                    break;
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            }
        }
        child.child = None;
    }
}

/// The run's timeline: one CSV row per velocity command, with the sim's
/// truth where there is one.
struct Timeline {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    commands: runtime::ipc::TopicSubscriber<VelocityCommand>,
    last_flush: Instant,
}

impl Timeline {
    fn create(
        path: &Path,
        commands: runtime::ipc::TopicSubscriber<VelocityCommand>,
    ) -> Result<Self, LaunchError> {
        let error = |e: std::io::Error| LaunchError::Timeline {
            path: path.display().to_string(),
            reason: e.to_string(),
        };
        let file = std::fs::File::create(path).map_err(error)?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(
            out,
            "publish_time_s,origin_scan_seq,status,target,distance_mm,closing_mm_s,\
             v_fuzzy_m_s,v_cap_m_s,v_cmd_m_s,left_m_s,right_m_s,sim_time_s,x_m,y_m,speed_m_s,collisions"
        )
        .map_err(error)?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
            commands,
            last_flush: Instant::now(),
        })
    }

    fn error(&self, e: std::io::Error) -> LaunchError {
        LaunchError::Timeline {
            path: self.path.display().to_string(),
            reason: e.to_string(),
        }
    }

    /// Writes the commands received since the last call; flushes once a second.
    fn record(&mut self, truth: Option<&SimStatus>) -> Result<(), LaunchError> {
        while let Some(c) = self.commands.receive()? {
            let c = c.message();
            let sim = truth.map_or_else(
                || ",,,,".to_string(),
                |s| {
                    format!(
                        "{},{},{},{},{}",
                        s.sim_time_s, s.x_m, s.y_m, s.speed_m_s, s.collisions
                    )
                },
            );
            writeln!(
                self.out,
                "{},{},{:?},{:?},{},{},{},{},{},{},{},{sim}",
                c.header.publish_time_ns as f64 * 1e-9,
                c.header.origin_scan_seq,
                c.command_status(),
                ipc_types::TargetKind::from_code(c.target_kind),
                c.distance_mm,
                c.closing_mm_s,
                c.v_fuzzy_m_s,
                c.v_cap_m_s,
                c.v_wmr_m_s,
                c.left_m_s,
                c.right_m_s,
            )
            .map_err(|e| self.error(e))?;
        }
        if self.last_flush.elapsed() >= Duration::from_secs(1) {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), LaunchError> {
        self.last_flush = Instant::now();
        self.out.flush().map_err(|e| self.error(e))
    }
}

/// The start of the name of the run-plan files the launchers of `prefix`
/// write in the temp folder (`{stem}{pid}.json`).
pub fn plan_file_stem(prefix: &str) -> String {
    format!("dodger-{}-", runtime::ipc::file_prefix(prefix))
}

fn write_plan(plan: &RunPlan) -> Result<PathBuf, LaunchError> {
    let stem = plan_file_stem(&plan.config.prefix);
    remove_plans_of_dead_launchers(&stem);
    let path = std::env::temp_dir().join(format!("{stem}{}.json", std::process::id()));
    plan.write(&path).map_err(|e| LaunchError::PlanFile {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    Ok(path)
}

/// Removes the `{stem}{pid}.json` files of launchers that are gone (a
/// SIGKILLed launcher cannot remove its own).
fn remove_plans_of_dead_launchers(stem: &str) {
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(stem))
            .and_then(|rest| rest.strip_suffix(".json"))
            .and_then(|pid| pid.parse::<i32>().ok())
        else {
            continue;
        };
        // Signal 0 only asks whether the process exists.
        if kill(Pid::from_raw(pid), None) == Err(nix::errno::Errno::ESRCH) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_backoff_doubles_up_to_its_bound() {
        let (min, max) = (Duration::from_millis(100), Duration::from_millis(2000));
        assert_eq!(backoff(1, min, max), Duration::from_millis(100));
        assert_eq!(backoff(2, min, max), Duration::from_millis(200));
        assert_eq!(backoff(5, min, max), Duration::from_millis(1600));
        assert_eq!(backoff(6, min, max), Duration::from_millis(2000));
        assert_eq!(backoff(60, min, max), Duration::from_millis(2000));
    }
}

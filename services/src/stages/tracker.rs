//! The `tracker` process: wakes on each scan, finds the robot's pose at the
//! scan's time from odometry, runs [`Tracker::step`] straight into a loaned
//! [`TrackedObstacles`] sample and publishes it. A scan overdue by
//! `input_deadline_scans` periods makes it publish stale perception instead,
//! once per period, so the controller holds the robot.

use controller::tracking::Tracker;
use ipc_types::{LaserScan, Odometry, PerceptionStatus, TrackedObstacles, topic};

use super::robot_params;
use crate::LogDrops;
use crate::config::{Service, ServiceConfig};
use crate::odometry_history::OdometryHistory;
use crate::runtime::clock::{monotonic_ns, s_to_ns};
use crate::runtime::ticker::Deadline;
use crate::runtime::waiter::Wake;
use crate::stage::{StageError, StageRuntime};

const SCAN: u64 = 1;
const DEADLINE: u64 = 2;

/// Faulty scans in a row after which the tracker starts afresh.
const RESET_AFTER_FAULTS: u32 = 5;

/// Scan period assumed until the first scan tells the real one, s.
const DEFAULT_SCAN_PERIOD_S: f64 = 0.05;

/// Runs the tracker until SIGINT or SIGTERM.
pub fn run(config: &ServiceConfig, log_drops: LogDrops) -> Result<(), StageError> {
    let mut scan_period_ns = s_to_ns(DEFAULT_SCAN_PERIOD_S);
    let mut rt = StageRuntime::start(Service::Tracker, config, scan_period_ns, log_drops)?;
    let mut scans = rt.bus.subscriber::<LaserScan>(topic::SCAN)?;
    let mut odometry = rt.bus.subscriber::<Odometry>(topic::ODOM)?;
    let mut obstacles = rt.bus.publisher::<TrackedObstacles>(topic::OBSTACLES)?;
    let mut deadline = Deadline::new()?;
    rt.waiter.watch(scans.listener(), SCAN)?;
    rt.waiter.watch(&deadline, DEADLINE)?;

    let robot = robot_params(config)?;
    let mut tracker = Tracker::new(config.controller.tracking.clone(), robot);
    let mut history = OdometryHistory::default();
    let odometry_gap_ns = s_to_ns(config.timing.odometry_timeout_ms * 1e-3);
    let deadline_after =
        |period_ns: u64| (period_ns as f64 * config.timing.input_deadline_scans) as u64;
    deadline.arm(monotonic_ns() + deadline_after(scan_period_ns))?;
    let mut faults_in_a_row = 0;

    loop {
        match rt.waiter.wait()? {
            Wake::Terminate => break,
            Wake::Ready(SCAN) => {
                rt.injected_delay();
                scans.clear_events();
                while let Some(scan) = scans.receive()? {
                    let cycle = rt.stats.begin(scan.message().header.publish_time_ns);
                    while let Some(sample) = odometry.receive()? {
                        history.push(sample.message());
                    }
                    let message = scan.message();
                    let period_s = f64::from(message.scan_period_s);
                    if period_s.is_finite() && period_s > 0.0 {
                        scan_period_ns = s_to_ns(period_s);
                    }
                    let stamp = message.header.origin_scan_time_ns;
                    let truncated = u64::from(message.truncated_beams);
                    let robot_state = history.state_at(stamp, odometry_gap_ns);
                    let mut tracks_truncated = 0;
                    let mut last_status_fault = true;
                    obstacles.publish(|out| match &robot_state {
                        Some(state) => {
                            tracker.step(message, state, out);
                            tracks_truncated = u64::from(out.truncated_tracks);
                            last_status_fault = out.perception_status() == PerceptionStatus::Fault;
                        }
                        None => {
                            // No pose at the scan's time: perception cannot
                            // place anything, so it reports a fault.
                            out.header.origin_scan_seq = message.header.origin_scan_seq;
                            out.header.origin_scan_time_ns = stamp;
                            out.status = PerceptionStatus::Fault as u32;
                            out.major.distance_mm = 1000.0;
                        }
                    })?;
                    rt.stats.truncated(truncated + tracks_truncated);
                    rt.stats.set_input_gaps(scans.gaps() + odometry.gaps());
                    // Time that went backwards leaves the tracker refusing
                    // every scan until it catches up: start afresh instead.
                    faults_in_a_row = if last_status_fault {
                        faults_in_a_row + 1
                    } else {
                        0
                    };
                    if faults_in_a_row >= RESET_AFTER_FAULTS {
                        tracing::warn!("perception faults in a row: tracker reset");
                        tracker.reset();
                        faults_in_a_row = 0;
                    }
                    deadline.arm(monotonic_ns() + deadline_after(scan_period_ns))?;
                    let origin_latency = monotonic_ns().saturating_sub(stamp);
                    rt.finish_cycle(
                        cycle,
                        scan.latency_ns(),
                        origin_latency,
                        (message.header.origin_scan_seq, stamp),
                    )?;
                }
            }
            Wake::Ready(DEADLINE) => {
                let Some(missed) = deadline.take() else {
                    continue;
                };
                let cycle = rt.stats.begin(missed);
                rt.stats.deadline_missed();
                obstacles.publish(|out| {
                    out.status = PerceptionStatus::Stale as u32;
                    out.major.distance_mm = 1000.0;
                })?;
                tracing::warn!(
                    overdue_ms = deadline_after(scan_period_ns) / 1_000_000,
                    "no scan: perception stale"
                );
                deadline.arm(monotonic_ns() + scan_period_ns)?;
                rt.finish_cycle(cycle, 0, 0, (0, 0))?;
            }
            Wake::Ready(_) => {}
        }
    }
    tracing::info!("stopping");
    Ok(())
}

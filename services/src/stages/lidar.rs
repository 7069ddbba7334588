//! The `lidar` process: the pacemaker of the set. It ticks its driver at
//! the driver's rate on absolute deadlines and publishes the scans; a
//! device-paced driver is also woken when its device has bytes, and
//! publishes the scan they complete at once.

use std::os::fd::BorrowedFd;

use ipc_types::{LaserScan, topic};
use runtime::ipc::{Bus, TopicPublisher};
use runtime::stage::{Cx, Stage, Tick};

use crate::LogDrops;
use crate::config::{DriverKind, Service, ServiceConfig};
use crate::drivers::hokuyo::HokuyoDriver;
use crate::drivers::replay::ReplayDriver;
use crate::drivers::ros2::Ros2Driver;
use crate::drivers::rplidar::RplidarDriver;
use crate::drivers::sim::SimDriver;
use crate::drivers::{LidarDriver, TickOutcome};
use crate::plan::RunPlan;
use crate::stage::{Ports, StageError, StageRuntime};

/// The lidar's topics under `config`, its driver's included: the sim
/// driver hosts the world (wheel commands in, wheel state, motor and run
/// status out), replay also plays the recorded odometry, ros2 bridges
/// odometry from the robot's own stack.
pub fn ports(config: &ServiceConfig) -> Ports {
    match config.lidar.driver {
        DriverKind::Sim => Ports {
            subscribes: vec![topic::SIM_WHEEL_CMD, topic::ODOM],
            publishes: vec![
                topic::SCAN,
                topic::SIM_WHEEL_STATE,
                topic::SIM_MOTOR,
                topic::SIM_STATUS,
            ],
        },
        DriverKind::Replay => Ports {
            subscribes: vec![],
            publishes: vec![topic::SCAN, topic::ODOM, topic::SIM_STATUS],
        },
        DriverKind::Rplidar | DriverKind::Hokuyo => Ports {
            subscribes: vec![],
            publishes: vec![topic::SCAN],
        },
        DriverKind::Ros2 if config.filter_mode() => Ports {
            subscribes: vec![],
            publishes: vec![topic::SCAN, topic::ODOM, topic::CMD_IN],
        },
        DriverKind::Ros2 => Ports {
            subscribes: vec![],
            publishes: vec![topic::SCAN, topic::ODOM],
        },
    }
}

/// Runs the lidar until SIGINT or SIGTERM (a finished recording keeps the
/// process alive, publishing nothing, until it is told to stop).
pub fn run(plan: &RunPlan, log_drops: LogDrops) -> Result<(), StageError> {
    let mut rt = StageRuntime::start(Service::Lidar, &plan.config, log_drops)?;
    let mut stage = LidarStage::new(plan, &rt.bus)?;
    let period_ns = stage.driver.tick_period_ns();
    rt.run(&mut stage, period_ns)
}

/// The lidar process's stage: its driver ticked at the driver's rate, and
/// woken by the driver's device when it has one.
pub struct LidarStage {
    driver: Box<dyn LidarDriver>,
    scans: TopicPublisher<LaserScan>,
    /// Whether the recording has been reported finished.
    finished: bool,
}

impl LidarStage {
    /// Brings up the driver the plan configures and opens the ports on `bus`.
    pub fn new(plan: &RunPlan, bus: &Bus) -> Result<Self, StageError> {
        let config = &plan.config;
        let driver: Box<dyn LidarDriver> = match (config.lidar.driver, &plan.scenario) {
            (DriverKind::Sim, Some(scenario)) => Box::new(SimDriver::new(scenario, bus)?),
            (DriverKind::Sim, None) => return Err(StageError::NoScenario),
            (DriverKind::Replay, _) => {
                let path = config
                    .lidar
                    .log
                    .as_deref()
                    .unwrap_or(std::path::Path::new(""));
                Box::new(ReplayDriver::new(path, config.lidar.speed, bus)?)
            }
            (DriverKind::Rplidar, _) => Box::new(RplidarDriver::new(
                &config.lidar,
                config.timing.input_deadline_scans,
            )?),
            (DriverKind::Hokuyo, _) => Box::new(HokuyoDriver::new(
                &config.lidar,
                config.timing.input_deadline_scans,
            )?),
            (DriverKind::Ros2, _) => {
                Box::new(Ros2Driver::new(&config.lidar, bus, config.filter_mode())?)
            }
        };
        Ok(Self {
            scans: bus.publisher(topic::SCAN)?,
            driver,
            finished: false,
        })
    }

    /// Counts what `outcome` truncated and ends the cycle if it published
    /// a scan, or always if `timed` (a tick is a cycle, bytes that complete
    /// no scan are not).
    fn end(
        &mut self,
        outcome: TickOutcome,
        timed: bool,
        cx: &mut Cx<'_>,
    ) -> Result<(), StageError> {
        if outcome.device_changed {
            cx.device_changed();
        }
        match outcome.scan {
            Some((seq, time)) => {
                cx.stats().truncated(outcome.truncated_beams);
                let latency_ns = cx.now_ns().saturating_sub(time);
                cx.end(0, latency_ns, (seq, time))?;
            }
            None if timed => {
                cx.stats().truncated(outcome.truncated_beams);
                cx.end(0, 0, (0, 0))?;
            }
            None => {}
        }
        Ok(())
    }
}

impl Stage for LidarStage {
    type Error = StageError;

    fn tick_period_ns(&self) -> Option<u64> {
        Some(self.driver.tick_period_ns())
    }

    fn device(&self) -> Option<BorrowedFd<'_>> {
        self.driver.device()
    }

    fn on_tick(&mut self, tick: Tick, cx: &mut Cx<'_>) -> Result<(), StageError> {
        // The tick's own deadline, not the wake-up time: the sim's clock
        // then follows the ticks exactly, whatever the jitter.
        let outcome = self.driver.tick(tick.deadline_ns, &mut self.scans)?;
        if outcome.finished && !self.finished {
            self.finished = true;
            tracing::info!(scans = self.scans.published(), "recording finished");
        }
        self.end(outcome, true, cx)
    }

    fn on_device(&mut self, cx: &mut Cx<'_>) -> Result<(), StageError> {
        let outcome = self.driver.on_readable(cx.woke_ns(), &mut self.scans)?;
        self.end(outcome, false, cx)
    }
}

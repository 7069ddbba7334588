//! The `lidar` process: the pacemaker of the set. It ticks its driver at
//! the driver's rate on absolute deadlines and publishes the scans; a
//! device-paced driver is also woken when its device has bytes, and
//! publishes the scan they complete at once.

use ipc_types::{LaserScan, topic};

use crate::LogDrops;
use crate::config::{DriverKind, Service, ServiceConfig};
use crate::drivers::LidarDriver;
use crate::drivers::hokuyo::HokuyoDriver;
use crate::drivers::replay::ReplayDriver;
use crate::drivers::ros2::Ros2Driver;
use crate::drivers::rplidar::RplidarDriver;
use crate::drivers::sim::SimDriver;
use crate::stage::{StageError, StageRuntime};
use runtime::clock::monotonic_ns;
use runtime::ticker::Ticker;
use runtime::waiter::Wake;

const TICK: u64 = 1;
const DEVICE: u64 = 2;

/// Runs the lidar until SIGINT or SIGTERM (a finished recording keeps the
/// process alive, publishing nothing, until it is told to stop).
pub fn run(config: &ServiceConfig, log_drops: LogDrops) -> Result<(), StageError> {
    // The bus is needed to build the driver, whose rate sets the period:
    // start with a provisional period, then use the driver's.
    let mut rt = StageRuntime::start(Service::Lidar, config, 50_000_000, log_drops)?;
    let mut driver: Box<dyn LidarDriver> = match config.lidar.driver {
        DriverKind::Sim => {
            let scenario = lidar_driver_sim::Scenario::load(&config.lidar.scenario)?;
            Box::new(SimDriver::new(&scenario, &rt.bus)?)
        }
        DriverKind::Replay => {
            let path = config
                .lidar
                .log
                .as_deref()
                .unwrap_or(std::path::Path::new(""));
            Box::new(ReplayDriver::new(path, config.lidar.speed, &rt.bus)?)
        }
        DriverKind::Rplidar => Box::new(RplidarDriver::new(
            &config.lidar,
            config.timing.input_deadline_scans,
        )?),
        DriverKind::Hokuyo => Box::new(HokuyoDriver::new(
            &config.lidar,
            config.timing.input_deadline_scans,
        )?),
        DriverKind::Ros2 => Box::new(Ros2Driver::new(
            &config.lidar,
            &rt.bus,
            config.filter_mode(),
        )?),
    };
    rt.stats = runtime::cycle::CycleStats::new(Service::Lidar.id(), driver.tick_period_ns());
    let mut scans = rt.bus.publisher::<LaserScan>(topic::SCAN)?;
    let mut ticker = Ticker::new(driver.tick_period_ns())?;
    rt.waiter.watch(&ticker, TICK)?;
    rewatch(&mut rt, driver.as_ref())?;
    let mut finished = false;

    loop {
        match rt.waiter.wait()? {
            Wake::Terminate => break,
            Wake::Ready(TICK) => {
                rt.injected_delay();
                let Some((deadline, missed)) = ticker.take() else {
                    continue;
                };
                rt.stats.missed_ticks(missed);
                let cycle = rt.stats.begin(deadline);
                // The tick's own deadline, not the wake-up time: the sim's
                // clock then follows the ticks exactly, whatever the jitter.
                let outcome = driver.tick(deadline, &mut scans)?;
                rt.stats.truncated(outcome.truncated_beams);
                if outcome.finished && !finished {
                    finished = true;
                    tracing::info!(scans = scans.published(), "recording finished");
                }
                let (latency, origin) = match outcome.scan {
                    Some((seq, time)) => (monotonic_ns().saturating_sub(time), (seq, time)),
                    None => (0, (0, 0)),
                };
                rt.finish_cycle(cycle, 0, latency, origin)?;
                if outcome.device_changed {
                    rewatch(&mut rt, driver.as_ref())?;
                }
            }
            Wake::Ready(DEVICE) => {
                let now = monotonic_ns();
                let cycle = rt.stats.begin(now);
                let outcome = driver.on_readable(now, &mut scans)?;
                if outcome.device_changed {
                    rewatch(&mut rt, driver.as_ref())?;
                }
                // Only a cycle that published is timed: the bytes between
                // scans are not cycles of the loop.
                if let Some((seq, time)) = outcome.scan {
                    rt.stats.truncated(outcome.truncated_beams);
                    rt.finish_cycle(cycle, 0, monotonic_ns().saturating_sub(time), (seq, time))?;
                }
            }
            Wake::Ready(_) => {}
        }
    }
    tracing::info!("stopping");
    Ok(())
}

/// Watches the driver's device descriptor after it changed (a reconnect).
/// The old one needs no unwatching: closing it took it out of the epoll.
fn rewatch(rt: &mut StageRuntime, driver: &dyn LidarDriver) -> Result<(), StageError> {
    if let Some(fd) = driver.device() {
        // Harmless when not watched; guards against a registration left
        // under the same number.
        rt.waiter.unwatch_fd(fd);
        rt.waiter.watch_fd(fd, DEVICE)?;
    }
    Ok(())
}

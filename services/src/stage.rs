//! What every stage process does around its [`Stage`]: real-time setup, the
//! bus, the timing topic and systemd watchdog ([`Health`]), logging of what
//! the system refused; then the runtime's [`StageLoop`] runs the stage on
//! the monotonic clock. And [`Ports`], the topics each stage declares.

use runtime::clock::MonotonicClock;
use runtime::cycle::CycleStats;
use runtime::health::Health;
use runtime::ipc::{Bus, BusError};
use runtime::realtime;
use runtime::stage::{LoopError, Stage, StageLoop};
use runtime::ticker::TickerError;
use runtime::waiter::WaiterError;

use crate::LogDrops;
use crate::config::{Service, ServiceConfig};

/// Why a stage stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    /// The runtime failed: shared memory, the waiter or a timer, in the
    /// loop or while the stage set itself up.
    #[error(transparent)]
    Runtime(#[from] LoopError),
    /// The configuration of a part (scenario, rule base) is invalid.
    #[error(transparent)]
    Config(#[from] controller::config::ConfigError),
    /// The sim driver was asked for but the run plan holds no scenario.
    #[error("the sim driver needs the run plan's scenario, and it holds none")]
    NoScenario,
    /// The replay recording could not be read.
    #[error(transparent)]
    Replay(#[from] crate::replay::ReplayError),
    /// The RPLIDAR could not be brought up.
    #[error(transparent)]
    Rplidar(#[from] crate::drivers::rplidar::RplidarError),
    /// The Hokuyo could not be brought up.
    #[error(transparent)]
    Hokuyo(#[from] crate::drivers::hokuyo::HokuyoError),
    /// The ROS 2 node of the `ros2` driver or backend could not be set up.
    #[error(transparent)]
    Ros2(#[from] ros2_link::node::LinkError),
}

/// The runtime's own errors, met outside the loop too (a stage opening its
/// ports or timers), are the loop's ([`LoopError`] holds each).
macro_rules! runtime_error {
    ($($error:ty),*) => {$(
        impl From<$error> for StageError {
            fn from(error: $error) -> Self {
                Self::Runtime(LoopError::from(error))
            }
        }
    )*};
}

runtime_error!(BusError, WaiterError, TickerError);

/// The topics a stage subscribes to and publishes under one configuration
/// (its driver's or backend's included): declared once, by the stage's
/// module, and read by the wiring check and the launcher
/// ([`Service::subscribes`], [`Service::publishes`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Ports {
    /// Topics it reads.
    pub subscribes: Vec<&'static str>,
    /// Topics it writes.
    pub publishes: Vec<&'static str>,
}

/// A stage process set up to run: real-time settings applied, its node on
/// the bus, its health reporting started.
pub struct StageRuntime {
    /// The process's node, which the stage opens its ports on.
    pub bus: Bus,
    service: Service,
    health: Health,
    injected_delay: Option<std::time::Duration>,
}

impl StageRuntime {
    /// Sets up `service`: applies its real-time settings (warning about what
    /// is refused), opens the bus, the timing topic and the systemd
    /// watchdog.
    pub fn start(
        service: Service,
        config: &ServiceConfig,
        log_drops: LogDrops,
    ) -> Result<Self, StageError> {
        let rt = match service {
            Service::Lidar => &config.realtime.lidar,
            Service::Tracker => &config.realtime.tracker,
            Service::FuzzyController => &config.realtime.fuzzy_controller,
            Service::Actuator => &config.realtime.actuator,
        };
        let report = realtime::apply(rt);
        for warning in &report.warnings {
            tracing::warn!("{warning}");
        }
        tracing::info!(
            fifo = report.fifo,
            pinned = report.pinned,
            memory_locked = report.memory_locked,
            "started"
        );
        let bus = Bus::open(&config.prefix, service.name())?;
        let health = Health::start(&bus, log_drops)?;
        Ok(Self {
            bus,
            service,
            health,
            injected_delay: config.faults.delay(service),
        })
    }

    /// Runs `stage` until SIGINT or SIGTERM; a cycle longer than
    /// `period_ns` counts as an overrun.
    pub fn run<S: Stage<Error = StageError>>(
        &mut self,
        stage: &mut S,
        period_ns: u64,
    ) -> Result<(), StageError> {
        let stats = CycleStats::new(self.service.id(), period_ns);
        let mut stage_loop = StageLoop::new(stats, self.injected_delay)?;
        stage_loop.run(stage, &MonotonicClock, &mut self.health)?;
        tracing::info!("stopping");
        Ok(())
    }
}

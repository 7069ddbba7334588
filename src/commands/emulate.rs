//! `dodger emulate lidar`: a lidar device emulated on a pseudo-terminal
//! (or, for a Hokuyo, on a loopback TCP port), scanning the simulated
//! world of a scenario in real time. The world is the sim driver's own
//! ([`services::drivers::sim::SimWorld`]): it takes the wheel speeds the
//! actuator's sim backend publishes and publishes the sim topics, so a set
//! run with `lidar.driver = "rplidar"` and `lidar.port` at the link (or
//! `lidar.driver = "hokuyo"` and `lidar.address` at the port listened on)
//! drives the simulated robot through real protocol bytes.
//!
//! The world's clock starts when the host first starts a scan, as the sim
//! driver's starts with the lidar process.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use ipc_types::{LaserScan, Zeroable};
use lidar_driver_sim::{Scenario, World};
use lidar_drivers::emulator::hokuyo::{HokuyoEmulator, HokuyoProfile};
use lidar_drivers::emulator::rplidar::{RplidarEmulator, RplidarProfile};
use lidar_drivers::emulator::{
    DeviceLink, Emulator, EmulatorError, PtyLink, ScanFrame, Scene, TcpDevice, serve,
};
use runtime::ipc::Bus;
use runtime::logging;
use runtime::waiter::{self, Termination};
use services::drivers::sim::SimWorld;

/// The protocols `--protocol` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProtocolArg {
    /// Slamtec RPLIDAR (`--rplidar-model`) on a pseudo-terminal.
    Rplidar,
    /// Hokuyo SCIP 2.0 (`--model`) on a loopback TCP port (`--listen`) or
    /// a pseudo-terminal (`--pty-link`).
    Hokuyo,
}

/// The Hokuyo models `--model` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum HokuyoModel {
    /// UST-10LX: Ethernet, 270 degrees in 1081 steps.
    Ust10lx,
    /// URG-04LX: USB serial, 240 degrees in 682 steps.
    Urg04lx,
}

/// The RPLIDAR models `--rplidar-model` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RplidarModel {
    /// A2, firmware 1.20: standard and legacy express scans, no scan-mode
    /// table.
    A2,
    /// A3: a scan-mode table with ultra capsules (typical "Sensitivity").
    A3,
    /// S1: standard nodes and dense capsules (typical "DenseBoost").
    S1,
    /// C1: standard nodes and dense capsules (typical "Standard").
    C1,
}

/// `dodger emulate lidar`
#[derive(Debug, Args)]
pub struct EmulateLidarArgs {
    /// The device's protocol (the driver that reads it).
    #[arg(long, value_enum, visible_alias = "driver")]
    pub protocol: ProtocolArg,
    /// The Hokuyo model emulated (its motor turns at the scenario's scan
    /// rate).
    #[arg(long, value_enum, default_value_t = HokuyoModel::Ust10lx)]
    pub model: HokuyoModel,
    /// The RPLIDAR model emulated: its GET_INFO, its scan-mode table and
    /// the capsules its modes stream.
    #[arg(long, value_enum, default_value_t = RplidarModel::A2)]
    pub rplidar_model: RplidarModel,
    /// The scenario whose world is scanned.
    #[arg(long, value_name = "F")]
    pub scenario: PathBuf,
    /// Where to put the symlink to the pseudo-terminal's serial side
    /// (what the driver's `lidar.port` names).
    #[arg(long, value_name = "PATH", required_unless_present = "listen")]
    pub pty_link: Option<PathBuf>,
    /// A Hokuyo on the network instead: the loopback address to listen on
    /// (`127.0.0.1:0` takes a free port; what the driver's `lidar.address`
    /// names). The address listened on is printed on standard output.
    #[arg(long, value_name = "ADDR", conflicts_with = "pty_link")]
    pub listen: Option<String>,
    /// Also write the address listened on to this file (for scripts).
    #[arg(long, value_name = "F", requires = "listen")]
    pub address_file: Option<PathBuf>,
    /// The shared-memory prefix of the set whose wheels move the robot.
    #[arg(long, default_value = ipc_types::topic::DEFAULT_PREFIX)]
    pub prefix: String,
}

/// The world as the emulator's scene.
struct WorldScene {
    world: SimWorld,
    scan: Box<LaserScan>,
    started: bool,
}

impl Scene for WorldScene {
    fn step_ns(&self) -> u64 {
        self.world.period_ns()
    }

    fn advance(
        &mut self,
        now_ns: u64,
        scanning: bool,
    ) -> Result<Option<ScanFrame<'_>>, EmulatorError> {
        if !self.started && !scanning {
            return Ok(None);
        }
        self.started = true;
        let scan = &mut self.scan;
        let mut taken = false;
        self.world
            .advance(now_ns, |world: &mut World, _origin| {
                world.scan(scan);
                taken = true;
                Ok(())
            })
            .map_err(|e| EmulatorError::Scene(e.to_string()))?;
        if !taken {
            return Ok(None);
        }
        let scan = &self.scan;
        Ok(Some(ScanFrame {
            ranges_m: scan.ranges(),
            angle_min_rad: f64::from(scan.angle_min_rad),
            increment_rad: f64::from(scan.angle_increment_rad),
            period_ns: (f64::from(scan.scan_period_s) * 1e9) as u64,
        }))
    }
}

/// Runs the emulator until SIGINT or SIGTERM.
pub fn lidar(args: &EmulateLidarArgs) -> Result<()> {
    waiter::block_termination_signals()?;
    let _log = logging::init(super::log_level());
    let mut termination = Termination::new()?;
    let scenario = Scenario::load(&args.scenario)?;
    let bus = Bus::open(&args.prefix, "lidar-emulator")?;
    let mut scene = WorldScene {
        world: SimWorld::new(&scenario, &bus)?,
        scan: Box::new(LaserScan::zeroed()),
        started: false,
    };
    let mut link: Box<dyn DeviceLink> = match (&args.listen, &args.pty_link) {
        (Some(address), _) => {
            if args.protocol != ProtocolArg::Hokuyo {
                anyhow::bail!("--listen serves a Hokuyo only (--protocol hokuyo); use --pty-link");
            }
            let device = TcpDevice::bind(address)?;
            let bound = device.address().to_string();
            if let Some(file) = &args.address_file {
                std::fs::write(file, &bound)
                    .with_context(|| format!("cannot write {}", file.display()))?;
            }
            println!("listening on {bound}");
            tracing::info!(address = %bound, scenario = %scenario.name, "emulated lidar ready");
            Box::new(device)
        }
        (None, Some(pty_link)) => {
            let link = PtyLink::open(pty_link)?;
            tracing::info!(
                link = %link.link().display(),
                tty = %link.slave_path().display(),
                scenario = %scenario.name,
                "emulated lidar ready"
            );
            Box::new(link)
        }
        (None, None) => anyhow::bail!("give --pty-link PATH or --listen ADDR"),
    };
    let mut emulator: Box<dyn Emulator> = match args.protocol {
        ProtocolArg::Rplidar => Box::new(RplidarEmulator::new(match args.rplidar_model {
            RplidarModel::A2 => RplidarProfile::a2(),
            RplidarModel::A3 => RplidarProfile::a3(),
            RplidarModel::S1 => RplidarProfile::s1(),
            RplidarModel::C1 => RplidarProfile::c1(),
        })),
        ProtocolArg::Hokuyo => {
            let profile = match args.model {
                HokuyoModel::Ust10lx => HokuyoProfile::ust_10lx(),
                HokuyoModel::Urg04lx => HokuyoProfile::urg_04lx(),
            };
            Box::new(HokuyoEmulator::new(profile.at_rate(scenario.lidar.rate_hz)))
        }
    };
    serve(link.as_mut(), emulator.as_mut(), &mut scene, &mut || {
        termination.requested()
    })
    .context("the emulated lidar failed")?;
    drop(link);
    tracing::info!("stopping");
    // The last process of the set to leave removes the shared segment, as
    // the launcher does.
    drop(scene);
    drop(bus);
    let _ = runtime::ipc::remove_global_segment_if_unused(&args.prefix);
    Ok(())
}

//! `dodger lidar probe`: connects to a lidar, prints what it is and one
//! revolution's summary, and exits; exit status 1 with the reason when the
//! device is absent, silent or not what it was said to be (within 5 s).

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use services::config::{RplidarScanMode, ScipCommand};
use services::drivers::ProbedScans;
use services::drivers::hokuyo::{self, Transport};
use services::drivers::rplidar::RplidarError;

/// Prints what every lidar's probe measured of its scans, and how long the
/// probe took since `started`.
fn print_scan_lines(scans: &ProbedScans, started: std::time::Instant) {
    let range = |r: Option<f32>| r.map_or("-".to_string(), |r| format!("{r:.3} m"));
    println!("beams           {}", scans.beams);
    println!("rate            {:.2} Hz", scans.rate_hz);
    println!(
        "one scan        {} valid beams, min {}, max {}",
        scans.valid_beams,
        range(scans.min_range_m),
        range(scans.max_range_m)
    );
    println!("checksum errors {}", scans.checksum_errors);
    println!("probed in       {:.2} s", started.elapsed().as_secs_f64());
}

/// The drivers `--driver` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProbeDriver {
    /// Slamtec RPLIDAR on a serial port.
    Rplidar,
    /// Hokuyo SCIP 2.0 on the network (`--address`) or a serial port
    /// (`--port`).
    Hokuyo,
}

/// The scan commands `--scip-command` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScipCommandArg {
    /// Distances, three characters each.
    Md,
    /// Distances and intensities.
    Me,
    /// Distances, two characters each (up to 4.095 m).
    Ms,
}

/// `dodger lidar probe`
#[derive(Debug, Args)]
pub struct ProbeArgs {
    /// The driver.
    #[arg(long, value_enum)]
    pub driver: ProbeDriver,
    /// The serial port.
    #[arg(long, value_name = "P", conflicts_with = "address")]
    pub port: Option<PathBuf>,
    /// A network sensor's address, `host:port` (Hokuyo).
    #[arg(long, value_name = "A")]
    pub address: Option<String>,
    /// The scan command a Hokuyo streams.
    #[arg(long, value_enum, default_value_t = ScipCommandArg::Md)]
    pub scip_command: ScipCommandArg,
    /// The serial port's speed, baud.
    #[arg(long, value_name = "B", default_value_t = 115_200)]
    pub baud: u32,
    /// An RPLIDAR without a scan-mode table (firmware before 1.24): use
    /// the standard scan instead of the express scan.
    #[arg(long)]
    pub standard_scan: bool,
    /// The RPLIDAR scan mode to run, by the name the sensor's table gives
    /// it (default: its typical mode); the modes are listed either way.
    #[arg(long, value_name = "NAME")]
    pub rplidar_mode: Option<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// How long the probe may take before it gives up, ms.
const PROBE_TIMEOUT_MS: u64 = 4_500;

/// Runs the probe.
pub fn probe(args: &ProbeArgs) -> Result<()> {
    if args.driver == ProbeDriver::Hokuyo {
        return probe_hokuyo(args);
    }
    let Some(port) = &args.port else {
        bail!("--port P is needed for --driver rplidar");
    };
    let mode = if args.standard_scan {
        RplidarScanMode::Standard
    } else {
        RplidarScanMode::Express
    };
    let started = std::time::Instant::now();
    let report = match services::drivers::rplidar::probe(
        port,
        args.baud,
        mode,
        args.rplidar_mode.as_deref(),
        PROBE_TIMEOUT_MS,
    ) {
        Ok(report) => report,
        // Here the name came from the flag, not the configuration.
        Err(RplidarError::UnknownScanMode {
            port,
            value,
            allowed,
        }) => bail!(
            "--rplidar-mode {value:?} is not a scan mode of the RPLIDAR on {port}; allowed values, as the sensor reports them: {allowed}"
        ),
        Err(e) => return Err(e.into()),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("port            {}", report.port);
    println!(
        "model           {} (model id {:#04x}, hardware {})",
        report.model, report.model_id, report.hardware
    );
    println!("firmware        {}", report.firmware);
    println!("serial number   {}", report.serial_number);
    println!("health          {}", report.health);
    println!(
        "scan            mode {:?}, {} ({} samples a revolution)",
        report.scan_mode, report.scan_format, report.samples
    );
    println!(
        "scan modes      {}",
        if report.scan_mode_table {
            "the sensor's table"
        } else {
            "none reported (firmware before 1.24): the standard and express scans"
        }
    );
    for m in &report.scan_modes {
        println!(
            "  {:>2} {:<14} answer {:#04x} {:<9} {:>7.2} us/sample, max {:>5.1} m{}",
            m.id,
            m.name,
            m.answer_type,
            m.format.as_deref().unwrap_or("(not decoded)"),
            m.us_per_sample,
            m.max_distance_m,
            if m.typical { ", typical" } else { "" }
        );
    }
    print_scan_lines(&report.scans, started);
    Ok(())
}

fn probe_hokuyo(args: &ProbeArgs) -> Result<()> {
    let transport = match (&args.address, &args.port) {
        (Some(address), _) => Transport::Tcp(address.clone()),
        (None, Some(port)) => Transport::Serial(port.clone(), args.baud),
        (None, None) => {
            bail!("--address A (network) or --port P (serial) is needed for --driver hokuyo")
        }
    };
    let command = hokuyo::scan_command(match args.scip_command {
        ScipCommandArg::Md => ScipCommand::Md,
        ScipCommandArg::Me => ScipCommand::Me,
        ScipCommandArg::Ms => ScipCommand::Ms,
    });
    let started = std::time::Instant::now();
    let report = hokuyo::probe(&transport, command, PROBE_TIMEOUT_MS)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("device          {}", report.device);
    println!("model           {} ({})", report.model, report.product);
    println!("vendor          {}", report.vendor);
    println!("firmware        {}", report.firmware);
    println!("protocol        {}", report.protocol);
    println!("serial number   {}", report.serial_number);
    println!("status          {} (laser {})", report.status, report.laser);
    println!(
        "scan            {} ({} beams over {:.1} degrees, motor {} rpm)",
        report.scan_command, report.scans.beams, report.fov_deg, report.motor_rpm
    );
    print_scan_lines(&report.scans, started);
    Ok(())
}

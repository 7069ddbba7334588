//! The hokuyo driver: a Hokuyo scanner speaking SCIP 2.0, on the network
//! (UST-10LX/20LX, UTM-30LX-EW: `lidar.address`, TCP) or on a USB serial
//! port (URG-04LX: `lidar.port`), paced by its bytes. The protocol is
//! `lidar_drivers::hokuyo` (see there for Hokuyo's "Communication Protocol
//! Specification for SCIP2.0 Standard" it follows); this is the I/O around
//! it.
//!
//! Connection: QT (a sensor still streaming from an earlier run stops; what
//! it still sends is dropped), SCIP2.0 (a URG-04LX in SCIP 1.1 mode
//! switches; whatever it answers is accepted), VV (vendor, product,
//! firmware, protocol, serial number), PP (model, DMIN/DMAX, ARES,
//! AMIN/AMAX/AFRT, SCAN), II (laser, motor, status text), then the scan of
//! `lidar.scip_command` (MD, ME or MS) over every step from AMIN to AMAX,
//! streamed. A status other than `00` is a start failure naming the
//! status and its meaning.
//!
//! The published scan has one beam per step: beam 0 at AMIN, counter-
//! clockwise by 2 pi / ARES; a value below DMIN (the sensor's error
//! values) is NaN (no measurement), above DMAX +inf (no return).
//!
//! Stamps: a frame is sent when the sweep from AMIN to AMAX is done, so a
//! scan is stamped with the arrival time of the read that completed it,
//! less the frame's transfer time at the line's baud rate (serial; none on
//! the network), less the sweep time `(AMAX - AMIN) / ARES` of a
//! revolution at SCAN rpm.
//!
//! Faults: a status the sensor reports mid-stream is logged by name; lines
//! with a wrong check character, and malformed frames, are counted and
//! logged. A sensor that sends no whole scan within
//! `timing.input_deadline_scans` scan periods (2 s right after connecting),
//! or whose connection fails or is closed, is reported, closed and
//! reconnected with bounded backoff (0.2 s doubling to 2 s). Meanwhile
//! nothing is published, so downstream sees stale perception and the
//! wheels stop.

use std::path::PathBuf;

use ipc_types::LaserScan;
use lidar_drivers::grid::BeamMasks;
use lidar_drivers::hokuyo::{
    Command, DecoderStats, InfoBlock, Parameters, ReplyError, ScanCommand, ScanRequest,
    ScanStreamDecoder, Status, StreamEvent, checksum,
};

use super::link::{Link, LinkError};
use super::session::{Arrived, DeviceSession, Sensor, SessionDevice, SessionDriver};
use super::{ProbedScans, ScanMeta, TickOutcome, mount_f32};
use crate::config::{LidarConfig, ScipCommand};
use crate::stage::StageError;
use runtime::clock::monotonic_ns;
use runtime::ipc::TopicPublisher;

/// How long a freshly connected sensor gets for its first scan, ns.
const FIRST_SCAN_TIMEOUT_NS: u64 = 2_000_000_000;
/// Bytes read at a time.
const READ_LEN: usize = 8192;
/// Wait for one answer of the handshake (and for a TCP connection), ns.
const ANSWER_TIMEOUT_NS: u64 = 500_000_000;
/// Longest reply line read in the handshake, bytes.
const MAX_REPLY_LINE: usize = 256;

/// Where the sensor is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Transport {
    /// On the network, `host:port`.
    Tcp(String),
    /// On a serial port, at a baud rate.
    Serial(PathBuf, u32),
}

impl Transport {
    /// The transport `config` names (`lidar.address`, else `lidar.port`).
    pub fn of(config: &LidarConfig) -> Self {
        match (&config.address, &config.port) {
            (Some(address), _) => Transport::Tcp(address.clone()),
            (None, port) => Transport::Serial(port.clone().unwrap_or_default(), config.baud),
        }
    }

    /// The address or port, for messages.
    pub fn name(&self) -> String {
        match self {
            Transport::Tcp(address) => address.clone(),
            Transport::Serial(port, _) => port.display().to_string(),
        }
    }

    fn open(&self) -> Result<Link, LinkError> {
        match self {
            Transport::Tcp(address) => Link::connect_tcp(address, ANSWER_TIMEOUT_NS / 1_000_000),
            Transport::Serial(port, baud) => Link::open_serial(port, *baud),
        }
    }
}

/// The scan command of `lidar.scip_command`.
pub fn scan_command(command: ScipCommand) -> ScanCommand {
    match command {
        ScipCommand::Md => ScanCommand::Md,
        ScipCommand::Me => ScanCommand::Me,
        ScipCommand::Ms => ScanCommand::Ms,
    }
}

/// Why a Hokuyo could not be brought up.
#[derive(Debug, thiserror::Error)]
pub enum HokuyoError {
    /// The connection failed or the sensor did not answer.
    #[error("Hokuyo at {device}: {reason} (is it a Hokuyo speaking SCIP 2.0?)")]
    Link {
        /// The address or port.
        device: String,
        /// What failed.
        reason: LinkError,
    },
    /// A reply could not be read.
    #[error("Hokuyo at {device}: the {what} reply: {reason}")]
    Reply {
        /// The address or port.
        device: String,
        /// Which reply.
        what: &'static str,
        /// What was wrong.
        reason: ReplyError,
    },
    /// The sensor refused a command.
    #[error("Hokuyo at {device} answers {command} with status {status}: {meaning}")]
    Status {
        /// The address or port.
        device: String,
        /// The command.
        command: String,
        /// The status's two characters.
        status: String,
        /// What it means.
        meaning: &'static str,
    },
}

/// What the handshake learned.
#[derive(Debug, Clone, PartialEq)]
pub struct HokuyoReport {
    /// VV: VEND, PROD, FIRM, PROT, SERI.
    pub version: InfoBlock,
    /// PP.
    pub parameters: Parameters,
    /// II: LASR, SCSP, MESM, STAT, ...
    pub state: InfoBlock,
    /// The scan streaming.
    pub request: ScanRequest,
}

impl HokuyoReport {
    /// A label of VV, or "-".
    pub fn version_of(&self, label: &str) -> String {
        self.version.get(label).unwrap_or("-").to_string()
    }

    /// II's status text, or "-".
    pub fn status(&self) -> String {
        self.state.get("STAT").unwrap_or("-").to_string()
    }

    /// Angle of beam 0, rad.
    pub fn angle_min_rad(&self) -> f64 {
        self.parameters
            .step_angle_rad(u32::from(self.request.start_step))
    }

    /// Angle between beams, rad.
    pub fn increment_rad(&self) -> f64 {
        self.parameters.step_rad() * f64::from(self.request.cluster.max(1))
    }

    /// Time between two frames, ns.
    pub fn frame_period_ns(&self) -> u64 {
        self.parameters.revolution_ns() * (u64::from(self.request.interval) + 1)
    }

    /// Time of the sweep from the first step to the last, ns.
    pub fn sweep_ns(&self) -> u64 {
        let steps = u64::from(
            self.request
                .end_step
                .saturating_sub(self.request.start_step),
        );
        self.parameters.revolution_ns() * steps
            / u64::from(self.parameters.steps_per_revolution.max(1))
    }
}

/// A connected, streaming Hokuyo.
#[derive(Debug)]
pub struct HokuyoDevice {
    link: Link,
    device: String,
    report: HokuyoReport,
    decoder: ScanStreamDecoder,
    baud: Option<u32>,
}

impl HokuyoDevice {
    /// Connects to the sensor at `transport`, runs the handshake and starts
    /// streaming `command` over every step.
    pub fn connect(transport: &Transport, command: ScanCommand) -> Result<Self, HokuyoError> {
        let device = transport.name();
        let link_error = |reason| HokuyoError::Link {
            device: device.clone(),
            reason,
        };
        let reply_error = |what, reason| HokuyoError::Reply {
            device: device.clone(),
            what,
            reason,
        };
        let mut link = transport.open().map_err(link_error)?;
        let mut out = [0u8; 16];
        link.write_all(Command::Qt.encode(&mut out), soon(ANSWER_TIMEOUT_NS))
            .map_err(link_error)?;
        link.discard_input(30, soon(300_000_000))
            .map_err(link_error)?;
        // A URG-04LX in SCIP 1.1 mode switches; the others answer with a
        // status of their own. Either way the sensor answered.
        exchange(&mut link, Command::Scip20, "SCIP2.0").map_err(link_error)?;

        let checked = |what: &'static str, reply: Reply| -> Result<InfoBlock, HokuyoError> {
            if !reply.status.is_ok(what.as_bytes()) {
                return Err(HokuyoError::Status {
                    device: device.clone(),
                    command: what.to_string(),
                    status: reply.status.code().to_string(),
                    meaning: reply.status.describe(what.as_bytes()),
                });
            }
            InfoBlock::parse(reply.lines.iter().map(Vec::as_slice))
                .map_err(|e| reply_error(what, e))
        };
        let version = checked(
            "VV",
            exchange(&mut link, Command::Vv, "VV").map_err(link_error)?,
        )?;
        let block = checked(
            "PP",
            exchange(&mut link, Command::Pp, "PP").map_err(link_error)?,
        )?;
        let parameters = Parameters::from_block(&block).map_err(|e| reply_error("PP", e))?;
        let state = checked(
            "II",
            exchange(&mut link, Command::Ii, "II").map_err(link_error)?,
        )?;

        let request = parameters.full_scan(command);
        let letters = std::str::from_utf8(command.letters()).unwrap_or("MD");
        let reply = exchange(&mut link, Command::Scan(request), letters).map_err(link_error)?;
        if reply.status != Status::OK {
            return Err(HokuyoError::Status {
                device,
                command: letters.to_string(),
                status: reply.status.code().to_string(),
                meaning: reply.status.describe(command.letters()),
            });
        }
        let baud = match transport {
            Transport::Serial(_, baud) => Some(*baud),
            Transport::Tcp(_) => None,
        };
        Ok(Self {
            link,
            device,
            report: HokuyoReport {
                version,
                parameters,
                state,
                request,
            },
            decoder: ScanStreamDecoder::new(),
            baud,
        })
    }

    /// What the handshake learned.
    pub fn report(&self) -> &HokuyoReport {
        &self.report
    }

    /// Checksum errors, malformed frames and skipped bytes so far.
    pub fn decoder_stats(&self) -> DecoderStats {
        self.decoder.stats()
    }

    /// Transfer time of one frame at the line's rate, ns (10 bits a byte;
    /// none on the network).
    fn frame_transfer_ns(&self) -> u64 {
        match self.baud {
            Some(baud) => {
                self.report.request.frame_bytes() as u64 * 10 * 1_000_000_000
                    / u64::from(baud.max(1))
            }
            None => 0,
        }
    }

    /// The address or port.
    pub fn device(&self) -> &str {
        &self.device
    }
}

impl SessionDevice for HokuyoDevice {
    fn link(&self) -> &Link {
        &self.link
    }

    fn link_mut(&mut self) -> &mut Link {
        &mut self.link
    }

    /// Stops the stream and the laser (QT).
    fn stop(&mut self) {
        let mut out = [0u8; 16];
        let _ = self
            .link
            .write_all(Command::Qt.encode(&mut out), soon(50_000_000));
    }
}

fn soon(ns: u64) -> u64 {
    monotonic_ns() + ns
}

/// A reply: its status and data lines (without line feeds).
struct Reply {
    status: Status,
    lines: Vec<Vec<u8>>,
}

/// Reads one line (without its line feed) by `deadline_ns`.
fn read_line(link: &mut Link, deadline_ns: u64, what: &'static str) -> Result<Vec<u8>, LinkError> {
    let mut line = Vec::new();
    let mut byte = [0u8; 1];
    loop {
        link.read_exact(&mut byte, deadline_ns, what)?;
        match byte[0] {
            b'\n' => return Ok(line),
            b'\r' => {}
            b if line.len() < MAX_REPLY_LINE => line.push(b),
            _ => {}
        }
    }
}

/// Sends `command` and reads its reply: lines up to the echo of the
/// command are skipped; then the status line and the data lines up to the
/// empty line.
fn exchange(link: &mut Link, command: Command, what: &'static str) -> Result<Reply, LinkError> {
    let mut out = [0u8; 16];
    let bytes = command.encode(&mut out);
    let echo = &bytes[..bytes.len() - 1];
    let deadline = soon(ANSWER_TIMEOUT_NS);
    link.write_all(bytes, deadline)?;
    while read_line(link, deadline, what)? != echo {}
    let status_line = read_line(link, deadline, what)?;
    let status = match status_line.as_slice() {
        [a, b, check] if checksum(&[*a, *b]) == *check => Status([*a, *b]),
        // An SCIP 1.1 sensor answers with a one-character status.
        [a] => Status([b'0', *a]),
        _ => {
            return Err(LinkError::Closed(format!(
                "the status line of {what} is {:?}, not two characters and a check character",
                String::from_utf8_lossy(&status_line)
            )));
        }
    };
    let mut lines = Vec::new();
    loop {
        let line = read_line(link, deadline, what)?;
        if line.is_empty() {
            return Ok(Reply { status, lines });
        }
        lines.push(line);
    }
}

/// The Hokuyo as a lidar driver.
pub type HokuyoDriver = SessionDriver<HokuyoSensor>;

/// What the Hokuyo driver knows of its sensor beside the connection: where
/// it is, the scan it streams, its mount and masks, the status it last
/// reported.
pub struct HokuyoSensor {
    transport: Transport,
    command: ScanCommand,
    mount: [f64; 3],
    masks: BeamMasks,
    excluded: Vec<bool>,
    status_reported: Option<Status>,
}

impl HokuyoDriver {
    /// Connects to the sensor `config` names; a sensor that cannot be
    /// brought up now (absent, refusing, silent) is the error.
    /// `stall_scans`: scan periods without a scan that count as a stall.
    pub fn new(config: &LidarConfig, stall_scans: f64) -> Result<Self, HokuyoError> {
        let transport = Transport::of(config);
        let command = scan_command(config.scip_command);
        let device = HokuyoDevice::connect(&transport, command)?;
        let masks = BeamMasks::new(&config.masks);
        let excluded = attached(&device, &masks, "Hokuyo connected");
        let session = DeviceSession::new(
            "Hokuyo",
            transport.name(),
            device,
            READ_LEN,
            FIRST_SCAN_TIMEOUT_NS,
            stall_scans,
        );
        let sensor = HokuyoSensor {
            transport,
            command,
            mount: config.mount,
            masks,
            excluded,
            status_reported: None,
        };
        Ok(Self::from_parts(sensor, session))
    }

    /// The connected device's decoder counters (none while disconnected).
    pub fn decoder_stats(&self) -> Option<DecoderStats> {
        self.connected().map(HokuyoDevice::decoder_stats)
    }
}

/// A device just connected: logs what it is and gives the beams its masks
/// exclude (a reconnect may find another model).
fn attached(device: &HokuyoDevice, masks: &BeamMasks, message: &'static str) -> Vec<bool> {
    let r = device.report();
    tracing::info!(
        device = device.device(),
        product = %r.version_of("PROD"),
        firmware = %r.version_of("FIRM"),
        serial = %r.version_of("SERI"),
        status = %r.status(),
        beams = r.request.steps(),
        rpm = r.parameters.motor_rpm,
        "{message}"
    );
    masks.beam_flags(r.angle_min_rad(), r.increment_rad(), r.request.steps())
}

impl Sensor for HokuyoSensor {
    type Device = HokuyoDevice;
    type Error = HokuyoError;

    fn connect(&self) -> Result<HokuyoDevice, HokuyoError> {
        HokuyoDevice::connect(&self.transport, self.command)
    }

    fn reconnected(&mut self, device: &HokuyoDevice) {
        self.excluded = attached(device, &self.masks, "Hokuyo reconnected");
        self.status_reported = None;
    }

    fn errors(device: &HokuyoDevice) -> u64 {
        let stats = device.decoder_stats();
        stats.checksum_errors + stats.malformed_frames
    }

    fn report_errors(&self, device: &HokuyoDevice) {
        let stats = device.decoder_stats();
        tracing::warn!(
            device = %self.transport.name(),
            checksum_errors = stats.checksum_errors,
            malformed_frames = stats.malformed_frames,
            "scan frames with errors dropped"
        );
    }

    fn arrived(
        &mut self,
        arrived: Arrived<'_, HokuyoDevice>,
        scans: &mut TopicPublisher<LaserScan>,
        outcome: &mut TickOutcome,
    ) -> Result<(), StageError> {
        let Arrived {
            device,
            bytes,
            arrival_ns,
            scans: count,
        } = arrived;
        let stamp_ns = arrival_ns
            .saturating_sub(device.frame_transfer_ns())
            .saturating_sub(device.report.sweep_ns());
        let HokuyoDevice {
            decoder, report, ..
        } = device;
        let p = &report.parameters;
        let (range_min_mm, range_max_mm) = (p.range_min_mm, p.range_max_mm);
        let angle_min = report.angle_min_rad() as f32;
        let increment = report.increment_rad() as f32;
        let nominal_period_ns = report.frame_period_ns();
        let excluded = &self.excluded;
        let mount = mount_f32(self.mount);
        let mut failed = None;
        let mut status_seen = None;
        decoder.push(bytes, |event| match event {
            StreamEvent::Scan(frame) => {
                if failed.is_some() {
                    return;
                }
                let meta = ScanMeta {
                    seq: count.seq,
                    origin_ns: stamp_ns,
                    angle_min_rad: angle_min,
                    angle_increment_rad: increment,
                    range_min_m: range_min_mm as f32 / 1000.0,
                    range_max_m: range_max_mm as f32 / 1000.0,
                    scan_period_s: count.stamp(stamp_ns, nominal_period_ns) as f32 * 1e-9,
                    mount,
                };
                let result = scans.publish(|scan| {
                    meta.write_to(scan);
                    let kept = frame.ranges_mm.len().min(scan.ranges_m.len());
                    for (i, (range, &mm)) in scan.ranges_m[..kept]
                        .iter_mut()
                        .zip(frame.ranges_mm)
                        .enumerate()
                    {
                        *range = if excluded.get(i).copied().unwrap_or(false) || mm < range_min_mm {
                            f32::NAN
                        } else if mm > range_max_mm {
                            f32::INFINITY
                        } else {
                            mm as f32 / 1000.0
                        };
                    }
                    scan.beam_count = kept as u32;
                    scan.truncated_beams = (frame.ranges_mm.len() - kept) as u32;
                });
                match result {
                    Ok(_) => {
                        outcome.scan = Some((meta.seq, stamp_ns));
                        count.published(arrival_ns);
                    }
                    Err(e) => failed = Some(e),
                }
            }
            StreamEvent::Status { status, .. } => status_seen = Some(status),
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        if let Some(status) = status_seen
            && self.status_reported != Some(status)
        {
            let letters = self.command.letters();
            tracing::warn!(
                device = %self.transport.name(),
                status = status.code(),
                "the Hokuyo reports: {}",
                status.describe(letters)
            );
            self.status_reported = Some(status);
        }
        Ok(())
    }
}

/// What `dodger lidar probe --driver hokuyo` prints.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HokuyoProbeReport {
    /// The address or port.
    pub device: String,
    /// PP's MODL.
    pub model: String,
    /// VV's VEND.
    pub vendor: String,
    /// VV's PROD.
    pub product: String,
    /// VV's FIRM.
    pub firmware: String,
    /// VV's PROT.
    pub protocol: String,
    /// VV's SERI.
    pub serial_number: String,
    /// II's STAT.
    pub status: String,
    /// II's LASR.
    pub laser: String,
    /// The scan command streaming.
    pub scan_command: String,
    /// Field of view, degrees.
    pub fov_deg: f64,
    /// PP's SCAN, rpm.
    pub motor_rpm: u32,
    /// The frames read: the rate from the sensor's time stamps of five, a
    /// distance valid within DMIN..DMAX, checksum errors the lines with a
    /// wrong check character.
    #[serde(flatten)]
    pub scans: ProbedScans,
}

/// Frames the probe reads (the rate is measured over them).
const PROBE_FRAMES: usize = 5;

/// Connects to the Hokuyo at `transport`, reads five frames and reports;
/// gives up with an error after about `timeout_ms`.
pub fn probe(
    transport: &Transport,
    command: ScanCommand,
    timeout_ms: u64,
) -> Result<HokuyoProbeReport, HokuyoError> {
    let deadline = monotonic_ns() + timeout_ms * 1_000_000;
    let mut device = HokuyoDevice::connect(transport, command)?;
    let p = device.report.parameters.clone();
    let mut buf = [0u8; 8192];
    let mut stamps: Vec<u32> = Vec::new();
    let mut valid: Option<Vec<f32>> = None;
    while valid.is_none() || stamps.len() < PROBE_FRAMES {
        let n = device
            .link
            .read_within(&mut buf, deadline, "five frames of scan data", timeout_ms)
            .map_err(|reason| HokuyoError::Link {
                device: device.device.clone(),
                reason,
            })?;
        let mut refused = None;
        device.decoder.push(&buf[..n], |event| match event {
            StreamEvent::Scan(frame) => {
                stamps.push(frame.timestamp_ms);
                valid = Some(
                    frame
                        .ranges_mm
                        .iter()
                        .filter(|&&mm| mm >= p.range_min_mm && mm <= p.range_max_mm)
                        .map(|&mm| mm as f32 / 1000.0)
                        .collect(),
                );
            }
            StreamEvent::Status { status, .. } => refused = Some(status),
        });
        if let Some(status) = refused {
            return Err(HokuyoError::Status {
                device: device.device.clone(),
                command: String::from_utf8_lossy(command.letters()).into_owned(),
                status: status.code().to_string(),
                meaning: status.describe(command.letters()),
            });
        }
    }
    let valid = valid.unwrap_or_default();
    let span_ms = stamps[stamps.len() - 1].wrapping_sub(stamps[0]) & 0xFF_FFFF;
    let period_ms = f64::from(span_ms) / (stamps.len() - 1) as f64;
    let checksum_errors = device.decoder_stats().checksum_errors;
    device.stop();
    let r = &device.report;
    Ok(HokuyoProbeReport {
        device: device.device.clone(),
        model: r.parameters.model.clone(),
        vendor: r.version_of("VEND"),
        product: r.version_of("PROD"),
        firmware: r.version_of("FIRM"),
        protocol: r.version_of("PROT"),
        serial_number: r.version_of("SERI"),
        status: r.status(),
        laser: r.state.get("LASR").unwrap_or("-").to_string(),
        scan_command: String::from_utf8_lossy(command.letters()).into_owned(),
        fov_deg: r.increment_rad().to_degrees() * r.request.steps().saturating_sub(1) as f64,
        motor_rpm: r.parameters.motor_rpm,
        scans: ProbedScans::new(r.request.steps(), period_ms * 1e-3, &valid, checksum_errors),
    })
}

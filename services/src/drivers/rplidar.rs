//! The rplidar driver: a Slamtec RPLIDAR on a serial port, paced by its
//! bytes. The protocol is `lidar_drivers::rplidar` (see there for the
//! document it follows); this is the I/O around it.
//!
//! Connection: STOP, then RESET (and its banner discarded), GET_INFO,
//! GET_HEALTH (an error status is a start failure naming the error code),
//! GET_SAMPLERATE, the scan-mode table (GET_LIDAR_CONF: the mode count,
//! the typical mode, and each mode's time per sample, longest range,
//! answer type and name; firmware 1.24 and later and the S and C models,
//! "RPLIDAR Interface Protocol and Application Notes", 2019 editions,
//! section "Device configuration query command (GET_LIDAR_CONF)"), the motor started as the family needs (A1: DTR
//! cleared; A2/A3: MOTOR_PWM), and the scan of the mode chosen: the one
//! `lidar.rplidar_mode` names, else the sensor's typical mode (a name the
//! table lacks is a start failure listing the names it has). A sensor
//! without the table has the two modes of its firmware, "Standard" and
//! "Express", and runs the one `lidar.scan_mode` says. The mode's scan is
//! decoded as its answer type says: standard nodes, legacy express,
//! dense or ultra capsules.
//!
//! Stamps: a revolution's scan is stamped with the time its first sample
//! was measured: the arrival time of the read that completed it, less the
//! transfer time of the last unit at the line's baud rate, less the
//! samples measured since (the revolution's own, those after it in the
//! read, and for capsules the capsule held back for its angles) times the
//! mode's time per sample.
//!
//! Faults: a device that sends no whole scan within
//! `timing.input_deadline_scans` scan periods (3 s right after connecting,
//! for the motor to spin up), or whose port fails or closes, is reported,
//! closed and reconnected with bounded backoff (0.2 s doubling to 2 s).
//! Meanwhile nothing is published, so downstream sees stale perception and
//! the wheels stop.

use std::path::{Path, PathBuf};

use ipc_types::{LaserScan, MAX_BEAMS};
use lidar_drivers::grid::{BeamMasks, RevolutionGrid};
use lidar_drivers::rplidar::{
    CONF_SCAN_MODE_ANSWER_TYPE, CONF_SCAN_MODE_COUNT, CONF_SCAN_MODE_MAX_DISTANCE,
    CONF_SCAN_MODE_NAME, CONF_SCAN_MODE_TYPICAL, CONF_SCAN_MODE_US_PER_SAMPLE, Command,
    DESCRIPTOR_LEN, Descriptor, DeviceInfo, Family, HEALTH_LEN, Health, HealthStatus, INFO_LEN,
    MAX_CONF_LEN, MAX_REQUEST_LEN, ModeName, MotorControl, ResponseError, SAMPLE_RATE_LEN,
    SampleRate, ScanDecoder, ScanFormat, ScanMode, TYPE_EXPRESS_SCAN, TYPE_HEALTH, TYPE_INFO,
    TYPE_LIDAR_CONF, TYPE_SAMPLE_RATE, TYPE_STANDARD_SCAN, conf_payload, conf_u16, conf_u32,
    has_conf_commands,
};

use super::link::{Link, LinkError};
use super::session::{Arrived, DeviceSession, Sensor, SessionDevice, SessionDriver};
use super::{ProbedScans, ScanMeta, TickOutcome, mount_f32};
use crate::config::{LidarConfig, RplidarScanMode};
use crate::stage::StageError;
use runtime::clock::monotonic_ns;
use runtime::ipc::TopicPublisher;

/// Beams of the published scan: one per degree.
pub const BEAMS: usize = 360;
/// Shortest range the RPLIDARs measure, m.
pub const RANGE_MIN_M: f32 = 0.15;
/// How long a freshly connected sensor gets for its first scan, ns.
const FIRST_SCAN_TIMEOUT_NS: u64 = 3_000_000_000;
/// Bytes read at a time.
const READ_LEN: usize = 4096;
/// Wait for one answer of the handshake, ns.
const ANSWER_TIMEOUT_NS: u64 = 500_000_000;
/// Most scan modes read from the table (the models have two to five).
const MAX_SCAN_MODES: u16 = 32;

/// Why an RPLIDAR could not be brought up.
#[derive(Debug, thiserror::Error)]
pub enum RplidarError {
    /// The port failed or the sensor did not answer.
    #[error("RPLIDAR on {port}: {reason}")]
    Link {
        /// The serial port.
        port: String,
        /// What failed.
        reason: LinkError,
    },
    /// The sensor answered something else than the protocol says.
    #[error("RPLIDAR on {port}: {reason} (is it an RPLIDAR, at the right baud rate?)")]
    Protocol {
        /// The serial port.
        port: String,
        /// What was wrong.
        reason: lidar_drivers::rplidar::ResponseError,
    },
    /// GET_HEALTH reported an error: the sensor is in protection stop.
    #[error(
        "RPLIDAR on {port} reports a health error, error code {error_code:#06x}: it will not scan until the fault is cleared and it is power-cycled"
    )]
    Health {
        /// The serial port.
        port: String,
        /// The sensor's error code.
        error_code: u16,
    },
    /// The scan mode chosen streams a format this driver does not decode.
    #[error(
        "RPLIDAR on {port}: scan mode \"{mode}\" answers with data type {data_type:#04x}, which this driver does not decode: set lidar.rplidar_mode to one of {decodable}"
    )]
    UnsupportedFormat {
        /// The serial port.
        port: String,
        /// The mode's name.
        mode: String,
        /// The data type it answers with.
        data_type: u8,
        /// The sensor's modes this driver decodes, quoted.
        decodable: String,
    },
    /// `lidar.rplidar_mode` names no mode of the sensor's table.
    #[error(
        "configuration: lidar.rplidar_mode = {value:?} is not a scan mode of the RPLIDAR on {port}; allowed values, as the sensor reports them: {allowed}"
    )]
    UnknownScanMode {
        /// The serial port.
        port: String,
        /// The name asked for.
        value: String,
        /// The sensor's mode names, quoted.
        allowed: String,
    },
}

/// What the handshake learned.
#[derive(Debug, Clone, PartialEq)]
pub struct RplidarReport {
    /// GET_INFO.
    pub info: DeviceInfo,
    /// GET_HEALTH.
    pub health: Health,
    /// GET_SAMPLERATE, if the firmware answers it.
    pub sample_rate: Option<SampleRate>,
    /// The sensor's scan modes: its table, or for firmware without one the
    /// standard and legacy express scans as modes 0 and 1.
    pub modes: Vec<ScanMode>,
    /// Whether `modes` is the sensor's own table.
    pub has_mode_table: bool,
    /// The typical mode's id (the table's, or the one `lidar.scan_mode`
    /// picks for a sensor without one).
    pub typical_mode: u16,
    /// The mode running.
    pub mode: ScanMode,
    /// The scan format running.
    pub format: ScanFormat,
}

impl RplidarReport {
    /// Time per sample of the scan running, ns.
    pub fn sample_ns(&self) -> u64 {
        ((f64::from(self.mode.us_per_sample) * 1000.0) as u64).max(1000)
    }

    /// The longest range of the scan running, m: the mode's, else the
    /// family's datasheet figure.
    pub fn range_max_m(&self) -> f32 {
        if self.mode.max_distance_m > 0.0 {
            self.mode.max_distance_m
        } else {
            self.info.family().range_max_m()
        }
    }
}

/// The modes' names, quoted and comma-separated (for messages).
fn quoted_names<'a>(modes: impl IntoIterator<Item = &'a ScanMode>) -> String {
    modes
        .into_iter()
        .map(|m| format!("{:?}", m.name.as_str()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A connected, scanning RPLIDAR.
#[derive(Debug)]
pub struct RplidarDevice {
    link: Link,
    port: String,
    report: RplidarReport,
    decoder: ScanDecoder,
    baud: u32,
}

impl SessionDevice for RplidarDevice {
    fn link(&self) -> &Link {
        &self.link
    }

    fn link_mut(&mut self) -> &mut Link {
        &mut self.link
    }

    /// Stops the scan and the motor.
    fn stop(&mut self) {
        let mut request = [0u8; MAX_REQUEST_LEN];
        let deadline = monotonic_ns() + 50_000_000;
        let _ = self
            .link
            .write_all(Command::Stop.encode(&mut request), deadline);
        match self.report.info.family().motor() {
            MotorControl::Pwm => {
                let _ = self
                    .link
                    .write_all(Command::SetMotorPwm(0).encode(&mut request), deadline);
            }
            MotorControl::Dtr => {
                let _ = self.link.set_dtr(true);
            }
            MotorControl::Automatic => {}
        }
    }
}

impl RplidarDevice {
    /// Opens `port`, runs the handshake and starts the scan mode named
    /// `wanted` (else the typical one; `legacy` for a sensor without a
    /// scan-mode table).
    pub fn connect(
        port: &Path,
        baud: u32,
        legacy: RplidarScanMode,
        wanted: Option<&str>,
    ) -> Result<Self, RplidarError> {
        let name = port.display().to_string();
        let link_error = |reason| RplidarError::Link {
            port: name.clone(),
            reason,
        };
        let protocol_error = |reason| RplidarError::Protocol {
            port: name.clone(),
            reason,
        };
        let mut link = Link::open_serial(port, baud).map_err(link_error)?;
        let mut request = [0u8; MAX_REQUEST_LEN];
        let soon = |ns: u64| monotonic_ns() + ns;
        // A sensor still scanning from an earlier run stops first.
        link.write_all(Command::Stop.encode(&mut request), soon(ANSWER_TIMEOUT_NS))
            .map_err(link_error)?;
        link.discard_input(20, soon(200_000_000))
            .map_err(link_error)?;
        link.write_all(Command::Reset.encode(&mut request), soon(ANSWER_TIMEOUT_NS))
            .map_err(link_error)?;
        // The rebooting core prints a banner: drop it.
        link.discard_input(100, soon(1_000_000_000))
            .map_err(link_error)?;

        let mut data = [0u8; INFO_LEN];
        let descriptor = exchange(&mut link, Command::GetInfo, "GET_INFO").map_err(link_error)?;
        descriptor
            .expect(TYPE_INFO, INFO_LEN)
            .map_err(protocol_error)?;
        link.read_exact(&mut data, soon(ANSWER_TIMEOUT_NS), "GET_INFO data")
            .map_err(link_error)?;
        let info = DeviceInfo::parse(&data).map_err(protocol_error)?;

        let descriptor =
            exchange(&mut link, Command::GetHealth, "GET_HEALTH").map_err(link_error)?;
        descriptor
            .expect(TYPE_HEALTH, HEALTH_LEN)
            .map_err(protocol_error)?;
        link.read_exact(
            &mut data[..HEALTH_LEN],
            soon(ANSWER_TIMEOUT_NS),
            "GET_HEALTH data",
        )
        .map_err(link_error)?;
        let health = Health::parse(&data[..HEALTH_LEN]).map_err(protocol_error)?;
        match health.status {
            HealthStatus::Error => {
                return Err(RplidarError::Health {
                    port: name,
                    error_code: health.error_code,
                });
            }
            HealthStatus::Good => {}
            _ => tracing::warn!(port = %name, "RPLIDAR health: {health}"),
        }

        // Older firmware does not know GET_SAMPLERATE: nominal rates then.
        let sample_rate = match exchange(&mut link, Command::GetSampleRate, "GET_SAMPLERATE") {
            Ok(d) if d.expect(TYPE_SAMPLE_RATE, SAMPLE_RATE_LEN).is_ok() => {
                link.read_exact(
                    &mut data[..SAMPLE_RATE_LEN],
                    soon(ANSWER_TIMEOUT_NS),
                    "GET_SAMPLERATE data",
                )
                .map_err(link_error)?;
                SampleRate::parse(&data[..SAMPLE_RATE_LEN]).ok()
            }
            Ok(_) | Err(LinkError::Timeout { .. }) => None,
            Err(e) => return Err(link_error(e)),
        };

        let (modes, has_mode_table, typical_mode) = if has_conf_commands(&info) {
            let (modes, typical) = read_mode_table(&mut link).map_err(|e| match e {
                TableError::Link(reason) => link_error(reason),
                TableError::Protocol(reason) => protocol_error(reason),
            })?;
            (modes, true, typical)
        } else {
            let standard_us = sample_rate.map_or(500, |r| r.standard_us);
            let express_us = sample_rate.map_or(250, |r| r.express_us);
            let legacy_mode = |id, name: &[u8], us: u16, answer_type| ScanMode {
                id,
                name: ModeName::from_conf(name),
                us_per_sample: f32::from(us.max(1)),
                max_distance_m: info.family().range_max_m(),
                answer_type,
            };
            let modes = vec![
                legacy_mode(0, b"Standard", standard_us, TYPE_STANDARD_SCAN),
                legacy_mode(1, b"Express", express_us, TYPE_EXPRESS_SCAN),
            ];
            let typical = match legacy {
                RplidarScanMode::Standard => 0,
                RplidarScanMode::Express => 1,
            };
            (modes, false, typical)
        };
        let chosen = match wanted {
            Some(asked) => modes
                .iter()
                .find(|m| m.name.as_str().eq_ignore_ascii_case(asked.trim())),
            None => modes
                .iter()
                .find(|m| m.id == typical_mode)
                .or(modes.first()),
        };
        let Some(&mode) = chosen else {
            return Err(RplidarError::UnknownScanMode {
                port: name,
                value: wanted.unwrap_or_default().to_string(),
                allowed: quoted_names(&modes),
            });
        };
        let Some(format) = mode.format() else {
            return Err(RplidarError::UnsupportedFormat {
                port: name,
                mode: mode.name.to_string(),
                data_type: mode.answer_type,
                decodable: quoted_names(modes.iter().filter(|m| m.format().is_some())),
            });
        };

        let family = info.family();
        start_motor(&mut link, family).map_err(link_error)?;
        let command = match (has_mode_table, format) {
            // Firmware without the table knows one express mode, 0.
            (false, ScanFormat::Express) => Command::ExpressScan { mode: 0 },
            _ => mode.command(),
        };
        let descriptor = exchange(&mut link, command, "the scan request").map_err(link_error)?;
        if descriptor.data_type != mode.answer_type {
            return Err(protocol_error(ResponseError::Unexpected {
                found_type: descriptor.data_type,
                found_len: descriptor.len,
                expected_type: mode.answer_type,
            }));
        }
        Ok(Self {
            link,
            port: name,
            report: RplidarReport {
                info,
                health,
                sample_rate,
                modes,
                has_mode_table,
                typical_mode,
                mode,
                format,
            },
            decoder: ScanDecoder::new(format),
            baud,
        })
    }

    /// What the handshake learned.
    pub fn report(&self) -> &RplidarReport {
        &self.report
    }

    /// Checksum errors and skipped bytes so far.
    pub fn decoder_stats(&self) -> lidar_drivers::rplidar::DecoderStats {
        self.decoder.stats()
    }

    /// Transfer time of one scan unit at the line's rate, ns (10 bits a byte).
    fn unit_transfer_ns(&self) -> u64 {
        let bits = self.decoder.format().unit_len() as u64 * 10;
        bits * 1_000_000_000 / u64::from(self.baud.max(1))
    }
}

/// Sends `command` and reads the descriptor of its answer, skipping any
/// bytes before the descriptor's sync bytes.
fn exchange(
    link: &mut Link,
    command: Command,
    what: &'static str,
) -> Result<Descriptor, LinkError> {
    let mut request = [0u8; MAX_REQUEST_LEN];
    let deadline = monotonic_ns() + ANSWER_TIMEOUT_NS;
    link.write_all(command.encode(&mut request), deadline)?;
    let mut bytes = [0u8; DESCRIPTOR_LEN];
    let mut one = [0u8; 1];
    // Hunt for 0xA5 0x5A.
    let mut previous = 0u8;
    loop {
        link.read_exact(&mut one, deadline, what)?;
        if previous == 0xA5 && one[0] == 0x5A {
            break;
        }
        previous = one[0];
    }
    bytes[0] = 0xA5;
    bytes[1] = 0x5A;
    link.read_exact(&mut bytes[2..], deadline, what)?;
    // The sync bytes were checked above, so only the fields can be wrong,
    // and those are checked by the caller.
    Descriptor::parse(&bytes).map_err(|e| LinkError::Closed(e.to_string()))
}

/// Why the scan-mode table could not be read.
enum TableError {
    Link(LinkError),
    Protocol(ResponseError),
}

impl From<LinkError> for TableError {
    fn from(e: LinkError) -> Self {
        Self::Link(e)
    }
}

impl From<ResponseError> for TableError {
    fn from(e: ResponseError) -> Self {
        Self::Protocol(e)
    }
}

/// Asks GET_LIDAR_CONF for `key` (of `mode`); the value's bytes go into
/// `value`, their count is returned.
fn conf(
    link: &mut Link,
    key: u32,
    mode: Option<u16>,
    value: &mut [u8; MAX_CONF_LEN],
) -> Result<usize, TableError> {
    let descriptor = exchange(link, Command::GetLidarConf { key, mode }, "GET_LIDAR_CONF")?;
    if descriptor.data_type != TYPE_LIDAR_CONF || descriptor.len < 4 {
        return Err(ResponseError::Unexpected {
            found_type: descriptor.data_type,
            found_len: descriptor.len,
            expected_type: TYPE_LIDAR_CONF,
        }
        .into());
    }
    let deadline = monotonic_ns() + ANSWER_TIMEOUT_NS;
    let mut data = [0u8; MAX_CONF_LEN];
    let len = descriptor.len as usize;
    let kept = len.min(MAX_CONF_LEN);
    link.read_exact(&mut data[..kept], deadline, "GET_LIDAR_CONF data")?;
    // A longer answer (a long name) is read to its end and cut.
    let mut rest = len - kept;
    let mut scratch = [0u8; 64];
    while rest > 0 {
        let n = rest.min(scratch.len());
        link.read_exact(&mut scratch[..n], deadline, "GET_LIDAR_CONF data")?;
        rest -= n;
    }
    let payload = conf_payload(&data[..kept], key)?;
    value[..payload.len()].copy_from_slice(payload);
    Ok(payload.len())
}

/// Reads the scan-mode table: every mode's entries, and the typical
/// mode's id.
fn read_mode_table(link: &mut Link) -> Result<(Vec<ScanMode>, u16), TableError> {
    let mut value = [0u8; MAX_CONF_LEN];
    let n = conf(link, CONF_SCAN_MODE_COUNT, None, &mut value)?;
    let count = conf_u16(&value[..n])?.min(MAX_SCAN_MODES);
    let n = conf(link, CONF_SCAN_MODE_TYPICAL, None, &mut value)?;
    let typical = conf_u16(&value[..n])?;
    let mut modes = Vec::with_capacity(usize::from(count));
    for id in 0..count {
        let n = conf(link, CONF_SCAN_MODE_US_PER_SAMPLE, Some(id), &mut value)?;
        let us_per_sample = conf_u32(&value[..n])? as f32 / 256.0;
        let n = conf(link, CONF_SCAN_MODE_MAX_DISTANCE, Some(id), &mut value)?;
        let max_distance_m = conf_u32(&value[..n])? as f32 / 256.0;
        let n = conf(link, CONF_SCAN_MODE_ANSWER_TYPE, Some(id), &mut value)?;
        let answer_type = *value[..n].first().ok_or(ResponseError::Short(n))?;
        let n = conf(link, CONF_SCAN_MODE_NAME, Some(id), &mut value)?;
        modes.push(ScanMode {
            id,
            name: ModeName::from_conf(&value[..n]),
            us_per_sample,
            max_distance_m,
            answer_type,
        });
    }
    Ok((modes, typical))
}

fn start_motor(link: &mut Link, family: Family) -> Result<(), LinkError> {
    // The A-series adapters run the motor while DTR is clear; a
    // pseudo-terminal has no DTR, which is no fault.
    if let Err(e) = link.set_dtr(false) {
        tracing::debug!("DTR not set ({e}): not a USB serial adapter");
    }
    if family.motor() == MotorControl::Pwm {
        let mut request = [0u8; MAX_REQUEST_LEN];
        link.write_all(
            Command::SetMotorPwm(lidar_drivers::rplidar::DEFAULT_MOTOR_PWM).encode(&mut request),
            monotonic_ns() + ANSWER_TIMEOUT_NS,
        )?;
    }
    Ok(())
}

/// The RPLIDAR as a lidar driver.
pub type RplidarDriver = SessionDriver<RplidarSensor>;

/// What the RPLIDAR driver knows of its sensor beside the connection: its
/// port, rate and scan mode, its mount and masks, and the revolution being
/// binned.
pub struct RplidarSensor {
    port: PathBuf,
    baud: u32,
    mode: RplidarScanMode,
    wanted: Option<String>,
    mount: [f64; 3],
    excluded: Vec<bool>,
    grid: RevolutionGrid,
}

impl RplidarDriver {
    /// Connects to the sensor `config` names; a sensor that cannot be
    /// brought up now (absent, unhealthy, silent) is the error.
    /// `stall_scans`: scan periods without a scan that count as a stall.
    pub fn new(config: &LidarConfig, stall_scans: f64) -> Result<Self, RplidarError> {
        let port = config.port.clone().unwrap_or_default();
        let device = RplidarDevice::connect(
            &port,
            config.baud,
            config.scan_mode,
            config.rplidar_mode.as_deref(),
        )?;
        let r = device.report();
        tracing::info!(
            port = %port.display(),
            model = format!("{:#04x}", r.info.model),
            family = %r.info.family(),
            firmware = format!("{}.{:02}", r.info.firmware_major, r.info.firmware_minor),
            serial = %r.info.serial_hex(),
            health = %r.health,
            scan_mode = %r.mode.name,
            format = r.format.name(),
            "RPLIDAR connected"
        );
        let grid = RevolutionGrid::new(BEAMS);
        let excluded = BeamMasks::new(&config.masks).beam_flags(
            grid.angle_min_rad(),
            grid.increment_rad(),
            BEAMS,
        );
        let session = DeviceSession::new(
            "RPLIDAR",
            port.display().to_string(),
            device,
            READ_LEN,
            FIRST_SCAN_TIMEOUT_NS,
            stall_scans,
        );
        let sensor = RplidarSensor {
            port,
            baud: config.baud,
            mode: config.scan_mode,
            wanted: config.rplidar_mode.clone(),
            mount: config.mount,
            excluded,
            grid,
        };
        Ok(Self::from_parts(sensor, session))
    }
}

impl Sensor for RplidarSensor {
    type Device = RplidarDevice;
    type Error = RplidarError;

    fn connect(&self) -> Result<RplidarDevice, RplidarError> {
        RplidarDevice::connect(&self.port, self.baud, self.mode, self.wanted.as_deref())
    }

    fn reconnected(&mut self, _device: &RplidarDevice) {
        tracing::info!(port = %self.port.display(), "RPLIDAR reconnected");
        // A revolution begun before the device was lost is dropped.
        self.grid.reset();
    }

    fn errors(device: &RplidarDevice) -> u64 {
        device.decoder_stats().checksum_errors
    }

    fn report_errors(&self, device: &RplidarDevice) {
        tracing::warn!(
            port = %self.port.display(),
            checksum_errors = device.decoder_stats().checksum_errors,
            "scan data with checksum errors dropped"
        );
    }

    fn arrived(
        &mut self,
        arrived: Arrived<'_, RplidarDevice>,
        scans: &mut TopicPublisher<LaserScan>,
        outcome: &mut TickOutcome,
    ) -> Result<(), StageError> {
        let grid = &mut self.grid;
        let mut completed = false;
        let mut samples_after = 0u64;
        arrived.device.decoder.push(arrived.bytes, |s| {
            if grid.push(s.angle_deg, s.distance_mm, s.start) {
                completed = true;
                // The sample that began the next revolution.
                samples_after = 1;
            } else if completed {
                samples_after += 1;
            }
        });
        if completed {
            publish(
                arrived,
                grid,
                samples_after,
                self.mount,
                &self.excluded,
                scans,
                outcome,
            )?;
        }
        Ok(())
    }
}

/// Publishes the revolution `grid` completed, from bytes of `arrived`
/// with `samples_after` samples after it, stamped as the module docs say.
fn publish(
    arrived: Arrived<'_, RplidarDevice>,
    grid: &mut RevolutionGrid,
    samples_after: u64,
    mount: [f64; 3],
    excluded: &[bool],
    scans: &mut TopicPublisher<LaserScan>,
    outcome: &mut TickOutcome,
) -> Result<(), StageError> {
    let Arrived {
        device,
        arrival_ns,
        scans: count,
        ..
    } = arrived;
    let sample_ns = device.report().sample_ns();
    let format = device.report().format;
    let held_back = if format.is_capsule() {
        format.unit_samples() as u64
    } else {
        0
    };
    let transfer_ns = device.unit_transfer_ns();
    let range_max_m = device.report().range_max_m();
    let increment = grid.increment_rad() as f32;
    let angle_min = grid.angle_min_rad() as f32;
    let Some((ranges, samples)) = grid.take_finished() else {
        return Ok(());
    };
    let scan_ns = u64::from(samples) * sample_ns;
    let stamp_ns = arrival_ns
        .saturating_sub(transfer_ns)
        .saturating_sub((samples_after + held_back) * sample_ns)
        .saturating_sub(scan_ns);
    let meta = ScanMeta {
        seq: count.seq,
        origin_ns: stamp_ns,
        angle_min_rad: angle_min,
        angle_increment_rad: increment,
        range_min_m: RANGE_MIN_M,
        range_max_m,
        scan_period_s: count.stamp(stamp_ns, scan_ns) as f32 * 1e-9,
        mount: mount_f32(mount),
    };
    let mut truncated = 0;
    scans.publish(|scan| {
        meta.write_to(scan);
        scan.set_ranges(ranges);
        let kept = (scan.beam_count as usize).min(MAX_BEAMS);
        for (range, &masked) in scan.ranges_m[..kept].iter_mut().zip(excluded) {
            if masked {
                *range = f32::NAN;
            }
        }
        truncated = u64::from(scan.truncated_beams);
    })?;
    count.published(arrival_ns);
    outcome.scan = Some((meta.seq, stamp_ns));
    outcome.truncated_beams += truncated;
    Ok(())
}

/// What `dodger lidar probe` prints.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ProbeReport {
    /// The port.
    pub port: String,
    /// The family, e.g. "RPLIDAR A2".
    pub model: String,
    /// The model byte.
    pub model_id: u8,
    /// Firmware version, `major.minor`.
    pub firmware: String,
    /// Hardware version.
    pub hardware: u8,
    /// Serial number, hex.
    pub serial_number: String,
    /// GET_HEALTH, as text.
    pub health: String,
    /// The scan format running ("standard", "express", "dense", "ultra").
    pub scan_format: String,
    /// The scan mode running, by the sensor's name for it.
    pub scan_mode: String,
    /// Whether the modes are the sensor's own table (firmware 1.24 and
    /// later, S and C models) rather than the two scans of older firmware.
    pub scan_mode_table: bool,
    /// The sensor's scan modes.
    pub scan_modes: Vec<ProbeScanMode>,
    /// Samples in the revolution summarised.
    pub samples: u32,
    /// The revolutions read: the rate measured over one, a beam valid with
    /// a return.
    #[serde(flatten)]
    pub scans: ProbedScans,
}

/// One scan mode in [`ProbeReport`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ProbeScanMode {
    /// The mode id.
    pub id: u16,
    /// The sensor's name for it.
    pub name: String,
    /// The data type its scan is answered with.
    pub answer_type: u8,
    /// The format that is ("standard", "express", "dense", "ultra"), or
    /// none for one this driver does not decode.
    pub format: Option<String>,
    /// Time per sample, us.
    pub us_per_sample: f32,
    /// Longest range, m.
    pub max_distance_m: f32,
    /// The sensor's typical mode.
    pub typical: bool,
}

/// Connects to the RPLIDAR on `port`, runs the scan mode named `wanted`
/// (else the typical one; `legacy` without a table), reads two whole
/// revolutions and reports; gives up with an error after about
/// `timeout_ms`.
pub fn probe(
    port: &Path,
    baud: u32,
    legacy: RplidarScanMode,
    wanted: Option<&str>,
    timeout_ms: u64,
) -> Result<ProbeReport, RplidarError> {
    let deadline = monotonic_ns() + timeout_ms * 1_000_000;
    let mut device = RplidarDevice::connect(port, baud, legacy, wanted)?;
    let mut grid = RevolutionGrid::new(BEAMS);
    let mut buf = [0u8; 4096];
    let mut boundaries: Vec<u64> = Vec::new();
    let mut summary = None;
    while summary.is_none() {
        let n = device
            .link
            .read_within(
                &mut buf,
                deadline,
                "a whole revolution of scan data",
                timeout_ms,
            )
            .map_err(|reason| RplidarError::Link {
                port: device.port.clone(),
                reason,
            })?;
        let mut completed = false;
        device.decoder.push(&buf[..n], |s| {
            completed |= grid.push(s.angle_deg, s.distance_mm, s.start);
        });
        if completed {
            boundaries.push(monotonic_ns());
            let (ranges, samples) = grid.take_finished().unwrap_or((&[], 0));
            if boundaries.len() >= 2 {
                let valid: Vec<f32> = ranges.iter().copied().filter(|r| r.is_finite()).collect();
                summary = Some((samples, valid));
            }
        }
    }
    let (samples, valid) = summary.unwrap_or_default();
    let period_ns =
        boundaries[boundaries.len() - 1].saturating_sub(boundaries[boundaries.len() - 2]);
    let report = device.report().clone();
    let checksum_errors = device.decoder_stats().checksum_errors;
    device.stop();
    Ok(ProbeReport {
        port: device.port.clone(),
        model: report.info.family().to_string(),
        model_id: report.info.model,
        firmware: format!(
            "{}.{:02}",
            report.info.firmware_major, report.info.firmware_minor
        ),
        hardware: report.info.hardware,
        serial_number: report.info.serial_hex(),
        health: report.health.to_string(),
        scan_format: report.format.name().to_string(),
        scan_mode: report.mode.name.to_string(),
        scan_mode_table: report.has_mode_table,
        scan_modes: report
            .modes
            .iter()
            .map(|m| ProbeScanMode {
                id: m.id,
                name: m.name.to_string(),
                answer_type: m.answer_type,
                format: m.format().map(|f| f.name().to_string()),
                us_per_sample: m.us_per_sample,
                max_distance_m: m.max_distance_m,
                typical: m.id == report.typical_mode,
            })
            .collect(),
        samples,
        scans: ProbedScans::new(BEAMS, period_ns as f64 * 1e-9, &valid, checksum_errors),
    })
}

//! The Slamtec RPLIDAR serial protocol (A1, A2, A3, S1, S2, C1), as
//! "RPLIDAR Interface Protocol and Application Notes" (Shanghai Slamtec,
//! the edition "Applied to RPLIDAR A1 & A2", rev. 1.1 of 2018-03-08, and
//! the A3 edition of 2019, which adds the S-series models to the same
//! packet formats and the section "Device configuration query command
//! (GET_LIDAR_CONF)" with its scan-mode entries) describes it. The dense
//! and ultra capsule layouts, and the ultra capsule's distance scale and
//! angle offset, are those of Slamtec's public rplidar_sdk (its packet
//! declarations and its capsule decoding); where the
//! 2019 document gives the ultra capsules' answer type as 0x83, the SDK's
//! 0x84 is used (0x83 is the HQ node format there).
//!
//! - A request is `0xA5, command`, and for commands with a payload
//!   `size, payload.., checksum` (XOR of every byte before it):
//!   [`Command::encode`]; the emulator reads them back with
//!   [`RequestParser`].
//! - A response starts with a 7-byte descriptor `0xA5 0x5A`, a 30-bit
//!   length and 2-bit send mode (little-endian `u32`), and a data type:
//!   [`Descriptor`]. Then the data: [`DeviceInfo`] (GET_INFO),
//!   [`Health`] (GET_HEALTH), [`SampleRate`] (GET_SAMPLERATE), a
//!   configuration entry (GET_LIDAR_CONF, [`conf_payload`]), or, for a
//!   scan, a stream of measurement nodes or capsules that
//!   [`ScanDecoder`] turns into [`Sample`]s.
//!
//! The scan-mode table (document section "Device configuration query
//! command (GET_LIDAR_CONF)"; firmware 1.24 and later, and every S and C
//! model): request 0x84 with a payload of the
//! `u32` key, and for the per-mode keys the `u16` mode id after it; the
//! answer (data type 0x20) repeats the key and carries the value. Keys:
//! the number of modes (0x70, `u16`), the typical mode (0x7C, `u16`), and
//! per mode the time per sample (0x71, `u32` in 1/256 us), the longest
//! range (0x74, `u32` in 1/256 m), the answer data type of its scan (0x75,
//! `u8`) and its name (0x7F, a NUL-terminated string): [`ScanMode`]. A
//! mode is started with EXPRESS_SCAN and the mode id as working mode; a
//! mode answered with the standard nodes (0x81) with SCAN.
//!
//! Scan formats decoded here: the standard scan (data type 0x81, 5-byte
//! nodes), the legacy express scan (0x82, 84-byte capsules of 32
//! samples), the dense capsules (0x85, 84 bytes, 40 samples) and the
//! ultra capsules (0x84, 132 bytes, 96 samples); see [`ScanFormat`] and
//! the `scan` module's docs for the layouts.

mod scan;

pub use scan::{
    CAPSULE_LEN, CAPSULE_SAMPLES, DENSE_CAPSULE_LEN, DENSE_CAPSULE_SAMPLES, DecoderStats,
    MAX_UNIT_LEN, NODE_LEN, Sample, ScanDecoder, ScanFormat, ULTRA_CAPSULE_CABINS,
    ULTRA_CAPSULE_LEN, ULTRA_CAPSULE_SAMPLES, ULTRA_MAX_MM, decode_ultra_major, encode_capsule,
    encode_dense_capsule, encode_node, encode_ultra_capsule, encode_ultra_major,
    ultra_angle_offset_deg,
};

/// First byte of every request and response.
pub const SYNC_BYTE: u8 = 0xA5;
/// Second byte of a response descriptor.
pub const RESPONSE_SYNC_BYTE: u8 = 0x5A;
/// Length of a response descriptor, bytes.
pub const DESCRIPTOR_LEN: usize = 7;
/// Longest request [`Command::encode`] writes, bytes.
pub const MAX_REQUEST_LEN: usize = 10;
/// Length of the GET_INFO data, bytes.
pub const INFO_LEN: usize = 20;
/// Length of the GET_HEALTH data, bytes.
pub const HEALTH_LEN: usize = 3;
/// Length of the GET_SAMPLERATE data, bytes.
pub const SAMPLE_RATE_LEN: usize = 4;
/// The motor duty the protocol document gives as the A2/A3 default.
pub const DEFAULT_MOTOR_PWM: u16 = 660;

/// Data type of the GET_INFO response.
pub const TYPE_INFO: u8 = 0x04;
/// Data type of the GET_HEALTH response.
pub const TYPE_HEALTH: u8 = 0x06;
/// Data type of the GET_SAMPLERATE response.
pub const TYPE_SAMPLE_RATE: u8 = 0x15;
/// Data type of the standard scan's nodes.
pub const TYPE_STANDARD_SCAN: u8 = 0x81;
/// Data type of the legacy express scan's capsules.
pub const TYPE_EXPRESS_SCAN: u8 = 0x82;
/// Data type of the ultra capsules.
pub const TYPE_ULTRA_CAPSULES: u8 = 0x84;
/// Data type of the dense capsules.
pub const TYPE_DENSE_CAPSULES: u8 = 0x85;
/// Data type of a GET_LIDAR_CONF answer.
pub const TYPE_LIDAR_CONF: u8 = 0x20;

/// GET_LIDAR_CONF key: how many scan modes the sensor has (`u16`).
pub const CONF_SCAN_MODE_COUNT: u32 = 0x70;
/// GET_LIDAR_CONF key: a mode's time per sample (`u32`, 1/256 us).
pub const CONF_SCAN_MODE_US_PER_SAMPLE: u32 = 0x71;
/// GET_LIDAR_CONF key: a mode's longest range (`u32`, 1/256 m).
pub const CONF_SCAN_MODE_MAX_DISTANCE: u32 = 0x74;
/// GET_LIDAR_CONF key: the data type a mode's scan is answered with (`u8`).
pub const CONF_SCAN_MODE_ANSWER_TYPE: u32 = 0x75;
/// GET_LIDAR_CONF key: the mode the sensor recommends (`u16`).
pub const CONF_SCAN_MODE_TYPICAL: u32 = 0x7C;
/// GET_LIDAR_CONF key: a mode's name (NUL-terminated text).
pub const CONF_SCAN_MODE_NAME: u32 = 0x7F;
/// Longest GET_LIDAR_CONF answer read, bytes (the key and a mode name).
pub const MAX_CONF_LEN: usize = 4 + MAX_MODE_NAME_LEN;
/// Longest scan-mode name kept, bytes.
pub const MAX_MODE_NAME_LEN: usize = 60;

/// A request to the sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Stop scanning (no response).
    Stop,
    /// Reboot the sensor core (no response; it prints a banner).
    Reset,
    /// Start the standard scan (0x81 nodes).
    Scan,
    /// Start the express scan in working mode `mode` (0: legacy capsules).
    ExpressScan {
        /// The working mode byte of the payload.
        mode: u8,
    },
    /// Model, firmware, hardware, serial number.
    GetInfo,
    /// Health status and error code.
    GetHealth,
    /// Time per sample of the standard and express scans.
    GetSampleRate,
    /// Motor duty, 0 (stopped) to 1023 (A2/A3; no response).
    SetMotorPwm(u16),
    /// One entry of the sensor's configuration (GET_LIDAR_CONF).
    GetLidarConf {
        /// The key (`CONF_*`).
        key: u32,
        /// The scan mode the per-mode keys ask about.
        mode: Option<u16>,
    },
}

impl Command {
    /// The command byte.
    pub const fn code(self) -> u8 {
        match self {
            Command::Stop => 0x25,
            Command::Reset => 0x40,
            Command::Scan => 0x20,
            Command::ExpressScan { .. } => 0x82,
            Command::GetInfo => 0x50,
            Command::GetHealth => 0x52,
            Command::GetSampleRate => 0x59,
            Command::SetMotorPwm(_) => 0xF0,
            Command::GetLidarConf { .. } => 0x84,
        }
    }

    /// Writes the request into `out` and returns the bytes written.
    pub fn encode(self, out: &mut [u8; MAX_REQUEST_LEN]) -> &[u8] {
        out[0] = SYNC_BYTE;
        out[1] = self.code();
        let mut conf = [0u8; 6];
        let payload: &[u8] = match self {
            Command::ExpressScan { mode } => &[mode, 0, 0, 0, 0],
            Command::SetMotorPwm(pwm) => &pwm.to_le_bytes(),
            Command::GetLidarConf { key, mode } => {
                conf[..4].copy_from_slice(&key.to_le_bytes());
                match mode {
                    Some(mode) => {
                        conf[4..].copy_from_slice(&mode.to_le_bytes());
                        &conf
                    }
                    None => &conf[..4],
                }
            }
            _ => return &out[..2],
        };
        let payload_len = payload.len();
        out[2] = payload_len as u8;
        out[3..3 + payload_len].copy_from_slice(payload);
        let end = 3 + payload_len;
        out[end] = out[..end].iter().fold(0, |sum, b| sum ^ b);
        &out[..=end]
    }

    /// Whether the sensor answers this request with a descriptor.
    pub const fn has_response(self) -> bool {
        !matches!(
            self,
            Command::Stop | Command::Reset | Command::SetMotorPwm(_)
        )
    }
}

/// Reads requests back from a byte stream (the emulator's side): skips
/// bytes until a sync byte, and drops requests with a bad checksum or an
/// unknown command (counted).
#[derive(Debug, Clone)]
pub struct RequestParser {
    buf: [u8; 3 + 255 + 1],
    len: usize,
    /// Requests dropped: unknown command, bad checksum.
    pub rejected: u64,
}

impl Default for RequestParser {
    fn default() -> Self {
        Self {
            buf: [0; 3 + 255 + 1],
            len: 0,
            rejected: 0,
        }
    }
}

impl RequestParser {
    /// An empty parser.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one byte; returns the request it completes, if any.
    pub fn push(&mut self, byte: u8) -> Option<Command> {
        if self.len == 0 && byte != SYNC_BYTE {
            return None;
        }
        self.buf[self.len] = byte;
        self.len += 1;
        if self.len < 2 {
            return None;
        }
        let code = self.buf[1];
        if code & 0x80 == 0 {
            // No payload.
            self.len = 0;
            let command = match code {
                0x25 => Command::Stop,
                0x40 => Command::Reset,
                0x20 => Command::Scan,
                0x50 => Command::GetInfo,
                0x52 => Command::GetHealth,
                0x59 => Command::GetSampleRate,
                _ => {
                    self.rejected += 1;
                    return None;
                }
            };
            return Some(command);
        }
        if self.len < 3 {
            return None;
        }
        let size = usize::from(self.buf[2]);
        if self.len < 3 + size + 1 {
            return None;
        }
        let end = 3 + size;
        self.len = 0;
        let sum = self.buf[..end].iter().fold(0, |sum, b| sum ^ b);
        if sum != self.buf[end] {
            self.rejected += 1;
            return None;
        }
        let payload = &self.buf[3..end];
        match (code, payload) {
            (0x82, [mode, ..]) if size == 5 => Some(Command::ExpressScan { mode: *mode }),
            (0xF0, [lo, hi]) => Some(Command::SetMotorPwm(u16::from_le_bytes([*lo, *hi]))),
            (0x84, [a, b, c, d, rest @ ..]) if rest.is_empty() || rest.len() == 2 => {
                Some(Command::GetLidarConf {
                    key: u32::from_le_bytes([*a, *b, *c, *d]),
                    mode: match rest {
                        [lo, hi] => Some(u16::from_le_bytes([*lo, *hi])),
                        _ => None,
                    },
                })
            }
            _ => {
                self.rejected += 1;
                None
            }
        }
    }
}

/// Why a response could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ResponseError {
    /// The descriptor does not start with `0xA5 0x5A`.
    #[error("not an RPLIDAR response descriptor (starts {0:#04x} {1:#04x}, expected 0xa5 0x5a)")]
    BadSync(u8, u8),
    /// The descriptor announces another data type or length than asked for.
    #[error(
        "unexpected response: data type {found_type:#04x} of {found_len} bytes, expected {expected_type:#04x}"
    )]
    Unexpected {
        /// Data type received.
        found_type: u8,
        /// Length received.
        found_len: u32,
        /// Data type expected.
        expected_type: u8,
    },
    /// The data is shorter than its format.
    #[error("response data of {0} bytes is too short")]
    Short(usize),
    /// A GET_LIDAR_CONF answer about another key than the one asked.
    #[error("GET_LIDAR_CONF answered key {answered:#x}, asked for {asked:#x}")]
    ConfKey {
        /// The key asked for.
        asked: u32,
        /// The key answered.
        answered: u32,
    },
}

/// How many responses follow a descriptor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendMode {
    /// One response.
    Single,
    /// Responses until the next request (scans).
    Multiple,
    /// A reserved mode value.
    Reserved(u8),
}

/// A response descriptor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Descriptor {
    /// Length of one response, bytes.
    pub len: u32,
    /// Single or multiple responses.
    pub mode: SendMode,
    /// What the data is.
    pub data_type: u8,
}

impl Descriptor {
    /// Reads a descriptor.
    pub fn parse(bytes: &[u8; DESCRIPTOR_LEN]) -> Result<Self, ResponseError> {
        if bytes[0] != SYNC_BYTE || bytes[1] != RESPONSE_SYNC_BYTE {
            return Err(ResponseError::BadSync(bytes[0], bytes[1]));
        }
        let word = u32::from_le_bytes([bytes[2], bytes[3], bytes[4], bytes[5]]);
        let mode = match (word >> 30) as u8 {
            0 => SendMode::Single,
            1 => SendMode::Multiple,
            other => SendMode::Reserved(other),
        };
        Ok(Self {
            len: word & 0x3FFF_FFFF,
            mode,
            data_type: bytes[6],
        })
    }

    /// Checks that this is the response `data_type` of `len` bytes.
    pub fn expect(&self, data_type: u8, len: usize) -> Result<(), ResponseError> {
        if self.data_type == data_type && self.len as usize == len {
            Ok(())
        } else {
            Err(ResponseError::Unexpected {
                found_type: self.data_type,
                found_len: self.len,
                expected_type: data_type,
            })
        }
    }

    /// The descriptor's bytes.
    pub fn encode(&self) -> [u8; DESCRIPTOR_LEN] {
        let mode = match self.mode {
            SendMode::Single => 0,
            SendMode::Multiple => 1,
            SendMode::Reserved(m) => u32::from(m & 3),
        };
        let word = (self.len & 0x3FFF_FFFF) | (mode << 30);
        let w = word.to_le_bytes();
        [
            SYNC_BYTE,
            RESPONSE_SYNC_BYTE,
            w[0],
            w[1],
            w[2],
            w[3],
            self.data_type,
        ]
    }
}

/// The sensor family, from the upper nibble of the model byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// A1: motor driven by the adapter's DTR line.
    A1,
    /// A2: motor speed by the MOTOR_PWM command.
    A2,
    /// A3: as A2.
    A3,
    /// C1: the motor runs by itself while scanning.
    C1,
    /// S1: as C1.
    S1,
    /// S2: as C1.
    S2,
    /// A model this code does not know (the major model number).
    Other(u8),
}

impl Family {
    /// How the motor of this family is started.
    pub fn motor(self) -> MotorControl {
        match self {
            Family::A1 => MotorControl::Dtr,
            Family::A2 | Family::A3 => MotorControl::Pwm,
            Family::C1 | Family::S1 | Family::S2 | Family::Other(_) => MotorControl::Automatic,
        }
    }

    /// The longest range the family's datasheet gives, m.
    pub fn range_max_m(self) -> f32 {
        match self {
            Family::A1 | Family::C1 => 12.0,
            Family::A2 => 16.0,
            Family::A3 => 25.0,
            Family::S1 => 40.0,
            Family::S2 => 30.0,
            Family::Other(_) => 12.0,
        }
    }
}

impl std::fmt::Display for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Family::Other(major) => write!(f, "RPLIDAR (model family {major})"),
            named => write!(f, "RPLIDAR {named:?}"),
        }
    }
}

/// How a family's motor is started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorControl {
    /// Clear DTR on the serial adapter to run the motor, set it to stop.
    Dtr,
    /// Send MOTOR_PWM with a duty (and 0 to stop).
    Pwm,
    /// The sensor runs its motor while it scans.
    Automatic,
}

/// The GET_INFO data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceInfo {
    /// Model byte: family in the upper nibble.
    pub model: u8,
    /// Firmware major version.
    pub firmware_major: u8,
    /// Firmware minor version.
    pub firmware_minor: u8,
    /// Hardware version.
    pub hardware: u8,
    /// Serial number.
    pub serial: [u8; 16],
}

impl DeviceInfo {
    /// Reads the GET_INFO data.
    pub fn parse(data: &[u8]) -> Result<Self, ResponseError> {
        let data: &[u8; INFO_LEN] = data
            .get(..INFO_LEN)
            .and_then(|d| d.try_into().ok())
            .ok_or(ResponseError::Short(data.len()))?;
        let mut serial = [0; 16];
        serial.copy_from_slice(&data[4..]);
        Ok(Self {
            model: data[0],
            firmware_minor: data[1],
            firmware_major: data[2],
            hardware: data[3],
            serial,
        })
    }

    /// The GET_INFO data's bytes.
    pub fn encode(&self) -> [u8; INFO_LEN] {
        let mut out = [0; INFO_LEN];
        out[0] = self.model;
        out[1] = self.firmware_minor;
        out[2] = self.firmware_major;
        out[3] = self.hardware;
        out[4..].copy_from_slice(&self.serial);
        out
    }

    /// The family the model byte names.
    pub fn family(&self) -> Family {
        match self.model >> 4 {
            1 => Family::A1,
            2 => Family::A2,
            3 => Family::A3,
            4 => Family::C1,
            6 => Family::S1,
            7 => Family::S2,
            other => Family::Other(other),
        }
    }

    /// The serial number as 32 hex digits.
    pub fn serial_hex(&self) -> String {
        self.serial.iter().map(|b| format!("{b:02X}")).collect()
    }
}

/// The health status of GET_HEALTH.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HealthStatus {
    /// Working.
    Good,
    /// Working, but a problem was found.
    Warning,
    /// In protection stop: it will not scan until reset.
    Error,
    /// A status value the document does not define.
    Unknown(u8),
}

/// The GET_HEALTH data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Health {
    /// The status.
    pub status: HealthStatus,
    /// The sensor's error code (0 when good).
    pub error_code: u16,
}

impl Health {
    /// Reads the GET_HEALTH data.
    pub fn parse(data: &[u8]) -> Result<Self, ResponseError> {
        let [status, lo, hi, ..] = *data else {
            return Err(ResponseError::Short(data.len()));
        };
        let status = match status {
            0 => HealthStatus::Good,
            1 => HealthStatus::Warning,
            2 => HealthStatus::Error,
            other => HealthStatus::Unknown(other),
        };
        Ok(Self {
            status,
            error_code: u16::from_le_bytes([lo, hi]),
        })
    }

    /// The GET_HEALTH data's bytes.
    pub fn encode(&self) -> [u8; HEALTH_LEN] {
        let status = match self.status {
            HealthStatus::Good => 0,
            HealthStatus::Warning => 1,
            HealthStatus::Error => 2,
            HealthStatus::Unknown(s) => s,
        };
        let code = self.error_code.to_le_bytes();
        [status, code[0], code[1]]
    }
}

impl std::fmt::Display for Health {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.status {
            HealthStatus::Good => write!(f, "good"),
            HealthStatus::Warning => write!(f, "warning (error code {:#06x})", self.error_code),
            HealthStatus::Error => write!(f, "error (error code {:#06x})", self.error_code),
            HealthStatus::Unknown(s) => write!(
                f,
                "unknown status {s} (error code {:#06x})",
                self.error_code
            ),
        }
    }
}

/// The GET_SAMPLERATE data: time per sample of each scan, us.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleRate {
    /// Standard scan, us per sample.
    pub standard_us: u16,
    /// Express scan, us per sample.
    pub express_us: u16,
}

impl SampleRate {
    /// Reads the GET_SAMPLERATE data.
    pub fn parse(data: &[u8]) -> Result<Self, ResponseError> {
        let [a, b, c, d, ..] = *data else {
            return Err(ResponseError::Short(data.len()));
        };
        Ok(Self {
            standard_us: u16::from_le_bytes([a, b]),
            express_us: u16::from_le_bytes([c, d]),
        })
    }

    /// The GET_SAMPLERATE data's bytes.
    pub fn encode(&self) -> [u8; SAMPLE_RATE_LEN] {
        let s = self.standard_us.to_le_bytes();
        let e = self.express_us.to_le_bytes();
        [s[0], s[1], e[0], e[1]]
    }
}

/// The value of a GET_LIDAR_CONF answer `data` (the bytes after the
/// repeated key), checking that it answers `key`.
pub fn conf_payload(data: &[u8], key: u32) -> Result<&[u8], ResponseError> {
    let [a, b, c, d, value @ ..] = data else {
        return Err(ResponseError::Short(data.len()));
    };
    let answered = u32::from_le_bytes([*a, *b, *c, *d]);
    if answered != key {
        return Err(ResponseError::ConfKey {
            asked: key,
            answered,
        });
    }
    Ok(value)
}

/// Reads a little-endian `u16` conf value.
pub fn conf_u16(value: &[u8]) -> Result<u16, ResponseError> {
    match *value {
        [lo, hi, ..] => Ok(u16::from_le_bytes([lo, hi])),
        _ => Err(ResponseError::Short(value.len())),
    }
}

/// Reads a little-endian `u32` conf value.
pub fn conf_u32(value: &[u8]) -> Result<u32, ResponseError> {
    match *value {
        [a, b, c, d, ..] => Ok(u32::from_le_bytes([a, b, c, d])),
        _ => Err(ResponseError::Short(value.len())),
    }
}

/// A scan-mode name, kept in place (no allocation), at most
/// [`MAX_MODE_NAME_LEN`] bytes of it.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct ModeName {
    bytes: [u8; MAX_MODE_NAME_LEN],
    len: u8,
}

impl ModeName {
    /// The name in `value` up to its first NUL (non-UTF-8 bytes are
    /// replaced by `?`).
    pub fn from_conf(value: &[u8]) -> Self {
        let text = value.split(|&b| b == 0).next().unwrap_or_default();
        let mut bytes = [0u8; MAX_MODE_NAME_LEN];
        let mut len = 0;
        for &b in text.iter().take(MAX_MODE_NAME_LEN) {
            bytes[len] = if b.is_ascii_graphic() || b == b' ' {
                b
            } else {
                b'?'
            };
            len += 1;
        }
        Self {
            bytes,
            len: len as u8,
        }
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..usize::from(self.len)]).unwrap_or("?")
    }
}

impl std::fmt::Debug for ModeName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl std::fmt::Display for ModeName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One entry of the sensor's scan-mode table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMode {
    /// The mode id (EXPRESS_SCAN's working mode).
    pub id: u16,
    /// Its name ("Standard", "Express", "Boost", "Sensitivity",
    /// "DenseBoost", ...).
    pub name: ModeName,
    /// Time per sample, us.
    pub us_per_sample: f32,
    /// Longest range, m.
    pub max_distance_m: f32,
    /// The data type its scan is answered with.
    pub answer_type: u8,
}

impl ScanMode {
    /// The format of its scan, if this crate decodes it.
    pub fn format(&self) -> Option<ScanFormat> {
        ScanFormat::from_data_type(self.answer_type)
    }

    /// The request that starts it: SCAN for a mode of standard nodes,
    /// else EXPRESS_SCAN in this mode.
    pub fn command(&self) -> Command {
        if self.answer_type == TYPE_STANDARD_SCAN {
            Command::Scan
        } else {
            Command::ExpressScan {
                mode: self.id as u8,
            }
        }
    }
}

/// Whether the sensor of `info` answers GET_LIDAR_CONF: firmware 1.24 or
/// later, or an S or C model (whose firmware numbers start again at 1.0).
pub fn has_conf_commands(info: &DeviceInfo) -> bool {
    let firmware = u16::from(info.firmware_major) << 8 | u16::from(info.firmware_minor);
    firmware >= 0x0118 || matches!(info.family(), Family::C1 | Family::S1 | Family::S2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_with_a_payload_ends_with_the_xor_of_its_bytes() {
        let mut out = [0; MAX_REQUEST_LEN];
        let bytes = Command::SetMotorPwm(660).encode(&mut out).to_vec();
        assert_eq!(bytes[..5], [0xA5, 0xF0, 0x02, 0x94, 0x02]);
        assert_eq!(bytes[5], 0xA5 ^ 0xF0 ^ 0x02 ^ 0x94 ^ 0x02);
        assert_eq!(Command::Stop.encode(&mut out), &[0xA5, 0x25]);
    }

    #[test]
    fn every_request_parses_back_through_garbage() {
        let mut parser = RequestParser::new();
        let mut out = [0; MAX_REQUEST_LEN];
        for command in [
            Command::Stop,
            Command::Reset,
            Command::Scan,
            Command::ExpressScan { mode: 0 },
            Command::GetInfo,
            Command::GetHealth,
            Command::GetSampleRate,
            Command::SetMotorPwm(1023),
            Command::GetLidarConf {
                key: CONF_SCAN_MODE_COUNT,
                mode: None,
            },
            Command::GetLidarConf {
                key: CONF_SCAN_MODE_NAME,
                mode: Some(3),
            },
        ] {
            let mut got = None;
            for &b in [0x00, 0x13].iter().chain(command.encode(&mut out)) {
                if let Some(c) = parser.push(b) {
                    got = Some(c);
                }
            }
            assert_eq!(got, Some(command));
        }
    }

    #[test]
    fn a_descriptor_round_trips_and_names_what_it_is() {
        let d = Descriptor {
            len: 5,
            mode: SendMode::Multiple,
            data_type: TYPE_STANDARD_SCAN,
        };
        let bytes = d.encode();
        assert_eq!(bytes, [0xA5, 0x5A, 0x05, 0x00, 0x00, 0x40, 0x81]);
        assert_eq!(Descriptor::parse(&bytes), Ok(d));
        assert!(d.expect(TYPE_INFO, INFO_LEN).is_err());
    }

    #[test]
    fn the_model_byte_names_the_family_and_its_motor() {
        let mut info = DeviceInfo {
            model: 0x18,
            firmware_major: 1,
            firmware_minor: 29,
            hardware: 7,
            serial: [0xAB; 16],
        };
        assert_eq!(DeviceInfo::parse(&info.encode()), Ok(info));
        assert_eq!(info.family(), Family::A1);
        assert_eq!(info.family().motor(), MotorControl::Dtr);
        info.model = 0x61;
        assert_eq!(info.family().motor(), MotorControl::Automatic);
    }

    #[test]
    fn a_conf_answer_is_checked_for_its_key_and_read() {
        let mut data = CONF_SCAN_MODE_NAME.to_le_bytes().to_vec();
        data.extend(b"DenseBoost\0");
        let value = conf_payload(&data, CONF_SCAN_MODE_NAME).unwrap();
        assert_eq!(ModeName::from_conf(value).as_str(), "DenseBoost");
        assert_eq!(
            conf_payload(&data, CONF_SCAN_MODE_COUNT),
            Err(ResponseError::ConfKey {
                asked: CONF_SCAN_MODE_COUNT,
                answered: CONF_SCAN_MODE_NAME
            })
        );
        assert_eq!(conf_u16(&[2, 0]), Ok(2));
        assert_eq!(conf_u32(&[0, 1, 0, 0]), Ok(256));
        assert!(conf_u32(&[1]).is_err());
    }

    #[test]
    fn the_conf_commands_come_with_firmware_1_24_or_a_new_model() {
        let mut info = DeviceInfo {
            model: 0x28,
            firmware_major: 1,
            firmware_minor: 20,
            hardware: 5,
            serial: [0; 16],
        };
        assert!(!has_conf_commands(&info));
        info.firmware_minor = 24;
        assert!(has_conf_commands(&info));
        info = DeviceInfo {
            model: 0x61,
            firmware_major: 1,
            firmware_minor: 2,
            ..info
        };
        assert!(has_conf_commands(&info));
    }
}

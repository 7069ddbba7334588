//! An RPLIDAR as its host sees it: answers STOP, RESET (with a banner),
//! GET_INFO, GET_HEALTH, GET_SAMPLERATE, MOTOR_PWM, and, for a profile
//! with a scan-mode table (an A3, S1 or C1 here), GET_LIDAR_CONF's scan
//! mode keys; streams the scans it is given as standard nodes, legacy
//! express capsules, dense capsules or ultra capsules, as the scan
//! request and the mode table say, paced over each revolution as a
//! spinning head sends them.
//!
//! The ultra capsules carry the angles of a triangulating head, whose
//! reported angle runs ahead of the sample's direction by an offset that
//! depends on the distance (`rplidar::ultra_angle_offset_deg`): the
//! emulator sends, at each evenly spaced reported angle, the range of the
//! direction that angle less the offset points at.

use super::{Emulator, ScanFrame};
use crate::grid::beam_to_clockwise_deg;
use crate::rplidar::{
    CAPSULE_SAMPLES, CONF_SCAN_MODE_ANSWER_TYPE, CONF_SCAN_MODE_COUNT, CONF_SCAN_MODE_MAX_DISTANCE,
    CONF_SCAN_MODE_NAME, CONF_SCAN_MODE_TYPICAL, CONF_SCAN_MODE_US_PER_SAMPLE, Command,
    DENSE_CAPSULE_SAMPLES, Descriptor, DeviceInfo, Family, Health, HealthStatus, RequestParser,
    SampleRate, ScanFormat, SendMode, TYPE_EXPRESS_SCAN, TYPE_HEALTH, TYPE_INFO, TYPE_LIDAR_CONF,
    TYPE_SAMPLE_RATE, TYPE_STANDARD_SCAN, ULTRA_CAPSULE_SAMPLES, encode_capsule,
    encode_dense_capsule, encode_node, encode_ultra_capsule, has_conf_commands,
    ultra_angle_offset_deg,
};

/// Most bytes held for a host that does not read.
const MAX_BACKLOG: usize = 256 * 1024;

/// One entry of an emulated scan-mode table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatedMode {
    /// The name GET_LIDAR_CONF reports.
    pub name: &'static str,
    /// The data type the mode's scan is answered with (0x81, 0x82, 0x84,
    /// 0x85; another is answered but streams nothing).
    pub answer_type: u8,
    /// The longest range reported, m.
    pub max_distance_m: f32,
}

/// Damage done to the scan stream (tests of the host's resynchronisation):
/// one unit (node or capsule) in every `every_units` goes out damaged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamDamage {
    /// How often, in units sent (at least 2).
    pub every_units: u32,
    /// What is done to it.
    pub kind: DamageKind,
}

/// What [`StreamDamage`] does to a unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DamageKind {
    /// Three bytes of line noise before it (sync-like values among them).
    Garbage,
    /// Its middle byte lost.
    DroppedByte,
    /// A bit of its middle byte flipped: a capsule's checksum no longer
    /// holds (a standard node, which has none, moves to another angle).
    FlippedBit,
}

/// What the emulated sensor is.
#[derive(Debug, Clone, PartialEq)]
pub struct RplidarProfile {
    /// GET_INFO's answer (the model byte sets the family and its motor).
    pub info: DeviceInfo,
    /// GET_HEALTH's answer.
    pub health: Health,
    /// The scan-mode table GET_LIDAR_CONF reports, mode id = index (empty:
    /// firmware before the conf commands, which ignores them).
    pub modes: Vec<EmulatedMode>,
    /// The typical mode's id.
    pub typical_mode: u16,
    /// Damage done to the scan stream, if any.
    pub damage: Option<StreamDamage>,
}

impl Default for RplidarProfile {
    /// An A2 in good health, with firmware from before the scan-mode table.
    fn default() -> Self {
        Self::a2()
    }
}

const fn mode(name: &'static str, answer_type: u8, max_distance_m: f32) -> EmulatedMode {
    EmulatedMode {
        name,
        answer_type,
        max_distance_m,
    }
}

const GOOD: Health = Health {
    status: HealthStatus::Good,
    error_code: 0,
};

impl RplidarProfile {
    /// An A2 with firmware 1.20: the standard and legacy express scans,
    /// no scan-mode table.
    pub fn a2() -> Self {
        Self {
            info: DeviceInfo {
                model: 0x28,
                firmware_major: 1,
                firmware_minor: 20,
                hardware: 5,
                serial: *b"DODGER-EMULATOR0",
            },
            health: GOOD,
            modes: Vec::new(),
            typical_mode: 0,
            damage: None,
        }
    }

    /// An A3 (firmware 1.29): standard and express, and three modes of
    /// ultra capsules; typical "Sensitivity".
    pub fn a3() -> Self {
        Self {
            info: DeviceInfo {
                model: 0x31,
                firmware_major: 1,
                firmware_minor: 29,
                hardware: 6,
                serial: *b"DODGER-EMULATOR3",
            },
            health: GOOD,
            modes: vec![
                mode("Standard", 0x81, 16.0),
                mode("Express", 0x82, 16.0),
                mode("Boost", 0x84, 16.0),
                mode("Sensitivity", 0x84, 25.0),
                mode("Stability", 0x84, 25.0),
            ],
            typical_mode: 3,
            damage: None,
        }
    }

    /// An S1 (a time-of-flight model, firmware 1.02): standard nodes and
    /// dense capsules; typical "DenseBoost".
    pub fn s1() -> Self {
        Self {
            info: DeviceInfo {
                model: 0x61,
                firmware_major: 1,
                firmware_minor: 2,
                hardware: 18,
                serial: *b"DODGER-EMULATORS",
            },
            health: GOOD,
            modes: vec![mode("Standard", 0x81, 40.0), mode("DenseBoost", 0x85, 40.0)],
            typical_mode: 1,
            damage: None,
        }
    }

    /// A C1 (firmware 1.01): standard nodes and dense capsules; typical
    /// "Standard".
    pub fn c1() -> Self {
        Self {
            info: DeviceInfo {
                model: 0x41,
                firmware_major: 1,
                firmware_minor: 1,
                hardware: 18,
                serial: *b"DODGER-EMULATORC",
            },
            health: GOOD,
            modes: vec![mode("Standard", 0x81, 12.0), mode("DenseBoost", 0x85, 12.0)],
            typical_mode: 0,
            damage: None,
        }
    }

    /// This profile with `damage` done to its scan stream.
    pub fn damaged(mut self, damage: StreamDamage) -> Self {
        self.damage = Some(damage);
        self
    }

    fn answers_conf(&self) -> bool {
        !self.modes.is_empty() && has_conf_commands(&self.info)
    }
}

/// The emulated RPLIDAR's state.
#[derive(Debug)]
pub struct RplidarEmulator {
    profile: RplidarProfile,
    requests: RequestParser,
    scanning: Option<ScanFormat>,
    motor_pwm: u16,
    /// Bytes ready to go out.
    out: Vec<u8>,
    /// The revolution being sent, and how much of it is out.
    revolution: Vec<u8>,
    revolution_sent: usize,
    revolution_start_ns: u64,
    revolution_period_ns: u64,
    /// Capsule samples carried over to the next revolution (capsules run
    /// on across revolutions), and the angle of the first of them.
    carry_mm: Vec<u16>,
    carry_angle_deg: f32,
    /// The angle of the last capsule sample pushed.
    next_angle_deg: f32,
    /// Units sent since the scan started (for the damage).
    units_sent: u64,
    sample_us: u16,
}

impl RplidarEmulator {
    /// An emulator of `profile`.
    pub fn new(profile: RplidarProfile) -> Self {
        Self {
            profile,
            requests: RequestParser::new(),
            scanning: None,
            motor_pwm: 0,
            out: Vec::with_capacity(64 * 1024),
            revolution: Vec::with_capacity(64 * 1024),
            revolution_sent: 0,
            revolution_start_ns: 0,
            revolution_period_ns: 1,
            carry_mm: Vec::with_capacity(ULTRA_CAPSULE_SAMPLES + 1),
            carry_angle_deg: 0.0,
            next_angle_deg: 0.0,
            units_sent: 0,
            sample_us: 139,
        }
    }

    /// Requests dropped for a bad checksum or an unknown command.
    pub fn rejected_requests(&self) -> u64 {
        self.requests.rejected
    }

    fn respond(&mut self, data_type: u8, mode: SendMode, data: &[u8], len: usize) {
        let descriptor = Descriptor {
            len: len as u32,
            mode,
            data_type,
        };
        self.out.extend_from_slice(&descriptor.encode());
        self.out.extend_from_slice(data);
    }

    fn motor_running(&self) -> bool {
        match self.profile.info.family().motor() {
            crate::rplidar::MotorControl::Pwm => self.motor_pwm > 0,
            // A pseudo-terminal has no DTR line to read.
            _ => true,
        }
    }

    fn stop_scan(&mut self) {
        self.scanning = None;
        self.revolution.clear();
        self.revolution_sent = 0;
        self.carry_mm.clear();
    }

    fn handle(&mut self, command: Command) {
        match command {
            Command::Stop => self.stop_scan(),
            Command::Reset => {
                self.stop_scan();
                self.motor_pwm = 0;
                self.out.extend_from_slice(
                    b"RP LIDAR (emulated)\r\nFirmware rebooted\r\nHealth OK\r\n",
                );
            }
            Command::GetInfo => {
                let data = self.profile.info.encode();
                self.respond(TYPE_INFO, SendMode::Single, &data, data.len());
            }
            Command::GetHealth => {
                let data = self.profile.health.encode();
                self.respond(TYPE_HEALTH, SendMode::Single, &data, data.len());
            }
            Command::GetSampleRate => {
                let data = SampleRate {
                    standard_us: self.sample_us,
                    express_us: self.sample_us,
                }
                .encode();
                self.respond(TYPE_SAMPLE_RATE, SendMode::Single, &data, data.len());
            }
            Command::SetMotorPwm(pwm) => {
                if self.profile.info.family() != Family::A1 {
                    self.motor_pwm = pwm.min(1023);
                }
            }
            Command::GetLidarConf { key, mode } => self.answer_conf(key, mode),
            // In protection stop the sensor does not scan.
            _ if self.profile.health.status == HealthStatus::Error => {}
            Command::Scan => self.start_scan(TYPE_STANDARD_SCAN),
            Command::ExpressScan { mode } if self.profile.answers_conf() => {
                if let Some(m) = self.profile.modes.get(usize::from(mode)) {
                    self.start_scan(m.answer_type);
                }
            }
            Command::ExpressScan { mode: 0 } => self.start_scan(TYPE_EXPRESS_SCAN),
            Command::ExpressScan { .. } => {}
        }
    }

    fn start_scan(&mut self, answer_type: u8) {
        self.stop_scan();
        self.units_sent = 0;
        let format = ScanFormat::from_data_type(answer_type);
        let len = format.map_or(0, ScanFormat::unit_len);
        self.respond(answer_type, SendMode::Multiple, &[], len);
        self.scanning = format;
    }

    /// Answers a GET_LIDAR_CONF request; firmware without the table, or a
    /// key it does not hold, answers nothing (the host times out).
    fn answer_conf(&mut self, key: u32, mode: Option<u16>) {
        if !self.profile.answers_conf() {
            return;
        }
        let entry = mode.and_then(|m| self.profile.modes.get(usize::from(m)).copied());
        let mut value = [0u8; 64];
        let len = match (key, entry) {
            (CONF_SCAN_MODE_COUNT, _) => {
                value[..2].copy_from_slice(&(self.profile.modes.len() as u16).to_le_bytes());
                2
            }
            (CONF_SCAN_MODE_TYPICAL, _) => {
                value[..2].copy_from_slice(&self.profile.typical_mode.to_le_bytes());
                2
            }
            (CONF_SCAN_MODE_US_PER_SAMPLE, Some(_)) => {
                let q8 = u32::from(self.sample_us) << 8;
                value[..4].copy_from_slice(&q8.to_le_bytes());
                4
            }
            (CONF_SCAN_MODE_MAX_DISTANCE, Some(m)) => {
                let q8 = (m.max_distance_m * 256.0) as u32;
                value[..4].copy_from_slice(&q8.to_le_bytes());
                4
            }
            (CONF_SCAN_MODE_ANSWER_TYPE, Some(m)) => {
                value[0] = m.answer_type;
                1
            }
            (CONF_SCAN_MODE_NAME, Some(m)) => {
                let name = &m.name.as_bytes()[..m.name.len().min(value.len() - 1)];
                value[..name.len()].copy_from_slice(name);
                name.len() + 1
            }
            _ => return,
        };
        let mut data = [0u8; 68];
        data[..4].copy_from_slice(&key.to_le_bytes());
        data[4..4 + len].copy_from_slice(&value[..len]);
        self.respond(TYPE_LIDAR_CONF, SendMode::Single, &data[..4 + len], 4 + len);
    }

    /// Queues one unit of the scan, damaged as the profile says.
    fn send_unit(&mut self, unit: &[u8]) {
        self.units_sent += 1;
        let damage = self.profile.damage.filter(|d| {
            self.units_sent
                .is_multiple_of(u64::from(d.every_units.max(2)))
        });
        let middle = unit.len() / 2;
        match damage.map(|d| d.kind) {
            None => self.revolution.extend_from_slice(unit),
            Some(DamageKind::Garbage) => {
                self.revolution.extend_from_slice(&[0xA5, 0x13, 0x5A]);
                self.revolution.extend_from_slice(unit);
            }
            Some(DamageKind::DroppedByte) => {
                self.revolution.extend_from_slice(&unit[..middle]);
                self.revolution.extend_from_slice(&unit[middle + 1..]);
            }
            Some(DamageKind::FlippedBit) => {
                self.revolution.extend_from_slice(&unit[..middle]);
                self.revolution.push(unit[middle] ^ 0x10);
                self.revolution.extend_from_slice(&unit[middle + 1..]);
            }
        }
    }

    /// Adds one capsule sample at `angle_deg`, sending the capsule it
    /// completes.
    fn push_capsule_sample(&mut self, format: ScanFormat, angle_deg: f32, mm: f32) {
        if self.carry_mm.is_empty() {
            self.carry_angle_deg = angle_deg;
        }
        let limit = if format == ScanFormat::Express {
            16383.0
        } else {
            f32::from(u16::MAX)
        };
        self.carry_mm.push(mm.round().min(limit) as u16);
        let samples = format.unit_samples();
        // An ultra capsule's last prediction needs the next one's first
        // distance.
        let needed = if format == ScanFormat::Ultra {
            samples + 1
        } else {
            samples
        };
        if self.carry_mm.len() < needed {
            return;
        }
        let angle = self.carry_angle_deg;
        match format {
            ScanFormat::Standard => {}
            ScanFormat::Express => {
                let mut d = [0u16; CAPSULE_SAMPLES];
                d.copy_from_slice(&self.carry_mm[..samples]);
                self.send_unit(&encode_capsule(angle, false, &d));
            }
            ScanFormat::Dense => {
                let mut d = [0u16; DENSE_CAPSULE_SAMPLES];
                d.copy_from_slice(&self.carry_mm[..samples]);
                self.send_unit(&encode_dense_capsule(angle, false, &d));
            }
            ScanFormat::Ultra => {
                let mut d = [0u16; ULTRA_CAPSULE_SAMPLES];
                d.copy_from_slice(&self.carry_mm[..samples]);
                let next = self.carry_mm[samples];
                self.send_unit(&encode_ultra_capsule(angle, false, &d, next));
            }
        }
        self.carry_mm.drain(..samples);
        if let Some(first) = self.carry_mm.first().copied() {
            // The sample kept back starts the next capsule: its angle is
            // the one after this capsule's last.
            self.carry_mm.clear();
            self.carry_angle_deg = self.next_angle_deg;
            self.carry_mm.push(first);
        }
    }

    /// Moves what is due of the revolution being sent into `out`.
    fn pace(&mut self, now_ns: u64, all: bool) {
        let len = self.revolution.len();
        let due = if all {
            len
        } else {
            let elapsed = now_ns.saturating_sub(self.revolution_start_ns);
            ((len as u128 * u128::from(elapsed)) / u128::from(self.revolution_period_ns))
                .min(len as u128) as usize
        };
        // A host that does not read loses bytes, as on a real UART.
        if self.out.len() > MAX_BACKLOG {
            self.out.clear();
        }
        if due > self.revolution_sent {
            self.out
                .extend_from_slice(&self.revolution[self.revolution_sent..due]);
            self.revolution_sent = due;
        }
    }
}

impl Emulator for RplidarEmulator {
    fn on_input(&mut self, bytes: &[u8], _now_ns: u64) {
        for &b in bytes {
            if let Some(command) = self.requests.push(b) {
                self.handle(command);
            }
        }
    }

    fn scanning(&self) -> bool {
        self.scanning.is_some()
    }

    fn on_scan(&mut self, frame: &ScanFrame<'_>, now_ns: u64) {
        // Whatever is left of the last revolution goes out first.
        self.pace(now_ns, true);
        self.revolution.clear();
        self.revolution_sent = 0;
        let Some(format) = self.scanning else {
            return;
        };
        if !self.motor_running() {
            return;
        }
        let beams = frame.ranges_m.len();
        if beams == 0 {
            return;
        }
        self.revolution_start_ns = now_ns;
        self.revolution_period_ns = frame.period_ns.max(1);
        self.sample_us =
            (frame.period_ns / 1000 / beams as u64).clamp(1, u64::from(u16::MAX)) as u16;
        // The head sweeps clockwise from the front: beam order reversed.
        let front = beams / 2;
        let range_mm = |i: usize| {
            let r = frame.ranges_m[i];
            if r.is_finite() && r > 0.0 {
                r * 1000.0
            } else {
                0.0
            }
        };
        // The beam a clockwise angle falls in.
        let beam_at = |cw_deg: f32| {
            let ccw_rad = -f64::from(cw_deg).to_radians();
            let i = ((ccw_rad - frame.angle_min_rad) / frame.increment_rad).round() as i64;
            i.rem_euclid(beams as i64) as usize
        };
        for k in 0..beams {
            let i = (front + beams - k) % beams;
            let angle = beam_to_clockwise_deg(frame.angle_min_rad, frame.increment_rad, i);
            match format {
                ScanFormat::Standard => {
                    let mm = range_mm(i);
                    let quality = if mm > 0.0 { 47 } else { 0 };
                    self.send_unit(&encode_node(angle, mm, quality, k == 0));
                }
                ScanFormat::Express | ScanFormat::Dense => {
                    self.next_angle_deg = angle;
                    self.push_capsule_sample(format, angle, range_mm(i));
                }
                ScanFormat::Ultra => {
                    // The direction this reported angle points at, for
                    // the distance found there (two refinements).
                    let mut mm = range_mm(beam_at(angle - ultra_angle_offset_deg(0.0)));
                    for _ in 0..2 {
                        mm = range_mm(beam_at(angle - ultra_angle_offset_deg(mm)));
                    }
                    self.next_angle_deg = angle;
                    self.push_capsule_sample(format, angle, mm);
                }
            }
        }
        self.pace(now_ns, false);
    }

    fn output(&mut self, now_ns: u64) -> &[u8] {
        self.pace(now_ns, false);
        &self.out
    }

    fn consumed(&mut self, n: usize) {
        self.out.drain(..n.min(self.out.len()));
    }

    fn disconnected(&mut self) {
        self.stop_scan();
        self.out.clear();
        self.motor_pwm = 0;
    }
}

//! The Hokuyo SCIP 2.0 protocol (URG-04LX over USB serial; UST-10LX,
//! UST-20LX and UTM-30LX-EW over Ethernet, TCP port 10940), as Hokuyo
//! Automatic's "Communication Protocol Specification for SCIP2.0
//! Standard" describes it.
//!
//! - A command is ASCII ending with a line feed: two letters and their
//!   parameters ([`Command::encode`]); the sensor echoes the command line,
//!   then sends a status line (two characters and a check character), then
//!   the data lines, then an empty line.
//! - Every line after the echo ends with a check character: the sum of the
//!   line's bytes, its lower 6 bits, plus 0x30 ([`checksum`]).
//! - Numbers in scan data are written 6 bits a character, each character
//!   `0x30 + bits`: two characters (12 bits, MS) or three (18 bits, MD and
//!   ME) a distance in mm, four for the time stamp in ms
//!   ([`encode_value`], [`decode_value`]).
//! - VV (version: vendor, product, firmware, protocol, serial), PP
//!   (parameters: model, range limits DMIN/DMAX, ARES steps a revolution,
//!   the first, last and front steps AMIN/AMAX/AFRT, SCAN motor speed in
//!   rpm) and II (state: laser, motor speed, measurement mode, status text)
//!   answer `LABEL:value;c` lines, whose check character covers
//!   `LABEL:value`: [`InfoBlock`], [`Parameters`].
//! - MD / ME / MS start streaming; each scan then comes as a frame (echo,
//!   status `99`, time stamp, data lines of up to 64 characters):
//!   [`ScanStreamDecoder`]. QT stops streaming and turns the laser off.
//!
//! The status codes are named by [`Status::describe`].

mod stream;

pub use stream::{DecoderStats, ScanFrame, ScanStreamDecoder, StreamEvent, encode_frame};

/// Most steps a scan command can ask for (ARES of the models here is 1024
/// or 1440; one revolution and one step).
pub const MAX_STEPS: usize = 1441;
/// Most data characters on one line of scan data.
pub const DATA_LINE_CHARS: usize = 64;
/// The TCP port of the Ethernet models.
pub const DEFAULT_TCP_PORT: u16 = 10940;

/// The check character of `bytes`: their sum's lower 6 bits plus 0x30.
pub fn checksum(bytes: &[u8]) -> u8 {
    (bytes.iter().fold(0u32, |sum, &b| sum + u32::from(b)) & 0x3F) as u8 + 0x30
}

/// Writes the lower `6 * out.len()` bits of `value`, 6 bits a character.
pub fn encode_value(value: u32, out: &mut [u8]) {
    let n = out.len();
    for (i, c) in out.iter_mut().enumerate() {
        let shift = 6 * (n - 1 - i);
        *c = ((value >> shift) & 0x3F) as u8 + 0x30;
    }
}

/// Reads a number written 6 bits a character; `None` if a character is
/// outside `0x30..=0x6F`.
pub fn decode_value(chars: &[u8]) -> Option<u32> {
    chars.iter().try_fold(0u32, |value, &c| {
        (0x30..=0x6F)
            .contains(&c)
            .then(|| (value << 6) | u32::from(c - 0x30))
    })
}

/// How many characters one distance takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// Two characters, 0 to 4095 mm (MS).
    Two,
    /// Three characters, 0 to 262143 mm (MD, ME).
    Three,
}

impl Encoding {
    /// Characters per value.
    pub const fn chars(self) -> usize {
        match self {
            Encoding::Two => 2,
            Encoding::Three => 3,
        }
    }

    /// The largest value it holds.
    pub const fn max_value(self) -> u32 {
        (1 << (6 * self.chars())) - 1
    }
}

/// The streaming scan commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanCommand {
    /// Distances, three characters each.
    Md,
    /// Distances and intensities, three characters each.
    Me,
    /// Distances, two characters each.
    Ms,
}

impl ScanCommand {
    /// The command's two letters.
    pub const fn letters(self) -> &'static [u8; 2] {
        match self {
            ScanCommand::Md => b"MD",
            ScanCommand::Me => b"ME",
            ScanCommand::Ms => b"MS",
        }
    }

    /// The command named by `letters`.
    pub fn from_letters(letters: &[u8]) -> Option<Self> {
        match letters {
            b"MD" => Some(ScanCommand::Md),
            b"ME" => Some(ScanCommand::Me),
            b"MS" => Some(ScanCommand::Ms),
            _ => None,
        }
    }

    /// The encoding of its values.
    pub const fn encoding(self) -> Encoding {
        match self {
            ScanCommand::Ms => Encoding::Two,
            ScanCommand::Md | ScanCommand::Me => Encoding::Three,
        }
    }

    /// Values per step (ME sends an intensity after each distance).
    pub const fn values_per_step(self) -> usize {
        match self {
            ScanCommand::Me => 2,
            ScanCommand::Md | ScanCommand::Ms => 1,
        }
    }
}

/// The parameters of a scan command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanRequest {
    /// Which command.
    pub command: ScanCommand,
    /// First step, 0 to 9999.
    pub start_step: u16,
    /// Last step, 0 to 9999.
    pub end_step: u16,
    /// Adjacent steps merged into one value (their nearest), 1 to 99.
    pub cluster: u8,
    /// Scans skipped between two sent, 0 to 9.
    pub interval: u8,
    /// Scans to send, 1 to 99; 0 streams until QT.
    pub scans: u8,
}

impl ScanRequest {
    /// Values (steps after clustering) in each frame.
    pub fn steps(&self) -> usize {
        let span = usize::from(self.end_step.saturating_sub(self.start_step)) + 1;
        span.div_ceil(usize::from(self.cluster.max(1)))
    }

    /// Bytes of one frame of this scan: echo, status, time stamp, data
    /// lines with their check characters and line feeds, empty line.
    pub fn frame_bytes(&self) -> usize {
        let chars = self.steps() * self.command.values_per_step() * self.command.encoding().chars();
        16 + 4 + 6 + chars + 2 * chars.div_ceil(DATA_LINE_CHARS) + 1
    }

    /// The 15 characters after which the sensor's echo may carry a string.
    pub fn encode(&self) -> [u8; 15] {
        let mut out = [0u8; 15];
        out[..2].copy_from_slice(self.command.letters());
        write_decimal(&mut out[2..6], u32::from(self.start_step));
        write_decimal(&mut out[6..10], u32::from(self.end_step));
        write_decimal(&mut out[10..12], u32::from(self.cluster));
        write_decimal(&mut out[12..13], u32::from(self.interval));
        write_decimal(&mut out[13..15], u32::from(self.scans));
        out
    }

    /// Reads the 15 characters of a scan command line (or its echo);
    /// `None` when they are not one.
    pub fn parse(line: &[u8]) -> Option<Self> {
        let line = line.get(..15)?;
        let command = ScanCommand::from_letters(&line[..2])?;
        let number = |r: std::ops::Range<usize>| read_decimal(&line[r]);
        Some(Self {
            command,
            start_step: u16::try_from(number(2..6)?).ok()?,
            end_step: u16::try_from(number(6..10)?).ok()?,
            cluster: u8::try_from(number(10..12)?).ok()?,
            interval: u8::try_from(number(12..13)?).ok()?,
            scans: u8::try_from(number(13..15)?).ok()?,
        })
    }
}

fn write_decimal(out: &mut [u8], mut value: u32) {
    for c in out.iter_mut().rev() {
        *c = b'0' + (value % 10) as u8;
        value /= 10;
    }
}

fn read_decimal(chars: &[u8]) -> Option<u32> {
    chars.iter().try_fold(0u32, |v, &c| {
        c.is_ascii_digit().then(|| v * 10 + u32::from(c - b'0'))
    })
}

/// A command to the sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Switch a URG-04LX in SCIP 1.1 mode to SCIP 2.0 (the others ignore it).
    Scip20,
    /// Version: vendor, product, firmware, protocol, serial number.
    Vv,
    /// Parameters: model, range limits, steps.
    Pp,
    /// State: laser, motor, mode, status.
    Ii,
    /// Laser on.
    Bm,
    /// Stop streaming, laser off.
    Qt,
    /// Start streaming scans.
    Scan(ScanRequest),
}

impl Command {
    /// The command line, with its line feed, in `out`.
    pub fn encode(self, out: &mut [u8; 16]) -> &[u8] {
        let text: &[u8] = match self {
            Command::Scip20 => b"SCIP2.0",
            Command::Vv => b"VV",
            Command::Pp => b"PP",
            Command::Ii => b"II",
            Command::Bm => b"BM",
            Command::Qt => b"QT",
            Command::Scan(request) => {
                out[..15].copy_from_slice(&request.encode());
                out[15] = b'\n';
                return &out[..];
            }
        };
        out[..text.len()].copy_from_slice(text);
        out[text.len()] = b'\n';
        &out[..=text.len()]
    }

    /// The command a line (without its line feed) names, if any.
    pub fn parse(line: &[u8]) -> Option<Self> {
        match line {
            b"SCIP2.0" => Some(Command::Scip20),
            b"VV" => Some(Command::Vv),
            b"PP" => Some(Command::Pp),
            b"II" => Some(Command::Ii),
            b"BM" => Some(Command::Bm),
            b"QT" => Some(Command::Qt),
            _ => ScanRequest::parse(line).map(Command::Scan),
        }
    }
}

/// A status: the two characters after a command's echo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status(pub [u8; 2]);

impl Status {
    /// `00`: the command was received without error.
    pub const OK: Status = Status(*b"00");
    /// `99`: a frame of scan data follows.
    pub const SCAN_DATA: Status = Status(*b"99");
    /// `02` of BM: the laser was already on.
    pub const LASER_ALREADY_ON: Status = Status(*b"02");

    /// The two characters as text.
    pub fn code(&self) -> &str {
        std::str::from_utf8(&self.0).unwrap_or("??")
    }

    /// What the status means for `command` (its two letters), as the
    /// specification's tables of the scan and laser commands give it.
    pub fn describe(&self, command: &[u8]) -> &'static str {
        let number = read_decimal(&self.0);
        let scan = ScanCommand::from_letters(command.get(..2).unwrap_or(b"")).is_some();
        match (command.get(..2).unwrap_or(b""), number) {
            (_, Some(0)) => "command received without error",
            (_, Some(99)) => "scan data follows",
            (_, Some(98)) => "resumed after confirming normal laser operation",
            (_, Some(21..=49)) => "processing stopped to verify an error",
            (_, Some(50..=97)) => "hardware trouble (laser or motor malfunction)",
            (b"BM", Some(1)) => "unable to control the laser: laser malfunction",
            (b"BM", Some(2)) => "the laser is already on",
            _ if scan => match number {
                Some(1) => "starting step has a non-numeric value",
                Some(2) => "end step has a non-numeric value",
                Some(3) => "cluster count has a non-numeric value",
                Some(4) => "end step is out of range",
                Some(5) => "end step is smaller than the starting step",
                Some(6) => "scan interval has a non-numeric value",
                Some(7) => "number of scans has a non-numeric value",
                _ => "an error status the specification does not list for this command",
            },
            _ => "an error status the specification does not list for this command",
        }
    }

    /// Whether the sensor goes on (00, 99; 02 of BM).
    pub fn is_ok(&self, command: &[u8]) -> bool {
        *self == Status::OK
            || *self == Status::SCAN_DATA
            || (command.starts_with(b"BM") && *self == Status::LASER_ALREADY_ON)
    }
}

/// Why a reply could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// A line's check character is wrong.
    #[error("checksum error in the line {line:?}")]
    Checksum {
        /// The line, as text.
        line: String,
    },
    /// A line is not `LABEL:value;c`.
    #[error("malformed line {0:?}")]
    Malformed(String),
    /// A label the reply must have is missing or unreadable.
    #[error("the reply has no readable {0}")]
    Missing(&'static str),
}

/// The `LABEL:value` lines of a VV, PP or II reply, checked.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InfoBlock {
    /// `(label, value)` in order.
    pub entries: Vec<(String, String)>,
}

impl InfoBlock {
    /// Reads the data lines (after the status line, without the empty line
    /// that ends them), each without its line feed.
    pub fn parse<'a>(lines: impl IntoIterator<Item = &'a [u8]>) -> Result<Self, ReplyError> {
        let mut entries = Vec::new();
        for line in lines {
            let text = || String::from_utf8_lossy(line).into_owned();
            let [body @ .., b';', check] = line else {
                return Err(ReplyError::Malformed(text()));
            };
            if checksum(body) != *check {
                return Err(ReplyError::Checksum { line: text() });
            }
            let body = String::from_utf8_lossy(body);
            let (label, value) = body
                .split_once(':')
                .ok_or_else(|| ReplyError::Malformed(text()))?;
            entries.push((label.to_string(), value.to_string()));
        }
        Ok(Self { entries })
    }

    /// The value of `label`.
    pub fn get(&self, label: &str) -> Option<&str> {
        self.entries
            .iter()
            .find(|(l, _)| l == label)
            .map(|(_, v)| v.as_str())
    }

    /// The value of `label` as a number.
    pub fn number(&self, label: &'static str) -> Result<u32, ReplyError> {
        self.get(label)
            .and_then(|v| v.trim().parse().ok())
            .ok_or(ReplyError::Missing(label))
    }

    /// Writes `label:value;c` lines with their line feeds into `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        for (label, value) in &self.entries {
            let start = out.len();
            out.extend_from_slice(label.as_bytes());
            out.push(b':');
            out.extend_from_slice(value.as_bytes());
            let check = checksum(&out[start..]);
            out.push(b';');
            out.push(check);
            out.push(b'\n');
        }
    }
}

/// What PP says of the sensor.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Parameters {
    /// MODL.
    pub model: String,
    /// DMIN: shortest distance measured, mm.
    pub range_min_mm: u32,
    /// DMAX: longest distance measured, mm.
    pub range_max_mm: u32,
    /// ARES: steps in a whole revolution.
    pub steps_per_revolution: u32,
    /// AMIN: first step measured.
    pub first_step: u32,
    /// AMAX: last step measured.
    pub last_step: u32,
    /// AFRT: the step straight ahead.
    pub front_step: u32,
    /// SCAN: motor speed, revolutions per minute.
    pub motor_rpm: u32,
}

impl Parameters {
    /// Reads PP's block.
    pub fn from_block(block: &InfoBlock) -> Result<Self, ReplyError> {
        let parameters = Self {
            model: block
                .get("MODL")
                .ok_or(ReplyError::Missing("MODL"))?
                .to_string(),
            range_min_mm: block.number("DMIN")?,
            range_max_mm: block.number("DMAX")?,
            steps_per_revolution: block.number("ARES")?,
            first_step: block.number("AMIN")?,
            last_step: block.number("AMAX")?,
            front_step: block.number("AFRT")?,
            motor_rpm: block.number("SCAN")?,
        };
        if parameters.steps_per_revolution == 0 {
            return Err(ReplyError::Missing("ARES (above 0)"));
        }
        if parameters.motor_rpm == 0 {
            return Err(ReplyError::Missing("SCAN (above 0)"));
        }
        if parameters.last_step < parameters.first_step
            || parameters.last_step - parameters.first_step + 1 > MAX_STEPS as u32
            || parameters.last_step > 9999
        {
            return Err(ReplyError::Missing("AMIN <= AMAX within 1441 steps"));
        }
        Ok(parameters)
    }

    /// PP's block.
    pub fn to_block(&self) -> InfoBlock {
        let entry = |l: &str, v: String| (l.to_string(), v);
        InfoBlock {
            entries: vec![
                entry("MODL", self.model.clone()),
                entry("DMIN", self.range_min_mm.to_string()),
                entry("DMAX", self.range_max_mm.to_string()),
                entry("ARES", self.steps_per_revolution.to_string()),
                entry("AMIN", self.first_step.to_string()),
                entry("AMAX", self.last_step.to_string()),
                entry("AFRT", self.front_step.to_string()),
                entry("SCAN", self.motor_rpm.to_string()),
            ],
        }
    }

    /// Angle between steps, rad.
    pub fn step_rad(&self) -> f64 {
        std::f64::consts::TAU / f64::from(self.steps_per_revolution)
    }

    /// Angle of `step`, rad, counter-clockwise from the front.
    pub fn step_angle_rad(&self, step: u32) -> f64 {
        (f64::from(step) - f64::from(self.front_step)) * self.step_rad()
    }

    /// One revolution of the motor, ns.
    pub fn revolution_ns(&self) -> u64 {
        60_000_000_000 / u64::from(self.motor_rpm.max(1))
    }

    /// The scan of every step, streamed.
    pub fn full_scan(&self, command: ScanCommand) -> ScanRequest {
        ScanRequest {
            command,
            start_step: self.first_step as u16,
            end_step: self.last_step as u16,
            cluster: 1,
            interval: 0,
            scans: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_check_character_is_the_sum_of_the_lower_six_bits_plus_0x30() {
        // '0' + '0' = 0x60, lower 6 bits 0x20, + 0x30 = 'P'.
        assert_eq!(checksum(b"00"), b'P');
        // '9' + '9' = 0x72, lower 6 bits 0x32, + 0x30 = 'b'.
        assert_eq!(checksum(b"99"), b'b');
    }

    #[test]
    fn values_round_trip_in_two_three_and_four_characters() {
        for (value, n) in [(4095u32, 2usize), (1234, 2), (262_143, 3), (5600, 3)] {
            let mut out = vec![0u8; n];
            encode_value(value, &mut out);
            assert!(out.iter().all(|c| (0x30..=0x6F).contains(c)));
            assert_eq!(decode_value(&out), Some(value));
        }
        let mut stamp = [0u8; 4];
        encode_value(16_777_215, &mut stamp);
        assert_eq!(decode_value(&stamp), Some(16_777_215));
        assert_eq!(decode_value(b"0\n"), None);
    }

    #[test]
    fn a_scan_command_round_trips_through_its_fifteen_characters() {
        let request = ScanRequest {
            command: ScanCommand::Me,
            start_step: 0,
            end_step: 1080,
            cluster: 1,
            interval: 0,
            scans: 0,
        };
        assert_eq!(&request.encode(), b"ME0000108001000");
        assert_eq!(ScanRequest::parse(b"ME0000108001000"), Some(request));
        assert_eq!(request.steps(), 1081);
        let mut frame = Vec::new();
        encode_frame(&request, 0, &[1000; 1081], &[7; 1081], &mut frame);
        assert_eq!(request.frame_bytes(), frame.len());
        let mut out = [0u8; 16];
        assert_eq!(Command::Qt.encode(&mut out), b"QT\n");
        assert_eq!(ScanRequest::parse(b"MD00001080010x0"), None);
    }

    #[test]
    fn an_info_block_checks_each_line_and_reads_the_parameters() {
        // A UST-10LX: 1440 steps at 2400 rpm, step 540 ahead.
        let parameters = crate::emulator::hokuyo::HokuyoProfile::ust_10lx().parameters;
        let mut bytes = Vec::new();
        parameters.to_block().encode(&mut bytes);
        let lines: Vec<&[u8]> = bytes
            .split(|&b| b == b'\n')
            .filter(|l| !l.is_empty())
            .collect();
        let block = InfoBlock::parse(lines.iter().copied()).unwrap();
        assert_eq!(Parameters::from_block(&block).unwrap(), parameters);
        assert_eq!(parameters.revolution_ns(), 25_000_000);
        assert!((parameters.step_angle_rad(0) + 0.75 * std::f64::consts::PI).abs() < 1e-12);

        let mut bad = lines[0].to_vec();
        bad[6] ^= 1;
        let err = InfoBlock::parse([bad.as_slice()]).unwrap_err();
        assert!(matches!(err, ReplyError::Checksum { .. }), "{err}");
    }

    #[test]
    fn statuses_are_named_for_their_command() {
        assert_eq!(Status(*b"04").describe(b"MD"), "end step is out of range");
        assert_eq!(Status(*b"02").describe(b"BM"), "the laser is already on");
        assert!(Status(*b"02").is_ok(b"BM"));
        assert!(!Status(*b"02").is_ok(b"MD"));
        assert!(Status(*b"55").describe(b"ME").contains("hardware"));
    }
}

//! The scan data of the RPLIDAR protocol: the standard scan's 5-byte
//! nodes and the three capsule formats of the express scan command
//! (legacy, dense and ultra), decoded from a byte stream that may carry
//! garbage or lose bytes. The layouts are those of "RPLIDAR Interface
//! Protocol and Application Notes" (sections "SCAN", "EXPRESS_SCAN" and
//! their response packet formats), and, for the dense and ultra capsules
//! the document leaves out of its A1/A2 edition, the public rplidar_sdk's
//! packet declarations and capsule decoding.
//!
//! Standard node (data type 0x81): byte 0 is `quality << 2 | !S << 1 | S`
//! (S marks the first sample of a new 360-degree scan), byte 1 is
//! `angle_q6[6:0] << 1 | C` with the check bit C = 1, byte 2 is
//! `angle_q6[14:7]`, bytes 3-4 the distance in quarter millimetres
//! (little-endian). The angle is in 1/64 degree, clockwise from the
//! sensor's front. A node whose check bits are wrong, or whose angle is
//! 360 degrees or more, is not a node: the decoder counts it and moves on
//! by one byte until the nodes line up again.
//!
//! Every capsule starts alike: byte 0 is `0xA << 4 | checksum[3:0]`, byte
//! 1 `0x5 << 4 | checksum[7:4]` (the checksum is the XOR of every byte
//! after these two), bytes 2-3 the start angle in 1/64 degree with S (the
//! sensor started over) in bit 15. The samples of capsule `i` are spread
//! evenly from its start angle `w_i` to the next capsule's, `w_i+1`, so a
//! capsule is decoded when the next one arrives. Then, by format:
//!
//! - Legacy express capsule (data type 0x82, 84 bytes): 16 cabins of 5
//!   bytes: two distances (`u16`, millimetres in bits 15:2, the upper bits
//!   of the compensation angle in bits 1:0) and one byte of the lower bits
//!   of both compensation angles. A compensation angle is a 6-bit two's
//!   complement value in 1/8 degree. Sample `k` (0-31) lies at
//!   `w_i + diff(w_i, w_i+1) * k / 32 - d_k`.
//! - Dense capsule (data type 0x85, 84 bytes): 40 distances of `u16`
//!   millimetres; sample `k` (0-39) lies at `w_i + diff * k / 40`.
//! - Ultra capsule (data type 0x84, 132 bytes): 32 cabins of a `u32`
//!   holding three samples: a 12-bit major distance in a variable-bit
//!   scale (bits 11:0), and two 10-bit signed predictions (bits 21:12 and
//!   31:22). The scale is exact below 512 mm, then in steps of 2 mm up to
//!   2047, 4 mm up to 4095, 8 mm up to 16383 and 16 mm beyond (up to
//!   28656 mm); [`decode_ultra_major`]. The first sample is the major
//!   distance; the second is the major plus the first prediction shifted
//!   by the major's scale level, the third the next cabin's major (for
//!   the last cabin, the next capsule's first) plus the second prediction
//!   shifted by that major's level. A prediction of 511 or -512 is no
//!   return. Sample `k` (0-95) lies at `w_i + diff * k / 96` less the
//!   optics' offset at its distance, [`ultra_angle_offset_deg`].
//!
//! A capsule with a wrong checksum or an impossible start angle is counted
//! and dropped with the capsule before it (whose angles it would have
//! ended), and the decoder resynchronises on the sync nibbles, one byte at
//! a time. A capsule whose successor starts more than half as far again on
//! as the capsule before it did is dropped too (counted as a gap): a whole
//! capsule went missing between them, and its samples would be spread
//! over the missing one's angles.
//!
//! Nothing here allocates: the decoder holds the capsule waiting for its
//! successor and a partial one.

/// Length of a standard-scan node, bytes.
pub const NODE_LEN: usize = 5;
/// Length of a legacy express capsule, bytes.
pub const CAPSULE_LEN: usize = 84;
/// Samples in one legacy express capsule.
pub const CAPSULE_SAMPLES: usize = 32;
/// Length of a dense capsule, bytes.
pub const DENSE_CAPSULE_LEN: usize = 84;
/// Samples in one dense capsule.
pub const DENSE_CAPSULE_SAMPLES: usize = 40;
/// Length of an ultra capsule, bytes.
pub const ULTRA_CAPSULE_LEN: usize = 132;
/// Cabins (of three samples each) in one ultra capsule.
pub const ULTRA_CAPSULE_CABINS: usize = 32;
/// Samples in one ultra capsule.
pub const ULTRA_CAPSULE_SAMPLES: usize = 3 * ULTRA_CAPSULE_CABINS;
/// The longest unit of any format, bytes.
pub const MAX_UNIT_LEN: usize = ULTRA_CAPSULE_LEN;
/// Longest distance an ultra capsule's major field holds, mm.
pub const ULTRA_MAX_MM: u32 = 16384 + (767 << 4);

/// Which scan data the stream carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanFormat {
    /// Data type 0x81: one 5-byte node per sample.
    Standard,
    /// Data type 0x82: 84-byte capsules of 32 samples.
    Express,
    /// Data type 0x85: 84-byte capsules of 40 samples.
    Dense,
    /// Data type 0x84: 132-byte capsules of 96 samples.
    Ultra,
}

impl ScanFormat {
    /// The format of a scan answered with `data_type`, if decoded here.
    pub const fn from_data_type(data_type: u8) -> Option<Self> {
        match data_type {
            0x81 => Some(ScanFormat::Standard),
            0x82 => Some(ScanFormat::Express),
            0x85 => Some(ScanFormat::Dense),
            0x84 => Some(ScanFormat::Ultra),
            _ => None,
        }
    }

    /// The response data type of this format.
    pub const fn data_type(self) -> u8 {
        match self {
            ScanFormat::Standard => 0x81,
            ScanFormat::Express => 0x82,
            ScanFormat::Dense => 0x85,
            ScanFormat::Ultra => 0x84,
        }
    }

    /// Bytes of the unit that carries one or more samples.
    pub const fn unit_len(self) -> usize {
        match self {
            ScanFormat::Standard => NODE_LEN,
            ScanFormat::Express => CAPSULE_LEN,
            ScanFormat::Dense => DENSE_CAPSULE_LEN,
            ScanFormat::Ultra => ULTRA_CAPSULE_LEN,
        }
    }

    /// Samples per unit.
    pub const fn unit_samples(self) -> usize {
        match self {
            ScanFormat::Standard => 1,
            ScanFormat::Express => CAPSULE_SAMPLES,
            ScanFormat::Dense => DENSE_CAPSULE_SAMPLES,
            ScanFormat::Ultra => ULTRA_CAPSULE_SAMPLES,
        }
    }

    /// Whether the units are capsules (decoded one capsule late).
    pub const fn is_capsule(self) -> bool {
        !matches!(self, ScanFormat::Standard)
    }

    /// The format's name in lower case ("standard", "express", "dense",
    /// "ultra").
    pub const fn name(self) -> &'static str {
        match self {
            ScanFormat::Standard => "standard",
            ScanFormat::Express => "express",
            ScanFormat::Dense => "dense",
            ScanFormat::Ultra => "ultra",
        }
    }
}

/// One measurement as the sensor reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Direction, degrees clockwise from the sensor's front: in [0, 360)
    /// for the standard nodes and dense capsules; for the legacy express
    /// and ultra capsules, whose directions are the head's angle less a
    /// correction, the head's angle in [0, 360) less the correction,
    /// unwrapped (within 8 degrees outside [0, 360)). A sample measured
    /// just after the head passed the front, whose direction lies just
    /// before it, so stays in the sweep it was measured in, and the angles
    /// wrap once a revolution, where the head does.
    pub angle_deg: f32,
    /// Distance, mm; 0 means no return.
    pub distance_mm: f32,
    /// Signal quality (standard scan: 0-63; capsules: 0 for no return,
    /// else 63).
    pub quality: u8,
    /// The sensor marked this sample as the first of a new scan.
    pub start: bool,
}

/// What the decoder has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Samples decoded.
    pub samples: u64,
    /// Units rejected: capsules with a wrong checksum, nodes with wrong
    /// check bits or an impossible angle.
    pub checksum_errors: u64,
    /// Bytes skipped while looking for the next unit.
    pub skipped_bytes: u64,
    /// Capsules dropped because the next valid one starts too far on (a
    /// whole capsule lost between them without a trace in the bytes):
    /// their samples would be spread over the missing one's angles.
    pub gaps: u64,
}

/// Turns the scan byte stream into samples.
#[derive(Debug, Clone)]
pub struct ScanDecoder {
    format: ScanFormat,
    buf: [u8; MAX_UNIT_LEN],
    len: usize,
    /// The last valid capsule, waiting for its successor's start angle.
    previous: Option<[u8; MAX_UNIT_LEN]>,
    /// The angle between samples of the last capsule emitted, degrees.
    last_step_deg: Option<f32>,
    stats: DecoderStats,
}

impl ScanDecoder {
    /// A decoder of `format`.
    pub fn new(format: ScanFormat) -> Self {
        Self {
            format,
            buf: [0; MAX_UNIT_LEN],
            len: 0,
            previous: None,
            last_step_deg: None,
            stats: DecoderStats::default(),
        }
    }

    /// The format decoded.
    pub fn format(&self) -> ScanFormat {
        self.format
    }

    /// Counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Forgets any partial unit (after a reconnect).
    pub fn reset(&mut self) {
        self.len = 0;
        self.previous = None;
        self.last_step_deg = None;
    }

    /// Decodes `bytes`, calling `emit` for every sample completed.
    pub fn push(&mut self, bytes: &[u8], mut emit: impl FnMut(Sample)) {
        let unit = self.format.unit_len();
        let capsules = self.format.is_capsule();
        for &byte in bytes {
            self.buf[self.len] = byte;
            self.len += 1;
            // Capsules announce themselves in their first two bytes: drop
            // what cannot start one before waiting for a whole capsule.
            if capsules {
                self.drop_until_sync();
            }
            while self.len == unit {
                if self.decode_unit(&mut emit) {
                    self.len = 0;
                } else {
                    self.stats.checksum_errors += 1;
                    self.skip(1);
                    if capsules {
                        self.drop_until_sync();
                    }
                }
            }
        }
    }

    fn drop_until_sync(&mut self) {
        while self.len > 0 && !self.sync_nibbles_hold() {
            self.skip(1);
        }
    }

    fn sync_nibbles_hold(&self) -> bool {
        let first = self.buf[0] >> 4 == 0xA;
        first && (self.len < 2 || self.buf[1] >> 4 == 0x5)
    }

    /// Drops the first `n` buffered bytes.
    fn skip(&mut self, n: usize) {
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
        self.stats.skipped_bytes += n as u64;
    }

    /// Decodes the full unit in the buffer; false if it is not valid.
    fn decode_unit(&mut self, emit: &mut impl FnMut(Sample)) -> bool {
        if self.format == ScanFormat::Standard {
            let b = &self.buf;
            let start = b[0] & 1 == 1;
            let not_start = b[0] & 2 == 2;
            let check = b[1] & 1 == 1;
            let angle_q6 = (u16::from(b[1]) >> 1) | (u16::from(b[2]) << 7);
            if start == not_start || !check || angle_q6 >= 360 * 64 {
                return false;
            }
            let distance_q2 = u16::from_le_bytes([b[3], b[4]]);
            self.stats.samples += 1;
            emit(Sample {
                angle_deg: f32::from(angle_q6) / 64.0,
                distance_mm: f32::from(distance_q2) / 4.0,
                quality: b[0] >> 2,
                start,
            });
            return true;
        }
        let unit = self.format.unit_len();
        let b = &self.buf[..unit];
        let checksum = (b[0] & 0x0F) | (b[1] << 4);
        let sum = b[2..].iter().fold(0, |s, x| s ^ x);
        let (start, start_q6) = capsule_start(b);
        if sum != checksum || start_q6 >= 360 * 64 {
            self.previous = None;
            return false;
        }
        // A set S flag is the sensor starting over: the capsule before it
        // belongs to no continuous sweep.
        if let Some(previous) = self.previous.take()
            && !start
        {
            let current = self.buf;
            self.emit_capsule(&previous, &current, emit);
        }
        self.previous = Some(self.buf);
        true
    }

    /// Emits the samples of `capsule`, whose angles end at `next`'s start.
    fn emit_capsule(
        &mut self,
        capsule: &[u8; MAX_UNIT_LEN],
        next: &[u8; MAX_UNIT_LEN],
        emit: &mut impl FnMut(Sample),
    ) {
        let from = f32::from(capsule_start(capsule).1) / 64.0;
        let to = f32::from(capsule_start(next).1) / 64.0;
        let diff = if to >= from {
            to - from
        } else {
            360.0 + to - from
        };
        let samples = self.format.unit_samples();
        let step = diff / samples as f32;
        // The head turns at a steady rate: a capsule spanning half as much
        // again as the last one ends at a capsule that is not its
        // successor.
        if self.last_step_deg.is_some_and(|last| step > 1.5 * last) {
            self.stats.gaps += 1;
            return;
        }
        self.last_step_deg = Some(step);
        let mut sample = |stats: &mut DecoderStats, k: usize, distance_mm: f32, offset_deg: f32| {
            // The angle the head was at, in [0, 360); the correction is
            // applied after the wrap, so that the revolution turns over
            // where the head passed the front (see `Sample::angle_deg`).
            let raw = (from + step * k as f32).rem_euclid(360.0);
            // rem_euclid of a value just below 0 can round to 360.
            let raw = if raw >= 360.0 { 0.0 } else { raw };
            stats.samples += 1;
            emit(Sample {
                angle_deg: raw - offset_deg,
                distance_mm,
                quality: if distance_mm > 0.0 { 63 } else { 0 },
                start: false,
            });
        };
        match self.format {
            ScanFormat::Standard => {}
            ScanFormat::Express => {
                for cabin in 0..CAPSULE_SAMPLES / 2 {
                    let c = &capsule[4 + 5 * cabin..4 + 5 * cabin + 5];
                    let d1 = u16::from_le_bytes([c[0], c[1]]);
                    let d2 = u16::from_le_bytes([c[2], c[3]]);
                    let o1 = ((d1 & 3) << 4) as u8 | (c[4] & 0x0F);
                    let o2 = ((d2 & 3) << 4) as u8 | (c[4] >> 4);
                    for (j, (d, o)) in [(d1, o1), (d2, o2)].into_iter().enumerate() {
                        let offset = f32::from(six_bit_signed(o)) / 8.0;
                        sample(&mut self.stats, 2 * cabin + j, f32::from(d >> 2), offset);
                    }
                }
            }
            ScanFormat::Dense => {
                for k in 0..DENSE_CAPSULE_SAMPLES {
                    let d = u16::from_le_bytes([capsule[4 + 2 * k], capsule[5 + 2 * k]]);
                    sample(&mut self.stats, k, f32::from(d), 0.0);
                }
            }
            ScanFormat::Ultra => {
                for cabin in 0..ULTRA_CAPSULE_CABINS {
                    let word = ultra_cabin(capsule, cabin);
                    let next_word = if cabin + 1 < ULTRA_CAPSULE_CABINS {
                        ultra_cabin(capsule, cabin + 1)
                    } else {
                        ultra_cabin(next, 0)
                    };
                    for (j, d) in decode_ultra_cabin(word, next_word).into_iter().enumerate() {
                        let d = d as f32;
                        sample(&mut self.stats, 3 * cabin + j, d, ultra_angle_offset_deg(d));
                    }
                }
            }
        }
    }
}

/// The S flag and start angle (1/64 degree) of a capsule.
fn capsule_start(capsule: &[u8]) -> (bool, u16) {
    let word = u16::from_le_bytes([capsule[2], capsule[3]]);
    (word & 0x8000 != 0, word & 0x7FFF)
}

fn ultra_cabin(capsule: &[u8], cabin: usize) -> u32 {
    let at = 4 + 4 * cabin;
    u32::from_le_bytes([
        capsule[at],
        capsule[at + 1],
        capsule[at + 2],
        capsule[at + 3],
    ])
}

/// The 10-bit prediction values that mean "no return".
const PREDICTION_NONE: [i32; 2] = [511, -512];

/// The three distances (mm, 0: no return) of an ultra cabin `word`, given
/// the word of the cabin after it.
fn decode_ultra_cabin(word: u32, next_word: u32) -> [u32; 3] {
    let (major, level) = decode_ultra_major(word & 0xFFF);
    let (next_major, next_level) = decode_ultra_major(next_word & 0xFFF);
    // Sign-extend the two 10-bit fields.
    let predict1 = ((word << 10) as i32) >> 22;
    let predict2 = (word as i32) >> 22;
    // With no first return the first prediction builds on the next one.
    let (base1, level1) = if major == 0 && next_major != 0 {
        (next_major, next_level)
    } else {
        (major, level)
    };
    let predicted = |base: u32, predict: i32, level: u32| -> u32 {
        if PREDICTION_NONE.contains(&predict) {
            0
        } else {
            (base as i32 + (predict << level)).max(0) as u32
        }
    };
    [
        major,
        predicted(base1, predict1, level1),
        predicted(next_major, predict2, next_level),
    ]
}

/// The variable-bit scale of the ultra capsule's major field: the
/// distance in mm of a 12-bit `scaled` value and its scale level (the
/// distance step is `1 << level` mm).
pub fn decode_ultra_major(scaled: u32) -> (u32, u32) {
    let scaled = scaled & 0xFFF;
    // (first scaled value of the band, first distance, level)
    const BANDS: [(u32, u32, u32); 5] = [
        (3328, 16384, 4),
        (1792, 4096, 3),
        (1280, 2048, 2),
        (512, 512, 1),
        (0, 0, 0),
    ];
    for (scaled_from, mm_from, level) in BANDS {
        if scaled >= scaled_from {
            return (mm_from + ((scaled - scaled_from) << level), level);
        }
    }
    (0, 0)
}

/// The 12-bit scaled value whose distance is nearest `mm` (clamped to
/// [`ULTRA_MAX_MM`]).
pub fn encode_ultra_major(mm: u32) -> u32 {
    let mm = mm.min(ULTRA_MAX_MM);
    let (scaled_from, mm_from, level) = match mm {
        16384.. => (3328, 16384, 4),
        4096.. => (1792, 4096, 3),
        2048.. => (1280, 2048, 2),
        512.. => (512, 512, 1),
        _ => (0, 0, 0),
    };
    let low = scaled_from + ((mm - mm_from) >> level);
    let high = (low + 1).min(0xFFF);
    let error = |s: u32| decode_ultra_major(s).0.abs_diff(mm);
    if error(high) < error(low) { high } else { low }
}

/// The ultra capsule's angle offset, degrees, of a sample at
/// `distance_mm`: the angle the sensor reports less the offset is the
/// sample's direction. A function of the triangulation optics: 7.5
/// degrees below 50 mm, else 8 degrees less a term that shrinks with the
/// distance (as the rplidar_sdk's ultra capsule decoding computes it).
pub fn ultra_angle_offset_deg(distance_mm: f32) -> f32 {
    let q16 = 65536.0f64;
    let distance_q2 = (distance_mm * 4.0) as i64;
    let offset_rad = if distance_q2 >= 50 * 4 {
        let k2 = 98361 / distance_q2;
        8.0f64.to_radians() - ((k2 << 6) as f64 + (k2 * k2 * k2 / 98304) as f64) / q16
    } else {
        7.5f64.to_radians()
    };
    offset_rad.to_degrees() as f32
}

fn six_bit_signed(v: u8) -> i8 {
    let v = v & 0x3F;
    if v >= 32 { v as i8 - 64 } else { v as i8 }
}

/// Encodes one standard-scan node (the emulator's side): `angle_deg`
/// clockwise in [0, 360), `distance_mm` (0 for no return), `quality` 0-63.
pub fn encode_node(angle_deg: f32, distance_mm: f32, quality: u8, start: bool) -> [u8; NODE_LEN] {
    let angle_q6 = angle_q6(angle_deg);
    let distance_q2 = (distance_mm * 4.0).round().clamp(0.0, f32::from(u16::MAX)) as u16;
    let s = u8::from(start);
    let d = distance_q2.to_le_bytes();
    [
        (quality.min(63) << 2) | ((1 - s) << 1) | s,
        (((angle_q6 & 0x7F) as u8) << 1) | 1,
        (angle_q6 >> 7) as u8,
        d[0],
        d[1],
    ]
}

fn angle_q6(angle_deg: f32) -> u16 {
    ((angle_deg.rem_euclid(360.0) * 64.0).round() as u16) % (360 * 64)
}

/// Writes the start word and the checksum nibbles of the capsule `out`.
fn seal_capsule(out: &mut [u8], start_angle_deg: f32, start: bool) {
    let word = angle_q6(start_angle_deg) | (u16::from(start) << 15);
    out[2..4].copy_from_slice(&word.to_le_bytes());
    let sum = out[2..].iter().fold(0, |s, x| s ^ x);
    out[0] = 0xA0 | (sum & 0x0F);
    out[1] = 0x50 | (sum >> 4);
}

/// Encodes one express capsule (the emulator's side) starting at
/// `start_angle_deg` with 32 distances in mm (0 for no return, at most
/// 16383) and no compensation angles.
pub fn encode_capsule(
    start_angle_deg: f32,
    start: bool,
    distances_mm: &[u16; CAPSULE_SAMPLES],
) -> [u8; CAPSULE_LEN] {
    let mut out = [0; CAPSULE_LEN];
    for cabin in 0..CAPSULE_SAMPLES / 2 {
        let d1 = distances_mm[2 * cabin].min(0x3FFF) << 2;
        let d2 = distances_mm[2 * cabin + 1].min(0x3FFF) << 2;
        let at = 4 + 5 * cabin;
        out[at..at + 2].copy_from_slice(&d1.to_le_bytes());
        out[at + 2..at + 4].copy_from_slice(&d2.to_le_bytes());
        out[at + 4] = 0;
    }
    seal_capsule(&mut out, start_angle_deg, start);
    out
}

/// Encodes one dense capsule (the emulator's side) starting at
/// `start_angle_deg` with 40 distances in mm (0 for no return).
pub fn encode_dense_capsule(
    start_angle_deg: f32,
    start: bool,
    distances_mm: &[u16; DENSE_CAPSULE_SAMPLES],
) -> [u8; DENSE_CAPSULE_LEN] {
    let mut out = [0; DENSE_CAPSULE_LEN];
    for (k, d) in distances_mm.iter().enumerate() {
        out[4 + 2 * k..6 + 2 * k].copy_from_slice(&d.to_le_bytes());
    }
    seal_capsule(&mut out, start_angle_deg, start);
    out
}

/// Encodes one ultra capsule (the emulator's side) starting at
/// `start_angle_deg` with 96 distances in mm (0 for no return) and the
/// first distance of the capsule after it (`next_mm`), which the last
/// cabin's third sample is predicted from. A distance the scale or a
/// prediction cannot hold within its step goes out as no return, as the
/// format has no other way to say it.
pub fn encode_ultra_capsule(
    start_angle_deg: f32,
    start: bool,
    distances_mm: &[u16; ULTRA_CAPSULE_SAMPLES],
    next_mm: u16,
) -> [u8; ULTRA_CAPSULE_LEN] {
    let mut out = [0; ULTRA_CAPSULE_LEN];
    let major_of = |cabin: usize| -> u32 {
        let mm = if cabin < ULTRA_CAPSULE_CABINS {
            distances_mm[3 * cabin]
        } else {
            next_mm
        };
        encode_ultra_major(u32::from(mm))
    };
    for cabin in 0..ULTRA_CAPSULE_CABINS {
        let major = major_of(cabin);
        let next_major = major_of(cabin + 1);
        let (major_mm, level) = decode_ultra_major(major);
        let (next_mm_scaled, next_level) = decode_ultra_major(next_major);
        let (base1, level1) = if major_mm == 0 && next_mm_scaled != 0 {
            (next_mm_scaled, next_level)
        } else {
            (major_mm, level)
        };
        let predict = |mm: u16, base: u32, level: u32| -> u32 {
            let none = 511u32;
            if mm == 0 {
                return none;
            }
            let step = 1i64 << level;
            let delta = i64::from(mm) - i64::from(base);
            let p = (delta + delta.signum() * step / 2) / step;
            let decoded = i64::from(base) + (p << level);
            if !(-511..=510).contains(&p) || decoded <= 0 || (decoded - i64::from(mm)).abs() > step
            {
                none
            } else {
                (p as i32 as u32) & 0x3FF
            }
        };
        let p1 = predict(distances_mm[3 * cabin + 1], base1, level1);
        let p2 = predict(distances_mm[3 * cabin + 2], next_mm_scaled, next_level);
        let word = (major & 0xFFF) | (p1 << 12) | (p2 << 22);
        let at = 4 + 4 * cabin;
        out[at..at + 4].copy_from_slice(&word.to_le_bytes());
    }
    seal_capsule(&mut out, start_angle_deg, start);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(format: ScanFormat, bytes: &[u8]) -> (Vec<Sample>, DecoderStats) {
        let mut decoder = ScanDecoder::new(format);
        let mut samples = Vec::new();
        decoder.push(bytes, |s| samples.push(s));
        (samples, decoder.stats())
    }

    #[test]
    fn standard_nodes_decode_to_their_angle_distance_and_start_flag() {
        let mut bytes = Vec::new();
        bytes.extend(encode_node(0.0, 1234.5, 47, true));
        bytes.extend(encode_node(359.5, 0.0, 0, false));
        let (samples, stats) = decode(ScanFormat::Standard, &bytes);
        assert_eq!(samples.len(), 2);
        assert!(samples[0].start && !samples[1].start);
        assert_eq!(samples[0].distance_mm, 1234.5);
        assert_eq!(samples[0].quality, 47);
        assert_eq!(samples[1].angle_deg, 359.5);
        assert_eq!(stats.checksum_errors, 0);
    }

    #[test]
    fn standard_nodes_line_up_again_after_a_dropped_byte() {
        let mut bytes = Vec::new();
        for k in 0..40 {
            bytes.extend(encode_node(k as f32 * 9.0, 1000.0 + k as f32, 40, k == 0));
        }
        bytes.remove(5 * 10 + 2);
        let (samples, stats) = decode(ScanFormat::Standard, &bytes);
        assert!(stats.checksum_errors > 0);
        // The nodes after the damaged one come out intact.
        let tail: Vec<f32> = samples
            .iter()
            .rev()
            .take(20)
            .map(|s| s.distance_mm)
            .collect();
        let expected: Vec<f32> = (20..40).rev().map(|k| 1000.0 + k as f32).collect();
        assert_eq!(tail, expected);
    }

    #[test]
    fn express_capsules_decode_one_capsule_late_with_interpolated_angles() {
        let distances: [u16; CAPSULE_SAMPLES] = std::array::from_fn(|k| 500 + k as u16);
        let mut bytes = Vec::new();
        bytes.extend(encode_capsule(10.0, false, &distances));
        bytes.extend(encode_capsule(42.0, false, &distances));
        let (samples, stats) = decode(ScanFormat::Express, &bytes);
        assert_eq!(
            samples.len(),
            CAPSULE_SAMPLES,
            "the second waits for a third"
        );
        assert_eq!(samples[0].angle_deg, 10.0);
        assert_eq!(samples[16].angle_deg, 26.0);
        assert_eq!(samples[31].distance_mm, 531.0);
        assert_eq!(stats.checksum_errors, 0);
    }

    #[test]
    fn a_corrupted_capsule_is_counted_and_the_stream_resynchronises() {
        let distances = [800; CAPSULE_SAMPLES];
        let mut bytes = vec![0x00, 0xA3, 0x11];
        for k in 0..6 {
            bytes.extend(encode_capsule(k as f32 * 32.0, false, &distances));
        }
        bytes[3 + CAPSULE_LEN + 20] ^= 0x40;
        let (samples, stats) = decode(ScanFormat::Express, &bytes);
        assert_eq!(stats.checksum_errors, 1);
        // Capsules 0 and 1 are lost (1 is corrupt, 0 has no successor it
        // can trust); 2-4 decode against their successors.
        assert_eq!(samples.len(), 3 * CAPSULE_SAMPLES);
        assert!(samples.iter().all(|s| s.distance_mm == 800.0));
    }

    fn dense_stream(capsules: usize, mm: impl Fn(usize) -> u16) -> Vec<u8> {
        let mut bytes = Vec::new();
        for c in 0..capsules {
            let distances: [u16; DENSE_CAPSULE_SAMPLES] =
                std::array::from_fn(|k| mm(c * DENSE_CAPSULE_SAMPLES + k));
            bytes.extend(encode_dense_capsule(c as f32 * 40.0, false, &distances));
        }
        bytes
    }

    #[test]
    fn dense_capsules_decode_to_their_distances_at_evenly_spread_angles() {
        let bytes = dense_stream(3, |k| 1000 + k as u16);
        let (samples, stats) = decode(ScanFormat::Dense, &bytes);
        assert_eq!(samples.len(), 2 * DENSE_CAPSULE_SAMPLES, "the last waits");
        for (k, s) in samples.iter().enumerate() {
            assert_eq!(s.distance_mm, 1000.0 + k as f32);
            assert!((s.angle_deg - k as f32).abs() < 1e-3, "{k}: {s:?}");
        }
        assert_eq!(stats.checksum_errors, 0);
    }

    #[test]
    fn dense_capsules_resynchronise_after_garbage_and_a_dropped_byte() {
        let mut bytes = vec![0xA5, 0x00, 0x5A, 0xA7];
        bytes.extend(dense_stream(8, |_| 2500));
        bytes.remove(4 + 2 * DENSE_CAPSULE_LEN + 30);
        let (samples, stats) = decode(ScanFormat::Dense, &bytes);
        assert!(stats.checksum_errors >= 1, "{stats:?}");
        assert!(stats.skipped_bytes > 0);
        // Capsules 1 and 2 are lost (2 is damaged, 1 ends at it); 3-6
        // decode against their successors, intact.
        assert_eq!(samples.len(), 5 * DENSE_CAPSULE_SAMPLES);
        assert!(samples.iter().all(|s| s.distance_mm == 2500.0));
    }

    #[test]
    fn the_ultra_scale_is_exact_in_its_steps_and_nearest_between_them() {
        for mm in [
            0u32, 1, 511, 512, 514, 2046, 2048, 4092, 4096, 16376, 16384, 28656,
        ] {
            let (back, _) = decode_ultra_major(encode_ultra_major(mm));
            assert_eq!(back, mm, "{mm}");
        }
        for mm in 0..ULTRA_MAX_MM {
            let (back, level) = decode_ultra_major(encode_ultra_major(mm));
            assert!(back.abs_diff(mm) <= (1 << level) / 2, "{mm} -> {back}");
        }
        assert_eq!(decode_ultra_major(0xFFF).0, ULTRA_MAX_MM);
    }

    fn ultra_stream(capsules: usize, mm: impl Fn(usize) -> u16) -> Vec<u8> {
        let mut bytes = Vec::new();
        for c in 0..capsules {
            let distances: [u16; ULTRA_CAPSULE_SAMPLES] =
                std::array::from_fn(|k| mm(c * ULTRA_CAPSULE_SAMPLES + k));
            let next = mm((c + 1) * ULTRA_CAPSULE_SAMPLES);
            bytes.extend(encode_ultra_capsule(
                c as f32 * 96.0,
                false,
                &distances,
                next,
            ));
        }
        bytes
    }

    #[test]
    fn ultra_capsules_decode_within_the_scale_step_with_the_optics_offset() {
        // A wall sloping away, a gap of no returns, and a jump too far
        // for a prediction.
        let mm = |k: usize| match k % 96 {
            40..=44 => 0,
            60 => 9000,
            j => 800 + 25 * j as u16 + (k / 96) as u16,
        };
        let bytes = ultra_stream(3, mm);
        let (samples, stats) = decode(ScanFormat::Ultra, &bytes);
        assert_eq!(stats.checksum_errors, 0);
        assert_eq!(samples.len(), 2 * ULTRA_CAPSULE_SAMPLES);
        for (k, s) in samples.iter().enumerate() {
            let want = f32::from(mm(k));
            if s.distance_mm == 0.0 {
                // Only the gap and what no prediction could reach: the
                // neighbours of the far sample, and the last of each
                // capsule, predicted from the next capsule's first (the
                // wall starts over there).
                assert!(want == 0.0 || matches!(k % 96, 59 | 61 | 95), "{k}: {s:?}");
                continue;
            }
            let step = if want < 2048.0 { 2.0 } else { 8.0 };
            assert!(
                (s.distance_mm - want).abs() <= step,
                "{k}: {s:?} want {want}"
            );
            let raw = k as f32;
            // Unwrapped: the first samples' directions lie before 0.
            let expected = raw - ultra_angle_offset_deg(s.distance_mm);
            assert!((s.angle_deg - expected).abs() < 1e-2, "{k}: {s:?}");
        }
    }

    #[test]
    fn a_corrupted_ultra_capsule_is_counted_and_the_rest_decode() {
        let mut bytes = ultra_stream(6, |_| 3000);
        bytes[ULTRA_CAPSULE_LEN + 50] ^= 0x08;
        let (samples, stats) = decode(ScanFormat::Ultra, &bytes);
        assert_eq!(stats.checksum_errors, 1);
        assert_eq!(samples.len(), 3 * ULTRA_CAPSULE_SAMPLES);
        assert!(samples.iter().all(|s| s.distance_mm == 3000.0));
    }

    #[test]
    fn the_ultra_angle_offset_grows_towards_eight_degrees_with_distance() {
        assert_eq!(ultra_angle_offset_deg(0.0), 7.5);
        let near = ultra_angle_offset_deg(300.0);
        let far = ultra_angle_offset_deg(10_000.0);
        assert!(near < far && far < 8.0 && near > 0.0, "{near} {far}");
    }

    #[test]
    fn a_capsule_whose_successor_was_lost_whole_is_dropped_not_stretched() {
        let mut bytes = dense_stream(6, |_| 1500);
        // Capsule 3 (starting at 120 degrees) vanishes without a trace.
        bytes.drain(3 * DENSE_CAPSULE_LEN..4 * DENSE_CAPSULE_LEN);
        let (samples, stats) = decode(ScanFormat::Dense, &bytes);
        assert_eq!((stats.gaps, stats.checksum_errors), (1, 0));
        // Capsules 0, 1 and 4 decode; 2 would have spread over 80 degrees.
        assert_eq!(samples.len(), 3 * DENSE_CAPSULE_SAMPLES);
        let angles: Vec<f32> = samples.iter().map(|s| s.angle_deg).collect();
        assert!(
            angles.iter().all(|a| *a < 80.0 || *a >= 160.0),
            "{angles:?}"
        );
    }

    #[test]
    fn ultra_angles_turn_over_once_a_revolution_however_the_offsets_vary_at_the_front() {
        use crate::grid::RevolutionGrid;
        // Near and far samples alternating: their offsets differ by
        // several degrees, most of all where the head passes the front.
        let mm = |k: usize| if k.is_multiple_of(2) { 300 } else { 6000 };
        let bytes = ultra_stream(16, mm);
        let (samples, _) = decode(ScanFormat::Ultra, &bytes);
        let mut grid = RevolutionGrid::new(360);
        let revolutions = samples
            .iter()
            .filter(|s| grid.push(s.angle_deg, s.distance_mm, s.start))
            .count();
        // 15 capsules decoded, 96 degrees each: the head passed the front
        // three times, the first time with no whole revolution before.
        assert_eq!(revolutions, 2);
        assert!(
            samples
                .iter()
                .all(|s| s.angle_deg > -8.0 && s.angle_deg < 360.0)
        );
        // Not split where the offsets cross the front: all 360 samples.
        let (_, count) = grid.take_finished().expect("a whole revolution");
        assert_eq!(count, 360);
    }
}

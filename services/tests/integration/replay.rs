//! Tests of the replay readers: the recorded logs in `DODGER_DATA_DIR` against the figures the
//! data README gives (each skipped when the data is absent), and bad input built here.

use std::collections::HashMap;
use std::f64::consts::PI;
use std::io::{BufReader, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use crate::support::bags::{
    BagWriter, LASER_SCAN_MD5, ODOMETRY_MD5, laser_scan_message, odometry_message, small_bag,
};
use crate::support::data_file;
use flate2::Compression;
use flate2::read::MultiGzDecoder;
use flate2::write::GzEncoder;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use services::replay::{
    Location, OdometryRecord, Recording, RecordingFormat, RecordingSummary, ReplayError,
    ReplayEvent, ReplayOptions, ScanRecord,
};

const INTEL: &str = "intel-corrected.log.gz";
const FREIBURG: &str = "freiburg-079-corrected.log.gz";
const DEMO_BAG: &str = "demo_stationary_simple_environment.bag";
const GENERAL_TRACKING: &str = "general_tracking_moving_1.bag.zip";
const PERSON_FOLLOWING: &str = "person_following_outdoor_1.bag.zip";

/// Fails unless `error` is a truncation found at a line of a log.
fn assert_truncated_at_a_line(error: &Option<ReplayError>) {
    assert!(
        matches!(
            error,
            Some(ReplayError::Truncated {
                at: Location::Line(_),
                ..
            })
        ),
        "{error:?}"
    );
}

/// A recording read to its end without error.
struct Loaded {
    summary: RecordingSummary,
    events: Vec<ReplayEvent>,
}

impl Loaded {
    fn scans(&self) -> Vec<&ScanRecord> {
        scans(&self.events)
    }

    fn odometry(&self) -> Vec<&OdometryRecord> {
        odometry(&self.events)
    }
}

/// The recorded file `name`, read once per test binary; `None` when the data is absent.
fn recorded(name: &'static str) -> Option<&'static Loaded> {
    static CACHE: OnceLock<Mutex<HashMap<&'static str, &'static Loaded>>> = OnceLock::new();
    let path = data_file(name)?;
    let mut cache = CACHE
        .get_or_init(Default::default)
        .lock()
        .expect("no test panicked while loading");
    let loaded = cache.entry(name).or_insert_with(|| {
        let recording = Recording::open(&path).expect("the recorded file opens");
        let summary = recording.summary().clone();
        let events = recording
            .collect::<Result<Vec<_>, _>>()
            .expect("the recorded file reads to its end");
        Box::leak(Box::new(Loaded { summary, events }))
    });
    Some(*loaded)
}

/// Every event, then the error that ended the stream early, if any.
fn drain(recording: Recording) -> (Vec<ReplayEvent>, Option<ReplayError>) {
    let mut events = Vec::new();
    for item in recording {
        match item {
            Ok(event) => events.push(event),
            Err(error) => return (events, Some(error)),
        }
    }
    (events, None)
}

fn scans(events: &[ReplayEvent]) -> Vec<&ScanRecord> {
    events
        .iter()
        .filter_map(|event| match event {
            ReplayEvent::Scan(scan) => Some(scan),
            ReplayEvent::Odometry(_) => None,
        })
        .collect()
}

fn odometry(events: &[ReplayEvent]) -> Vec<&OdometryRecord> {
    events
        .iter()
        .filter_map(|event| match event {
            ReplayEvent::Odometry(odometry) => Some(odometry),
            ReplayEvent::Scan(_) => None,
        })
        .collect()
}

/// Equality that holds for NaN readings too.
fn same<T: std::fmt::Debug>(a: &T, b: &T) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn is_non_decreasing(events: &[ReplayEvent]) -> bool {
    events
        .windows(2)
        .all(|pair| pair[0].time_ns() <= pair[1].time_ns())
}

fn count_ranges(scans: &[&ScanRecord], keep: impl Fn(&ScanRecord, f32) -> bool) -> usize {
    scans
        .iter()
        .map(|scan| {
            scan.ranges_m
                .iter()
                .filter(|&&range| keep(scan, range))
                .count()
        })
        .sum()
}

fn path_length_m(samples: &[&OdometryRecord]) -> f64 {
    samples
        .windows(2)
        .map(|pair| (pair[1].x_m - pair[0].x_m).hypot(pair[1].y_m - pair[0].y_m))
        .sum()
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn from_bag(bytes: &[u8]) -> Result<Recording, ReplayError> {
    Recording::from_bag_bytes(Path::new("test.bag"), bytes, &ReplayOptions::default())
}

fn from_log(text: &str) -> Result<Recording, ReplayError> {
    Recording::from_carmen_log(Path::new("test.log"), text.as_bytes())
}

/// A FLASER line with `beams` ranges of 1 m, the pose `(x, y, theta)` and time `time_s`.
fn flaser(beams: usize, x_m: f64, y_m: f64, theta: f64, time_s: f64) -> String {
    let ranges = vec!["1.0"; beams].join(" ");
    format!(
        "FLASER {beams} {ranges} {x_m} {y_m} {theta} {x_m} {y_m} {theta} {time_s} pippo {time_s}\n"
    )
}

/// A log of `lines` FLASER lines of 3 beams, 0.1 s apart, moving 0.01 m along x per line.
fn straight_log(lines: usize) -> String {
    (0..lines)
        .map(|line| flaser(3, 0.01 * line as f64, 0.0, 0.0, 1.0 + 0.1 * line as f64))
        .collect()
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut encoder = GzEncoder::new(Vec::new(), Compression::default());
    encoder
        .write_all(bytes)
        .expect("writing to memory cannot fail");
    encoder.finish().expect("writing to memory cannot fail")
}

/// Writes `bytes` to `name` in a fresh temporary directory (kept alive by the returned guard).
fn temp_file(name: &str, bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).expect("a writable temporary file");
    (dir, path)
}

fn zip_of(members: &[(&str, &[u8])]) -> Vec<u8> {
    let mut writer = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in members {
        writer.start_file(*name, options).expect("a zip member");
        writer
            .write_all(bytes)
            .expect("writing to memory cannot fail");
    }
    writer.finish().expect("a finished zip").into_inner()
}

// ---------------------------------------------------------------------------------------------
// The recorded logs, against the data README's figures.

#[test]
fn every_recording_yields_events_in_non_decreasing_time() {
    for name in [
        INTEL,
        FREIBURG,
        DEMO_BAG,
        GENERAL_TRACKING,
        PERSON_FOLLOWING,
    ] {
        let Some(loaded) = recorded(name) else {
            continue;
        };
        assert!(is_non_decreasing(&loaded.events), "{name}");
        assert!(loaded.summary.complete, "{name}");
    }
}

#[test]
fn intel_log_holds_910_scans_of_180_beams_each_with_its_pose() {
    let Some(intel) = recorded(INTEL) else { return };
    let summary = &intel.summary;
    assert_eq!(summary.format, RecordingFormat::GzipCarmenLog);
    assert_eq!(summary.scans, 910);
    assert_eq!((summary.beam_count_min, summary.beam_count_max), (180, 180));
    assert_eq!(summary.odometry_samples, 910);
    assert_eq!(summary.skipped_lines, 0);
    let first_s = intel.scans()[0].time_ns as f64 * 1e-9;
    assert!((first_s - 32.907).abs() < 1e-3, "{first_s}");
    assert!(
        (summary.duration_s - 2650.9).abs() < 0.05,
        "{}",
        summary.duration_s
    );
}

#[test]
fn intel_log_raises_its_four_backward_scan_times_and_keeps_file_order() {
    let Some(intel) = recorded(INTEL) else { return };
    assert_eq!(intel.summary.time_fixes, 4);
    // FLASER at 2125.63 s is followed in the file by one stamped 2124.77 s, which is raised;
    // the poses stay in file order (the heading keeps turning left: 0.885 then 1.427 rad).
    let at_2125_63: Vec<f64> = intel
        .odometry()
        .iter()
        .filter(|sample| sample.time_ns == 2_125_630_000_000)
        .map(|sample| sample.yaw_rad)
        .collect();
    assert_eq!(at_2125_63.len(), 2);
    assert!((at_2125_63[0] - 0.885049).abs() < 1e-6);
    assert!((at_2125_63[1] - 1.427).abs() < 1e-6);
}

#[test]
fn intel_no_return_code_becomes_infinity_and_real_returns_stay() {
    let Some(intel) = recorded(INTEL) else { return };
    let scans = intel.scans();
    assert_eq!(
        count_ranges(&scans, |_, range| range == f32::INFINITY),
        4_172
    );
    let finite: Vec<f32> = scans
        .iter()
        .flat_map(|scan| {
            scan.ranges_m
                .iter()
                .copied()
                .filter(|range| range.is_finite())
        })
        .collect();
    let shortest = finite.iter().copied().fold(f32::INFINITY, f32::min);
    let longest = finite.iter().copied().fold(0.0, f32::max);
    assert!((shortest - 0.23).abs() < 1e-4 && (longest - 25.38).abs() < 1e-4);
    assert_eq!(scans[0].range_max_m, 80.0);
}

#[test]
fn carmen_beams_spread_evenly_over_exactly_180_degrees() {
    let Some(intel) = recorded(INTEL) else { return };
    let scan = intel.scans()[0];
    let last_beam_rad = scan.angle_min_rad + 179.0 * scan.angle_increment_rad;
    assert!((f64::from(scan.angle_min_rad) + PI / 2.0).abs() < 1e-6);
    assert!((f64::from(last_beam_rad) - PI / 2.0).abs() < 1e-5);
}

#[test]
fn intel_scan_poses_trace_the_499_m_trajectory() {
    let Some(intel) = recorded(INTEL) else { return };
    let samples = intel.odometry();
    let length_m = path_length_m(&samples);
    assert!((length_m - 499.5).abs() < 0.5, "{length_m}");
    let min_x = samples.iter().map(|s| s.x_m).fold(f64::INFINITY, f64::min);
    let max_y = samples
        .iter()
        .map(|s| s.y_m)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((min_x + 9.2).abs() < 0.05 && (max_y - 3.9).abs() < 0.05);
}

#[test]
fn freiburg_log_holds_4791_scans_of_360_beams_in_strict_time_order() {
    let Some(freiburg) = recorded(FREIBURG) else {
        return;
    };
    let summary = &freiburg.summary;
    assert_eq!(summary.scans, 4_791);
    assert_eq!((summary.beam_count_min, summary.beam_count_max), (360, 360));
    assert_eq!(summary.time_fixes, 0);
    let scans = freiburg.scans();
    let first_s = scans[0].time_ns as f64 * 1e-9;
    let last_s = scans[scans.len() - 1].time_ns as f64 * 1e-9;
    assert!((first_s - 0.228).abs() < 1e-3 && (last_s - 1061.5).abs() < 1e-3);
    assert!((f64::from(scans[0].scan_period_s) - 0.235).abs() < 1e-3);
}

#[test]
fn freiburg_params_give_the_laser_offset_and_the_no_return_threshold() {
    let Some(freiburg) = recorded(FREIBURG) else {
        return;
    };
    let scans = freiburg.scans();
    assert_eq!(scans[0].mounting.x_m, -0.04);
    assert_eq!(scans[0].range_max_m, 80.99);
    assert_eq!(
        count_ranges(&scans, |_, range| range == f32::INFINITY),
        36_004
    );
}

#[test]
fn demo_bag_holds_1265_scans_of_512_beams_at_10_hz_and_no_odometry() {
    let Some(demo) = recorded(DEMO_BAG) else {
        return;
    };
    let summary = &demo.summary;
    assert_eq!(summary.format, RecordingFormat::RosBag);
    assert_eq!((summary.scans, summary.odometry_samples), (1_265, 0));
    assert_eq!((summary.beam_count_min, summary.beam_count_max), (512, 512));
    assert_eq!(summary.scan_topic.as_deref(), Some("/scan"));
    assert!((summary.duration_s - 125.989).abs() < 1e-3);
    let rate_hz = (summary.scans - 1) as f64 / summary.duration_s;
    assert!((rate_hz - 10.03).abs() < 0.005, "{rate_hz}");
    let scan = demo.scans()[0];
    // The README gives -1.570796 rad, which is -pi/2 to f32 precision.
    assert!((scan.angle_min_rad + std::f32::consts::FRAC_PI_2).abs() < 1e-6);
    assert!((scan.angle_increment_rad - 0.00613592).abs() < 1e-8);
    assert_eq!(
        (scan.range_min_m, scan.range_max_m, scan.scan_period_s),
        (0.02, 5.6, 0.1)
    );
    assert_eq!(scan.mounting, Default::default());
}

#[test]
fn demo_bag_keeps_inf_and_nan_readings_as_recorded() {
    let Some(demo) = recorded(DEMO_BAG) else {
        return;
    };
    let scans = demo.scans();
    assert_eq!(
        count_ranges(&scans, |_, range| range == f32::INFINITY),
        426_298
    );
    assert_eq!(count_ranges(&scans, |_, range| range.is_nan()), 4_413);
    let valid = |scan: &ScanRecord, range: f32| {
        range.is_finite() && (scan.range_min_m..=scan.range_max_m).contains(&range)
    };
    assert_eq!(count_ranges(&scans, valid), 216_969);
}

#[test]
fn demo_bag_stamps_are_about_11_ms_after_the_record_times() {
    let Some(demo) = recorded(DEMO_BAG) else {
        return;
    };
    let offsets_s = demo
        .scans()
        .iter()
        .map(|scan| (scan.time_ns as f64 - scan.record_time_ns as f64) * 1e-9)
        .collect();
    let offset_s = median(offsets_s);
    assert!((offset_s - 0.011).abs() < 0.002, "{offset_s}");
}

#[test]
fn general_tracking_bag_holds_873_scans_of_768_beams_and_11561_odometry_samples() {
    let Some(tracking) = recorded(GENERAL_TRACKING) else {
        return;
    };
    let summary = &tracking.summary;
    assert_eq!(summary.format, RecordingFormat::ZippedRosBag);
    assert_eq!((summary.scans, summary.odometry_samples), (873, 11_561));
    assert_eq!((summary.beam_count_min, summary.beam_count_max), (768, 768));
    assert_eq!(summary.odometry_topic.as_deref(), Some("/odom"));
    let scan = tracking.scans()[0];
    assert!((scan.angle_min_rad + 2.356194).abs() < 1e-6);
    assert_eq!((scan.range_min_m, scan.range_max_m), (0.03, 11.0));
    assert!((scan.scan_period_s - 0.13333).abs() < 1e-5);
}

#[test]
fn general_tracking_laser_mounting_is_read_from_tf() {
    let Some(tracking) = recorded(GENERAL_TRACKING) else {
        return;
    };
    let mounting = tracking.scans()[0].mounting;
    assert!((mounting.x_m - 0.850).abs() < 1e-3 && (mounting.y_m - 0.235).abs() < 1e-3);
    assert!((f64::from(mounting.yaw_rad).to_degrees() - 42.1).abs() < 0.05);
}

#[test]
fn general_tracking_keeps_inf_nan_and_zero_readings_as_recorded() {
    let Some(tracking) = recorded(GENERAL_TRACKING) else {
        return;
    };
    let scans = tracking.scans();
    assert_eq!(
        count_ranges(&scans, |_, range| range == f32::INFINITY),
        267_584
    );
    assert_eq!(count_ranges(&scans, |_, range| range.is_nan()), 40_048);
    assert_eq!(count_ranges(&scans, |_, range| range == 0.0), 31_428);
}

#[test]
fn general_tracking_odometry_travels_110_m_at_up_to_1_16_m_s() {
    let Some(tracking) = recorded(GENERAL_TRACKING) else {
        return;
    };
    let samples = tracking.odometry();
    let length_m = path_length_m(&samples);
    assert!((length_m - 109.66).abs() < 0.05, "{length_m}");
    let peak_v = samples.iter().map(|s| s.v_m_s.abs()).fold(0.0, f64::max);
    let peak_omega = samples
        .iter()
        .map(|s| s.omega_rad_s.abs())
        .fold(0.0, f64::max);
    assert!((peak_v - 1.16).abs() < 0.005 && (peak_omega - 0.85).abs() < 0.005);
    let span_s = (samples[samples.len() - 1].time_ns - samples[0].time_ns) as f64 * 1e-9;
    assert!((span_s - 116.23).abs() < 0.005, "{span_s}");
}

#[test]
fn person_following_bag_holds_7170_scans_of_245_beams_stamped_130_s_after_recording() {
    let Some(following) = recorded(PERSON_FOLLOWING) else {
        return;
    };
    let summary = &following.summary;
    assert_eq!((summary.scans, summary.odometry_samples), (7_170, 0));
    assert_eq!((summary.beam_count_min, summary.beam_count_max), (245, 245));
    assert_eq!(summary.scan_topic.as_deref(), Some("/scan_base2"));
    let scans = following.scans();
    assert!((scans[0].angle_min_rad + 0.601320).abs() < 1e-6);
    for scan in scans {
        let offset_s = (scan.time_ns - scan.record_time_ns) as f64 * 1e-9;
        assert!((130.22..130.31).contains(&offset_s), "{offset_s}");
    }
}

#[test]
fn demo_bag_cut_inside_a_chunk_delivers_the_scans_before_the_cut_then_a_truncation() {
    let Some(path) = data_file(DEMO_BAG) else {
        return;
    };
    let Some(full) = recorded(DEMO_BAG) else {
        return;
    };
    let bytes = std::fs::read(path).unwrap();
    // 2,000,000 lies inside the third of the four chunks.
    let (_dir, cut) = temp_file("cut.bag", &bytes[..2_000_000]);
    let recording = Recording::open(&cut).unwrap();
    assert!(!recording.summary().complete);
    let (events, error) = drain(recording);
    let delivered = scans(&events);
    assert!(
        delivered.len() > 900 && delivered.len() < 1_265,
        "{}",
        delivered.len()
    );
    assert!(
        delivered
            .iter()
            .zip(full.scans())
            .all(|(cut, whole)| same(cut, &whole))
    );
    let Some(ReplayError::Truncated {
        at: Location::Byte(offset),
        ..
    }) = error
    else {
        panic!("{error:?}");
    };
    assert!(offset > 1_587_756 && offset < 2_000_000, "{offset}");
}

#[test]
fn demo_bag_cut_before_any_scan_or_inside_its_index_says_it_is_truncated() {
    let Some(path) = data_file(DEMO_BAG) else {
        return;
    };
    let bytes = std::fs::read(path).unwrap();
    // Inside the magic line, the bag header, the first chunk's header, the first scan.
    for cut in [5, 100, 4_130, 6_000] {
        let (_dir, file) = temp_file("cut.bag", &bytes[..cut]);
        let error = Recording::open(&file).unwrap_err();
        assert!(
            matches!(error, ReplayError::Truncated { .. }),
            "{cut}: {error}"
        );
    }
    // Inside the index section: every scan, then the truncation.
    let (_dir, file) = temp_file("cut.bag", &bytes[..2_743_100]);
    let (events, error) = drain(Recording::open(&file).unwrap());
    assert_eq!(scans(&events).len(), 1_265);
    assert!(
        matches!(error, Some(ReplayError::Truncated { .. })),
        "{error:?}"
    );
}

#[test]
fn intel_log_cut_mid_stream_delivers_its_first_scans_then_a_truncation() {
    let Some(path) = data_file(INTEL) else { return };
    let bytes = std::fs::read(path).unwrap();
    let (_dir, cut) = temp_file("cut.log.gz", &bytes[..200_000]);
    let (events, error) = drain(Recording::open(&cut).unwrap());
    let delivered = scans(&events).len();
    assert!(delivered > 100 && delivered < 910, "{delivered}");
    assert_truncated_at_a_line(&error);
}

// ---------------------------------------------------------------------------------------------
// Bags built here.

#[test]
fn bag_scans_and_odometry_are_merged_by_their_header_stamps() {
    let (events, error) = drain(from_bag(&small_bag()).unwrap());
    assert!(error.is_none());
    assert!(is_non_decreasing(&events));
    let scan_times: Vec<u64> = scans(&events).iter().map(|scan| scan.time_ns).collect();
    assert_eq!(scan_times, [970_000_000, 1_070_000_000, 1_170_000_000]);
    assert_eq!(scans(&events)[0].record_time_ns, 1_000_000_000);
    assert_eq!(odometry(&events).len(), 7);
    assert!(matches!(events[1], ReplayEvent::Scan(_)));
}

#[test]
fn bag_laser_mounting_follows_tf_whatever_the_leading_slashes() {
    let recording = from_bag(&small_bag()).unwrap();
    let (events, _) = drain(recording);
    let mounting = scans(&events)[0].mounting;
    assert!((mounting.x_m - 0.5).abs() < 1e-6 && (mounting.y_m + 0.25).abs() < 1e-6);
    assert!((mounting.yaw_rad - 0.5).abs() < 1e-6);
}

#[test]
fn bag_without_tf_mounts_the_laser_at_the_base_origin() {
    let mut bag = BagWriter::new();
    bag.connection(0, "/scan", "sensor_msgs/LaserScan", LASER_SCAN_MD5)
        .message(0, 5, &laser_scan_message(5, "laser", &[1.0, 2.0]));
    let (events, _) = drain(from_bag(&bag.bytes()).unwrap());
    assert_eq!(scans(&events)[0].mounting, Default::default());
}

#[test]
fn bag_backward_stamp_is_raised_to_the_previous_one_and_counted() {
    let mut bag = BagWriter::new();
    bag.connection(0, "/scan", "sensor_msgs/LaserScan", LASER_SCAN_MD5);
    for (record_ns, stamp_ns) in [(10, 10), (20, 30), (30, 25), (40, 40)] {
        bag.message(0, record_ns, &laser_scan_message(stamp_ns, "laser", &[1.0]));
    }
    let recording = from_bag(&bag.bytes()).unwrap();
    assert_eq!(recording.summary().time_fixes, 1);
    let (events, _) = drain(recording);
    let times: Vec<u64> = events.iter().map(ReplayEvent::time_ns).collect();
    assert_eq!(times, [10, 30, 30, 40]);
}

#[test]
fn bag_topics_can_be_named_with_or_without_their_leading_slash() {
    let mut bag = BagWriter::new();
    bag.connection(0, "/front", "sensor_msgs/LaserScan", LASER_SCAN_MD5)
        .connection(1, "/rear", "sensor_msgs/LaserScan", LASER_SCAN_MD5)
        .message(0, 1, &laser_scan_message(1, "front", &[1.0]))
        .message(1, 2, &laser_scan_message(2, "rear", &[2.0, 2.0]));
    let bytes = bag.bytes();
    let first = from_bag(&bytes).unwrap();
    assert_eq!(first.summary().scan_topic.as_deref(), Some("/front"));
    let options = ReplayOptions {
        scan_topic: Some("rear".to_owned()),
        odometry_topic: None,
    };
    let rear = Recording::from_bag_bytes(Path::new("test.bag"), &bytes, &options).unwrap();
    assert_eq!(rear.summary().scan_topic.as_deref(), Some("/rear"));
    assert_eq!(rear.summary().beam_count_max, 2);
}

#[test]
fn asking_for_a_missing_topic_names_the_topics_the_bag_has() {
    let options = ReplayOptions {
        scan_topic: None,
        odometry_topic: Some("/wheel_odom".to_owned()),
    };
    let error =
        Recording::from_bag_bytes(Path::new("test.bag"), &small_bag(), &options).unwrap_err();
    let ReplayError::TopicNotFound {
        topic, available, ..
    } = &error
    else {
        panic!("{error}");
    };
    assert_eq!(topic, "/wheel_odom");
    assert!(
        available.contains("/odom (nav_msgs/Odometry)"),
        "{available}"
    );
}

#[test]
fn bag_without_scans_says_which_topics_it_has() {
    let mut bag = BagWriter::new();
    bag.connection(3, "/odom", "nav_msgs/Odometry", ODOMETRY_MD5)
        .message(3, 1, &odometry_message(1, 0.0, 0.0, 0.0, 0.0, 0.0));
    let error = from_bag(&bag.bytes()).unwrap_err();
    assert!(matches!(&error, ReplayError::NoScans { detail, .. } if detail.contains("/odom")));
}

#[test]
fn bag_cut_anywhere_delivers_a_prefix_of_each_stream_and_reports_the_cut() {
    let bytes = small_bag();
    let (whole, _) = drain(from_bag(&bytes).unwrap());
    for cut in 0..bytes.len() {
        let (events, error) = match from_bag(&bytes[..cut]) {
            Ok(recording) => drain(recording),
            Err(error) => (Vec::new(), Some(error)),
        };
        let error = error.unwrap_or_else(|| panic!("a cut at {cut} went unnoticed"));
        assert!(
            matches!(
                error,
                ReplayError::Truncated { .. } | ReplayError::Empty { .. }
            ),
            "{cut}: {error}"
        );
        assert!(
            scans(&events)
                .iter()
                .zip(scans(&whole))
                .all(|(cut, whole)| same(cut, &whole))
        );
        let odometry_prefix = odometry(&events).into_iter().zip(odometry(&whole));
        assert!(odometry_prefix.into_iter().all(|(cut, whole)| cut == whole));
    }
}

#[test]
fn corrupted_bag_header_is_reported_at_its_offset() {
    let mut bytes = small_bag();
    // The length of the header's first field, just after the magic line and header length.
    bytes[17..21].copy_from_slice(&u32::MAX.to_le_bytes());
    let error = from_bag(&bytes).unwrap_err();
    assert!(
        matches!(
            error,
            ReplayError::Corrupt {
                at: Location::Byte(17),
                ..
            }
        ),
        "{error}"
    );
}

#[test]
fn bag_of_another_version_is_an_unknown_format() {
    let mut bytes = small_bag();
    bytes[9..12].copy_from_slice(b"1.2");
    let error = from_bag(&bytes).unwrap_err();
    assert!(
        matches!(error, ReplayError::UnknownFormat { .. }),
        "{error}"
    );
}

#[test]
fn compressed_bag_chunk_is_reported_as_unsupported() {
    let mut bag = BagWriter::new();
    bag.connection(0, "/scan", "sensor_msgs/LaserScan", LASER_SCAN_MD5)
        .message(0, 1, &laser_scan_message(1, "laser", &[1.0]))
        .claim_compression("bz2");
    let error = from_bag(&bag.bytes()).unwrap_err();
    let ReplayError::UnsupportedCompression {
        compression,
        offset,
        ..
    } = &error
    else {
        panic!("{error}");
    };
    // The chunk follows the 13-byte magic line and the 141-byte bag header record.
    assert_eq!((compression.as_str(), *offset), ("bz2", 13 + 141));
}

#[test]
fn bag_message_that_does_not_decode_stops_reading_after_the_good_ones() {
    let good = laser_scan_message(1, "laser", &[1.0, 2.0]);
    let mut bad = laser_scan_message(2, "laser", &[1.0, 2.0]);
    // Cut into the last range (the intensities take the final 12 bytes).
    bad.truncate(bad.len() - 16);
    let mut bag = BagWriter::new();
    bag.connection(0, "/scan", "sensor_msgs/LaserScan", LASER_SCAN_MD5)
        .message(0, 1, &good)
        .message(0, 2, &bad);
    let (events, error) = drain(from_bag(&bag.bytes()).unwrap());
    assert_eq!(scans(&events).len(), 1);
    let Some(ReplayError::Corrupt { what, .. }) = &error else {
        panic!("{error:?}");
    };
    assert!(what.contains("`ranges`"), "{what}");
}

#[test]
fn bag_message_on_an_undeclared_connection_is_corrupt() {
    let mut bag = BagWriter::new();
    bag.message(9, 1, &laser_scan_message(1, "laser", &[1.0]));
    let error = from_bag(&bag.bytes()).unwrap_err();
    assert!(matches!(&error, ReplayError::Corrupt { what, .. } if what.contains("connection 9")));
}

#[test]
fn zipped_bag_reads_like_the_bag_it_holds() {
    let bag = small_bag();
    let (_dir, path) = temp_file("small.bag.zip", &zip_of(&[("small.bag", &bag)]));
    let zipped = Recording::open(&path).unwrap();
    assert_eq!(zipped.summary().format, RecordingFormat::ZippedRosBag);
    let (zipped_events, error) = drain(zipped);
    assert!(error.is_none());
    assert!(same(&zipped_events, &drain(from_bag(&bag).unwrap()).0));
}

#[test]
fn zip_without_exactly_one_bag_is_a_zip_error() {
    let bag = small_bag();
    for members in [
        vec![("notes.txt", &b"hello"[..])],
        vec![("a.bag", &bag), ("b.bag", &bag)],
    ] {
        let (_dir, path) = temp_file("x.bag.zip", &zip_of(&members));
        let error = Recording::open(&path).unwrap_err();
        assert!(matches!(error, ReplayError::Zip { .. }), "{error}");
    }
}

#[test]
fn truncated_zip_is_a_zip_error() {
    let zipped = zip_of(&[("small.bag", &small_bag())]);
    let (_dir, path) = temp_file("x.bag.zip", &zipped[..zipped.len() / 2]);
    let error = Recording::open(&path).unwrap_err();
    assert!(matches!(error, ReplayError::Zip { .. }), "{error}");
}

// ---------------------------------------------------------------------------------------------
// CARMEN logs built here.

#[test]
fn carmen_line_with_too_few_tokens_is_skipped_and_counted() {
    let mut log = straight_log(2);
    log.push_str("FLASER 3 1.0 1.0 0 0 0 0 0 0 9.0 pippo\n");
    log.push_str(&flaser(3, 0.0, 0.0, 0.0, 10.0));
    let recording = from_log(&log).unwrap();
    let summary = recording.summary();
    assert_eq!((summary.scans, summary.skipped_lines), (3, 1));
    let first = summary.first_skipped_line.as_deref().unwrap();
    assert!(
        first.starts_with("line 3: FLASER has 12 tokens; 3 beams need 14"),
        "{first}"
    );
}

#[test]
fn carmen_messages_it_does_not_use_and_comments_are_passed_over() {
    let log = format!(
        "# a comment\nPARAM robot_use_laser on nohost 0\nODOM 0 0 0 0 0 0 0.5 pippo 0.5\n\
         NEFF 9.6\nRLASER 0\n\n{}",
        flaser(2, 0.0, 0.0, 0.0, 1.0)
    );
    let summary = from_log(&log).unwrap().summary().clone();
    assert_eq!(
        (
            summary.scans,
            summary.odometry_samples,
            summary.skipped_lines
        ),
        (1, 1, 0)
    );
}

#[test]
fn carmen_backward_time_is_raised_and_counted_and_the_file_order_kept() {
    let log = [(0.0, 5.0), (1.0, 6.0), (2.0, 5.5), (3.0, 7.0)]
        .map(|(x, time_s)| flaser(2, x, 0.0, 0.0, time_s))
        .concat();
    let recording = from_log(&log).unwrap();
    assert_eq!(recording.summary().time_fixes, 1);
    let (events, _) = drain(recording);
    let samples: Vec<(f64, u64)> = odometry(&events)
        .iter()
        .map(|s| (s.x_m, s.time_ns))
        .collect();
    let expected = [(0.0, 5.0), (1.0, 6.0), (2.0, 6.0), (3.0, 7.0)]
        .map(|(x, time_s)| (x, (time_s * 1e9) as u64));
    assert_eq!(samples, expected);
}

#[test]
fn carmen_params_set_the_laser_offset_and_the_no_return_threshold() {
    let log = "PARAM robot_frontlaser_offset 0.25 nohost 0\n\
               PARAM robot_front_laser_max 30 1 host 1\n\
               FLASER 3 29.9 30.0 81.9 0 0 0 0 0 0 1.0 pippo 1.0\n";
    let (events, _) = drain(from_log(log).unwrap());
    let scan = scans(&events)[0].clone();
    assert_eq!(scan.mounting.x_m, 0.25);
    assert_eq!(scan.range_max_m, 30.0);
    assert_eq!(scan.ranges_m, [29.9, f32::INFINITY, f32::INFINITY]);
}

#[test]
fn carmen_speeds_are_finite_differences_of_the_scan_poses() {
    // 0.5 m forward along a heading of 90 degrees and a 0.2 rad turn in 0.5 s.
    let log = flaser(2, 1.0, 1.0, PI / 2.0 - 0.1, 1.0) + &flaser(2, 1.0, 1.5, PI / 2.0 + 0.1, 1.5);
    let (events, _) = drain(from_log(&log).unwrap());
    let samples = odometry(&events);
    assert_eq!((samples[0].v_m_s, samples[0].omega_rad_s), (0.0, 0.0));
    assert!((samples[1].v_m_s - 1.0).abs() < 1e-9 && (samples[1].omega_rad_s - 0.4).abs() < 1e-9);
}

#[test]
fn carmen_scan_period_is_the_median_scan_spacing() {
    let (events, _) = drain(from_log(&straight_log(5)).unwrap());
    assert!(
        scans(&events)
            .iter()
            .all(|scan| (scan.scan_period_s - 0.1).abs() < 1e-6)
    );
}

#[test]
fn garbage_text_log_holds_no_scans_and_says_why() {
    let error = from_log("hello world\nFLASER x\n").unwrap_err();
    let ReplayError::NoScans { detail, .. } = &error else {
        panic!("{error}");
    };
    assert!(
        detail.contains("2 skipped; first line 1: 'hello' is not a CARMEN message name"),
        "{detail}"
    );
}

#[test]
fn truncated_gzip_log_delivers_its_scans_then_a_truncation() {
    let packed = gzip(straight_log(400).as_bytes());
    let (_dir, path) = temp_file("cut.log.gz", &packed[..packed.len() / 2]);
    let (events, error) = drain(Recording::open(&path).unwrap());
    let delivered = scans(&events);
    assert!(
        !delivered.is_empty() && delivered.len() < 400,
        "{}",
        delivered.len()
    );
    let expected_times = (0..delivered.len()).map(|line| (1e9 + 1e8 * line as f64) as u64);
    assert!(delivered.iter().map(|scan| scan.time_ns).eq(expected_times));
    assert_truncated_at_a_line(&error);
}

#[test]
fn corrupted_gzip_log_is_reported_as_corrupt() {
    let mut packed = gzip(straight_log(400).as_bytes());
    let middle = packed.len() / 2;
    for byte in &mut packed[middle..middle + 16] {
        *byte = !*byte;
    }
    let (_dir, path) = temp_file("bad.log.gz", &packed);
    let error = match Recording::open(&path) {
        Ok(recording) => drain(recording).1,
        Err(error) => Some(error),
    };
    assert!(
        matches!(error, Some(ReplayError::Corrupt { .. })),
        "{error:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Files of any kind.

#[test]
fn empty_files_are_reported_as_empty_whatever_their_name() {
    for name in ["x.bag", "x.bag.zip", "x.log", "x.log.gz", "x"] {
        let (_dir, path) = temp_file(name, b"");
        let error = Recording::open(&path).unwrap_err();
        assert!(
            matches!(error, ReplayError::Empty { .. }),
            "{name}: {error}"
        );
    }
}

#[test]
fn garbage_bytes_with_no_known_name_are_an_unknown_format() {
    let (_dir, path) = temp_file("garbage.bin", &[0xde, 0xad, 0xbe, 0xef, 0, 1, 2, 3, 4]);
    let error = Recording::open(&path).unwrap_err();
    assert!(
        matches!(error, ReplayError::UnknownFormat { .. }),
        "{error}"
    );
}

#[test]
fn garbage_bytes_named_as_a_bag_or_gzip_log_are_corrupt_at_byte_0() {
    for name in ["garbage.bag", "garbage.log.gz"] {
        let (_dir, path) = temp_file(name, b"\xde\xad\xbe\xef not a recording");
        let error = Recording::open(&path).unwrap_err();
        assert!(
            matches!(
                error,
                ReplayError::Corrupt {
                    at: Location::Byte(0),
                    ..
                }
            ),
            "{name}: {error}"
        );
    }
}

#[test]
fn a_file_that_is_not_there_is_an_io_error_naming_it() {
    let error = Recording::open("/nonexistent/dodger.bag").unwrap_err();
    assert!(matches!(error, ReplayError::Io { .. }));
    assert!(error.to_string().contains("/nonexistent/dodger.bag"));
}

#[test]
fn gzip_log_is_recognised_by_its_first_bytes_whatever_its_name() {
    let (_dir, path) = temp_file("renamed.dat", &gzip(straight_log(3).as_bytes()));
    let recording = Recording::open(&path).unwrap();
    assert_eq!(recording.summary().format, RecordingFormat::GzipCarmenLog);
    assert_eq!(recording.summary().scans, 3);
}

// ---------------------------------------------------------------------------------------------
// No input makes a reader panic.

proptest! {
    // A fixed seed keeps the runs deterministic; a failure prints the input that caused it.
    #![proptest_config(ProptestConfig {
        cases: 512,
        rng_seed: RngSeed::Fixed(0x0d0d_6e72),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_bytes_never_panic_the_bag_reader(tail in prop::collection::vec(any::<u8>(), 0..600)) {
        let mut bytes = b"#ROSBAG V2.0\n".to_vec();
        bytes.extend(tail);
        if let Ok(recording) = from_bag(&bytes) {
            drain(recording);
        }
    }

    #[test]
    fn random_cuts_and_flips_of_a_bag_never_panic(
        cut in 0usize..4_000, flip_at in 0usize..4_000, flip in any::<u8>(),
    ) {
        let mut bytes = small_bag();
        if let Some(byte) = bytes.get_mut(flip_at) {
            *byte ^= flip;
        }
        bytes.truncate(cut);
        if let Ok(recording) = from_bag(&bytes) {
            drain(recording);
        }
    }

    #[test]
    fn random_bytes_never_panic_the_carmen_reader(
        bytes in prop::collection::vec(any::<u8>(), 0..600),
    ) {
        if let Ok(recording) = Recording::from_carmen_log(Path::new("x.log"), &bytes[..]) {
            drain(recording);
        }
    }

    #[test]
    fn random_carmen_tokens_never_panic_the_carmen_reader(
        tokens in prop::collection::vec(
            prop::sample::select(vec![
                "FLASER", "PARAM", "ODOM", "2", "3", "-1", "1e400", "nan", "inf", "0.5", "x",
                "robot_front_laser_max", "robot_frontlaser_offset", "\n", "\n", "#",
            ]),
            0..200,
        ),
    ) {
        if let Ok(recording) = from_log(&tokens.join(" ")) {
            drain(recording);
        }
    }

    #[test]
    fn random_cuts_and_flips_of_a_gzip_log_never_panic(
        cut in 0usize..2_000, flip_at in 0usize..2_000, flip in any::<u8>(),
    ) {
        let mut bytes = gzip(straight_log(50).as_bytes());
        if let Some(byte) = bytes.get_mut(flip_at) {
            *byte ^= flip;
        }
        bytes.truncate(cut);
        let text = BufReader::new(MultiGzDecoder::new(&bytes[..]));
        if let Ok(recording) = Recording::from_carmen_log(Path::new("x.log.gz"), text) {
            drain(recording);
        }
    }
}

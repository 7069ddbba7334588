//! The rplidar driver against the emulated RPLIDAR on a pseudo-terminal
//! pair: the handshake, the scan-mode table and every scan format
//! (standard, legacy express, dense and ultra capsules), garbage, dropped
//! bytes and checksum errors in the stream, a health error at start, a
//! silent port, and an unplugged sensor that comes back.

use ipc_types::{LaserScan, topic};
use lidar_drivers::emulator::rplidar::{DamageKind, RplidarEmulator, RplidarProfile, StreamDamage};
use lidar_drivers::emulator::{PtyLink, RoomScene, RunningEmulator};
use lidar_drivers::rplidar::{DecoderStats, Health, HealthStatus};
use runtime::ipc::Bus;
use services::config::RplidarScanMode;
use services::drivers::LidarDriver;
use services::drivers::rplidar::{ProbeReport, RplidarDevice, RplidarDriver, RplidarError, probe};

use crate::support::{Place, drive};

fn emulator(place: &Place, profile: RplidarProfile) -> RunningEmulator {
    RunningEmulator::spawn(
        &place.link(),
        RplidarEmulator::new(profile),
        RoomScene::new(360, 2.0, 20.0),
    )
    .expect("the emulator starts")
}

#[test]
fn the_probe_reads_info_health_and_a_whole_revolution_of_the_room() {
    let place = Place::new("probe");
    let _device = emulator(&place, RplidarProfile::default());
    let report = probe(
        &place.link(),
        1_000_000,
        RplidarScanMode::Express,
        None,
        4_500,
    )
    .unwrap();
    assert_eq!(report.model, "RPLIDAR A2");
    assert_eq!(report.firmware, "1.20");
    // Firmware before 1.24 has no table: its two scans stand in for one.
    assert!(!report.scan_mode_table);
    assert_eq!(report.scan_mode, "Express");
    assert_eq!(report.scan_modes.len(), 2);
    assert_eq!(report.health, "good");
    assert_eq!(report.serial_number.len(), 32);
    assert_eq!(report.scan_format, "express");
    assert_eq!((report.samples, report.scans.valid_beams), (360, 360));
    assert_eq!(report.scans.min_range_m, Some(2.0));
    assert_eq!(report.scans.max_range_m, Some(2.0));
    assert_eq!(report.scans.checksum_errors, 0);
    assert!(
        report.scans.rate_hz > 5.0 && report.scans.rate_hz < 60.0,
        "{report:?}"
    );
}

#[test]
fn the_standard_scan_gives_the_same_room_node_by_node() {
    let place = Place::new("standard");
    let _device = emulator(&place, RplidarProfile::default());
    let report = probe(
        &place.link(),
        115_200,
        RplidarScanMode::Standard,
        None,
        4_500,
    )
    .unwrap();
    assert_eq!(report.scan_format, "standard");
    assert_eq!((report.samples, report.scans.valid_beams), (360, 360));
    assert_eq!(report.scans.min_range_m, Some(2.0));
}

#[test]
fn a_health_error_at_start_is_a_start_failure_naming_the_error_code() {
    let place = Place::new("health");
    let profile = RplidarProfile {
        health: Health {
            status: HealthStatus::Error,
            error_code: 0x8011,
        },
        ..RplidarProfile::default()
    };
    let _device = emulator(&place, profile);
    let err = RplidarDevice::connect(&place.link(), 115_200, RplidarScanMode::Express, None)
        .expect_err("an unhealthy sensor does not start");
    assert!(
        matches!(
            err,
            RplidarError::Health {
                error_code: 0x8011,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("error code 0x8011"), "{err}");
}

#[test]
fn a_port_where_nothing_answers_fails_naming_the_request() {
    let place = Place::new("silent");
    // The pseudo-terminal exists, but no sensor is behind it.
    let _pty = PtyLink::open(&place.link()).unwrap();
    let err = RplidarDevice::connect(&place.link(), 115_200, RplidarScanMode::Express, None)
        .expect_err("nothing answers");
    assert!(err.to_string().contains("no answer to GET_INFO"), "{err}");
}

#[test]
fn an_unplugged_sensor_stops_the_scans_and_the_driver_reconnects_when_it_is_back() {
    let place = Place::new("unplug");
    let bus = Bus::open(&place.prefix, "test").unwrap();
    let mut scans = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
    let mut subscriber = bus.subscriber::<LaserScan>(topic::SCAN).unwrap();
    let device = emulator(&place, RplidarProfile::default());
    let mut driver =
        RplidarDriver::new(&place.rplidar_config(RplidarScanMode::Express), 3.0).unwrap();
    let before = drive(&mut driver, &mut scans, 3_000_000_000, |n| n >= 10);
    assert!(before >= 10, "scans while plugged in: {before}");
    let latest = subscriber.latest().unwrap().expect("a scan arrived");
    assert_eq!(latest.message().beam_count, 360);
    assert!(latest.message().ranges().iter().all(|r| *r == 2.0));

    device.stop().unwrap();
    let unplugged = drive(&mut driver, &mut scans, 1_500_000_000, |_| false);
    assert!(unplugged <= 1, "scans while unplugged: {unplugged}");
    assert!(driver.device().is_none(), "the lost sensor was noticed");

    let _device = emulator(&place, RplidarProfile::default());
    let after = drive(&mut driver, &mut scans, 8_000_000_000, |n| n >= 5);
    assert!(after >= 5, "scans after plugging back in: {after}");
}

/// Probes the emulated `profile` in the room of 2 m running the mode named
/// `wanted` (else the typical one).
fn probe_room(name: &str, profile: RplidarProfile, wanted: Option<&str>) -> ProbeReport {
    let place = Place::new(name);
    let _device = emulator(&place, profile);
    probe(
        &place.link(),
        1_000_000,
        RplidarScanMode::Express,
        wanted,
        4_500,
    )
    .expect("the probe reads the emulated sensor")
}

#[test]
fn the_scan_mode_table_is_read_and_the_typical_dense_mode_runs() {
    let report = probe_room("dense", RplidarProfile::s1(), None);
    assert_eq!(report.model, "RPLIDAR S1");
    assert!(report.scan_mode_table);
    let names: Vec<&str> = report.scan_modes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["Standard", "DenseBoost"]);
    let dense = &report.scan_modes[1];
    assert_eq!((dense.id, dense.answer_type), (1, 0x85));
    assert_eq!(dense.format.as_deref(), Some("dense"));
    assert_eq!(dense.max_distance_m, 40.0);
    // 20 Hz over 360 beams: the emulator's 139 us, in 1/256 us.
    assert_eq!(dense.us_per_sample, 139.0);
    assert!(dense.typical && !report.scan_modes[0].typical);
    assert_eq!(report.scan_mode, "DenseBoost");
    assert_eq!(report.scan_format, "dense");
    // Whole millimetres: the room's 2 m exactly, in every beam.
    assert_eq!((report.samples, report.scans.valid_beams), (360, 360));
    assert_eq!(report.scans.min_range_m, Some(2.0));
    assert_eq!(report.scans.max_range_m, Some(2.0));
    assert_eq!(report.scans.checksum_errors, 0);
}

#[test]
fn the_ultra_capsules_give_the_room_within_their_scale_step() {
    let report = probe_room("ultra", RplidarProfile::a3(), None);
    assert_eq!(report.model, "RPLIDAR A3");
    assert_eq!(report.scan_mode, "Sensitivity");
    assert_eq!(report.scan_format, "ultra");
    assert_eq!(report.scan_modes.len(), 5);
    assert_eq!(report.scans.checksum_errors, 0);
    // 2 m is in the 2 mm steps of the scale; the optics' offset moves
    // every angle alike, so each beam keeps one sample.
    assert_eq!((report.samples, report.scans.valid_beams), (360, 360));
    for r in [report.scans.min_range_m, report.scans.max_range_m] {
        let r = r.expect("returns");
        assert!((r - 2.0).abs() <= 0.002, "{report:?}");
    }
}

#[test]
fn a_named_mode_runs_whatever_its_case_and_an_unknown_one_names_the_sensors_modes() {
    let report = probe_room("named", RplidarProfile::a3(), Some("standard"));
    assert_eq!(
        (report.scan_mode.as_str(), report.scan_format.as_str()),
        ("Standard", "standard")
    );
    assert_eq!(report.scans.valid_beams, 360);
    let report = probe_room("named2", RplidarProfile::a3(), Some("Express"));
    assert_eq!(report.scan_format, "express");
    assert_eq!(report.scans.min_range_m, Some(2.0));
    let report = probe_room("named3", RplidarProfile::c1(), None);
    assert_eq!(
        (report.scan_mode.as_str(), report.scan_format.as_str()),
        ("Standard", "standard")
    );
    let report = probe_room("named4", RplidarProfile::c1(), Some("DenseBoost"));
    assert_eq!(report.scan_format, "dense");

    let place = Place::new("unknown");
    let _device = emulator(&place, RplidarProfile::a3());
    let err = RplidarDevice::connect(
        &place.link(),
        1_000_000,
        RplidarScanMode::Express,
        Some("Turbo"),
    )
    .expect_err("no such mode");
    let text = err.to_string();
    assert!(
        matches!(err, RplidarError::UnknownScanMode { .. }),
        "{text}"
    );
    assert!(text.contains("lidar.rplidar_mode = \"Turbo\""), "{text}");
    assert!(
        text.contains("\"Standard\", \"Express\", \"Boost\", \"Sensitivity\", \"Stability\""),
        "{text}"
    );
}

/// Drives the driver on `profile`'s stream damaged as `kind` says, checks
/// that scans keep coming with only the room's 2 m in them, and returns
/// the decoder's counters.
fn damaged_stream(name: &str, profile: RplidarProfile, kind: DamageKind) -> DecoderStats {
    let place = Place::new(name);
    let bus = Bus::open(&place.prefix, "test").expect("a bus");
    let mut scans = bus
        .publisher::<LaserScan>(topic::SCAN)
        .expect("a publisher");
    let mut subscriber = bus
        .subscriber::<LaserScan>(topic::SCAN)
        .expect("a subscriber");
    let profile = profile.damaged(StreamDamage {
        every_units: 5,
        kind,
    });
    let _device = emulator(&place, profile);
    let mut driver = RplidarDriver::new(&place.rplidar_config(RplidarScanMode::Express), 3.0)
        .expect("the driver connects");
    let mut seen = 0;
    let published = drive(&mut driver, &mut scans, 4_000_000_000, |_| {
        while let Ok(Some(scan)) = subscriber.receive() {
            let ranges = scan.message().ranges();
            // Beams of a dropped capsule are missing (NaN), never wrong.
            assert!(
                ranges.iter().all(|r| r.is_nan() || *r == 2.0),
                "{name}: {ranges:?}"
            );
            seen += 1;
        }
        seen >= 10
    });
    assert!(published >= 10 && seen >= 10, "{name}: {published} scans");
    driver.connected().expect("still connected").decoder_stats()
}

#[test]
fn dense_capsules_resynchronise_after_garbage() {
    let stats = damaged_stream("dgarbage", RplidarProfile::s1(), DamageKind::Garbage);
    // The noise never looks like a capsule's sync nibbles: skipped only.
    assert!(stats.skipped_bytes > 0, "{stats:?}");
}

#[test]
fn dense_capsules_resynchronise_after_a_dropped_byte() {
    let stats = damaged_stream("ddrop", RplidarProfile::s1(), DamageKind::DroppedByte);
    assert!(
        stats.checksum_errors > 0 && stats.skipped_bytes > 0,
        "{stats:?}"
    );
}

#[test]
fn a_dense_capsule_with_a_checksum_error_is_counted_not_published() {
    let stats = damaged_stream("dflip", RplidarProfile::s1(), DamageKind::FlippedBit);
    assert!(stats.checksum_errors > 0, "{stats:?}");
}

#[test]
fn ultra_capsules_resynchronise_after_a_dropped_byte() {
    let stats = damaged_stream("udrop", RplidarProfile::a3(), DamageKind::DroppedByte);
    assert!(
        stats.checksum_errors > 0 && stats.skipped_bytes > 0,
        "{stats:?}"
    );
}

#[test]
fn an_ultra_capsule_with_a_checksum_error_is_counted_not_published() {
    let stats = damaged_stream("uflip", RplidarProfile::a3(), DamageKind::FlippedBit);
    assert!(stats.checksum_errors > 0, "{stats:?}");
}

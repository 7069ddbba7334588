//! The rplidar driver against the emulated RPLIDAR on a pseudo-terminal
//! pair: the handshake, both scan formats, a health error at start, a
//! silent port, and an unplugged sensor that comes back.

use ipc_types::{LaserScan, topic};
use lidar_drivers::emulator::rplidar::{RplidarEmulator, RplidarProfile};
use lidar_drivers::emulator::{PtyLink, RoomScene, RunningEmulator};
use lidar_drivers::rplidar::{Health, HealthStatus};
use runtime::ipc::Bus;
use services::config::RplidarScanMode;
use services::drivers::LidarDriver;
use services::drivers::rplidar::{RplidarDevice, RplidarDriver, RplidarError, probe};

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
    let report = probe(&place.link(), 1_000_000, RplidarScanMode::Express, 4_500).unwrap();
    assert_eq!(report.model, "RPLIDAR A2");
    assert_eq!(report.firmware, "1.29");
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
    let report = probe(&place.link(), 115_200, RplidarScanMode::Standard, 4_500).unwrap();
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
    let err = RplidarDevice::connect(&place.link(), 115_200, RplidarScanMode::Express)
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
    let err = RplidarDevice::connect(&place.link(), 115_200, RplidarScanMode::Express)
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

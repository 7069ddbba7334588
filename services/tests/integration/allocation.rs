//! The hot paths allocate nothing of their own after start-up, counted with
//! a global allocator (`allocation-counter`, which counts the measuring
//! thread only: the driver's or the backend's, not the emulated device's on
//! its own thread, nor the other tests'):
//!
//! - a wheel backend's cycle (ODrive: setpoints, watchdog feeds, feedback,
//!   an error register, an odometry sample; RoboClaw: drive command,
//!   encoder read, odometry sample) over hundreds of cycles against an
//!   emulated board on a pty;
//! - a lidar driver's per-scan path (bytes read, decoded and checked,
//!   binned, published) while the emulated sensor streams: the RPLIDAR in
//!   every scan format (standard, legacy express, dense and ultra
//!   capsules), the Hokuyo's MD and ME over TCP and MS over a
//!   pseudo-terminal.
//!
//! The one allocation per scan that remains is iceoryx2's: in 0.10,
//! `Publisher::loan_uninit` boxes a reference-counted shared state for each
//! sample it lends (seen in a backtrace of the counted allocation). Every
//! publish of the project pays it; the tests count it exactly, so any
//! allocation a driver adds fails them.

use ipc_types::{LaserScan, topic};
use lidar_drivers::emulator::hokuyo::{HokuyoEmulator, HokuyoProfile};
use lidar_drivers::emulator::rplidar::{RplidarEmulator, RplidarProfile};
use lidar_drivers::emulator::{RoomScene, RunningEmulator};
use runtime::ipc::{Bus, TopicPublisher};
use services::config::{DriverKind, LidarConfig, RplidarScanMode, ScipCommand};
use services::drivers::LidarDriver;
use services::drivers::hokuyo::HokuyoDriver;
use services::drivers::rplidar::RplidarDriver;
use services::stages::actuator::WheelBackend;
use wheel_backends::emulator::{EmulatedOdrive, EmulatedRoboClaw};
use wheel_backends::serial::monotonic_ns;

use crate::support::wheels::{Emulated, connected};
use crate::support::{Place, drive};

/// Fails unless the counting allocator is installed.
fn the_counting_allocator_is_installed() {
    let one_box = allocation_counter::measure(|| drop(std::hint::black_box(Box::new(1u8))));
    assert_eq!(
        one_box.count_total, 1,
        "the counting allocator is installed"
    );
}

fn the_wheel_cycle_allocates_nothing_after_start_up<E: Emulated>(name: &str) {
    the_counting_allocator_is_installed();
    let dir = tempfile::tempdir().expect("a folder");
    let link = dir.path().join(name);
    let (board, mut backend) = connected::<E>(&link, (0.4, 0.2));
    let mut samples = 0u64;
    let mut cycle = |backend: &mut E::Backend, k: u64| {
        let v = 0.1 + 0.001 * (k % 100) as f64;
        backend.apply(v, -v, monotonic_ns()).expect("no fault");
        backend
            .measured(&mut |_, _, _| samples += 1)
            .expect("no fault");
    };
    for k in 0..50 {
        cycle(&mut backend, k);
    }
    let allocations = allocation_counter::measure(|| {
        for k in 0..500 {
            cycle(&mut backend, k);
        }
    })
    .count_total;
    let counters = E::line_counts(&backend).expect("still connected");
    drop(board);
    assert_eq!(backend.fault(), None, "{counters:?}");
    assert!(samples >= 500, "{samples} odometry samples");
    assert_eq!(allocations, 0, "allocations in 500 cycles");
}

#[test]
fn the_odrive_cycle_allocates_nothing_after_start_up() {
    the_wheel_cycle_allocates_nothing_after_start_up::<EmulatedOdrive>("odrive");
}

#[test]
fn the_roboclaw_cycle_allocates_nothing_after_start_up() {
    the_wheel_cycle_allocates_nothing_after_start_up::<EmulatedRoboClaw>("roboclaw");
}

/// Warms `driver` up for 5 scans, then counts the allocations of at least
/// `scans_measured` more: one per scan, iceoryx2's.
fn the_driver_allocates_one_per_scan(
    what: &str,
    driver: &mut dyn LidarDriver,
    scans: &mut TopicPublisher<LaserScan>,
    scans_measured: u64,
) {
    let warm = drive(driver, scans, 5_000_000_000, |n| n >= 5);
    assert!(warm >= 5, "{what}: warm-up scans {warm}");
    let mut measured = 0;
    let allocations = allocation_counter::measure(|| {
        measured = drive(driver, scans, 5_000_000_000, |n| n >= scans_measured);
    })
    .count_total;
    assert!(
        measured >= scans_measured,
        "{what}: scans measured {measured}"
    );
    assert_eq!(
        allocations, measured,
        "{what}: {allocations} allocations in {measured} scans (iceoryx2 makes one per loan)"
    );
}

#[test]
fn the_rplidar_driver_allocates_nothing_per_scan_after_start_up() {
    the_counting_allocator_is_installed();
    // The A2's two scans (no mode table), then the typical modes of the
    // S1 (dense capsules) and the A3 (ultra capsules).
    for (name, profile, mode) in [
        ("express", RplidarProfile::a2(), RplidarScanMode::Express),
        ("standard", RplidarProfile::a2(), RplidarScanMode::Standard),
        ("dense", RplidarProfile::s1(), RplidarScanMode::Express),
        ("ultra", RplidarProfile::a3(), RplidarScanMode::Express),
    ] {
        let place = Place::new(&format!("alloc{name}"));
        let bus = Bus::open(&place.prefix, "test").unwrap();
        let mut scans = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
        let mut room = RoomScene::new(360, 3.0, 20.0);
        room.set_range(100, 0.8);
        let _device =
            RunningEmulator::spawn(&place.link(), RplidarEmulator::new(profile), room).unwrap();
        let mut driver = RplidarDriver::new(&place.rplidar_config(mode), 3.0).unwrap();
        let format = driver.connected().map(|d| d.report().format.name());
        assert_eq!(format, Some(name), "the scan format running");
        the_driver_allocates_one_per_scan(name, &mut driver, &mut scans, 30);
    }
}

#[test]
fn the_hokuyo_driver_allocates_nothing_per_scan_after_start_up() {
    the_counting_allocator_is_installed();
    for command in [ScipCommand::Md, ScipCommand::Me, ScipCommand::Ms] {
        let place = Place::new(&format!("halloc{command:?}"));
        let bus = Bus::open(&place.prefix, "test").unwrap();
        let mut scans = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
        let mut room = RoomScene::new(360, 3.0, 40.0);
        room.set_range(100, 0.8);
        let emulator = HokuyoEmulator::new(HokuyoProfile::ust_10lx());
        let mut config = LidarConfig {
            driver: DriverKind::Hokuyo,
            scip_command: command,
            masks: vec![[3.0, -3.0]],
            ..LidarConfig::default()
        };
        let _device = if command == ScipCommand::Ms {
            config.port = Some(place.link());
            RunningEmulator::spawn(&place.link(), emulator, room).unwrap()
        } else {
            let (device, address) = RunningEmulator::spawn_tcp(emulator, room).unwrap();
            config.address = Some(address.to_string());
            device
        };
        let mut driver = HokuyoDriver::new(&config, 3.0).unwrap();
        the_driver_allocates_one_per_scan(&format!("{command:?}"), &mut driver, &mut scans, 40);
    }
}

//! The hokuyo driver against the emulated Hokuyo on a loopback TCP port
//! and on a pseudo-terminal pair: the handshake, the MD, ME and MS frames,
//! a refused scan at start, garbage and checksum errors on the line, the
//! sensor closing the connection mid-run, and a sensor that stops
//! answering.

use ipc_types::{LaserScan, topic};
use lidar_drivers::emulator::hokuyo::{HokuyoEmulator, HokuyoProfile};
use lidar_drivers::emulator::{Emulator, RoomScene, RunningEmulator, ScanFrame};
use lidar_drivers::hokuyo::{ScanCommand, Status};
use runtime::ipc::{Bus, TopicPublisher};
use services::config::{DriverKind, LidarConfig, ScipCommand};
use services::drivers::LidarDriver;
use services::drivers::hokuyo::{HokuyoDevice, HokuyoDriver, HokuyoError, Transport, probe};

use crate::support::{Place, drive};

fn room() -> RoomScene {
    RoomScene::new(360, 2.0, 40.0)
}

fn tcp_emulator(profile: HokuyoProfile) -> (RunningEmulator, String) {
    let (device, address) = RunningEmulator::spawn_tcp(HokuyoEmulator::new(profile), room())
        .expect("the emulator starts");
    (device, address.to_string())
}

fn tcp_config(address: &str, command: ScipCommand) -> LidarConfig {
    LidarConfig {
        driver: DriverKind::Hokuyo,
        address: Some(address.to_string()),
        scip_command: command,
        ..LidarConfig::default()
    }
}

#[test]
fn the_probe_over_tcp_reads_version_parameters_state_and_two_frames_of_the_room() {
    let (_device, address) = tcp_emulator(HokuyoProfile::ust_10lx());
    let report = probe(&Transport::Tcp(address), ScanCommand::Md, 4_500).unwrap();
    assert_eq!(report.model, "UST-10LX");
    assert_eq!(report.product, "SOKUIKI Sensor UST-10LX");
    assert_eq!(report.firmware, "4.04");
    assert_eq!(report.protocol, "SCIP 2.0");
    assert_eq!(report.serial_number, "HUST10LX-DODGER");
    assert_eq!(report.status, "Sensor works well.");
    assert_eq!(report.scan_command, "MD");
    assert_eq!((report.scans.beams, report.scans.valid_beams), (1081, 1081));
    assert!((report.fov_deg - 270.0).abs() < 1e-9, "{report:?}");
    assert_eq!(report.scans.min_range_m, Some(2.0));
    assert_eq!(report.scans.max_range_m, Some(2.0));
    assert_eq!(report.scans.checksum_errors, 0);
    assert!(
        report.scans.rate_hz > 20.0 && report.scans.rate_hz < 80.0,
        "{report:?}"
    );
}

#[test]
fn the_urg_on_a_serial_port_streams_two_character_ms_frames() {
    let place = Place::new("hokuyo-ms");
    let _device = RunningEmulator::spawn(
        &place.link(),
        HokuyoEmulator::new(HokuyoProfile::urg_04lx()),
        RoomScene::new(360, 1.5, 10.0),
    )
    .unwrap();
    let report = probe(
        &Transport::Serial(place.link(), 115_200),
        ScanCommand::Ms,
        4_500,
    )
    .unwrap();
    assert_eq!(report.model, "URG-04LX");
    assert_eq!(report.scan_command, "MS");
    assert_eq!((report.scans.beams, report.scans.valid_beams), (682, 682));
    assert_eq!(report.scans.min_range_m, Some(1.5));
}

#[test]
fn me_frames_publish_one_beam_per_step_from_amin_counter_clockwise() {
    let place = Place::new("hokuyo-me");
    let bus = Bus::open(&place.prefix, "test").unwrap();
    let mut scans = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
    let mut subscriber = bus.subscriber::<LaserScan>(topic::SCAN).unwrap();
    let mut scene = room();
    // An obstacle straight ahead (beam 180 of the room: angle 0).
    scene.set_range(180, 0.5);
    let (_device, address) =
        RunningEmulator::spawn_tcp(HokuyoEmulator::new(HokuyoProfile::ust_10lx()), scene).unwrap();
    let mut config = tcp_config(&address.to_string(), ScipCommand::Me);
    config.masks = vec![[1.0, 1.5]];
    let mut driver = HokuyoDriver::new(&config, 3.0).unwrap();
    let published = drive(&mut driver, &mut scans, 3_000_000_000, |n| n >= 5);
    assert!(published >= 5, "scans: {published}");
    let sample = subscriber.latest().unwrap().expect("a scan arrived");
    let scan = sample.message();
    assert_eq!(scan.beam_count, 1081);
    assert!((scan.angle_min_rad + 0.75 * std::f32::consts::PI).abs() < 1e-5);
    assert!((scan.angle_increment_rad - std::f32::consts::TAU / 1440.0).abs() < 1e-7);
    assert_eq!((scan.range_min_m, scan.range_max_m), (0.02, 30.0));
    // Step 540 is the front.
    assert_eq!(scan.ranges()[540], 0.5);
    assert_eq!(scan.ranges()[0], 2.0);
    // Masked: the steps from 1.0 to 1.5 rad.
    let masked = scan.ranges().iter().filter(|r| r.is_nan()).count();
    assert!((110..=120).contains(&masked), "masked beams: {masked}");
    assert_eq!(driver.decoder_stats().unwrap().checksum_errors, 0);
}

#[test]
fn a_refused_scan_at_start_is_a_start_failure_naming_the_status() {
    let profile = HokuyoProfile {
        scan_status: Some(Status(*b"55")),
        ..HokuyoProfile::ust_10lx()
    };
    let (_device, address) = tcp_emulator(profile);
    let err = HokuyoDevice::connect(&Transport::Tcp(address), ScanCommand::Md)
        .expect_err("a faulty sensor does not start");
    assert!(matches!(err, HokuyoError::Status { .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("status 55"), "{text}");
    assert!(text.contains("hardware trouble"), "{text}");
}

#[test]
fn an_address_where_nothing_listens_or_answers_fails_naming_what() {
    // Nothing listens: the connection is refused.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    drop(listener);
    let err = HokuyoDevice::connect(&Transport::Tcp(address), ScanCommand::Md).unwrap_err();
    assert!(err.to_string().contains("cannot open"), "{err}");
    // Something listens but never answers.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    let err = HokuyoDevice::connect(&Transport::Tcp(address), ScanCommand::Md).unwrap_err();
    assert!(err.to_string().contains("no answer to SCIP2.0"), "{err}");
}

/// A Hokuyo whose line adds garbage before every third frame and changes
/// one data character in it.
struct NoisyLine {
    inner: HokuyoEmulator,
    out: Vec<u8>,
    frames: u64,
}

impl NoisyLine {
    fn pull(&mut self, now_ns: u64) {
        let fresh = self.inner.output(now_ns);
        let n = fresh.len();
        self.out.extend_from_slice(fresh);
        self.inner.consumed(n);
    }
}

impl Emulator for NoisyLine {
    fn on_input(&mut self, bytes: &[u8], now_ns: u64) {
        self.inner.on_input(bytes, now_ns);
    }

    fn scanning(&self) -> bool {
        self.inner.scanning()
    }

    fn on_scan(&mut self, frame: &ScanFrame<'_>, now_ns: u64) {
        self.pull(now_ns);
        let before = self.out.len();
        self.inner.on_scan(frame, now_ns);
        self.pull(now_ns);
        if self.out.len() > before {
            self.frames += 1;
            if self.frames.is_multiple_of(3) {
                let at = self.out.len() - 10;
                let c = self.out[at];
                self.out[at] = b'0' + (c - b'0' + 1) % 64;
                self.out
                    .splice(before..before, b"\x00\xff#garbage MD\n\n".iter().copied());
            }
        }
    }

    fn output(&mut self, now_ns: u64) -> &[u8] {
        self.pull(now_ns);
        &self.out
    }

    fn consumed(&mut self, n: usize) {
        self.out.drain(..n.min(self.out.len()));
    }

    fn disconnected(&mut self) {
        self.inner.disconnected();
        self.out.clear();
    }
}

#[test]
fn garbage_and_checksum_errors_drop_only_their_frames_and_are_counted() {
    let place = Place::new("hokuyo-noise");
    let bus = Bus::open(&place.prefix, "test").unwrap();
    let mut scans = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
    let noisy = NoisyLine {
        inner: HokuyoEmulator::new(HokuyoProfile::ust_10lx()),
        out: Vec::new(),
        frames: 0,
    };
    let (_device, address) = RunningEmulator::spawn_tcp(noisy, room()).unwrap();
    let mut driver =
        HokuyoDriver::new(&tcp_config(&address.to_string(), ScipCommand::Md), 3.0).unwrap();
    let published = drive(&mut driver, &mut scans, 5_000_000_000, |n| n >= 20);
    assert!(published >= 20, "scans: {published}");
    let stats = driver.decoder_stats().unwrap();
    // About every third frame is bad; none of them is published.
    assert!(stats.checksum_errors >= 8, "{stats:?}");
    assert!(stats.skipped_bytes > 0, "{stats:?}");
    assert!(
        stats.frames <= published + 1 && stats.frames >= published,
        "{stats:?} {published}"
    );
    assert!(
        driver.device().is_some(),
        "garbage is no reason to reconnect"
    );
}

/// A UST-10LX streaming MD over TCP to a driver that has published ten
/// scans.
struct Streaming {
    driver: HokuyoDriver,
    device: RunningEmulator,
    scans: TopicPublisher<LaserScan>,
    /// The scans published so far.
    before: u64,
    _bus: Bus,
    _place: Place,
}

fn streaming(name: &str) -> Streaming {
    let place = Place::new(name);
    let bus = Bus::open(&place.prefix, "test").expect("the bus opens");
    let mut scans = bus
        .publisher::<LaserScan>(topic::SCAN)
        .expect("a publisher");
    let (device, address) = tcp_emulator(HokuyoProfile::ust_10lx());
    let mut driver = HokuyoDriver::new(&tcp_config(&address, ScipCommand::Md), 3.0)
        .expect("the driver connects");
    let before = drive(&mut driver, &mut scans, 3_000_000_000, |n| n >= 10);
    assert!(before >= 10, "scans before: {before}");
    Streaming {
        driver,
        device,
        scans,
        before,
        _bus: bus,
        _place: place,
    }
}

#[test]
fn the_sensor_closing_the_connection_stops_the_scans_and_the_driver_reconnects() {
    let Streaming {
        mut driver,
        device,
        mut scans,
        before,
        _bus,
        _place,
    } = streaming("hokuyo-hangup");

    device.faults().hang_up();
    // Less than the first backoff (0.2 s): still disconnected.
    let gap = drive(&mut driver, &mut scans, 150_000_000, |_| false);
    assert!(gap <= 2, "scans right after the hang-up: {gap}");
    assert!(
        driver.device().is_none(),
        "the closed connection was noticed"
    );
    let after = drive(&mut driver, &mut scans, 5_000_000_000, |n| n >= 10);
    assert!(after >= 10, "scans after reconnecting: {after}");
    assert_eq!(driver.scans(), before + gap + after);
}

#[test]
fn a_sensor_that_stops_answering_is_a_stall_then_a_reconnect_when_it_answers_again() {
    let Streaming {
        mut driver,
        device,
        mut scans,
        before: _,
        _bus,
        _place,
    } = streaming("hokuyo-silent");

    device.faults().set_silent(true);
    // Three scan periods of 25 ms make a stall; reconnects fail meanwhile.
    let silent = drive(&mut driver, &mut scans, 1_000_000_000, |_| false);
    assert!(silent <= 2, "scans while silent: {silent}");
    assert!(driver.device().is_none(), "the stall was noticed");

    device.faults().set_silent(false);
    let after = drive(&mut driver, &mut scans, 8_000_000_000, |n| n >= 10);
    assert!(after >= 10, "scans after the sensor answers again: {after}");
}

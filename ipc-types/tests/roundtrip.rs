//! Every message type travels through a real iceoryx2 publisher and
//! subscriber (shared memory, in one process) and arrives byte for byte.

use iceoryx2::prelude::*;
use ipc_types::{
    ActuatorState, Header, LaserScan, MAX_BEAMS, Message, Odometry, SimStatus, StageTiming,
    TrackedObstacles, VelocityCommand, WheelSpeeds, Zeroable,
};

/// Fills every byte of a message with a pattern that depends on `salt`, then
/// sets a recognisable header.
fn patterned<T: Message>(salt: u8) -> T {
    let mut value = T::zeroed();
    for (i, b) in bytemuck::bytes_of_mut(&mut value).iter_mut().enumerate() {
        *b = (i as u8).wrapping_mul(31).wrapping_add(salt);
    }
    *value.header_mut() = Header {
        seq: 7,
        origin_scan_seq: 5,
        origin_scan_time_ns: 1_000,
        publish_time_ns: 2_000,
    };
    value
}

fn round_trip<T: Message>(node: &Node<ipc::Service>, topic: &str, sent: T) {
    let name = format!("ipc-types-test-{}/{topic}", std::process::id());
    let service = node
        .service_builder(&name.as_str().try_into().expect("valid service name"))
        .publish_subscribe::<T>()
        .create()
        .expect("service created");
    let publisher = service.publisher_builder().create().expect("publisher");
    let subscriber = service.subscriber_builder().create().expect("subscriber");

    let sample = publisher.loan_uninit().expect("loan");
    sample.write_payload(sent).send().expect("send");

    let received = subscriber
        .receive()
        .expect("receive")
        .expect("a sample is waiting");
    assert_eq!(
        bytemuck::bytes_of(received.payload()),
        bytemuck::bytes_of(&sent),
        "{topic} arrived changed"
    );
    assert!(subscriber.receive().expect("receive").is_none());
}

/// Removes the test's iceoryx2 files when dropped (also on failure).
struct Cleanup(String);

impl Drop for Cleanup {
    fn drop(&mut self) {
        for entry in std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
        {
            if entry.file_name().to_string_lossy().starts_with(&self.0) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

#[test]
fn every_message_type_round_trips_through_iceoryx2() {
    // Its own file prefix, so the test touches nothing else's shared memory.
    let prefix = format!("ipctypes{}_", std::process::id());
    let _cleanup = Cleanup(prefix.clone());
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).expect("valid prefix");
    let node = NodeBuilder::new()
        .config(&config)
        .create::<ipc::Service>()
        .expect("node created");

    let mut scan: LaserScan = patterned(1);
    scan.set_ranges(&[0.5, f32::INFINITY, f32::NAN, 8.0]);
    round_trip(&node, "scan", scan);

    round_trip::<Odometry>(&node, "odom", patterned(2));
    round_trip::<TrackedObstacles>(&node, "obstacles", patterned(3));
    round_trip::<VelocityCommand>(&node, "cmd", patterned(4));
    round_trip::<ActuatorState>(&node, "actuator", patterned(5));
    round_trip::<WheelSpeeds>(&node, "wheels", patterned(6));
    round_trip::<StageTiming>(&node, "timing", patterned(7));
    round_trip::<SimStatus>(&node, "sim-status", patterned(8));
}

#[test]
fn a_scan_over_capacity_is_truncated_and_counted() {
    let mut scan = LaserScan::zeroed();
    let ranges = vec![1.5_f32; MAX_BEAMS + 10];
    scan.set_ranges(&ranges);
    assert_eq!(scan.beam_count as usize, MAX_BEAMS);
    assert_eq!(scan.truncated_beams, 10);
    assert_eq!(scan.ranges().len(), MAX_BEAMS);
}

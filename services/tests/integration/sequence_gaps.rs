//! Sequence numbers over shared memory: a subscriber counts the messages it
//! missed (skipped sequence numbers), and a restarted publisher, which starts
//! again at 0 and so repeats sequence numbers already seen, is not counted
//! as a gap; a message handed over from the history on connecting has no
//! hop latency. Each test has its own prefix and removes its files.

use ipc_types::{LaserScan, topic};
use runtime::ipc::{Bus, qos};

use crate::support::Place;

/// Receives everything waiting; returns the sequence numbers received.
fn drain(subscriber: &mut runtime::ipc::TopicSubscriber<LaserScan>) -> Vec<u64> {
    let mut seqs = Vec::new();
    while let Some(message) = subscriber.receive().expect("receive") {
        seqs.push(message.message().header.seq);
    }
    seqs
}

#[test]
fn messages_lost_to_a_full_queue_are_counted_as_gaps() {
    let prefix = Place::new("gaps-lost");
    let bus = Bus::open(&prefix.prefix, "test").unwrap();
    let mut subscriber = bus.subscriber::<LaserScan>(topic::SCAN).unwrap();
    let mut publisher = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
    publisher.publish(|_| {}).unwrap();
    assert_eq!(drain(&mut subscriber), [0]);
    // Ten more while nobody reads: the queue keeps the newest `buffer`.
    for _ in 0..10 {
        publisher.publish(|_| {}).unwrap();
    }
    let buffer = qos(topic::SCAN).buffer as u64;
    let received = drain(&mut subscriber);
    assert_eq!(received, (11 - buffer..11).collect::<Vec<_>>());
    assert_eq!(subscriber.gaps(), 10 - buffer);
}

#[test]
fn a_restarted_publisher_repeating_sequence_numbers_is_not_a_gap() {
    let prefix = Place::new("gaps-restart");
    let bus = Bus::open(&prefix.prefix, "test").unwrap();
    let mut subscriber = bus.subscriber::<LaserScan>(topic::SCAN).unwrap();
    let mut first = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
    for _ in 0..3 {
        first.publish(|_| {}).unwrap();
    }
    assert_eq!(drain(&mut subscriber), [0, 1, 2]);
    drop(first);
    let mut restarted = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
    for _ in 0..2 {
        restarted.publish(|_| {}).unwrap();
    }
    assert_eq!(drain(&mut subscriber), [0, 1]);
    assert_eq!(subscriber.gaps(), 0);
}

#[test]
fn a_message_from_the_history_has_no_hop_latency() {
    let prefix = Place::new("gaps-history");
    let bus = Bus::open(&prefix.prefix, "test").unwrap();
    let mut publisher = bus.publisher::<LaserScan>(topic::SCAN).unwrap();
    publisher.publish(|_| {}).unwrap();
    // Published before the subscriber existed: the publisher hands it over
    // from its history with its next send.
    let mut subscriber = bus.subscriber::<LaserScan>(topic::SCAN).unwrap();
    publisher.publish(|_| {}).unwrap();
    let mut latencies = Vec::new();
    while let Some(message) = subscriber.receive().unwrap() {
        let hop = message.received_ns - message.message().header.publish_time_ns;
        latencies.push((message.message().header.seq, message.latency_ns(), hop));
    }
    assert_eq!(latencies.len(), 2, "{latencies:?}");
    let (old, new) = (latencies[0], latencies[1]);
    assert_eq!(
        (old.0, old.1),
        (0, 0),
        "the history's message: {latencies:?}"
    );
    assert_eq!((new.0, new.1), (1, new.2), "the new message: {latencies:?}");
}

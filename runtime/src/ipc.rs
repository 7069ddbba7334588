//! The IPC glue: one iceoryx2 node per process, and typed topics built
//! through one helper so every process creates or opens each service with
//! the same settings.
//!
//! A topic is a publish-subscribe service carrying one message type plus an
//! event service of the same name: a publish is followed by a notify, so a
//! subscriber's stage can sleep on the event and wake at once. Publishers
//! stamp the header's sequence number and publish time; subscribers count
//! gaps in the sequence numbers (messages they missed).

use std::marker::PhantomData;

use iceoryx2::node::NodeState;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use ipc_types::{Message, topic};

use super::clock::monotonic_ns;

/// Why a bus or a port could not be opened, or a message not moved.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The prefix or topic makes an invalid iceoryx2 name.
    #[error("invalid name `{name}`: {reason}")]
    Name {
        /// The name.
        name: String,
        /// What iceoryx2 said.
        reason: String,
    },
    /// The node could not be created.
    #[error("cannot create the iceoryx2 node `{name}`: {reason}")]
    Node {
        /// The node's name.
        name: String,
        /// What iceoryx2 said.
        reason: String,
    },
    /// A service could not be opened or created (settings that differ from
    /// the running set's, too many ports, permissions).
    #[error("cannot open topic `{topic}`: {reason}")]
    Service {
        /// The full service name.
        topic: String,
        /// What iceoryx2 said.
        reason: String,
    },
    /// A port could not be created.
    #[error("cannot create a {port} on `{topic}`: {reason}")]
    Port {
        /// Publisher, subscriber, notifier or listener.
        port: &'static str,
        /// The full service name.
        topic: String,
        /// What iceoryx2 said.
        reason: String,
    },
    /// Sending or receiving failed.
    #[error("{action} on `{topic}` failed: {reason}")]
    Transfer {
        /// Loan, send, notify, receive.
        action: &'static str,
        /// The full service name.
        topic: String,
        /// What iceoryx2 said.
        reason: String,
    },
}

/// Delivery settings of a topic, the same in every process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Messages a subscriber's queue holds (the oldest is dropped when full).
    pub buffer: usize,
    /// Messages a late subscriber receives on connecting.
    pub history: usize,
    /// Publishers the topic allows.
    pub publishers: usize,
}

/// The settings of each of our topics.
pub fn qos(topic_name: &str) -> Qos {
    match topic_name {
        // Odometry at 100 Hz: the tracker interpolates at scan time over the
        // last 160 ms.
        topic::ODOM | topic::SIM_WHEEL_STATE => Qos {
            buffer: 16,
            history: 4,
            publishers: MAX_PUBLISHERS,
        },
        // The monitor reads timing once per 100 ms from every service, at
        // up to 200 Hz each; every service publishes it, and each may be
        // restarting while its dead predecessor is not yet cleaned up.
        topic::TIMING => Qos {
            buffer: 256,
            history: 0,
            publishers: 2 * 6,
        },
        _ => Qos {
            buffer: 4,
            history: 1,
            publishers: MAX_PUBLISHERS,
        },
    }
}

/// Most publishers a topic allows: the live one and one being restarted
/// while the dead one is not yet cleaned up.
const MAX_PUBLISHERS: usize = 2;
/// Most subscribers a topic allows (stages, the monitor, `dodger echo`, tests).
const MAX_SUBSCRIBERS: usize = 8;
/// Most nodes (processes) a service allows.
const MAX_NODES: usize = 32;

/// One process's connection to the service set's shared memory.
pub struct Bus {
    node: Node<ipc::Service>,
    prefix: String,
    /// The topics this process opened ports on, in order (start-up only).
    opened: std::sync::Mutex<Vec<OpenedPort>>,
    // Declared after `node`, so it runs once the node is gone.
    _last_out: RemoveGlobalSegmentWhenLast,
}

/// A port a process opened: what a stage's declared topics are checked
/// against.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum OpenedPort {
    /// A subscriber on the topic.
    Subscriber(String),
    /// A publisher on the topic.
    Publisher(String),
}

/// Removes the set's node-counter segment when the process that drops it
/// was the set's last (a `dodger echo` that outlives the set, a lone
/// `dodger service`), so whichever process leaves last leaves `/dev/shm`
/// clean, not only the launcher.
struct RemoveGlobalSegmentWhenLast {
    prefix: String,
}

impl Drop for RemoveGlobalSegmentWhenLast {
    fn drop(&mut self) {
        let _ = remove_global_segment_if_unused(&self.prefix);
    }
}

impl Bus {
    /// Creates this process's node `node_name` for the service set `prefix`
    /// (files in `/dev/shm` and `/tmp/iceoryx2` start with `<prefix>_`), after
    /// removing what dead nodes of the set left behind. iceoryx2's own signal
    /// handling is off: the loops watch signals themselves (a signalfd).
    pub fn open(prefix: &str, node_name: &str) -> Result<Self, BusError> {
        let config = iceoryx2_config(prefix)?;
        cleanup_dead_nodes(&config);
        let name = NodeName::new(node_name).map_err(|e| BusError::Name {
            name: node_name.to_string(),
            reason: format!("{e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| BusError::Node {
                name: node_name.to_string(),
                reason: format!("{e:?}"),
            })?;
        restrict_global_segment(prefix);
        Ok(Self {
            node,
            prefix: prefix.to_string(),
            opened: std::sync::Mutex::new(Vec::new()),
            _last_out: RemoveGlobalSegmentWhenLast {
                prefix: prefix.to_string(),
            },
        })
    }

    /// The service set's prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The ports opened through this bus so far, in order.
    pub fn opened(&self) -> Vec<OpenedPort> {
        self.opened.lock().map(|o| o.clone()).unwrap_or_default()
    }

    fn record(&self, port: OpenedPort) {
        if let Ok(mut opened) = self.opened.lock() {
            opened.push(port);
        }
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The full iceoryx2 service name of a topic.
    pub fn service_name(&self, topic_name: &str) -> String {
        format!("{}/{topic_name}", self.prefix)
    }

    fn services<T: Message>(&self, topic_name: &str) -> Result<TopicServices<T>, BusError> {
        let full = self.service_name(topic_name);
        let name = ServiceName::new(&full).map_err(|e| BusError::Name {
            name: full.clone(),
            reason: format!("{e:?}"),
        })?;
        let service_error = |e: &dyn std::fmt::Debug| BusError::Service {
            topic: full.clone(),
            reason: format!("{e:?}"),
        };
        let q = qos(topic_name);
        let data = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(q.buffer)
            .history_size(q.history)
            .subscriber_max_borrowed_samples(2)
            .max_publishers(q.publishers)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| service_error(&e))?;
        let events = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(q.publishers + 2)
            .max_listeners(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| service_error(&e))?;
        Ok(TopicServices { data, events, full })
    }

    /// A publisher on `topic_name` with its notifier.
    pub fn publisher<T: Message>(&self, topic_name: &str) -> Result<TopicPublisher<T>, BusError> {
        let services = self.services::<T>(topic_name)?;
        let publisher = services
            .data
            .publisher_builder()
            .max_loaned_samples(2)
            .create()
            .map_err(|e| services.port_error("publisher", &e))?;
        let notifier = services
            .events
            .notifier_builder()
            .create()
            .map_err(|e| services.port_error("notifier", &e))?;
        self.record(OpenedPort::Publisher(topic_name.to_string()));
        Ok(TopicPublisher {
            publisher,
            notifier,
            service: services.data,
            seq: 0,
            topic: services.full,
        })
    }

    /// A subscriber on `topic_name` with its listener.
    pub fn subscriber<T: Message>(&self, topic_name: &str) -> Result<TopicSubscriber<T>, BusError> {
        let services = self.services::<T>(topic_name)?;
        let subscriber = services
            .data
            .subscriber_builder()
            .buffer_size(qos(topic_name).buffer)
            .create()
            .map_err(|e| services.port_error("subscriber", &e))?;
        let listener = services
            .events
            .listener_builder()
            .create()
            .map_err(|e| services.port_error("listener", &e))?;
        self.record(OpenedPort::Subscriber(topic_name.to_string()));
        Ok(TopicSubscriber {
            subscriber,
            listener,
            connected_ns: monotonic_ns(),
            last_seq: None,
            gaps: 0,
            topic: services.full,
            _message: PhantomData,
        })
    }
}

/// A topic's two iceoryx2 services (its samples and its events) and its
/// full name.
struct TopicServices<T: Message> {
    data: PortFactoryPubSub<T>,
    events: PortFactoryEvent,
    full: String,
}

impl<T: Message> TopicServices<T> {
    /// The error of a `port` on the topic that could not be made.
    fn port_error(&self, port: &'static str, e: &dyn std::fmt::Debug) -> BusError {
        BusError::Port {
            port,
            topic: self.full.clone(),
            reason: format!("{e:?}"),
        }
    }
}

type PortFactoryPubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
type PortFactoryEvent = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// The iceoryx2 configuration of a service set: its own file prefix, so its
/// files are told apart from any other iceoryx2 user's (and tests' sets from
/// each other and from a running robot).
///
/// Each subscriber keeps the connections of publishers that went away while
/// it still holds samples of theirs; it holds at most its borrowed-sample
/// limit of samples, so it never needs more such connections than that.
/// iceoryx2's default keeps room for 128, about 460 KiB of heap per
/// subscriber that every process touched at start-up; sized to the limit,
/// the room is what can be used.
pub fn iceoryx2_config(prefix: &str) -> Result<Config, BusError> {
    let mut config = Config::default();
    let pub_sub = &mut config.defaults.publish_subscribe;
    pub_sub.subscriber_expired_connection_buffer = pub_sub.subscriber_max_borrowed_samples;
    let file_prefix = format!("{}_", file_prefix(prefix));
    config.global.prefix = FileName::new(file_prefix.as_bytes()).map_err(|e| BusError::Name {
        name: file_prefix.clone(),
        reason: format!("{e:?}"),
    })?;
    Ok(config)
}

/// The prefix as it appears in file names (characters iceoryx2 file names
/// allow; others become `_`).
pub fn file_prefix(prefix: &str) -> String {
    prefix
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Removes the resources of dead nodes (processes that were killed) of the
/// service set; returns how many dead nodes were found.
pub fn cleanup_dead_nodes(config: &Config) -> usize {
    let mut dead = 0;
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(node) = state {
            dead += 1;
            let _ = node.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
    dead
}

/// Where iceoryx2 keeps its shared-memory files.
const SHM_DIR: &str = "/dev/shm";

/// iceoryx2's node-counter segment of the set: tiny, created world-writable
/// by design, and left behind when the last process exits.
pub fn global_segments(prefix: &str) -> Vec<std::path::PathBuf> {
    let start = format!("{}_", file_prefix(prefix));
    std::fs::read_dir(SHM_DIR)
        .into_iter()
        .flatten()
        .flatten()
        .map(|entry| entry.path())
        .filter(|path| {
            path.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&start) && n.ends_with(".global_mgmt"))
        })
        .collect()
}

/// Makes the set's node-counter segment owner-only (iceoryx2 creates it
/// readable and writable by everyone), so no other user can touch any of
/// the set's shared memory.
pub fn restrict_global_segment(prefix: &str) {
    use std::os::unix::fs::PermissionsExt;
    for path in global_segments(prefix) {
        let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600));
    }
}

/// Removes the set's node-counter segment if no process of the set is
/// alive any more (it is recreated by the next start), so a stopped set
/// leaves nothing in `/dev/shm`. Returns whether it removed anything.
pub fn remove_global_segment_if_unused(prefix: &str) -> Result<bool, BusError> {
    let config = iceoryx2_config(prefix)?;
    cleanup_dead_nodes(&config);
    if live_nodes(&config) > 0 {
        return Ok(false);
    }
    let mut removed = false;
    for path in global_segments(prefix) {
        removed |= std::fs::remove_file(&path).is_ok();
    }
    Ok(removed)
}

/// Number of live nodes of the service set (processes attached to it).
pub fn live_nodes(config: &Config) -> usize {
    let mut alive = 0;
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Alive(_) = state {
            alive += 1;
        }
        CallbackProgression::Continue
    });
    alive
}

/// Publishes messages of one type, stamping sequence number and publish time.
pub struct TopicPublisher<T: Message> {
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    service: PortFactoryPubSub<T>,
    seq: u64,
    topic: String,
}

impl<T: Message> TopicPublisher<T> {
    /// Loans a sample in shared memory, zeroes it, lets `fill` write the
    /// message in place, stamps the header (`seq`, `publish_time_ns`; `fill`
    /// sets the origin fields), sends it and notifies the listeners.
    /// Returns the publish time, ns.
    pub fn publish(&mut self, fill: impl FnOnce(&mut T)) -> Result<u64, BusError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| self.error("loan", e))?;
        let mut sample = sample.write_payload(T::zeroed());
        fill(sample.payload_mut());
        let now = monotonic_ns();
        let header = sample.payload_mut().header_mut();
        header.seq = self.seq;
        header.publish_time_ns = now;
        sample.send().map_err(|e| self.error("send", e))?;
        self.seq += 1;
        self.notifier
            .notify()
            .map_err(|e| self.error("notify", e))?;
        Ok(now)
    }

    /// Messages published so far.
    pub fn published(&self) -> u64 {
        self.seq
    }

    /// Subscribers connected to the topic now (reads the service's shared
    /// state; no allocation).
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    fn error(&self, action: &'static str, e: impl std::fmt::Debug) -> BusError {
        BusError::Transfer {
            action,
            topic: self.topic.clone(),
            reason: format!("{e:?}"),
        }
    }
}

/// Receives messages of one type and counts the ones it missed.
pub struct TopicSubscriber<T: Message> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    /// When the subscriber was created: a message published before came
    /// from the topic's history, not over a hop.
    connected_ns: u64,
    last_seq: Option<u64>,
    gaps: u64,
    topic: String,
    _message: PhantomData<T>,
}

/// A received message, in shared memory, with the time it was taken.
pub struct Received<T: Message> {
    sample: Sample<ipc::Service, T, ()>,
    /// Monotonic time it was received, ns.
    pub received_ns: u64,
    /// Published before the subscriber existed (handed over from the
    /// topic's history when it connected).
    from_history: bool,
}

impl<T: Message> Received<T> {
    /// The message.
    pub fn message(&self) -> &T {
        self.sample.payload()
    }

    /// Receive time minus publish time, ns; 0 (no hop measured) for a
    /// message from the topic's history, which waited for the subscriber
    /// to connect, not for a wake-up, or if the clocks disagree.
    pub fn latency_ns(&self) -> u64 {
        if self.from_history {
            return 0;
        }
        self.received_ns
            .saturating_sub(self.message().header().publish_time_ns)
    }
}

impl<T: Message> TopicSubscriber<T> {
    /// The listener woken by every publish, to wait on.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Consumes the pending wake-ups (so the wait blocks again).
    pub fn clear_events(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    /// The next waiting message, oldest first, or `None`.
    pub fn receive(&mut self) -> Result<Option<Received<T>>, BusError> {
        let sample = self.subscriber.receive().map_err(|e| BusError::Transfer {
            action: "receive",
            topic: self.topic.clone(),
            reason: format!("{e:?}"),
        })?;
        let Some(sample) = sample else {
            return Ok(None);
        };
        let received_ns = monotonic_ns();
        let from_history = sample.payload().header().publish_time_ns < self.connected_ns;
        let seq = sample.payload().header().seq;
        match self.last_seq {
            // A restarted publisher starts again at 0: not a gap.
            Some(last) if seq > last + 1 => self.gaps += seq - last - 1,
            _ => {}
        }
        self.last_seq = Some(seq);
        Ok(Some(Received {
            sample,
            received_ns,
            from_history,
        }))
    }

    /// The newest waiting message, dropping older ones (they count as seen,
    /// not as gaps), or `None` if nothing is waiting.
    pub fn latest(&mut self) -> Result<Option<Received<T>>, BusError> {
        let mut newest = None;
        while let Some(message) = self.receive()? {
            newest = Some(message);
        }
        Ok(newest)
    }

    /// Messages missed so far, from gaps in the sequence numbers.
    pub fn gaps(&self) -> u64 {
        self.gaps
    }
}

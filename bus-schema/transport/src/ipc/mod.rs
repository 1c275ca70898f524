//! iceoryx2 backend (feature `ipc`): shared memory between processes on one host.
//!
//! Each topic is one `[u8]` publish-subscribe service. Wake-ups go through event
//! services. Every topic has a **family** ([`wake_family`], the topic's parent path:
//! `cvt/<swarm>/robot` for every robot, `cvt/<swarm>/sensor` for every sensor,
//! `cvt/<swarm>` for the light), and a robot's or a tile's topic also has its own
//! ([`own_wake`]). A publisher notifies both with the topic's own event id
//! ([`wake_event_id`]) after every send. A subscriber listens to the family, or, with
//! [`IpcConfig::wake_per_topic`], to the topics' own services: an agent that hears 32
//! robots and 9 sensors so polls 3 sockets instead of 42, and one that hears a dozen
//! robots of 200 is woken by those only. [`IpcTransport::receive`] blocks in `ppoll(2)`
//! on the listener sockets, then takes samples only from the topics whose ids fired.
//! A zero timeout polls shared memory
//! only (no system call unless samples arrived since the last poll), which is what a
//! busy-waiting latency benchmark needs.
//!
//! Before it sleeps, a blocking `receive` gives up the CPU once (`sched_yield(2)`,
//! [`IpcConfig::yield_before_blocking`]) and looks again. On a host with more agents than
//! cores the frames an agent waits for are mostly published by the processes runnable at
//! that moment: after the yield it finds them without having slept, so their publishers'
//! notifications find it awake and wake nobody. Waking a sleeping process is most of
//! what a notification costs. With nothing else runnable the yield returns at once; with
//! others runnable it may take a scheduler slice, by which a receive can outlast its
//! timeout once.
//!
//! Sizing: the **creator of a service fixes its QoS**, and an opener that explicitly asks
//! for more fails. Every process of a swarm must therefore use the same [`IpcConfig`]
//! (same `swarm_size`, `buffer_depth`, `max_frame_len`). Ports per service are
//! `swarm_size + IPC_SPARE_PORTS`, so `swarm_size` counts every process on the bus
//! (robots, sensors, observers), except the publishers of a topic owned by one robot or
//! sensor ([`owned_by_one`]): exactly one. Payloads use `AllocationStrategy::Static` with
//! `initial_max_slice_len = max_frame_len`: dynamic reallocation multiplies the shared
//! memory footprint (about 20x at 50 robots, see BUS_NOTES).
//!
//! Late joiners: history depth 1 is delivered by the *publisher* when it next updates its
//! connections, which this backend does on every `publish`, `receive` and
//! `has_subscribers` call, notifying new subscribers so they wake.
//!
//! Crash leftovers: the resources of dead nodes (processes that died without cleaning up)
//! are removed when they are in the way: when opening a service or creating a port
//! fails, the endpoint removes every dead node and, if there was one, tries once more (a
//! restarted robot so gets its topic's one publisher port back). Listing the nodes reads
//! every node of the prefix. Until a dead node is in the way its ports stay: its
//! subscribers count in `has_subscribers` and receive frames. Children must be reaped
//! (`wait`ed) or their lock files keep them alive.
//!
//! Signals: the node is created with `SignalHandlingMode::Disabled`; the
//! process handles SIGINT/SIGTERM itself.
//!
//! Its files on disk (the prefix rule, the config, dead nodes' and a prefix's leftovers)
//! are in `ipc/files.rs`, the wake-up rules (which event service and id a topic wakes,
//! reading a listener, sleeping in `ppoll`, yielding) in `ipc/wake.rs`; their public
//! items are re-exported here.
//!
//! Why one long file: one backend, whose services, listeners and wake-up sweep share its
//! private state (about 760 lines, a fifth of them docs; the tests are in `ipc/tests.rs`).

use std::collections::{BTreeMap, HashMap};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::transport::{ReceivedFrame, Transport, TransportError, TransportStats};
use bus_schema::codec::MAX_FRAME_LEN;
use bus_schema::topic::Topic;

mod files;
mod wake;

pub use files::{
    EXPIRED_CONNECTIONS, IpcPrefixError, IpcRootError, MAX_PREFIX_LEN, MAX_ROOT_LEN, TMPFS_ROOT, configured_root,
    iceoryx2_config, leftover_file_names, remove_dead_nodes, remove_prefix_leftovers, remove_prefix_leftovers_with,
    root_dir, root_dir_on_tmpfs, validate_prefix, validate_root,
};
use wake::{WakeFamily, take_notifications, wait_for_events, yield_cpu};
pub use wake::{own_wake, owned_by_one, wake_event_id, wake_family};

use crate::transport::POLLED_EVERY;

const BACKEND: &str = "iceoryx2";

/// Quietens iceoryx2's own logger to errors, unless `IOX2_LOG_LEVEL` says otherwise: a
/// process calls it once at start, before its first iceoryx2 node.
pub fn quiet_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Ports (publishers, subscribers, nodes) each service allows beyond `swarm_size`, for
/// observers, probes and a restarting process whose old port is not yet cleaned up.
pub const IPC_SPARE_PORTS: usize = 8;

/// Subscriptions up to which a zero-timeout `receive` looks at every one in shared memory
/// instead of asking the kernel which fired. A look walks every publisher slot of the
/// service; in a `perf` profile of 32 agents with 41 subscriptions each, looking at all of
/// them after every round was the agents' largest single cost.
pub const SCAN_SUBSCRIPTIONS: usize = 4;

/// Frames buffered per connection on a topic of many speakers (a tile's beacons): each
/// beacon is superseded by the robot's next, so only the newest few matter, and the
/// service has a publisher slot per process of the swarm.
pub const MANY_SPEAKERS_BUFFER: usize = 4;

/// Settings of the iceoryx2 backend. Must be identical in every process of a swarm.
///
/// Deserialises from TOML/JSON with kebab-case keys; missing keys take the defaults of
/// [`IpcConfig::default`] (`swarm-size = 64`, `buffer-depth = 32`, ...).
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct IpcConfig {
    /// Processes expected on the bus (robots + sensors + observers). Default 64.
    pub swarm_size: usize,
    /// Frames buffered per publisher->subscriber connection; older ones are overwritten.
    /// Default 32: how far a subscriber may fall behind a publisher, e.g. an observer
    /// descheduled for 30 ms while agents run rounds of 3.5 ms as fast as they can (4 lost
    /// a pose under a loaded test run). Frames are small: at 50 robots all-to-all, 32
    /// costs 11.7 MB of `/dev/shm` against 11.3 MB for 4 (`bus-probe layout`).
    pub buffer_depth: usize,
    /// Largest frame, bytes. Default [`MAX_FRAME_LEN`].
    pub max_frame_len: usize,
    /// iceoryx2 `global.prefix` for every file this process creates; processes with
    /// different prefixes never see each other (isolates tests and runs). `None` keeps
    /// iceoryx2's default (`iox2_`). At most ~40 bytes of `[A-Za-z0-9_.-]`.
    pub prefix: Option<String>,
    /// iceoryx2's directory for this process's files (`global.root-path`: port and
    /// service tags, node monitors, event sockets), e.g. [`TMPFS_ROOT`]. `None` keeps
    /// iceoryx2's config (default `/tmp/iceoryx2`). Processes with different directories
    /// never see each other.
    pub root: Option<std::path::PathBuf>,
    /// Node name shown by iceoryx2 tools, e.g. `robot-7`.
    pub node_name: String,
    /// Listen for robot and tile topics on their own event services ([`own_wake`])
    /// instead of their family's: for an endpoint that hears only some robots (an agent
    /// with a communication range), which a family would wake on every robot's pose.
    /// Default false. Publishers notify both, so endpoints of a swarm may differ.
    pub wake_per_topic: bool,
    /// Give up the CPU once before a blocking `receive` sleeps, and look again (see the
    /// module docs). Default true; off, a receive with nothing to take sleeps at once.
    pub yield_before_blocking: bool,
}

impl IpcConfig {
    /// Defaults for a swarm of `swarm_size` processes.
    #[must_use]
    pub fn new(swarm_size: usize) -> Self {
        IpcConfig {
            swarm_size,
            buffer_depth: 32,
            max_frame_len: MAX_FRAME_LEN,
            prefix: None,
            root: None,
            node_name: "cvt".to_owned(),
            wake_per_topic: false,
            yield_before_blocking: true,
        }
    }

    fn ports(&self) -> usize {
        self.swarm_size + IPC_SPARE_PORTS
    }

    /// Largest wake event id: one per port, so the robot and sensor ids of a swarm of
    /// this size map to distinct ids.
    fn max_event_id(&self) -> usize {
        self.ports()
    }
}

impl Default for IpcConfig {
    fn default() -> Self {
        IpcConfig::new(bus_schema::topic::DEFAULT_SWARM_SIZE)
    }
}

/// Every frame's user header: its publisher's sequence (1, 2, ...), so a subscriber
/// counts the frames safe overflow overwrote before it read them.
type FrameHeader = u64;

struct IpcPublisher {
    pubsub: PubSubFactory<ipc::Service, [u8], FrameHeader>,
    publisher: Publisher<ipc::Service, [u8], FrameHeader>,
    /// The sequence of the next frame (its user header).
    sequence: FrameHeader,
    /// Index into `IpcTransport::families`.
    family: usize,
    /// The topic's own event service ([`own_wake`]), notified too.
    own: Option<usize>,
    event_id: EventId,
    subscribers_seen: usize,
}

struct IpcSubscriber {
    subscriber: Subscriber<ipc::Service, [u8], FrameHeader>,
    /// The last sequence taken from each publisher: a gap is frames overwritten unread.
    last: HashMap<u64, FrameHeader>,
    /// Index into `IpcTransport::families`.
    family: usize,
    event_id: usize,
    /// Subscribed with `subscribe_polled`: no listener wakes for it; every `receive`
    /// looks at it.
    polled: bool,
}

impl IpcSubscriber {
    /// Appends every sample waiting in shared memory (no system call); adds to
    /// `overwritten` the frames a publisher sent that were overwritten before this
    /// subscriber read them (safe overflow), from the gaps in its sequence. The count of
    /// a publisher starts at the first of its frames this subscriber reads.
    fn take_all(
        &mut self,
        topic: &Topic,
        out: &mut Vec<ReceivedFrame>,
        overwritten: &mut u64,
    ) -> Result<(), TransportError> {
        while let Some(sample) = self.subscriber.receive().map_err(|e| io_err("receive", e))? {
            let id = sample.header().publisher_id().value();
            let source = (id as u64) ^ ((id >> 64) as u64);
            let sequence = *sample.user_header();
            match self.last.get(&source) {
                Some(&last) if sequence <= last => {}
                Some(&last) => {
                    *overwritten += sequence - last - 1;
                    self.last.insert(source, sequence);
                }
                None => {
                    self.last.insert(source, sequence);
                }
            }
            out.push(ReceivedFrame { topic: topic.clone(), payload: sample.payload().to_vec(), source });
        }
        Ok(())
    }
}

/// iceoryx2 endpoint: one node, publishers and subscribers per topic, one event service
/// per topic family. Not `Send` (iceoryx2 `ipc` ports are single-threaded): create it on
/// the thread that uses it.
pub struct IpcTransport {
    config: IpcConfig,
    iox_config: iceoryx2::config::Config,
    node: Node<ipc::Service>,
    publishers: HashMap<Topic, IpcPublisher>,
    subscribers: BTreeMap<Topic, IpcSubscriber>,
    /// Every family this process has touched, in first-use order (never shrinks).
    families: Vec<WakeFamily>,
    /// The subscribed topics of each `(family, event id)`: what a fired id is drained from.
    by_event: HashMap<(usize, usize), Vec<Topic>>,
    /// A zero-timeout `receive` took samples without reading their notifications off the
    /// listener sockets; the next zero-timeout `receive` reads them first, so the sockets
    /// of a caller that only ever polls do not fill up.
    notifications_pending: bool,
    /// See [`IpcTransport::wakeups_missed`].
    wakeups_missed: u64,
    /// See [`IpcTransport::dead_nodes_removed`].
    dead_nodes_removed: usize,
    /// When the polled topics were last looked at.
    polled_at: Option<Instant>,
    stats: TransportStats,
}

pub(super) fn start_err(reason: impl std::fmt::Debug) -> TransportError {
    TransportError::Start { backend: BACKEND, reason: format!("{reason:?}") }
}

fn open_err(topic: &Topic, reason: impl std::fmt::Debug) -> TransportError {
    TransportError::Open { backend: BACKEND, topic: topic.to_string(), reason: format!("{reason:?}") }
}

fn io_err(op: &'static str, reason: impl std::fmt::Debug) -> TransportError {
    TransportError::Io { backend: BACKEND, op, reason: format!("{reason:?}") }
}

impl IpcTransport {
    /// Creates this process's node (dead nodes are removed later, if they are in the way:
    /// see the module docs).
    ///
    /// # Errors
    /// [`TransportError::Start`] for a bad prefix or node name, or if iceoryx2 cannot
    /// create its node (permissions on `/tmp/iceoryx2`, `/dev/shm` full).
    pub fn new(config: IpcConfig) -> Result<Self, TransportError> {
        let iox_config = iceoryx2_config(config.prefix.as_deref(), config.root.as_deref())?;
        let name = NodeName::new(&config.node_name).map_err(start_err)?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&iox_config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(start_err)?;
        Ok(IpcTransport {
            config,
            iox_config,
            node,
            publishers: HashMap::new(),
            subscribers: BTreeMap::new(),
            families: Vec::new(),
            by_event: HashMap::new(),
            notifications_pending: false,
            wakeups_missed: 0,
            dead_nodes_removed: 0,
            polled_at: None,
            stats: TransportStats::default(),
        })
    }

    /// The configuration this endpoint was created with.
    pub fn config(&self) -> &IpcConfig {
        &self.config
    }

    /// The iceoryx2 configuration in use (prefix applied).
    pub fn iceoryx2_config(&self) -> &iceoryx2::config::Config {
        &self.iox_config
    }

    fn service_name(topic: &Topic) -> Result<ServiceName, TransportError> {
        ServiceName::new(topic.as_str()).map_err(|e| open_err(topic, e))
    }

    /// Frames buffered per connection on `topic`: the configured depth, at most
    /// [`MANY_SPEAKERS_BUFFER`] on a topic of many speakers.
    fn buffer_depth(&self, topic: &Topic) -> usize {
        if owned_by_one(topic) { self.config.buffer_depth } else { self.config.buffer_depth.min(MANY_SPEAKERS_BUFFER) }
    }

    fn open_pubsub(&self, topic: &Topic) -> Result<PubSubFactory<ipc::Service, [u8], FrameHeader>, TransportError> {
        let n = self.config.ports();
        let publishers = if owned_by_one(topic) { 1 } else { n };
        let service = self
            .node
            .service_builder(&Self::service_name(topic)?)
            .publish_subscribe::<[u8]>()
            .user_header::<FrameHeader>()
            .max_publishers(publishers)
            .max_subscribers(n)
            .max_nodes(n)
            .subscriber_max_buffer_size(self.buffer_depth(topic))
            .subscriber_max_borrowed_samples(1)
            .history_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| open_err(topic, e))?;
        // An opener asking for fewer publishers than the creator allowed is let in: a
        // robot's topic made by another process with room for more speakers is refused.
        let allowed = service.static_config().max_publishers();
        if allowed != publishers {
            return Err(open_err(
                topic,
                format!("the service allows {allowed} publishers, this swarm {publishers}: another process made it"),
            ));
        }
        Ok(service)
    }

    /// [`Transport::advertise`], once: see [`Self::open_removing_dead_nodes`].
    fn advertise_now(&mut self, topic: &Topic) -> Result<(), TransportError> {
        if self.publishers.contains_key(topic) {
            return Ok(());
        }
        let family = self.family_index(wake_family(topic));
        let pubsub = self.open_pubsub(topic)?;
        let publisher = pubsub
            .publisher_builder()
            .initial_max_slice_len(self.config.max_frame_len)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| open_err(topic, e))?;
        if self.families[family].notifier.is_none() {
            let notifier =
                self.open_event(wake_family(topic))?.notifier_builder().create().map_err(|e| open_err(topic, e))?;
            self.families[family].notifier = Some(notifier);
        }
        let own = match own_wake(topic) {
            Some(name) => {
                let own = self.family_index(name);
                if self.families[own].notifier.is_none() {
                    let notifier =
                        self.open_event(name)?.notifier_builder().create().map_err(|e| open_err(topic, e))?;
                    self.families[own].notifier = Some(notifier);
                }
                Some(own)
            }
            None => None,
        };
        let event_id = EventId::new(wake_event_id(topic, self.config.max_event_id()));
        self.publishers.insert(
            topic.clone(),
            IpcPublisher { pubsub, publisher, sequence: 0, family, own, event_id, subscribers_seen: 0 },
        );
        Ok(())
    }

    fn open_event(
        &self,
        family: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, TransportError> {
        let n = self.config.ports();
        let fail = |e: &dyn std::fmt::Debug| TransportError::Open {
            backend: BACKEND,
            topic: format!("{family} (wake-up events)"),
            reason: format!("{e:?}"),
        };
        self.node
            .service_builder(&ServiceName::new(family).map_err(|e| fail(&e))?)
            .event()
            .max_notifiers(n)
            .max_listeners(n)
            .max_nodes(n)
            .event_id_max_value(self.config.max_event_id())
            .open_or_create()
            .map_err(|e| fail(&e))
    }

    /// The index of `family` in `families`, added if new.
    fn family_index(&mut self, family: &str) -> usize {
        if let Some(i) = self.families.iter().position(|f| f.name == family) {
            return i;
        }
        self.families.push(WakeFamily { name: family.to_owned(), notifier: None, listener: None });
        self.families.len() - 1
    }

    fn notify(&self, family: usize, id: EventId) -> Result<(), TransportError> {
        match self.families.get(family).and_then(|f| f.notifier.as_ref()) {
            Some(n) => n.notify_with_custom_event_id(id).map(|_| ()).map_err(|e| io_err("notify", e)),
            None => Ok(()),
        }
    }

    /// Lets every publisher connect to new subscribers (delivering history) and wakes them.
    fn update_publishers(&mut self) -> Result<(), TransportError> {
        let mut wake = Vec::new();
        for p in self.publishers.values_mut() {
            p.publisher.update_connections().map_err(|e| io_err("update_connections", e))?;
            let now = p.pubsub.dynamic_config().number_of_subscribers();
            if now > p.subscribers_seen {
                wake.push((p.family, p.own, p.event_id));
            }
            p.subscribers_seen = now;
        }
        for (family, own, id) in wake {
            self.notify(family, id)?;
            if let Some(own) = own {
                self.notify(own, id)?;
            }
        }
        Ok(())
    }

    /// Subscribes to `topic`; a woken (not `polled`) subscription also gets its family's
    /// listener. A topic subscribed both ways is woken.
    fn subscribe_as(&mut self, topic: &Topic, polled: bool) -> Result<(), TransportError> {
        let wake = own_wake(topic).filter(|_| self.config.wake_per_topic).unwrap_or_else(|| wake_family(topic));
        let family = self.family_index(wake);
        let event_id = wake_event_id(topic, self.config.max_event_id());
        // Made before the subscriber, so it hears the first frame's notification; kept
        // only once the subscription is made.
        let listener = if !polled && self.families[family].listener.is_none() {
            Some(self.open_event(wake)?.listener_builder().create().map_err(|e| open_err(topic, e))?)
        } else {
            None
        };
        if let Some(s) = self.subscribers.get_mut(topic) {
            if listener.is_some() {
                self.families[family].listener = listener;
            }
            if s.polled && !polled {
                s.polled = false;
                self.by_event.entry((family, event_id)).or_default().push(topic.clone());
            }
            return Ok(());
        }
        let subscriber = self
            .open_pubsub(topic)?
            .subscriber_builder()
            .buffer_size(self.buffer_depth(topic))
            .history_request(1)
            .create()
            .map_err(|e| open_err(topic, e))?;
        if listener.is_some() {
            self.families[family].listener = listener;
        }
        self.subscribers
            .insert(topic.clone(), IpcSubscriber { subscriber, last: HashMap::new(), family, event_id, polled });
        if !polled {
            self.by_event.entry((family, event_id)).or_default().push(topic.clone());
        }
        Ok(())
    }

    /// Listener sockets in family order (the order of `ready` in [`wait_for_events`]).
    fn listeners(&self) -> impl Iterator<Item = (usize, &Listener<ipc::Service>)> {
        self.families.iter().enumerate().filter_map(|(i, f)| f.listener.as_ref().map(|l| (i, l)))
    }

    /// Reads the notifications of the families `ready` marks (one non-blocking `recvfrom`
    /// each, which collects the ids that fired), then takes every available sample of the
    /// topics with those ids. Notifications first: a sample that lands after its
    /// notification was read is still taken by this drain (its own notification then wakes
    /// a later `ppoll` for nothing), so a following `ppoll` never sleeps on a sample
    /// already queued. Topics whose id did not fire are not touched; polled topics are
    /// always looked at.
    ///
    /// Polled topics are looked at when `polled` is true (see [`POLLED_EVERY`]).
    fn drain_ready(
        &mut self,
        ready: &[bool],
        polled: bool,
        out: &mut Vec<ReceivedFrame>,
    ) -> Result<usize, TransportError> {
        let mut fired: Vec<(usize, usize)> = Vec::new();
        for ((family, listener), _) in self.listeners().zip(ready).filter(|(_, r)| **r) {
            take_notifications(listener, |id| fired.push((family, id)))?;
        }
        fired.sort_unstable();
        fired.dedup();
        let before = out.len();
        let mut overwritten = 0;
        for topic in fired.iter().filter_map(|key| self.by_event.get(key)).flatten() {
            let Some(s) = self.subscribers.get_mut(topic) else { continue };
            s.take_all(topic, out, &mut overwritten)?;
        }
        if polled {
            for (topic, s) in self.subscribers.iter_mut().filter(|(_, s)| s.polled) {
                s.take_all(topic, out, &mut overwritten)?;
            }
        }
        self.stats.frames_overflowed += overwritten;
        self.stats.count_received(&out[before..]);
        Ok(out.len() - before)
    }

    /// A receive that timed out looks at every subscription and re-arms every listener:
    /// the safety net under the wake-ups. Frames found here arrived without a wake-up
    /// that reached this endpoint; they are delivered (late by at most the caller's
    /// timeout) and counted in [`IpcTransport::wakeups_missed`]. Without it, a
    /// 50-process all-to-all `bus-probe layout` run hung once in four (a member never
    /// heard every neighbour; the cause was not found), so a wake-up lost by a path not
    /// understood yet costs at most the caller's timeout, not the run.
    fn sweep(&mut self, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        for (_, listener) in self.listeners() {
            take_notifications(listener, |_| {})?;
        }
        let n = self.take_samples(out)?;
        if n > 0 {
            self.wakeups_missed += 1;
            tracing::debug!(frames = n, "frames found by the timeout sweep, without a wake-up");
        }
        Ok(n)
    }

    /// Whether the polled topics are due a look ([`POLLED_EVERY`] since the last), and
    /// if so notes the look.
    // The monotonic clock paces the looks; it synchronises nothing.
    #[allow(clippy::disallowed_methods)]
    fn polled_due(&mut self) -> bool {
        let now = Instant::now();
        let due = self.polled_at.is_none_or(|at| now.duration_since(at) >= POLLED_EVERY);
        if due {
            self.polled_at = Some(now);
        }
        due
    }

    /// Receives that timed out and still found frames (a wake-up did not arrive).
    pub fn wakeups_missed(&self) -> u64 {
        self.wakeups_missed
    }

    /// Dead nodes this endpoint removed because a service or port could not be opened.
    pub fn dead_nodes_removed(&self) -> usize {
        self.dead_nodes_removed
    }

    /// Runs `open`; if it fails to open a service or port, removes the dead nodes (whose
    /// ports and node slots may be what is missing) and runs `open` once more, also when
    /// another process removed them first. A failure to list the nodes is logged and the
    /// first error returned. `open` stores nothing until it has made what it opens.
    fn open_removing_dead_nodes(
        &mut self,
        open: impl Fn(&mut Self) -> Result<(), TransportError>,
    ) -> Result<(), TransportError> {
        match open(self) {
            Err(e @ TransportError::Open { .. }) => {
                match remove_dead_nodes(&self.iox_config) {
                    Ok(removed) => {
                        tracing::info!(removed, error = %e, "removed dead iceoryx2 nodes, opening again");
                        self.dead_nodes_removed += removed;
                    }
                    Err(list) => {
                        tracing::warn!(error = %list, "could not list the iceoryx2 nodes");
                        return Err(e);
                    }
                }
                open(self)
            }
            other => other,
        }
    }

    /// Takes every available sample from shared memory: no system call.
    fn take_samples(&mut self, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        let before = out.len();
        let mut overwritten = 0;
        for (topic, s) in &mut self.subscribers {
            s.take_all(topic, out, &mut overwritten)?;
        }
        self.stats.frames_overflowed += overwritten;
        self.stats.count_received(&out[before..]);
        Ok(out.len() - before)
    }

    /// `receive` with a zero timeout. With at most [`SCAN_SUBSCRIPTIONS`] subscriptions it
    /// looks at their shared memory directly: no system call when nothing arrived, so a
    /// caller spinning on it (a latency benchmark) sees the transport's own latency.
    /// Notifications of the samples it takes stay on the sockets until the next
    /// zero-timeout call (off the path of the sample that follows) or the next blocking
    /// one, which finds them readable with its first, zero-timeout `ppoll`. With more
    /// subscriptions one `ppoll` that does not block and a drain of the families that
    /// fired cost less than looking at every subscription. Publishers' connections are
    /// updated as in every `receive` (no system call when the set of subscribers is
    /// unchanged).
    fn poll_now(&mut self, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        self.update_publishers()?;
        if self.subscribers.len() > SCAN_SUBSCRIPTIONS {
            let mut ready = Vec::with_capacity(self.families.len());
            wait_for_events(self.listeners().map(|(_, l)| l), Duration::ZERO, &mut ready)?;
            let polled = self.polled_due();
            return self.drain_ready(&ready, polled, out);
        }
        if self.notifications_pending {
            for (_, listener) in self.listeners() {
                take_notifications(listener, |_| {})?;
            }
            self.notifications_pending = false;
        }
        let n = self.take_samples(out)?;
        self.notifications_pending = n > 0;
        Ok(n)
    }
}

impl Transport for IpcTransport {
    fn advertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.open_removing_dead_nodes(|t| t.advertise_now(topic))
    }

    fn publish(&mut self, topic: &Topic, frame: &[u8]) -> Result<(), TransportError> {
        if frame.len() > self.config.max_frame_len {
            return Err(TransportError::FrameTooLarge { len: frame.len(), max: self.config.max_frame_len });
        }
        let p =
            self.publishers.get_mut(topic).ok_or_else(|| TransportError::NotAdvertised { topic: topic.to_string() })?;
        let mut sample = p.publisher.loan_slice_uninit(frame.len()).map_err(|e| io_err("publish", e))?;
        p.sequence += 1;
        *sample.user_header_mut() = p.sequence;
        sample.write_from_slice(frame).send().map_err(|e| io_err("publish", e))?;
        p.subscribers_seen = p.pubsub.dynamic_config().number_of_subscribers();
        let (family, own, id) = (p.family, p.own, p.event_id);
        self.notify(family, id)?;
        if let Some(own) = own {
            self.notify(own, id)?;
        }
        self.stats.count_sent(frame.len());
        Ok(())
    }

    /// The publisher's port goes, and its data segment (the topic's history of this
    /// endpoint) with it; the family's notifier stays for the other topics.
    fn unadvertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.publishers.remove(topic);
        Ok(())
    }

    fn subscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.open_removing_dead_nodes(|t| t.subscribe_as(topic, false))
    }

    fn subscribe_polled(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.open_removing_dead_nodes(|t| t.subscribe_as(topic, true))
    }

    fn unsubscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        let Some(s) = self.subscribers.remove(topic) else { return Ok(()) };
        if let Some(topics) = self.by_event.get_mut(&(s.family, s.event_id)) {
            topics.retain(|t| t != topic);
        }
        if !self.subscribers.values().any(|o| o.family == s.family && !o.polled) {
            self.families[s.family].listener = None;
        }
        Ok(())
    }

    fn has_subscribers(&mut self, topic: &Topic) -> Result<bool, TransportError> {
        self.update_publishers()?;
        Ok(self.publishers.get(topic).is_some_and(|p| p.pubsub.dynamic_config().number_of_subscribers() > 0))
    }

    // Runtime module: the receive deadline needs the monotonic clock, and with no
    // subscription there is nothing to block on but time.
    #[allow(clippy::disallowed_methods)]
    fn receive(&mut self, timeout: Duration, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        if timeout.is_zero() {
            return self.poll_now(out);
        }
        let deadline = Instant::now().checked_add(timeout);
        self.update_publishers()?;
        if self.listeners().next().is_none() {
            // Nothing can wake this endpoint: only polled topics (or none) are subscribed.
            let n = self.drain_ready(&[], true, out)?;
            if n > 0 {
                return Ok(n);
            }
            std::thread::sleep(timeout);
            return self.drain_ready(&[], true, out);
        }
        // First look without blocking (what is already there), then, once, yield the CPU
        // and look again, then block until a listener fires or the deadline passes.
        let mut left = Duration::ZERO;
        let mut may_yield = self.config.yield_before_blocking;
        let mut after_yield = false;
        let mut ready = Vec::with_capacity(self.families.len());
        loop {
            wait_for_events(self.listeners().map(|(_, l)| l), left, &mut ready)?;
            let polled = self.polled_due();
            let n = self.drain_ready(&ready, polled, out)?;
            if n > 0 {
                if after_yield {
                    self.stats.found_after_yield += 1;
                }
                return Ok(n);
            }
            if std::mem::take(&mut may_yield) {
                yield_cpu();
                self.stats.yields += 1;
                after_yield = true;
                continue;
            }
            after_yield = false;
            let now = Instant::now();
            left = match deadline {
                Some(d) if d > now => d - now,
                Some(_) => return self.sweep(out),
                None => Duration::from_secs(3600),
            };
            // Polled topics skipped by this look are looked at when they fall due.
            if let Some(at) = self.polled_at
                && self.subscribers.values().any(|s| s.polled)
            {
                left = left.min((at + POLLED_EVERY).saturating_duration_since(now));
            }
        }
    }

    fn stats(&self) -> TransportStats {
        self.stats
    }
}

#[cfg(test)]
mod tests;

//! iceoryx2 backend (feature `ipc`): shared memory between processes on one host.
//!
//! Each topic is one `[u8]` publish-subscribe service plus an event service of the same
//! name; a publisher notifies after every send and [`IpcTransport::receive`] blocks in
//! `ppoll(2)` on the listener sockets of its subscribed topics, so nothing spins. A zero
//! timeout polls shared memory only (no system call unless samples arrived since the last
//! poll), which is what a busy-waiting latency benchmark needs.
//!
//! Sizing: the **creator of a service fixes its QoS**, and an opener that explicitly asks
//! for more fails. Every process of a swarm must therefore use the same [`IpcConfig`]
//! (same `swarm_size`, `buffer_depth`, `max_frame_len`). Ports per service are
//! `swarm_size + IPC_SPARE_PORTS`, so `swarm_size` counts every process on the bus
//! (robots, sensors, observers). Payloads use `AllocationStrategy::Static` with
//! `initial_max_slice_len = max_frame_len`: dynamic reallocation multiplies the shared
//! memory footprint (about 20x at 50 robots, see BUS_NOTES).
//!
//! Late joiners: history depth 1 is delivered by the *publisher* when it next updates its
//! connections, which this backend does on every `publish`, `receive` and
//! `has_subscribers` call, notifying new subscribers so they wake.
//!
//! Crash leftovers: [`IpcTransport::new`] removes the resources of dead nodes (processes
//! that died without cleaning up) before it creates its own node. Children must be reaped
//! (`wait`ed) or their lock files keep them alive.
//!
//! Signals: the node is created with `SignalHandlingMode::Disabled`; the
//! process handles SIGINT/SIGTERM itself.

use std::collections::{BTreeMap, HashMap};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::codec::MAX_FRAME_LEN;
use crate::topic::Topic;
use crate::transport::{ReceivedFrame, Transport, TransportError, TransportStats};

const BACKEND: &str = "iceoryx2";

/// Ports (publishers, subscribers, nodes) each service allows beyond `swarm_size`, for
/// observers, probes and a restarting process whose old port is not yet cleaned up.
pub const IPC_SPARE_PORTS: usize = 8;

/// Settings of the iceoryx2 backend. Must be identical in every process of a swarm.
///
/// Deserialises from TOML/JSON with kebab-case keys; missing keys take the defaults of
/// [`IpcConfig::default`] (`swarm-size = 64`, `buffer-depth = 4`, ...).
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct IpcConfig {
    /// Processes expected on the bus (robots + sensors + observers). Default 64.
    pub swarm_size: usize,
    /// Frames buffered per publisher->subscriber connection; older ones are overwritten.
    /// Default 4.
    pub buffer_depth: usize,
    /// Largest frame, bytes. Default [`MAX_FRAME_LEN`].
    pub max_frame_len: usize,
    /// iceoryx2 `global.prefix` for every file this process creates; processes with
    /// different prefixes never see each other (isolates tests and runs). `None` keeps
    /// iceoryx2's default (`iox2_`). At most ~40 bytes of `[A-Za-z0-9_.-]`.
    pub prefix: Option<String>,
    /// Node name shown by iceoryx2 tools, e.g. `robot-7`.
    pub node_name: String,
}

impl IpcConfig {
    /// Defaults for a swarm of `swarm_size` processes.
    #[must_use]
    pub fn new(swarm_size: usize) -> Self {
        IpcConfig {
            swarm_size,
            buffer_depth: 4,
            max_frame_len: MAX_FRAME_LEN,
            prefix: None,
            node_name: "cvt".to_owned(),
        }
    }

    fn ports(&self) -> usize {
        self.swarm_size + IPC_SPARE_PORTS
    }
}

impl Default for IpcConfig {
    fn default() -> Self {
        IpcConfig::new(64)
    }
}

struct IpcPublisher {
    pubsub: PubSubFactory<ipc::Service, [u8], ()>,
    publisher: Publisher<ipc::Service, [u8], ()>,
    notifier: Notifier<ipc::Service>,
    subscribers_seen: usize,
}

struct IpcSubscriber {
    subscriber: Subscriber<ipc::Service, [u8], ()>,
    listener: Listener<ipc::Service>,
}

/// iceoryx2 endpoint: one node, publishers and subscribers per topic. Not `Send`
/// (iceoryx2 `ipc` ports are single-threaded): create it on the thread that uses it.
pub struct IpcTransport {
    config: IpcConfig,
    iox_config: iceoryx2::config::Config,
    node: Node<ipc::Service>,
    publishers: HashMap<Topic, IpcPublisher>,
    subscribers: BTreeMap<Topic, IpcSubscriber>,
    /// A zero-timeout `receive` took samples without reading their notifications off the
    /// listener sockets; the next zero-timeout `receive` reads them first.
    notifications_pending: bool,
    stats: TransportStats,
}

fn start_err(reason: impl std::fmt::Debug) -> TransportError {
    TransportError::Start { backend: BACKEND, reason: format!("{reason:?}") }
}

fn open_err(topic: &Topic, reason: impl std::fmt::Debug) -> TransportError {
    TransportError::Open { backend: BACKEND, topic: topic.to_string(), reason: format!("{reason:?}") }
}

fn io_err(op: &'static str, reason: impl std::fmt::Debug) -> TransportError {
    TransportError::Io { backend: BACKEND, op, reason: format!("{reason:?}") }
}

/// The iceoryx2 config for `prefix` (the global config, prefix replaced).
///
/// # Errors
/// [`TransportError::Start`] if the prefix is not a valid file name.
pub fn iceoryx2_config(prefix: Option<&str>) -> Result<iceoryx2::config::Config, TransportError> {
    let mut cfg = iceoryx2::config::Config::global_config().clone();
    if let Some(p) = prefix {
        cfg.global.prefix = FileName::new(p.as_bytes()).map_err(start_err)?;
    }
    Ok(cfg)
}

/// Removes the resources of every dead node under `cfg`; returns how many it removed.
///
/// # Errors
/// [`TransportError::Start`] if the node list cannot be read.
pub fn remove_dead_nodes(cfg: &iceoryx2::config::Config) -> Result<usize, TransportError> {
    let mut removed = 0;
    Node::<ipc::Service>::list(cfg, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => removed += 1,
                Err(e) => tracing::warn!(error = ?e, "could not remove a dead iceoryx2 node"),
            }
        }
        CallbackProgression::Continue
    })
    .map_err(start_err)?;
    Ok(removed)
}

/// Deletes the files iceoryx2 leaves in `/dev/shm` for `prefix` after every process of
/// it has ended (one 16-byte `global_mgmt` object per prefix survives a clean run).
/// Returns how many files it removed. Call it only when no process uses `prefix`, e.g. at
/// the end of a test or a benchmark with a prefix of its own.
///
/// # Errors
/// The I/O error if `/dev/shm` cannot be listed; files that vanish meanwhile are ignored.
pub fn remove_prefix_leftovers(prefix: &str) -> std::io::Result<usize> {
    if prefix.is_empty() {
        return Ok(0);
    }
    let mut removed = 0;
    for entry in std::fs::read_dir("/dev/shm")?.flatten() {
        if entry.file_name().to_string_lossy().starts_with(prefix) && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    Ok(removed)
}

impl IpcTransport {
    /// Cleans up dead nodes and creates this process's node.
    ///
    /// # Errors
    /// [`TransportError::Start`] for a bad prefix or node name, or if iceoryx2 cannot
    /// create its node (permissions on `/tmp/iceoryx2`, `/dev/shm` full).
    pub fn new(config: IpcConfig) -> Result<Self, TransportError> {
        let iox_config = iceoryx2_config(config.prefix.as_deref())?;
        let removed = remove_dead_nodes(&iox_config)?;
        if removed > 0 {
            tracing::info!(removed, "removed stale iceoryx2 nodes");
        }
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
            notifications_pending: false,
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

    fn open_pubsub(&self, topic: &Topic) -> Result<PubSubFactory<ipc::Service, [u8], ()>, TransportError> {
        let n = self.config.ports();
        self.node
            .service_builder(&Self::service_name(topic)?)
            .publish_subscribe::<[u8]>()
            .max_publishers(n)
            .max_subscribers(n)
            .max_nodes(n)
            .subscriber_max_buffer_size(self.config.buffer_depth)
            .subscriber_max_borrowed_samples(1)
            .history_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| open_err(topic, e))
    }

    fn open_event(
        &self,
        topic: &Topic,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, TransportError> {
        let n = self.config.ports();
        self.node
            .service_builder(&Self::service_name(topic)?)
            .event()
            .max_notifiers(n)
            .max_listeners(n)
            .max_nodes(n)
            .open_or_create()
            .map_err(|e| open_err(topic, e))
    }

    /// Lets every publisher connect to new subscribers (delivering history) and wakes them.
    fn update_publishers(&mut self) -> Result<(), TransportError> {
        for p in self.publishers.values_mut() {
            p.publisher.update_connections().map_err(|e| io_err("update_connections", e))?;
            let now = p.pubsub.dynamic_config().number_of_subscribers();
            if now > p.subscribers_seen {
                p.notifier.notify().map_err(|e| io_err("notify", e))?;
            }
            p.subscribers_seen = now;
        }
        Ok(())
    }

    /// Reads pending notifications off the listener sockets (one non-blocking `recvfrom`
    /// each), then takes every available sample. Notifications first: a sample that lands
    /// after its notification was read is still taken by this drain, so a following
    /// `ppoll` never sleeps on a sample already queued.
    fn drain(&mut self, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        self.clear_notifications()?;
        self.take_samples(out)
    }

    fn clear_notifications(&mut self) -> Result<(), TransportError> {
        for s in self.subscribers.values() {
            s.listener.try_wait(|_| {}).map_err(|e| io_err("receive", e))?;
        }
        self.notifications_pending = false;
        Ok(())
    }

    /// Takes every available sample from shared memory: no system call.
    fn take_samples(&mut self, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        let before = out.len();
        for (topic, s) in &self.subscribers {
            while let Some(sample) = s.subscriber.receive().map_err(|e| io_err("receive", e))? {
                out.push(ReceivedFrame { topic: topic.clone(), payload: sample.payload().to_vec() });
            }
        }
        self.stats.count_received(&out[before..]);
        Ok(out.len() - before)
    }

    /// `receive` with a zero timeout: a poll without system calls when nothing arrived, so
    /// a caller spinning on it (a latency benchmark) sees the transport's own latency.
    /// Notifications of the samples it takes stay on the sockets until the next zero-timeout
    /// call (off the path of the sample that follows) or the next blocking one, which reads
    /// them before it looks at the samples. Publishers' connections are updated as in
    /// every `receive` (no system call when the set of subscribers is unchanged).
    fn poll_now(&mut self, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        self.update_publishers()?;
        if self.notifications_pending {
            self.clear_notifications()?;
        }
        let n = self.take_samples(out)?;
        if n > 0 {
            self.notifications_pending = true;
        }
        Ok(n)
    }

    /// Blocks in `ppoll(2)` on the listeners' sockets until one is readable or `timeout`
    /// passes. (An iceoryx2 WaitSet does the same with epoll, but its guards borrow the
    /// listeners, so it would have to be rebuilt on every call: one `poll` is cheaper.)
    fn wait_for_events(&self, timeout: Duration) -> Result<(), TransportError> {
        let mut fds: Vec<libc::pollfd> = self
            .subscribers
            .values()
            .map(|s| libc::pollfd {
                // SAFETY: the descriptor is only used by the `ppoll` below, while its
                // owner `s.listener` is alive and borrowed; it is never stored or closed.
                fd: unsafe { s.listener.file_descriptor().native_handle() },
                events: libc::POLLIN,
                revents: 0,
            })
            .collect();
        let ts = libc::timespec {
            tv_sec: libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX),
            tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
        };
        // SAFETY: `fds` points to `fds.len()` initialised pollfd entries, `ts` is a valid
        // timespec, and a null signal mask keeps the current one.
        let rc = unsafe { libc::ppoll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, &ts, std::ptr::null()) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(io_err("receive", e));
            }
        }
        Ok(())
    }
}

impl Transport for IpcTransport {
    fn advertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        if self.publishers.contains_key(topic) {
            return Ok(());
        }
        let pubsub = self.open_pubsub(topic)?;
        let event = self.open_event(topic)?;
        let publisher = pubsub
            .publisher_builder()
            .initial_max_slice_len(self.config.max_frame_len)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| open_err(topic, e))?;
        let notifier = event.notifier_builder().create().map_err(|e| open_err(topic, e))?;
        self.publishers.insert(topic.clone(), IpcPublisher { pubsub, publisher, notifier, subscribers_seen: 0 });
        Ok(())
    }

    fn publish(&mut self, topic: &Topic, frame: &[u8]) -> Result<(), TransportError> {
        if frame.len() > self.config.max_frame_len {
            return Err(TransportError::FrameTooLarge { len: frame.len(), max: self.config.max_frame_len });
        }
        let p =
            self.publishers.get_mut(topic).ok_or_else(|| TransportError::NotAdvertised { topic: topic.to_string() })?;
        let sample = p.publisher.loan_slice_uninit(frame.len()).map_err(|e| io_err("publish", e))?;
        sample.write_from_slice(frame).send().map_err(|e| io_err("publish", e))?;
        p.notifier.notify().map_err(|e| io_err("publish", e))?;
        p.subscribers_seen = p.pubsub.dynamic_config().number_of_subscribers();
        self.stats.count_sent(frame.len());
        Ok(())
    }

    fn subscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        if self.subscribers.contains_key(topic) {
            return Ok(());
        }
        let pubsub = self.open_pubsub(topic)?;
        let event = self.open_event(topic)?;
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(self.config.buffer_depth)
            .history_request(1)
            .create()
            .map_err(|e| open_err(topic, e))?;
        let listener = event.listener_builder().create().map_err(|e| open_err(topic, e))?;
        self.subscribers.insert(topic.clone(), IpcSubscriber { subscriber, listener });
        Ok(())
    }

    fn unsubscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.subscribers.remove(topic);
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
        let mut n = self.drain(out)?;
        while n == 0 {
            let now = Instant::now();
            let left = match deadline {
                Some(d) if d > now => d - now,
                Some(_) => break,
                None => Duration::from_secs(3600),
            };
            if self.subscribers.is_empty() {
                std::thread::sleep(left);
                break;
            }
            self.wait_for_events(left)?;
            n = self.drain(out)?;
        }
        Ok(n)
    }

    fn stats(&self) -> TransportStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ipc_config_reads_kebab_case_and_defaults_the_rest() {
        let c: IpcConfig = serde_json::from_str(r#"{"swarm-size": 200, "prefix": "run7_"}"#).unwrap();
        assert_eq!(c.swarm_size, 200);
        assert_eq!(c.prefix.as_deref(), Some("run7_"));
        assert_eq!(c.buffer_depth, 4);
        assert_eq!(c.max_frame_len, MAX_FRAME_LEN);
        assert!(serde_json::from_str::<IpcConfig>(r#"{"swarm_size": 1}"#).is_err(), "unknown key refused");
    }

    #[test]
    fn ports_per_service_cover_the_swarm_and_spares() {
        // 64 processes + 8 spare ports = 72 publishers, subscribers and nodes per service.
        assert_eq!(IpcConfig::new(64).ports(), 72);
    }
}

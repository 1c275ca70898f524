//! zenoh backend (feature `zenoh`): TCP or TLS (mutual authentication, see
//! `deploy/make-certs.sh`) between processes and hosts.
//!
//! Why one long file: the session's configuration, the latest-value queries and the
//! attachment bookkeeping that keeps them from duplicating live frames are one backend;
//! about 500 lines before the tests.
//!
//! One zenoh session per endpoint, used synchronously through [`zenoh::Wait`] (no tokio
//! runtime of ours). Topic names are used verbatim as key expressions (never wildcards).
//! Subscribers use callbacks that only push into a bounded in-process queue, so
//! zenoh's RX thread never blocks on a slow robot; the oldest frames are dropped first.
//!
//! Latest value for late joiners: every publisher keeps its last frame and serves it from
//! a queryable on the same key; `subscribe` declares the subscriber, then queries the key.
//! Every frame carries a 16-byte attachment `publisher_id: u64 LE, sequence: u64 LE`; the
//! subscriber drops a reply that repeats a frame already taken (and a live frame that
//! repeats the reply), so a query reply never duplicates or reorders live frames. The
//! attachment is a claim, not an identity (see [`crate::acl`]). External
//! subscribers (the Python script) can ignore the attachment: the payload is the frame.
//!
//! Multicast scouting is off unless [`Scouting::Multicast`] is asked for (even if a
//! config file enables it): give `listen`/`connect` endpoints, e.g. a router's
//! `tcp/127.0.0.1:7447`.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::Priority;
use zenoh::query::{ConsolidationMode, QueryTarget, Queryable};

use crate::inbox::{Inbox, Wake};
use crate::memory::DEFAULT_INBOX_CAPACITY;
use crate::transport::{ReceivedFrame, Transport, TransportError, TransportStats};
use bus_schema::topic::{Topic, TopicKind};

const BACKEND: &str = "zenoh";

/// zenoh session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ZenohMode {
    /// Peer (default): connects to peers directly; peers do not relay for each other.
    #[default]
    Peer,
    /// Client: talks only through the router it connects to (star topology, many robots).
    Client,
    /// Router: routes for clients (a launcher or test can host one in-process).
    Router,
}

/// A zenoh mode name that is not `peer`, `client` or `router`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown zenoh mode {0:?}: expected peer, client or router")]
pub struct ZenohModeParseError(String);

impl std::str::FromStr for ZenohMode {
    type Err = ZenohModeParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "peer" => Ok(ZenohMode::Peer),
            "client" => Ok(ZenohMode::Client),
            "router" => Ok(ZenohMode::Router),
            other => Err(ZenohModeParseError(other.to_owned())),
        }
    }
}

impl ZenohMode {
    /// The name zenoh's configuration uses.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// Whether zenoh looks for peers by UDP multicast.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scouting {
    /// Off (default): only the configured `connect` endpoints and gossip.
    #[default]
    Off,
    /// Multicast scouting on `224.0.0.224:7446` (needs a multicast-capable interface).
    Multicast,
}

/// Settings of the zenoh backend.
///
/// Deserialises from TOML/JSON with kebab-case keys (`mode = "client"`,
/// `connect = ["tcp/10.0.0.1:7447"]`, `config-file`, `scouting = "off"`,
/// `inbox-capacity`, `accept-pending`, `lease-s`); missing keys take the defaults. The liveliness token is set in code.
#[derive(Debug, Clone, PartialEq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct ZenohConfig {
    /// Session mode. Default peer.
    pub mode: ZenohMode,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`. Empty keeps zenoh's (or the
    /// file's) default. Tests pick a free port at run time ([`free_loopback_port`]).
    pub listen: Vec<String>,
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447`.
    pub connect: Vec<String>,
    /// A zenoh json5 config file to start from; the fields above override it.
    pub config_file: Option<PathBuf>,
    /// Multicast scouting. Default off.
    pub scouting: Scouting,
    /// Frames buffered for `receive`, oldest dropped first. 0 means the default (4096).
    pub inbox_capacity: usize,
    /// A liveliness token key to declare for the session's lifetime, e.g. from
    /// [`Topic::alive`]; watchers see it vanish when the process dies.
    #[serde(skip)]
    pub liveliness_token: Option<Topic>,
    /// A router's rate limits on what it sends each client (set in code).
    #[serde(skip)]
    pub rate_limits: Vec<RateLimit>,
    /// Sessions a router lets open at once (`transport/unicast/accept_pending`, zenoh's
    /// default 100): more clients connecting at once than this are refused ("early eof"),
    /// as 40 of 200 agents spawned within a second were. `None` keeps zenoh's (or the
    /// file's).
    pub accept_pending: Option<usize>,
    /// Link lease, seconds (`transport/link/tx/lease`, zenoh's default [`DEFAULT_LEASE_S`]):
    /// a session that hears nothing from the other end of a link this long closes it, and
    /// it sends a keep-alive every quarter of its own lease. Each end judges the other by
    /// the lease the other announced. `None` keeps zenoh's (or the file's).
    pub lease_s: Option<f64>,
    /// Key expressions the session declares to the router as one subscription each, for
    /// all its subscriptions they include (zenoh's `aggregation/subscribers`; set in code):
    /// a robot's to every sensor. A router's work for a subscription grows with the
    /// sessions and the subscribers of its key, so N robots' subscriptions to each of
    /// the same sensors cost it N^3 a sensor at the start.
    #[serde(skip)]
    pub aggregated_subscriptions: Vec<String>,
}

/// zenoh 1.10's link lease, seconds: a peer silent this long is cut off. On a host crowded
/// with processes keep-alives queue behind them, and the harness lengthens it
/// (`harness::process::shared_host_lease_s`).
pub const DEFAULT_LEASE_S: f64 = 10.0;

/// Readings per sensor and round period a router sends each robot: two, so a round holds
/// a reading at most half a period old however its phase falls.
pub const READINGS_PER_ROUND: f64 = 2.0;

/// The readings a second a robot with rounds `retarget_period_s` long takes from one
/// sensor: [`READINGS_PER_ROUND`] per period.
#[must_use]
pub fn readings_hz(retarget_period_s: f64) -> f64 {
    READINGS_PER_ROUND / retarget_period_s
}

/// The rate limits of a router serving `sensors` sensors of `swarm` to robots whose
/// rounds are `retarget_period_s` long: [`READINGS_PER_ROUND`] per sensor and period.
/// For sensors that publish faster than robots take readings (50 Hz against a 5 Hz
/// round), behind an access-control list only (see [`RateLimit`]).
#[must_use]
pub fn readings_rate_limits(
    swarm: &bus_schema::topic::SwarmName,
    sensors: u32,
    retarget_period_s: f64,
) -> Vec<RateLimit> {
    (0..sensors)
        .map(|sensor_id| RateLimit {
            topic: Topic::new(swarm, TopicKind::Sensor { sensor_id }),
            max_hz: readings_hz(retarget_period_s),
        })
        .collect()
}

/// A router sends each client the frames of `topic` at most `max_hz` times a second, and
/// drops the rest (zenoh's egress downsampling, one budget per link). For a topic sampled
/// more slowly than it is published: a sensor's 50 Hz readings to robots that take one
/// reading a round. Sessions inside the router's process (its observer) get every frame.
/// The budget goes to the first frames of each period, whoever published them: only a
/// topic that an access-control list keeps to one publisher may be limited, or a
/// stranger's flood on it crowds the publisher out.
#[derive(Debug, Clone, PartialEq)]
pub struct RateLimit {
    /// The topic (a key, not a wildcard: each topic gets its own budget).
    pub topic: Topic,
    /// Frames a second, > 0.
    pub max_hz: f64,
}

fn start_err(reason: impl std::fmt::Display) -> TransportError {
    TransportError::Start { backend: BACKEND, reason: reason.to_string() }
}

fn open_err(topic: &Topic, reason: impl std::fmt::Display) -> TransportError {
    TransportError::Open { backend: BACKEND, topic: topic.to_string(), reason: reason.to_string() }
}

fn io_err(op: &'static str, reason: impl std::fmt::Display) -> TransportError {
    TransportError::Io { backend: BACKEND, op, reason: reason.to_string() }
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", quoted.join(","))
}

impl ZenohConfig {
    /// The zenoh configuration these settings describe.
    ///
    /// # Errors
    /// [`TransportError::Start`] if the file cannot be read or a value is refused.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, TransportError> {
        let mut cfg = match &self.config_file {
            Some(path) => zenoh::Config::from_file(path).map_err(start_err)?,
            None => zenoh::Config::default(),
        };
        cfg.insert_json5("mode", &format!("{:?}", self.mode.as_str())).map_err(start_err)?;
        if !self.listen.is_empty() {
            cfg.insert_json5("listen/endpoints", &json_list(&self.listen)).map_err(start_err)?;
        }
        if !self.connect.is_empty() {
            cfg.insert_json5("connect/endpoints", &json_list(&self.connect)).map_err(start_err)?;
        }
        let multicast = matches!(self.scouting, Scouting::Multicast);
        cfg.insert_json5("scouting/multicast/enabled", if multicast { "true" } else { "false" }).map_err(start_err)?;
        if let Some(n) = self.accept_pending {
            cfg.insert_json5("transport/unicast/accept_pending", &n.to_string()).map_err(start_err)?;
        }
        if !self.aggregated_subscriptions.is_empty() {
            cfg.insert_json5("aggregation/subscribers", &json_list(&self.aggregated_subscriptions))
                .map_err(start_err)?;
        }
        if let Some(lease_s) = self.lease_s {
            // zenoh takes whole milliseconds, and refuses 0.
            let ms = lease_s * 1e3;
            if !(ms.is_finite() && (1.0..=u32::MAX as f64).contains(&ms)) {
                return Err(start_err(format!("lease-s must be 0.001 to {} s, got {lease_s}", u32::MAX / 1000)));
            }
            cfg.insert_json5("transport/link/tx/lease", &format!("{}", ms.round() as u64)).map_err(start_err)?;
        }
        if !self.rate_limits.is_empty() {
            let rules: Vec<String> = self
                .rate_limits
                .iter()
                .map(|r| format!("{{ key_expr: {:?}, freq: {:?} }}", r.topic.as_str(), r.max_hz))
                .collect();
            let item = format!(
                r#"[{{ id: "rate-limits", flows: ["egress"], messages: ["put"], rules: [{}] }}]"#,
                rules.join(", ")
            );
            cfg.insert_json5("downsampling", &item).map_err(start_err)?;
        }
        Ok(cfg)
    }
}

pub use crate::backend::free_loopback_port;

const ATTACHMENT_LEN: usize = 16;

fn attachment(publisher_id: u64, sequence: u64) -> Vec<u8> {
    let mut a = Vec::with_capacity(ATTACHMENT_LEN);
    a.extend_from_slice(&publisher_id.to_le_bytes());
    a.extend_from_slice(&sequence.to_le_bytes());
    a
}

fn parse_attachment(bytes: &[u8]) -> Option<(u64, u64)> {
    let id = u64::from_le_bytes(bytes.get(0..8)?.try_into().ok()?);
    let seq = u64::from_le_bytes(bytes.get(8..16)?.try_into().ok()?);
    Some((id, seq))
}

/// What one subscribed topic has taken from each publisher: the newest sequence of its
/// live frames and of its latest-value replies.
#[derive(Debug, Clone, Copy, Default)]
struct Taken {
    live: Option<u64>,
    reply: Option<u64>,
}

/// [`Taken`] per publisher, for one subscribed topic.
type SeenSequences = Arc<Mutex<HashMap<u64, Taken>>>;

/// Live frames at most this many sequences older than a reply taken after them are
/// the reply's crossing (published while the reply was on its way), and dropped.
const CROSSING_WINDOW: u64 = 64;

/// Where a frame came from: the subscriber (live) or the latest-value query (reply).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    Live,
    Reply,
}

/// Pushes a frame unless it repeats one already taken. zenoh hands a subscriber one
/// publisher's live frames once and in order, so the only repeats are where the
/// latest-value reply and the live frames cross: a reply older than, or equal to, a
/// frame already taken is dropped, and so is a live frame not newer than a reply taken
/// after the last live frame (the reply delivered it, or a newer one), whether the reply
/// came before any live frame or in the middle of them. Only live frames within
/// [`CROSSING_WINDOW`] of the reply are dropped so: a reply under a copied publisher id
/// claiming a far-off sequence (`u64::MAX`) cannot silence the publisher, and a frame
/// under a copied id in the live stream never makes real frames look like repeats; the
/// robot's trust screen judges every frame itself. A frame naming no publisher is
/// dropped and counted: every endpoint of this bus attaches one.
fn accept(
    (inbox, wake): (&Inbox, Wake),
    seen: &SeenSequences,
    topic: &Topic,
    payload: &[u8],
    att: Option<Vec<u8>>,
    origin: Origin,
) {
    let Some((id, seq)) = att.as_deref().and_then(parse_attachment) else {
        inbox.count_unattributed();
        return;
    };
    {
        // Poisoning can only come from a panic in this block, which has none.
        let mut seen = seen.lock().unwrap_or_else(PoisonError::into_inner);
        let taken = seen.entry(id).or_default();
        let newer = |held: Option<u64>| held.is_none_or(|h| seq > h);
        match origin {
            Origin::Live => {
                let crossed = taken
                    .reply
                    .is_some_and(|r| taken.live.is_none_or(|l| l < r) && seq <= r && r - seq <= CROSSING_WINDOW);
                taken.live = Some(seq);
                if crossed {
                    return;
                }
            }
            Origin::Reply => {
                if !(newer(taken.live) && newer(taken.reply)) {
                    return;
                }
                taken.reply = Some(seq);
            }
        }
    }
    inbox.push(ReceivedFrame { topic: topic.clone(), payload: payload.to_vec(), source: id }, wake);
}

/// The zenoh priority a topic's frames travel at: a robot's poses, Join and Leave (what
/// the barrier waits for) ahead of beacons, and both ahead of readings and the light's
/// state, which a robot samples once a round. Zenoh queues each priority apart on every
/// link, so a router's egress backed up with 50 Hz readings to hundreds of robots does
/// not hold a pose behind them, and a full queue drops readings first.
fn priority(topic: &Topic) -> Priority {
    match topic.kind() {
        Some(TopicKind::Robot { .. }) => Priority::InteractiveHigh,
        Some(TopicKind::Tile { .. }) => Priority::InteractiveLow,
        Some(TopicKind::Sensor { .. } | TopicKind::Light) | None => Priority::DataLow,
    }
}

/// Latest frame of one publisher and its sequence.
type Latest = Arc<Mutex<Option<(Vec<u8>, u64)>>>;

struct ZenohPublisher {
    publisher: Publisher<'static>,
    queryable: Queryable<()>,
    latest: Latest,
    id: u64,
    sequence: u64,
}

/// zenoh endpoint: one session, a publisher + queryable per advertised topic and a
/// callback subscriber per subscribed topic.
pub struct ZenohTransport {
    session: zenoh::Session,
    inbox: Arc<Inbox>,
    publishers: HashMap<Topic, ZenohPublisher>,
    subscribers: HashMap<Topic, Subscriber<()>>,
    _token: Option<LivelinessToken>,
    stats: TransportStats,
    /// How long a subscription's latest-value query waits for its replies.
    reply_timeout: Duration,
}

static PUBLISHER_COUNTER: AtomicU64 = AtomicU64::new(0);

impl ZenohTransport {
    /// Opens a session.
    ///
    /// # Errors
    /// [`TransportError::Start`] for a bad config, an endpoint that cannot be bound, or
    /// (client mode) a router that cannot be reached.
    pub fn new(config: &ZenohConfig) -> Result<Self, TransportError> {
        let session = zenoh::open(config.to_zenoh()?).wait().map_err(start_err)?;
        let token = match &config.liveliness_token {
            Some(key) => Some(session.liveliness().declare_token(key.as_str().to_owned()).wait().map_err(start_err)?),
            None => None,
        };
        let capacity = if config.inbox_capacity == 0 { DEFAULT_INBOX_CAPACITY } else { config.inbox_capacity };
        Ok(ZenohTransport {
            session,
            inbox: Arc::new(Inbox::new(capacity)),
            publishers: HashMap::new(),
            subscribers: HashMap::new(),
            _token: token,
            stats: TransportStats::default(),
            // A reply may come as late as a keep-alive (on a crowded host replies came
            // seconds after the 2 s they were once given, and were thrown away).
            reply_timeout: Duration::from_secs_f64(config.lease_s.unwrap_or(DEFAULT_LEASE_S)),
        })
    }

    /// The underlying session (liveliness, queries, admin).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// A router's life: keeps the session (and so the routing) up until `stop` is raised,
    /// looking at it every 100 ms. The one router loop of the workspace (`sim-harness
    /// router`, `bus-probe router`).
    ///
    /// # Errors
    /// [`TransportError`] when the session fails.
    pub fn serve_until(&mut self, stop: &std::sync::atomic::AtomicBool) -> Result<(), TransportError> {
        let mut nothing = Vec::new();
        // Nothing is subscribed: receive only waits, in slices, for the stop flag.
        while !stop.load(std::sync::atomic::Ordering::SeqCst) {
            nothing.clear();
            self.receive(Duration::from_millis(100), &mut nothing)?;
        }
        Ok(())
    }

    /// Declares the subscriber, then queries every publisher's latest frame (replies are taken
    /// for up to the link lease); `wake` says
    /// whether the frames end a blocking `receive`.
    fn subscribe_with(&mut self, topic: &Topic, wake: Wake) -> Result<(), TransportError> {
        if self.subscribers.contains_key(topic) {
            return Ok(());
        }
        let seen: SeenSequences = Arc::new(Mutex::new(HashMap::new()));
        let (inbox, seen_live, t) = (Arc::clone(&self.inbox), Arc::clone(&seen), topic.clone());
        let subscriber = self
            .session
            .declare_subscriber(topic.as_str().to_owned())
            .callback(move |sample| {
                let att = sample.attachment().map(|a| a.to_bytes().into_owned());
                accept((&inbox, wake), &seen_live, &t, &sample.payload().to_bytes(), att, Origin::Live);
            })
            .wait()
            .map_err(|e| open_err(topic, e))?;
        let (inbox, t) = (Arc::clone(&self.inbox), topic.clone());
        self.session
            .get(topic.as_str().to_owned())
            .callback(move |reply| {
                if let Ok(sample) = reply.result() {
                    let att = sample.attachment().map(|a| a.to_bytes().into_owned());
                    accept((&inbox, wake), &seen, &t, &sample.payload().to_bytes(), att, Origin::Reply);
                }
            })
            // Every publisher's latest, not zenoh's default of one reply per key.
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(self.reply_timeout)
            .wait()
            .map_err(|e| open_err(topic, e))?;
        self.subscribers.insert(topic.clone(), subscriber);
        Ok(())
    }

    fn publisher_id(&self, topic: &Topic) -> u64 {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.session.zid().to_string().hash(&mut h);
        topic.hash(&mut h);
        std::process::id().hash(&mut h);
        PUBLISHER_COUNTER.fetch_add(1, Ordering::Relaxed).hash(&mut h);
        h.finish()
    }
}

impl Transport for ZenohTransport {
    fn advertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        if self.publishers.contains_key(topic) {
            return Ok(());
        }
        let publisher = self
            .session
            .declare_publisher(topic.as_str().to_owned())
            .priority(priority(topic))
            .wait()
            .map_err(|e| open_err(topic, e))?;
        let latest: Latest = Arc::new(Mutex::new(None));
        let served = Arc::clone(&latest);
        let id = self.publisher_id(topic);
        let queryable = self
            .session
            .declare_queryable(topic.as_str().to_owned())
            .callback(move |query| {
                // Poisoning needs a panic while the lock is held; `publish` has none.
                let last = served.lock().unwrap_or_else(PoisonError::into_inner).clone();
                if let Some((frame, seq)) = last
                    && let Err(e) = query.reply(query.key_expr().clone(), frame).attachment(attachment(id, seq)).wait()
                {
                    tracing::debug!(error = %e, "latest-value reply failed");
                }
            })
            .wait()
            .map_err(|e| open_err(topic, e))?;
        self.publishers.insert(topic.clone(), ZenohPublisher { publisher, queryable, latest, id, sequence: 0 });
        Ok(())
    }

    fn publish(&mut self, topic: &Topic, frame: &[u8]) -> Result<(), TransportError> {
        let p =
            self.publishers.get_mut(topic).ok_or_else(|| TransportError::NotAdvertised { topic: topic.to_string() })?;
        p.sequence += 1;
        *p.latest.lock().unwrap_or_else(PoisonError::into_inner) = Some((frame.to_vec(), p.sequence));
        p.publisher
            .put(frame.to_vec())
            .attachment(attachment(p.id, p.sequence))
            .wait()
            .map_err(|e| io_err("publish", e))?;
        self.stats.count_sent(frame.len());
        Ok(())
    }

    /// Undeclares the publisher and the queryable serving its latest frame.
    fn unadvertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        if let Some(p) = self.publishers.remove(topic) {
            p.queryable.undeclare().wait().map_err(|e| io_err("unadvertise", e))?;
            p.publisher.undeclare().wait().map_err(|e| io_err("unadvertise", e))?;
        }
        Ok(())
    }

    fn subscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.subscribe_with(topic, Wake::Reader)
    }

    /// Frames of a polled topic are queued without waking `receive`: 50 Hz readings
    /// would otherwise wake every robot 50 times a second per sensor.
    fn subscribe_polled(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.subscribe_with(topic, Wake::No)
    }

    fn unsubscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        if let Some(s) = self.subscribers.remove(topic) {
            s.undeclare().wait().map_err(|e| io_err("unsubscribe", e))?;
        }
        Ok(())
    }

    fn has_subscribers(&mut self, topic: &Topic) -> Result<bool, TransportError> {
        match self.publishers.get(topic) {
            Some(p) => Ok(p.publisher.matching_status().wait().map_err(|e| io_err("matching_status", e))?.matching()),
            None => Ok(false),
        }
    }

    fn receive(&mut self, timeout: Duration, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        Ok(self.inbox.receive(timeout, out, &mut self.stats))
    }

    fn stats(&self) -> TransportStats {
        self.inbox.stats(self.stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_router_lets_as_many_sessions_open_at_once_as_it_is_told() {
        let c = ZenohConfig { mode: ZenohMode::Router, accept_pending: Some(604), ..ZenohConfig::default() };
        assert_eq!(c.to_zenoh().unwrap().get_json("transport/unicast/accept_pending").unwrap(), "604");
    }

    #[test]
    fn a_lease_is_set_in_milliseconds_and_a_bad_one_refused() {
        let lease = |s| ZenohConfig { lease_s: Some(s), ..ZenohConfig::default() }.to_zenoh();
        assert_eq!(lease(100.0).unwrap().get_json("transport/link/tx/lease").unwrap(), "100000");
        assert_eq!(lease(0.0015).unwrap().get_json("transport/link/tx/lease").unwrap(), "2");
        for bad in [0.0, -1.0, 0.0004, f64::NAN, f64::INFINITY, 1e10] {
            assert!(matches!(lease(bad), Err(TransportError::Start { .. })), "{bad}");
        }
        let default = ZenohConfig::default().to_zenoh().unwrap().get_json("transport/link/tx/lease").unwrap();
        assert_eq!(default, format!("{}", DEFAULT_LEASE_S * 1e3));
    }

    #[test]
    fn rate_limits_become_egress_downsampling_rules() {
        let swarm = bus_schema::topic::SwarmName::new("rl").unwrap();
        let topic = Topic::new(&swarm, TopicKind::Sensor { sensor_id: 2 });
        let c = ZenohConfig {
            mode: ZenohMode::Router,
            rate_limits: vec![RateLimit { topic, max_hz: 12.5 }],
            ..ZenohConfig::default()
        };
        let json = c.to_zenoh().unwrap().get_json("downsampling").unwrap();
        for part in
            [r#""flows":["egress"]"#, r#""messages":["put"]"#, r#""key_expr":"cvt/rl/sensor/2""#, r#""freq":12.5"#]
        {
            assert!(json.contains(part), "{part} not in {json}");
        }
    }

    #[test]
    fn multicast_is_off_unless_asked_even_if_the_file_enables_it() {
        let dir = std::env::temp_dir().join(format!("zcfg{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("z.json5");
        std::fs::write(&file, r#"{ mode: "router", scouting: { multicast: { enabled: true } } }"#).unwrap();
        let c = ZenohConfig {
            mode: ZenohMode::Client,
            connect: vec!["tcp/127.0.0.1:7447".into()],
            config_file: Some(file),
            ..ZenohConfig::default()
        };
        let z = c.to_zenoh().unwrap();
        assert_eq!(z.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(z.get_json("mode").unwrap(), "\"client\"");
        assert_eq!(z.get_json("connect/endpoints").unwrap(), r#"["tcp/127.0.0.1:7447"]"#);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn attachment_round_trips_and_short_ones_are_ignored() {
        assert_eq!(parse_attachment(&attachment(7, 9)), Some((7, 9)));
        assert_eq!(parse_attachment(&[1, 2, 3]), None);
    }

    fn taken(inbox: &Inbox) -> Vec<u8> {
        let mut out = Vec::new();
        inbox.wait_drain(Duration::ZERO, &mut out);
        out.iter().map(|f| f.payload[0]).collect()
    }

    #[test]
    fn a_reply_crossing_the_live_frames_is_taken_once() {
        let inbox = Inbox::new(16);
        let seen: SeenSequences = Arc::default();
        let t = Topic::light(&bus_schema::topic::SwarmName::new("s").unwrap());
        // The reply (3) comes first; live 3 repeats it, live 4 is new; a late reply of 4
        // repeats the live one.
        accept((&inbox, Wake::Reader), &seen, &t, &[3], Some(attachment(1, 3)), Origin::Reply);
        accept((&inbox, Wake::Reader), &seen, &t, &[3], Some(attachment(1, 3)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[4], Some(attachment(1, 4)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[4], Some(attachment(1, 4)), Origin::Reply);
        // Another publisher: live first, then its older reply.
        accept((&inbox, Wake::Reader), &seen, &t, &[7], Some(attachment(2, 7)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[6], Some(attachment(2, 6)), Origin::Reply);
        accept((&inbox, Wake::Reader), &seen, &t, &[9], None, Origin::Live); // no attachment: dropped, counted
        assert_eq!(taken(&inbox), vec![3, 4, 7]);
        assert_eq!(inbox.stats(TransportStats::default()).frames_unattributed, 1);
    }

    /// The conformance test `frames_of_one_publisher_arrive_in_order_without_duplicates`
    /// once saw frame 38 twice over zenoh: the latest-value reply (38) came in the middle
    /// of the live frames, after live 37 and before live 38, and both were delivered.
    #[test]
    fn a_reply_in_the_middle_of_the_live_frames_is_not_delivered_twice() {
        let inbox = Inbox::new(16);
        let seen: SeenSequences = Arc::default();
        let t = Topic::robot(&bus_schema::topic::SwarmName::new("s").unwrap(), 2);
        for seq in 1..=3 {
            accept((&inbox, Wake::Reader), &seen, &t, &[seq as u8], Some(attachment(1, seq)), Origin::Live);
        }
        accept((&inbox, Wake::Reader), &seen, &t, &[4], Some(attachment(1, 4)), Origin::Reply);
        accept((&inbox, Wake::Reader), &seen, &t, &[4], Some(attachment(1, 4)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[5], Some(attachment(1, 5)), Origin::Live);
        assert_eq!(taken(&inbox), vec![1, 2, 3, 4, 5]);
    }

    /// A reply under a copied publisher id claiming a far-off sequence silences nothing;
    /// one just ahead drops at most the frames up to it, once.
    #[test]
    fn a_forged_reply_cannot_silence_the_publisher() {
        let inbox = Inbox::new(16);
        let seen: SeenSequences = Arc::default();
        let t = Topic::robot(&bus_schema::topic::SwarmName::new("s").unwrap(), 2);
        accept((&inbox, Wake::Reader), &seen, &t, &[0xFF], Some(attachment(1, u64::MAX)), Origin::Reply);
        accept((&inbox, Wake::Reader), &seen, &t, &[1], Some(attachment(1, 1)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[2], Some(attachment(1, 2)), Origin::Live);
        let seen2: SeenSequences = Arc::default();
        accept((&inbox, Wake::Reader), &seen2, &t, &[0xFE], Some(attachment(1, 3)), Origin::Reply);
        for seq in 1..=5 {
            accept((&inbox, Wake::Reader), &seen2, &t, &[seq as u8 + 10], Some(attachment(1, seq)), Origin::Live);
        }
        assert_eq!(taken(&inbox), vec![0xFF, 1, 2, 0xFE, 14, 15]);
    }

    /// Issue 12, item 5, and the Python stranger's copied-id frames (`tests/stranger.rs`):
    /// a frame under a copied publisher id with sequence u64::MAX, or with the next
    /// sequence, silenced the publisher's real frames (they looked like repeats).
    #[test]
    fn frames_under_a_copied_publisher_id_do_not_silence_its_publisher() {
        let inbox = Inbox::new(16);
        let seen: SeenSequences = Arc::default();
        let t = Topic::robot(&bus_schema::topic::SwarmName::new("s").unwrap(), 2);
        accept((&inbox, Wake::Reader), &seen, &t, &[4], Some(attachment(1, 4)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[0xFF], Some(attachment(1, u64::MAX)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[5], Some(attachment(1, 5)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[0xFE], Some(attachment(1, 6)), Origin::Live);
        accept((&inbox, Wake::Reader), &seen, &t, &[6], Some(attachment(1, 6)), Origin::Live);
        assert_eq!(
            taken(&inbox),
            vec![4, 0xFF, 5, 0xFE, 6],
            "the forged frames go on to the screen; the real ones still pass"
        );
    }
}

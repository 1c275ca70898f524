//! The [`Transport`] trait every backend implements, and [`Bus`], the typed layer on top.
//!
//! A transport moves opaque frames on exact topic names (no wildcards: iceoryx2 opens
//! services by exact name). [`Bus`] turns [`Message`]s into frames with the one codec,
//! decodes what arrives, and counts and drops malformed frames by error kind.
//!
//! Delivery contract, checked for every backend by the conformance suite
//! (`tests/conformance.rs`):
//! - frames of one publisher on one topic arrive in publish order, without duplicates;
//! - a subscriber that joins late gets the latest frame of every live publisher of the
//!   topic (history depth 1), then live frames;
//! - frames published before a subscription was known to the publisher may be lost: wait
//!   for [`Transport::has_subscribers`] when the first frame matters;
//! - a slow reader loses the oldest frames first (bounded buffers; counted in
//!   [`TransportStats::frames_overflowed`] where the backend can see it).

use std::collections::HashMap;
use std::time::Duration;

use bus_schema::codec::{self, FrameDecodeErrorKind};
use bus_schema::message::Message;
use bus_schema::topic::{SwarmName, Topic, TopicKind};

/// One frame as it came off the wire.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReceivedFrame {
    /// The topic it arrived on.
    pub topic: Topic,
    /// The encoded frame (see [`codec`]).
    pub payload: Vec<u8>,
    /// The publisher it came from, as the backend identifies it (iceoryx2: the publisher
    /// port's unique id; zenoh: the publisher id of the frame's attachment, which mutual
    /// TLS with the access-control list ties to a member's certificate; memory: the
    /// endpoint). Two processes publishing the same robot's poses have two sources. A
    /// backend drops (and counts) a frame that names no publisher.
    pub source: u64,
}

/// Counters of one transport endpoint since it was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct TransportStats {
    /// Frames handed to the backend by `publish`.
    pub frames_sent: u64,
    /// Bytes of those frames.
    pub bytes_sent: u64,
    /// Frames returned by `receive`.
    pub frames_received: u64,
    /// Bytes of those frames.
    pub bytes_received: u64,
    /// Frames this endpoint dropped because its receive buffer was full (where the
    /// backend can see it).
    pub frames_overflowed: u64,
    /// Frames dropped because they named no publisher (a zenoh sample without the
    /// attachment every endpoint of this bus sends).
    pub frames_unattributed: u64,
    /// Blocking receives that gave up the CPU once before sleeping (iceoryx2, see
    /// `IpcConfig::yield_before_blocking`).
    pub yields: u64,
    /// Of those, the receives that found frames after the yield, so returned without
    /// sleeping and being woken.
    pub found_after_yield: u64,
}

impl TransportStats {
    /// Counts one published frame of `len` bytes.
    pub fn count_sent(&mut self, len: usize) {
        self.frames_sent += 1;
        self.bytes_sent += len as u64;
    }

    /// Counts frames handed out by `receive`.
    pub fn count_received(&mut self, frames: &[ReceivedFrame]) {
        self.frames_received += frames.len() as u64;
        self.bytes_received += frames.iter().map(|f| f.payload.len() as u64).sum::<u64>();
    }
}

/// Why a transport operation failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TransportError {
    /// `publish` on a topic this endpoint has not advertised.
    #[error("topic {topic} is not advertised by this endpoint; call advertise first")]
    NotAdvertised {
        /// The topic.
        topic: String,
    },
    /// The frame is larger than the backend was sized for.
    #[error("frame of {len} bytes exceeds the {max}-byte maximum of this transport")]
    FrameTooLarge {
        /// Frame length, bytes.
        len: usize,
        /// Maximum, bytes ([`codec::MAX_FRAME_LEN`] unless configured otherwise).
        max: usize,
    },
    /// The backend could not be started (bad configuration, limits, stale resources).
    #[error("{backend}: cannot start: {reason}")]
    Start {
        /// Backend name.
        backend: &'static str,
        /// What the backend said.
        reason: String,
    },
    /// A publisher or subscriber for `topic` could not be created (QoS mismatch with the
    /// creator, too many ports, ...).
    #[error("{backend}: cannot open {topic}: {reason}")]
    Open {
        /// Backend name.
        backend: &'static str,
        /// The topic.
        topic: String,
        /// What the backend said.
        reason: String,
    },
    /// Sending or receiving failed at run time.
    #[error("{backend}: {op} failed: {reason}")]
    Io {
        /// Backend name.
        backend: &'static str,
        /// `publish` or `receive`.
        op: &'static str,
        /// What the backend said.
        reason: String,
    },
}

/// A frame of a polled topic ([`Transport::subscribe_polled`]) is returned by `receive`
/// at most this long after it arrived: one look per 50 Hz reading period, so a reading is
/// taken at most 20 ms late. Over iceoryx2 a woken `receive` looks at the polled topics
/// at most this often: a robot woken by each of a dozen neighbours' poses in a round
/// would otherwise walk every sensor's subscription a dozen times per round, the largest
/// share of an agent's CPU in a 100-agent `perf` profile (a receive that times out, and
/// one with only polled topics, always looks). Over zenoh and the in-memory hub a
/// polled frame does not wake a waiting `receive` unless it would otherwise wait longer.
pub const POLLED_EVERY: Duration = Duration::from_millis(20);

/// Moves frames on exact topic names. One endpoint per process (or per simulated robot),
/// driven from a single thread.
pub trait Transport {
    /// Prepares to publish on `topic` (creates the publisher). Idempotent.
    ///
    /// # Errors
    /// [`TransportError::Open`] if the backend refuses the port.
    fn advertise(&mut self, topic: &Topic) -> Result<(), TransportError>;

    /// Sends one frame on an advertised topic. Does not block on slow subscribers.
    ///
    /// # Errors
    /// [`TransportError::NotAdvertised`], [`TransportError::FrameTooLarge`], [`TransportError::Io`].
    fn publish(&mut self, topic: &Topic, frame: &[u8]) -> Result<(), TransportError>;

    /// Stops publishing on `topic`: drops its publisher, and with it the topic's latest
    /// frame of this endpoint (a later subscriber no longer gets it as history).
    /// Unadvertising a topic never advertised is a no-op.
    ///
    /// # Errors
    /// Backend specific; the in-memory and iceoryx2 backends never fail.
    fn unadvertise(&mut self, topic: &Topic) -> Result<(), TransportError>;

    /// Starts receiving `topic`. Idempotent. The latest frame of each live publisher
    /// arrives first (history depth 1).
    ///
    /// # Errors
    /// [`TransportError::Open`] if the backend refuses the port.
    fn subscribe(&mut self, topic: &Topic) -> Result<(), TransportError>;

    /// Like [`Transport::subscribe`], but frames of `topic` do not end a blocking
    /// [`Transport::receive`] at once: a `receive` returns them with the other topics'
    /// frames, or at most [`POLLED_EVERY`] after they arrived. For a high-rate topic a
    /// process consumes at its own pace, e.g. 50 Hz readings heard by a 5 Hz control
    /// round, which would otherwise wake every robot 50 times a second per sensor. A
    /// backend without the distinction treats it as `subscribe` (the default).
    ///
    /// # Errors
    /// As [`Transport::subscribe`].
    fn subscribe_polled(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.subscribe(topic)
    }

    /// Stops receiving `topic`; frames of it already buffered may still be returned.
    /// Unsubscribing a topic never subscribed is a no-op.
    ///
    /// # Errors
    /// Backend specific; the in-memory backend never fails.
    fn unsubscribe(&mut self, topic: &Topic) -> Result<(), TransportError>;

    /// Whether at least one subscriber of an advertised `topic` is known to this
    /// endpoint (`false` for a topic not advertised). Lets a caller wait, with a deadline,
    /// until the first frame will be delivered.
    ///
    /// # Errors
    /// [`TransportError::Io`] if the backend cannot tell.
    fn has_subscribers(&mut self, topic: &Topic) -> Result<bool, TransportError>;

    /// Blocks (without spinning) up to `timeout` until at least one frame is available,
    /// then appends every available frame to `out` and returns how many it appended.
    /// `Ok(0)` means the timeout passed with nothing to read. A zero `timeout` polls.
    ///
    /// # Errors
    /// [`TransportError::Io`] if the backend fails.
    fn receive(&mut self, timeout: Duration, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError>;

    /// Counters since creation.
    fn stats(&self) -> TransportStats;
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn advertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        (**self).advertise(topic)
    }
    fn publish(&mut self, topic: &Topic, frame: &[u8]) -> Result<(), TransportError> {
        (**self).publish(topic, frame)
    }
    fn unadvertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        (**self).unadvertise(topic)
    }
    fn subscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        (**self).subscribe(topic)
    }
    fn subscribe_polled(&mut self, topic: &Topic) -> Result<(), TransportError> {
        (**self).subscribe_polled(topic)
    }
    fn unsubscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        (**self).unsubscribe(topic)
    }
    fn has_subscribers(&mut self, topic: &Topic) -> Result<bool, TransportError> {
        (**self).has_subscribers(topic)
    }
    fn receive(&mut self, timeout: Duration, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        (**self).receive(timeout, out)
    }
    fn stats(&self) -> TransportStats {
        (**self).stats()
    }
}

/// Malformed frames dropped by [`Bus`], by [`FrameDecodeErrorKind`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct MalformedCounts {
    /// Empty frames.
    pub empty: u64,
    /// Truncated frames.
    pub truncated: u64,
    /// Frames of another schema version.
    pub unsupported_version: u64,
    /// Frames with trailing bytes.
    pub trailing_bytes: u64,
    /// Other undecodable frames.
    pub malformed: u64,
}

impl MalformedCounts {
    /// Total malformed frames.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.empty + self.truncated + self.unsupported_version + self.trailing_bytes + self.malformed
    }

    fn count(&mut self, kind: FrameDecodeErrorKind) {
        let slot = match kind {
            FrameDecodeErrorKind::Empty => &mut self.empty,
            FrameDecodeErrorKind::Truncated => &mut self.truncated,
            FrameDecodeErrorKind::UnsupportedVersion => &mut self.unsupported_version,
            FrameDecodeErrorKind::TrailingBytes => &mut self.trailing_bytes,
            FrameDecodeErrorKind::Malformed => &mut self.malformed,
        };
        *slot += 1;
    }
}

/// Counters of a [`Bus`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct BusStats {
    /// The transport's own counters (frames, bytes).
    pub transport: TransportStats,
    /// Frames dropped because they did not decode.
    pub malformed: MalformedCounts,
    /// Frames dropped because their message belongs on another topic (a pose of robot 5
    /// on robot 3's topic, say: [`Topic::for_message`] is the rule).
    pub misrouted: u64,
}

/// A decoded message and the topic it came on.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// The topic.
    pub topic: Topic,
    /// The message.
    pub message: Message,
    /// The publisher it came from ([`ReceivedFrame::source`]).
    pub source: u64,
}

/// The typed layer: publishes [`Message`]s of one swarm and receives decoded ones.
///
/// ```
/// use std::time::Duration;
/// use bus_transport::memory::MemoryHub;
/// use bus_schema::message::{JoinMsg, Message};
/// use bus_schema::topic::{SwarmName, TopicKind};
/// use bus_transport::transport::Bus;
///
/// let hub = MemoryHub::new();
/// let swarm = SwarmName::new("doc").unwrap();
/// let mut a = Bus::new(swarm.clone(), hub.connect());
/// let mut b = Bus::new(swarm, hub.connect());
/// b.subscribe(TopicKind::Robot { robot_id: 1 }).unwrap();
/// let join = Message::Join(JoinMsg { robot_id: 1, round: 0, timestamp_ns: 0 });
/// a.publish(&join).unwrap();
/// let mut got = Vec::new();
/// assert_eq!(b.receive(Duration::from_secs(1), &mut got).unwrap(), 1);
/// assert_eq!(got[0].message, join);
/// ```
pub struct Bus<T> {
    swarm: SwarmName,
    transport: T,
    /// The topics advertised, by kind (a publish looks its topic up, not builds its name).
    advertised: HashMap<TopicKind, Topic>,
    frames: Vec<ReceivedFrame>,
    malformed: MalformedCounts,
    misrouted: u64,
}

impl<T: Transport> Bus<T> {
    /// Wraps `transport` for the swarm `swarm`.
    pub fn new(swarm: SwarmName, transport: T) -> Self {
        Bus {
            swarm,
            transport,
            advertised: HashMap::new(),
            frames: Vec::new(),
            malformed: MalformedCounts::default(),
            misrouted: 0,
        }
    }

    /// The swarm this bus speaks for.
    pub fn swarm(&self) -> &SwarmName {
        &self.swarm
    }

    /// The topic of `kind` in this swarm.
    pub fn topic(&self, kind: TopicKind) -> Topic {
        Topic::new(&self.swarm, kind)
    }

    /// Creates the publisher of `kind` now (otherwise [`Bus::publish`] does it on first use).
    ///
    /// # Errors
    /// See [`Transport::advertise`].
    pub fn advertise(&mut self, kind: TopicKind) -> Result<Topic, TransportError> {
        let topic = self.topic(kind);
        self.transport.advertise(&topic)?;
        self.advertised.insert(kind, topic.clone());
        Ok(topic)
    }

    /// Drops the publisher of `kind` and its latest frame ([`Transport::unadvertise`]);
    /// a later [`Bus::publish`] of the kind advertises it again.
    ///
    /// # Errors
    /// See [`Transport::unadvertise`].
    pub fn unadvertise(&mut self, kind: TopicKind) -> Result<(), TransportError> {
        match self.advertised.remove(&kind) {
            Some(topic) => self.transport.unadvertise(&topic),
            None => Ok(()),
        }
    }

    /// Starts receiving `kind`.
    ///
    /// # Errors
    /// See [`Transport::subscribe`].
    pub fn subscribe(&mut self, kind: TopicKind) -> Result<Topic, TransportError> {
        let topic = self.topic(kind);
        self.transport.subscribe(&topic)?;
        Ok(topic)
    }

    /// Starts receiving `kind` without being woken by it ([`Transport::subscribe_polled`]).
    ///
    /// # Errors
    /// See [`Transport::subscribe`].
    pub fn subscribe_polled(&mut self, kind: TopicKind) -> Result<Topic, TransportError> {
        let topic = self.topic(kind);
        self.transport.subscribe_polled(&topic)?;
        Ok(topic)
    }

    /// Stops receiving `kind`.
    ///
    /// # Errors
    /// See [`Transport::unsubscribe`].
    pub fn unsubscribe(&mut self, kind: TopicKind) -> Result<(), TransportError> {
        let topic = self.topic(kind);
        self.transport.unsubscribe(&topic)
    }

    /// Encodes `message` and publishes it on its topic ([`Topic::for_message`]),
    /// advertising the topic on first use.
    ///
    /// # Errors
    /// See [`Transport::advertise`] and [`Transport::publish`].
    pub fn publish(&mut self, message: &Message) -> Result<(), TransportError> {
        let kind = TopicKind::of(message);
        let topic = match self.advertised.get(&kind) {
            Some(topic) => topic,
            None => {
                let topic = Topic::new(&self.swarm, kind);
                self.transport.advertise(&topic)?;
                self.advertised.entry(kind).or_insert(topic)
            }
        };
        self.transport.publish(topic, &codec::encode(message))
    }

    /// Waits up to `timeout` for frames, decodes them into `out` and returns how many
    /// messages it appended. Malformed frames are counted in [`BusStats::malformed`] and
    /// dropped, so `Ok(0)` means a timeout or only malformed frames.
    ///
    /// # Errors
    /// See [`Transport::receive`].
    pub fn receive(&mut self, timeout: Duration, out: &mut Vec<Received>) -> Result<usize, TransportError> {
        self.frames.clear();
        self.transport.receive(timeout, &mut self.frames)?;
        let before = out.len();
        for frame in self.frames.drain(..) {
            match codec::decode(&frame.payload) {
                Ok(message) if !frame.topic.carries(&message) => {
                    tracing::debug!(topic = %frame.topic, ?message, "dropping a message on another's topic");
                    self.misrouted += 1;
                }
                Ok(message) => out.push(Received { topic: frame.topic, message, source: frame.source }),
                Err(e) => {
                    tracing::debug!(topic = %frame.topic, error = %e, "dropping malformed frame");
                    self.malformed.count(e.kind());
                }
            }
        }
        Ok(out.len() - before)
    }

    /// Counters of this bus and its transport.
    pub fn stats(&self) -> BusStats {
        BusStats { transport: self.transport.stats(), malformed: self.malformed, misrouted: self.misrouted }
    }

    /// The transport, e.g. for [`Transport::has_subscribers`] or raw frames.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }
}

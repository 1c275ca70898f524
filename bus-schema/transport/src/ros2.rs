//! ROS 2 over Zenoh as `rmw_zenoh` speaks it: a node on a Zenoh session whose publishers
//! and subscriptions ROS 2 tools see (`ros2 topic list`, `ros2 topic echo`) and whose
//! samples ROS 2 nodes decode.
//!
//! The wire facts (key expressions, CDR, the attachment, liveliness tokens, QoS text) are
//! `ros2-wire`'s; this module only carries them over a Zenoh session:
//!
//! - [`RosNode::open`] opens a client session to the router (a ROS 2 host's `rmw_zenohd`,
//!   or the swarm's own router) and declares the node's liveliness token.
//! - [`RosNode::publisher`] declares a publisher on the topic's key expression and its
//!   token; [`RosPublisher::publish`] sends CDR with the 33-byte attachment (sequence
//!   number from 1, source timestamp, GID).
//! - [`RosNode::subscription`] declares a subscriber and its token;
//!   [`RosSubscription::drain`] hands over the samples that decoded, and counts the ones
//!   that did not ([`SubscriptionStats`]): a sample from outside never panics the process.
//!
//! Every call blocks on Zenoh's `wait()`; callbacks run on Zenoh's threads and only push
//! into a bounded queue.

use std::collections::VecDeque;
use std::marker::PhantomData;
use std::sync::{Arc, Mutex, PoisonError};

use ros2_wire::RosMessage;
use ros2_wire::cdr;
use ros2_wire::rmw_zenoh::{
    Attachment, KeyExprBuildError, NodeIdentity, QosProfile, RosDistro, TopicType, node_token, publisher_token,
    subscription_token, topic_key_expr,
};
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;

/// Samples a subscription keeps between two drains; older ones are dropped and counted.
pub const SUBSCRIPTION_QUEUE: usize = 256;

/// Why the ROS 2 side failed.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// A name (namespace, node, topic) is not a valid ROS name.
    #[error(transparent)]
    Name(#[from] KeyExprBuildError),
    /// The Zenoh session could not be opened or configured.
    #[error("opening the ROS 2 Zenoh session: {0}")]
    Session(String),
    /// A publisher, subscriber or token could not be declared.
    #[error("declaring {what} on {key}: {reason}")]
    Declare {
        /// Publisher, subscriber or token.
        what: &'static str,
        /// The key expression.
        key: String,
        /// Zenoh's error.
        reason: String,
    },
    /// A message could not be CDR encoded.
    #[error("encoding a {type_name}: {reason}")]
    Encode {
        /// The ROS type.
        type_name: &'static str,
        /// Why.
        reason: String,
    },
    /// A sample could not be sent.
    #[error("publishing on {key}: {reason}")]
    Publish {
        /// The key expression.
        key: String,
        /// Zenoh's error.
        reason: String,
    },
}

/// Where and how the ROS 2 node lives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RosNodeConfig {
    /// Router endpoints to connect to as a client, e.g. `tcp/127.0.0.1:7447`.
    pub connect: Vec<String>,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The node's namespace, `/robot_0` (topics are relative to it).
    pub namespace: String,
    /// The node's name.
    pub name: String,
    /// The peers' distribution (type hashes in keys since Jazzy).
    pub distro: RosDistro,
}

/// A ROS 2 node on its own Zenoh session.
pub struct RosNode {
    session: zenoh::Session,
    identity: NodeIdentity,
    distro: RosDistro,
    next_entity_id: u64,
    _token: LivelinessToken,
}

impl std::fmt::Debug for RosNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosNode").field("identity", &self.identity).finish_non_exhaustive()
    }
}

fn session_err(e: impl std::fmt::Display) -> RosError {
    RosError::Session(e.to_string())
}

fn declare_err(what: &'static str, key: &str, e: impl std::fmt::Display) -> RosError {
    RosError::Declare { what, key: key.to_owned(), reason: e.to_string() }
}

impl RosNode {
    /// Opens a client session to `config.connect` (no multicast scouting) and declares
    /// the node's liveliness token.
    ///
    /// # Errors
    /// [`RosError::Name`] for an invalid namespace or name, [`RosError::Session`] or
    /// [`RosError::Declare`] when Zenoh refuses.
    pub fn open(config: &RosNodeConfig) -> Result<Self, RosError> {
        let mut zc = zenoh::Config::default();
        let endpoints: Vec<String> = config.connect.iter().map(|e| format!("{e:?}")).collect();
        zc.insert_json5("mode", "\"client\"").map_err(session_err)?;
        zc.insert_json5("connect/endpoints", &format!("[{}]", endpoints.join(","))).map_err(session_err)?;
        zc.insert_json5("scouting/multicast/enabled", "false").map_err(session_err)?;
        // Check the names before connecting: a bad namespace is a configuration error.
        let probe = NodeIdentity::new(config.domain_id, "0", 0, &config.namespace, &config.name);
        node_token(&probe)?;
        let session = zenoh::open(zc).wait().map_err(session_err)?;
        let identity =
            NodeIdentity::new(config.domain_id, &session.zid().to_string(), 0, &config.namespace, &config.name);
        let key = node_token(&identity)?;
        let token =
            session.liveliness().declare_token(key.clone()).wait().map_err(|e| declare_err("token", &key, e))?;
        Ok(Self { session, identity, distro: config.distro, next_entity_id: 1, _token: token })
    }

    /// The node's identity (domain, session id, namespace, name).
    pub fn identity(&self) -> &NodeIdentity {
        &self.identity
    }

    /// The fully qualified name of `topic`: absolute names stay, relative ones go under
    /// the node's namespace.
    pub fn resolve(&self, topic: &str) -> String {
        if topic.starts_with('/') {
            topic.to_owned()
        } else if self.identity.namespace == "/" || self.identity.namespace.is_empty() {
            format!("/{topic}")
        } else {
            format!("{}/{topic}", self.identity.namespace.trim_end_matches('/'))
        }
    }

    fn entity_id(&mut self) -> u64 {
        let id = self.next_entity_id;
        self.next_entity_id += 1;
        id
    }

    /// A publisher of `T` on `topic` (relative to the namespace, or absolute) with `qos`.
    ///
    /// # Errors
    /// [`RosError::Name`] for an invalid topic, [`RosError::Declare`] when Zenoh refuses.
    pub fn publisher<T: RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> Result<RosPublisher<T>, RosError> {
        let topic = self.resolve(topic);
        let topic_type = TopicType::of::<T>(self.distro);
        let key = topic_key_expr(self.identity.domain_id, &topic, &topic_type)?;
        let entity = self.entity_id();
        let token_key = publisher_token(&self.identity, entity, &topic, &topic_type, qos)?;
        // Blocking under congestion, not dropping: a dropped `cmd_vel` stop would leave a
        // robot moving (the topics are a few samples per second each).
        let publisher = (self.session.declare_publisher(key.clone()))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(|e| declare_err("publisher", &key, e))?;
        let token = (self.session.liveliness().declare_token(token_key.clone()).wait())
            .map_err(|e| declare_err("token", &token_key, e))?;
        Ok(RosPublisher {
            topic,
            key,
            gid: Attachment::gid_of_token(&token_key),
            publisher,
            sequence_number: 0,
            payload: Vec::new(),
            _token: token,
            message_type: PhantomData,
        })
    }

    /// A subscription to `T` on `topic` (relative to the namespace, or absolute).
    ///
    /// # Errors
    /// [`RosError::Name`] for an invalid topic, [`RosError::Declare`] when Zenoh refuses.
    pub fn subscription<T: RosMessage + Send + 'static>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<RosSubscription<T>, RosError> {
        let topic = self.resolve(topic);
        let topic_type = TopicType::of::<T>(self.distro);
        let key = topic_key_expr(self.identity.domain_id, &topic, &topic_type)?;
        let entity = self.entity_id();
        let token_key = subscription_token(&self.identity, entity, &topic, &topic_type, qos)?;
        let shared: Arc<Mutex<Inbox<T>>> = Arc::new(Mutex::new(Inbox::default()));
        let inbox = Arc::clone(&shared);
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let attachment = sample.attachment().map(|a| a.to_bytes().into_owned());
                let decoded = cdr::decode::<T>(&sample.payload().to_bytes());
                let mut inbox = inbox.lock().unwrap_or_else(PoisonError::into_inner);
                inbox.take(decoded.ok(), attachment.as_deref());
            })
            .wait()
            .map_err(|e| declare_err("subscriber", &key, e))?;
        let token = (self.session.liveliness().declare_token(token_key.clone()).wait())
            .map_err(|e| declare_err("token", &token_key, e))?;
        Ok(RosSubscription { topic, key, inbox: shared, _subscriber: subscriber, _token: token })
    }
}

/// A publisher of `T` on one topic.
pub struct RosPublisher<T> {
    topic: String,
    key: String,
    gid: [u8; 16],
    publisher: zenoh::pubsub::Publisher<'static>,
    sequence_number: i64,
    payload: Vec<u8>,
    _token: LivelinessToken,
    message_type: PhantomData<fn(&T)>,
}

impl<T> std::fmt::Debug for RosPublisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosPublisher").field("key", &self.key).field("sent", &self.sequence_number).finish()
    }
}

impl<T: RosMessage> RosPublisher<T> {
    /// The fully qualified topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The Zenoh key expression.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// Samples sent.
    pub fn sent(&self) -> u64 {
        self.sequence_number.unsigned_abs()
    }

    /// Sends `message`, stamped `now_unix_ns` in its attachment.
    ///
    /// # Errors
    /// [`RosError::Encode`] or [`RosError::Publish`].
    pub fn publish(&mut self, message: &T, now_unix_ns: u64) -> Result<(), RosError> {
        cdr::encode_into(message, &mut self.payload)
            .map_err(|e| RosError::Encode { type_name: T::DESCRIPTION.ros_name, reason: e.to_string() })?;
        self.sequence_number += 1;
        let attachment = Attachment {
            sequence_number: self.sequence_number,
            source_timestamp_ns: i64::try_from(now_unix_ns).unwrap_or(i64::MAX),
            source_gid: self.gid,
        };
        (self.publisher.put(self.payload.clone()).attachment(attachment.encode().to_vec()).wait())
            .map_err(|e| RosError::Publish { key: self.key.clone(), reason: e.to_string() })
    }
}

/// What a subscription received and refused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SubscriptionStats {
    /// Samples that decoded.
    pub received: u64,
    /// Samples whose payload is not a CDR `T`.
    pub malformed: u64,
    /// Samples without an rmw_zenoh attachment (delivered all the same: only the
    /// payload matters to the reader).
    pub without_attachment: u64,
    /// Samples dropped because the queue was full.
    pub overflowed: u64,
}

#[derive(Debug)]
struct Inbox<T> {
    queue: VecDeque<T>,
    stats: SubscriptionStats,
}

impl<T> Default for Inbox<T> {
    fn default() -> Self {
        Self { queue: VecDeque::new(), stats: SubscriptionStats::default() }
    }
}

impl<T> Inbox<T> {
    fn take(&mut self, decoded: Option<T>, attachment: Option<&[u8]>) {
        let Some(message) = decoded else {
            self.stats.malformed += 1;
            return;
        };
        if attachment.is_none_or(|a| Attachment::decode(a).is_err()) {
            self.stats.without_attachment += 1;
        }
        self.stats.received += 1;
        if self.queue.len() >= SUBSCRIPTION_QUEUE {
            self.queue.pop_front();
            self.stats.overflowed += 1;
        }
        self.queue.push_back(message);
    }
}

/// A subscription to `T` on one topic.
pub struct RosSubscription<T> {
    topic: String,
    key: String,
    inbox: Arc<Mutex<Inbox<T>>>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _token: LivelinessToken,
}

impl<T> std::fmt::Debug for RosSubscription<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosSubscription").field("key", &self.key).finish_non_exhaustive()
    }
}

impl<T> RosSubscription<T> {
    /// The fully qualified topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The Zenoh key expression.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// Moves the samples received since the last call into `out`, oldest first.
    pub fn drain(&self, out: &mut Vec<T>) {
        let mut inbox = self.inbox.lock().unwrap_or_else(PoisonError::into_inner);
        out.extend(inbox.queue.drain(..));
    }

    /// The counters so far.
    pub fn stats(&self) -> SubscriptionStats {
        self.inbox.lock().unwrap_or_else(PoisonError::into_inner).stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_wire::msgs::geometry_msgs::Twist;

    #[test]
    fn malformed_samples_are_counted_not_queued_and_the_queue_is_bounded() {
        let mut inbox: Inbox<Twist> = Inbox::default();
        inbox.take(None, None);
        let good = Attachment { sequence_number: 1, source_timestamp_ns: 0, source_gid: [1; 16] }.encode();
        for _ in 0..SUBSCRIPTION_QUEUE + 3 {
            inbox.take(Some(Twist::default()), Some(&good));
        }
        inbox.take(Some(Twist::default()), Some(b"short"));
        let stats = inbox.stats;
        assert_eq!(stats.malformed, 1);
        assert_eq!(stats.received, SUBSCRIPTION_QUEUE as u64 + 4);
        assert_eq!(stats.without_attachment, 1);
        assert_eq!(stats.overflowed, 4);
        assert_eq!(inbox.queue.len(), SUBSCRIPTION_QUEUE);
    }
}

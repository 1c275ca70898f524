//! In-memory transport: a [`MemoryHub`] shared by several [`MemoryTransport`] endpoints in
//! one process (unit tests, the deterministic simulator). Same contract as the real
//! backends: per-publisher order, history depth 1 for late joiners, bounded inboxes.

use std::collections::{HashMap, HashSet};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use crate::inbox::{Inbox, Wake};
use crate::transport::{ReceivedFrame, Transport, TransportError, TransportStats};
use bus_schema::topic::Topic;

/// Default inbox capacity of an endpoint, frames.
pub const DEFAULT_INBOX_CAPACITY: usize = 4096;

#[derive(Default)]
struct TopicState {
    /// Each subscriber's inbox, and whether its frames wake it (not for a polled topic).
    subscribers: HashMap<u64, (Arc<Inbox>, Wake)>,
    /// Latest frame of each live publisher (history depth 1).
    latest: HashMap<u64, Vec<u8>>,
}

#[derive(Default)]
struct HubState {
    next_endpoint: u64,
    topics: HashMap<Topic, TopicState>,
}

/// The shared medium. Cloning gives another handle to the same hub.
#[derive(Clone, Default)]
pub struct MemoryHub {
    state: Arc<Mutex<HubState>>,
}

impl MemoryHub {
    /// An empty hub.
    #[must_use]
    pub fn new() -> Self {
        MemoryHub::default()
    }

    fn lock(&self) -> MutexGuard<'_, HubState> {
        // Every update keeps the maps consistent, so a poisoned lock is still usable.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// A new endpoint with the default inbox capacity.
    #[must_use]
    pub fn connect(&self) -> MemoryTransport {
        self.connect_with_capacity(DEFAULT_INBOX_CAPACITY)
    }

    /// A new endpoint whose inbox holds at most `capacity` frames (oldest dropped first).
    #[must_use]
    pub fn connect_with_capacity(&self, capacity: usize) -> MemoryTransport {
        let mut st = self.lock();
        let id = st.next_endpoint;
        st.next_endpoint += 1;
        drop(st);
        MemoryTransport {
            id,
            hub: self.clone(),
            inbox: Arc::new(Inbox::new(capacity)),
            advertised: HashSet::new(),
            subscribed: HashSet::new(),
            stats: TransportStats::default(),
        }
    }
}

/// One endpoint of a [`MemoryHub`]. Dropping it removes its subscriptions and its
/// publishers' history.
pub struct MemoryTransport {
    id: u64,
    hub: MemoryHub,
    inbox: Arc<Inbox>,
    advertised: HashSet<Topic>,
    subscribed: HashSet<Topic>,
    stats: TransportStats,
}

impl MemoryTransport {
    fn subscribe_with(&mut self, topic: &Topic, wake: Wake) {
        if !self.subscribed.insert(topic.clone()) {
            return;
        }
        let mut st = self.hub.lock();
        let ts = st.topics.entry(topic.clone()).or_default();
        for (&publisher, frame) in &ts.latest {
            self.inbox.push(ReceivedFrame { topic: topic.clone(), payload: frame.clone(), source: publisher }, wake);
        }
        ts.subscribers.insert(self.id, (Arc::clone(&self.inbox), wake));
    }
}

impl Transport for MemoryTransport {
    fn advertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.advertised.insert(topic.clone());
        Ok(())
    }

    fn publish(&mut self, topic: &Topic, frame: &[u8]) -> Result<(), TransportError> {
        if !self.advertised.contains(topic) {
            return Err(TransportError::NotAdvertised { topic: topic.to_string() });
        }
        let mut st = self.hub.lock();
        let ts = st.topics.entry(topic.clone()).or_default();
        for (inbox, wake) in ts.subscribers.values() {
            inbox.push(ReceivedFrame { topic: topic.clone(), payload: frame.to_vec(), source: self.id }, *wake);
        }
        ts.latest.insert(self.id, frame.to_vec());
        self.stats.count_sent(frame.len());
        Ok(())
    }

    fn unadvertise(&mut self, topic: &Topic) -> Result<(), TransportError> {
        if self.advertised.remove(topic)
            && let Some(ts) = self.hub.lock().topics.get_mut(topic)
        {
            ts.latest.remove(&self.id);
        }
        Ok(())
    }

    fn subscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.subscribe_with(topic, Wake::Reader);
        Ok(())
    }

    fn subscribe_polled(&mut self, topic: &Topic) -> Result<(), TransportError> {
        self.subscribe_with(topic, Wake::No);
        Ok(())
    }

    fn unsubscribe(&mut self, topic: &Topic) -> Result<(), TransportError> {
        if self.subscribed.remove(topic)
            && let Some(ts) = self.hub.lock().topics.get_mut(topic)
        {
            ts.subscribers.remove(&self.id);
        }
        Ok(())
    }

    fn has_subscribers(&mut self, topic: &Topic) -> Result<bool, TransportError> {
        if !self.advertised.contains(topic) {
            return Ok(false);
        }
        Ok(self.hub.lock().topics.get(topic).is_some_and(|ts| !ts.subscribers.is_empty()))
    }

    fn receive(&mut self, timeout: Duration, out: &mut Vec<ReceivedFrame>) -> Result<usize, TransportError> {
        Ok(self.inbox.receive(timeout, out, &mut self.stats))
    }

    fn stats(&self) -> TransportStats {
        self.inbox.stats(self.stats)
    }
}

impl Drop for MemoryTransport {
    fn drop(&mut self) {
        let mut st = self.hub.lock();
        for ts in st.topics.values_mut() {
            ts.subscribers.remove(&self.id);
            ts.latest.remove(&self.id);
        }
    }
}

//! The simulated bus: topics, subscriptions, per-link delay, jitter, loss, duplication
//! and partitions, in virtual time. Deterministic for a seed.
//!
//! Delivery follows the transports' contract (`bus-transport`): frames of one publisher
//! on one topic arrive in publish order unless the link reorders them (jitter larger than
//! the gap between two frames), a subscriber that joins late gets the latest frame of
//! every publisher of the topic, and a message is never delivered to its own publisher.
//! A single-speaker topic (a robot's, a sensor's, the light's) admits only its owner, as
//! the deployed transports do (iceoryx2 admits one publisher on such a topic; Zenoh's
//! access control lets a member publish on its own keys only): anyone else's frame on it
//! is refused at the publisher and counted.

use std::collections::{BTreeMap, BTreeSet};

use bus_schema::message::Message;
use bus_schema::topic::TopicKind;
use rand::Rng;

/// An endpoint on the simulated bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Endpoint {
    /// Robot `i`'s node.
    Robot(usize),
    /// Static sensor `j`.
    Sensor(usize),
    /// An observer of the run.
    Observer,
    /// A stranger on the bus (the hostile injector).
    Stranger,
}

/// How one link delivers: a delay, a uniform jitter on top, a loss and a duplication
/// probability.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub struct LinkModel {
    /// Base delay, seconds.
    pub delay_s: f64,
    /// Extra delay uniform in `[0, jitter_s)`, seconds (reorders frames closer than it).
    pub jitter_s: f64,
    /// Probability that a frame is lost, `[0, 1)`.
    pub loss: f64,
    /// Probability that a frame is delivered twice, `[0, 1)`.
    pub duplicate: f64,
}

/// A frame the network will deliver.
#[derive(Debug, Clone, PartialEq)]
pub struct Delivery {
    /// When, virtual seconds.
    pub at_s: f64,
    /// To whom.
    pub to: Endpoint,
    /// The message.
    pub message: Message,
    /// Its publisher, as the transport names it.
    pub source: u64,
}

/// Topics, who hears them, the latest frame of each publisher, and which links are cut.
#[derive(Debug, Default)]
pub struct Network {
    subscribers: BTreeMap<TopicKind, BTreeSet<Endpoint>>,
    latest: BTreeMap<(TopicKind, u64), (Endpoint, Message)>,
    owners: BTreeMap<TopicKind, Endpoint>,
    cut: BTreeSet<(usize, usize)>,
    isolated: BTreeSet<usize>,
    /// Frames handed to the network.
    pub published: u64,
    /// Frames lost by the links' loss model or a cut.
    pub lost: u64,
    /// Frames refused because their publisher does not own their single-speaker topic.
    pub refused: u64,
}

impl Network {
    /// `to` hears `topic` from now on; returns the latest frame of every publisher of it
    /// (the late joiner's history), to be delivered like any frame.
    pub fn subscribe(&mut self, to: Endpoint, topic: TopicKind) -> Vec<(Endpoint, Message, u64)> {
        self.subscribers.entry(topic).or_default().insert(to);
        self.latest
            .range((topic, 0)..=(topic, u64::MAX))
            .filter(|(_, (from, _))| *from != to)
            .map(|((_, source), (from, m))| (*from, m.clone(), *source))
            .collect()
    }

    /// `owner` owns the single-speaker `topic` for the run: nobody else can publish on
    /// it, whether the owner is up or not.
    pub fn reserve(&mut self, topic: TopicKind, owner: Endpoint) {
        debug_assert!(topic.speakers() == bus_schema::topic::Speakers::One);
        self.owners.insert(topic, owner);
    }

    /// `to` no longer hears `topic`.
    pub fn unsubscribe(&mut self, to: Endpoint, topic: TopicKind) {
        if let Some(s) = self.subscribers.get_mut(&topic) {
            s.remove(&to);
        }
    }

    /// `who` stops publishing on `topic`: its latest frame there goes.
    pub fn unadvertise(&mut self, who: Endpoint, topic: TopicKind) {
        self.latest.retain(|(t, _), (from, _)| *t != topic || *from != who);
    }

    /// `who` leaves the bus (a crash): its subscriptions and its latest frames go.
    pub fn remove(&mut self, who: Endpoint) {
        for s in self.subscribers.values_mut() {
            s.remove(&who);
        }
        self.latest.retain(|_, (from, _)| *from != who);
    }

    /// Cuts (or, with `cut = false`, restores) the link between robots `a` and `b`, both
    /// ways.
    pub fn set_cut(&mut self, a: usize, b: usize, cut: bool) {
        let key = (a.min(b), a.max(b));
        if cut {
            self.cut.insert(key);
        } else {
            self.cut.remove(&key);
        }
    }

    /// Cuts (or restores) every link of robot `a`, the observer's included.
    pub fn set_isolated(&mut self, a: usize, isolated: bool) {
        if isolated {
            self.isolated.insert(a);
        } else {
            self.isolated.remove(&a);
        }
    }

    fn link_up(&self, from: Endpoint, to: Endpoint) -> bool {
        let robot = |e: Endpoint| match e {
            Endpoint::Robot(i) => Some(i),
            _ => None,
        };
        let (a, b) = (robot(from), robot(to));
        if a.is_some_and(|a| self.isolated.contains(&a)) || b.is_some_and(|b| self.isolated.contains(&b)) {
            return false;
        }
        match (a, b) {
            (Some(a), Some(b)) => !self.cut.contains(&(a.min(b), a.max(b))),
            _ => true,
        }
    }

    /// `from` publishes `message` as `source` at `now_s`: the deliveries to every other
    /// subscriber of its topic, through `link`.
    pub fn publish(
        &mut self,
        from: Endpoint,
        source: u64,
        message: &Message,
        now_s: f64,
        link: &LinkModel,
        rng: &mut impl Rng,
    ) -> Vec<Delivery> {
        let topic = TopicKind::of(message);
        if self.owners.get(&topic).is_some_and(|&owner| owner != from) {
            self.refused += 1;
            return Vec::new();
        }
        self.published += 1;
        self.latest.insert((topic, source), (from, message.clone()));
        let to: Vec<Endpoint> = self
            .subscribers
            .get(&topic)
            .map(|s| s.iter().copied().filter(|&e| e != from).collect())
            .unwrap_or_default();
        let mut out = Vec::with_capacity(to.len());
        for to in to {
            self.route(from, to, message, source, now_s, link, rng, &mut out);
        }
        out
    }

    /// One frame over one link: lost, delivered once, or twice.
    #[allow(clippy::too_many_arguments)]
    pub fn route(
        &mut self,
        from: Endpoint,
        to: Endpoint,
        message: &Message,
        source: u64,
        now_s: f64,
        link: &LinkModel,
        rng: &mut impl Rng,
        out: &mut Vec<Delivery>,
    ) {
        if !self.link_up(from, to) || (link.loss > 0.0 && rng.random::<f64>() < link.loss) {
            self.lost += 1;
            return;
        }
        let copies = if link.duplicate > 0.0 && rng.random::<f64>() < link.duplicate { 2 } else { 1 };
        for _ in 0..copies {
            let jitter = if link.jitter_s > 0.0 { rng.random_range(0.0..link.jitter_s) } else { 0.0 };
            out.push(Delivery { at_s: now_s + link.delay_s + jitter, to, message: message.clone(), source });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_schema::message::JoinMsg;
    use rand::SeedableRng;

    fn join(robot_id: u32) -> Message {
        Message::Join(JoinMsg { robot_id, round: 0, timestamp_ns: 0 })
    }

    #[test]
    fn subscribers_but_the_publisher_get_a_frame_and_late_joiners_get_the_latest() {
        let mut net = Network::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let topic = TopicKind::Robot { robot_id: 1 };
        net.subscribe(Endpoint::Robot(0), topic);
        net.subscribe(Endpoint::Robot(1), topic);
        let d = net.publish(
            Endpoint::Robot(1),
            11,
            &join(1),
            1.0,
            &LinkModel { delay_s: 0.1, ..LinkModel::default() },
            &mut rng,
        );
        assert_eq!(d.len(), 1);
        assert_eq!((d[0].to, d[0].at_s, d[0].source), (Endpoint::Robot(0), 1.1, 11));
        let history = net.subscribe(Endpoint::Observer, topic);
        assert_eq!(history, vec![(Endpoint::Robot(1), join(1), 11)]);
    }

    #[test]
    fn only_the_owner_publishes_on_a_reserved_topic() {
        let mut net = Network::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let topic = TopicKind::Robot { robot_id: 1 };
        net.reserve(topic, Endpoint::Robot(1));
        net.subscribe(Endpoint::Robot(0), topic);
        assert!(net.publish(Endpoint::Stranger, 99, &join(1), 0.0, &LinkModel::default(), &mut rng).is_empty());
        assert_eq!(net.refused, 1);
        assert!(net.subscribe(Endpoint::Observer, topic).is_empty(), "a refused frame leaves no history");
        assert_eq!(net.publish(Endpoint::Robot(1), 11, &join(1), 0.0, &LinkModel::default(), &mut rng).len(), 2);
    }

    #[test]
    fn a_cut_link_loses_frames_until_restored() {
        let mut net = Network::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let topic = TopicKind::Robot { robot_id: 1 };
        net.subscribe(Endpoint::Robot(0), topic);
        net.subscribe(Endpoint::Observer, topic);
        net.set_cut(0, 1, true);
        let d = net.publish(Endpoint::Robot(1), 11, &join(1), 0.0, &LinkModel::default(), &mut rng);
        assert_eq!(d.iter().map(|d| d.to).collect::<Vec<_>>(), vec![Endpoint::Observer]);
        assert_eq!(net.lost, 1);
        net.set_cut(1, 0, false);
        assert_eq!(net.publish(Endpoint::Robot(1), 11, &join(1), 0.0, &LinkModel::default(), &mut rng).len(), 2);
    }
}

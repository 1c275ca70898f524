//! One conformance suite for the `Transport` contract, written once as generic functions
//! over a [`Backend`] factory and instantiated for every backend compiled in.
//!
//! Why one long file: one generic test per clause of the `Transport` contract, each
//! instantiated for every backend.
//!
//! Isolation: each test gets its own swarm name, its own iceoryx2 prefix and its own zenoh
//! router on a loopback port chosen at run time (multicast off). Waits are conditions
//! with a deadline; nothing sleeps to synchronise.

// Tests wait on conditions with deadlines, which needs the clock; the short pause in
// `wait_for_subscriber` is the poll interval of a condition wait, not synchronisation.
#![allow(clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use bus_schema::codec::{FrameDecodeErrorKind, decode, encode};
use bus_schema::message::{BeaconMsg, JoinMsg, Message, PoseMsg, Stamp};
use bus_schema::topic::{SwarmName, Topic, TopicKind};
use bus_transport::transport::{Bus, ReceivedFrame, Transport};

/// Watchdog for every wait in this suite.
const DEADLINE: Duration = Duration::from_secs(10);

use test_support::unique;

/// Makes connected endpoints of one backend.
pub trait Backend {
    type T: Transport;
    fn endpoint(&mut self) -> Self::T;
    fn swarm(&self) -> &SwarmName;
}

/// A frame whose content identifies its publisher and sequence number.
fn frame(publisher: u32, seq: u64) -> Vec<u8> {
    encode(&Message::Join(JoinMsg { robot_id: publisher, round: seq, timestamp_ns: 0 }))
}

fn parse(f: &ReceivedFrame) -> (u32, u64) {
    match decode(&f.payload) {
        Ok(Message::Join(j)) => (j.robot_id, j.round),
        other => panic!("unexpected frame {other:?}"),
    }
}

/// Polls `has_subscribers` until true or the deadline.
fn wait_for_subscriber(publisher: &mut impl Transport, topic: &Topic) {
    let end = Instant::now() + DEADLINE;
    while !publisher.has_subscribers(topic).expect("has_subscribers") {
        assert!(Instant::now() < end, "no subscriber of {topic} seen within {DEADLINE:?}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A publisher of `topic` and a subscriber to it, connected.
fn connected_pair<B: Backend>(b: &mut B, topic: &Topic) -> (B::T, B::T) {
    let mut publisher = b.endpoint();
    let mut subscriber = b.endpoint();
    publisher.advertise(topic).unwrap();
    subscriber.subscribe(topic).unwrap();
    wait_for_subscriber(&mut publisher, topic);
    (publisher, subscriber)
}

/// Receives until `done` holds for everything received so far, or panics at the deadline.
fn collect_until(sub: &mut impl Transport, mut done: impl FnMut(&[ReceivedFrame]) -> bool) -> Vec<ReceivedFrame> {
    let end = Instant::now() + DEADLINE;
    let mut got = Vec::new();
    while !done(&got) {
        let now = Instant::now();
        assert!(now < end, "condition not met within {DEADLINE:?}; got {} frames", got.len());
        sub.receive(end - now, &mut got).expect("receive");
    }
    got
}

pub fn delivers_a_frame_to_a_subscriber<B: Backend>(mut b: B) {
    let topic = Topic::robot(b.swarm(), 1);
    let mut a = b.endpoint();
    let mut s = b.endpoint();
    a.advertise(&topic).unwrap();
    assert!(!a.has_subscribers(&topic).unwrap(), "nobody subscribed yet");
    s.subscribe(&topic).unwrap();
    wait_for_subscriber(&mut a, &topic);
    a.publish(&topic, &frame(1, 7)).unwrap();
    let got = collect_until(&mut s, |g| !g.is_empty());
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].topic, topic);
    assert_eq!(parse(&got[0]), (1, 7));
    assert_eq!(a.stats().frames_sent, 1);
    assert_eq!(s.stats().frames_received, 1);
}

pub fn frames_of_one_publisher_arrive_in_order_without_duplicates<B: Backend>(mut b: B) {
    let topic = Topic::robot(b.swarm(), 2);
    let (mut a, mut s) = connected_pair(&mut b, &topic);
    const N: u64 = 100;
    for seq in 1..=N {
        a.publish(&topic, &frame(2, seq)).unwrap();
    }
    // Bounded buffers may drop the oldest frames of a burst, never the newest.
    let got = collect_until(&mut s, |g| g.last().is_some_and(|f| parse(f).1 == N));
    let seqs: Vec<u64> = got.iter().map(|f| parse(f).1).collect();
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "out of order or duplicated: {seqs:?}");
}

pub fn late_joiner_gets_the_latest_frame_of_each_publisher<B: Backend>(mut b: B) {
    let topic = Topic::tile(b.swarm(), 0, 0);
    let mut p0 = b.endpoint();
    let mut p1 = b.endpoint();
    p0.advertise(&topic).unwrap();
    p1.advertise(&topic).unwrap();
    for seq in 1..=3 {
        p0.publish(&topic, &frame(0, seq)).unwrap();
        p1.publish(&topic, &frame(1, seq)).unwrap();
    }
    let mut s = b.endpoint();
    s.subscribe(&topic).unwrap();
    // Publishers learn of the subscriber (iceoryx2 delivers history at this point).
    wait_for_subscriber(&mut p0, &topic);
    wait_for_subscriber(&mut p1, &topic);
    let got = collect_until(&mut s, |g| g.len() >= 2);
    let mut ids: Vec<(u32, u64)> = got.iter().map(parse).collect();
    ids.sort_unstable();
    assert_eq!(ids, vec![(0, 3), (1, 3)], "only the latest of each publisher");
}

pub fn an_unadvertised_topic_leaves_no_history<B: Backend>(mut b: B) {
    let topic = Topic::tile(b.swarm(), 0, 1);
    let mut gone = b.endpoint();
    let mut stays = b.endpoint();
    gone.advertise(&topic).unwrap();
    stays.advertise(&topic).unwrap();
    gone.publish(&topic, &frame(0, 1)).unwrap();
    stays.publish(&topic, &frame(1, 1)).unwrap();
    gone.unadvertise(&topic).unwrap();
    gone.unadvertise(&topic).unwrap();
    assert!(matches!(
        gone.publish(&topic, &frame(0, 2)),
        Err(bus_transport::transport::TransportError::NotAdvertised { .. })
    ));
    let mut s = b.endpoint();
    s.subscribe(&topic).unwrap();
    wait_for_subscriber(&mut stays, &topic);
    // The history of the publisher that stays, then a live frame: the history of both
    // would have come together (iceoryx2: as each publisher sees the subscriber; zenoh:
    // as the replies to one query).
    let mut got = collect_until(&mut s, |g| g.iter().any(|f| parse(f) == (1, 1)));
    stays.publish(&topic, &frame(1, 2)).unwrap();
    got.extend(collect_until(&mut s, |g| g.iter().any(|f| parse(f) == (1, 2))));
    let ids: Vec<(u32, u64)> = got.iter().map(parse).collect();
    assert_eq!(ids, vec![(1, 1), (1, 2)], "the unadvertised publisher's latest frame is gone");
    // Advertised again, it publishes as before.
    gone.advertise(&topic).unwrap();
    wait_for_subscriber(&mut gone, &topic);
    gone.publish(&topic, &frame(0, 3)).unwrap();
    let got = collect_until(&mut s, |g| g.iter().any(|f| parse(f) == (0, 3)));
    assert!(got.iter().all(|f| parse(f) == (0, 3)), "{:?}", got.iter().map(parse).collect::<Vec<_>>());
}

pub fn many_publishers_reach_one_subscriber<B: Backend>(mut b: B) {
    const P: u32 = 8;
    let shared = Topic::tile(b.swarm(), 0, 0);
    let mut s = b.endpoint();
    s.subscribe(&shared).unwrap();
    let mut pubs = Vec::new();
    for i in 0..P {
        let own = Topic::robot(b.swarm(), i);
        s.subscribe(&own).unwrap();
        let mut p = b.endpoint();
        p.advertise(&own).unwrap();
        p.advertise(&shared).unwrap();
        pubs.push((p, own));
    }
    for (i, (p, own)) in pubs.iter_mut().enumerate() {
        wait_for_subscriber(p, own);
        wait_for_subscriber(p, &shared);
        for seq in 1..=3 {
            p.publish(own, &frame(i as u32, seq)).unwrap();
            p.publish(&shared, &frame(i as u32, 100 + seq)).unwrap();
        }
    }
    let got = collect_until(&mut s, |g| g.len() >= (P as usize) * 6);
    assert_eq!(got.len(), P as usize * 6, "nothing lost, nothing duplicated");
    for i in 0..P {
        let own: Vec<u64> = got.iter().filter(|f| f.topic == Topic::robot(b.swarm(), i)).map(|f| parse(f).1).collect();
        assert_eq!(own, vec![1, 2, 3], "publisher {i} on its own topic");
        let on_shared: Vec<u64> =
            got.iter().filter(|f| f.topic == shared && parse(f).0 == i).map(|f| parse(f).1).collect();
        assert_eq!(on_shared, vec![101, 102, 103], "publisher {i} on the shared topic");
    }
}

pub fn malformed_frames_are_counted_and_dropped<B: Backend>(mut b: B) {
    let swarm = b.swarm().clone();
    let topic = Topic::robot(&swarm, 5);
    let mut raw = b.endpoint();
    let mut bus = Bus::new(swarm, b.endpoint());
    bus.subscribe(TopicKind::Robot { robot_id: 5 }).unwrap();
    raw.advertise(&topic).unwrap();
    wait_for_subscriber(&mut raw, &topic);
    let good = frame(5, 1);
    let mut future = good.clone();
    future[0] = 3; // schema version 3
    raw.publish(&topic, &good[..good.len() - 1]).unwrap(); // truncated
    raw.publish(&topic, &future).unwrap();
    raw.publish(&topic, &[good.as_slice(), &[0]].concat()).unwrap(); // trailing byte
    raw.publish(&topic, &good).unwrap();
    let end = Instant::now() + DEADLINE;
    let mut got = Vec::new();
    while got.is_empty() {
        assert!(Instant::now() < end, "valid frame not received");
        bus.receive(Duration::from_millis(100), &mut got).unwrap();
    }
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].message, Message::Join(JoinMsg { robot_id: 5, round: 1, timestamp_ns: 0 }));
    let m = bus.stats().malformed;
    assert_eq!((m.truncated, m.unsupported_version, m.trailing_bytes, m.total()), (1, 1, 1, 3));
    let _ = FrameDecodeErrorKind::Malformed;
}

/// Two publishers of one topic are two sources; a pose of robot 5 on robot 3's topic is
/// dropped and counted.
pub fn frames_name_their_source_and_misrouted_messages_are_dropped<B: Backend>(mut b: B) {
    let swarm = b.swarm().clone();
    let light = Topic::tile(&swarm, 1, 2);
    let robot = Topic::robot(&swarm, 3);
    let (mut first, mut second) = (b.endpoint(), b.endpoint());
    let mut bus = Bus::new(swarm, b.endpoint());
    bus.subscribe(TopicKind::Tile { column: 1, row: 2 }).unwrap();
    bus.subscribe(TopicKind::Robot { robot_id: 3 }).unwrap();
    let truth = |x: f64| {
        encode(&Message::Beacon(BeaconMsg {
            robot_id: 1,
            tile: [1, 2],
            stamp: Stamp::Round(1),
            position: [x, 0.5],
            reach_m: 0.1,
            timestamp_ns: 0,
        }))
    };
    let pose = |robot_id: u32| {
        encode(&Message::Pose(PoseMsg {
            robot_id,
            stamp: Stamp::Round(1),
            position: [0.1, 0.5],
            velocity: [0.0, 0.0],
            timestamp_ns: 0,
            previous: None,
        }))
    };
    for raw in [&mut first, &mut second] {
        raw.advertise(&light).unwrap();
        wait_for_subscriber(raw, &light);
    }
    first.advertise(&robot).unwrap();
    wait_for_subscriber(&mut first, &robot);
    first.publish(&robot, &pose(5)).unwrap();
    first.publish(&light, &truth(0.2)).unwrap();
    second.publish(&light, &truth(0.3)).unwrap();
    let end = Instant::now() + DEADLINE;
    let mut got = Vec::new();
    while got.len() < 2 {
        assert!(Instant::now() < end, "two beacons not received: {got:?}");
        bus.receive(Duration::from_millis(100), &mut got).unwrap();
    }
    assert_eq!(got.len(), 2, "{got:?}");
    assert!(got.iter().all(|r| matches!(r.message, Message::Beacon(_))), "{got:?}");
    let sources: Vec<u64> = got.iter().map(|r| r.source).collect();
    assert_ne!(sources[0], sources[1], "two publishers, two sources");
    assert_eq!(bus.stats().misrouted, 1);
}

pub fn unsubscribed_topic_delivers_nothing_more<B: Backend>(mut b: B) {
    let x = Topic::robot(b.swarm(), 1);
    let y = Topic::robot(b.swarm(), 2);
    let mut a = b.endpoint();
    let mut s = b.endpoint();
    a.advertise(&x).unwrap();
    a.advertise(&y).unwrap();
    s.subscribe(&x).unwrap();
    s.subscribe(&y).unwrap();
    wait_for_subscriber(&mut a, &x);
    wait_for_subscriber(&mut a, &y);
    a.publish(&x, &frame(1, 1)).unwrap();
    collect_until(&mut s, |g| !g.is_empty());
    s.unsubscribe(&x).unwrap();
    s.unsubscribe(&x).unwrap(); // twice is a no-op
    a.publish(&x, &frame(1, 2)).unwrap();
    a.publish(&y, &frame(2, 1)).unwrap();
    let got = collect_until(&mut s, |g| g.iter().any(|f| f.topic == y));
    assert!(got.iter().all(|f| f.topic != x), "frame of an unsubscribed topic: {got:?}");
}

/// A zero timeout polls (what `bus-probe bench --wait busy` spins on), and mixing polls
/// with blocking receives loses nothing: iceoryx2 leaves the notifications of polled
/// samples on its sockets until the next call.
pub fn zero_timeout_polls_and_blocking_receive_still_wakes<B: Backend>(mut b: B) {
    let topic = Topic::robot(b.swarm(), 3);
    let (mut a, mut s) = connected_pair(&mut b, &topic);
    let mut got = Vec::new();
    assert_eq!(s.receive(Duration::ZERO, &mut got).unwrap(), 0, "nothing published yet");
    let end = Instant::now() + DEADLINE;
    for seq in 1..=3 {
        a.publish(&topic, &frame(3, seq)).unwrap();
        while !got.iter().any(|f| parse(f).1 == seq) {
            assert!(Instant::now() < end, "frame {seq} not polled within {DEADLINE:?}; got {got:?}");
            s.receive(Duration::ZERO, &mut got).unwrap();
            std::hint::spin_loop();
        }
    }
    a.publish(&topic, &frame(3, 4)).unwrap();
    let got = collect_until(&mut s, |g| g.iter().any(|f| parse(f).1 == 4));
    assert!(got.iter().all(|f| parse(f).1 == 4), "only the new frame: {got:?}");
    let mut none = Vec::new();
    assert_eq!(s.receive(Duration::from_millis(20), &mut none).unwrap(), 0, "nothing left: {none:?}");
}

/// A polled subscription delivers with any `receive`: its frames come along with the
/// next woken topic's, and with a receive that times out.
pub fn polled_topics_arrive_with_the_next_receive<B: Backend>(mut b: B) {
    let reading = Topic::sensor(b.swarm(), 1);
    let pose = Topic::robot(b.swarm(), 1);
    let mut a = b.endpoint();
    let mut s = b.endpoint();
    a.advertise(&reading).unwrap();
    a.advertise(&pose).unwrap();
    s.subscribe_polled(&reading).unwrap();
    s.subscribe(&pose).unwrap();
    wait_for_subscriber(&mut a, &reading);
    wait_for_subscriber(&mut a, &pose);
    a.publish(&reading, &frame(1, 1)).unwrap();
    a.publish(&pose, &frame(1, 2)).unwrap();
    let got = collect_until(&mut s, |g| g.iter().any(|f| f.topic == reading) && g.iter().any(|f| f.topic == pose));
    assert_eq!(got.len(), 2, "{got:?}");
    a.publish(&reading, &frame(1, 3)).unwrap();
    let got = collect_until(&mut s, |g| g.iter().any(|f| f.topic == reading));
    assert_eq!(got.iter().map(parse).collect::<Vec<_>>(), vec![(1, 3)]);
}

/// An endpoint hearing many topics of several families (more than the iceoryx2 backend
/// scans directly) gets every one, by zero-timeout polls and by blocking receives.
pub fn many_topics_of_several_families_are_all_heard<B: Backend>(mut b: B) {
    let mut topics: Vec<Topic> = (0..8).map(|r| Topic::robot(b.swarm(), r)).collect();
    topics.extend((0..3).map(|r| Topic::sensor(b.swarm(), r)));
    topics.push(Topic::light(b.swarm()));
    let mut a = b.endpoint();
    let mut s = b.endpoint();
    for t in &topics {
        a.advertise(t).unwrap();
        s.subscribe(t).unwrap();
    }
    for t in &topics {
        wait_for_subscriber(&mut a, t);
    }
    for round in 1..=2 {
        for (i, t) in topics.iter().enumerate() {
            a.publish(t, &frame(i as u32, round)).unwrap();
        }
        let all = |g: &[ReceivedFrame]| topics.iter().all(|t| g.iter().any(|f| f.topic == *t && parse(f).1 == round));
        let got = if round == 1 {
            let end = Instant::now() + DEADLINE;
            let mut got = Vec::new();
            while !all(&got) {
                assert!(Instant::now() < end, "not every topic polled within {DEADLINE:?}; got {got:?}");
                s.receive(Duration::ZERO, &mut got).unwrap();
                std::hint::spin_loop();
            }
            got
        } else {
            collect_until(&mut s, all)
        };
        assert!(got.iter().all(|f| parse(f).1 == round), "a frame of another round: {got:?}");
    }
}

macro_rules! conformance {
    ($name:ident, $backend:expr) => {
        mod $name {
            use super::*;
            #[test]
            fn delivers_a_frame_to_a_subscriber() {
                super::delivers_a_frame_to_a_subscriber($backend)
            }
            #[test]
            fn frames_of_one_publisher_arrive_in_order_without_duplicates() {
                super::frames_of_one_publisher_arrive_in_order_without_duplicates($backend)
            }
            #[test]
            fn late_joiner_gets_the_latest_frame_of_each_publisher() {
                super::late_joiner_gets_the_latest_frame_of_each_publisher($backend)
            }
            #[test]
            fn an_unadvertised_topic_leaves_no_history() {
                super::an_unadvertised_topic_leaves_no_history($backend)
            }
            #[test]
            fn many_publishers_reach_one_subscriber() {
                super::many_publishers_reach_one_subscriber($backend)
            }
            #[test]
            fn malformed_frames_are_counted_and_dropped() {
                super::malformed_frames_are_counted_and_dropped($backend)
            }
            #[test]
            fn frames_name_their_source_and_misrouted_messages_are_dropped() {
                super::frames_name_their_source_and_misrouted_messages_are_dropped($backend)
            }
            #[test]
            fn unsubscribed_topic_delivers_nothing_more() {
                super::unsubscribed_topic_delivers_nothing_more($backend)
            }
            #[test]
            fn zero_timeout_polls_and_blocking_receive_still_wakes() {
                super::zero_timeout_polls_and_blocking_receive_still_wakes($backend)
            }
            #[test]
            fn polled_topics_arrive_with_the_next_receive() {
                super::polled_topics_arrive_with_the_next_receive($backend)
            }
            #[test]
            fn many_topics_of_several_families_are_all_heard() {
                super::many_topics_of_several_families_are_all_heard($backend)
            }
        }
    };
}

// ---- in-memory ----

pub struct MemoryBackend {
    hub: bus_transport::memory::MemoryHub,
    swarm: SwarmName,
}

impl MemoryBackend {
    fn new() -> Self {
        MemoryBackend { hub: bus_transport::memory::MemoryHub::new(), swarm: SwarmName::new(&unique("m")).unwrap() }
    }
}

impl Backend for MemoryBackend {
    type T = bus_transport::memory::MemoryTransport;
    fn endpoint(&mut self) -> Self::T {
        self.hub.connect()
    }
    fn swarm(&self) -> &SwarmName {
        &self.swarm
    }
}

conformance!(memory, MemoryBackend::new());

// ---- iceoryx2 ----

#[cfg(feature = "ipc")]
pub struct IpcBackend {
    prefix: String,
    swarm: SwarmName,
    count: usize,
    /// `IpcConfig::yield_before_blocking` of its endpoints.
    yield_before_blocking: bool,
}

#[cfg(feature = "ipc")]
impl IpcBackend {
    fn new() -> Self {
        let name = unique("bt");
        IpcBackend {
            prefix: format!("{name}_"),
            swarm: SwarmName::new(&name).unwrap(),
            count: 0,
            yield_before_blocking: true,
        }
    }

    /// Endpoints whose receive sleeps at once (`--ipc-no-yield`).
    fn without_yield() -> Self {
        let mut b = Self::new();
        b.yield_before_blocking = false;
        b
    }
}

#[cfg(feature = "ipc")]
impl Backend for IpcBackend {
    type T = bus_transport::ipc::IpcTransport;
    fn endpoint(&mut self) -> Self::T {
        self.count += 1;
        let mut cfg = bus_transport::ipc::IpcConfig::new(16);
        cfg.prefix = Some(self.prefix.clone());
        cfg.node_name = format!("ep{}", self.count);
        cfg.yield_before_blocking = self.yield_before_blocking;
        bus_transport::ipc::IpcTransport::new(cfg).expect("iceoryx2 endpoint")
    }
    fn swarm(&self) -> &SwarmName {
        &self.swarm
    }
}

#[cfg(feature = "ipc")]
impl Drop for IpcBackend {
    fn drop(&mut self) {
        // Every endpoint of this prefix has been dropped by now (they are locals of the
        // test function, which received the backend first).
        let _ = bus_transport::ipc::remove_prefix_leftovers(&self.prefix);
    }
}

#[cfg(feature = "ipc")]
conformance!(ipc, IpcBackend::new());

#[cfg(feature = "ipc")]
conformance!(ipc_no_yield, IpcBackend::without_yield());

/// A blocking receive with nothing to take gives up the CPU once before it sleeps (and
/// counts it); one whose frame is already there takes it without yielding; with the
/// yield off it never yields. Whether a yield finds frames depends on what the scheduler
/// runs meanwhile, so that count is only checked to stay within the yields.
#[cfg(feature = "ipc")]
#[test]
fn a_blocking_receive_yields_the_cpu_once_before_it_sleeps_over_iceoryx2() {
    for (mut b, yields) in [(IpcBackend::new(), 1), (IpcBackend::without_yield(), 0)] {
        let topic = Topic::robot(b.swarm(), 1);
        let (mut publisher, mut subscriber) = connected_pair(&mut b, &topic);
        let mut got = Vec::new();
        // Nobody publishes: the receive looks, yields, looks, sleeps until its timeout.
        assert_eq!(subscriber.receive(Duration::from_millis(20), &mut got).unwrap(), 0);
        let stats = subscriber.stats();
        assert_eq!((stats.yields, stats.found_after_yield), (yields, 0), "{stats:?}");
        // The frame is there before the receive: its first look takes it.
        publisher.publish(&topic, &frame(1, 1)).unwrap();
        let got = collect_until(&mut subscriber, |g| !g.is_empty());
        assert_eq!(parse(&got[0]), (1, 1));
        let stats = subscriber.stats();
        assert_eq!(stats.yields, yields, "a receive that found its frame at once yielded: {stats:?}");
        assert!(stats.found_after_yield <= stats.yields);
    }
}

/// Over iceoryx2 a robot's topic admits one publisher: while its owner lives, no other
/// process on the host can speak on it (a stranger's advertise fails); once the owner is
/// gone, a restarted owner takes the port.
#[cfg(feature = "ipc")]
#[test]
fn a_robots_topic_admits_only_its_owner_over_iceoryx2() {
    let mut b = IpcBackend::new();
    let topic = Topic::robot(b.swarm(), 3);
    let mut owner = b.endpoint();
    owner.advertise(&topic).unwrap();
    let mut stranger = b.endpoint();
    let err = stranger.advertise(&topic).unwrap_err();
    assert!(matches!(err, bus_transport::TransportError::Open { .. }), "{err}");
    drop(owner);
    let mut restarted = b.endpoint();
    restarted.advertise(&topic).expect("the port is free again");
}

/// Four publisher threads notify one pose family while the subscriber drains it, and
/// each publisher's last frame has to arrive woken by the bus, not by a timeout. This
/// covers concurrent notifiers on one listener. The iceoryx2 0.10 race that can swallow a
/// wake-up for good (see `take_notifications` in `ipc/wake.rs`) needs the subscriber to be
/// preempted inside a window of a few instructions: it showed in a 32-process run on two
/// cores, not here, so this test does not reproduce it.
#[cfg(feature = "ipc")]
#[test]
fn ipc_subscriber_never_goes_deaf_under_concurrent_notifiers() {
    const PUBLISHERS: u32 = 4;
    const FRAMES: u64 = 3000;
    let mut b = IpcBackend::new();
    let mut s = b.endpoint();
    let topics: Vec<Topic> = (0..PUBLISHERS).map(|r| Topic::robot(b.swarm(), r)).collect();
    for t in &topics {
        s.subscribe(t).unwrap();
    }
    let barrier = std::sync::Arc::new(std::sync::Barrier::new(PUBLISHERS as usize));
    // Publishers (and their history) stay alive until the subscriber has heard them all.
    let done = std::sync::Arc::new(std::sync::Barrier::new(PUBLISHERS as usize + 1));
    let threads: Vec<_> = (0..PUBLISHERS)
        .map(|r| {
            let mut cfg = bus_transport::ipc::IpcConfig::new(16);
            cfg.prefix = Some(b.prefix.clone());
            cfg.node_name = format!("stress{r}");
            let topic = topics[r as usize].clone();
            let barrier = std::sync::Arc::clone(&barrier);
            let done = std::sync::Arc::clone(&done);
            std::thread::spawn(move || {
                let mut a = bus_transport::ipc::IpcTransport::new(cfg).expect("endpoint");
                a.advertise(&topic).unwrap();
                wait_for_subscriber(&mut a, &topic);
                barrier.wait();
                for seq in 1..=FRAMES {
                    a.publish(&topic, &frame(r, seq)).unwrap();
                }
                done.wait();
                drop(a);
            })
        })
        .collect();
    let end = Instant::now() + DEADLINE;
    let mut last = vec![0u64; PUBLISHERS as usize];
    let mut got = Vec::new();
    let mut timeouts = 0;
    while last.iter().any(|&l| l < FRAMES) {
        assert!(Instant::now() < end, "deaf: last frames heard {last:?} within {DEADLINE:?}");
        got.clear();
        // Long enough that a wake-up lost for good shows as timeouts, short enough to end.
        if s.receive(Duration::from_millis(500), &mut got).unwrap() == 0 {
            timeouts += 1;
        }
        for f in &got {
            let (r, seq) = parse(f);
            last[r as usize] = last[r as usize].max(seq);
        }
    }
    done.wait();
    for t in threads {
        t.join().expect("publisher thread");
    }
    drop(s);
    assert!(timeouts <= 1, "{timeouts} receives timed out while frames were waiting");
}

// ---- zenoh: clients of a router on a loopback port chosen at run time ----

#[cfg(feature = "zenoh")]
pub struct ZenohBackend {
    _router: bus_transport::zenoh::ZenohTransport,
    endpoint: String,
    swarm: SwarmName,
}

#[cfg(feature = "zenoh")]
impl ZenohBackend {
    fn new() -> Self {
        use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport, free_loopback_port};
        let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port().expect("free port"));
        let router = ZenohTransport::new(&ZenohConfig {
            mode: ZenohMode::Router,
            listen: vec![endpoint.clone()],
            ..ZenohConfig::default()
        })
        .expect("zenoh router");
        ZenohBackend { _router: router, endpoint, swarm: SwarmName::new(&unique("z")).unwrap() }
    }
}

#[cfg(feature = "zenoh")]
impl Backend for ZenohBackend {
    type T = bus_transport::zenoh::ZenohTransport;
    fn endpoint(&mut self) -> Self::T {
        use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport};
        ZenohTransport::new(&ZenohConfig {
            mode: ZenohMode::Client,
            connect: vec![self.endpoint.clone()],
            ..ZenohConfig::default()
        })
        .expect("zenoh client")
    }
    fn swarm(&self) -> &SwarmName {
        &self.swarm
    }
}

#[cfg(feature = "zenoh")]
conformance!(zenoh, ZenohBackend::new());

/// Issue 12, item 12: over iceoryx2, frames a flood pushed out of a subscriber's buffer
/// (safe overflow) before it read them were lost without a trace (82,140 of 150,000).
/// Now every frame's header carries its publisher's sequence and the gaps are counted.
#[cfg(feature = "ipc")]
#[test]
fn frames_overwritten_before_they_were_read_are_counted_over_iceoryx2() {
    let mut b = IpcBackend::new();
    let topic = Topic::robot(b.swarm(), 1);
    let mut publisher = b.endpoint();
    let mut subscriber = b.endpoint();
    publisher.advertise(&topic).unwrap();
    subscriber.subscribe(&topic).unwrap();
    wait_for_subscriber(&mut publisher, &topic);
    // The first frame read from a publisher starts its count.
    publisher.publish(&topic, &frame(1, 1)).unwrap();
    let mut got = collect_until(&mut subscriber, |got| !got.is_empty());
    let sent = 201_u64; // the buffer holds 32 (IpcConfig::buffer_depth)
    for seq in 2..=sent {
        publisher.publish(&topic, &frame(1, seq)).unwrap();
    }
    got.extend(collect_until(&mut subscriber, |got| got.last().is_some_and(|f| parse(f).1 == sent)));
    let stats = subscriber.stats();
    assert!(got.len() < sent as usize, "nothing was overwritten: the test shows nothing");
    assert_eq!(stats.frames_overflowed + got.len() as u64, sent, "every frame sent is received or counted: {stats:?}");
}

/// A subscriber reads the last frames of publishers that left before it read them, as
/// many as it keeps departed publishers' connections for (`EXPIRED_CONNECTIONS`): robots
/// leaving a tile between two of its receives.
#[cfg(feature = "ipc")]
#[test]
fn last_frames_of_publishers_gone_before_they_were_read_are_delivered_over_iceoryx2() {
    let mut b = IpcBackend::new();
    let tile = Topic::tile(b.swarm(), 1, 2);
    let mut subscriber = b.endpoint();
    subscriber.subscribe(&tile).unwrap();
    let speakers = bus_transport::ipc::EXPIRED_CONNECTIONS as u32;
    let mut publishers: Vec<_> = (0..speakers).map(|_| b.endpoint()).collect();
    // Every publisher connected and heard once, as a tile's robots are.
    for (r, p) in (0..).zip(&mut publishers) {
        p.advertise(&tile).unwrap();
        wait_for_subscriber(p, &tile);
        p.publish(&tile, &frame(r, 1)).unwrap();
    }
    let heard = collect_until(&mut subscriber, |got| got.len() == speakers as usize);
    assert_eq!(heard.len(), speakers as usize);
    // Each sends its last frame and leaves before the subscriber reads again.
    for (r, mut p) in (0..).zip(publishers) {
        p.publish(&tile, &frame(r, 2)).unwrap();
        drop(p);
    }
    let last = collect_until(&mut subscriber, |got| got.len() == speakers as usize);
    let mut who: Vec<(u32, u64)> = last.iter().map(parse).collect();
    who.sort_unstable();
    assert_eq!(who, (0..speakers).map(|r| (r, 2)).collect::<Vec<_>>());
}

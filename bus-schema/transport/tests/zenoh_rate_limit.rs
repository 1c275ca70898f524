//! A router's rate limit thins what it sends each client on a topic, and nothing else:
//! its own session and other topics get every frame.
#![cfg(feature = "zenoh")]
// Waiting on a condition with a deadline needs the clock.
#![allow(clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use bus_schema::topic::{SwarmName, Topic, TopicKind};
use bus_transport::transport::Transport;
use bus_transport::zenoh::{RateLimit, ZenohConfig, ZenohMode, ZenohTransport, free_loopback_port};
use test_support::unique;

/// Readings published, one a millisecond: a second of a 1 kHz sensor.
const READINGS: usize = 1000;

/// Receives until `want(frames)` holds or the deadline; returns every frame's topic.
fn collect(t: &mut ZenohTransport, deadline: Instant, want: impl Fn(&[Topic]) -> bool) -> Vec<Topic> {
    let (mut got, mut topics) = (Vec::new(), Vec::new());
    while !want(&topics) && Instant::now() < deadline {
        got.clear();
        t.receive(Duration::from_millis(50), &mut got).unwrap();
        topics.extend(got.iter().map(|f| f.topic.clone()));
    }
    topics
}

fn of(topics: &[Topic], topic: &Topic) -> usize {
    topics.iter().filter(|t| *t == topic).count()
}

#[test]
fn a_rate_limited_topic_reaches_a_client_thinned_and_the_router_whole() {
    let ep = format!("tcp/127.0.0.1:{}", free_loopback_port().unwrap());
    let swarm = SwarmName::new(&unique("rl")).unwrap();
    let readings = Topic::new(&swarm, TopicKind::Sensor { sensor_id: 0 });
    let poses = Topic::new(&swarm, TopicKind::Robot { robot_id: 0 });
    let mut router = ZenohTransport::new(&ZenohConfig {
        mode: ZenohMode::Router,
        listen: vec![ep.clone()],
        rate_limits: vec![RateLimit { topic: readings.clone(), max_hz: 20.0 }],
        ..ZenohConfig::default()
    })
    .unwrap();
    let client = || {
        ZenohTransport::new(&ZenohConfig {
            mode: ZenohMode::Client,
            connect: vec![ep.clone()],
            ..ZenohConfig::default()
        })
        .unwrap()
    };
    let (mut publisher, mut robot) = (client(), client());
    for t in [&readings, &poses] {
        router.subscribe(t).unwrap();
        robot.subscribe(t).unwrap();
        publisher.advertise(t).unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(30);
    while !(publisher.has_subscribers(&readings).unwrap() && publisher.has_subscribers(&poses).unwrap()) {
        assert!(Instant::now() < deadline, "the subscriptions never reached the publisher");
    }
    // Paced by the clock, not to synchronise anything: a 1 kHz sensor for a second.
    let start = Instant::now();
    for i in 0..READINGS {
        while start.elapsed() < Duration::from_millis(i as u64) {
            std::hint::spin_loop();
        }
        publisher.publish(&readings, &[1]).unwrap();
    }
    publisher.publish(&poses, &[2]).unwrap();
    // The router's own session gets every reading; the pose, published last, marks the
    // end of what the client is sent.
    let at_router = collect(&mut router, deadline, |t| of(t, &readings) == READINGS);
    assert_eq!(of(&at_router, &readings), READINGS);
    let at_client = collect(&mut robot, deadline, |t| of(t, &poses) == 1);
    assert_eq!(of(&at_client, &poses), 1, "the pose, not rate limited, arrives");
    // 20 a second of the 1000 sent over a second: about 20.
    let thinned = of(&at_client, &readings);
    assert!((1..=READINGS / 10).contains(&thinned), "{thinned} of {READINGS} readings reached the client");
}

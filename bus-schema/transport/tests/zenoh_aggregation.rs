//! A session with aggregated subscriptions declares one subscription to its router for
//! every topic a key expression includes, and still takes each topic's frames as that
//! topic's.
#![cfg(feature = "zenoh")]
// Waiting on a condition with a deadline needs the clock.
#![allow(clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use bus_schema::topic::{SwarmName, Topic};
use bus_transport::transport::Transport;
use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport, free_loopback_port};
use test_support::unique;

/// Waits until `publisher` knows of a subscriber to each of `topics`, or the deadline.
fn wait_for_subscribers(publisher: &mut ZenohTransport, topics: &[Topic], deadline: Instant) {
    while !topics.iter().all(|t| publisher.has_subscribers(t).unwrap()) {
        assert!(Instant::now() < deadline, "the subscriptions never reached the publisher");
    }
}

#[test]
fn a_robot_subscribed_to_every_sensor_declares_one_subscription_to_the_router() {
    let ep = format!("tcp/127.0.0.1:{}", free_loopback_port().unwrap());
    let _router = ZenohTransport::new(&ZenohConfig {
        mode: ZenohMode::Router,
        listen: vec![ep.clone()],
        ..ZenohConfig::default()
    })
    .unwrap();
    let client = |aggregated: Vec<String>| {
        ZenohTransport::new(&ZenohConfig {
            mode: ZenohMode::Client,
            connect: vec![ep.clone()],
            aggregated_subscriptions: aggregated,
            ..ZenohConfig::default()
        })
        .unwrap()
    };
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut publisher = client(Vec::new());
    for aggregate in [true, false] {
        let swarm = SwarmName::new(&unique("ag")).unwrap();
        let sensors: Vec<Topic> = (0..3).map(|i| Topic::sensor(&swarm, i)).collect();
        let mut robot = client(if aggregate { vec![Topic::every_sensor(&swarm)] } else { Vec::new() });
        for t in &sensors[..2] {
            robot.subscribe(t).unwrap();
        }
        for t in &sensors {
            publisher.advertise(t).unwrap();
        }
        wait_for_subscribers(&mut publisher, &sensors[..2], deadline);
        // The router's subscription is to every sensor, the third included, or to the
        // two topics the robot subscribed to; declarations of one session come in order.
        assert_eq!(publisher.has_subscribers(&sensors[2]).unwrap(), aggregate, "aggregated: {aggregate}");
        // Each subscribed topic's frames come as that topic's; the third sensor's reach
        // the aggregating session and no further.
        for (k, t) in sensors.iter().enumerate() {
            publisher.publish(t, &[k as u8]).unwrap();
        }
        let mut heard = Vec::new();
        while heard.len() < 2 && Instant::now() < deadline {
            let mut got = Vec::new();
            robot.receive(Duration::from_millis(50), &mut got).unwrap();
            heard.extend(got.into_iter().map(|f| (f.topic, f.payload[0])));
        }
        heard.sort_by_key(|(_, p)| *p);
        assert_eq!(heard, [(sensors[0].clone(), 0), (sensors[1].clone(), 1)], "aggregated: {aggregate}");
    }
}

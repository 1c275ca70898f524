//! A zenoh endpoint's liveliness token is visible to others while it lives and gone
//! after it is dropped.
#![cfg(feature = "zenoh")]
// Waiting on a condition with a deadline needs the clock.
#![allow(clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use bus_schema::topic::{SwarmName, Topic};
use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport, free_loopback_port};
use test_support::unique;
use zenoh::Wait;

fn alive_tokens(watcher: &ZenohTransport, key: &str) -> usize {
    let replies = watcher.session().liveliness().get(key).timeout(Duration::from_secs(2)).wait().expect("get");
    let mut n = 0;
    while let Ok(r) = replies.recv() {
        if r.result().is_ok() {
            n += 1;
        }
    }
    n
}

#[test]
fn liveliness_token_lives_as_long_as_the_endpoint() {
    let ep = format!("tcp/127.0.0.1:{}", free_loopback_port().unwrap());
    let router = ZenohTransport::new(&ZenohConfig {
        mode: ZenohMode::Router,
        listen: vec![ep.clone()],
        ..ZenohConfig::default()
    })
    .unwrap();
    let swarm = SwarmName::new(&unique("lv")).unwrap();
    let token = Topic::alive(&swarm, "robot-3").unwrap();
    assert_eq!(token.as_str(), format!("cvt/{swarm}/alive/robot-3"));
    let robot = ZenohTransport::new(&ZenohConfig {
        mode: ZenohMode::Client,
        connect: vec![ep.clone()],
        liveliness_token: Some(token.clone()),
        ..ZenohConfig::default()
    })
    .unwrap();
    let pattern = format!("cvt/{swarm}/alive/*");
    let end = Instant::now() + Duration::from_secs(10);
    while alive_tokens(&router, &pattern) != 1 {
        assert!(Instant::now() < end, "token never seen");
    }
    drop(robot);
    while alive_tokens(&router, &pattern) != 0 {
        assert!(Instant::now() < end, "token outlived its endpoint");
    }
}

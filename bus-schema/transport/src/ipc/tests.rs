//! Unit tests of the iceoryx2 backend's pure parts (sizing, wake-up names and ids).

use super::*;

#[test]
fn ipc_config_reads_kebab_case_and_defaults_the_rest() {
    let c: IpcConfig = serde_json::from_str(r#"{"swarm-size": 200, "prefix": "run7_"}"#).unwrap();
    assert_eq!(c.swarm_size, 200);
    assert_eq!(c.prefix.as_deref(), Some("run7_"));
    assert_eq!(c.buffer_depth, 32);
    assert_eq!(c.max_frame_len, MAX_FRAME_LEN);
    assert!(serde_json::from_str::<IpcConfig>(r#"{"swarm_size": 1}"#).is_err(), "unknown key refused");
}

#[test]
fn topics_wake_their_family_with_their_own_id() {
    let swarm = bus_schema::topic::SwarmName::new("lab").unwrap();
    let max = IpcConfig::new(32).max_event_id();
    assert_eq!(wake_family(&Topic::robot(&swarm, 7)), "cvt/lab/robot");
    assert_eq!(own_wake(&Topic::robot(&swarm, 7)), Some("cvt/lab/robot/7"));
    assert_eq!(wake_family(&Topic::tile(&swarm, 1, 2)), "cvt/lab/tile/1");
    assert_eq!(own_wake(&Topic::tile(&swarm, 1, 2)), Some("cvt/lab/tile/1/2"));
    assert_eq!(own_wake(&Topic::sensor(&swarm, 7)), None);
    assert_eq!(wake_family(&Topic::sensor(&swarm, 7)), "cvt/lab/sensor");
    assert_eq!(wake_family(&Topic::light(&swarm)), "cvt/lab");
    let ids: std::collections::BTreeSet<usize> =
        (0..40).map(|r| wake_event_id(&Topic::robot(&swarm, r), max)).collect();
    assert_eq!(ids.len(), 40, "every robot of a 32-process swarm (plus spares) has an id of its own");
    assert_eq!(wake_event_id(&Topic::robot(&swarm, 41), max), 0, "ids wrap past the largest");
    assert!(owned_by_one(&Topic::robot(&swarm, 3)) && owned_by_one(&Topic::sensor(&swarm, 0)));
    assert!(owned_by_one(&Topic::light(&swarm)) && !owned_by_one(&Topic::tile(&swarm, 1, 2)));
    assert!(wake_event_id(&Topic::light(&swarm), max) <= max);
    assert!(wake_event_id(&Topic::tile(&swarm, 3, 4), max) <= max);
}

#[test]
fn ports_per_service_cover_the_swarm_and_spares() {
    // 64 processes + 8 spare ports = 72 publishers, subscribers and nodes per service.
    assert_eq!(IpcConfig::new(64).ports(), 72);
}

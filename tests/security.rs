//! Zenoh over TLS with mutual authentication and an access-control list: only swarm
//! members may publish poses and readings.
//!
//! The test makes a certificate authority and certificates at run time (rcgen): the
//! router's, one per member (robots `robot-0..2`, the test's `sensors` and `observer`
//! clients), an `intruder` signed by the swarm's CA but outside the ACL, and a `robot-1`
//! signed by a rogue CA. `sim-harness router` listens on TLS only, demands client
//! certificates, and allows members every message on the swarm's keys; everything else
//! is denied. Three real agents run as TLS clients while the test plays the sensors.
//!
//! Shown: a client with a rogue certificate, and a plain-TCP client, cannot connect; the
//! intruder connects, yet none of its poses (robot 1's id, and robot 3's, which no member
//! uses) nor its reading reaches anyone; a member publishing the same robot-3 pose does
//! get through (the control that makes the test able to fail).
// Deadlines read the clock (waits are on conditions, never sleeps).
#![allow(clippy::disallowed_methods)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bus_schema::message::{Message, PoseMsg, ReadingMsg, Stamp};
use bus_schema::topic::{SwarmName, TopicKind};
use bus_transport::tls::{Authority, write_client_config, write_router_config};
use bus_transport::transport::{Bus, Received};
use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport};
use robot::node::{NodeReport, StopReason};
use test_support::unique;

fn authority(name: &str) -> Authority {
    Authority::new(name).expect("CA")
}

/// Writes `<file>.pem` and `<file>.key` with common name `cn`, signed by `ca`.
fn identity(dir: &Path, ca: &Authority, cn: &str, file: &str) {
    ca.write_identity(dir, cn, file).expect("identity");
}

fn client_config(dir: &Path, file: &str) -> PathBuf {
    write_client_config(dir, file).expect("client config")
}

fn tls_client(config: &Path, endpoint: &str) -> Result<ZenohTransport, bus_transport::TransportError> {
    ZenohTransport::new(&ZenohConfig {
        mode: ZenohMode::Client,
        connect: vec![endpoint.to_owned()],
        config_file: Some(config.to_path_buf()),
        ..ZenohConfig::default()
    })
}

fn pose(robot_id: u32, position: [f64; 2], round: u64) -> Message {
    Message::Pose(PoseMsg {
        robot_id,
        stamp: Stamp::Sequence(round),
        position,
        velocity: [0.0, 0.0],
        timestamp_ns: 0,
        previous: None,
    })
}

fn is_pose(r: &Received, id: u32, at: [f64; 2]) -> bool {
    matches!(&r.message, Message::Pose(p) if p.robot_id == id && p.position == at)
}

#[test]
fn only_members_with_certificates_in_the_acl_can_publish_and_each_only_on_its_own_topics() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let swarm_text = unique("sec");
    let swarm = SwarmName::new(&swarm_text).expect("swarm");
    let ca = authority("cvt swarm CA");
    let rogue = authority("rogue CA");
    std::fs::write(d.join("ca.pem"), ca.pem()).expect("ca.pem");
    let members = ["robot-0", "robot-1", "robot-2", "robot-3", "sensors", "observer"];
    identity(d, &ca, "router", "router");
    for m in members {
        identity(d, &ca, m, m);
    }
    identity(d, &ca, "intruder", "intruder");
    identity(d, &rogue, "robot-1", "rogue");
    let router_cfg = write_router_config(d, &swarm, &members).expect("members by the ACL's table");
    let port = bus_transport::backend::free_loopback_port().expect("port");
    let endpoint = format!("tls/localhost:{port}");
    let router = common::Proc(
        Command::new(common::bin("sim-harness"))
            .args(["router", "--listen", &format!("tls/127.0.0.1:{port}"), "--zenoh-config"])
            .arg(&router_cfg)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join("router.log")).expect("log"))
            .env("RUST_LOG", "info")
            .spawn()
            .expect("spawn the router"),
    );
    common::wait_for_listener(([127, 0, 0, 1], port).into(), &d.join("router.log"));

    // Strangers: a rogue CA's certificate, and plain TCP, cannot connect at all.
    let rogue_cfg = client_config(d, "rogue");
    assert!(tls_client(&rogue_cfg, &endpoint).is_err(), "a rogue-CA certificate must not connect");
    let plain = ZenohTransport::new(&ZenohConfig {
        mode: ZenohMode::Client,
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..ZenohConfig::default()
    });
    assert!(plain.is_err(), "a plain-TCP client must not connect to the TLS router");

    // Members: the test's sensors and observer; three agents.
    let member = tls_client(&client_config(d, "sensors"), &endpoint);
    let member = member.unwrap_or_else(|e| {
        panic!(
            "a member cannot connect: {e}\nrouter log:\n{}",
            std::fs::read_to_string(d.join("router.log")).unwrap_or_default()
        )
    });
    let mut sensors = Bus::new(swarm.clone(), member);
    let mut observer = Bus::new(swarm.clone(), tls_client(&client_config(d, "observer"), &endpoint).expect("observer"));
    for id in 0..4 {
        observer.subscribe(TopicKind::Robot { robot_id: id }).expect("subscribe");
    }
    observer.subscribe(TopicKind::Sensor { sensor_id: 0 }).expect("subscribe");
    let starts = ["0.25,0.25", "0.75,0.25", "0.25,0.75"];
    let mut agents: Vec<common::Proc> = starts
        .iter()
        .enumerate()
        .map(|(id, start)| {
            let cfg = client_config(d, &format!("robot-{id}"));
            let child = Command::new(common::bin("agent"))
                .args(["--transport", "zenoh", "--zenoh-mode", "client", "--connect", &endpoint, "--zenoh-config"])
                .arg(&cfg)
                .args(["--swarm", &swarm_text, "--id", &id.to_string(), "--start", start, "--mode", "async"])
                .args(["--duration-s", "8", "--max-pose-age-s", "1.0", "--phase-s", &format!("{}", 0.05 * id as f64)])
                .args(["--max-robots", "4", "--max-sensors", "9", "--start-readings", "9"])
                .env("RUST_LOG", "info")
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(std::fs::File::create(d.join(format!("agent-{id}.log"))).expect("log"))
                .spawn()
                .expect("spawn agent");
            common::Proc(child)
        })
        .collect();

    // The intruder: a valid certificate of the swarm's CA, but not in the ACL.
    let mut intruder = Bus::new(swarm.clone(), tls_client(&client_config(d, "intruder"), &endpoint).expect("intruder"));
    let (fake_1, fake_3) = ([0.02, 0.02], [0.5, 0.5]);
    let mut heard = Vec::new();
    let end = Instant::now() + Duration::from_secs(60);
    let mut sequence = 0_u64;
    let mut running = agents.len();
    while running > 0 {
        assert!(Instant::now() < end, "agents still running after 60 s");
        sequence += 1;
        const GRID: [f64; 3] = [1.0 / 6.0, 0.5, 5.0 / 6.0];
        for (k, q) in GRID.iter().flat_map(|&x| GRID.map(|y| [x, y])).enumerate() {
            let intensity = q[0].hypot(q[1]).powf(-0.3);
            let r = ReadingMsg { sensor_id: k as u32, position: q, intensity, sequence, timestamp_ns: 0 };
            sensors.publish(&Message::Reading(r)).expect("publish reading");
        }
        for fake in [pose(1, fake_1, 1_000 + sequence), pose(3, fake_3, sequence)] {
            intruder.publish(&fake).expect("the intruder's put is local; the router drops it");
            // A member with a valid certificate in the ACL forges other members' poses:
            // the router drops them too (it speaks only on the sensors' topics).
            sensors.publish(&fake).expect("the member's put is local; the router drops it");
        }
        let bogus = ReadingMsg {
            sensor_id: 0,
            position: [0.9, 0.9],
            intensity: 1e6,
            sequence: 1_000_000 + sequence,
            timestamp_ns: 0,
        };
        intruder.publish(&Message::Reading(bogus)).expect("publish bogus reading");
        observer.receive(Duration::from_millis(20), &mut heard).expect("receive");
        running = agents.iter_mut().map(|a| a.0.try_wait().expect("try_wait").is_none()).filter(|&r| r).count();
    }
    let reports: Vec<NodeReport> = (agents.iter_mut().enumerate())
        .map(|(id, a)| {
            let report = a.report_as::<agent_report::ProcessReport>(Instant::now());
            report
                .unwrap_or_else(|e| {
                    let log = std::fs::read_to_string(d.join(format!("agent-{id}.log"))).unwrap_or_default();
                    panic!("agent {id}: {e}\nits log:\n{log}")
                })
                .node
        })
        .collect();

    // Nothing of the intruder reached a member.
    assert!(!heard.iter().any(|r| is_pose(r, 1, fake_1) || is_pose(r, 3, fake_3)), "an intruder's pose got through");
    assert!(
        !heard.iter().any(|r| matches!(&r.message, Message::Reading(q) if q.intensity == 1e6)),
        "the intruder's reading got through"
    );
    for id in 0..3 {
        assert!(heard.iter().any(|r| matches!(&r.message, Message::Pose(p) if p.robot_id == id)), "robot {id} heard");
    }
    for (id, r) in reports.iter().enumerate() {
        assert_eq!(r.stop, Some(StopReason::Duration), "agent {id}: {r:?}");
        let dropped: Vec<u32> = r.dropped.iter().map(|x| x.id).collect();
        assert!(!dropped.contains(&3), "agent {id} once held a robot 3 (the intruder's): {r:?}");
        assert_eq!(r.refused.foreign_source, 0, "agent {id} even saw the fakes: {r:?}");
        let [ex, ey] = r.light_estimate.expect("estimate");
        assert!(ex.hypot(ey) < 0.05, "agent {id} estimates the light at ({ex}, {ey}): a bogus reading counted");
    }

    // The control: robot 3's pose from robot 3's certificate gets through the router.
    let mut robot_3 = Bus::new(swarm.clone(), tls_client(&client_config(d, "robot-3"), &endpoint).expect("robot 3"));
    let control = [0.4, 0.4];
    let end = Instant::now() + Duration::from_secs(10);
    let mut got = Vec::new();
    while !got.iter().any(|r| is_pose(r, 3, control)) {
        assert!(Instant::now() < end, "a member's own pose did not get through: the ACL blocks too much");
        robot_3.publish(&pose(3, control, 1)).expect("publish control");
        observer.receive(Duration::from_millis(50), &mut got).expect("receive");
    }
    drop(router);
}

/// The example configs in `deploy/zenoh` are valid zenoh configs.
#[test]
fn the_shipped_zenoh_configs_parse() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/zenoh");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("deploy/zenoh") {
        let path = entry.expect("entry").path();
        let config = ZenohConfig { config_file: Some(path.clone()), ..ZenohConfig::default() };
        config.to_zenoh().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        n += 1;
    }
    assert!(n >= 3, "router, client and peer configs shipped");
}

/// Runs `deploy/make-certs.sh DIR SWARM localhost MEMBERS...`.
fn make_certs(dir: &Path, swarm: &str, members: &[&str]) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/make-certs.sh");
    let made = Command::new("bash")
        .arg(&script)
        .arg(dir)
        .args([swarm, "localhost"])
        .args(members)
        .output()
        .expect("run make-certs.sh");
    assert!(made.status.success(), "make-certs.sh: {}", String::from_utf8_lossy(&made.stderr));
}

/// `bus-probe bench --link tls` (the README's TLS latency figures) runs on the deployment's
/// own configs: TLS, mutual authentication and the ACL. Every pose arrives.
#[test]
fn the_bus_bench_runs_over_tls_with_the_deployed_configs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let swarm = unique("tlsbench");
    // The bench publishes robot 0's poses: it holds robot 0's certificate.
    make_certs(d, &swarm, &["robot-0"]);
    let out = Command::new(common::bin("bus-probe"))
        .args(["--transport", "zenoh", "--swarm", &swarm, "--zenoh-config"])
        .arg(d.join("router.json5"))
        .args(["bench", "--link", "tls", "--count", "200", "--rate-hz", "400", "--publisher-zenoh-config"])
        .arg(d.join("robot-0.json5"))
        .output()
        .expect("run bus-probe bench");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "bench failed: {text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("received=200/200 lost=0"), "poses lost over TLS: {text}");
}

/// `deploy/make-certs.sh` makes certificates and configs that members can use: a robot's
/// pose reaches the observer through a router started from the generated config.
#[test]
fn the_deploy_script_makes_certificates_and_configs_that_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let swarm_text = unique("dep");
    make_certs(d, &swarm_text, &["robot-0", "observer"]);
    let port = bus_transport::backend::free_loopback_port().expect("port");
    let _router = common::Proc(
        Command::new(common::bin("sim-harness"))
            .args(["router", "--listen", &format!("tls/127.0.0.1:{port}"), "--zenoh-config"])
            .arg(d.join("router.json5"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join("router.log")).expect("log"))
            .spawn()
            .expect("spawn the router"),
    );
    common::wait_for_listener(([127, 0, 0, 1], port).into(), &d.join("router.log"));
    let endpoint = format!("tls/localhost:{port}");
    let swarm = SwarmName::new(&swarm_text).expect("swarm");
    let mut robot = Bus::new(swarm.clone(), tls_client(&d.join("robot-0.json5"), &endpoint).expect("robot-0"));
    let mut observer = Bus::new(swarm, tls_client(&d.join("observer.json5"), &endpoint).expect("observer"));
    observer.subscribe(TopicKind::Robot { robot_id: 0 }).expect("subscribe");
    let at = [0.3, 0.3];
    let mut got = Vec::new();
    let end = Instant::now() + Duration::from_secs(10);
    let mut k = 0;
    while !got.iter().any(|r| is_pose(r, 0, at)) {
        assert!(Instant::now() < end, "robot-0's pose did not reach the observer");
        k += 1;
        robot.publish(&pose(0, at, k)).expect("publish");
        observer.receive(Duration::from_millis(50), &mut got).expect("receive");
    }
}

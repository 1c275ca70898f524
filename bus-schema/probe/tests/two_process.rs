//! Two (or three) `bus-probe` processes exchange poses over iceoryx2 and over zenoh.
//!
//! Each test uses its own swarm name and iceoryx2 prefix, loopback ports chosen at run
//! time and multicast off. Every child has its own timeout (`--timeout-s`,
//! `--wait-subscriber-s`) and is killed and reaped if the test fails, so nothing hangs
//! or leaks.

use std::io::{BufRead, BufReader, Read};
use std::process::{ChildStdout, Command, Stdio};

use test_support::{Proc, unique};

const PROBE: &str = env!("CARGO_BIN_EXE_bus-probe");

fn spawn(args: &[String]) -> Proc {
    Proc(Command::new(PROBE).args(args).stdin(Stdio::piped()).stdout(Stdio::piped()).spawn().expect("spawn bus-probe"))
}

/// Reads the child's first line, which must be `ready`.
fn expect_ready(child: &mut Proc) -> BufReader<ChildStdout> {
    let mut out = BufReader::new(child.0.stdout.take().expect("stdout"));
    let mut line = String::new();
    out.read_line(&mut line).expect("read ready");
    assert_eq!(line.trim(), "ready", "child did not get ready");
    out
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| (*s).to_owned()).collect()
}

/// Runs echo (already spawned, `ready` read) against a publisher and checks 5 poses.
fn check_echo_receives_five_poses(mut echo: Proc, mut out: BufReader<ChildStdout>, publisher_args: Vec<String>) {
    let mut publisher = Proc(Command::new(PROBE).args(publisher_args).stdout(Stdio::null()).spawn().expect("spawn"));
    assert!(publisher.0.wait().expect("wait publisher").success(), "publisher failed");
    let mut text = String::new();
    out.read_to_string(&mut text).expect("read echo");
    assert!(echo.0.wait().expect("wait echo").success(), "echo failed; printed:\n{text}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 5, "{text}");
    // Pose k sits at x = 0.25 + 0.001 k (see `bus-probe publish`).
    assert!(
        lines[0].starts_with("pose robot_id=1 seq=1 x=0.251000 y=0.750000 vx=0.100000 vy=0.000000"),
        "{}",
        lines[0]
    );
    assert!(lines[4].starts_with("pose robot_id=1 seq=5 x=0.255000"), "{}", lines[4]);
}

#[test]
fn poses_cross_two_processes_over_iceoryx2() {
    let name = unique("tp");
    let common = strings(&["--transport", "ipc", "--swarm", &name, "--ipc-prefix", &format!("{name}_")]);
    let mut echo =
        spawn(&[common.clone(), strings(&["echo", "--robots", "1", "--count", "5", "--timeout-s", "20"])].concat());
    let out = expect_ready(&mut echo);
    let publish = [common, strings(&["publish", "--robot-id", "1", "--count", "5", "--rate-hz", "100"])].concat();
    check_echo_receives_five_poses(echo, out, publish);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

fn free_endpoint() -> String {
    let port = bus_transport::zenoh::free_loopback_port().expect("free port");
    format!("tcp/127.0.0.1:{port}")
}

#[test]
fn poses_cross_two_zenoh_peers() {
    let name = unique("zp");
    let ep = free_endpoint();
    let common = strings(&["--transport", "zenoh", "--swarm", &name, "--zenoh-mode", "peer"]);
    let echo_args =
        [common.clone(), strings(&["--listen", &ep, "echo", "--robots", "1", "--count", "5", "--timeout-s", "20"])]
            .concat();
    let mut echo = spawn(&echo_args);
    let out = expect_ready(&mut echo);
    let publish =
        [common, strings(&["--connect", &ep, "publish", "--robot-id", "1", "--count", "5", "--rate-hz", "100"])]
            .concat();
    check_echo_receives_five_poses(echo, out, publish);
}

#[test]
fn poses_cross_zenoh_clients_through_a_router_process() {
    let name = unique("zr");
    let ep = free_endpoint();
    let mut router = spawn(&strings(&["--transport", "zenoh", "--listen", &ep, "router"]));
    let _router_out = expect_ready(&mut router);
    let common = strings(&["--transport", "zenoh", "--swarm", &name, "--zenoh-mode", "client", "--connect", &ep]);
    let mut echo =
        spawn(&[common.clone(), strings(&["echo", "--robots", "1", "--count", "5", "--timeout-s", "20"])].concat());
    let out = expect_ready(&mut echo);
    let publish = [common, strings(&["publish", "--robot-id", "1", "--count", "5", "--rate-hz", "100"])].concat();
    check_echo_receives_five_poses(echo, out, publish);
    drop(router.0.stdin.take()); // router exits on stdin EOF
    assert!(router.0.wait().expect("wait router").success());
}

/// A robot restarted after its process was killed gets its topic's one publisher port
/// back: its advertise finds the port held by the dead node, removes the dead nodes and
/// tries again, and the robot's subscriber, alive throughout, hears the restarted one.
#[test]
fn a_restarted_robot_removes_the_dead_node_holding_its_port_when_it_advertises() {
    use bus_transport::ipc::{IpcConfig, IpcTransport, iceoryx2_config, remove_dead_nodes};
    use bus_transport::transport::Transport;
    let name = unique("restart");
    let prefix = format!("{name}_");
    let swarm = bus_schema::SwarmName::new(&name).unwrap();
    let topic = bus_schema::Topic::robot(&swarm, 1);
    let mut c = IpcConfig::new(16);
    c.prefix = Some(prefix.clone());
    let mut listener = IpcTransport::new(c.clone()).unwrap();
    listener.subscribe(&topic).unwrap();
    let common = strings(&["--transport", "ipc", "--swarm", &name, "--ipc-prefix", &prefix, "--swarm-size", "16"]);
    let mut robot =
        spawn(&[common, strings(&["publish", "--robot-id", "1", "--count", "100000", "--rate-hz", "100"])].concat());
    // Its first pose proves it holds the port (a receive returns once it has frames).
    let mut got = Vec::new();
    listener.receive(std::time::Duration::from_secs(20), &mut got).unwrap();
    assert!(!got.is_empty(), "no pose from the robot's process within 20 s");
    robot.0.kill().expect("SIGKILL"); // no chance to clean up
    robot.0.wait().expect("reap");
    let mut restarted = IpcTransport::new(c).unwrap();
    restarted.advertise(&topic).expect("the dead node's port is taken back");
    assert_eq!(restarted.dead_nodes_removed(), 1);
    let cfg = iceoryx2_config(Some(&prefix), None).unwrap();
    assert_eq!(remove_dead_nodes(&cfg).unwrap(), 0, "nothing is left to remove");
    let join = bus_schema::Message::Join(bus_schema::JoinMsg { robot_id: 1, round: 7, timestamp_ns: 0 });
    restarted.publish(&topic, &bus_schema::encode(&join)).unwrap();
    // Frames the killed robot sent before it died may come first.
    let end = std::time::Duration::from_secs(10);
    let mut got = Vec::new();
    while !got
        .iter()
        .any(|f: &bus_transport::transport::ReceivedFrame| bus_schema::decode(&f.payload).ok() == Some(join.clone()))
    {
        got.clear();
        assert!(listener.receive(end, &mut got).unwrap() > 0, "the restarted robot's Join did not arrive");
    }
    drop((restarted, listener));
    let _ = bus_transport::ipc::remove_prefix_leftovers(&prefix);
}

#[test]
fn a_killed_iceoryx2_process_is_found_dead_and_its_topic_works_again() {
    use bus_transport::ipc::{IpcConfig, IpcTransport, iceoryx2_config, remove_dead_nodes};
    use bus_transport::transport::Transport;
    let name = unique("kill");
    let prefix = format!("{name}_");
    let common = strings(&["--transport", "ipc", "--swarm", &name, "--ipc-prefix", &prefix]);
    let mut echo = spawn(&[common, strings(&["echo", "--robots", "1", "--timeout-s", "30"])].concat());
    let _out = expect_ready(&mut echo);
    echo.0.kill().expect("SIGKILL"); // no chance to clean up
    echo.0.wait().expect("reap"); // a zombie would still hold its lock and look alive
    let cfg = iceoryx2_config(Some(&prefix), None).unwrap();
    assert_eq!(remove_dead_nodes(&cfg).unwrap(), 1, "the killed node is found dead and removed");
    assert_eq!(remove_dead_nodes(&cfg).unwrap(), 0, "nothing is left to remove");
    // The same topic works again for a new pair of endpoints.
    let swarm = bus_schema::SwarmName::new(&name).unwrap();
    let topic = bus_schema::Topic::robot(&swarm, 1);
    let mut c = IpcConfig::new(16);
    c.prefix = Some(prefix.clone());
    let mut a = IpcTransport::new(c.clone()).unwrap();
    let mut s = IpcTransport::new(c).unwrap();
    a.advertise(&topic).unwrap();
    s.subscribe(&topic).unwrap();
    assert!(a.has_subscribers(&topic).unwrap());
    a.publish(
        &topic,
        &bus_schema::encode(&bus_schema::Message::Join(bus_schema::JoinMsg { robot_id: 1, round: 0, timestamp_ns: 0 })),
    )
    .unwrap();
    let mut got = Vec::new();
    s.receive(std::time::Duration::from_secs(10), &mut got).unwrap();
    assert_eq!(got.len(), 1);
    drop((a, s));
    let _ = bus_transport::ipc::remove_prefix_leftovers(&prefix);
}

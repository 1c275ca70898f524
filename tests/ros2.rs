//! The swarm next to ROS 2, tested against clients no one here wrote: four agents drive
//! four stand-in ROS 2 differential-drive robots (`tests/python/ros2_unicycle_robot.py`:
//! PyPI `eclipse-zenoh` and `rosbags`, rmw_zenoh's key layout, attachment and liveliness
//! tokens) over one Zenoh router, and `tests/python/ros2_graph.py` sees the graph as
//! `ros2 topic list` and `ros2 topic echo` would: the agents' nodes and topics from their
//! liveliness tokens, every sample decoded by `rosbags` with its type hash checked, and
//! the observer's mirror of the swarm (`sim-harness observe --ros2-connect`).
//!
//! Shown: the unicycles reach the paper's square within 0.02 m of the in-process
//! double-integrator run of the same length; an agent whose robot never publishes a pose fails with an
//! error naming the topic; the robots are left with a zero command when the agents end.
// Deadlines read the clock (every wait is on a condition with a deadline).
#![allow(clippy::disallowed_methods)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use agent_report::{BodyReport, ProcessReport};
use bus_transport::zenoh::free_loopback_port;
use harness::observe::ObserveFacts;
use harness::scenario::Scenario;
use harness::sim::{Mode, simulate};
use robot::config::{Pacing, RawBody, RawRos2, RawRos2Body};
use robot::node::StopReason;
use test_support::{Proc, bin, python, unique, wait_for_listener};

/// How far the unicycles may end from the double-integrator run, metres (the bar).
const SAME_SQUARE_M: f64 = 0.02;

/// The paper's scenario run for 15 s (75 rounds, in real time), past its convergence at
/// 7.4 s: the unicycles start facing every way and lag their plans at first.
fn paper_for_15_s() -> Scenario {
    let file = Scenario::load_file_with("paper", &["duration-s=15".to_owned()]).expect("paper");
    Scenario::from_file(file).expect("paper for 15 s")
}

const DEADLINE: Duration = Duration::from_secs(120);

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python").join(name)
}

fn py() -> PathBuf {
    python(&["zenoh", "rosbags"], "\"eclipse-zenoh==1.10.*\" \"rosbags==0.11.*\"")
}

/// A Zenoh router on a free loopback port, logging to `dir/router.log`.
fn router(dir: &Path) -> (Proc, String) {
    let port = free_loopback_port().expect("a free port");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let log = dir.join("router.log");
    let p = Proc::spawn(
        Command::new(bin("sim-harness"))
            .args(["router", "--listen", &endpoint])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).expect("router log")),
    );
    wait_for_listener(([127, 0, 0, 1], port).into(), &log);
    (p, endpoint)
}

/// The paper's nine sensors, each replaying its noise-free reading of the paper's light.
fn sensors(dir: &Path, scenario: &Scenario, swarm: &str, endpoint: &str) -> Vec<Proc> {
    (scenario.sensors.iter().enumerate())
        .map(|(id, q)| {
            let csv = dir.join(format!("sensor-{id}.csv"));
            std::fs::write(&csv, format!("intensity\n{}\n", scenario.light.intensity_at(*q))).expect("replay file");
            Proc::spawn(
                Command::new(bin("sensor-node"))
                    .args(["--id", &id.to_string(), "--position", &q.x.to_string(), &q.y.to_string()])
                    .args(["--source", "replay", "--replay-at-end", "loop", "--rate-hz", "10", "--replay-path"])
                    .arg(&csv)
                    .args(["--transport", "zenoh", "--zenoh-mode", "client", "--connect", endpoint, "--swarm", swarm])
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(std::fs::File::create(dir.join(format!("sensor-{id}.log"))).expect("log")),
            )
        })
        .collect()
}

/// A stand-in robot and the lines it prints.
struct StandIn {
    proc: Proc,
    lines: mpsc::Receiver<String>,
}

impl StandIn {
    /// The next JSON line whose text contains `needle`, before `deadline`.
    fn line(&self, needle: &str, deadline: Instant) -> serde_json::Value {
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) if line.contains(needle) => return serde_json::from_str(&line).expect("a JSON line"),
                Ok(_) => {}
                Err(e) => panic!("the stand-in robot printed no {needle} line: {e}"),
            }
        }
    }
}

/// A stand-in robot in namespace `/robot_<id>` at `(x, y)` facing `heading`; waits until it
/// says it is ready.
fn stand_in_robot(dir: &Path, id: usize, x: f64, y: f64, heading: f64, endpoint: &str) -> StandIn {
    stand_in_robot_with(dir, id, x, y, heading, endpoint, &[])
}

/// [`stand_in_robot`] with more of the script's flags.
fn stand_in_robot_with(dir: &Path, id: usize, x: f64, y: f64, heading: f64, endpoint: &str, extra: &[&str]) -> StandIn {
    let mut proc = Proc::spawn(
        Command::new(py())
            .arg(script("ros2_unicycle_robot.py"))
            .args(["--connect", endpoint, "--namespace", &format!("/robot_{id}")])
            .args(["--start", &format!("{x},{y},{heading}")])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(dir.join(format!("robot-{id}.log"))).expect("log")),
    );
    let stdout = proc.0.stdout.take().expect("stdout");
    let (tx, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let robot = StandIn { proc, lines };
    robot.line("\"ready\"", Instant::now() + DEADLINE);
    robot
}

/// Robot `id`'s agent config: the paper's parameters, a ROS 2 body in `/robot_<id>`.
fn agent_config(dir: &Path, scenario: &Scenario, id: u32, swarm: &str, endpoint: &str) -> PathBuf {
    let mut raw = scenario.agent_config(id, Mode::Sync, Pacing::RealTime, scenario.robots.len());
    raw.swarm = swarm.to_owned();
    raw.ros2 = Some(RawRos2 {
        connect: vec![endpoint.to_owned()],
        domain_id: 0,
        namespace: None,
        distro: Default::default(),
        publish: true,
    });
    let body: RawRos2Body = toml::from_str("first-pose-timeout-s = 20.0").expect("body table");
    raw.body = RawBody::Ros2(body);
    let path = dir.join(format!("agent-{id}.toml"));
    std::fs::write(&path, toml::to_string(&raw).expect("toml")).expect("config");
    path
}

fn agent(dir: &Path, id: u32, config: &Path, endpoint: &str) -> Proc {
    Proc::spawn(
        Command::new(bin("agent"))
            .arg("--config")
            .arg(config)
            .args(["--transport", "zenoh", "--zenoh-mode", "client", "--connect", endpoint])
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(dir.join(format!("agent-{id}.log"))).expect("log")),
    )
}

fn log(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_default()
}

/// The ROS 2 body's part of an agent's report, if it has one.
fn body_of(report: &ProcessReport) -> Option<&BodyReport> {
    report.ros2.as_ref()?.body.as_ref()
}

#[test]
fn four_agents_drive_four_ros2_unicycles_to_the_papers_square() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let scenario = paper_for_15_s();
    let swarm = unique("ros");
    let (_router, endpoint) = router(dir);
    let _sensors = sensors(dir, &scenario, &swarm, &endpoint);
    // An observer that records the run and mirrors it as ROS 2 topics under /swarm.
    let observed = dir.join("observe");
    let mut observer = Proc::spawn(
        Command::new(bin("sim-harness"))
            .args(["observe", "paper", "--set", "duration-s=15", "--mode", "sync", "--duration-s", "90", "--out"])
            .arg(&observed)
            .args(["--transport", "zenoh", "--zenoh-mode", "client", "--connect", &endpoint, "--swarm", &swarm])
            .args(["--ros2-connect", &endpoint])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(dir.join("observer.log")).expect("log")),
    );
    // The robots stand at the paper's starts, facing four different ways.
    let robots: Vec<StandIn> = (scenario.robots.iter().enumerate())
        .map(|(i, p)| stand_in_robot(dir, i, p.x, p.y, i as f64 * 1.7 - 2.0, &endpoint))
        .collect();
    let mut agents: Vec<Proc> =
        (0..4).map(|id| agent(dir, id, &agent_config(dir, &scenario, id, &swarm, &endpoint), &endpoint)).collect();

    // While they run: what ROS 2 tools would see.
    let graph = Command::new(py())
        .arg(script("ros2_graph.py"))
        .args(["--connect", &endpoint, "--seconds", "20", "--until-samples", "3"])
        .args(["--expect-topic", "/robot_0/cvt/pose", "--expect-topic", "/robot_1/cvt/cell"])
        .args(["--expect-topic", "/robot_2/cvt/target", "--expect-topic", "/robot_3/cvt/light_estimate"])
        .args(["--expect-topic", "/robot_0/cmd_vel", "--expect-topic", "/robot_0/odom"])
        .args(["--expect-topic", "/swarm/robot_2/pose", "--expect-topic", "/swarm/sensor_4/illuminance"])
        .output()
        .expect("ros2_graph.py");
    let seen = test_support::last_json_line(&String::from_utf8_lossy(&graph.stdout));
    assert!(graph.status.success(), "{seen}\n{}", String::from_utf8_lossy(&graph.stderr));
    let topics = &seen["topics"];
    assert_eq!(topics["/robot_0/cvt/pose"]["type"], "geometry_msgs/msg/PoseStamped", "{seen}");
    assert_eq!(topics["/robot_1/cvt/cell"]["type"], "geometry_msgs/msg/PolygonStamped", "{seen}");
    assert_eq!(topics["/robot_0/cmd_vel"]["type"], "geometry_msgs/msg/Twist", "{seen}");
    assert_eq!(topics["/robot_0/odom"]["type"], "nav_msgs/msg/Odometry", "{seen}");
    assert_eq!(topics["/robot_0/cvt/pose"]["last"]["header"]["frame_id"], "world", "{seen}");
    assert_eq!(topics["/swarm/sensor_4/illuminance"]["type"], "sensor_msgs/msg/Illuminance", "{seen}");
    let nodes = seen["nodes"].to_string();
    assert!((0..4).all(|i| nodes.contains(&format!("cvt_agent_{i}"))), "{seen}");
    assert!(nodes.contains("/swarm/cvt_observer"), "{seen}");

    let deadline = Instant::now() + DEADLINE;
    let reports: Vec<ProcessReport> = (agents.iter_mut().enumerate())
        .map(|(id, a)| {
            let report = a.report_as(deadline);
            report.unwrap_or_else(|e| panic!("agent {id}: {e}\n{}", log(dir, &format!("agent-{id}.log"))))
        })
        .collect();
    let sim = simulate(&scenario, Mode::Sync).expect("in-process run");
    for (id, r) in reports.iter().enumerate() {
        let agent_log = log(dir, &format!("agent-{id}.log"));
        assert_eq!(r.node.stop, Some(StopReason::MaxRounds), "agent {id}: {r:?}\n{agent_log}");
        let body = body_of(r);
        assert!(body.map_or(0, |b| b.poses.received) > 100, "agent {id}: {r:?}");
        assert_eq!(body.map(|b| b.poses.malformed), Some(0), "agent {id}: {r:?}");
        assert!(r.node.body_measurements > 100, "agent {id}: {r:?}");
    }
    // The observer ends when every robot has left, with the records of the run.
    let status = observer.wait_exit(deadline);
    assert!(status.success(), "observer: {status}\n{}", log(dir, "observer.log"));
    let facts: ObserveFacts = serde_json::from_str(&log(&observed, "observe.json")).expect("observe.json");
    assert_eq!(facts.stop, "every robot left", "{facts:?}");
    assert!(facts.ros2_published > 4 * 70, "{facts:?}");
    assert!(observed.join("run.mcap").is_file());
    // The robots where they stopped.
    for (id, robot) in robots.iter().enumerate() {
        test_support::signal(robot.proc.id(), "TERM");
        let last = robot.line("\"final\"", deadline);
        let pose = &last["pose"];
        let (x, y) = (pose[0].as_f64().unwrap_or(f64::NAN), pose[1].as_f64().unwrap_or(f64::NAN));
        let want = sim.final_positions[id];
        let d = (x - want.x).hypot(y - want.y);
        eprintln!("robot {id}: stopped at ({x:.4}, {y:.4}), {d:.4} m from the double integrator's end: {last}");
        assert!(
            d < SAME_SQUARE_M,
            "robot {id} stopped at ({x:.4}, {y:.4}), {d:.4} m from the double integrator's ({:.4}, {:.4}): {last}\n{}",
            want.x,
            want.y,
            log(dir, &format!("agent-{id}.log"))
        );
        assert!(last["cmds"].as_u64().unwrap_or(0) > 100, "robot {id}: {last}");
        assert_eq!(last["malformed"], 0, "robot {id}: {last}");
        assert_eq!(last["last_cmd"], serde_json::json!([0.0, 0.0]), "robot {id}: {last}");
        // The agent's last command was a stop: the robot stood still once the agent ended.
        let agent_pose = body_of(&reports[id]).and_then(|b| b.last_pose).unwrap_or([f64::NAN; 3]);
        let moved = (agent_pose[0] - x).hypot(agent_pose[1] - y);
        assert!(moved < 0.005, "robot {id} moved {moved} m after its agent stopped: {last}");
    }
}

#[test]
fn an_agent_whose_robot_never_reports_a_pose_fails_naming_the_topic() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let scenario = Scenario::load("paper").expect("paper");
    let swarm = unique("ros");
    let (_router, endpoint) = router(dir);
    let mut raw = scenario.agent_config(0, Mode::Sync, Pacing::RealTime, 1);
    raw.swarm = swarm;
    raw.ros2 = Some(RawRos2 {
        connect: vec![endpoint.clone()],
        domain_id: 0,
        namespace: Some("/nobody_here".into()),
        distro: Default::default(),
        publish: false,
    });
    raw.body = RawBody::Ros2(toml::from_str("first-pose-timeout-s = 1.0").expect("body table"));
    let config = dir.join("agent.toml");
    std::fs::write(&config, toml::to_string(&raw).expect("toml")).expect("config");
    let mut a = agent(dir, 0, &config, &endpoint);
    let status = a.wait_exit(Instant::now() + DEADLINE);
    let text = log(dir, "agent-0.log");
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(text.contains("no pose on /nobody_here/odom within 1 s"), "{text}");
}

#[test]
fn the_watchdog_stops_a_robot_whose_pose_goes_stale() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let scenario = Scenario::load("paper").expect("paper");
    let (_router, endpoint) = router(dir);
    // A lone robot (no sensors: it heads for the region's centre) whose localisation
    // fails 3 s after it starts; its driver still obeys commands.
    let robot = stand_in_robot_with(dir, 0, 0.25, 0.25, 0.0, &endpoint, &["--pose-stops-after", "3"]);
    let mut raw = scenario.agent_config(0, Mode::Sync, Pacing::RealTime, 1);
    raw.swarm = unique("ros");
    raw.start_readings = 0;
    raw.max_rounds = Some(40);
    raw.ros2 = Some(RawRos2 {
        connect: vec![endpoint.clone()],
        domain_id: 0,
        namespace: None,
        distro: Default::default(),
        publish: false,
    });
    raw.body = RawBody::Ros2(toml::from_str("pose-timeout-s = 0.5").expect("body table"));
    let config = dir.join("agent.toml");
    std::fs::write(&config, toml::to_string(&raw).expect("toml")).expect("config");
    let report = agent(dir, 0, &config, &endpoint).report_as::<ProcessReport>(Instant::now() + DEADLINE);
    let text = log(dir, "agent-0.log");
    let report = report.unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(report.node.stop, Some(StopReason::MaxRounds), "{report:?}\n{text}");
    assert_eq!(body_of(&report).map(|b| b.watchdog_stops), Some(1), "{report:?}");
    assert!(text.contains("pose stale: robot stopped"), "{text}");
    test_support::signal(robot.proc.id(), "TERM");
    let last = robot.line("\"final\"", Instant::now() + DEADLINE);
    // The robot moved until the watchdog noticed, then got only zero commands.
    assert!(last["pose_at_stop"].is_array(), "{last}");
    let after = last["cmds_after_pose_stop"].as_u64().unwrap_or(0);
    let moving = last["moving_cmds_after_pose_stop"].as_u64().unwrap_or(u64::MAX);
    assert!(after > moving + 50, "{last}");
    assert_eq!(last["last_cmd"], serde_json::json!([0.0, 0.0]), "{last}");
}

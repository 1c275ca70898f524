//! The real `agent` binary, several processes on a real bus.
//!
//! Isolation: each test has its own swarm name and iceoryx2 prefix (from the test's tag
//! and the process id), zenoh runs on loopback ports chosen at run time with multicast
//! off. The test process plays the paper's light and its 3 x 3 sensors (i = 1 / r^0.3 at
//! (0, 0), sensors at 1/6, 1/2, 5/6): it publishes a `Reading` on each sensor's topic
//! every 20 ms, and watches the membership topic. Every wait is on a condition (a child's
//! exit, a message) with a deadline; children are killed and reaped when a test fails.
//!
//! Why one long file: the agent process tests share their spawning, sensor-playing and report
//! helpers; each test is short.
// Watchdog deadlines read the clock (never to synchronise: every wait is on a condition).
#![allow(clippy::disallowed_methods)]

use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use bus_schema::message::{Message, PoseMsg, ReadingMsg, Stamp};
use bus_schema::topic::{SwarmName, TopicKind};
use bus_transport::transport::{Bus, Received, Transport};

const AGENT: &str = env!("CARGO_BIN_EXE_agent");

/// Longest a whole multi-process run may take before the test fails.
const WATCHDOG: Duration = Duration::from_secs(60);

use agent_report::ProcessReport;
use robot::node::barrier::DropReason;
use robot::node::{NodeReport, RoundTiming, StopReason};
use test_support::{Proc as Guard, last_json_as, unique};

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| (*s).to_owned()).collect()
}

fn spawn_agent(args: &[String]) -> Guard {
    Guard(
        Command::new(AGENT)
            .args(args)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn agent"),
    )
}

/// The paper's sensors: a 3 x 3 grid at 1/6, 1/2, 5/6 of the unit square.
fn sensors() -> Vec<[f64; 2]> {
    let c = [1.0 / 6.0, 0.5, 5.0 / 6.0];
    c.iter().flat_map(|&x| c.iter().map(move |&y| [x, y])).collect()
}

/// Publishes one reading per sensor: i = 1 / r^0.3 with the light at (0, 0).
fn publish_readings<T: Transport>(bus: &mut Bus<T>, sequence: u64) {
    for (k, q) in sensors().into_iter().enumerate() {
        let r = (q[0] * q[0] + q[1] * q[1]).sqrt();
        let reading =
            ReadingMsg { sensor_id: k as u32, position: q, intensity: r.powf(-0.3), sequence, timestamp_ns: 0 };
        bus.publish(&Message::Reading(reading)).expect("publish reading");
    }
}

/// Plays the sensors until every child has exited (or the watchdog fires, failing the
/// test); returns the exit statuses and everything the bus delivered meanwhile.
fn play_sensors_until_exit<T: Transport>(bus: &mut Bus<T>, children: &mut [Guard]) -> (Vec<ExitStatus>, Vec<Received>) {
    play_sensors_until_exit_with(bus, children, |_, _| {})
}

/// [`play_sensors_until_exit`], calling `also(bus, sequence)` after each round of readings.
fn play_sensors_until_exit_with<T: Transport>(
    bus: &mut Bus<T>,
    children: &mut [Guard],
    mut also: impl FnMut(&mut Bus<T>, u64),
) -> (Vec<ExitStatus>, Vec<Received>) {
    let end = Instant::now() + WATCHDOG;
    let mut statuses: Vec<Option<ExitStatus>> = vec![None; children.len()];
    let mut heard = Vec::new();
    let mut sequence = 0;
    while statuses.iter().any(Option::is_none) {
        assert!(Instant::now() < end, "agents still running after {WATCHDOG:?}: {statuses:?}");
        sequence += 1;
        publish_readings(bus, sequence);
        also(bus, sequence);
        // The receive timeout paces the sensors (one reading each per 20 ms).
        bus.receive(Duration::from_millis(20), &mut heard).expect("receive");
        for (c, s) in children.iter_mut().zip(statuses.iter_mut()) {
            if s.is_none() {
                *s = c.exited();
            }
        }
    }
    (statuses.into_iter().flatten().collect(), heard)
}

/// The node's report the agent printed when it ended (its [`ProcessReport`]'s `node`).
fn final_report(child: &mut Guard) -> NodeReport {
    let text = child.stdout();
    let report: ProcessReport = last_json_as(&text).unwrap_or_else(|e| panic!("no report: {e}"));
    report.node
}

fn position(report: &NodeReport) -> [f64; 2] {
    report.final_position
}

const STARTS: [&str; 4] = ["0.25,0.25", "0.75,0.25", "0.25,0.75", "0.75,0.75"];

/// Spawns the paper's 2 x 2 swarm with `transport` args, plays the light, and checks that
/// every robot ends near the corner light, distinct from the others.
fn four_agents_reach_the_corner_light<T: Transport>(mut bus: Bus<T>, transport: &[String]) {
    let rounds = 50;
    let common = [
        transport.to_vec(),
        strings(&["--mode", "sync", "--pacing", "as-fast-as-possible", "--max-rounds", &rounds.to_string()]),
        strings(&["--max-robots", "4", "--max-sensors", "9", "--start-quorum", "4", "--start-readings", "9"]),
    ]
    .concat();
    for robot_id in 0..4 {
        bus.subscribe(TopicKind::Robot { robot_id }).expect("subscribe");
    }
    publish_readings(&mut bus, 0);
    let mut children: Vec<Guard> = STARTS
        .iter()
        .enumerate()
        .map(|(id, start)| {
            spawn_agent(&[common.clone(), strings(&["--id", &id.to_string(), "--start", start])].concat())
        })
        .collect();
    let (statuses, mut heard) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    // A Leave sent just before its agent exited may still be on its way (zenoh delivers
    // from its own threads): wait for the four, with a deadline.
    let is_leave = |r: &Received| matches!(r.message, Message::Leave(_));
    let end = Instant::now() + Duration::from_secs(5);
    while heard.iter().filter(|r| is_leave(r)).count() < 4 && Instant::now() < end {
        bus.receive(Duration::from_millis(20), &mut heard).expect("receive");
    }
    let reports: Vec<NodeReport> = children.iter_mut().map(final_report).collect();
    let finals: Vec<[f64; 2]> = reports.iter().map(position).collect();
    for (id, r) in reports.iter().enumerate() {
        assert_eq!(r.id, id as u32);
        assert_eq!(r.stop, Some(StopReason::MaxRounds), "{r:?}");
        assert_eq!(r.rounds, rounds, "{r:?}");
        let [x, y] = finals[id];
        assert!((x * x + y * y).sqrt() < 0.2, "robot {id} ended at ({x}, {y}), not near the light at (0, 0)");
    }
    let mut min_pair = f64::INFINITY;
    for i in 0..4 {
        for j in i + 1..4 {
            let (a, b) = (finals[i], finals[j]);
            min_pair = min_pair.min(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
        }
    }
    assert!(min_pair > 0.01, "robots collapsed: {finals:?}");
    let leaves = heard.iter().filter(|r| matches!(r.message, Message::Leave(_))).count();
    assert_eq!(leaves, 4, "every robot says Leave at the end");
    eprintln!("final positions {finals:?}; min pair distance {min_pair:.4}");
    report_round_latency(&reports, rounds);
}

/// Prints the sync round latency: for round k from 2 (round 1 to 2 is the start-up, as
/// the harness measures it), from the first robot publishing its round-k pose to the
/// last robot starting round k + 1 (informational, not asserted).
fn report_round_latency(reports: &[NodeReport], rounds: u64) {
    let at = |r: &NodeReport, round: u64, field: fn(&RoundTiming) -> u64| -> Option<u64> {
        r.timings.iter().find(|t| t.round == round).map(field)
    };
    let mut latencies_us: Vec<f64> = (2..rounds)
        .filter_map(|k| {
            let first = reports
                .iter()
                .map(|r| at(r, k, |t| t.published_unix_ns))
                .collect::<Option<Vec<_>>>()?
                .into_iter()
                .min()?;
            let last = reports
                .iter()
                .map(|r| at(r, k + 1, |t| t.started_unix_ns))
                .collect::<Option<Vec<_>>>()?
                .into_iter()
                .max()?;
            Some(last.saturating_sub(first) as f64 / 1e3)
        })
        .collect();
    latencies_us.sort_by(f64::total_cmp);
    if let (Some(lo), Some(hi)) = (latencies_us.first(), latencies_us.last()) {
        let p50 = latencies_us[latencies_us.len() / 2];
        let mean = latencies_us.iter().sum::<f64>() / latencies_us.len() as f64;
        eprintln!(
            "sync round latency over {} rounds: mean {mean:.0} us, p50 {p50:.0} us, min {lo:.0} us, max {hi:.0} us",
            latencies_us.len()
        );
    }
}

fn ipc_bus(name: &str) -> Bus<bus_transport::ipc::IpcTransport> {
    // Keep iceoryx2's own logger to errors ("No config file was loaded" otherwise).
    bus_transport::ipc::quiet_logs();
    let mut cfg = bus_transport::ipc::IpcConfig::new(16);
    cfg.prefix = Some(format!("{name}_"));
    cfg.node_name = "light".to_owned();
    let t = bus_transport::ipc::IpcTransport::new(cfg).expect("iceoryx2 endpoint");
    Bus::new(SwarmName::new(name).expect("swarm"), t)
}

fn ipc_args(name: &str) -> Vec<String> {
    strings(&["--transport", "ipc", "--swarm", name, "--swarm-size", "16", "--ipc-prefix", &format!("{name}_")])
}

#[test]
fn four_agents_over_iceoryx2_reach_the_corner_light() {
    let name = unique("pa");
    four_agents_reach_the_corner_light(ipc_bus(&name), &ipc_args(&name));
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

#[test]
fn four_agents_over_zenoh_reach_the_corner_light() {
    use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport, free_loopback_port};
    let name = unique("pz");
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port().expect("free port"));
    // The test hosts the router; the robots and the sensor player are its clients.
    let _router = ZenohTransport::new(&ZenohConfig {
        mode: ZenohMode::Router,
        listen: vec![endpoint.clone()],
        ..ZenohConfig::default()
    })
    .expect("zenoh router");
    let sensors = ZenohTransport::new(&ZenohConfig {
        mode: ZenohMode::Client,
        connect: vec![endpoint.clone()],
        ..ZenohConfig::default()
    })
    .expect("zenoh client");
    let bus = Bus::new(SwarmName::new(&name).expect("swarm"), sensors);
    let args = strings(&["--transport", "zenoh", "--swarm", &name, "--zenoh-mode", "client", "--connect", &endpoint]);
    four_agents_reach_the_corner_light(bus, &args);
}

/// Runs the agent to its refusal: exit code 2 (bad configuration) before any transport
/// is opened; returns stderr.
fn refused(args: &[&str], config: Option<&str>) -> String {
    let mut cmd = Command::new(AGENT);
    cmd.args(args);
    let path = std::env::temp_dir().join(format!("{}.toml", unique("badcfg")));
    if let Some(text) = config {
        std::fs::write(&path, text).expect("write config");
        cmd.arg("--config").arg(&path);
    }
    let out = cmd.output().expect("run agent");
    let _ = std::fs::remove_file(&path);
    assert_eq!(out.status.code(), Some(2), "{args:?} {config:?}: {out:?}");
    assert!(out.stdout.is_empty(), "no report: nothing ran");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_bad_config_exits_non_zero_naming_the_field() {
    let start = ["--id", "0", "--start", "0.5,0.5"];
    // (extra flags, config file, what the message must name)
    let cases: &[(&[&str], Option<&str>, &str)] = &[
        (&["--dt-s", "0"], None, "dt-s"),
        (&[], Some("id = 1\nstart = [0.5, 0.5]\n[sync]\npeer-timeout-s = -1.0\n"), "sync.peer-timeout-s"),
        (&[], Some("id = 1\nstart = [0.5, 0.5]\n[gains]\nkp = -2.0\n"), "gains.kp"),
        (&[], Some("id = 1\nstart = [0.5, 0.5]\nretarget-periode-s = 0.1\n"), "retarget-periode-s"),
        (&[], Some("id = 1\nstart = [0.5, 0.5]\n[sync]\npeer-timeout = 1.0\n"), "peer-timeout"),
        (&["--max-robots", "0"], None, "max-robots"),
        (&["--swarm-size", "0"], None, "swarm-size"),
        (&["--start", "2.0,0.5"], None, "start"),
        (&[], Some("id = 1\nstart = [0.5, 0.5]\nrobot-radius-m = -0.1\nbuffered-cells = true\n"), "robot-radius-m"),
    ];
    for (flags, config, field) in cases {
        let args: Vec<&str> = start.iter().chain(flags.iter()).copied().collect();
        let err = refused(&args, *config);
        assert!(err.contains(field), "{flags:?} {config:?}: the message does not name {field}: {err}");
    }
    assert!(refused(&["--start", "0.5,0.5"], None).contains("id: is required"));
    // A missing config file: named, exit code 2.
    let out = Command::new(AGENT).args(["--config", "/nonexistent/robot.toml"]).output().expect("run agent");
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/robot.toml"), "{out:?}");
}

/// `--exit-with-parent` names the process that started this one: an agent whose parent
/// is another (it died first, and the agent was re-parented) refuses to run; one whose
/// parent it is runs.
#[test]
fn an_agent_told_a_parent_that_is_not_its_own_refuses_to_run() {
    let start = ["--id", "0", "--start", "0.5,0.5"];
    let out = Command::new(AGENT).args(start).args(["--exit-with-parent", "1"]).output().expect("run agent");
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    assert!(out.stdout.is_empty(), "no report: nothing ran");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("parent process 1 is gone"), "{err}");
    // Its own parent: it gets past the check and on to the configuration (refused here).
    let me = std::process::id().to_string();
    let out = Command::new(AGENT).args(["--exit-with-parent", &me, "--start", "0.5,0.5"]).output().expect("run agent");
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("id: is required"), "{out:?}");
}

#[test]
fn sigterm_stops_an_agent_cleanly_with_a_leave() {
    let name = unique("pt");
    let mut bus = ipc_bus(&name);
    bus.subscribe(TopicKind::Robot { robot_id: 2 }).expect("subscribe");
    let args =
        [ipc_args(&name), strings(&["--id", "2", "--start", "0.5,0.5", "--max-robots", "4", "--max-sensors", "9"])]
            .concat();
    let mut child = spawn_agent(&args);
    let end = Instant::now() + WATCHDOG;
    let mut heard = Vec::new();
    // The Join proves the agent is up (its signal handler is installed before it).
    while !heard.iter().any(|r: &Received| matches!(r.message, Message::Join(j) if j.robot_id == 2)) {
        assert!(Instant::now() < end, "no Join from the agent");
        assert!(child.exited().is_none(), "agent exited early");
        bus.receive(Duration::from_millis(100), &mut heard).expect("receive");
    }
    signal(&child, "TERM");
    while !heard.iter().any(|r| matches!(r.message, Message::Leave(l) if l.robot_id == 2)) {
        assert!(Instant::now() < end, "no Leave after SIGTERM");
        bus.receive(Duration::from_millis(100), &mut heard).expect("receive");
    }
    let exit = loop {
        if let Some(s) = child.exited() {
            break s;
        }
        assert!(Instant::now() < end, "agent still running after SIGTERM");
        bus.receive(Duration::from_millis(20), &mut heard).expect("receive");
    };
    assert!(exit.success(), "{exit:?}");
    assert_eq!(final_report(&mut child).stop, Some(StopReason::Shutdown));
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

/// Plays the sensors until `done` says so about what the bus delivered (or the watchdog
/// fires, failing the test); returns everything delivered.
fn play_sensors_until<T: Transport>(
    bus: &mut Bus<T>,
    what: &str,
    mut done: impl FnMut(&[Received]) -> bool,
) -> Vec<Received> {
    let end = Instant::now() + WATCHDOG;
    let mut heard = Vec::new();
    let mut sequence = 1_000_000;
    while !done(&heard) {
        assert!(Instant::now() < end, "{what}: not seen within {WATCHDOG:?}");
        sequence += 1;
        publish_readings(bus, sequence);
        bus.receive(Duration::from_millis(20), &mut heard).expect("receive");
    }
    heard
}

fn pose_round_seen(heard: &[Received], robot: u32, round: u64) -> bool {
    heard.iter().any(|r| matches!(r.message, Message::Pose(p) if p.robot_id == robot && p.stamp.value() >= round))
}

/// Real-time rounds of 0.1 s body and wall time, 1 s peer timeout.
fn real_time_args(name: &str, max_rounds: u64) -> Vec<String> {
    [
        ipc_args(name),
        strings(&[
            "--mode",
            "sync",
            "--pacing",
            "real-time",
            "--retarget-period-s",
            "0.1",
            "--max-rounds",
            &max_rounds.to_string(),
        ]),
        strings(&["--max-robots", "4", "--max-sensors", "9", "--start-readings", "9", "--peer-timeout-s", "1.0"]),
    ]
    .concat()
}

#[test]
fn a_killed_agent_is_dropped_after_the_peer_timeout_and_the_rest_carry_on() {
    let name = unique("pk");
    let mut bus = ipc_bus(&name);
    bus.subscribe(TopicKind::Robot { robot_id: 2 }).expect("subscribe");
    publish_readings(&mut bus, 0);
    let args = [real_time_args(&name, 20), strings(&["--start-quorum", "3"])].concat();
    let mut children: Vec<Guard> = STARTS[..3]
        .iter()
        .enumerate()
        .map(|(id, start)| spawn_agent(&[args.clone(), strings(&["--id", &id.to_string(), "--start", start])].concat()))
        .collect();
    play_sensors_until(&mut bus, "robot 2 at round 3", |h| pose_round_seen(h, 2, 3));
    let victim = children.pop().expect("robot 2");
    drop(victim); // SIGKILL and reap: a zombie would look alive to iceoryx2
    let (statuses, _) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    for (id, child) in children.iter_mut().enumerate() {
        let r = final_report(child);
        assert_eq!(r.rounds, 20, "robot {id}: {r:?}");
        assert!(
            r.dropped.iter().any(|d| d.id == 2 && d.reason == DropReason::Silent),
            "robot {id} did not drop the dead robot: {r:?}"
        );
    }
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

#[test]
fn an_agent_joining_mid_run_enters_at_the_next_round() {
    let name = unique("pj");
    let mut bus = ipc_bus(&name);
    bus.subscribe(TopicKind::Robot { robot_id: 0 }).expect("subscribe");
    publish_readings(&mut bus, 0);
    let first = [real_time_args(&name, 30), strings(&["--start-quorum", "2"])].concat();
    let mut children: Vec<Guard> = STARTS[..2]
        .iter()
        .enumerate()
        .map(|(id, start)| {
            spawn_agent(&[first.clone(), strings(&["--id", &id.to_string(), "--start", start])].concat())
        })
        .collect();
    let heard = play_sensors_until(&mut bus, "robot 0 at round 5", |h| pose_round_seen(h, 0, 5));
    let seen = heard
        .iter()
        .filter_map(|r| if let Message::Pose(p) = r.message { Some(p.stamp.value()) } else { None })
        .max()
        .unwrap_or(0);
    // The joiner waits to know the two others (quorum 3) before computing anything, and
    // runs to the swarm's last round.
    let joiner =
        [real_time_args(&name, 30), strings(&["--start-quorum", "3", "--id", "2", "--start", STARTS[2]])].concat();
    children.push(spawn_agent(&joiner));
    let (statuses, _) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    let reports: Vec<NodeReport> = children.iter_mut().map(final_report).collect();
    assert_eq!(reports[0].rounds, 30);
    assert_eq!(reports[1].rounds, 30);
    let j = &reports[2];
    assert_eq!(j.last_stamp, 30, "{j:?}");
    let first_round = j.timings.first().expect("first round").round;
    assert!(first_round > seen, "the joiner computed round {first_round}, the swarm was already at {seen}: {j:?}");
    // The others took the joiner in and kept it to the end.
    for r in &reports[..2] {
        assert!(r.dropped.iter().all(|d| d.id != 2 || d.reason == DropReason::Left), "{r:?}");
    }
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

#[test]
fn four_async_agents_over_iceoryx2_head_for_the_light() {
    let name = unique("pas");
    let mut bus = ipc_bus(&name);
    publish_readings(&mut bus, 0);
    let args = [
        ipc_args(&name),
        strings(&["--mode", "async", "--retarget-period-s", "0.1", "--jitter-s", "0.02", "--max-rounds", "30"]),
        strings(&["--max-robots", "4", "--max-sensors", "9", "--start-readings", "9", "--max-pose-age-s", "1.0"]),
    ]
    .concat();
    let mut children: Vec<Guard> = STARTS
        .iter()
        .enumerate()
        .map(|(id, start)| {
            let phase = format!("{}", 0.02 * id as f64);
            spawn_agent(
                &[args.clone(), strings(&["--id", &id.to_string(), "--start", start, "--phase-s", &phase])].concat(),
            )
        })
        .collect();
    let (statuses, _) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    let reports: Vec<NodeReport> = children.iter_mut().map(final_report).collect();
    let finals: Vec<[f64; 2]> = reports.iter().map(position).collect();
    eprintln!("async final positions after 30 updates of ~0.1 s: {finals:?}");
    for (id, r) in reports.iter().enumerate() {
        assert_eq!(r.stop, Some(StopReason::MaxRounds), "{r:?}");
        let start: Vec<f64> = STARTS[id].split(',').map(|v| v.parse().expect("number")).collect();
        let (d0, d1) = (start[0].hypot(start[1]), finals[id][0].hypot(finals[id][1]));
        // About 3 s of body time toward the corner light: well over half way.
        assert!(d1 < 0.5 * d0, "robot {id}: distance to the light {d0:.3} -> {d1:.3}");
    }
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

#[test]
fn six_agents_reconverge_to_a_cvt_of_five_after_one_is_killed() {
    let name = unique("p6");
    let mut bus = ipc_bus(&name);
    bus.subscribe(TopicKind::Robot { robot_id: 5 }).expect("subscribe");
    publish_readings(&mut bus, 0);
    let starts = ["0.2,0.2", "0.8,0.2", "0.2,0.8", "0.8,0.8", "0.5,0.5", "0.5,0.9"];
    // Real-time rounds of 0.05 s (one body step each), 200 rounds: 10 s of body time.
    let args = [
        ipc_args(&name),
        strings(&["--mode", "sync", "--pacing", "real-time", "--retarget-period-s", "0.05", "--max-rounds", "200"]),
        strings(&["--max-robots", "6", "--max-sensors", "9", "--start-readings", "9", "--peer-timeout-s", "1.0"]),
        strings(&["--start-quorum", "6"]),
    ]
    .concat();
    let mut children: Vec<Guard> = starts
        .iter()
        .enumerate()
        .map(|(id, start)| spawn_agent(&[args.clone(), strings(&["--id", &id.to_string(), "--start", start])].concat()))
        .collect();
    play_sensors_until(&mut bus, "robot 5 at round 20", |h| pose_round_seen(h, 5, 20));
    let victim = children.pop().expect("robot 5");
    drop(victim); // SIGKILL and reap: a zombie would look alive to iceoryx2
    let (statuses, _) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    let reports: Vec<NodeReport> = children.iter_mut().map(final_report).collect();
    for (id, r) in reports.iter().enumerate() {
        assert_eq!(r.rounds, 200, "robot {id}: {r:?}");
        assert!(
            r.dropped.iter().any(|d| d.id == 5 && d.reason == DropReason::Silent),
            "robot {id} kept the dead robot: {r:?}"
        );
    }
    // The five survivors sit at a CVT of five (at the kill their residuals were tenths of
    // a metre).
    let positions: Vec<[f64; 2]> = reports.iter().map(position).collect();
    assert_cvt(&positions);
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

/// Asserts that robots at `positions` (ids in order) sit at a CVT of the paper's light:
/// each within 2 cm of the mass centroid of its own Voronoi cell among them (light at
/// (0, 0), coverage sigma 100, unit square).
fn assert_cvt(positions: &[[f64; 2]]) {
    use robot::geometry::{ConvexPolygon, Point, Site};

    let sites: Vec<Site> =
        positions.iter().enumerate().map(|(id, &[x, y])| Site { id: id as u32, position: Point::new(x, y) }).collect();
    let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).expect("unit square");
    let density = robot::density::Gaussian::new(Point::new(0.0, 0.0), 100.0);
    let residual = robot::density::max_centroid_residual(&sites, &region, &density);
    assert!(residual < 0.02, "a robot is {residual} m from its centroid: {sites:?}");
}

#[test]
fn a_robot_started_mid_run_joins_and_the_swarm_reconverges_to_a_cvt_of_five() {
    const LAST: u64 = 200;
    let name = unique("pjr");
    let mut bus = ipc_bus(&name);
    for robot_id in 0..5 {
        bus.subscribe(TopicKind::Robot { robot_id }).expect("subscribe");
    }
    publish_readings(&mut bus, 0);
    // Real-time rounds of 0.05 s (one body step each): four robots for 200 rounds.
    let args = [
        ipc_args(&name),
        strings(&["--mode", "sync", "--pacing", "real-time", "--retarget-period-s", "0.05"]),
        strings(&["--max-robots", "5", "--max-sensors", "9", "--start-readings", "9", "--peer-timeout-s", "1.0"]),
    ]
    .concat();
    let four = [args.clone(), strings(&["--start-quorum", "4", "--max-rounds", &LAST.to_string()])].concat();
    let starts = ["0.2,0.2", "0.8,0.2", "0.2,0.8", "0.8,0.8"];
    let mut children: Vec<Guard> = starts
        .iter()
        .enumerate()
        .map(|(id, start)| spawn_agent(&[four.clone(), strings(&["--id", &id.to_string(), "--start", start])].concat()))
        .collect();
    play_sensors_until(&mut bus, "robot 0 at round 20", |h| pose_round_seen(h, 0, 20));
    // The joiner runs past the others' last round; it is stopped once round 200 is seen.
    let joiner =
        [args, strings(&["--start-quorum", "5", "--max-rounds", "1000", "--id", "4", "--start", "0.5,0.6"])].concat();
    children.push(spawn_agent(&joiner));
    let last_round = |h: &[Received], robot: u32| {
        h.iter().rev().find_map(|r| match r.message {
            Message::Pose(p) if p.robot_id == robot && p.stamp.value() == LAST => Some(p.position),
            _ => None,
        })
    };
    let heard = play_sensors_until(&mut bus, "round 200 of all five", |h| (0..5).all(|r| last_round(h, r).is_some()));
    let positions: Vec<[f64; 2]> = (0..5).map(|r| last_round(&heard, r).expect("seen")).collect();
    let mut joiner = children.pop().expect("joiner");
    let (statuses, _) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    for (id, child) in children.iter_mut().enumerate() {
        let r = final_report(child);
        assert_eq!(r.rounds, LAST, "robot {id}: {r:?}");
        assert!(r.dropped.iter().all(|d| d.id != 4), "robot {id} dropped the joiner: {r:?}");
    }
    signal(&joiner, "TERM");
    let report = final_report(&mut joiner);
    let status = joiner.wait_exit(Instant::now() + WATCHDOG);
    assert!(status.success(), "joiner: {status:?}");
    let entered = report.timings.first().expect("first round").round;
    assert!(entered > 20, "the joiner entered at round {entered}, the swarm was past 20: {report:?}");
    // A CVT of five at round 200, not of four: the joiner's cell counts.
    assert_cvt(&positions);
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

/// Sends `signal` (by name, as `kill -NAME`) to a child.
fn signal(child: &Guard, name: &str) {
    test_support::signal(child.id(), name);
}

/// The highest stamp of robot `robot` among the poses heard.
fn latest_stamp(heard: &[Received], robot: u32) -> u64 {
    heard
        .iter()
        .filter_map(|r| match r.message {
            Message::Pose(p) if p.robot_id == robot => Some(p.stamp.value()),
            _ => None,
        })
        .max()
        .unwrap_or(0)
}

/// Three robots, real-time rounds of 0.05 s, a 1 s peer timeout.
fn three_robot_args(name: &str, max_rounds: u64) -> Vec<String> {
    [
        ipc_args(name),
        strings(&["--mode", "sync", "--pacing", "real-time", "--retarget-period-s", "0.05"]),
        strings(&["--max-robots", "3", "--max-sensors", "9", "--start-readings", "9", "--peer-timeout-s", "1.0"]),
        strings(&["--max-rounds", &max_rounds.to_string()]),
    ]
    .concat()
}

/// Starts three robots for 150 rounds (quorum 3) with the test watching their poses and
/// playing the sensors; returns once robot 2 reached round 10, with what was heard.
fn three_robots_at_round_10(name: &str) -> (Bus<bus_transport::ipc::IpcTransport>, Vec<Guard>, Vec<Received>) {
    let mut bus = ipc_bus(name);
    for robot_id in 0..3 {
        bus.subscribe(TopicKind::Robot { robot_id }).expect("subscribe");
    }
    publish_readings(&mut bus, 0);
    let args = [three_robot_args(name, 150), strings(&["--start-quorum", "3"])].concat();
    let children: Vec<Guard> = STARTS[..3]
        .iter()
        .enumerate()
        .map(|(id, start)| spawn_agent(&[args.clone(), strings(&["--id", &id.to_string(), "--start", start])].concat()))
        .collect();
    let heard = play_sensors_until(&mut bus, "robot 2 at round 10", |h| pose_round_seen(h, 2, 10));
    (bus, children, heard)
}

/// A robot frozen (SIGSTOP) past the peer timeout is dropped by the others; resumed
/// (SIGCONT), it jumps once to the swarm's round, and the others take it back: it is in
/// their membership again, they wait for it every round, and the three end at a CVT of
/// three (not two robots at a CVT of two and one alone).
#[test]
fn a_frozen_agent_is_dropped_and_taken_back_at_the_swarms_round_when_resumed() {
    let name = unique("pf");
    let (mut bus, mut children, heard) = three_robots_at_round_10(&name);
    signal(&children[2], "STOP");
    // At most one more pose may have been on its way.
    let frozen_at = latest_stamp(&heard, 2) + 1;
    // Frozen past the peer timeout: the other two drop it and go on (40 rounds = 2 s).
    play_sensors_until(&mut bus, "robot 0 forty rounds on", |h| latest_stamp(h, 0) >= frozen_at + 40);
    signal(&children[2], "CONT");
    let heard = play_sensors_until(&mut bus, "robot 2 back in step", |h| latest_stamp(h, 2) > frozen_at + 40);
    assert!(latest_stamp(&heard, 2) > frozen_at + 40);
    let (statuses, heard) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    let reports: Vec<NodeReport> = children.iter_mut().map(final_report).collect();
    for r in &reports[..2] {
        assert_eq!(r.rounds, 150, "{r:?}");
        let drops_of_2 = r.dropped.iter().filter(|d| d.id == 2).count();
        assert_eq!(drops_of_2, 1, "robot 2 dropped once, while frozen, and taken back: {r:?}");
    }
    // The resumed robot caught up: it jumped at most once to the swarm's round (when the
    // frames it found on waking showed the swarm two or more rounds ahead), else computed
    // the rounds it slept through at once, from the poses buffered for it; either way it
    // computed every round after, to the last.
    let rounds: Vec<u64> = reports[2].timings.iter().map(|t| t.round).collect();
    let jumps: Vec<(u64, u64)> = rounds.windows(2).filter(|w| w[1] > w[0] + 1).map(|w| (w[0], w[1])).collect();
    assert!(jumps.len() <= 1, "rounds of the frozen robot: {rounds:?}");
    if let Some(&(from, to)) = jumps.first() {
        assert!(from <= frozen_at + 1 && to > frozen_at + 20, "{jumps:?}, frozen at {frozen_at}");
    }
    assert_eq!(rounds.last(), Some(&150), "it ran to the swarm's last round: {rounds:?}");
    // At the end the three sit at a CVT of the three of them.
    let positions: Vec<[f64; 2]> = (0..3)
        .map(|r| {
            heard
                .iter()
                .rev()
                .find_map(|m| match m.message {
                    Message::Pose(p) if p.robot_id == r && p.stamp.value() == 150 => Some(p.position),
                    _ => None,
                })
                .unwrap_or_else(|| panic!("robot {r}'s round-150 pose not heard"))
        })
        .collect();
    assert_cvt(&positions);
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

#[test]
fn an_agent_restarted_with_the_same_id_rejoins_the_swarm() {
    let name = unique("pr");
    let (mut bus, mut children, heard) = three_robots_at_round_10(&name);
    drop(children.pop().expect("robot 2")); // SIGKILL and reap
    let killed_at = latest_stamp(&heard, 2) + 1;
    // The same id again, from the start: its iceoryx2 node replaces the dead one's, and
    // it enters at the swarm's round (quorum 1: it needs nobody to begin).
    let again =
        [three_robot_args(&name, 150), strings(&["--start-quorum", "1", "--id", "2", "--start", STARTS[2]])].concat();
    children.push(spawn_agent(&again));
    let heard = play_sensors_until(&mut bus, "the new robot 2 in step", |h| latest_stamp(h, 2) > killed_at + 20);
    assert!(latest_stamp(&heard, 2) > killed_at + 20);
    let (statuses, _) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    let reports: Vec<NodeReport> = children.iter_mut().map(final_report).collect();
    for r in &reports[..2] {
        assert_eq!(r.rounds, 150, "{r:?}");
    }
    let new = &reports[2];
    assert_eq!(new.last_stamp, 150, "it ran to the swarm's last round: {new:?}");
    let entered = new.timings.first().expect("first round").round;
    assert!(entered > killed_at, "the new robot 2 computed round {entered}, the old one died at {killed_at}: {new:?}");
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

/// A second process (this test) cannot speak for a running robot over iceoryx2: robot
/// 1's topic admits one publisher, its own, so advertising it fails with a clear error;
/// the swarm of four runs on undisturbed.
#[test]
fn another_process_cannot_publish_on_a_running_robots_topic() {
    let name = unique("pimp");
    let mut bus = ipc_bus(&name);
    bus.subscribe(TopicKind::Robot { robot_id: 1 }).expect("subscribe");
    publish_readings(&mut bus, 0);
    let args = [real_time_args(&name, 40), strings(&["--start-quorum", "4"])].concat();
    let mut children: Vec<Guard> = STARTS
        .iter()
        .enumerate()
        .map(|(id, start)| spawn_agent(&[args.clone(), strings(&["--id", &id.to_string(), "--start", start])].concat()))
        .collect();
    play_sensors_until(&mut bus, "robot 1 at round 3", |h| pose_round_seen(h, 1, 3));
    let fake = PoseMsg {
        robot_id: 1,
        stamp: Stamp::Round(3),
        position: [0.02, 0.02],
        velocity: [0.0, 0.0],
        timestamp_ns: 0,
        previous: None,
    };
    let err = bus.publish(&Message::Pose(fake)).expect_err("robot 1's topic has its owner");
    assert!(err.to_string().contains("robot/1"), "the error names the topic: {err}");
    let (statuses, _) = play_sensors_until_exit(&mut bus, &mut children);
    assert!(statuses.iter().all(ExitStatus::success), "{statuses:?}");
    for (id, r) in children.iter_mut().map(final_report).enumerate() {
        assert_eq!(r.stop, Some(StopReason::MaxRounds), "{r:?}");
        assert_eq!(r.dropped.len(), 0, "robot {id} dropped a member: {r:?}");
    }
    drop(bus);
    let _ = bus_transport::ipc::remove_prefix_leftovers(&format!("{name}_"));
}

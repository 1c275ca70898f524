//! A swarm deployed as it will be: one swarm file (`deploy/paper-swarm.toml`, with this
//! test's addresses), `sim-harness certs` for its certificates, and one `sim-harness
//! launch` per host in three network namespaces, over QUIC with mutual TLS and the
//! per-member ACL.
//!
//! Shown: the paper swarm runs across the hosts; an agent killed with SIGKILL is restarted
//! by its host's launcher with the same id, and the swarm re-converges to the paper's
//! square; SIGTERM to every launcher makes every member leave cleanly (status 0), and
//! each launcher exits 0 reporting it.
//!
//! Needs root (CAP_NET_ADMIN) and `ip`; without them the test says so and returns.
// Deadlines read the clock (waits are on conditions, never sleeps).
#![allow(clippy::disallowed_methods)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use bus_schema::topic::SwarmName;
use common::netns::{Hosts, Watch, can_make_namespaces};
use harness::deploy::supervise::{LaunchReport, MemberState, MemberStatus};
use harness::scenario::Scenario;
use harness::sim::{Mode, simulate};
use test_support::unique;

/// How close to the paper's square the swarm must come again after the restart, metres.
const CONVERGED_M: f64 = 0.02;

/// A launcher's `status.json` at `path`, or why it cannot be read (not there yet).
fn status_file(path: &Path) -> Result<LaunchReport, String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    serde_json::from_str(&text).map_err(|e| format!("{e}: {text}"))
}

/// Member `name` in a launcher's `status.json`.
fn member<'a>(status: Option<&'a LaunchReport>, name: &str) -> Option<&'a MemberStatus> {
    status?.members.iter().find(|m| m.name == name)
}

/// A member's process id, while it runs.
fn pid_of(member: &MemberStatus) -> Option<u32> {
    match member.state {
        MemberState::Running { pid } => Some(pid),
        _ => None,
    }
}

/// Waits until `done` holds for `path`'s status (failing after `within`, showing it).
fn until_status(path: &Path, what: &str, within: Duration, done: impl Fn(Option<&LaunchReport>) -> bool) {
    let end = Instant::now() + within;
    loop {
        let status = status_file(path);
        if done(status.as_ref().ok()) {
            return;
        }
        assert!(Instant::now() < end, "{what}: not within {within:?}; {}: {status:?}", path.display());
        // A condition wait on the launcher's status file: the interval is not synchronisation.
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The shipped swarm file with this test's swarm name, router address, folders, and
/// agents that run until they are stopped.
fn swarm_file(dir: &Path, swarm: &str, router: &str) -> PathBuf {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/paper-swarm.toml");
    let text = std::fs::read_to_string(example).expect("deploy/paper-swarm.toml");
    let text = text
        .replace("swarm = \"paper\"", &format!("swarm = \"{swarm}\""))
        .replace("connect = [\"quic/10.0.0.2:7448\"]", &format!("connect = [\"{router}\"]"))
        .replace("out = \"out/paper-swarm\"", &format!("out = {:?}", dir.join("observe").display().to_string()))
        .replace("pacing = \"real-time\"", "pacing = \"real-time\"\nduration-s = 300.0");
    let path = dir.join("swarm.toml");
    std::fs::write(&path, text).expect("swarm file");
    path
}

#[test]
fn the_paper_swarm_launched_on_three_hosts_restarts_a_killed_agent_and_leaves_cleanly() {
    if !can_make_namespaces() {
        eprintln!("skipped: creating network namespaces needs root (CAP_NET_ADMIN) and iproute2");
        return;
    }
    let hosts = Hosts::new(79);
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let swarm = unique("launch");
    let router = format!("quic/{}.2:7448", hosts.subnet);
    let file = swarm_file(dir, &swarm, &router);
    let harness = common::bin("sim-harness");

    // The certificates, in one command; then what host a would run.
    let made = Command::new(&harness).arg("certs").arg(&file).output().expect("sim-harness certs");
    assert!(made.status.success(), "certs: {}", String::from_utf8_lossy(&made.stderr));
    let dry = Command::new(&harness)
        .args(["launch"])
        .arg(&file)
        .args(["--host", "a", "--dry-run"])
        .output()
        .expect("dry run");
    let dry = String::from_utf8_lossy(&dry.stdout).into_owned();
    assert_eq!(dry.lines().count(), 6, "router, observer, three sensors, one agent:\n{dry}");
    assert!(dry.lines().any(|l| l.contains("/agent --config") && l.contains(&router)), "{dry}");

    // One launcher per host, the router's host first.
    let logs = |h: &str| dir.join(format!("logs-{h}"));
    let launch = |h: &str| {
        let args: Vec<String> = vec![
            "launch".into(),
            file.display().to_string(),
            "--host".into(),
            h.into(),
            "--log-dir".into(),
            logs(h).display().to_string(),
        ];
        hosts.spawn(h, &harness, &args, &dir.join(format!("launch-{h}.log")))
    };
    let mut launchers = vec![launch("a")];
    until_status(&logs("a").join("status.json"), "the router runs", Duration::from_secs(30), |s| {
        member(s, "router").is_some_and(|m| matches!(m.state, MemberState::Running { .. }))
    });
    let router_log = logs("a").join("router.log");
    until_status(&router_log, "the router listens", Duration::from_secs(30), |_| {
        std::fs::read_to_string(&router_log).is_ok_and(|l| l.contains("listening on"))
    });
    launchers.push(launch("b"));
    launchers.push(launch("c"));

    // The test watches the poses from the root namespace, with the observer's identity.
    let certs = dir.join("certs");
    let watch_config = dir.join("watch.json5");
    std::fs::write(&watch_config, bus_transport::tls::client_config_json5(&certs, "observer")).expect("config");
    let mut watch = Watch::new(&router, &SwarmName::new(&swarm).expect("swarm"), Some(watch_config));
    watch.until("every robot runs its rounds", Duration::from_secs(90), |w| (0..4).all(|id| w.seq(id) >= 15));

    // SIGKILL robot 3's agent: its launcher restarts it with the same id.
    let status = status_file(&logs("c").join("status.json"));
    let pid = member(status.as_ref().ok(), "robot-3").and_then(pid_of).expect("robot-3's pid");
    test_support::signal(pid, "KILL");
    until_status(&logs("c").join("status.json"), "robot-3 is restarted", Duration::from_secs(30), |s| {
        member(s, "robot-3").is_some_and(|m| m.restarts == 1 && pid_of(m).is_some_and(|p| p != pid))
    });
    let restarted = Instant::now();
    let scenario = Scenario::load("paper").expect("paper");
    let square = simulate(&scenario, Mode::Sync).expect("in-process run").final_positions;
    watch.until("the swarm re-converges with robot 3", Duration::from_secs(90), |w| {
        (0..4).all(|id| {
            w.latest.get(&id).is_some_and(|(_, at, p)| {
                *at > restarted && (p[0] - square[id as usize].x).hypot(p[1] - square[id as usize].y) < CONVERGED_M
            })
        })
    });

    // SIGTERM to every host: every member leaves cleanly, every launcher exits 0.
    for l in &launchers {
        test_support::signal(l.0.id(), "TERM");
    }
    for (l, h) in launchers.iter_mut().zip(["a", "b", "c"]) {
        let report = l.report_as::<LaunchReport>(Instant::now() + Duration::from_secs(60));
        let log = std::fs::read_to_string(dir.join(format!("launch-{h}.log"))).unwrap_or_default();
        let report = report.unwrap_or_else(|e| panic!("host {h}: {e}\n{log}"));
        assert!(report.clean, "host {h}: {report:?}\n{log}");
        for m in &report.members {
            assert_eq!(m.state, MemberState::Left, "host {h}: {m:?}");
            let restarts = if m.name == "robot-3" { 1 } else { 0 };
            assert_eq!(m.restarts, restarts, "host {h}: {m:?}");
        }
        assert!(l.0.try_wait().expect("try_wait").is_some_and(|s| s.success()), "host {h}'s launcher failed");
    }
    // The agents said so too: each printed its report on the way out.
    let agent_log = std::fs::read_to_string(logs("c").join("robot-3.log")).expect("robot-3.log");
    assert_eq!(agent_log.matches("--- start").count(), 2, "{agent_log}");
    assert!(agent_log.contains("\"stop\":\"shutdown\""), "{agent_log}");
    // The observer wrote the run's records when it was stopped.
    assert!(dir.join("observe/summary.json").is_file(), "the observer's records");
}

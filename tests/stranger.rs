//! A stranger on the bus, as a third party would be one: `tests/python/stranger.py`
//! (PyPI `eclipse-zenoh`, the documented wire format, nothing of ours) joins a live
//! `sim-harness run paper --transport zenoh --pacing real-time` and sends the attacks of
//! the hostile-traffic issue for the whole run: forged readings with sequence 2^63, NaN
//! and 1e308 poses, rounds near 2^64 and 10^9, poses without an attachment, copied
//! publisher ids with sequence 2^64 - 1, ghost Joins, a forged Leave and a forged light;
//! on the open bus also a flood of plausible forged readings, five times the sensors' rate.
//!
//! Shown, on the default bus (mutual TLS over QUIC, a certificate per member, the
//! per-member ACL):
//! a stranger without a certificate cannot connect at all; with a stolen sensor's
//! certificate it is heard only on that sensor's topic, where the screen refuses it.
//! On an open bus (`--zenoh-security none`): nothing it sends steers, stalls or loses
//! records. In both, the run ends where the undisturbed run does (the in-process run,
//! within 0.02 m), with complete records and the refusals counted.
// Deadlines read the clock (every wait is on a condition with a deadline).
#![allow(clippy::disallowed_methods)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use agent_report::ProcessReport;
use harness::process::facts::RunFacts;
use harness::report::Summary;
use harness::scenario::Scenario;
use harness::sim::{Mode, simulate};
use robot::node::barrier::DropReason;
use test_support::{Proc, bin, python};

/// Longest a harness run may take here.
const WATCHDOG: Duration = Duration::from_secs(120);

/// How far the attacked run may end from the undisturbed one, metres (the bar).
const UNDISTURBED_M: f64 = 0.02;

/// Forged readings a second per sensor of the open-bus stranger's flood: five times a
/// sensor's rate over Zenoh (two readings per round), so through a router's rate limit
/// of the same ten a second per sensor and robot it would win most of the budget. At
/// 200 a second against the 50 Hz sensors of before, it took the sensors' ids through
/// the limit and robots ended 0.6 to 1.0 m from the undisturbed run (two runs); without
/// the limit nothing of it is taken. (More loads the suite's other tests on 2 cores.)
const FLOOD_HZ: u32 = 50;

fn stranger_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/stranger.py")
}

/// `sim-harness run paper` over Zenoh in real time, with `extra` flags.
fn start_run(out: &Path, extra: &[&str]) -> Proc {
    start_run_over("zenoh", out, extra)
}

/// `sim-harness run paper` over `transport` in real time, with `extra` flags.
fn start_run_over(transport: &str, out: &Path, extra: &[&str]) -> Proc {
    let harness = bin("sim-harness");
    let dir = harness.parent().expect("bin dir").to_path_buf();
    Proc::spawn(
        Command::new(harness)
            .args(["run", "paper", "--transport", transport, "--mode", "sync", "--pacing", "real-time", "--out"])
            .arg(out)
            .args(extra)
            .env("CVT_BIN_DIR", dir)
            .env("RUST_LOG", "info")
            .env_remove("RUST_BACKTRACE")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit()),
    )
}

/// The command line of the harness's child whose arguments contain `needle`, once every
/// agent has logged its start (the run is on the bus).
fn child_args(run: &mut Proc, out: &Path, needle: &str) -> Vec<String> {
    let end = Instant::now() + WATCHDOG;
    loop {
        assert!(run.exited().is_none(), "the harness ended before its agents were up");
        assert!(Instant::now() < end, "the run's agents were not up within {WATCHDOG:?}");
        let up = (0..4).all(|i| {
            std::fs::read_to_string(out.join(format!("children/agent-{i}.log")))
                .is_ok_and(|l| l.contains("agent started"))
        });
        if up {
            for task in std::fs::read_dir(format!("/proc/{}/task", run.id())).into_iter().flatten().flatten() {
                let pids = std::fs::read_to_string(task.path().join("children")).unwrap_or_default();
                for pid in pids.split_whitespace() {
                    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
                    let args: Vec<String> =
                        cmdline.split(|&b| b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
                    if args.join(" ").contains(needle) {
                        return args;
                    }
                }
            }
        }
        // A condition wait on the children's logs: the poll interval is not synchronisation.
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn flag(args: &[String], name: &str) -> String {
    let at = args.iter().position(|a| a == name).unwrap_or_else(|| panic!("no {name} in {args:?}"));
    args[at + 1].clone()
}

/// Starts the stranger with `extra` flags (it stops at SIGTERM, after 60 s, or at once
/// when it cannot connect).
fn spawn_stranger(swarm: &str, endpoint: &str, config: Option<&str>, extra: &[&str]) -> Proc {
    let py = python(&["zenoh"], "\"eclipse-zenoh==1.10.*\"");
    let mut cmd = Command::new(py);
    cmd.arg(stranger_script()).args(["--swarm", swarm, "--connect", endpoint, "--duration-s", "60"]).args(extra);
    if let Some(c) = config {
        cmd.args(["--zenoh-config", c]);
    }
    Proc::spawn(cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::inherit()))
}

/// Stops the stranger if it still runs; its last JSON line and exit code.
fn stop_stranger(mut p: Proc) -> (serde_json::Value, i32) {
    if p.exited().is_none() {
        test_support::signal(p.id(), "TERM");
    }
    let status = p.wait_exit(Instant::now() + Duration::from_secs(30));
    (test_support::last_json_line(&p.stdout()), status.code().unwrap_or(-1))
}

fn finish(run: &mut Proc) -> String {
    let status = run.wait_exit(Instant::now() + WATCHDOG);
    let stdout = run.stdout();
    assert!(status.success(), "sim-harness failed: {status:?}\n{stdout}");
    stdout
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A run's `summary.json`.
fn summary_of(out: &Path) -> Summary {
    serde_json::from_str(&read(&out.join("summary.json"))).expect("JSON")
}

/// A run's `multiprocess.json`.
fn facts_of(out: &Path) -> RunFacts {
    serde_json::from_str(&read(&out.join("multiprocess.json"))).expect("JSON")
}

/// The attacked run ended as the undisturbed one: every agent to its end, final
/// positions and light estimate, records of every round with nothing forged in them.
fn assert_undisturbed(out: &Path, stdout: &str) -> Summary {
    let summary = summary_of(out);
    let facts = facts_of(out);
    assert_eq!(facts.stop, "agents finished", "{facts:?}");
    assert!(!summary.partial, "{summary:?}");
    // Every agent computed every round, none was made to jump ahead (a forged round), and
    // none dropped a robot on a forged word. These come before the positions: a robot
    // dropped as silent (a host starved for the peer timeout) jumps back into step and
    // ends elsewhere, and the reports say which it was.
    let mut drops = Vec::new();
    for i in 0..4 {
        let r: ProcessReport =
            serde_json::from_str(&read(&out.join(format!("children/agent-{i}.report.json")))).expect("JSON");
        assert_eq!(r.node.last_stamp, 50, "agent {i}: {r:?}");
        assert!(
            r.node.dropped.iter().all(|d| matches!(d.reason, DropReason::Silent | DropReason::Stalled)),
            "agent {i} dropped a robot on a forged word (a Leave): {r:?}"
        );
        assert_eq!(r.node.jumps, 0, "agent {i} jumped (dropped by the others: {drops:?}): {r:?}");
        drops.push((i, r.node.dropped));
    }
    let scenario = Scenario::load("paper").expect("paper");
    let sim = simulate(&scenario, Mode::Sync).expect("in-process run");
    for (i, (g, want)) in summary.final_positions.iter().zip(&sim.final_positions).enumerate() {
        let d = (g[0] - want.x).hypot(g[1] - want.y);
        assert!(d < UNDISTURBED_M, "robot {i} ended {d} m from the undisturbed run (drops {drops:?}): {stdout}");
    }
    let e = summary.light_estimate_final.expect("estimate");
    assert!(e[0].hypot(e[1]) < 0.01, "estimate {e:?}");
    let trace = std::fs::read_to_string(out.join("trace.csv")).expect("trace.csv");
    let mut rows = 0;
    let mut last_round = [false; 4];
    for line in trace.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (t, robot, x, y): (f64, usize, f64, f64) = (
            f[0].parse().expect("t"),
            f[1].parse().expect("robot"),
            f[2].parse().expect("x"),
            f[3].parse().expect("y"),
        );
        assert!((0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y), "a forged position in the records: {line}");
        if (t - 10.0).abs() < 1e-9 {
            last_round[robot] = true;
        }
        rows += 1;
    }
    assert!(last_round.iter().all(|&r| r), "the records end before the last round");
    // Frames zenoh drops on a loaded host are recovered from the next pose; both lost
    // in a row would leave a gap, which the stranger must not cause. 4 robots x 51 rounds.
    assert_eq!(rows, 4 * 51, "records of every robot and round: {rows} rows");
    summary
}

#[test]
fn on_an_open_zenoh_bus_a_python_stranger_neither_steers_nor_stalls_the_swarm_nor_loses_its_records() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let mut run = start_run(&out, &["--zenoh-security", "none"]);
    let agent = child_args(&mut run, &out, "agent-0.toml");
    let (swarm, endpoint) = (flag(&agent, "--swarm"), flag(&agent, "--connect"));
    assert!(endpoint.starts_with("tcp/"), "{endpoint}");
    let attacker = spawn_stranger(&swarm, &endpoint, None, &["--flood-hz", &FLOOD_HZ.to_string()]);
    let stdout = finish(&mut run);
    let (report, code) = stop_stranger(attacker);
    assert_eq!(code, 0, "the stranger failed: {report}");
    let sent = &report["sent"];
    for attack in ["readings", "flood", "nan-pose", "huge-pose", "huge-round", "copied-id-max-sequence", "ghost-joins"]
    {
        assert!(sent[attack].as_u64().unwrap_or(0) > 0, "the stranger never sent {attack}: {report}");
    }
    let summary = assert_undisturbed(&out, &stdout);
    // What reached the screen was refused and counted, by kind.
    let r = &summary.refusals;
    let counted = [
        ("foreign_source", r.foreign_source),
        ("non_finite", r.non_finite),
        ("outside_region", r.outside_region),
        ("round_beyond_reach", r.round_beyond_reach),
        ("sequence_beyond_reach", r.sequence_beyond_reach),
    ];
    for (kind, count) in counted {
        assert!(count > 0, "no {kind} refusal counted: {r:?}");
    }
    // The sensors refused the forged light.
    let logs: String = (0..9)
        .map(|j| std::fs::read_to_string(out.join(format!("children/sensor-{j}.log"))).unwrap_or_default())
        .collect();
    let refused: Vec<&str> = logs.lines().filter(|l| l.contains("truths_foreign_source=")).collect();
    assert_eq!(refused.len(), 9, "every sensor reports its light refusals:\n{logs}");
    assert!(
        refused.iter().all(|l| !l.contains("truths_foreign_source=0 ")),
        "a sensor took the stranger's light: {refused:?}"
    );
}

#[test]
fn on_the_default_tls_bus_a_stranger_cannot_connect_and_a_stolen_sensor_certificate_speaks_only_for_its_sensor() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let mut run = start_run(&out, &[]);
    let agent = child_args(&mut run, &out, "agent-0.toml");
    let (swarm, endpoint) = (flag(&agent, "--swarm"), flag(&agent, "--connect"));
    assert!(endpoint.starts_with("quic/"), "the default bus is mutual TLS over QUIC: {endpoint}");
    let facts_security = "mutual-tls+acl";

    // A stolen certificate: sensor 0's (its process's own config).
    let sensor = child_args(&mut run, &out, "--id 0 ");
    let config = flag(&sensor, "--zenoh-config");
    let attacker = spawn_stranger(&swarm, &endpoint, Some(&config), &[]);
    let started = Instant::now();

    // No certificate: the router does not let it in, over QUIC, TLS or plain TCP.
    let tls = endpoint.replace("quic/", "tls/");
    let tcp = endpoint.replace("quic/localhost", "tcp/127.0.0.1");
    for ep in [&endpoint, &tls, &tcp] {
        let mut p = spawn_stranger(&swarm, ep, None, &[]);
        p.wait_exit(Instant::now() + Duration::from_secs(60));
        let (report, code) = stop_stranger(p);
        eprintln!("{ep}: refused after {:?}", started.elapsed());
        assert_eq!((code, &report["connected"]), (3, &serde_json::json!(false)), "a stranger got in at {ep}: {report}");
    }

    let stdout = finish(&mut run);
    let (report, code) = stop_stranger(attacker);
    assert_eq!(code, 0, "the stranger failed: {report}");
    assert!(report["sent"]["nan-pose"].as_u64().unwrap_or(0) > 0, "{report}");
    let summary = assert_undisturbed(&out, &stdout);
    assert_eq!(facts_of(&out).zenoh_security.as_deref(), Some(facts_security));
    let r = &summary.refusals;
    // Its poses, rounds, joins, leaves and light never passed the router ...
    for count in [r.non_finite, r.outside_region, r.round_beyond_reach] {
        assert_eq!(count, 0, "a frame off the sensor's topic reached a member: {r:?}");
    }
    // ... and on sensor 0's topic the screen refused its readings: sequence 2^63 (beyond
    // any member's reach) under its own publisher id and the sensor's copied one, and
    // the copies of the sensor's frames as stale.
    assert!(r.sequence_beyond_reach > 0, "{r:?}");
    assert!(r.stale > 0, "{r:?}");
}

/// Over iceoryx2 the trust boundary is the host's user: the run's service files are its
/// user's alone (another user cannot open them), and within the user each member's
/// topic admits one publisher. The stranger (PyPI `iceoryx2`, `tests/python/ipc_stranger.py`)
/// opens every member's topic with the right types and is refused a publisher on each;
/// the ghost robots it creates are heard by nobody; the run ends undisturbed.
#[test]
fn over_iceoryx2_a_python_stranger_on_the_host_gets_no_members_topic() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let mut run = start_run_over("ipc", &out, &[]);
    let agent = child_args(&mut run, &out, "agent-3.toml");
    let (swarm, prefix) = (flag(&agent, "--swarm"), flag(&agent, "--ipc-prefix"));
    // iceoryx2's directory: the run's own when iceoryx2's is on a disk (as a stranger
    // reads it off the agent's command line).
    let root = agent.iter().position(|a| a == "--ipc-root").map(|_| flag(&agent, "--ipc-root"));
    // The services' files: readable by their user only.
    let services = bus_transport::ipc::configured_root(root.as_deref().map(Path::new)).join("services");
    let mut checked = 0;
    for entry in std::fs::read_dir(&services).expect("iceoryx2 services").flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            let mode = entry.metadata().expect("metadata").permissions().mode() & 0o777;
            assert_eq!(mode & 0o077, 0, "{:?} is open to others: {mode:o}", entry.path());
            checked += 1;
        }
    }
    assert!(checked > 13, "the run's services were not found ({checked})");

    let py = python(&["iceoryx2"], "\"iceoryx2==0.10.*\"");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/ipc_stranger.py");
    let mut p = Proc::spawn(
        Command::new(py)
            .arg(script)
            .args(["--prefix", &prefix, "--swarm", &swarm, "--robots", "6", "--sensors", "9"])
            .args(root.iter().flat_map(|r| ["--root", r.as_str()]))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit()),
    );
    assert!(p.wait_exit(Instant::now() + WATCHDOG).success(), "the stranger failed");
    let report = test_support::last_json_line(&p.stdout());
    let verdict = |t: &str| report[format!("cvt/{swarm}/{t}")].as_str().unwrap_or("missing").to_owned();
    let members: Vec<String> = (0..4)
        .map(|i| format!("robot/{i}"))
        .chain((0..9).map(|j| format!("sensor/{j}")))
        .chain(["light".into()])
        .collect();
    for t in &members {
        let v = verdict(t);
        assert!(v.starts_with("refused") && v.contains("ExceedsMaxSupportedPublishers"), "{t}: {v}");
    }
    for ghost in ["robot/4", "robot/5"] {
        assert!(verdict(ghost).starts_with("published"), "{ghost}: {}", verdict(ghost));
    }
    let stdout = finish(&mut run);
    assert_undisturbed(&out, &stdout);
}

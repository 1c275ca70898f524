//! The real `sensor-node` binary over iceoryx2: readings follow eq. 5 of the light truth
//! the test publishes, SIGTERM ends it cleanly, a finished replay ends it, and a bad
//! configuration is refused with the field named.
//!
//! Each test has its own swarm name and iceoryx2 prefix. Every child runs with
//! `--duration-s` as its own watchdog and is killed and reaped if the test fails; waits
//! are on conditions (a message, an exit) with deadlines, never on a timer.

// A process test measures its deadlines on the wall clock.
#![allow(clippy::disallowed_methods)]

use std::io::{BufRead, BufReader};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use bus_schema::message::{LightTruthMsg, Message, ReadingMsg};
use bus_schema::topic::{SwarmName, TopicKind};
use bus_transport::ipc::{IpcConfig, IpcTransport, remove_prefix_leftovers};
use bus_transport::transport::Bus;
use test_support::{Proc, unique};

const SENSOR: &str = env!("CARGO_BIN_EXE_sensor-node");
const SWARM_SIZE: usize = 8;
const DEADLINE: Duration = Duration::from_secs(20);
/// Longest single receive while waiting for a condition.
const SLICE: Duration = Duration::from_millis(20);

/// A running sensor: killed and reaped when dropped ([`Proc`]). Its stderr lines arrive
/// on `log` from a reader thread (which ends at EOF, i.e. when the process exits).
struct Sensor {
    proc: Proc,
    log: mpsc::Receiver<String>,
    /// Lines read so far.
    text: String,
}

impl Sensor {
    /// Reads log lines until `stop(line)` holds (`Some(true)`), the log ends because the
    /// process exited (`Some(false)`), or the deadline passes (`None`).
    fn read_log(&mut self, mut stop: impl FnMut(&str) -> bool) -> Option<bool> {
        let end = Instant::now() + DEADLINE;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.log.recv_timeout(left) {
                Ok(line) => {
                    let hit = stop(&line);
                    self.text.push_str(&line);
                    self.text.push('\n');
                    if hit {
                        return Some(true);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => return Some(false),
                Err(mpsc::RecvTimeoutError::Timeout) => return None,
            }
        }
    }

    /// Whether a log line containing `needle` arrives before the deadline.
    fn wait_for_log(&mut self, needle: &str) -> bool {
        self.read_log(|line| line.contains(needle)) == Some(true)
    }
}

/// A test's swarm name and iceoryx2 prefix (no other test's: [`unique`]); removes the
/// prefix's files when dropped.
struct Namespace {
    swarm: String,
    prefix: String,
}

impl Namespace {
    fn new(tag: &str) -> Self {
        // `sn<tag><pid>x<n>`: a valid swarm name, and with `_` an iceoryx2 prefix of at
        // most 40 bytes (for tags of up to 20).
        let swarm = unique(&format!("sn{tag}"));
        let prefix = format!("{swarm}_");
        Namespace { swarm, prefix }
    }

    fn bus(&self) -> Bus<IpcTransport> {
        // Keep iceoryx2's own logger to errors ("No config file was loaded" otherwise).
        bus_transport::ipc::quiet_logs();
        let mut c = IpcConfig::new(SWARM_SIZE);
        c.prefix = Some(self.prefix.clone());
        "sensor-test".clone_into(&mut c.node_name);
        let t = IpcTransport::new(c).expect("open iceoryx2");
        Bus::new(SwarmName::new(&self.swarm).expect("swarm"), t)
    }

    fn transport_args(&self) -> Vec<String> {
        [
            "--transport",
            "ipc",
            "--swarm",
            &self.swarm,
            "--ipc-prefix",
            &self.prefix,
            "--swarm-size",
            &SWARM_SIZE.to_string(),
        ]
        .iter()
        .map(|s| (*s).to_owned())
        .collect()
    }
}

impl Drop for Namespace {
    fn drop(&mut self) {
        // Every process of the namespace has ended by now (guards drop first).
        let _ = remove_prefix_leftovers(&self.prefix);
        // A killed process leaves its node and service files behind too.
        remove_matching(std::path::Path::new("/tmp/iceoryx2"), &self.prefix);
    }
}

/// Removes every entry under `dir` (recursively) whose name starts with `prefix`.
fn remove_matching(dir: &std::path::Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
        if e.file_name().to_string_lossy().starts_with(prefix) {
            let _ = if is_dir { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        } else if is_dir {
            remove_matching(&path, prefix);
        }
    }
}

fn spawn_sensor(ns: &Namespace, args: &[&str]) -> Sensor {
    spawn_sensor_with(&[ns.transport_args(), strings(args)].concat())
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| (*s).to_owned()).collect()
}

fn spawn_sensor_with(args: &[String]) -> Sensor {
    let mut proc = Proc::spawn(
        Command::new(SENSOR)
            .args(args)
            .env("RUST_LOG", "info")
            .env_remove("RUST_BACKTRACE")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    let stderr = proc.0.stderr.take().expect("stderr");
    let (tx, log) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    Sensor { proc, log, text: String::new() }
}

fn truth(position: [f64; 2], c: f64, sigma: f64) -> Message {
    Message::LightTruth(LightTruthMsg { position, velocity: [0.0, 0.0], c, sigma, timestamp_ns: 0 })
}

/// Receives until `done` holds for a reading; panics with the sensor's log if the sensor
/// exits or the deadline passes first.
///
/// Receives in slices of [`SLICE`]: iceoryx2 delivers the history of the test's own
/// light publisher to a late subscriber (the sensor) only when this endpoint updates its
/// connections, which `receive` does on entry.
fn wait_for_reading(
    bus: &mut Bus<IpcTransport>,
    sensor: &mut Sensor,
    what: &str,
    mut done: impl FnMut(&ReadingMsg) -> bool,
) -> ReadingMsg {
    let end = Instant::now() + DEADLINE;
    let mut got = Vec::new();
    loop {
        let now = Instant::now();
        if now >= end || sensor.proc.exited().is_some() {
            if now >= end {
                send_signal(sensor, "TERM");
            }
            let (status, stderr) = wait_exit(sensor);
            panic!("no reading {what} within {DEADLINE:?}; sensor {status}:\n{stderr}");
        }
        got.clear();
        bus.receive((end - now).min(SLICE), &mut got).expect("receive");
        for r in &got {
            if let Message::Reading(m) = r.message
                && done(&m)
            {
                return m;
            }
        }
    }
}

/// Waits for the child to exit and returns its status and whole log; kills it if its
/// log does not end (EOF) within the deadline.
fn wait_exit(child: &mut Sensor) -> (ExitStatus, String) {
    if child.read_log(|_| false).is_none() {
        let _ = child.proc.0.kill();
    }
    let status = child.proc.0.wait().expect("wait");
    (status, std::mem::take(&mut child.text))
}

/// Sends `signal` (by name: `TERM`, `INT`) to the still running (not yet reaped) sensor.
fn send_signal(child: &Sensor, signal: &str) {
    test_support::signal(child.proc.id(), signal);
}

#[test]
fn readings_follow_eq5_of_the_latest_light_truth() {
    let ns = Namespace::new("eq5");
    let mut bus = ns.bus();
    bus.subscribe(TopicKind::Sensor { sensor_id: 4 }).expect("subscribe");
    // Published before the sensor exists: it gets it as history when it subscribes.
    bus.publish(&truth([0.0, 0.0], 2.0, 0.3)).expect("publish");
    let mut sensor =
        spawn_sensor(&ns, &["--id", "4", "--position", "0.6", "0.8", "--rate-hz", "50", "--duration-s", "30"]);
    // |(0.6, 0.8) - (0, 0)| = 1, so i = c / 1^0.3 = 2.
    let first = wait_for_reading(&mut bus, &mut sensor, "of the first light", |_| true);
    assert_eq!(first.sensor_id, 4);
    assert_eq!(first.position, [0.6, 0.8]);
    assert!((first.intensity - 2.0).abs() < 1e-12, "{first:?}");
    // The light moves to (0.6, 0): r = 0.8, i = 2 / 0.8^0.3.
    bus.publish(&truth([0.6, 0.0], 2.0, 0.3)).expect("publish");
    let moved = 2.0 / 0.8_f64.powf(0.3);
    let later = wait_for_reading(&mut bus, &mut sensor, "of the moved light", |m| (m.intensity - moved).abs() < 1e-12);
    assert!(later.sequence > first.sequence);
    // Sequence numbers of consecutive readings go up by one.
    let next = wait_for_reading(&mut bus, &mut sensor, "after the moved one", |_| true);
    assert_eq!(next.sequence, later.sequence + 1);
    send_signal(&sensor, "TERM");
    let (status, stderr) = wait_exit(&mut sensor);
    assert!(status.success(), "{status}: {stderr}");
}

/// Starts a simulated sensor, waits for its first reading (so its loop and signal
/// handler run), sends `signal` and checks a clean exit.
fn signal_stops_the_sensor_cleanly(tag: &str, signal: &str) {
    let ns = Namespace::new(tag);
    let mut bus = ns.bus();
    bus.subscribe(TopicKind::Sensor { sensor_id: 0 }).expect("subscribe");
    bus.publish(&truth([0.0, 0.0], 1.0, 0.3)).expect("publish");
    let mut sensor = spawn_sensor(&ns, &["--id", "0", "--position", "0.5", "0.5", "--duration-s", "60"]);
    wait_for_reading(&mut bus, &mut sensor, "before the signal", |_| true);
    send_signal(&sensor, signal);
    let (status, stderr) = wait_exit(&mut sensor);
    assert_eq!(status.code(), Some(0), "{status}: {stderr}");
    assert!(stderr.contains("sensor stopped"), "{stderr}");
    assert!(stderr.contains("end=Shutdown"), "{stderr}");
}

#[test]
fn sigterm_stops_the_sensor_cleanly_with_exit_code_0() {
    signal_stops_the_sensor_cleanly("term", "TERM");
}

#[test]
fn sigint_stops_the_sensor_cleanly_with_exit_code_0() {
    signal_stops_the_sensor_cleanly("int", "INT");
}

#[test]
fn iio_file_is_read_each_period_and_a_missing_one_is_counted_not_fatal() {
    let ns = Namespace::new("iio");
    let file = std::env::temp_dir().join(format!("{}_in_illuminance_raw", ns.swarm));
    let _ = std::fs::remove_file(&file);
    let mut bus = ns.bus();
    bus.subscribe(TopicKind::Sensor { sensor_id: 6 }).expect("subscribe");
    // The file does not exist yet: the sensor must keep running and count the misses.
    let mut sensor = spawn_sensor(
        &ns,
        &[
            "--id",
            "6",
            "--position",
            "0.1",
            "0.9",
            "--rate-hz",
            "50",
            "--source",
            "iio",
            "--iio-path",
            file.to_str().expect("utf-8 path"),
            "--iio-scale",
            "0.01",
            "--iio-offset",
            "50",
            "--duration-s",
            "30",
        ],
    );
    assert!(sensor.wait_for_log("IIO sample skipped"), "no miss logged:\n{}", sensor.text);
    // Written to a temporary name and renamed, so the sensor never reads half a file.
    let tmp = file.with_extension("tmp");
    std::fs::write(&tmp, "250\n").expect("write");
    std::fs::rename(&tmp, &file).expect("rename");
    // (250 + 50) * 0.01 = 3
    let r = wait_for_reading(&mut bus, &mut sensor, "from the IIO file", |_| true);
    assert!((r.intensity - 3.0).abs() < 1e-12, "{r:?}");
    assert_eq!(r.position, [0.1, 0.9]);
    std::fs::write(&tmp, "1e3\n").expect("write");
    std::fs::rename(&tmp, &file).expect("rename");
    // (1000 + 50) * 0.01 = 10.5
    wait_for_reading(&mut bus, &mut sensor, "after the file changed", |m| (m.intensity - 10.5).abs() < 1e-12);
    send_signal(&sensor, "TERM");
    let (status, stderr) = wait_exit(&mut sensor);
    let _ = std::fs::remove_file(&file);
    assert_eq!(status.code(), Some(0), "{status}: {stderr}");
    assert!(!stderr.contains("skipped_iio_unreadable=0 "), "{stderr}");
}

#[test]
fn config_file_gives_swarm_and_swarm_size_and_flags_override_it() {
    let ns = Namespace::new("file");
    let file = std::env::temp_dir().join(format!("{}.toml", ns.swarm));
    std::fs::write(
        &file,
        format!("id = 1\nposition = [0.0, 0.5]\nswarm = \"{}\"\nswarm-size = {SWARM_SIZE}\nrate-hz = 50\n", ns.swarm),
    )
    .expect("write config");
    let mut bus = ns.bus();
    // --id 9 overrides the file's id 1.
    bus.subscribe(TopicKind::Sensor { sensor_id: 9 }).expect("subscribe");
    bus.publish(&truth([0.0, 0.0], 1.0, 1.0)).expect("publish");
    // No --swarm, no --swarm-size: both come from the file (a swarm size other than the
    // test's would make iceoryx2 refuse the services).
    let mut sensor = spawn_sensor_with(&strings(&[
        "--transport",
        "ipc",
        "--ipc-prefix",
        &ns.prefix,
        "--config",
        file.to_str().expect("utf-8 path"),
        "--id",
        "9",
        "--duration-s",
        "30",
    ]));
    // r = 0.5, sigma = 1: i = 1 / 0.5 = 2.
    let r = wait_for_reading(&mut bus, &mut sensor, "from the configured sensor", |_| true);
    let _ = std::fs::remove_file(&file);
    assert_eq!((r.sensor_id, r.position), (9, [0.0, 0.5]));
    assert!((r.intensity - 2.0).abs() < 1e-12, "{r:?}");
    send_signal(&sensor, "TERM");
    let (status, stderr) = wait_exit(&mut sensor);
    assert_eq!(status.code(), Some(0), "{status}: {stderr}");
}

#[test]
fn stopping_replay_ends_the_sensor_with_exit_code_0() {
    let ns = Namespace::new("replay");
    let csv = std::env::temp_dir().join(format!("{}.csv", ns.swarm));
    std::fs::write(&csv, "intensity\n1.5\n0\n2.5\n").expect("write csv");
    let mut sensor = spawn_sensor(
        &ns,
        &[
            "--id",
            "1",
            "--position",
            "0",
            "0",
            "--rate-hz",
            "100",
            "--source",
            "replay",
            "--replay-path",
            csv.to_str().expect("utf-8 path"),
            "--duration-s",
            "30",
        ],
    );
    let (status, stderr) = wait_exit(&mut sensor);
    let _ = std::fs::remove_file(&csv);
    assert_eq!(status.code(), Some(0), "{status}: {stderr}");
    // Rows 1.5 and 2.5 published, the 0 row skipped as non-positive.
    assert!(stderr.contains("SourceFinished"), "{stderr}");
    assert!(stderr.contains("published=2"), "{stderr}");
    assert!(stderr.contains("skipped_non_positive=1"), "{stderr}");
}

fn run_to_failure(args: &[&str]) -> String {
    let out = Command::new(SENSOR)
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .output()
        .expect("run sensor-node");
    assert!(!out.status.success(), "accepted {args:?}");
    assert_eq!(out.status.code(), Some(1), "{args:?}");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn bad_configuration_exits_non_zero_naming_the_field() {
    let e = run_to_failure(&["--id", "1", "--position", "0", "0", "--rate-hz", "-1"]);
    assert!(e.contains("rate-hz"), "{e}");

    let e = run_to_failure(&["--id", "1", "--position", "0", "0", "--noise-std", "-0.5"]);
    assert!(e.contains("source.simulated.noise-std"), "{e}");

    let dir = std::env::temp_dir();
    let bad = dir.join(format!("{}.toml", unique("sensor-node-bad-")));
    std::fs::write(&bad, "id = 1\nposition = [0, 0]\nrate = 3\n").expect("write");
    let e = run_to_failure(&["--config", bad.to_str().expect("utf-8 path")]);
    let _ = std::fs::remove_file(&bad);
    assert!(e.contains("unknown field `rate`"), "{e}");

    let missing = dir.join("sensor-node-no-such-config.toml");
    let e = run_to_failure(&["--config", missing.to_str().expect("utf-8 path")]);
    assert!(e.contains("sensor-node-no-such-config.toml"), "{e}");

    let e = run_to_failure(&["--position", "0", "0"]);
    assert!(e.contains("--id"), "{e}");
}

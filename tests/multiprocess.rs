//! Multi-process runs of the real `sim-harness` binary: one `agent` process per robot
//! and one `sensor-node` per sensor over iceoryx2 and zenoh, checked against the
//! in-process simulator (`harness::simulate`).
//!
//! Why one long file: one test binary shares the harness-running helpers; about 600
//! lines, a test per behaviour of a multi-process run.
//!
//! Needs the workspace binaries next to this test's executable (`target/debug`): run
//! `cargo build --workspace` first (or `cargo test --workspace`, which builds them).
//! Every harness run has a watchdog (the test kills it and fails when it passes); the
//! harness's children ask for `PR_SET_PDEATHSIG` (`--exit-with-parent`), and each test checks that no process of
//! its swarm is left.
// Watchdog deadlines read the clock (never to synchronise: waits are on a child's exit).
#![allow(clippy::disallowed_methods)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use agent_report::ProcessReport;
use harness::compare::Comparison;
use harness::process::TransportKind;
use harness::process::facts::RunFacts;
use harness::report::Summary;
use harness::scenario::Scenario;
use harness::sim::{Engine, Mode, simulate, simulate_with_progress};
use test_support::Proc;

/// Longest one harness run may take.
const WATCHDOG: Duration = Duration::from_secs(120);

fn bin_dir() -> PathBuf {
    // target/debug/deps/multiprocess-<hash> -> target/debug
    let exe = std::env::current_exe().expect("current_exe");
    exe.parent().and_then(Path::parent).expect("target dir").to_path_buf()
}

fn harness() -> PathBuf {
    let p = bin_dir().join("sim-harness");
    for b in ["sim-harness", "agent", "sensor-node"] {
        assert!(bin_dir().join(b).is_file(), "{b} not found in {}: run `cargo build --workspace`", bin_dir().display());
    }
    p
}

/// A running harness, killed (SIGKILL, and its children with it: `PR_SET_PDEATHSIG`) and
/// reaped if the test ends before it exits. Reader threads drain its stdout and stderr
/// (a full pipe would stall it) and hand both over at EOF, so the wait has a deadline.
struct Run {
    proc: Proc,
    output: mpsc::Receiver<(Vec<u8>, Vec<u8>)>,
    out: tempfile::TempDir,
}

impl Run {
    fn pid(&self) -> u32 {
        self.proc.id()
    }

    /// Waits for the harness's exit and its whole output, failing when the watchdog
    /// fires (the guard then kills it).
    fn wait(&mut self) -> Output {
        let end = Instant::now() + WATCHDOG;
        let Ok((stdout, stderr)) = self.output.recv_timeout(WATCHDOG) else {
            panic!("sim-harness still running after {WATCHDOG:?}");
        };
        // Its pipes are closed: it has exited or is about to.
        let status = self.proc.wait_exit(end);
        Output { status, stdout, stderr }
    }
}

/// Reads `pipe` to its end on a thread.
fn drain(mut pipe: impl Read + Send + 'static) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        let _ = pipe.read_to_end(&mut bytes);
        bytes
    })
}

fn start(scenario: &str, args: &[&str]) -> Run {
    start_with_log(scenario, args, "info")
}

/// `start` with `RUST_LOG` set for the harness and its children.
fn start_with_log(scenario: &str, args: &[&str], log: &str) -> Run {
    start_command("run", scenario, args, log)
}

/// `sim-harness COMMAND SCENARIO --out TMP ARGS...`.
fn start_command(command: &str, scenario: &str, args: &[&str], log: &str) -> Run {
    let out = tempfile::tempdir().expect("tempdir");
    let mut proc = Proc::spawn(
        Command::new(harness())
            .args([command, scenario, "--out"])
            .arg(out.path())
            .args(args)
            .env("CVT_BIN_DIR", bin_dir())
            .env("RUST_LOG", log)
            .env_remove("RUST_BACKTRACE")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    );
    let stdout = drain(proc.0.stdout.take().expect("stdout"));
    let stderr = drain(proc.0.stderr.take().expect("stderr"));
    let (tx, output) = mpsc::channel();
    std::thread::spawn(move || {
        let both = (stdout.join().unwrap_or_default(), stderr.join().unwrap_or_default());
        let _ = tx.send(both);
    });
    Run { proc, output, out }
}

/// Waits for the run (killing it when the watchdog fires) and returns `summary.json`.
fn finish(run: Run) -> (Summary, tempfile::TempDir) {
    let (output, out) = wait_for(run);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "sim-harness failed: {:?}\n{stdout}\n{stderr}", output.status);
    eprintln!("{stdout}");
    let summary = summary_of(out.path());
    let facts = run_facts(out.path());
    assert_no_process_left(&facts.swarm);
    (summary, out)
}

/// Waits for the harness (killing it when the watchdog fires): its output and folder.
fn wait_for(mut run: Run) -> (Output, tempfile::TempDir) {
    (run.wait(), run.out)
}

/// Sends `signal` (by name, as `kill -NAME`) to process `pid`.
fn signal(pid: u32, name: &str) {
    let status = Command::new("kill").args([&format!("-{name}"), &pid.to_string()]).status().expect("kill");
    assert!(status.success(), "kill -{name} {pid}");
}

/// A run's `multiprocess.json`.
fn run_facts(dir: &Path) -> RunFacts {
    let text = std::fs::read_to_string(dir.join("multiprocess.json")).expect("multiprocess.json");
    serde_json::from_str(&text).expect("multiprocess JSON")
}

/// A run's `summary.json`, a complete JSON document.
fn summary_of(dir: &Path) -> Summary {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary JSON")
}

/// No process still running with this swarm name on its command line.
fn assert_no_process_left(swarm: &str) {
    let mut left = Vec::new();
    for entry in std::fs::read_dir("/proc").expect("/proc").flatten() {
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            let zombie = std::fs::read_to_string(entry.path().join("stat"))
                .is_ok_and(|s| s.rsplit(')').next().is_some_and(|r| r.trim_start().starts_with('Z')));
            if cmdline.contains(swarm) && !zombie {
                left.push(cmdline);
            }
        }
    }
    assert!(left.is_empty(), "processes of swarm {swarm} left running: {left:?}");
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// How far a multi-process sync run's final positions may be from the in-process run's,
/// metres. The processes run the same robot nodes as the simulator and the barrier hands
/// every robot the same poses of every round: run alone, `paper` over iceoryx2 and over
/// Zenoh ends equal bit for bit (5 of 5 runs by hand); under the test suite's load one
/// position once ended one ulp (1.1e-16 m) apart, for a cause not yet found.
const PROCESSES_MATCH_IN_PROCESS_M: f64 = 1e-12;

/// Checks a sync multi-process summary against the in-process run of the same scenario.
fn assert_matches_in_process(summary: &Summary, scenario: &Scenario, transport: &str) {
    let sim = simulate(scenario, Mode::Sync).expect("in-process run");
    assert_eq!(summary.transport, transport);
    assert!(!summary.partial, "{summary:?}");
    let got = &summary.final_positions;
    assert_eq!(got.len(), sim.final_positions.len());
    for (i, (g, want)) in got.iter().zip(&sim.final_positions).enumerate() {
        let d = distance(*g, [want.x, want.y]);
        assert!(
            d <= PROCESSES_MATCH_IN_PROCESS_M,
            "robot {i}: {g:?}, in-process ({}, {}): {d} m apart",
            want.x,
            want.y
        );
    }
    let light = scenario.light.position;
    let est = summary.light_estimate_final.expect("estimate");
    assert!(distance(est, [light.x, light.y]) < 0.01, "estimate {est:?}, light {light:?}");
    let converged = summary.converged_at_s.unwrap_or_else(|| panic!("not converged: {summary:?}"));
    let want = sim.converged_at_s.expect("in-process converges");
    assert!((converged - want).abs() < 1.0, "converged at {converged} s, in-process {want} s: {summary:?}");
    assert!(summary.messages_sent > 0);
    assert!(summary.bytes_sent > 0);
}

fn trace_rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("trace.csv")).expect("trace.csv").lines().count() - 1
}

#[test]
fn paper_over_iceoryx2_in_sync_matches_the_in_process_run() {
    let (summary, out) = finish(start("paper", &["--transport", "ipc", "--mode", "sync"]));
    assert_matches_in_process(&summary, &Scenario::load("paper").expect("paper"), "ipc");
    // A row per observed pose: rounds 0..=50 of 4 robots.
    assert_eq!(trace_rows(out.path()), 51 * 4);
    // Each agent's own report is kept (issue 12, item 12), and says what it did.
    for id in 0..4 {
        let path = out.path().join(format!("children/agent-{id}.report.json"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let report: ProcessReport = serde_json::from_str(&text).expect("a JSON report");
        assert_eq!(report.node.rounds, 50, "agent {id}: {report:?}");
        // A receive with nothing to take gave up the CPU before it slept.
        assert!(report.bus.transport.yields > 0, "agent {id}: {:?}", report.bus.transport);
    }
    // iceoryx2's files were on a tmpfs: iceoryx2's own directory if it is on one, else
    // the host's /dev/shm (on a disk, creating them was most of a crowded start).
    assert_eq!(bus_transport::ipc::root_dir_on_tmpfs(Some(Path::new("/dev/shm"))), Some(true), "this host's /dev/shm");
    let facts = run_facts(out.path());
    assert_eq!(facts.ipc_dir_on_tmpfs, Some(true), "{:?}", facts.ipc_dir);
    assert_eq!(facts.ipc_yield_before_blocking, Some(true));
}

#[test]
fn an_iceoryx2_run_told_not_to_yield_passes_it_to_every_agent_and_ends_the_same() {
    let (summary, out) = finish(start("paper", &["--transport", "ipc", "--mode", "sync", "--ipc-no-yield"]));
    assert_matches_in_process(&summary, &Scenario::load("paper").expect("paper"), "ipc");
    assert_eq!(run_facts(out.path()).ipc_yield_before_blocking, Some(false));
    for id in 0..4 {
        let path = out.path().join(format!("children/agent-{id}.report.json"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let report: ProcessReport = serde_json::from_str(&text).expect("a JSON report");
        assert_eq!(report.bus.transport.yields, 0, "agent {id} yielded: {:?}", report.bus.transport);
    }
}

#[test]
fn an_iceoryx2_run_keeps_its_files_in_the_directory_it_is_given_and_removes_them() {
    let root = OwnIpcRoot::new();
    let (summary, out) = finish(start("paper", &["--transport", "ipc", "--mode", "sync", "--ipc-root", root.arg()]));
    assert_matches_in_process(&summary, &Scenario::load("paper").expect("paper"), "ipc");
    let facts = run_facts(out.path());
    assert_eq!(facts.ipc_dir.as_deref(), Some(root.0.as_path()));
    assert_eq!(facts.ipc_dir_on_tmpfs, Some(true));
    // iceoryx2 made its directories there, and the run's files are gone from them.
    assert!(root.0.join("services").is_dir() && root.0.join("nodes").is_dir(), "{}", root.0.display());
    let left = files_under(&root.0, "");
    assert!(left.is_empty(), "left in {}: {left:?}", root.0.display());
}

#[test]
fn a_killed_harness_leaves_files_in_its_own_directory_that_the_next_run_given_it_removes() {
    let root = OwnIpcRoot::new();
    let mut doomed =
        start("paper", &["--transport", "ipc", "--mode", "sync", "--pacing", "real-time", "--ipc-root", root.arg()]);
    let swarm = wait_until_running(&doomed, 4);
    signal(doomed.pid(), "KILL");
    let _ = doomed.wait();
    wait_until_no_process_left(&swarm);
    let prefix = format!("{swarm}_");
    let stale = files_under(&root.0, &prefix).len();
    assert!(stale > 0, "a SIGKILLed harness leaves its files in {}", root.0.display());
    let (_, out) = finish(start("paper", &["--transport", "ipc", "--mode", "sync", "--ipc-root", root.arg()]));
    assert!(run_facts(out.path()).stale_files_removed >= stale);
    let left = files_under(&root.0, &prefix);
    assert!(left.is_empty(), "{} files of the dead run left in {}: {:?}", left.len(), root.0.display(), left);
}

/// Neighbour-only traffic and the local barrier over iceoryx2 (issue 15): 16 robots on a
/// 2 m strip, 0.25 m apart, with a 0.4 m communication range. Each agent hears the robots
/// within its listen radius (0.6 m) and waits only for them; the two ends (1.75 m apart)
/// never hear each other. The run ends where a global barrier (the lockstep engine, which
/// computes every round from every robot's pose) ends.
#[test]
fn a_spread_swarm_over_iceoryx2_with_a_local_barrier_ends_where_the_global_barrier_ends() {
    let overrides = ["robots.grid=[8, 2]", "region=[0.0, 0.0, 2.0, 0.5]"];
    let mut args = vec!["--transport", "ipc", "--mode", "sync"];
    for o in &overrides {
        args.extend(["--set", o]);
    }
    let (summary, out) = finish(start("spread-out", &args));
    let overrides: Vec<String> = overrides.iter().map(|o| (*o).to_owned()).collect();
    let scenario =
        Scenario::from_file(Scenario::load_file_with("spread-out", &overrides).expect("preset")).expect("scenario");
    let global = simulate_with_progress(&scenario, Mode::Sync, Engine::Lockstep, |_, _| {}).expect("lockstep run");
    assert!(!summary.partial, "{summary:?}");
    let got = &summary.final_positions;
    assert_eq!(got.len(), 16);
    for (i, (g, want)) in got.iter().zip(&global.final_positions).enumerate() {
        let d = distance(*g, [want.x, want.y]);
        assert!(d <= PROCESSES_MATCH_IN_PROCESS_M, "robot {i}: {g:?}, global barrier ({}, {}): {d} m", want.x, want.y);
    }
    for id in 0..16 {
        let path = out.path().join(format!("children/agent-{id}.report.json"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let report: ProcessReport = serde_json::from_str(&text).expect("a JSON report");
        let node = &report.node;
        assert_eq!(node.rounds, 30, "agent {id}: {node:?}");
        assert_eq!(node.late_neighbours, 0, "agent {id}: {node:?}");
        assert_eq!(node.dropped.len(), 0, "agent {id}: {node:?}");
        // Within 0.6 m of a robot at the end of the strip: five others, not fifteen.
        let heard = node.neighbours_heard.expect("a range: neighbourhood");
        if id == 0 || id == 7 {
            assert!(heard <= 6, "agent {id} heard {heard}: {node:?}");
        }
    }
}

#[test]
fn paper_over_zenoh_in_sync_matches_the_in_process_run() {
    let (summary, _out) = finish(start("paper", &["--transport", "zenoh", "--mode", "sync"]));
    assert_matches_in_process(&summary, &Scenario::load("paper").expect("paper"), "zenoh");
}

#[test]
fn paper_over_iceoryx2_in_async_heads_for_the_corner() {
    let (summary, _out) = finish(start("paper", &["--transport", "ipc", "--mode", "async"]));
    assert_eq!(summary.transport, "ipc");
    assert_eq!(summary.mode, Mode::Async);
    assert!(!summary.partial, "{summary:?}");
    let got = &summary.final_positions;
    for (i, p) in got.iter().enumerate() {
        assert!(p[0].hypot(p[1]) < 0.25, "robot {i} ended at {p:?}, not near the light at (0, 0)");
    }
    let min_pair = summary.min_pair_distance;
    assert!(min_pair > 0.01, "robots collapsed: {got:?}");
}

#[test]
fn compare_over_iceoryx2_runs_both_modes_as_processes_and_writes_the_report() {
    let (output, out) =
        wait_for(start_command("compare", "paper", &["--transport", "ipc", "--set", "duration-s=4.0"], "info"));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "compare failed: {stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.contains("| converged runs"), "the table is printed: {stdout}");
    let text = std::fs::read_to_string(out.path().join("compare.json")).expect("compare.json");
    let comparison: Comparison = serde_json::from_str(&text).expect("compare JSON");
    let runs = &comparison.runs;
    let modes: Vec<Mode> = runs.iter().map(|r| r.mode).collect();
    assert_eq!(modes, [Mode::Sync, Mode::Async]);
    for r in runs {
        assert_eq!(r.transport, "ipc", "{r:?}");
        assert!(!r.partial, "{r:?}");
        assert_eq!(r.duration_s, 4.0);
    }
    for (mode, run) in [("sync", &runs[0]), ("async", &runs[1])] {
        let dir = out.path().join(format!("seed-0-{mode}"));
        let facts = run_facts(&dir);
        assert_eq!(facts.backend, TransportKind::Ipc, "{facts:?}");
        assert_no_process_left(&facts.swarm);
        // Every robot moved toward the light at the corner in 4 s.
        assert!(run.final_positions.iter().all(|p| p[0].hypot(p[1]) < 0.6), "{mode}: {run:?}");
    }
    for file in ["index.html", "compare.png", "compare.svg", "paths-sync.png", "paths-async.png"] {
        assert!(out.path().join(file).is_file(), "{file} written");
    }
}

#[test]
fn two_concurrent_runs_on_one_host_do_not_mix() {
    // The second swarm chases a light in the opposite corner: mixing would show.
    let paper = harness::scenario::PRESETS.iter().find(|(n, _)| *n == "paper").expect("paper").1;
    let far =
        paper.replace("position = [0.0, 0.0]", "position = [1.0, 1.0]").replace("name = \"paper\"", "name = \"far\"");
    let far_scenario = Scenario::from_str(&far).expect("far scenario");
    assert_eq!(far_scenario.light.position.x, 1.0);
    let dir = tempfile::tempdir().expect("tempdir");
    let far_path = dir.path().join("far.toml");
    std::fs::write(&far_path, &far).expect("write scenario");
    let a = start("paper", &["--transport", "ipc", "--mode", "sync"]);
    let b = start(far_path.to_str().expect("path"), &["--transport", "ipc", "--mode", "sync"]);
    let (sa, _oa) = finish(a);
    let (sb, _ob) = finish(b);
    assert_matches_in_process(&sa, &Scenario::load("paper").expect("paper"), "ipc");
    assert_matches_in_process(&sb, &far_scenario, "ipc");
}

/// iceoryx2 files in `/dev/shm` whose names start with `prefix`.
fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .expect("/dev/shm")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix))
        .collect()
}

/// Files under iceoryx2's directories (its own, `/tmp/iceoryx2`, and the one a run gets
/// when that is on a disk, `/dev/shm/iceoryx2`; every level) whose names start with
/// `prefix`.
fn iceoryx2_dir_files(prefix: &str) -> Vec<String> {
    let mut found = files_under(Path::new("/tmp/iceoryx2"), prefix);
    found.extend(files_under(Path::new(bus_transport::ipc::TMPFS_ROOT), prefix));
    found
}

/// Files under `dir` (every level) whose names start with `prefix`.
fn files_under(dir: &Path, prefix: &str) -> Vec<String> {
    fn walk(dir: &Path, prefix: &str, found: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.path().is_dir() {
                walk(&e.path(), prefix, found);
            } else if name.starts_with(prefix) {
                found.push(name);
            }
        }
    }
    let mut found = Vec::new();
    walk(dir, prefix, &mut found);
    found
}

/// A test's own iceoryx2 directory under `/dev/shm`, removed however the test ends.
struct OwnIpcRoot(PathBuf);

impl OwnIpcRoot {
    fn new() -> Self {
        OwnIpcRoot(Path::new("/dev/shm").join(test_support::unique("cvt-root")))
    }

    fn arg(&self) -> &str {
        self.0.to_str().expect("a UTF-8 path")
    }
}

impl Drop for OwnIpcRoot {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Waits (deadline: the watchdog) until every one of the run's `robots` agents has
/// logged its start (it is on the bus); returns the run's swarm name, read off its
/// iceoryx2 files (`sh<harness pid>t<stamp>_...`).
fn wait_until_running(run: &Run, robots: usize) -> String {
    let end = Instant::now() + WATCHDOG;
    let logs = run.out.path().join("children");
    loop {
        assert!(Instant::now() < end, "run of harness {} not up within {WATCHDOG:?}", run.pid());
        let up = (0..robots)
            .filter(|i| {
                std::fs::read_to_string(logs.join(format!("agent-{i}.log"))).is_ok_and(|l| l.contains("agent started"))
            })
            .count();
        if up == robots
            && let Some(swarm) = shm_files(&format!("sh{}t", run.pid())).first().and_then(|f| f.split('_').next())
        {
            return swarm.to_owned();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until no process of `swarm` is left (children die with the harness, but not at
/// the same instant), failing at the watchdog.
fn wait_until_no_process_left(swarm: &str) {
    let end = Instant::now() + WATCHDOG;
    while std::panic::catch_unwind(|| assert_no_process_left(swarm)).is_err() {
        assert!(Instant::now() < end, "processes of swarm {swarm} outlived their harness by {WATCHDOG:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_killed_harness_takes_its_children_along_and_the_next_run_removes_its_shared_memory() {
    let mut doomed = start("paper", &["--transport", "ipc", "--mode", "sync", "--pacing", "real-time"]);
    let swarm = wait_until_running(&doomed, 4);
    signal(doomed.pid(), "KILL");
    let status = doomed.wait();
    assert_eq!(status.status.code(), None, "killed by a signal: {status:?}");
    wait_until_no_process_left(&swarm);
    let stale = shm_files(&format!("{swarm}_")).len();
    assert!(stale > 0, "a SIGKILLed harness leaves its shared memory behind");
    assert!(!iceoryx2_dir_files(&format!("{swarm}_")).is_empty(), "and files in iceoryx2's directory");
    // The next run removes it before it starts, says so, and runs as usual.
    let (summary, out) = finish(start("paper", &["--transport", "ipc", "--mode", "sync"]));
    let facts = run_facts(out.path());
    assert!(facts.stale_files_removed >= stale, "{facts:?}");
    assert!(shm_files(&format!("{swarm}_")).is_empty(), "files of the dead run left");
    // Issue 12, item 14: the entries in iceoryx2's own directory went too.
    let left = iceoryx2_dir_files(&format!("{swarm}_"));
    assert!(
        left.is_empty(),
        "{} files of the dead run left in iceoryx2's directories: {:?}",
        left.len(),
        &left[..left.len().min(5)]
    );
    assert_matches_in_process(&summary, &Scenario::load("paper").expect("paper"), "ipc");
}

#[test]
fn sigint_leaves_a_valid_partial_summary_and_trace() {
    // Agents log every round at debug: the interruption comes after round 5 of robot 0.
    let mut run = start_with_log(
        "paper",
        &["--transport", "ipc", "--mode", "sync", "--pacing", "real-time"],
        "info,agent::runtime=debug",
    );
    let swarm = wait_until_running(&run, 4);
    let end = Instant::now() + WATCHDOG;
    let log = run.out.path().join("children").join("agent-0.log");
    while !std::fs::read_to_string(&log).is_ok_and(|l| l.contains("round=5 ")) {
        assert!(Instant::now() < end, "robot 0 never reached round 5");
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(run.pid(), "INT");
    let output = run.wait();
    assert_eq!(output.status.code(), Some(1), "a partial run exits non-zero: {output:?}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("(partial)"), "{stdout}");
    let summary = summary_of(run.out.path());
    assert!(summary.partial, "{summary:?}");
    // The trace is a whole CSV: a header and rows of the same width, up to the interruption.
    let trace = std::fs::read_to_string(run.out.path().join("trace.csv")).expect("trace.csv");
    let widths: Vec<usize> = trace.lines().map(|l| l.split(',').count()).collect();
    assert!(widths.len() >= 2 && widths.iter().all(|&w| w == widths[0]), "{trace}");
    let facts = run_facts(run.out.path());
    assert_eq!(facts.stop, "signal", "{facts:?}");
    wait_until_no_process_left(&swarm);
}

/// The pids of `parent`'s children whose command line contains `needle`.
fn children_of(parent: u32, needle: &str) -> Vec<u32> {
    let mut pids = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{parent}/task")).into_iter().flatten().flatten() {
        let text = std::fs::read_to_string(task.path().join("children")).unwrap_or_default();
        for pid in text.split_whitespace().filter_map(|p| p.parse::<u32>().ok()) {
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            if String::from_utf8_lossy(&cmdline).contains(needle) {
                pids.push(pid);
            }
        }
    }
    pids
}

#[test]
fn a_killed_sensor_node_stops_reporting_and_the_swarm_still_finds_the_light() {
    let run = start("paper", &["--transport", "ipc", "--mode", "sync", "--pacing", "real-time"]);
    wait_until_running(&run, 4);
    // Sensor 4 (the middle of the 3 x 3 grid) dies early in the run.
    let victim = children_of(run.pid(), "sensor-node").into_iter().find(|&pid| {
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let args: Vec<&[u8]> = cmdline.split(|&b| b == 0).collect();
        args.windows(2).any(|w| w[0] == b"--id" && w[1] == b"4")
    });
    let victim = victim.expect("the harness runs sensor-node 4");
    signal(victim, "KILL");
    let (summary, out) = finish(run);
    let facts = run_facts(out.path());
    // The harness saw it die and says so; the others kept publishing to the end.
    let exit = facts.exits.iter().find(|e| e.0 == "sensor-4").expect("sensor-4 exit");
    assert!(exit.1.contains("signal: 9"), "{exit:?}");
    let heard = &facts.readings_by_sensor;
    let last = |i: usize| heard[i].last_s.unwrap_or(0.0);
    let others = (0..9).filter(|&i| i != 4).map(last).fold(f64::INFINITY, f64::min);
    assert!(last(4) < others, "sensor 4 was heard until {} s, the others until at least {others} s", last(4));
    // The agents estimate from the eight live sensors and the last reading of the dead
    // one (the light is static): the swarm still gathers at the corner.
    let e = summary.light_estimate_final.expect("estimate");
    assert!(e.iter().all(|v| v.abs() < 1e-6), "{summary:?}");
    assert!(summary.converged_at_s.is_some(), "{summary:?}");
}

/// The largest distance of `robots` (indices into `positions`) from the mass centroid of
/// their Voronoi cell among themselves, under the scenario's true light.
fn cvt_residual(scenario: &Scenario, positions: &[[f64; 2]], robots: &[u32]) -> f64 {
    use robot::geometry::{ConvexPolygon, Point, Site};
    let sites: Vec<Site> = robots
        .iter()
        .map(|&id| Site { id, position: Point::new(positions[id as usize][0], positions[id as usize][1]) })
        .collect();
    let [x0, y0, x1, y1] = scenario.file.parameters.region;
    let region = ConvexPolygon::rectangle(x0, y0, x1, y1).expect("region");
    let density = robot::density::Gaussian::new(scenario.light.position, scenario.file.parameters.coverage_sigma);
    robot::density::max_centroid_residual(&sites, &region, &density)
}

/// The events `multiprocess.json` says were played, as (robot, kind).
fn played_events(facts: &RunFacts) -> Vec<(u32, &str)> {
    facts.events.iter().map(|e| (e.robot, e.kind.as_str())).collect()
}

/// The exit `multiprocess.json` records for child `name`.
fn exit_of(facts: &RunFacts, name: &str) -> String {
    let exit = facts.exits.iter().find(|e| e.0 == name).unwrap_or_else(|| panic!("no exit of {name}: {facts:?}"));
    exit.1.clone()
}

/// Trace rows of `robot`: (time, x, y).
fn trace_of(dir: &Path, robot: u32) -> Vec<(f64, f64, f64)> {
    let text = std::fs::read_to_string(dir.join("trace.csv")).expect("trace.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} column"));
    let (t, r, x, y) = (col("t_s"), col("robot"), col("x"), col("y"));
    lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[r] == robot.to_string())
        .map(|f| (f[t].parse().expect("t"), f[x].parse().expect("x"), f[y].parse().expect("y")))
        .collect()
}

#[test]
fn a_robot_that_dies_is_killed_and_the_four_left_reconverge_over_iceoryx2() {
    let scenario = Scenario::load("robot-dies").expect("robot-dies");
    // Real-time rounds (0.2 s): the kill lands between robot 4's last round and the next.
    // As fast as possible it may run a few rounds past its death before the kill lands.
    let (summary, out) =
        finish(start("robot-dies", &["--transport", "ipc", "--mode", "sync", "--pacing", "real-time"]));
    assert!(!summary.partial, "{summary:?}");
    let facts = run_facts(out.path());
    assert_eq!(played_events(&facts), [(4, "dies")], "{facts:?}");
    let exit = exit_of(&facts, "agent-4");
    assert!(exit.contains("signal: 9"), "robot 4 was not killed: {exit}");
    // Issue 12, item 12: a run with a killed agent reported no barrier latency at all.
    // The four survivors report every round they waited for (75 rounds, the first two
    // are the start-up), the wait for the dead one included.
    let samples = facts.round_latency_samples;
    assert!(samples >= 70, "barrier latency of {samples} rounds: {facts:?}");
    // Killed once round 19 (3.8 s), its last before the death at 4 s, was complete (a
    // round later if the observer lagged); the barrier keeps it at most one round ahead
    // of the newest complete one. The others go on.
    let played_at = facts.events.first().expect("played_at_s").played_at_s;
    assert!((3.8 - 1e-9..=4.0 + 1e-9).contains(&played_at), "killed after the round at {played_at} s");
    let last_4 = trace_of(out.path(), 4).iter().map(|r| r.0).fold(0.0, f64::max);
    assert!(last_4 <= played_at + 0.2 + 1e-9, "robot 4 heard at {last_4} s, killed at {played_at} s");
    let last_0 = trace_of(out.path(), 0).iter().map(|r| r.0).fold(0.0, f64::max);
    assert!(last_0 > 14.0, "robot 0 last heard at {last_0} s");
    // Convergence counts from the death, and the four left sit at a CVT of four, where
    // the in-process run puts them.
    let converged = summary.converged_at_s.unwrap_or_else(|| panic!("not converged: {summary:?}"));
    assert!(converged >= 4.0, "converged at {converged} s, before the death");
    let got = &summary.final_positions;
    let residual = cvt_residual(&scenario, got, &[0, 1, 2, 3]);
    assert!(residual < 0.02, "the four are {residual} m from a CVT of four: {got:?}");
    let sim = simulate(&scenario, Mode::Sync).expect("in-process run");
    for (i, (g, want)) in got.iter().zip(&sim.final_positions).take(4).enumerate() {
        let d = distance(*g, [want.x, want.y]);
        assert!(d < 0.02, "robot {i}: {g:?}, in-process ({}, {})", want.x, want.y);
    }
}

#[test]
fn a_robot_that_joins_is_started_at_its_time_and_the_five_converge_over_iceoryx2_in_async() {
    let scenario = Scenario::load("robot-joins").expect("robot-joins");
    // 20 s instead of 15: the far joiner's async approach gets 16 s to settle.
    let (summary, out) =
        finish(start("robot-joins", &["--transport", "ipc", "--mode", "async", "--set", "duration-s=20.0"]));
    assert!(!summary.partial, "{summary:?}");
    let facts = run_facts(out.path());
    assert_eq!(played_events(&facts), [(4, "joins")], "{facts:?}");
    let played_at = facts.events.first().expect("played_at_s").played_at_s;
    assert!((4.0..4.5).contains(&played_at), "started at {played_at} s, joins at 4 s");
    assert!(exit_of(&facts, "agent-4").contains("exit status: 0"), "{facts:?}");
    // Robot 4 is heard only after its join, first at its start position.
    let rows = trace_of(out.path(), 4);
    let &(t0, x0, y0) = rows.first().unwrap_or_else(|| panic!("robot 4 never heard: {facts:?}"));
    assert!(t0 >= 4.0, "robot 4 heard at {t0} s");
    assert!(distance([x0, y0], [0.9, 0.9]) < 0.05, "robot 4 started at ({x0}, {y0})");
    let got = &summary.final_positions;
    assert_eq!(got.len(), 5);
    let residual = cvt_residual(&scenario, got, &[0, 1, 2, 3, 4]);
    assert!(residual < 0.03, "the five are {residual} m from a CVT of five: {got:?}");
    if let Some(converged) = summary.converged_at_s {
        assert!(converged >= t0, "converged at {converged} s, before robot 4 was heard at {t0} s");
    }
}

/// The pid of the running process whose command line holds every one of `parts`.
fn pid_with(parts: &[&str]) -> Option<u32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let cmdline = String::from_utf8_lossy(&std::fs::read(e.path().join("cmdline")).ok()?).replace('\0', " ");
        parts.iter().all(|p| cmdline.contains(p)).then(|| e.file_name().to_str()?.parse().ok()).flatten()
    })
}

/// Issue 12, item 15: an agent killed from outside was reported as "agents finished",
/// with complete records. Now the run says which agent failed and how, and its records
/// are partial (exit 1).
#[test]
fn an_agent_killed_from_outside_is_reported_as_failed_and_the_records_partial() {
    let run = start("paper", &["--transport", "ipc", "--mode", "sync", "--pacing", "real-time"]);
    let swarm = wait_until_running(&run, 4);
    let victim = pid_with(&[&swarm, "agent-2.toml"]).expect("agent 2's process");
    signal(victim, "KILL");
    let (output, out) = wait_for(run);
    assert_eq!(output.status.code(), Some(1), "{output:?}");
    let facts = run_facts(out.path());
    let stop = &facts.stop;
    assert!(stop.contains("1 of the agents failed") && stop.contains("agent-2") && stop.contains("9"), "{stop}");
    let summary = summary_of(out.path());
    assert!(summary.partial, "{summary:?}");
    assert_no_process_left(&swarm);
}

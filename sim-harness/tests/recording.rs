//! A run's `run.mcap` read by readers no one here wrote (PyPI `mcap`,
//! `mcap-ros2-support` and `rosbags`: `tests/python/check_run_mcap.py`), compared
//! message by message with the run's own records; and its `index.html`, the run player,
//! played in headless Chromium.
//!
//! Needs `python3` with `mcap`, `mcap-ros2-support` and `rosbags`, and Debian's
//! `chromium` (`.ci/run` installs them; a missing one fails the test saying how).
// Deadlines read the clock (every wait is on a child's exit).
#![allow(clippy::disallowed_methods)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use test_support::{Proc, chromium, python};

const DEADLINE: Duration = Duration::from_secs(180);

fn harness(args: &[&str], out: &Path) -> String {
    let bin = Path::new(env!("CARGO_BIN_EXE_sim-harness"));
    let mut p = Proc::spawn(
        Command::new(bin)
            .args(args)
            .arg("--out")
            .arg(out)
            .env("CVT_BIN_DIR", bin.parent().expect("bin dir"))
            .env("RUST_LOG", "warn")
            .env_remove("RUST_BACKTRACE")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit()),
    );
    let status = p.wait_exit(Instant::now() + DEADLINE);
    let stdout = p.stdout();
    assert!(status.success(), "sim-harness {args:?}: {status}\n{stdout}");
    stdout
}

/// Runs the checker on `dir` and returns its report (it must find no failure).
fn check(dir: &Path) -> serde_json::Value {
    check_with(dir, &[])
}

/// [`check`] with more of the checker's arguments.
fn check_with(dir: &Path, args: &[&str]) -> serde_json::Value {
    let py = python(&["mcap", "mcap_ros2", "rosbags"], "mcap mcap-ros2-support rosbags");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_run_mcap.py");
    let out = Command::new(py).arg(script).arg(dir).args(args).output().expect("run the checker");
    let report = test_support::last_json_line(&String::from_utf8_lossy(&out.stdout));
    assert!(
        out.status.success() && report["failures"].as_array().is_some_and(Vec::is_empty),
        "{report}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    report
}

fn count(report: &serde_json::Value, topic: &str) -> u64 {
    report["by_topic"][topic].as_u64().unwrap_or(0)
}

#[test]
fn the_paper_runs_recording_holds_its_records_for_third_party_readers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("paper");
    harness(&["run", "paper"], &out);
    // The paper's light: i = 1 / r^0.3 from (0, 0), noise-free.
    let r = check_with(&out, &["--light", "1,0.3,0,0"]);
    // 4 robots x 201 steps, 50 retargets of each per-retarget topic, the region once.
    for robot in 0..4 {
        assert_eq!(count(&r, &format!("/robot_{robot}/pose")), 201, "{r}");
    }
    for topic in ["/swarm/poses", "/swarm/cells", "/light/true", "/light/estimate", "/metrics/cost_h"] {
        assert_eq!(count(&r, topic), 50, "{topic}: {r}");
    }
    assert_eq!(count(&r, "/region"), 1);
    assert_eq!(count(&r, "/sensors"), 1);
    // The 3 x 3 sensors at 1/6, 1/2, 5/6, each with its readings.
    let sensors = r["sensors"].as_object().expect("sensors");
    assert_eq!(sensors.len(), 9, "{r}");
    for (id, at) in sensors {
        let (x, y) = (at[0].as_f64().unwrap_or(f64::NAN), at[1].as_f64().unwrap_or(f64::NAN));
        let on_grid = |v: f64| [1.0 / 6.0, 0.5, 5.0 / 6.0].iter().any(|g| (v - g).abs() < 1e-12);
        assert!(on_grid(x) && on_grid(y), "sensor {id} at ({x}, {y})");
        assert!(count(&r, &format!("/sensor_{id}/illuminance")) >= 50, "{id}: {r}");
    }
}

#[test]
fn a_robot_that_dies_leaves_the_recording_with_its_markers_deleted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("dies");
    harness(&["run", "robot-dies"], &out);
    // The checker holds a DELETE for each robot gone since the retarget before.
    let r = check(&out);
    assert!(count(&r, "/robot_4/pose") < count(&r, "/robot_0/pose"), "{r}");
}

#[test]
fn a_multi_process_runs_recording_holds_its_rebuilt_records() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("ipc");
    harness(&["run", "paper", "--transport", "ipc"], &out);
    let r = check_with(&out, &["--light", "1,0.3,0,0"]);
    let retargets = count(&r, "/swarm/poses");
    assert!(retargets >= 45, "{r}");
    // The cells rebuilt from the recorded poses, one array per retarget; the readings heard.
    assert_eq!(count(&r, "/swarm/cells"), retargets, "{r}");
    assert!((0..9).all(|id| count(&r, &format!("/sensor_{id}/illuminance")) >= 1), "{r}");
}

#[test]
fn compare_records_each_mode_and_its_page_plays_both_on_one_clock() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("compare");
    harness(&["compare", "paper"], &out);
    for mode in ["sync", "async"] {
        let f = out.join(format!("seed-0-{mode}/run.mcap"));
        assert!(std::fs::metadata(&f).is_ok_and(|m| m.len() > 10_000), "{}", f.display());
    }
    let report = chromium::run_selftest(dir.path(), &out.join("index.html"), 20_000, DEADLINE);
    assert_eq!(report["status"], "done", "{report}");
    assert_eq!(report["runs"].as_array().map(Vec::len), Some(2), "{report}");
}

/// The paper run's page, played from its own records: it decodes every retarget of the
/// run, draws, and its slider moves the clock. A screenshot of it is `docs/player.png`.
#[test]
fn the_paper_runs_page_replays_it_in_a_browser() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("paper");
    harness(&["run", "paper"], &out);
    let report = chromium::run_selftest(dir.path(), &out.join("index.html"), 20_000, DEADLINE);
    assert_eq!(report["status"], "done", "{report}");
    let run = &report["runs"][0];
    assert_eq!(run["frames"], 50, "{report}");
    assert_eq!(run["robots_per_frame"], serde_json::json!(vec![4; 50]), "{report}");
    // It drew, the slider moved the clock to where it was set, and play advanced it.
    assert!(report["frames_drawn"].as_u64().unwrap_or(0) > 0, "{report}");
    let set_to = report["slider_set_to"].as_f64().expect("slider_set_to");
    assert!(set_to > 0.0, "{report}");
    assert_eq!(report["after_slider"]["t"].as_f64(), Some(set_to), "{report}");
    assert!(report["after_slider"]["runs"][0]["k"].as_i64().unwrap_or(0) > 0, "{report}");
    assert_eq!(report["play"]["advanced"], true, "{report}");
    let png = dir.path().join("player.png");
    let shot = chromium::run_chromium(
        dir.path(),
        &[
            "--virtual-time-budget=5000".into(),
            format!("--screenshot={}", png.display()),
            chromium::file_url(&out.join("index.html"), "t=5"),
        ],
        DEADLINE,
    );
    assert!(shot.status.success(), "chromium: {}", chromium::tail(&shot.stderr, 2000));
    let bytes = std::fs::read(&png).expect("screenshot");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 30_000, "{} bytes", bytes.len());
    chromium::keep_artifact(&png);
}

//! A scenario the harness refuses: a message naming the field, a non-zero exit, and no
//! output written, before any process starts.

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Output};

const HARNESS: &str = env!("CARGO_BIN_EXE_sim-harness");

/// The paper preset with `from` replaced by `to` (each must occur).
fn paper_with(from: &str, to: &str) -> String {
    let paper = harness::scenario::PRESETS.iter().find(|(n, _)| *n == "paper").expect("paper").1;
    assert!(paper.contains(from), "the paper preset has no {from:?}");
    paper.replacen(from, to, 1)
}

/// Runs `sim-harness run FILE --out DIR extra...` with `text` as FILE.
fn run(dir: &Path, text: &str, extra: &[&str], pre: Option<fn() -> std::io::Result<()>>) -> Output {
    let file = dir.join("scenario.toml");
    std::fs::write(&file, text).expect("write scenario");
    let mut cmd = Command::new(HARNESS);
    cmd.arg("run").arg(&file).arg("--out").arg(dir.join("out")).args(extra);
    if let Some(f) = pre {
        // SAFETY: the hook only calls setrlimit(2), which is async-signal-safe.
        unsafe { cmd.pre_exec(f) };
    }
    cmd.output().expect("run sim-harness")
}

fn assert_refused(dir: &Path, out: &Output, field: &str) {
    assert!(!out.status.success(), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(field), "the message does not name {field:?}: {err}");
    assert!(!dir.join("out").exists(), "output written although the scenario was refused");
}

#[test]
fn bad_scenarios_are_refused_by_field_before_anything_starts() {
    let cases = [
        (paper_with("dt-s = 0.05", "dt-s = 0.05\ndt-seconds = 0.05"), "dt-seconds"),
        (paper_with("dt-s = 0.05", "dt-s = 0.0"), "dt-s"),
        (paper_with("[light]", "[gains]\nkp = -1.0\n\n[light]"), "gains"),
        (paper_with("[light]", "[light]\nbrightness = 2.0"), "brightness"),
        (paper_with("duration-s = 10.0", "duration-s = -1.0"), "duration-s"),
        (paper_with("[sensors]", "[sensors]\nnoise-std = -0.1"), "sensors.noise-std"),
        // Issue 12, bad input: each once ran (a hollow result) or ate the machine.
        (paper_with("sigma = 0.3", "sigma = 0.0"), "light.sigma"),
        (paper_with("sigma = 0.3", "sigma = -0.3"), "light.sigma"),
        (paper_with("grid = [2, 2]", "grid = [100000, 100000]"), "robots"),
        (paper_with("kp = 3.0", "kp = 1e300"), "gains"),
        (paper_with("[light]", "robot-radius-m = 10.0\n\n[light]"), "robot-radius-m"),
        (
            paper_with(
                r#"estimator = { kind = "zooming-grid" }"#,
                r#"estimator = { kind = "global", grid-per-side = 1000000 }"#,
            ),
            "grid-per-side",
        ),
        (
            paper_with(
                r#"centroid-method = { kind = "exact" }"#,
                r#"centroid-method = { kind = "sampled", points-per-side = 100000 }"#,
            ),
            "points-per-side",
        ),
    ];
    for (text, field) in &cases {
        let dir = tempfile::tempdir().expect("tempdir");
        let out = run(dir.path(), text, &[], None);
        assert_refused(dir.path(), &out, field);
        // Each problem is told once (a TOML error was printed twice: in the message and
        // again as its cause).
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.matches("TOML parse error").count() <= 1, "told twice: {err}");
    }
}

#[test]
fn a_missing_scenario_file_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("nowhere.toml");
    let out = Command::new(HARNESS)
        .arg("run")
        .arg(&missing)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .expect("run sim-harness");
    assert_refused(dir.path(), &out, "nowhere.toml");
}

#[test]
fn more_robots_than_the_open_file_limit_allows_are_refused_over_iceoryx2() {
    // 200 robots need about 64 + 9 x 210 open files per agent; the harness may raise its
    // soft limit up to the hard one, which is 1024 here.
    fn limit_files() -> std::io::Result<()> {
        let lim = libc::rlimit { rlim_cur: 1024, rlim_max: 1024 };
        // SAFETY: plain setrlimit on this (child) process.
        if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &lim) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let text = paper_with("grid = [2, 2]", "grid = [20, 10]");
    let out = run(dir.path(), &text, &["--transport", "ipc"], Some(limit_files));
    assert_refused(dir.path(), &out, "robots");
    assert!(String::from_utf8_lossy(&out.stderr).contains("ulimit -n"), "{out:?}");
}

//! Headless Chromium for the browser tests, and synthetic runs whose paths are known in
//! closed form.

#![allow(dead_code)]

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use run_player::{Frame, PlayerRun, RobotFrame, Scale, Series};

/// Debian's chromium; `.ci/run` installs it.
pub const CHROMIUM: &str = "/usr/bin/chromium";

/// One browser at a time, within this test binary and across the processes that
/// `cargo nextest` starts (a file lock): the machine has two cores, and the 1,000-robot
/// test measures draw times, which a second browser would distort.
static BROWSER: Mutex<()> = Mutex::new(());

fn lock_browser() -> (std::sync::MutexGuard<'static, ()>, std::fs::File) {
    let in_process = BROWSER.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let path = std::env::temp_dir().join("run-player-chromium.lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    // Released when the file is closed, also when a test panics or its process dies.
    file.lock().unwrap_or_else(|e| panic!("lock {}: {e}", path.display()));
    (in_process, file)
}

/// What a finished chromium printed.
pub struct ChromiumOutput {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

/// Runs chromium headless with a fresh profile in `work` plus `args`, killing it (and its
/// process group) when it has not finished within `deadline`.
///
/// Panics when chromium is not installed: the browser tests must not pass without it.
pub fn run_chromium(work: &Path, args: &[String], deadline: Duration) -> ChromiumOutput {
    assert!(
        Path::new(CHROMIUM).exists(),
        "{CHROMIUM} is missing: install it with `apt-get install -y chromium` (.ci/run does)"
    );
    let _one_at_a_time = lock_browser();
    let profile = tempfile::tempdir_in(work).expect("profile dir");
    let mut child = Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1280,800",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // Its own process group, so that a hung browser is killed with its helpers.
        .process_group(0)
        .spawn()
        .expect("spawn chromium");
    let mut stdout = child.stdout.take().expect("piped stdout");
    let mut stderr = child.stderr.take().expect("piped stderr");
    let (done, finished) = mpsc::channel();
    thread::spawn(move || {
        let mut text = String::new();
        let _ = stdout.read_to_string(&mut text);
        let _ = done.send(text);
    });
    let stderr_reader = thread::spawn(move || {
        let mut text = String::new();
        let _ = stderr.read_to_string(&mut text);
        text
    });
    let stdout = match finished.recv_timeout(deadline) {
        Ok(text) => text,
        Err(_) => {
            let group = format!("-{}", child.id());
            let _ = Command::new("kill").args(["-KILL", "--", &group]).status();
            let _ = child.kill();
            let _ = child.wait();
            let stderr = stderr_reader.join().unwrap_or_default();
            panic!("chromium did not finish within {deadline:?}; args {args:?}; stderr tail:\n{}", tail(&stderr, 3000));
        }
    };
    let status = child.wait().expect("wait for chromium");
    let stderr = stderr_reader.join().unwrap_or_default();
    ChromiumOutput { status, stdout, stderr }
}

pub fn tail(text: &str, chars: usize) -> &str {
    let start = text.len().saturating_sub(chars);
    let start = (start..text.len()).find(|&i| text.is_char_boundary(i)).unwrap_or(text.len());
    &text[start..]
}

/// `file://` URL of `path` with a fragment.
pub fn file_url(path: &Path, fragment: &str) -> String {
    let path = path.canonicalize().expect("absolute page path");
    format!("file://{}#{fragment}", path.display())
}

/// Opens `page` with `#selftest` and returns the JSON its self-test wrote.
pub fn run_selftest(work: &Path, page: &Path, virtual_ms: u32, deadline: Duration) -> serde_json::Value {
    let out = run_chromium(
        work,
        &[format!("--virtual-time-budget={virtual_ms}"), "--dump-dom".into(), file_url(page, "selftest")],
        deadline,
    );
    assert!(out.status.success(), "chromium failed: {}; stderr tail:\n{}", out.status, tail(&out.stderr, 3000));
    let json = selftest_json(&out.stdout).unwrap_or_else(|| {
        panic!(
            "no <pre id=\"selftest-result\"> in the dumped DOM; stdout tail:\n{}\nstderr tail:\n{}",
            tail(&out.stdout, 2000),
            tail(&out.stderr, 2000)
        )
    });
    serde_json::from_str(&json).unwrap_or_else(|e| panic!("self-test JSON: {e}: {json}"))
}

/// The text of `<pre id="selftest-result">` in a serialised DOM, unescaped.
pub fn selftest_json(dom: &str) -> Option<String> {
    let at = dom.find("id=\"selftest-result\"")?;
    let open_end = at + dom[at..].find('>')? + 1;
    let close = open_end + dom[open_end..].find("</pre>")?;
    let text = &dom[open_end..close];
    Some(
        text.replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&quot;", "\"")
            .replace("&#39;", "'")
            .replace("&nbsp;", "\u{a0}")
            .replace("&amp;", "&"),
    )
}

/// Copies `file` into `$RUN_PLAYER_ARTIFACTS/` when that variable is set (to look at the
/// page or the screenshot after a run).
pub fn keep_artifact(file: &Path) {
    if let Some(dir) = std::env::var_os("RUN_PLAYER_ARTIFACTS") {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).expect("artifact dir");
        let name = file.file_name().expect("file name");
        std::fs::copy(file, dir.join(name)).expect("copy artifact");
    }
}

// ----- synthetic runs ----------------------------------------------------------------------

/// The small scenario's region: 2 m by 1 m, so that the aspect ratio and the y axis matter.
pub const SMALL_REGION_M: [f64; 4] = [0.0, 0.0, 2.0, 1.0];
/// Half the side of each robot's square cell, metres.
pub const SMALL_CELL_HALF_M: f64 = 0.12;
/// The small scenario's light, far from robot 0.
pub const SMALL_LIGHT_M: [f64; 2] = [1.8, 0.85];

/// Robot `id` of the small scenario at `t_s`: robots 0 to 3 move diagonally at 0.05 m/s
/// from (0.3 + 0.35 id, 0.2); robot 4 moves down from (0.2, 0.85) at 0.02 m/s.
pub fn small_path_m(id: u32, t_s: f64) -> [f64; 2] {
    match id {
        4 => [0.2, 0.85 - 0.02 * t_s],
        i => [0.3 + 0.35 * f64::from(i) + 0.05 * t_s, 0.2 + 0.05 * t_s],
    }
}

/// Who is alive in frame `k` of the small scenario: robots 0 to 3 from the start, robot 4
/// joins at frame 6, robot 2 dies after frame 12.
pub fn small_alive(k: usize) -> Vec<u32> {
    let mut ids = vec![0, 1];
    if k <= 12 {
        ids.push(2);
    }
    ids.push(3);
    if k >= 6 {
        ids.push(4);
    }
    ids
}

/// The small scenario's frames at `times_s`: square cells (CCW from the lower-right corner)
/// around each robot, the target 0.05 m ahead, the estimate from frame 4 on.
pub fn small_run(label: &str, times_s: &[f64], metric_offset: f64) -> PlayerRun {
    let h = SMALL_CELL_HALF_M;
    let frames = times_s
        .iter()
        .enumerate()
        .map(|(k, &t_s)| Frame {
            t_s,
            robots: small_alive(k)
                .into_iter()
                .map(|id| {
                    let [x, y] = small_path_m(id, t_s);
                    RobotFrame {
                        id,
                        position_m: [x, y],
                        target_m: [x + 0.05, y + 0.05],
                        cell_m: vec![[x + h, y - h], [x + h, y + h], [x - h, y + h], [x - h, y - h]],
                    }
                })
                .collect(),
            light_m: SMALL_LIGHT_M,
            estimate_m: (k >= 4).then_some([1.75, 0.8]),
        })
        .collect();
    let metric = |name: &str, unit: &str, scale, f: &dyn Fn(f64) -> f64| Series {
        name: name.into(),
        unit: unit.into(),
        points: times_s.iter().map(|&t| [t, f(t)]).collect(),
        scale,
    };
    PlayerRun {
        label: label.into(),
        region_m: SMALL_REGION_M,
        sensors_m: vec![[0.5, 0.5], [1.0, 0.5], [1.5, 0.5], [1.0, 0.9]],
        frames,
        metrics: vec![
            metric("coverage cost H", "", Scale::Log, &|t| 0.5 * (-0.4 * t).exp() + 1e-4 * (1.0 + metric_offset)),
            metric("largest centroid residual", "m", Scale::Linear, &|t| {
                0.07 * (-0.3 * t).exp() + 0.002 * metric_offset
            }),
            metric("tracking error", "m", Scale::Linear, &|t| {
                if t < 2.0 { f64::NAN } else { 1.0 / (1.0 + t) + 0.01 * metric_offset }
            }),
        ],
    }
}

/// Sync: a frame every 0.5 s from 0 to 10 s.
pub fn small_sync_times_s() -> Vec<f64> {
    (0..=20).map(|k| 0.5 * f64::from(k)).collect()
}

/// Async: irregular frames, 0.1 s and then every 0.37 s up to 10 s.
pub fn small_async_times_s() -> Vec<f64> {
    (0..).map(|k| 0.1 + 0.37 * f64::from(k)).take_while(|&t| t <= 10.0).collect()
}

/// The large scenario: `columns * rows` robots settling from scattered starts onto a grid
/// in the unit square, hexagonal cells around the grid points, `frames` frames 0.2 s apart.
pub fn grid_run(label: &str, columns: u32, rows: u32, frames: usize) -> PlayerRun {
    let dx = 1.0 / f64::from(columns);
    let dy = 1.0 / f64::from(rows);
    let frames = (0..frames)
        .map(|k| {
            let t_s = 0.2 * k as f64;
            let robots = (0..columns * rows)
                .map(|id| {
                    let g = grid_point_m(id, columns, rows);
                    let p = grid_path_m(id, columns, rows, t_s);
                    let cell = (0..6)
                        .map(|i| {
                            let a = std::f64::consts::PI / 3.0 * f64::from(i);
                            [g[0] + 0.5 * dx * a.cos(), g[1] + 0.5 * dy * a.sin()]
                        })
                        .collect();
                    RobotFrame { id, position_m: p, target_m: g, cell_m: cell }
                })
                .collect();
            Frame { t_s, robots, light_m: [0.7, 0.6], estimate_m: Some([0.69, 0.61]) }
        })
        .collect::<Vec<_>>();
    let times: Vec<f64> = frames.iter().map(|f| f.t_s).collect();
    PlayerRun {
        label: label.into(),
        region_m: [0.0, 0.0, 1.0, 1.0],
        sensors_m: (0..9).map(|i| [0.25 * f64::from(i % 3 + 1), 0.25 * f64::from(i / 3 + 1)]).collect(),
        metrics: vec![
            Series {
                name: "coverage cost H".into(),
                unit: String::new(),
                points: times.iter().map(|&t| [t, 1e-2 * (-t).exp() + 1e-6]).collect(),
                scale: Scale::Log,
            },
            Series {
                name: "largest centroid residual".into(),
                unit: "m".into(),
                points: times.iter().map(|&t| [t, 0.5 * dx * (-t / 2.0).exp()]).collect(),
                scale: Scale::Linear,
            },
        ],
        frames,
    }
}

/// Grid point of robot `id`, metres: column `id % columns`, row `id / columns`.
pub fn grid_point_m(id: u32, columns: u32, rows: u32) -> [f64; 2] {
    let dx = 1.0 / f64::from(columns);
    let dy = 1.0 / f64::from(rows);
    [dx * (f64::from(id % columns) + 0.5), dy * (f64::from(id / columns) + 0.5)]
}

/// Robot `id` of the large scenario at `t_s`: from its grid point plus a scattered start
/// offset (up to 0.3 of a spacing, so discs never overlap), the offset decaying as exp(-t / 2 s).
pub fn grid_path_m(id: u32, columns: u32, rows: u32, t_s: f64) -> [f64; 2] {
    let g = grid_point_m(id, columns, rows);
    let dx = 1.0 / f64::from(columns);
    let dy = 1.0 / f64::from(rows);
    // A fixed scramble of the id into two numbers in [-1, 1).
    let h = u64::from(id).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let u = ((h >> 11) & 0xFFFF) as f64 / 32768.0 - 1.0;
    let v = ((h >> 31) & 0xFFFF) as f64 / 32768.0 - 1.0;
    let decay = (-t_s / 2.0).exp();
    [g[0] + 0.3 * dx * u * decay, g[1] + 0.3 * dy * v * decay]
}

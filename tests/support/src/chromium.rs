//! Headless Chromium for the browser tests (Debian's `chromium`, `.ci/run` installs it):
//! one browser at a time across test processes, killed with its helpers at a deadline;
//! a page's `#selftest` report; screenshots kept on request.

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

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
    /// Its exit status.
    pub status: ExitStatus,
    /// What it printed (the DOM with `--dump-dom`).
    pub stdout: String,
    /// Its log.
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

/// The last `chars` bytes of `text` (at a character boundary).
#[must_use]
pub fn tail(text: &str, chars: usize) -> &str {
    let start = text.len().saturating_sub(chars);
    let start = (start..text.len()).find(|&i| text.is_char_boundary(i)).unwrap_or(text.len());
    &text[start..]
}

/// `file://` URL of `path` with a fragment.
#[must_use]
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
#[must_use]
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

//! What the process tests share (a dev-dependency only): names no other test uses,
//! children killed and reaped when a test fails, the workspace's binaries, signals, waits
//! on conditions with deadlines, and the Python the third-party-client tests need.
//!
//! # Layout
//! - [`unique`]: a name for a test's swarm, prefix or file.
//! - [`Proc`]: a child process that cannot outlive its test.
//! - [`bin`]: a workspace binary next to the test executable.
//! - [`signal`]: `kill -NAME`.
//! - [`wait_until`]: a condition with a deadline.
//! - [`python`]: `python3` with the packages a test needs, or a failure saying what to install.
//! - [`chromium`]: headless Chromium for the browser tests.

// Deadlines read the clock; every wait is on a condition.
#![allow(clippy::disallowed_methods)]

pub mod chromium;

use std::io::Read;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// A name no other test of this run uses: `tag`, the process id and a counter.
#[must_use]
pub fn unique(tag: &str) -> String {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    format!("{tag}{}x{}", std::process::id(), NEXT.fetch_add(1, Ordering::Relaxed))
}

/// A workspace binary next to this test's executable (`target/<profile>`).
///
/// # Panics
/// When it is not built, saying how to build it.
#[must_use]
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let dir = exe.parent().and_then(Path::parent).expect("target dir").to_path_buf();
    let p = dir.join(name);
    assert!(p.is_file(), "{name} not found in {}: run `cargo build --workspace`", dir.display());
    p
}

/// A child process that is killed (SIGKILL) and reaped if the test ends before it exits.
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Proc {
    /// Spawns `cmd`.
    ///
    /// # Panics
    /// When it cannot be spawned.
    #[must_use]
    pub fn spawn(cmd: &mut Command) -> Self {
        Proc(cmd.spawn().unwrap_or_else(|e| panic!("spawning {cmd:?}: {e}")))
    }

    /// Its process id.
    #[must_use]
    pub fn id(&self) -> u32 {
        self.0.id()
    }

    /// Whether it has exited (reaped), without waiting.
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.0.try_wait().expect("try_wait")
    }

    /// Waits for its exit, failing past `deadline`.
    pub fn wait_exit(&mut self, deadline: Instant) -> std::process::ExitStatus {
        loop {
            if let Some(s) = self.exited() {
                return s;
            }
            assert!(Instant::now() < deadline, "a process is still running past its deadline");
            // A condition wait on the child's exit: the poll interval is not synchronisation.
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Everything it wrote on stdout (piped), once it has exited.
    pub fn stdout(&mut self) -> String {
        let mut text = String::new();
        if let Some(mut out) = self.0.stdout.take() {
            out.read_to_string(&mut text).expect("stdout");
        }
        text
    }

    /// Waits for its exit (failing past `deadline`) and reads stdout's last JSON line as
    /// a `T` ([`last_json_as`]): the report a workspace binary prints when it ends.
    ///
    /// # Errors
    /// When stdout has no JSON line, or the line is not a `T`; the error shows what was
    /// printed.
    pub fn report_as<T: serde::de::DeserializeOwned>(&mut self, deadline: Instant) -> Result<T, String> {
        self.wait_exit(deadline);
        last_json_as(&self.stdout())
    }
}

/// The last line of `text` that is a JSON object, if any.
fn last_json_object_line(text: &str) -> Option<&str> {
    text.lines().rev().find(|l| l.trim_start().starts_with('{'))
}

/// The last line of `text` that is a JSON object, read with serde as a `T`: what a
/// workspace binary prints last (an agent's `agent_report::ProcessReport`, a launcher's
/// `harness::deploy::supervise::LaunchReport`).
///
/// # Errors
/// When `text` has no such line (the error holds `text`), or the line is not a `T` (the
/// error holds serde's message and the line).
pub fn last_json_as<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    let line = last_json_object_line(text).ok_or_else(|| format!("no JSON line in {text:?}"))?;
    serde_json::from_str(line).map_err(|e| format!("{e}: {line}"))
}

/// The last line of `text` that is a JSON object, untyped (null if none): for JSON no
/// type of this workspace describes (a Python script's report). Read the workspace's own
/// reports with [`last_json_as`].
#[must_use]
pub fn last_json_line(text: &str) -> serde_json::Value {
    let line = last_json_object_line(text).unwrap_or("null");
    serde_json::from_str(line).unwrap_or(serde_json::Value::Null)
}

/// Sends the signal `name` (`TERM`, `INT`, `STOP`, `CONT`, ...) to process `pid`.
///
/// # Panics
/// When `kill` fails.
pub fn signal(pid: u32, name: &str) {
    let status = Command::new("kill").args([&format!("-{name}"), &pid.to_string()]).status().expect("kill");
    assert!(status.success(), "kill -{name} {pid}");
}

/// Calls `done` until it holds, failing with `what` past `deadline`; `done` should block
/// on what it waits for (a receive with a timeout), not spin.
pub fn wait_until(deadline: Instant, what: &str, mut done: impl FnMut() -> bool) {
    while !done() {
        assert!(Instant::now() < deadline, "{what}: not within the deadline");
    }
}

/// Waits up to 30 s until `addr` accepts TCP connections (zenoh clients give up at once
/// when their router is not listening yet); on failure shows `log`.
pub fn wait_for_listener(addr: SocketAddr, log: &Path) {
    let end = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
        let log = std::fs::read_to_string(log).unwrap_or_default();
        assert!(Instant::now() < end, "nothing listens at {addr}:\n{log}");
    }
}

/// `python3`, checked to import every one of `modules`.
///
/// # Panics
/// When python3 or a module is missing: CI installs them (`.ci/run`); the message says
/// what to install.
#[must_use]
pub fn python(modules: &[&str], pip: &str) -> PathBuf {
    let python = PathBuf::from("python3");
    let check = format!("import {}", modules.join(", "));
    let out = Command::new(&python).args(["-c", &check]).output();
    match out {
        Ok(o) if o.status.success() => python,
        Ok(o) => panic!(
            "python3 cannot import {modules:?}: {}\ninstall them with: python3 -m pip install {pip}",
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => panic!("python3 is needed ({e}); install it, then: python3 -m pip install {pip}"),
    }
}

//! What the process tests of this crate share: the workspace binaries, children that die
//! with a failing test, and waiting for a router to listen.
// Deadlines read the clock; the waits are on conditions (a child's exit, a port).
#![allow(clippy::disallowed_methods, dead_code)]

pub mod netns;

use std::io::Read;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

/// A workspace binary next to this test's executable (`target/debug`).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let dir = exe.parent().and_then(Path::parent).expect("target dir").to_path_buf();
    let p = dir.join(name);
    assert!(p.is_file(), "{name} not found in {}: run `cargo build --workspace`", dir.display());
    p
}

/// A child that is killed if the test ends before it exits.
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Proc {
    /// Waits for the exit (failing past `deadline`) and returns stdout's last JSON line
    /// (null if there is none).
    pub fn report(&mut self, deadline: Instant) -> serde_json::Value {
        while self.0.try_wait().expect("try_wait").is_none() {
            assert!(Instant::now() < deadline, "a process is still running past its deadline");
            // Condition wait on the child's exit: the poll interval is not synchronisation.
            std::thread::sleep(Duration::from_millis(50));
        }
        let mut text = String::new();
        self.0.stdout.take().expect("stdout").read_to_string(&mut text).expect("stdout");
        let line = text.lines().rev().find(|l| l.starts_with('{')).unwrap_or("null").to_owned();
        serde_json::from_str(&line).unwrap_or(serde_json::Value::Null)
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

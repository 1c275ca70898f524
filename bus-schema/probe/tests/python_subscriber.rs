//! `python/subscribe_poses.py` (PyPI `eclipse-zenoh` 1.10.x) decodes the poses a
//! `bus-probe publish` process sends through a `bus-probe router` process.
//!
//! Skipped, with a message on stderr, only when `python3` or its `zenoh` module is
//! missing (`pip install "eclipse-zenoh==1.10.*"`).

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Command, Stdio};

use test_support::{Proc, unique};

const PROBE: &str = env!("CARGO_BIN_EXE_bus-probe");

fn python_zenoh_available() -> bool {
    Command::new("python3")
        .args(["-c", "import zenoh"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn script() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../python/subscribe_poses.py")
}

fn read_ready(child: &mut Proc) -> BufReader<std::process::ChildStdout> {
    let mut out = BufReader::new(child.0.stdout.take().expect("stdout"));
    let mut line = String::new();
    out.read_line(&mut line).expect("read");
    assert_eq!(line.trim(), "ready");
    out
}

#[test]
fn python_decoder_accepts_the_golden_pose() {
    let status = Command::new("python3").arg(script()).arg("--self-test").status();
    match status {
        Ok(s) => assert!(s.success(), "python self-test failed"),
        Err(e) => eprintln!("SKIPPED: python3 not runnable ({e})"),
    }
}

#[test]
fn python_subscriber_prints_poses_from_a_rust_publisher() {
    if !python_zenoh_available() {
        eprintln!("SKIPPED: python3 with the `zenoh` module (pip install \"eclipse-zenoh==1.10.*\") is not available");
        return;
    }
    let port = bus_transport::zenoh::free_loopback_port().expect("port");
    let ep = format!("tcp/127.0.0.1:{port}");
    let swarm = unique("py");
    let mut router = Proc(
        Command::new(PROBE)
            .args(["--transport", "zenoh", "--listen", &ep, "router"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("router"),
    );
    let _r = read_ready(&mut router);
    let mut py = Proc(
        Command::new("python3")
            .arg(script())
            .args(["--connect", &ep, "--swarm", &swarm, "--count", "5", "--timeout", "20"])
            .stdout(Stdio::piped())
            .spawn()
            .expect("python"),
    );
    let mut out = read_ready(&mut py);
    let status = Command::new(PROBE)
        .args(["--transport", "zenoh", "--zenoh-mode", "client", "--connect", &ep, "--swarm", &swarm])
        .args(["publish", "--robot-id", "3", "--count", "5", "--rate-hz", "100"])
        .stdout(Stdio::null())
        .status()
        .expect("publisher");
    assert!(status.success());
    let mut text = String::new();
    out.read_to_string(&mut text).expect("read python");
    assert!(py.0.wait().expect("wait").success(), "python failed:\n{text}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 5, "{text}");
    // Pose k of `bus-probe publish` sits at x = 0.25 + 0.001 k, y = 0.75, v = (0.1, 0).
    assert!(
        lines[0].starts_with("pose robot_id=3 seq=1 x=0.251000 y=0.750000 vx=0.100000 vy=0.000000 t_ns="),
        "{}",
        lines[0]
    );
    assert!(lines[4].starts_with("pose robot_id=3 seq=5 x=0.255000"), "{}", lines[4]);
    drop(router.0.stdin.take());
}

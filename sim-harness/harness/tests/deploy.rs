//! The swarm file: the shipped example is valid and gives each host the right members and
//! command lines; a file with a mistake is refused as a whole, naming the entry. The
//! supervisor: restarts, giving up, finishing, and the stop.
// Deadlines read the clock (the stop thread waits on the status file, with a deadline).
#![allow(clippy::disallowed_methods)]

use std::path::{Path, PathBuf};

use harness::deploy::{DeployError, LaunchPaths, MemberKind, SwarmFile, certs};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/paper-swarm.toml")
}

fn example_text() -> String {
    std::fs::read_to_string(example()).expect("deploy/paper-swarm.toml")
}

/// The example with `edit` applied to its text, validated.
fn refused(edit: impl Fn(String) -> String) -> String {
    let text = edit(example_text());
    let file: Result<SwarmFile, _> = toml::from_str(&text);
    match file {
        Err(e) => format!("parse: {e}"),
        Ok(f) => match f.validate(Path::new("/tmp")) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(DeployError::Entry { entry, reason }) => format!("{entry}: {reason}"),
            Err(e) => e.to_string(),
        },
    }
}

#[test]
fn the_shipped_swarm_file_gives_each_host_its_members_and_commands() {
    let file = SwarmFile::load(&example()).expect("parses");
    let deployment = file.validate(Path::new("/etc/cvt")).expect("valid");
    let names = |host: &str| -> Vec<String> {
        deployment.members_on(host).expect("a host").iter().map(|m| m.name.clone()).collect()
    };
    assert_eq!(names("a"), ["router", "observer", "sensor-0", "sensor-1", "sensor-2", "robot-0"]);
    assert_eq!(names("b"), ["sensor-3", "sensor-4", "sensor-5", "robot-1", "robot-2"]);
    assert_eq!(names("c"), ["sensor-6", "sensor-7", "sensor-8", "robot-3"]);
    assert!(deployment.members_on("d").is_err());
    assert_eq!(deployment.router_names(), ["10.0.0.2"]);
    assert_eq!(deployment.certificates, Path::new("/etc/cvt/certs"));

    let paths = LaunchPaths { bin_dir: "/opt/cvt/bin".into(), state_dir: "/var/lib/cvt".into() };
    let on_a = deployment.members_on("a").expect("a");
    let line = |kind: MemberKind| {
        let m = on_a.iter().find(|m| m.kind == kind).expect("member");
        deployment.command(m, &paths).shell_line()
    };
    assert_eq!(
        line(MemberKind::Robot(0)),
        "/opt/cvt/bin/agent --config /var/lib/cvt/robot-0.toml --transport zenoh --zenoh-mode client \
         --connect quic/10.0.0.2:7448 --zenoh-config /var/lib/cvt/robot-0.json5"
    );
    assert_eq!(
        line(MemberKind::Router),
        "/opt/cvt/bin/sim-harness router --listen quic/0.0.0.0:7448 --swarm paper --sensors 9 --retarget-period-s 0.2 \
         --zenoh-config /var/lib/cvt/router.json5"
    );
    assert!(line(MemberKind::Observer).contains("observe paper --mode sync"), "{}", line(MemberKind::Observer));
    assert!(line(MemberKind::Observer).contains("--publish-light"));
    assert!(line(MemberKind::Sensor(1)).contains("--config /var/lib/cvt/sensor-1.toml"));

    // The agents' configs are the [agent] table with each robot's id, start and the swarm's facts.
    let (entry, raw) = &deployment.agents[3];
    assert_eq!((entry.id, raw.id, raw.start), (3, Some(3), Some([0.75, 0.75])));
    assert_eq!((raw.swarm.as_str(), raw.max_robots, raw.max_sensors, raw.swarm_size), ("paper", Some(4), 9, 15));
    assert_eq!(raw.sync.start_quorum, 4);
}

#[test]
fn the_member_files_are_written_and_certificates_checked_by_name() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = example_text();
    std::fs::write(tmp.path().join("swarm.toml"), &text).expect("copy");
    let deployment =
        SwarmFile::load(&tmp.path().join("swarm.toml")).expect("parses").validate(tmp.path()).expect("valid");
    // No certificates yet: the launcher refuses to start.
    let e = certs::check_host(&deployment, "c").expect_err("no certificates");
    assert!(e.to_string().contains("sensor-6") && e.to_string().contains("sim-harness certs"), "{e}");
    certs::make(&deployment).expect("certificates");
    let acl = std::fs::read_to_string(tmp.path().join("certs/acl.json5")).expect("acl.json5");
    assert!(acl.contains("cvt/paper/robot/3") && acl.contains("\"robot-3\""), "{acl}");
    certs::check_host(&deployment, "a").expect("every member of a has its certificate");
    // A certificate made out to another member is refused.
    let dir = tmp.path().join("certs");
    std::fs::copy(dir.join("robot-2.pem"), dir.join("robot-3.pem")).expect("swap");
    let e = certs::check_host(&deployment, "c").expect_err("robot-3 holds robot-2's certificate");
    assert!(e.to_string().contains("made out to \"robot-2\", not \"robot-3\""), "{e}");

    let state = tmp.path().join("state");
    deployment.write_member_files("a", &state).expect("member files");
    let robot = std::fs::read_to_string(state.join("robot-0.toml")).expect("robot-0.toml");
    let params = robot::config::AgentParams::from_toml_str(&robot).expect("the agent's config is valid");
    assert_eq!((params.core.id, params.swarm.as_str()), (0, "paper"));
    let router = std::fs::read_to_string(state.join("router.json5")).expect("router.json5");
    assert!(router.contains("access_control") && router.contains("robot-3"), "{router}");
    let client = std::fs::read_to_string(state.join("sensor-1.json5")).expect("sensor-1.json5");
    assert!(client.contains(&dir.join("sensor-1.pem").display().to_string()), "{client}");
    let sensor = std::fs::read_to_string(state.join("sensor-1.toml")).expect("sensor-1.toml");
    sensor::config::SensorConfig::from_str(&sensor).expect("the sensor's config parses").validate().expect("valid");
}

#[test]
fn a_file_with_a_mistake_is_refused_naming_the_entry() {
    let cases: [(&str, &str, &str); 12] = [
        (
            "id = 3\nstart = [0.75, 0.75]",
            "id = 2\nstart = [0.75, 0.75]",
            "robots[3] (robot-2): robot id 2 is used twice",
        ),
        (
            "host = \"c\"\n\n# The sensors",
            "host = \"d\"\n\n# The sensors",
            "robots[3] (robot-3): host \"d\" is not in hosts",
        ),
        ("id = 8\nposition", "id = 9\nposition", "sensors[8] (sensor-9): id 9 is beyond the agents' max-sensors = 9"),
        ("id = 4\nposition = [0.5, 0.5]\n", "id = 4\n", "sensors[4] (sensor-4): needs a position"),
        ("id = 5\nposition", "id = 4\nposition", "sensors[5] (sensor-4): sensor id 4 is used twice"),
        (
            "sync = { start-quorum = 4 }",
            "max-robots = 3\nsync = { start-quorum = 3 }",
            "robots[3] (robot-3): max-robots",
        ),
        ("pacing = \"real-time\"", "pacing = \"as-fast-as-possible\"", "robots[0] (robot-0): pacing"),
        ("[agent]\n", "[agent]\nid = 7\n", "robots[0] (robot-0): [agent] sets id"),
        ("[router]\nhost = \"a\"", "[router]\nhost = \"z\"", "router.host: host \"z\" is not in hosts"),
        (
            "listen = [\"quic/0.0.0.0:7448\"]",
            "listen = [\"tcp/0.0.0.0:7447\"]",
            "router.listen: \"tcp/0.0.0.0:7447\": security = \"tls\" needs",
        ),
        ("[agent]\n", "[agent]\nros2 = { namespace = \"/one\" }\n", "robots[0] (robot-0): [agent.ros2] sets namespace"),
        (
            "[agent]\n",
            "[agent]\nbody = { kind = \"ros2\", pose-topic = \"/odom\" }\n",
            "robots[0] (robot-0): [agent.body] pose-topic is absolute",
        ),
    ];
    for (from, to, want) in cases {
        let got = refused(|t| {
            assert!(t.contains(from), "the example has no {from:?}");
            // The last occurrence: the later entry of a pair is the one named.
            let at = t.rfind(from).expect("found");
            format!("{}{}{}", &t[..at], to, &t[at + from.len()..])
        });
        assert!(got.starts_with(want), "{from:?} -> {to:?}: got {got:?}, want {want:?}");
    }
    // Unknown keys are refused by the parser, naming the key.
    let got = refused(|t| t.replace("[restart]\n", "[restart]\nretries = 3\n"));
    assert!(got.contains("retries"), "{got}");
    let got = refused(|t| t.replace("[[sensors]]\nid = 0\n", "[[sensors]]\nid = 0\nrate = 4\n"));
    assert!(got.contains("sensors[0] (sensor-0)") && got.contains("rate"), "{got}");
}

fn shell(name: &str, script: &str) -> harness::deploy::MemberCommand {
    harness::deploy::MemberCommand {
        member: harness::deploy::Member { kind: MemberKind::Robot(0), name: name.into(), host: "a".into() },
        program: "/bin/sh".into(),
        args: vec!["-c".into(), script.into()],
    }
}

/// A member that keeps failing is restarted with backoff, then given up on; one that
/// exits 0 has finished and is not restarted; the launch then ends, and is not clean.
#[test]
fn a_member_that_keeps_failing_is_given_up_on_and_one_that_finishes_is_left_alone() {
    use harness::deploy::RestartPolicy;
    use harness::deploy::supervise::{MemberState, supervise};
    let tmp = tempfile::tempdir().expect("tempdir");
    let policy = RestartPolicy { max_restarts: 2, window_s: 60.0, backoff_initial_s: 0.05, backoff_max_s: 0.2 };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut lines = Vec::new();
    let report = supervise(
        "a",
        vec![shell("robot-0", "echo failing; exit 3"), shell("robot-1", "exit 0")],
        policy,
        tmp.path(),
        &stop,
        |l| lines.push(l.to_owned()),
    )
    .expect("supervise");
    assert!(!report.clean, "{report:?}");
    let failing = &report.members[0];
    assert_eq!((&failing.state, failing.restarts), (&MemberState::GivenUp, 2), "{report:?}");
    assert_eq!(failing.last_exit.as_deref(), Some("exit status: 3"));
    assert_eq!((&report.members[1].state, report.members[1].restarts), (&MemberState::Finished, 0));
    let log = std::fs::read_to_string(tmp.path().join("robot-0.log")).expect("log");
    assert_eq!((log.matches("--- start").count(), log.lines().filter(|l| *l == "failing").count()), (3, 3), "{log}");
    assert!(lines.iter().any(|l| l == "[a] robot-0: given up, restarts 2, last exit status: 3"), "{lines:?}");
    let status: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("status.json")).expect("status")).expect("json");
    assert_eq!(status["members"][0]["state"], "given-up", "{status}");
}

/// At the stop every running member gets SIGTERM, and one that then exits 0 has left
/// cleanly.
#[test]
fn at_the_stop_members_get_sigterm_and_those_exiting_zero_have_left() {
    use harness::deploy::RestartPolicy;
    use harness::deploy::supervise::{MemberState, supervise};
    let tmp = tempfile::tempdir().expect("tempdir");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let status = tmp.path().join("status.json");
    let raise = {
        let (stop, status) = (std::sync::Arc::clone(&stop), status.clone());
        std::thread::spawn(move || {
            // Raise the stop once both members run (a condition on the status file).
            let end = std::time::Instant::now() + std::time::Duration::from_secs(30);
            while std::time::Instant::now() < end {
                let text = std::fs::read_to_string(&status).unwrap_or_default();
                if text.matches("\"running\"").count() == 2 {
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        })
    };
    let polite = "trap 'echo leaving; exit 0' TERM; echo up; while :; do sleep 0.05; done";
    let report = supervise(
        "a",
        vec![shell("robot-0", polite), shell("robot-1", polite)],
        RestartPolicy::default(),
        tmp.path(),
        &stop,
        |_| {},
    )
    .expect("supervise");
    raise.join().expect("the stop thread");
    assert!(report.clean, "{report:?}");
    assert!(report.members.iter().all(|m| m.state == MemberState::Left && m.restarts == 0), "{report:?}");
    let log = std::fs::read_to_string(tmp.path().join("robot-1.log")).expect("log");
    assert!(log.contains("up") && log.contains("leaving"), "{log}");
}

//! Several hosts on one machine: network namespaces joined by a bridge, the swarm talking
//! only through Zenoh over those links.
//!
//! The test builds, and removes when it ends (also on failure), four namespaces:
//! - `…r`: the "router host", with the bridge; `sim-harness observe` runs there as the
//!   swarm's zenoh router, plays the light and writes the records;
//! - `…a`: robots 0 and 1 and sensors 0-4; `…b`: robot 2 and sensors 5-8; `…c`: robot 3.
//!
//! Every agent and sensor-node is a zenoh client of the router at `10.N.S.1:7447`. The
//! test process itself joins the bridge from the root namespace (a fifth host) to watch
//! the poses. Midway it cuts host c's link (`ip link set … down`): the other robots
//! forget robot 3 and carry on; then it restores the link, and robot 3 comes back.
//!
//! Needs root (CAP_NET_ADMIN) and `ip`; without them the test says so and returns.
// Deadlines read the clock (waits are on conditions, never sleeps).
#![allow(clippy::disallowed_methods)]

mod common;

use std::time::{Duration, Instant};

use agent_report::ProcessReport;
use bus_schema::topic::SwarmName;
use common::netns::{Hosts, Watch, can_make_namespaces};
use harness::observe::ObserveFacts;
use robot::node::{NodeReport, StopReason};
use test_support::unique;

#[test]
fn an_async_swarm_on_three_hosts_survives_a_cut_link_and_the_robot_rejoins() {
    swarm_on_three_hosts_survives_a_cut_link("async", 77);
}

#[test]
fn a_sync_swarm_on_three_hosts_resumes_after_the_timeout_and_the_robot_rejoins() {
    swarm_on_three_hosts_survives_a_cut_link("sync", 78);
}

/// The scenario of the module docs, with the agents in `mode` (`sync`: real-time rounds of
/// 0.2 s, a 1 s peer timeout; `async`: forgetting poses older than 1 s).
fn swarm_on_three_hosts_survives_a_cut_link(mode: &str, net: u8) {
    if !can_make_namespaces() {
        eprintln!("skipped: creating network namespaces needs root (CAP_NET_ADMIN) and iproute2");
        return;
    }
    let hosts = Hosts::new(net);
    let logs = tempfile::tempdir().expect("tempdir");
    let out = logs.path().join("observe");
    let swarm_text = unique("hosts");
    let swarm = SwarmName::new(&swarm_text).expect("swarm");
    let router = hosts.router();
    let duration_s = 40.0;
    let client = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["--transport", "zenoh", "--zenoh-mode", "client", "--connect", &router]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(["--swarm".to_owned(), swarm_text.clone()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    // The router host: the observer is the zenoh router and plays the light.
    let observer_args: Vec<String> = [
        "observe",
        "paper",
        "--mode",
        mode,
        "--publish-light",
        "--duration-s",
        &(duration_s + 15.0).to_string(),
        "--out",
        out.to_str().expect("utf-8 path"),
        "--transport",
        "zenoh",
        "--zenoh-mode",
        "router",
        "--listen",
        &router,
        "--swarm",
        &swarm_text,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut observer = hosts.spawn("r", &common::bin("sim-harness"), &observer_args, &logs.path().join("observer.log"));
    let router_addr = format!("{}.1:7447", hosts.subnet).parse().expect("address");
    common::wait_for_listener(router_addr, &logs.path().join("observer.log"));
    let mut watch = Watch::new(&router, &swarm, None);
    // Sensors 0-4 on host a, 5-8 on host b, on the paper's 3 x 3 grid.
    let mut sensors = Vec::new();
    for k in 0..9_u32 {
        let (i, j) = (k % 3, k / 3);
        let (x, y) = ((f64::from(i) + 0.5) / 3.0, (f64::from(j) + 0.5) / 3.0);
        let args = client(&[
            "--id",
            &k.to_string(),
            "--position",
            &x.to_string(),
            &y.to_string(),
            "--rate-hz",
            "20",
            "--source",
            "simulated",
            "--duration-s",
            &(duration_s + 10.0).to_string(),
        ]);
        let host = if k < 5 { "a" } else { "b" };
        sensors.push(hosts.spawn(
            host,
            &common::bin("sensor-node"),
            &args,
            &logs.path().join(format!("sensor-{k}.log")),
        ));
    }
    let starts = ["0.25,0.25", "0.75,0.25", "0.25,0.75", "0.75,0.75"];
    let mut agents = Vec::new();
    for (id, start) in starts.iter().enumerate() {
        let rounds = ((duration_s / 0.2) as u64).to_string();
        let phase = format!("{}", 0.05 * id as f64);
        let by_mode: &[&str] = match mode {
            "async" => &["--max-pose-age-s", "1.0", "--phase-s", &phase, "--duration-s", &duration_s.to_string()],
            _ => &["--pacing", "real-time", "--peer-timeout-s", "1.0", "--start-quorum", "4", "--max-rounds", &rounds],
        };
        let mut args = client(&["--id", &id.to_string(), "--start", start, "--mode", mode]);
        args.extend(["--max-robots", "4", "--max-sensors", "9", "--start-readings", "9"].map(String::from));
        args.extend(by_mode.iter().map(|s| s.to_string()));
        let host = ["a", "a", "b", "c"][id];
        agents.push(hosts.spawn(host, &common::bin("agent"), &args, &logs.path().join(format!("agent-{id}.log"))));
    }
    let all_past = |w: &Watch, n: u64| (0..4).all(|id| w.seq(id) >= n);
    watch.until("all four robots updating", Duration::from_secs(60), |w| all_past(w, 15));

    // Cut host c off: robot 3 falls silent, the others go on without it (sync: once
    // the barrier's peer timeout has dropped it).
    hosts.set_link("c", false);
    let at_cut: Vec<u64> = (0..3).map(|id| watch.seq(id)).collect();
    watch.until("robot 3 silent while 0-2 go on", Duration::from_secs(20), |w| {
        w.silent_for(3) > Duration::from_secs(3) && (0..3).all(|id| w.seq(id) >= at_cut[id as usize] + 15)
    });
    let silent_seq = watch.seq(3);

    // Restore it: robot 3 is heard again.
    hosts.set_link("c", true);
    watch.until("robot 3 back", Duration::from_secs(30), |w| w.seq(3) > silent_seq + 5);

    let deadline = Instant::now() + Duration::from_secs(90);
    let reports: Vec<NodeReport> = (agents.iter_mut().enumerate())
        .map(|(id, a)| a.report_as::<ProcessReport>(deadline).unwrap_or_else(|e| panic!("agent {id}: {e}")).node)
        .collect();
    let stop = if mode == "async" { StopReason::Duration } else { StopReason::MaxRounds };
    for (id, r) in reports.iter().enumerate() {
        assert_eq!(r.stop, Some(stop), "agent {id}: {r:?}");
        if id < 3 {
            let dropped: Vec<u32> = r.dropped.iter().map(|d| d.id).collect();
            assert!(dropped.contains(&3), "agent {id} never forgot the cut-off robot 3: {r:?}");
        }
    }
    let finals: Vec<[f64; 2]> = reports.iter().map(|r| r.final_position).collect();
    eprintln!("final positions {finals:?}");
    assert_cvt_of_four(&finals);
    drop(sensors);
    // The observer ends once every robot has said Leave.
    observer.wait_exit(Instant::now() + Duration::from_secs(60));
    let text = std::fs::read_to_string(out.join("observe.json")).expect("observe.json");
    let facts: ObserveFacts = serde_json::from_str(&text).expect("observe JSON");
    assert_eq!(facts.robots_heard, [0, 1, 2, 3], "{facts:?}");
    assert_eq!(facts.sensors_heard.len(), 9, "{facts:?}");
    for file in ["summary.json", "trace.csv", "index.html", "paths.png"] {
        assert!(out.join(file).is_file(), "the observer wrote {file}");
    }
    drop(hosts);
}

/// The four robots sit at a CVT of the paper's light within 3 cm (async settles in a band).
fn assert_cvt_of_four(positions: &[[f64; 2]]) {
    use robot::geometry::{ConvexPolygon, Point, Site};
    let sites: Vec<Site> =
        positions.iter().enumerate().map(|(id, &[x, y])| Site { id: id as u32, position: Point::new(x, y) }).collect();
    let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).expect("unit square");
    let density = robot::density::Gaussian::new(Point::new(0.0, 0.0), 100.0);
    let residual = robot::density::max_centroid_residual(&sites, &region, &density);
    assert!(residual < 0.03, "a robot is {residual} m from its centroid: {sites:?}");
}

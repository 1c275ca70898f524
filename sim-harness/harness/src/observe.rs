//! Observe-only runs: watch a swarm whose agents and sensor-nodes run elsewhere (other
//! hosts, started by hand or by a deployment tool), and write the same records as a
//! harness run: `summary.json`, the traces, the plots and `index.html`.
//!
//! The observer joins the swarm's bus (typically zenoh: a client of the swarm's router,
//! or the router itself with `--zenoh-mode router --listen ...`), subscribes to every
//! robot and sensor topic of the scenario and sensors, and stops
//! at `duration`, on SIGINT/SIGTERM, or once every robot it heard has said Leave. With
//! `publish_light` it also plays the scenario's light for simulated sensor-nodes (sync:
//! the light advances with the complete rounds, `CompleteRounds`; async: with the wall
//! clock). It starts nothing and publishes no pose.

use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use bus_schema::topic::{SwarmName, TopicKind};
use bus_transport::backend::{BackendConfig, open_transport};
use bus_transport::clock;
use bus_transport::transport::Bus;

use crate::process::observer::{LightPlayer, Observations, SLICE};
use crate::process::reconstruct::{CompleteRounds, reconstruct};
use crate::report::Summary;
use crate::scenario::Scenario;
use crate::sim::{Mode, Simulation};
use robot::node::screen::RoundCeiling;

/// What to watch and for how long.
#[derive(Clone)]
pub struct ObserveOptions {
    /// The swarm's coordination mode (how the records are rebuilt).
    pub mode: Mode,
    /// The swarm's name.
    pub swarm: SwarmName,
    /// The bus to join.
    pub backend: BackendConfig,
    /// Longest observation, seconds of wall time.
    pub duration_s: f64,
    /// Play the scenario's light (for `sensor-node --source simulated`).
    pub publish_light: bool,
}

/// Why an observation ended, and what it saw.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ObserveFacts {
    /// `duration`, `signal` or `every robot left`.
    pub stop: String,
    /// Robots heard (any pose).
    pub robots_heard: Vec<u32>,
    /// Sensors heard.
    pub sensors_heard: Vec<u32>,
    /// Poses and readings observed.
    pub poses_observed: usize,
    /// Readings observed.
    pub readings_observed: usize,
    /// Wall time observed, seconds.
    pub observed_s: f64,
}

/// Watches the swarm, then writes the records into `out`.
///
/// # Errors
/// The transport cannot be opened, or the records cannot be rebuilt or written.
pub fn observe(
    scenario: &Scenario,
    opts: &ObserveOptions,
    out: &Path,
    stop: &AtomicBool,
) -> anyhow::Result<(Summary, ObserveFacts, Simulation)> {
    let transport = open_transport(&opts.backend).context("opening the observer's transport")?;
    let mut bus = Bus::new(opts.swarm.clone(), transport);
    let (n, m) = (scenario.robots.len(), scenario.sensors.len());
    for id in 0..n as u32 {
        bus.subscribe(TopicKind::Robot { robot_id: id })?;
    }
    for id in 0..m as u32 {
        bus.subscribe(TopicKind::Sensor { sensor_id: id })?;
    }
    let mut light = if opts.publish_light {
        bus.advertise(TopicKind::Light)?;
        Some(LightPlayer::start(&mut bus, scenario, opts.mode)?)
    } else {
        None
    };
    let started = clock::Monotonic::start();
    let mut obs = Observations::new(scenario, opts.mode);
    let ceiling = match opts.mode {
        Mode::Sync => RoundCeiling(scenario.sync_rounds() + 1),
        Mode::Async => RoundCeiling(u64::MAX),
    };
    let mut heard = Vec::new();
    let (mut robots, mut sensors) = (BTreeSet::new(), BTreeSet::new());
    let mut rounds = CompleteRounds::new(scenario);
    let stop_reason = loop {
        if stop.load(Ordering::SeqCst) {
            break "signal".to_owned();
        }
        let now = started.now_s();
        if now >= opts.duration_s {
            break "duration".to_owned();
        }
        if let Some(light) = light.as_mut() {
            light.tick(&mut bus, scenario, &rounds, now)?;
        }
        heard.clear();
        bus.receive(SLICE, &mut heard)?;
        let before = obs.poses.len();
        obs.record(&heard, started.now_s(), ceiling);
        rounds.add(&obs.poses[before..]);
        robots.extend(obs.poses[before..].iter().map(|p| p.robot));
        sensors.extend(obs.readings.iter().map(|r| r.sensor));
        if !robots.is_empty() && robots.iter().all(|r| obs.left.contains(r)) {
            break "every robot left".to_owned();
        }
    };
    let observed_s = started.now_s();
    drop(bus);
    let sim = reconstruct(scenario, opts.mode, &obs)?;
    let mut summary = Summary::of(scenario, opts.mode, &sim, observed_s);
    summary.transport = format!("{} (observed)", backend_name(&opts.backend));
    summary.messages_sent = (obs.poses.len() + obs.readings.len()) as u64;
    summary.partial = stop_reason == "signal";
    summary.refusals = obs.refusals();
    let facts = ObserveFacts {
        stop: stop_reason,
        robots_heard: robots.into_iter().collect(),
        sensors_heard: sensors.into_iter().collect(),
        poses_observed: obs.poses.len(),
        readings_observed: obs.readings.len(),
        observed_s,
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::report::write_atomically(&out.join("observe.json"), &serde_json::to_vec_pretty(&facts)?)?;
    crate::report::write_report(out, scenario, &summary, &sim)?;
    Ok((summary, facts, sim))
}

fn backend_name(b: &BackendConfig) -> &'static str {
    match b {
        BackendConfig::Mem(_) => "mem",
        BackendConfig::Ipc(_) => "ipc",
        BackendConfig::Zenoh(_) => "zenoh",
    }
}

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
//! clock). It starts nothing and publishes no pose on the swarm's bus.
//!
//! With `ros2` the observer is also a ROS 2 node (`cvt_observer`, rmw_zenoh's layout, see
//! `docs/ros2.md`) that mirrors what it accepts, live: each robot's pose on
//! `<namespace>/robot_<id>/pose` (`geometry_msgs/msg/PoseStamped`) and each sensor's
//! readings on `<namespace>/sensor_<id>/illuminance` (`sensor_msgs/msg/Illuminance`), in
//! frame `world`, stamped with the observer's wall clock: a swarm whose agents are no ROS
//! 2 nodes is still visible to `ros2 topic echo`.

use std::collections::btree_map::Entry;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use bus_schema::topic::{SwarmName, TopicKind};
use bus_transport::backend::{BackendConfig, open_transport};
use bus_transport::clock;
use bus_transport::ros2::{RosNode, RosNodeConfig, RosPublisher};
use bus_transport::transport::Bus;
use ros2_wire::msgs::geometry_msgs::{Point as RosPoint, Pose, PoseStamped, Quaternion};
use ros2_wire::msgs::sensor_msgs::Illuminance;
use ros2_wire::msgs::std_msgs::Header;
use ros2_wire::rmw_zenoh::QosProfile;

use crate::process::observer::{LightPlayer, Observations, ObservedPose, ObservedReading, SLICE};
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
    /// Mirror the swarm as ROS 2 topics through this node.
    pub ros2: Option<RosNodeConfig>,
}

/// The ROS 2 mirror of what the observer accepts.
struct RosMirror {
    node: RosNode,
    poses: BTreeMap<u32, RosPublisher<PoseStamped>>,
    readings: BTreeMap<u32, RosPublisher<Illuminance>>,
    published: u64,
    failed: u64,
}

impl RosMirror {
    fn pose(&mut self, p: &ObservedPose, wall_ns: u64) -> anyhow::Result<()> {
        let publisher = match self.poses.entry(p.robot) {
            Entry::Occupied(e) => e.into_mut(),
            Entry::Vacant(e) => e.insert(self.node.publisher(&format!("robot_{}/pose", p.robot), &ROS2_QOS)?),
        };
        let pose = Pose {
            position: RosPoint { x: p.position[0], y: p.position[1], z: 0.0 },
            orientation: Quaternion::facing(p.velocity[0], p.velocity[1]),
        };
        publisher.publish(&PoseStamped { header: Header::at(wall_ns, ros2_wire::WORLD_FRAME), pose }, wall_ns)?;
        self.published += 1;
        Ok(())
    }

    fn reading(&mut self, r: &ObservedReading, wall_ns: u64) -> anyhow::Result<()> {
        let publisher = match self.readings.entry(r.sensor) {
            Entry::Occupied(e) => e.into_mut(),
            Entry::Vacant(e) => e.insert(self.node.publisher(&format!("sensor_{}/illuminance", r.sensor), &ROS2_QOS)?),
        };
        let frame = format!("sensor_{}", r.sensor);
        let msg = Illuminance { header: Header::at(wall_ns, &frame), illuminance: r.intensity, variance: 0.0 };
        publisher.publish(&msg, wall_ns)?;
        self.published += 1;
        Ok(())
    }
}

/// The QoS of the mirror's topics: `rclcpp::QoS(10)`.
const ROS2_QOS: QosProfile = QosProfile::SWARM_TOPICS;

/// Why an observation ended, and what it saw.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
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
    /// Samples mirrored as ROS 2 topics (with `ros2`).
    pub ros2_published: u64,
    /// Samples the mirror could not send.
    pub ros2_failed: u64,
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
    let mut mirror = match &opts.ros2 {
        Some(config) => Some(RosMirror {
            node: RosNode::open(config).context("opening the observer's ROS 2 node")?,
            poses: BTreeMap::new(),
            readings: BTreeMap::new(),
            published: 0,
            failed: 0,
        }),
        None => None,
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
        let readings_before = obs.readings.len();
        obs.record(&heard, started.now_s(), ceiling);
        if let Some(mirror) = mirror.as_mut() {
            // The mirror is a view: a sample it cannot send is logged and counted, and
            // the records go on.
            let wall_ns = clock::unix_ns();
            let mut sent: Vec<anyhow::Result<()>> = Vec::new();
            for p in &obs.poses[before..] {
                sent.push(mirror.pose(p, wall_ns));
            }
            for r in &obs.readings[readings_before..] {
                sent.push(mirror.reading(r, wall_ns));
            }
            for e in sent.into_iter().filter_map(Result::err) {
                mirror.failed += 1;
                tracing::warn!(error = %e, "ROS 2 mirror: a sample was not sent");
            }
        }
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
    summary.transport = format!("{} (observed)", opts.backend.kind());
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
        ros2_published: mirror.as_ref().map_or(0, |m| m.published),
        ros2_failed: mirror.as_ref().map_or(0, |m| m.failed),
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::report::write_atomically(&out.join("observe.json"), &serde_json::to_vec_pretty(&facts)?)?;
    crate::report::write_report(out, scenario, &summary, &sim)?;
    Ok((summary, facts, sim))
}

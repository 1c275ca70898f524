//! Multi-process runs: one `agent` process per robot and one `sensor-node` per sensor on
//! a real bus (iceoryx2 or zenoh), the harness playing the light and observing the bus.
//!
//! [`run`] spawns the children, publishes [`Message::LightTruth`] on the light topic
//! (moving per the scenario's [`crate::light::LightPath::state_at`]), subscribes to every
//! robot's pose topic, every sensor's reading topic and the membership topic, and when the
//! agents have finished (or on a stop request) writes the same records as an in-process
//! run. The records are rebuilt from the observed poses by the pure [`reconstruct`]:
//!
//! - **sync**: the snapshot of round `k` is the robots' first `Round(k)` poses, at body
//!   time `k * retarget-period-s`; a pose `Round(k)` is the pose after round `k`'s move,
//!   so `Round(0)` is the start and the last round's poses are the final positions.
//! - **async**: snapshots every `retarget-period-s` of observer wall time: each robot's
//!   latest pose received by then, unless older than `[async] max-pose-age-s`.
//!
//! Which robots a snapshot needs is the [`Roster`]'s, and which rounds count is
//! `snapshots`' rule (a robot the swarm went on without is excused). The scenario's
//! `[[events]]` are played on real processes. A robot that dies is killed with SIGKILL
//! (no clean stop, no report) once the scenario time reaches its death (sync: once the
//! last round it is part of is complete), and is out of the snapshots from then; a joiner's
//! process is started at its join time and counts from its first pose heard. Convergence
//! counts from the last of these changes ([`Roster::settled_from_s`]). `multiprocess.json`
//! lists the events as played.
//!
//! For each snapshot the harness runs one [`AgentCore`] per robot (the agents' own core
//! functions): its body is set to the observed pose, it is fed the sensor readings the
//! harness heard on the bus before the snapshot, and it retargets against the snapshot's
//! poses. The cost H, the centroid residual, the trace targets and `converged_at_s` come
//! from that, i.e. **the light estimate is the one the harness computes from the readings
//! it hears** (the same estimator as the robots); `light_estimate_final` is robot 0's own
//! estimate from its report when it has one. The true light is used only for
//! `light_true_final` and the tracking error.
//!
//! Light time: sync runs publish the light at `k * retarget-period-s` for the latest round
//! `k` complete (body time, so `as-fast-as-possible` runs see the light
//! move at body speed); async runs publish it at the wall time since the agents started.
//!
//! Children: every child gets `prctl(PR_SET_PDEATHSIG, SIGKILL)` before `exec`, so none
//! outlives the harness even if it is killed with SIGKILL; [`ChildGuard`] kills and reaps
//! on drop. Each run has its own swarm name and iceoryx2 prefix (pid and clock), and over
//! zenoh its own router (an in-process [`bus_transport::zenoh::ZenohTransport`] in
//! router mode on a loopback port chosen at run time, multicast off, children clients).
//! The children's configurations and logs go to `<out>/children/`.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, bail};
use bus_schema::message::{LightTruthMsg, Message};
use bus_schema::topic::{SwarmName, TopicKind};
use bus_transport::backend::{BackendConfig, open_transport};
use bus_transport::transport::{Bus, Received, Transport, TransportError};
use robot::core::{AgentCore, SensorReading};
use robot::density::CellTarget;
use robot::geometry::{Point, Site, Vector};
use serde::Serialize;

use crate::report::{Summary, write_atomically};
use crate::scenario::Scenario;
use crate::simulate::{Mode, RoundRecord, SimulateError, Simulation, StepRecord};

/// The bus a multi-process run uses: [`TransportKind::Ipc`] (iceoryx2) or
/// [`TransportKind::Zenoh`] (loopback TCP through a router the harness hosts).
pub use bus_transport::backend::TransportKind as Backend;
/// The agents' sync pacing (async is always real time).
pub use robot::config::Pacing;

/// Settings of a multi-process run.
#[derive(Debug, Clone)]
pub struct Options {
    /// The bus.
    pub backend: Backend,
    /// Coordination mode.
    pub mode: Mode,
    /// Sync pacing (ignored in async mode, which is always real time).
    pub pacing: Pacing,
    /// Where `agent` and `sensor-node` are (default: next to this executable, or
    /// `CVT_BIN_DIR`).
    pub bin_dir: Option<PathBuf>,
    /// Readings per second of every sensor-node.
    pub sensor_rate_hz: f64,
}

/// One pose the observer heard (first copy of each robot and stamp).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedPose {
    /// Robot id.
    pub robot: u32,
    /// Round (sync) or sequence (async).
    pub stamp: u64,
    /// Position, metres.
    pub position: [f64; 2],
    /// Velocity, m/s.
    pub velocity: [f64; 2],
    /// Observer clock when it arrived, seconds since the agents were started.
    pub received_s: f64,
}

/// One sensor reading the observer heard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedReading {
    /// Sensor id.
    pub sensor: u32,
    /// Sensor position, metres.
    pub position: [f64; 2],
    /// Intensity.
    pub intensity: f64,
    /// Per-sensor sequence.
    pub sequence: u64,
    /// Observer clock when it arrived, seconds since the agents were started.
    pub received_s: f64,
}

/// What the observer heard, in arrival order.
#[derive(Debug, Clone, Default)]
pub struct Observations {
    /// Poses, first copy of each (robot, stamp).
    pub poses: Vec<ObservedPose>,
    /// Readings.
    pub readings: Vec<ObservedReading>,
    /// Encoded bytes of the readings heard.
    pub reading_bytes: u64,
    /// Join and Leave messages heard.
    pub membership_messages: u64,
}

impl Observations {
    /// Takes in what the bus delivered; `now_s` is the observer clock.
    pub fn record(&mut self, heard: &[Received], now_s: f64, seen: &mut std::collections::HashSet<(u32, u64)>) {
        for r in heard {
            match &r.message {
                Message::Pose(p) => {
                    if seen.insert((p.robot_id, p.stamp.value())) {
                        self.poses.push(ObservedPose {
                            robot: p.robot_id,
                            stamp: p.stamp.value(),
                            position: p.position,
                            velocity: p.velocity,
                            received_s: now_s,
                        });
                    }
                }
                Message::Reading(q) => {
                    self.reading_bytes += bus_schema::encode(&r.message).len() as u64;
                    self.readings.push(ObservedReading {
                        sensor: q.sensor_id,
                        position: q.position,
                        intensity: q.intensity,
                        sequence: q.sequence,
                        received_s: now_s,
                    });
                }
                Message::Join(_) | Message::Leave(_) => self.membership_messages += 1,
                Message::LightTruth(_) => {}
            }
        }
    }
}

/// Which robots a multi-process run expects at a scenario time: those the scenario's
/// lifetimes have running then, a joiner only from its first pose heard (its process
/// starts when the harness spawns it at its join time, and takes a moment to come up).
///
/// A pose's scenario time is `stamp * retarget-period-s` in sync (its round) and the
/// observer time it arrived in async.
#[derive(Debug, Clone)]
pub struct Roster {
    mode: Mode,
    period_s: f64,
    lifetimes: Vec<crate::scenario::Lifetime>,
    /// Scenario time of each robot's first pose heard (sync: rounds >= 1 only, a joiner's
    /// round-0 pose is its start-up).
    first_heard_s: Vec<Option<f64>>,
}

impl Roster {
    /// The roster of `scenario`'s robots, none heard yet.
    pub fn new(scenario: &Scenario, mode: Mode) -> Self {
        Self {
            mode,
            period_s: scenario.file.retarget_period_s,
            lifetimes: scenario.lifetimes.clone(),
            first_heard_s: vec![None; scenario.lifetimes.len()],
        }
    }

    /// The scenario time of `pose`.
    pub fn time_of(&self, pose: &ObservedPose) -> f64 {
        match self.mode {
            Mode::Sync => pose.stamp as f64 * self.period_s,
            Mode::Async => pose.received_s,
        }
    }

    /// Takes in poses heard.
    pub fn hear(&mut self, poses: &[ObservedPose]) {
        for p in poses {
            if self.mode == Mode::Sync && p.stamp == 0 {
                continue;
            }
            let t = self.time_of(p);
            if let Some(first) = self.first_heard_s.get_mut(p.robot as usize) {
                *first = Some(first.map_or(t, |f: f64| f.min(t)));
            }
        }
    }

    /// Whether the scenario has `robot` running at `t_s` (heard or not).
    pub fn lives(&self, robot: u32, t_s: f64) -> bool {
        self.lifetimes.get(robot as usize).is_some_and(|life| life.alive_at(t_s))
    }

    /// Whether `robot` is expected to have a pose at scenario time `t_s`.
    pub fn expects(&self, robot: u32, t_s: f64) -> bool {
        let i = robot as usize;
        self.lifetimes.get(i).is_some_and(|life| {
            life.alive_at(t_s) && (!life.joins_mid_run() || self.first_heard_s[i].is_some_and(|f| f <= t_s + 1e-9))
        })
    }

    /// The robots expected at `t_s`, in id order.
    pub fn expected(&self, t_s: f64) -> impl Iterator<Item = u32> + '_ {
        (0..self.lifetimes.len() as u32).filter(move |&r| self.expects(r, t_s))
    }

    /// How many robots are expected at `t_s`.
    pub fn count(&self, t_s: f64) -> usize {
        self.expected(t_s).count()
    }

    /// When the swarm's last change happened: the scenario's last event, or a joiner's
    /// first pose if that came later (infinite if a joiner was never heard).
    pub fn settled_from_s(&self, scenario: &Scenario) -> f64 {
        self.lifetimes
            .iter()
            .zip(&self.first_heard_s)
            .filter(|(life, _)| life.joins_mid_run())
            .map(|(_, first)| first.unwrap_or(f64::INFINITY))
            .fold(scenario.settled_from_s(), f64::max)
    }
}

/// Per-round timings seen by the observer (sync): for round `k >= 1`, from the first
/// `Round(k)` pose to the last robot's `Round(k + 1)` pose, seconds, over rounds every
/// robot completed (`robots(k)` of them in round `k`). Round 0 is left out: its span is
/// the start-up of every process.
pub fn sync_round_latencies(robots: impl Fn(u64) -> usize, poses: &[ObservedPose]) -> Vec<f64> {
    let mut first: BTreeMap<u64, f64> = BTreeMap::new();
    let mut last: BTreeMap<u64, (usize, f64)> = BTreeMap::new();
    for p in poses {
        let f = first.entry(p.stamp).or_insert(p.received_s);
        *f = f.min(p.received_s);
        let l = last.entry(p.stamp).or_insert((0, f64::NEG_INFINITY));
        l.0 += 1;
        l.1 = l.1.max(p.received_s);
    }
    first
        .iter()
        .filter(|(k, _)| **k >= 1)
        .filter_map(|(k, &t0)| {
            let &(n, t1) = last.get(&(k + 1))?;
            (n >= robots(k + 1)).then_some(t1 - t0)
        })
        .collect()
}

/// A child's exit as people read it: `exit status: 0`, `signal: 9 (SIGKILL)`.
fn exit_text(status: Option<std::process::ExitStatus>) -> String {
    status.map_or_else(|| "not reaped".to_owned(), |s| s.to_string())
}

/// What the observer heard of one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensorHeard {
    /// The sensor.
    pub sensor: u32,
    /// Readings heard.
    pub readings: usize,
    /// Observer time of the last one, seconds since the agents started (None: never).
    pub last_s: Option<f64>,
}

/// Per-sensor counts of `readings`, for sensors `0..sensors`.
pub fn readings_by_sensor(sensors: usize, readings: &[ObservedReading]) -> Vec<SensorHeard> {
    (0..sensors as u32)
        .map(|sensor| {
            let mine = readings.iter().filter(|r| r.sensor == sensor);
            SensorHeard { sensor, readings: mine.clone().count(), last_s: mine.map(|r| r.received_s).reduce(f64::max) }
        })
        .collect()
}

/// One robot's sync round as its report gives it (`timings[]`), Unix ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReportedRound {
    /// The robot.
    pub robot: u32,
    /// The round.
    pub round: u64,
    /// Its barrier opened for this round (every live member's previous pose held).
    pub ready_unix_ns: u64,
    /// It published this round's pose.
    pub published_unix_ns: u64,
}

/// The rounds in an agent report's `timings` array (entries that do not parse are skipped).
pub fn reported_rounds(report: &serde_json::Value) -> Vec<ReportedRound> {
    let Some(robot) = report["id"].as_u64().and_then(|id| u32::try_from(id).ok()) else {
        return Vec::new();
    };
    let Some(timings) = report["timings"].as_array() else {
        return Vec::new();
    };
    timings
        .iter()
        .filter_map(|t| {
            Some(ReportedRound {
                robot,
                round: t["round"].as_u64()?,
                ready_unix_ns: t["ready_unix_ns"].as_u64()?,
                published_unix_ns: t["published_unix_ns"].as_u64()?,
            })
        })
        .collect()
}

/// Sync round latency as the agents measured it: for round `k >= 1`, from the first
/// robot publishing its round-`k` pose to the last robot's barrier opening for round
/// `k + 1`, seconds, over rounds that all robots reported (`robots(k)` in round `k`). This is the cost of the
/// barrier itself: it leaves out the computing of round `k + 1` and, with `real-time`
/// pacing, the deliberate wait between rounds. One host's clock (`CLOCK_REALTIME`) stamps
/// both ends.
pub fn barrier_latencies(robots: impl Fn(u64) -> usize, rounds: &[ReportedRound]) -> Vec<f64> {
    let mut first_published: BTreeMap<u64, (usize, u64)> = BTreeMap::new();
    let mut last_ready: BTreeMap<u64, (usize, u64)> = BTreeMap::new();
    for r in rounds {
        let f = first_published.entry(r.round).or_insert((0, u64::MAX));
        f.0 += 1;
        f.1 = f.1.min(r.published_unix_ns);
        let l = last_ready.entry(r.round).or_insert((0, 0));
        l.0 += 1;
        l.1 = l.1.max(r.ready_unix_ns);
    }
    first_published
        .iter()
        .filter(|(k, (n, _))| **k >= 1 && *n >= robots(**k))
        .filter_map(|(k, &(_, t0))| {
            let &(n, t1) = last_ready.get(&(k + 1))?;
            (n >= robots(k + 1)).then(|| t1.saturating_sub(t0) as f64 * 1e-9)
        })
        .collect()
}

/// The `q` quantile (0..=1) of `values` (nearest rank), None when empty.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[rank - 1])
}

struct Snapshot {
    t_s: f64,
    /// Readings heard up to this observer time are known at the snapshot.
    readings_until_s: f64,
    /// Stamp of each robot's pose (sync: the round).
    poses: Vec<ObservedPose>,
}

/// The snapshots of a run, each with its robots' poses in id order.
///
/// - **sync**: round `k` holds every robot that sent a `Round(k)` pose and is alive by
///   the scenario. It is a snapshot when every robot the [`Roster`] expects is in it, or
///   when round `k + 1` was heard and each expected robot missing from `k` is missing
///   from `k + 1` too: the barrier let the others go on without it (cut off, or dead
///   without a scenario event). A robot missing from `k` alone (a pose the observer did
///   not hear) leaves the round out.
/// - **async**: every `retarget-period-s` of observer time, each robot's latest pose,
///   leaving out a robot whose latest pose is older than `[async] max-pose-age-s` (the
///   agents have forgotten it too). A snapshot needs a pose of every robot expected.
fn snapshots(scenario: &Scenario, mode: Mode, roster: &Roster, obs: &Observations) -> Vec<Snapshot> {
    let n = scenario.robots.len();
    let period = scenario.file.retarget_period_s;
    match mode {
        Mode::Sync => {
            let mut by_round: BTreeMap<u64, Vec<Option<ObservedPose>>> = BTreeMap::new();
            for p in &obs.poses {
                if (p.robot as usize) < n {
                    by_round.entry(p.stamp).or_insert_with(|| vec![None; n])[p.robot as usize] = Some(*p);
                }
            }
            let mut out = Vec::new();
            // A joiner that entered late may compute rounds alone after the others' last:
            // they are past the run.
            for (&k, round) in by_round.range(..=sync_rounds(scenario)) {
                let t_s = k as f64 * period;
                let next = by_round.get(&(k + 1));
                let excused = |r: u32| next.is_some_and(|next| next[r as usize].is_none());
                if !roster.expected(t_s).all(|r| round[r as usize].is_some() || excused(r)) {
                    continue;
                }
                let poses: Vec<ObservedPose> =
                    round.iter().flatten().filter(|p| roster.lives(p.robot, t_s)).copied().collect();
                if poses.is_empty() {
                    continue;
                }
                let readings_until_s = poses.iter().map(|p| p.received_s).fold(f64::INFINITY, f64::min);
                out.push(Snapshot { t_s, readings_until_s, poses });
            }
            out
        }
        Mode::Async => {
            let max_age_s = scenario.file.async_clock.max_pose_age_s.unwrap_or(f64::INFINITY);
            let end = obs.poses.iter().map(|p| p.received_s).fold(0.0, f64::max);
            let mut out = Vec::new();
            let mut latest: Vec<Option<ObservedPose>> = vec![None; n];
            let mut sorted = obs.poses.clone();
            sorted.sort_by(|a, b| a.received_s.total_cmp(&b.received_s));
            let mut next = 0;
            let mut j = 0_u64;
            loop {
                let t = j as f64 * period;
                while next < sorted.len() && sorted[next].received_s <= t {
                    let p = sorted[next];
                    if (p.robot as usize) < n {
                        latest[p.robot as usize] = Some(p);
                    }
                    next += 1;
                }
                let fresh = |r: u32| latest[r as usize].filter(|p| t - p.received_s <= max_age_s);
                let forgotten = |r: u32| latest[r as usize].is_some() && fresh(r).is_none();
                if roster.expected(t).all(|r| fresh(r).is_some() || forgotten(r)) {
                    let poses: Vec<ObservedPose> =
                        (0..n as u32).filter(|&r| roster.lives(r, t)).filter_map(fresh).collect();
                    if !poses.is_empty() {
                        out.push(Snapshot { t_s: t, readings_until_s: t, poses });
                    }
                }
                if t > end {
                    break;
                }
                j += 1;
            }
            out
        }
    }
}

/// The last sync round of a run of `scenario`: its duration in rounds.
pub fn sync_rounds(scenario: &Scenario) -> u64 {
    (scenario.file.duration_s / scenario.file.retarget_period_s).round().max(1.0) as u64
}

/// Rebuilds a run's records from what the observer heard, with the agent core functions
/// (see the module docs). Counters (messages, bytes, rejections) are left at zero for the
/// caller.
///
/// # Errors
/// [`SimulateError::Agent`] if a robot's core cannot be built.
pub fn reconstruct(scenario: &Scenario, mode: Mode, obs: &Observations) -> Result<Simulation, SimulateError> {
    let n = scenario.robots.len();
    let mut cores: Vec<AgentCore> = scenario
        .robots
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            AgentCore::new(scenario.agent_config(i as u32), p)
                .map_err(|source| SimulateError::Agent { id: i as u32, source })
        })
        .collect::<Result<_, _>>()?;
    let mut readings: Vec<ObservedReading> = obs.readings.clone();
    readings.sort_by(|a, b| a.received_s.total_cmp(&b.received_s));
    let mut next_reading = 0;
    // Like the agents (start-readings = every sensor), the observer's estimate waits for
    // one reading of every sensor: a snapshot taken before the observer heard them all
    // uses the readings up to the moment it had (its subscription may start later than
    // the agents').
    let all_heard_s = {
        let mut heard = std::collections::BTreeSet::new();
        readings.iter().find_map(|r| {
            heard.insert(r.sensor);
            (heard.len() >= scenario.sensors.len()).then_some(r.received_s)
        })
    };
    let mut roster = Roster::new(scenario, mode);
    roster.hear(&obs.poses);
    let snaps = snapshots(scenario, mode, &roster, obs);
    let mut out = Simulation {
        steps: Vec::with_capacity(obs.poses.len()),
        rounds: Vec::with_capacity(snaps.len()),
        final_positions: Vec::new(),
        light_true_final: scenario.light.position,
        light_estimate_final: None,
        converged_at_s: None,
        min_pair_distance: f64::INFINITY,
        contacts: None,
        mean_tracking_error: 0.0,
        messages_sent: 0,
        bytes_sent: 0,
        rejections: robot::core::Rejections::default(),
    };
    let light_at = |t: f64| scenario.light_path.state_at(t).0;
    // Sync targets by (robot, round), for the trace.
    let mut targets: BTreeMap<(u32, u64), Point> = BTreeMap::new();
    let mut tracking_sum = 0.0;
    let mut proximity = crate::simulate::Proximity::new(scenario.file.robot_radius_m);
    let last_index = snaps.len().saturating_sub(1);
    let settled_from_s = roster.settled_from_s(scenario);
    let mut last_snapshot: Vec<Site> = Vec::new();
    for (index, snap) in snaps.iter().enumerate() {
        let until_s = all_heard_s.map_or(snap.readings_until_s, |a| snap.readings_until_s.max(a));
        while next_reading < readings.len() && readings[next_reading].received_s <= until_s {
            let r = readings[next_reading];
            let reading = SensorReading {
                sensor_id: r.sensor,
                position: Point::new(r.position[0], r.position[1]),
                intensity: r.intensity,
                sequence: r.sequence,
            };
            for core in &mut cores {
                let _ = core.on_reading(reading);
            }
            next_reading += 1;
        }
        // The robots running at this snapshot (a dead one's last pose and a joiner not yet
        // started are out, as in the in-process run).
        let sites: Vec<Site> = snap
            .poses
            .iter()
            .map(|p| Site { id: p.robot, position: Point::new(p.position[0], p.position[1]) })
            .collect();
        let (mut cost_h, mut max_residual, mut fallbacks) = (0.0, 0.0_f64, 0_u32);
        for (p, me) in snap.poses.iter().zip(&sites) {
            let core = &mut cores[p.robot as usize];
            core.set_body(robot::control::BodyState {
                position: me.position,
                velocity: Vector::new(p.velocity[0], p.velocity[1]),
            });
            let mut others: Vec<Site> = sites.iter().filter(|s| s.id != me.id).copied().collect();
            others.sort_by(|a, b| (a.position - me.position).norm().total_cmp(&(b.position - me.position).norm()));
            let r = core.retarget_with(others);
            cost_h += r.cost;
            max_residual = max_residual.max((r.target.point() - me.position).norm());
            if !matches!(r.target, CellTarget::Centroid(_)) {
                fallbacks += 1;
            }
            if mode == Mode::Sync {
                targets.insert((p.robot, p.stamp), r.target.point());
            }
        }
        proximity.observe(&sites.iter().map(|s| (s.id, s.position)).collect::<Vec<_>>());
        let light = light_at(snap.t_s);
        let mean = sites.iter().map(|s| s.position.coords).sum::<Vector>() / sites.len() as f64;
        tracking_sum += (mean - light.coords).norm();
        let estimate = snap.poses.first().and_then(|p| cores[p.robot as usize].light_estimate()).map(|e| e.position);
        // Sync: the last snapshot is the final state, after the last move (the in-process
        // run has no round record there either).
        if mode == Mode::Async || index < last_index {
            if out.converged_at_s.is_none()
                && snap.t_s >= settled_from_s
                && max_residual < scenario.file.convergence_tolerance
            {
                out.converged_at_s = Some(snap.t_s);
            }
            let mean = Point::from(mean);
            out.rounds.push(RoundRecord::at(snap.t_s, cost_h, max_residual, light, estimate, fallbacks, Some(mean)));
        }
        if index == last_index {
            last_snapshot = sites;
            out.light_true_final = light;
        }
    }
    out.mean_tracking_error = tracking_sum / snaps.len().max(1) as f64;
    out.min_pair_distance = proximity.min_pair_distance;
    out.contacts = proximity.contacts;
    // Every robot's last pose heard (or its start: a joiner never heard), then the last
    // snapshot's poses: a dead robot stays where it was last heard.
    out.final_positions = scenario.robots.clone();
    for p in &obs.poses {
        if (p.robot as usize) < n {
            out.final_positions[p.robot as usize] = Point::new(p.position[0], p.position[1]);
        }
    }
    for s in &last_snapshot {
        out.final_positions[s.id as usize] = s.position;
    }
    out.light_estimate_final = last_snapshot
        .first()
        .map_or(cores.first(), |s| cores.get(s.id as usize))
        .and_then(|c| c.light_estimate())
        .map(|e| e.position);
    let period = scenario.file.retarget_period_s;
    let mut steps: Vec<StepRecord> = obs
        .poses
        .iter()
        .filter(|p| (p.robot as usize) < n)
        .map(|p| {
            let (t_s, target) = match mode {
                Mode::Sync => (
                    p.stamp as f64 * period,
                    targets.get(&(p.robot, p.stamp)).copied().unwrap_or(Point::new(f64::NAN, f64::NAN)),
                ),
                Mode::Async => (p.received_s, Point::new(f64::NAN, f64::NAN)),
            };
            StepRecord {
                t_s,
                robot: p.robot,
                x: p.position[0],
                y: p.position[1],
                vx: p.velocity[0],
                vy: p.velocity[1],
                target_x: target.x,
                target_y: target.y,
            }
        })
        .collect();
    steps.sort_by(|a, b| a.t_s.total_cmp(&b.t_s).then(a.robot.cmp(&b.robot)));
    out.steps = steps;
    Ok(out)
}

/// The newest sync round that every robot the [`Roster`] expects has sent a pose for, or
/// that the swarm went on from without the missing (as in [`reconstruct`]), as poses come
/// in. The observer advances the simulated light, and plays the scenario's events, with it.
#[derive(Debug)]
pub struct CompleteRounds {
    roster: Roster,
    /// Robots heard per round not yet complete.
    heard: BTreeMap<u64, std::collections::BTreeSet<u32>>,
    /// That round (0 before any is complete).
    pub latest: u64,
}

impl CompleteRounds {
    /// None complete yet, for `scenario`'s sync run.
    pub fn new(scenario: &Scenario) -> Self {
        Self { roster: Roster::new(scenario, Mode::Sync), heard: BTreeMap::new(), latest: 0 }
    }

    /// The roster, with every pose added so far heard.
    pub fn roster(&self) -> &Roster {
        &self.roster
    }

    /// Takes in newly observed poses.
    pub fn add(&mut self, poses: &[ObservedPose]) {
        self.roster.hear(poses);
        for p in poses.iter().filter(|p| p.stamp > self.latest) {
            self.heard.entry(p.stamp).or_default().insert(p.robot);
        }
        self.advance();
    }

    /// Moves `latest` to the newest open round that is complete.
    fn advance(&mut self) {
        let period = self.roster.period_s;
        // As the snapshots: a robot missing from round k is excused when round k + 1
        // was heard without it too.
        let complete = self
            .heard
            .iter()
            .rev()
            .find(|(k, robots)| {
                let next = self.heard.get(&(**k + 1));
                let mut expected = self.roster.expected(**k as f64 * period).peekable();
                expected.peek().is_some()
                    && expected.all(|r| robots.contains(&r) || next.is_some_and(|next| !next.contains(&r)))
            })
            .map(|(k, _)| *k);
        if let Some(k) = complete {
            self.latest = k;
            self.heard = self.heard.split_off(&(k + 1));
        }
    }
}

/// Plays the simulated light for the sensor-nodes: once at the start, then whenever its
/// scenario time moves (sync: with the newest [`CompleteRounds`] round; async: with
/// the wall clock), and at least every 20 ms for late subscribers.
#[derive(Debug)]
pub struct LightPlayer {
    mode: Mode,
    t: f64,
    last_sent_s: f64,
    /// Light frames published.
    pub frames_sent: u64,
}

impl LightPlayer {
    /// Publishes the light at scenario time 0.
    ///
    /// # Errors
    /// The bus's publish error.
    pub fn start<T: Transport>(bus: &mut Bus<T>, scenario: &Scenario, mode: Mode) -> Result<Self, TransportError> {
        bus.publish(&light_truth(scenario, 0.0))?;
        Ok(Self { mode, t: 0.0, last_sent_s: 0.0, frames_sent: 1 })
    }

    /// Republishes the light if it is due at observer time `now_s`.
    ///
    /// # Errors
    /// The bus's publish error.
    pub fn tick<T: Transport>(
        &mut self,
        bus: &mut Bus<T>,
        scenario: &Scenario,
        rounds: &CompleteRounds,
        now_s: f64,
    ) -> Result<(), TransportError> {
        let t = match self.mode {
            Mode::Sync => rounds.latest as f64 * scenario.file.retarget_period_s,
            Mode::Async => now_s,
        };
        if t != self.t || now_s - self.last_sent_s >= SLICE.as_secs_f64() {
            (self.t, self.last_sent_s) = (t, now_s);
            bus.publish(&light_truth(scenario, t))?;
            self.frames_sent += 1;
        }
        Ok(())
    }
}

/// The simulated light at scenario time `t`, as the sensor-nodes hear it.
pub fn light_truth(scenario: &Scenario, t: f64) -> Message {
    let (p, v) = scenario.light_path.state_at(t);
    Message::LightTruth(LightTruthMsg {
        position: [p.x, p.y],
        velocity: [v.x, v.y],
        c: scenario.light.c,
        sigma: scenario.light.sigma,
        timestamp_ns: (t * 1e9) as u64,
    })
}

/// Sums the `rejections` objects of agent reports (a report without one counts zero).
pub fn sum_rejections<'a>(reports: impl IntoIterator<Item = &'a serde_json::Value>) -> robot::core::Rejections {
    reports
        .into_iter()
        .map(|r| serde_json::from_value::<robot::core::Rejections>(r["rejections"].clone()).unwrap_or_default())
        .fold(robot::core::Rejections::default(), |a, b| a + b)
}

/// Where the `agent` and `sensor-node` executables are: `bin_dir`, else `CVT_BIN_DIR`,
/// else this executable's directory.
///
/// # Errors
/// When either is missing, saying how to build them.
pub fn locate_binaries(bin_dir: Option<&Path>) -> anyhow::Result<(PathBuf, PathBuf)> {
    let dir = match bin_dir {
        Some(d) => d.to_path_buf(),
        None => match std::env::var_os("CVT_BIN_DIR") {
            Some(d) => PathBuf::from(d),
            None => std::env::current_exe()
                .context("locating this executable")?
                .parent()
                .context("this executable has no directory")?
                .to_path_buf(),
        },
    };
    let agent = dir.join("agent");
    let sensor = dir.join("sensor-node");
    for p in [&agent, &sensor] {
        if !p.is_file() {
            bail!(
                "{} not found: build with `cargo build --workspace` (or point --bin-dir / CVT_BIN_DIR at the folder \
                 holding `agent` and `sensor-node`)",
                p.display()
            );
        }
    }
    Ok((agent, sensor))
}

/// A child process killed (SIGKILL) and reaped when dropped; its stdout is collected by a
/// reader thread.
pub struct ChildGuard {
    name: String,
    child: Child,
    stdout: Option<std::thread::JoinHandle<String>>,
    status: Option<std::process::ExitStatus>,
}

impl ChildGuard {
    /// Spawns `cmd` with stdout piped, stdin null, stderr to `log`, and
    /// `PR_SET_PDEATHSIG = SIGKILL` so it dies with the harness.
    ///
    /// # Errors
    /// Spawn and log-file errors.
    pub fn spawn(name: String, mut cmd: Command, log: &Path) -> anyhow::Result<Self> {
        use std::os::unix::process::CommandExt;
        let log_file = std::fs::File::create(log).with_context(|| format!("creating {}", log.display()))?;
        let parent = std::process::id() as libc::pid_t;
        cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::from(log_file));
        // SAFETY: only async-signal-safe calls (prctl, getppid, _exit) between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong, 0, 0, 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The harness died between fork and prctl: do not run orphaned.
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn().with_context(|| format!("spawning {name}"))?;
        let mut out = child.stdout.take().context("child stdout")?;
        let stdout = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        Ok(Self { name, child, stdout: Some(stdout), status: None })
    }

    /// The exit status once it has exited (non-blocking).
    ///
    /// # Errors
    /// `waitpid` errors.
    pub fn poll(&mut self) -> anyhow::Result<Option<std::process::ExitStatus>> {
        if self.status.is_none() {
            self.status = self.child.try_wait().with_context(|| format!("waiting for {}", self.name))?;
        }
        Ok(self.status)
    }

    /// SIGKILL (a robot that dies: no clean stop, no report) and reap, if it still runs.
    pub fn kill(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
    }

    /// Sends SIGTERM (a clean stop) if it is still running.
    pub fn terminate(&mut self) {
        if self.status.is_none() {
            // SAFETY: kill(2) on our own, not yet reaped child (the pid cannot be reused).
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// Kills (if running), reaps, and returns everything it wrote on stdout.
    pub fn finish(&mut self) -> String {
        self.kill();
        self.stdout.take().and_then(|h| h.join().ok()).unwrap_or_default()
    }

    /// Its name (`agent-3`, `sensor-0`).
    pub fn name(&self) -> &str {
        &self.name
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

use bus_transport::clock;

/// The `agent` TOML configuration the harness writes for one robot.
#[derive(Debug, Serialize)]
#[serde(rename_all = "kebab-case")]
struct AgentToml {
    id: u32,
    start: [f64; 2],
    swarm: String,
    swarm_size: usize,
    max_robots: u32,
    max_sensors: u32,
    mode: robot::config::Mode,
    region: [f64; 4],
    coverage_sigma: f64,
    dt_s: f64,
    retarget_period_s: f64,
    pacing: robot::config::Pacing,
    #[serde(skip_serializing_if = "Option::is_none")]
    duration_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_rounds: Option<u64>,
    start_readings: u32,
    start_timeout_s: f64,
    estimator: robot::estimation::Estimator,
    centroid_method: robot::density::CentroidMethod,
    tracking: robot::tracking::Tracking,
    #[serde(skip_serializing_if = "Option::is_none")]
    communication_range_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    cell_buffer: Option<robot::safety::CellBuffer>,
    gains: robot::control::ControlGains,
    sync: SyncToml,
    #[serde(rename = "async")]
    async_clock: AsyncToml,
}

/// The agent's `[async]` table: the scenario's async clock for one robot.
#[derive(Debug, Serialize)]
#[serde(rename_all = "kebab-case")]
struct AsyncToml {
    period_s: f64,
    jitter_s: f64,
    phase_s: f64,
    max_pose_age_s: Option<f64>,
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "kebab-case")]
struct SyncToml {
    peer_timeout_s: f64,
    start_quorum: usize,
}

/// A scenario event as a multi-process run played it.
#[derive(Debug, Clone, Serialize)]
pub struct PlayedEvent {
    /// The robot.
    pub robot: u32,
    /// `dies` (its process was killed with SIGKILL) or `joins` (its process was started).
    pub kind: &'static str,
    /// The event's scenario time, seconds.
    pub at_s: f64,
    /// The scenario time it was played at (sync: the newest complete round's), seconds.
    pub played_at_s: f64,
    /// Observer time it was played at, seconds since the agents started.
    pub wall_s: f64,
}

/// Extra facts of a multi-process run, written to `multiprocess.json`.
#[derive(Debug, Clone, Serialize)]
pub struct RunFacts {
    /// Swarm name used.
    pub swarm: String,
    /// The scenario's `[[events]]` as played: robots killed and started.
    pub events: Vec<PlayedEvent>,
    /// Bus.
    pub backend: Backend,
    /// Sync pacing of the agents (async: real time).
    pub pacing: Pacing,
    /// zenoh router endpoint (zenoh runs).
    pub router: Option<String>,
    /// Which light the records' cells use.
    pub cells_density: &'static str,
    /// Poses observed (first copy of each robot and stamp).
    pub poses_observed: usize,
    /// Readings observed.
    pub readings_observed: usize,
    /// Readings observed per sensor, by id, and when each sensor was last heard (observer
    /// seconds since the agents started): a sensor that died stops early.
    pub readings_by_sensor: Vec<SensorHeard>,
    /// Frames and bytes the agents published (their reports).
    pub agent_frames_sent: u64,
    /// Bytes the agents published.
    pub agent_bytes_sent: u64,
    /// LightTruth frames the harness published.
    pub light_frames_sent: u64,
    /// Sync round latency from the agents' reports (first round-k pose published to
    /// the last robot's barrier opening for round k+1, [`barrier_latencies`]), ms.
    pub round_latency_ms_p50: Option<f64>,
    /// 99th percentile.
    pub round_latency_ms_p99: Option<f64>,
    /// Largest.
    pub round_latency_ms_max: Option<f64>,
    /// Rounds measured.
    pub round_latency_samples: usize,
    /// Every sync round latency, milliseconds, by round from 1.
    pub round_latencies_ms: Vec<f64>,
    /// Round span from the observer's view (first Round(k) pose heard to last
    /// Round(k+1) pose heard, [`sync_round_latencies`]): the barrier plus one round of
    /// computing, milliseconds, p50.
    pub observed_round_span_ms_p50: Option<f64>,
    /// 99th percentile.
    pub observed_round_span_ms_p99: Option<f64>,
    /// Observer time from spawning the agents to every robot's Round(1) / first pose, s.
    pub startup_s: Option<f64>,
    /// User + system CPU of the reaped children, seconds (getrusage RUSAGE_CHILDREN).
    pub children_cpu_s: f64,
    /// User + system CPU of the harness itself, seconds.
    pub harness_cpu_s: f64,
    /// Children CPU over wall time: cores used on average.
    pub children_cores_used: f64,
    /// Exit status of each child, by name.
    pub exits: Vec<(String, String)>,
    /// iceoryx2 files of crashed runs (harness no longer alive) removed before the start.
    pub stale_files_removed: usize,
    /// Why the observation stopped.
    pub stop: String,
}

impl RunFacts {
    /// One line for people: start-up, latencies, CPU and why the run stopped.
    pub fn human(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("n/a".to_owned(), |v| format!("{v:.2} ms"));
        format!(
            "swarm {} | {} poses, {} readings observed | start-up {} | sync barrier latency p50 {} p99 {} max {} ({} rounds), observed round span p50 {} p99 {} | children CPU {:.2} s ({:.2} cores), harness CPU {:.2} s | stop: {}",
            self.swarm,
            self.poses_observed,
            self.readings_observed,
            self.startup_s.map_or("n/a".to_owned(), |s| format!("{s:.2} s")),
            ms(self.round_latency_ms_p50),
            ms(self.round_latency_ms_p99),
            ms(self.round_latency_ms_max),
            self.round_latency_samples,
            ms(self.observed_round_span_ms_p50),
            ms(self.observed_round_span_ms_p99),
            self.children_cpu_s,
            self.children_cores_used,
            self.harness_cpu_s,
            self.stop,
        )
    }
}

fn cpu_s(who: libc::c_int) -> f64 {
    // SAFETY: getrusage fills the struct we own.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(who, &mut u) } != 0 {
        return f64::NAN;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// The swarm name of a run started now by this process: `sh<pid>t<unix ns mod 1e12>`.
/// Its iceoryx2 prefix is the name plus `_`; [`remove_dead_runs`] reads the pid back.
fn run_swarm_name() -> String {
    format!("sh{}t{}", std::process::id(), clock::unix_ns() % 1_000_000_000_000)
}

/// The harness pid in a run's iceoryx2 file name (`sh<pid>t<digits>_...`), if it is one.
fn run_pid(file_name: &str) -> Option<(u32, &str)> {
    let rest = file_name.strip_prefix("sh")?;
    let (pid, rest) = rest.split_once('t')?;
    let (stamp, _) = rest.split_once('_')?;
    if pid.is_empty() || stamp.is_empty() || !stamp.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let prefix_len = 2 + pid.len() + 1 + stamp.len() + 1;
    Some((pid.parse().ok()?, &file_name[..prefix_len]))
}

/// Removes the iceoryx2 shared memory (`/dev/shm`) that runs of harnesses no longer alive
/// left behind (a harness killed with SIGKILL cannot clean up; its children die with it).
/// Returns how many files it removed.
pub fn remove_dead_runs() -> usize {
    let Ok(dir) = std::fs::read_dir("/dev/shm") else { return 0 };
    let mut dead_prefixes = std::collections::BTreeSet::new();
    for entry in dir.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some((pid, prefix)) = run_pid(&name)
            && !Path::new(&format!("/proc/{pid}")).exists()
        {
            dead_prefixes.insert(prefix.to_owned());
        }
    }
    dead_prefixes.iter().map(|p| bus_transport::ipc::remove_prefix_leftovers(p).unwrap_or(0)).sum()
}

/// Open files an iceoryx2 agent holds per topic it hears, an upper bound (measured with
/// `bus-probe --transport ipc layout --robots 50 --neighbours 49`: 415 descriptors per
/// process, about 8 per topic).
pub const IPC_FILES_PER_TOPIC: u64 = 9;
/// Open files of an iceoryx2 process besides its topics.
pub const IPC_FILES_BASE: u64 = 64;

/// Checks, before anything starts, that an iceoryx2 run of `robots` and `sensors` fits
/// the open-file limit every child inherits, raising the soft limit toward the hard one
/// when that is enough. Returns the limit in force.
///
/// # Errors
/// A message naming `robots` with the need, the limit and the fix.
pub fn ensure_ipc_file_limit(robots: usize, sensors: usize) -> anyhow::Result<u64> {
    let need = IPC_FILES_BASE + IPC_FILES_PER_TOPIC * (robots + sensors + 1) as u64;
    // SAFETY: getrlimit/setrlimit fill and read the struct we own.
    let mut lim: libc::rlimit = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 {
        bail!("reading the open-file limit: {}", std::io::Error::last_os_error());
    }
    if lim.rlim_cur >= need {
        return Ok(lim.rlim_cur);
    }
    if lim.rlim_max >= need {
        let raised = libc::rlimit { rlim_cur: need.max(lim.rlim_cur), rlim_max: lim.rlim_max };
        if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &raised) } == 0 {
            tracing::info!(from = lim.rlim_cur, to = raised.rlim_cur, "raised the open-file limit for the agents");
            return Ok(raised.rlim_cur);
        }
    }
    bail!(
        "robots: {robots} robots and {sensors} sensors over iceoryx2 need about {need} open files per agent \
         ({IPC_FILES_PER_TOPIC} per topic heard), but the limit is {} (hard {}); raise it with `ulimit -n {need}` \
         or use --transport zenoh",
        lim.rlim_cur,
        lim.rlim_max
    )
}

/// Longest wait for children to stop after SIGTERM before they are killed.
const STOP_GRACE_S: f64 = 3.0;
/// Longest single receive of the observer loop; the light is republished this often.
pub(crate) const SLICE: Duration = Duration::from_millis(20);

/// Runs `scenario` as separate processes and writes `summary.json`, `trace.csv`,
/// `rounds.csv` and `multiprocess.json` into `out`. `stop` (set by a SIGINT/SIGTERM
/// handler) ends the run early with `partial: true`.
///
/// # Errors
/// Missing binaries, transport start-up, spawn and I/O errors.
pub fn run(
    scenario: &Scenario,
    opts: &Options,
    out: &Path,
    stop: &AtomicBool,
) -> anyhow::Result<(Summary, RunFacts, Simulation)> {
    let (agent_bin, sensor_bin) = locate_binaries(opts.bin_dir.as_deref())?;
    let mut stale_files_removed = 0;
    if opts.backend == Backend::Ipc {
        ensure_ipc_file_limit(scenario.robots.len(), scenario.sensors.len())?;
        stale_files_removed = remove_dead_runs();
        if stale_files_removed > 0 {
            tracing::info!(files = stale_files_removed, "removed the shared memory of crashed runs");
        }
    }
    let children_dir = out.join("children");
    std::fs::create_dir_all(&children_dir).with_context(|| format!("creating {}", children_dir.display()))?;
    let wall = clock::Monotonic::start();
    let n = scenario.robots.len();
    let m = scenario.sensors.len();
    let swarm_text = run_swarm_name();
    let swarm = SwarmName::new(&swarm_text).context("swarm name")?;
    let prefix = format!("{swarm_text}_");
    let swarm_size = n + m + 4;

    // The bus: the observer endpoint, and for zenoh the router it and the children use.
    let mut router = None;
    let mut router_endpoint = None;
    let (observer_cfg, child_transport): (BackendConfig, Vec<String>) = match opts.backend {
        Backend::Ipc => {
            iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
            let mut c = bus_transport::ipc::IpcConfig::new(swarm_size);
            c.prefix = Some(prefix.clone());
            c.node_name = "harness".into();
            let args = vec![
                "--transport".into(),
                "ipc".into(),
                "--swarm".into(),
                swarm_text.clone(),
                "--swarm-size".into(),
                swarm_size.to_string(),
                "--ipc-prefix".into(),
                prefix.clone(),
            ];
            (BackendConfig::Ipc(c), args)
        }
        Backend::Zenoh => {
            use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport};
            let port = bus_transport::backend::free_loopback_port().context("choosing a loopback port")?;
            let endpoint = format!("tcp/127.0.0.1:{port}");
            router = Some(
                ZenohTransport::new(&ZenohConfig {
                    mode: ZenohMode::Router,
                    listen: vec![endpoint.clone()],
                    ..ZenohConfig::default()
                })
                .context("starting the zenoh router")?,
            );
            router_endpoint = Some(endpoint.clone());
            let c = ZenohConfig { mode: ZenohMode::Client, connect: vec![endpoint.clone()], ..ZenohConfig::default() };
            let args = vec![
                "--transport".into(),
                "zenoh".into(),
                "--swarm".into(),
                swarm_text.clone(),
                "--zenoh-mode".into(),
                "client".into(),
                "--connect".into(),
                endpoint,
            ];
            (BackendConfig::Zenoh(c), args)
        }
        Backend::Mem => anyhow::bail!("a multi-process run needs --transport ipc or zenoh"),
    };
    let transport = open_transport(&observer_cfg).context("opening the observer's transport")?;
    let mut bus = Bus::new(swarm.clone(), transport);
    bus.subscribe(TopicKind::Membership)?;
    for id in 0..n as u32 {
        bus.subscribe(TopicKind::Pose { robot_id: id })?;
    }
    for id in 0..m as u32 {
        bus.subscribe(TopicKind::Reading { sensor_id: id })?;
    }
    bus.advertise(TopicKind::Light)?;

    let period = scenario.file.retarget_period_s;
    let duration = scenario.file.duration_s;
    let sync_rounds = sync_rounds(scenario);
    // Generous: start-up plus the run (real time) plus slack for a loaded host.
    let watchdog_s = 60.0 + 4.0 * duration;
    let mut light = LightPlayer::start(&mut bus, scenario, opts.mode)?;

    // Sensors first (they need the light), then the agents (they wait for readings).
    let mut sensors: Vec<ChildGuard> = Vec::with_capacity(m);
    let sp = &scenario.file.sensors;
    for (k, q) in scenario.sensors.iter().enumerate() {
        let mut cmd = Command::new(&sensor_bin);
        cmd.args(["--id", &k.to_string(), "--position", &q.x.to_string(), &q.y.to_string()])
            .args(["--rate-hz", &opts.sensor_rate_hz.to_string(), "--source", "simulated"])
            .args(["--noise-std", &sp.noise_std.to_string(), "--ambient", &sp.ambient.to_string()])
            .args(["--seed", &scenario.file.seed.to_string(), "--duration-s", &(watchdog_s + 30.0).to_string()])
            .args(&child_transport);
        let name = format!("sensor-{k}");
        sensors.push(ChildGuard::spawn(name.clone(), cmd, &children_dir.join(format!("{name}.log")))?);
    }
    let [x0, y0, x1, y1] = scenario.file.region;
    // Async clocks as in the in-process run: the scenario's period, jitter, pose age and
    // straggler, and phases drawn uniformly over the spread (from the seed).
    let clock = scenario.file.async_clock;
    let clock_period = clock.period_s.unwrap_or(period);
    let phases: Vec<f64> = {
        use rand::{Rng, SeedableRng};
        let spread = clock.phase_spread_s.unwrap_or(clock_period);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(scenario.file.seed);
        (0..n).map(|_| if spread > 0.0 { rng.random_range(0.0..spread) } else { 0.0 }).collect()
    };
    // Robot `i`'s process, started at scenario time `t_s` after sync round `round`: it
    // waits to know `quorum` robots (itself included) and runs to the end.
    let spawn_agent = |i: usize, t_s: f64, round: u64, quorum: usize| -> anyhow::Result<ChildGuard> {
        let p = scenario.robots[i];
        let (mode, pacing, max_rounds, duration_s) = match opts.mode {
            Mode::Sync => {
                (robot::config::Mode::Sync, opts.pacing, Some(sync_rounds.saturating_sub(round).max(1)), None)
            }
            Mode::Async => {
                (robot::config::Mode::Async, robot::config::Pacing::RealTime, None, Some((duration - t_s).max(period)))
            }
        };
        let cfg = AgentToml {
            id: i as u32,
            start: [p.x, p.y],
            swarm: swarm_text.clone(),
            swarm_size,
            max_robots: n as u32,
            max_sensors: m as u32,
            mode,
            region: [x0, y0, x1, y1],
            coverage_sigma: scenario.file.coverage_sigma,
            dt_s: scenario.file.dt_s,
            retarget_period_s: period,
            pacing,
            duration_s,
            max_rounds,
            start_readings: m as u32,
            // 32 debug agents on 2 cores take ~25 s to all come up.
            start_timeout_s: 120.0,
            estimator: scenario.file.estimator,
            centroid_method: scenario.file.centroid_method,
            tracking: scenario.file.tracking,
            communication_range_m: scenario.file.communication_range_m,
            cell_buffer: scenario.cell_buffer(),
            gains: scenario.file.gains,
            sync: SyncToml { peer_timeout_s: 2.0, start_quorum: quorum },
            async_clock: AsyncToml {
                period_s: clock_period
                    * clock.straggler.filter(|st| st.robot == i as u32).map_or(1.0, |st| st.slowdown),
                jitter_s: clock.jitter_s,
                phase_s: phases[i],
                max_pose_age_s: clock.max_pose_age_s,
            },
        };
        let path = children_dir.join(format!("agent-{i}.toml"));
        write_atomically(&path, toml::to_string(&cfg).context("agent config TOML")?.as_bytes())?;
        let mut cmd = Command::new(&agent_bin);
        cmd.arg("--config").arg(&path).args(&child_transport);
        let name = format!("agent-{i}");
        ChildGuard::spawn(name.clone(), cmd, &children_dir.join(format!("{name}.log")))
    };
    // The robots of the start; joiners are started, and the dying killed, as the run's
    // scenario time reaches their events (sync: the newest complete round's time).
    let mut agents: Vec<ChildGuard> = Vec::with_capacity(n);
    let mut agent_ids: Vec<usize> = Vec::with_capacity(n);
    let is_initial = |i: usize| !scenario.lifetimes[i].joins_mid_run();
    let initial: Vec<usize> = (0..n).filter(|&i| is_initial(i)).collect();
    for &i in &initial {
        agents.push(spawn_agent(i, 0.0, 0, initial.len())?);
        agent_ids.push(i);
    }
    if opts.mode == Mode::Sync
        && opts.pacing == Pacing::AsFastAsPossible
        && scenario.lifetimes.iter().any(|l| l.joins_mid_run())
    {
        tracing::warn!(
            "sync as fast as possible: a joiner enters when its process is up, many rounds after its \
             join time; `--pacing real-time` keeps the join near its time"
        );
    }
    let mut killed = vec![false; n];
    let mut played: Vec<PlayedEvent> = Vec::new();
    let mut joiners_stopped = false;
    let started = clock::Monotonic::start();

    // Observe until every agent has exited, a stop request, or the watchdog.
    let mut obs = Observations::default();
    let mut seen = std::collections::HashSet::new();
    let mut heard = Vec::new();
    let mut rounds = CompleteRounds::new(scenario);
    let stop_reason;
    loop {
        if stop.load(Ordering::SeqCst) {
            stop_reason = "signal".to_owned();
            break;
        }
        let now = started.now_s();
        if now > watchdog_s {
            stop_reason = format!("watchdog ({watchdog_s} s)");
            break;
        }
        // Scenario events. Sync: a robot dies once the last round it is part of is
        // complete, and joins once the swarm's round reaches its time.
        let (t_now, t_last) = match opts.mode {
            Mode::Sync => (rounds.latest as f64 * period, (rounds.latest + 1) as f64 * period),
            Mode::Async => (now, now),
        };
        let event = |i: usize, kind, at_s| PlayedEvent { robot: i as u32, kind, at_s, played_at_s: t_now, wall_s: now };
        for (i, life) in scenario.lifetimes.iter().enumerate() {
            if let Some(d) = life.dies_at_s
                && !killed[i]
                && t_last + 1e-9 >= d
                && let Some(k) = agent_ids.iter().position(|&a| a == i)
            {
                agents[k].kill();
                killed[i] = true;
                played.push(event(i, "dies", d));
                tracing::info!(robot = i, at_s = d, "killed (the scenario's death)");
            }
        }
        // Joins after every death of this instant, so a joiner's start quorum counts only
        // the robots still running.
        for (i, life) in scenario.lifetimes.iter().enumerate() {
            if life.joins_mid_run() && !agent_ids.contains(&i) && t_now + 1e-9 >= life.joins_at_s {
                // It waits to know every robot running (and itself) before computing.
                let quorum = agent_ids.iter().filter(|&&a| !killed[a]).count() + 1;
                agents.push(spawn_agent(i, t_now, rounds.latest, quorum)?);
                agent_ids.push(i);
                played.push(event(i, "joins", life.joins_at_s));
                tracing::info!(robot = i, at_s = life.joins_at_s, "started (the scenario's join)");
            }
        }
        light.tick(&mut bus, scenario, &rounds, now)?;
        heard.clear();
        bus.receive(SLICE, &mut heard)?;
        let before = obs.poses.len();
        obs.record(&heard, started.now_s(), &mut seen);
        rounds.add(&obs.poses[before..]);
        let (mut running, mut initial_running) = (0, 0);
        for (a, &i) in agents.iter_mut().zip(&agent_ids) {
            if a.poll()?.is_none() {
                running += 1;
                initial_running += usize::from(is_initial(i));
            }
        }
        // Joiners end with the robots of the start that did not die (a joiner that
        // entered late would run its last rounds alone).
        let initial_survive = initial.iter().any(|&i| !killed[i]);
        if initial_survive && initial_running == 0 && running > 0 && !joiners_stopped {
            for (a, i) in agents.iter_mut().zip(&agent_ids) {
                if !is_initial(*i) {
                    a.terminate();
                }
            }
            joiners_stopped = true;
        }
        if running == 0 {
            stop_reason = "agents finished".to_owned();
            break;
        }
    }
    let partial = stop_reason != "agents finished";
    // Stop whatever still runs: agents first (a clean stop prints their report), then
    // the sensors; keep observing meanwhile.
    let stop_children = |children: &mut [ChildGuard],
                         bus: &mut Bus<Box<dyn Transport>>,
                         obs: &mut Observations,
                         seen: &mut std::collections::HashSet<(u32, u64)>|
     -> anyhow::Result<()> {
        for c in children.iter_mut() {
            c.terminate();
        }
        let end = started.now_s() + STOP_GRACE_S;
        let mut heard = Vec::new();
        loop {
            let mut running = 0;
            for c in children.iter_mut() {
                if c.poll()?.is_none() {
                    running += 1;
                }
            }
            if running == 0 || started.now_s() > end {
                return Ok(());
            }
            heard.clear();
            bus.receive(SLICE, &mut heard)?;
            obs.record(&heard, started.now_s(), seen);
        }
    };
    stop_children(&mut agents, &mut bus, &mut obs, &mut seen)?;
    // Frames still in flight.
    heard.clear();
    bus.receive(SLICE, &mut heard)?;
    obs.record(&heard, started.now_s(), &mut seen);
    stop_children(&mut sensors, &mut bus, &mut obs, &mut seen)?;

    let mut reports = Vec::new();
    let mut exits = Vec::new();
    for (a, &i) in agents.iter_mut().zip(&agent_ids) {
        let text = a.finish();
        if killed[i] {
            exits.push((a.name().to_owned(), format!("{} (killed: the scenario's death)", exit_text(a.status))));
            continue;
        }
        exits.push((a.name().to_owned(), exit_text(a.status)));
        if let Some(line) = text.lines().rev().find(|l| l.trim_start().starts_with('{')) {
            match serde_json::from_str::<serde_json::Value>(line) {
                Ok(v) => reports.push(v),
                Err(e) => tracing::warn!(agent = a.name(), error = %e, "unreadable report"),
            }
        } else {
            tracing::warn!(agent = a.name(), "no report on stdout");
        }
    }
    for s in &mut sensors {
        s.finish();
        exits.push((s.name().to_owned(), exit_text(s.status)));
    }
    let all_ok = agents
        .iter()
        .zip(&agent_ids)
        .filter(|(_, i)| !killed[**i])
        .map(|(a, _)| a)
        .chain(sensors.iter())
        .all(|c| c.status.is_some_and(|s| s.success()));
    let reports_expected = agent_ids.iter().filter(|&&i| !killed[i]).count();
    drop(agents);
    drop(sensors);
    let children_cpu_s = cpu_s(libc::RUSAGE_CHILDREN);
    let harness_cpu_s = cpu_s(libc::RUSAGE_SELF);
    drop(bus);
    drop(router);
    if opts.backend == Backend::Ipc {
        let _ = bus_transport::ipc::remove_prefix_leftovers(&prefix);
    }

    let sim = reconstruct(scenario, opts.mode, &obs)?;
    let agent_frames_sent: u64 = reports.iter().map(|r| r["bus"]["frames_sent"].as_u64().unwrap_or(0)).sum();
    let agent_bytes_sent: u64 = reports.iter().map(|r| r["bus"]["bytes_sent"].as_u64().unwrap_or(0)).sum();
    let wall_s = wall.now_s();
    let mut summary = Summary::of(scenario, opts.mode, &sim, wall_s);
    summary.transport = opts.backend.as_str().into();
    summary.messages_sent = agent_frames_sent + obs.readings.len() as u64;
    summary.bytes_sent = agent_bytes_sent + obs.reading_bytes;
    summary.rejections = sum_rejections(&reports);
    let bus_count = |key: &str| reports.iter().map(|r| r["bus"][key].as_u64().unwrap_or(0)).sum::<u64>();
    summary.malformed_frames = bus_count("malformed");
    summary.misrouted_frames = bus_count("misrouted");
    summary.partial = partial || reports.len() < reports_expected;
    let lowest_id = reports.iter().filter_map(|r| Some((r["id"].as_u64()?, r))).min_by_key(|(id, _)| *id);
    if let Some(e) = lowest_id.and_then(|(_, r)| r["light_estimate"].as_array())
        && let (Some(x), Some(y)) = (e.first().and_then(serde_json::Value::as_f64), e.get(1).and_then(|v| v.as_f64()))
    {
        summary.light_estimate_final = Some([x, y]);
    }
    let (latencies, spans): (Vec<f64>, Vec<f64>) = match opts.mode {
        Mode::Sync => {
            let rounds: Vec<ReportedRound> = reports.iter().flat_map(reported_rounds).collect();
            let mut roster = Roster::new(scenario, Mode::Sync);
            roster.hear(&obs.poses);
            let expected = |k: u64| roster.count(k as f64 * period);
            // A killed robot printed no report: the agents' rounds are the others'.
            let reported = |k: u64| roster.expected(k as f64 * period).filter(|&r| !killed[r as usize]).count();
            (
                barrier_latencies(reported, &rounds).into_iter().map(|s| s * 1e3).collect(),
                sync_round_latencies(expected, &obs.poses).into_iter().map(|s| s * 1e3).collect(),
            )
        }
        Mode::Async => (Vec::new(), Vec::new()),
    };
    let startup_s = {
        let mut first: BTreeMap<u32, f64> = BTreeMap::new();
        for p in obs.poses.iter().filter(|p| opts.mode == Mode::Async || p.stamp >= 1) {
            if (p.robot as usize) < n && is_initial(p.robot as usize) {
                first.entry(p.robot).or_insert(p.received_s);
            }
        }
        (first.len() == initial.len()).then(|| first.values().copied().fold(0.0, f64::max))
    };
    let facts = RunFacts {
        swarm: swarm_text,
        events: played,
        backend: opts.backend,
        pacing: opts.pacing,
        router: router_endpoint,
        cells_density: "light estimated by the harness from the readings it heard (agent core estimator)",
        poses_observed: obs.poses.len(),
        readings_observed: obs.readings.len(),
        readings_by_sensor: readings_by_sensor(m, &obs.readings),
        agent_frames_sent,
        agent_bytes_sent,
        light_frames_sent: light.frames_sent,
        round_latency_ms_p50: quantile(&latencies, 0.5),
        round_latency_ms_p99: quantile(&latencies, 0.99),
        round_latency_ms_max: quantile(&latencies, 1.0),
        round_latency_samples: latencies.len(),
        round_latencies_ms: latencies.clone(),
        observed_round_span_ms_p50: quantile(&spans, 0.5),
        observed_round_span_ms_p99: quantile(&spans, 0.99),
        startup_s,
        children_cpu_s,
        harness_cpu_s,
        children_cores_used: children_cpu_s / wall_s,
        exits,
        stale_files_removed,
        stop: stop_reason,
    };
    write_atomically(&out.join("multiprocess.json"), &serde_json::to_vec_pretty(&facts)?)?;
    crate::report::write_report(out, scenario, &summary, &sim)?;
    if !all_ok && !summary.partial {
        tracing::warn!("a child exited unsuccessfully; see {}", children_dir.display());
    }
    Ok((summary, facts, sim))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(robot: u32, stamp: u64, x: f64, y: f64, received_s: f64) -> ObservedPose {
        ObservedPose { robot, stamp, position: [x, y], velocity: [0.0, 0.0], received_s }
    }

    #[test]
    fn reconstructing_the_in_process_poses_gives_the_in_process_records() {
        let scenario = Scenario::load("paper").unwrap();
        let sim = crate::simulate::simulate(&scenario, Mode::Sync).unwrap();
        let mut obs = Observations::default();
        // The light's readings (noise-free), heard first.
        for (k, q) in scenario.sensors.iter().enumerate() {
            obs.readings.push(ObservedReading {
                sensor: k as u32,
                position: [q.x, q.y],
                intensity: scenario.light.intensity_at(*q),
                sequence: 0,
                received_s: 0.0,
            });
        }
        for s in sim.steps.iter().filter(|s| (s.t_s / 0.2 - (s.t_s / 0.2).round()).abs() < 1e-9) {
            let k = (s.t_s / 0.2).round() as u64;
            obs.poses.push(ObservedPose {
                robot: s.robot,
                stamp: k,
                position: [s.x, s.y],
                velocity: [s.vx, s.vy],
                received_s: 1.0 + k as f64,
            });
        }
        // Heard after the first rounds (a late subscription): still the estimate in use.
        for r in &mut obs.readings {
            r.received_s = 3.5;
        }
        let r = reconstruct(&scenario, Mode::Sync, &obs).unwrap();
        assert_eq!(r.rounds.len(), sim.rounds.len());
        for (a, b) in r.rounds.iter().zip(&sim.rounds) {
            assert!((a.cost_h - b.cost_h).abs() <= 1e-12 * b.cost_h.abs().max(1e-300), "{a:?} {b:?}");
            assert!((a.max_centroid_residual - b.max_centroid_residual).abs() < 1e-12);
        }
        assert_eq!(r.converged_at_s, sim.converged_at_s);
        assert_eq!(r.final_positions, sim.final_positions);
        assert_eq!(r.steps.len(), 51 * 4);
        assert!(r.steps.iter().filter(|s| s.t_s < 9.9).all(|s| s.target_x.is_finite()));
    }

    #[test]
    fn incomplete_rounds_are_not_snapshots_and_latency_spans_two_rounds() {
        let scenario = Scenario::load("paper").unwrap();
        let obs = Observations {
            poses: vec![
                pose(0, 0, 0.25, 0.25, 0.0),
                pose(1, 0, 0.75, 0.25, 0.1),
                pose(2, 0, 0.25, 0.75, 0.1),
                pose(3, 0, 0.75, 0.75, 0.2),
                pose(0, 1, 0.24, 0.24, 0.3),
                pose(1, 1, 0.74, 0.24, 0.5),
                pose(2, 1, 0.24, 0.74, 0.4),
                pose(3, 1, 0.74, 0.74, 0.6),
                pose(0, 2, 0.23, 0.23, 0.7),
            ],
            ..Observations::default()
        };
        let r = reconstruct(&scenario, Mode::Sync, &obs).unwrap();
        assert_eq!(r.rounds.len(), 1, "round 1 is the final state, round 2 is incomplete");
        assert_eq!(r.final_positions[3], Point::new(0.74, 0.74));
        // Round 0 (start-up) is not measured; round 1 has no complete round 2.
        assert!(sync_round_latencies(|_| 4, &obs.poses).is_empty());
        let mut more = obs.poses.clone();
        more.extend((1..4).map(|r| pose(r, 2, 0.2, 0.2, 0.9)));
        let lat = sync_round_latencies(|_| 4, &more);
        assert_eq!(lat.len(), 1);
        assert!((lat[0] - 0.6).abs() < 1e-12, "{lat:?}");
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.99), Some(3.0));
    }

    /// Poses of `robots` in round `k`, all at (0.5, 0.5) but robot 4 at `at4`.
    fn round_of(k: u64, robots: std::ops::Range<u32>, at4: [f64; 2]) -> Vec<ObservedPose> {
        robots
            .map(|r| {
                if r == 4 {
                    pose(r, k, at4[0], at4[1], k as f64)
                } else {
                    pose(r, k, 0.2 * f64::from(r) + 0.1, 0.5, k as f64)
                }
            })
            .collect()
    }

    #[test]
    fn a_dead_robot_is_not_waited_for_after_its_death_and_stays_where_it_was_last_heard() {
        let scenario = Scenario::load("robot-dies").unwrap(); // robot 4 dies at 4 s
        let k_death = (4.0 / scenario.file.retarget_period_s).round() as u64;
        let at4 = [0.5, 0.9];
        let mut rounds = CompleteRounds::new(&scenario);
        rounds.add(&round_of(k_death - 1, 0..4, at4));
        assert_eq!(rounds.latest, 0, "robot 4 is expected before its death");
        rounds.add(&round_of(k_death - 1, 4..5, at4));
        assert_eq!(rounds.latest, k_death - 1);
        rounds.add(&round_of(k_death, 0..4, at4));
        assert_eq!(rounds.latest, k_death, "from its death the four complete a round");

        let mut poses: Vec<ObservedPose> = (0..k_death).flat_map(|k| round_of(k, 0..5, at4)).collect();
        poses.extend((k_death..k_death + 3).flat_map(|k| round_of(k, 0..4, at4)));
        let r = reconstruct(&scenario, Mode::Sync, &Observations { poses, ..Observations::default() }).unwrap();
        // Rounds 0..=k_death+1 are records (the last round is the final state).
        assert_eq!(r.rounds.len() as u64, k_death + 2);
        assert_eq!(r.final_positions.len(), 5);
        assert_eq!(r.final_positions[4], Point::new(at4[0], at4[1]));
    }

    #[test]
    fn a_joiner_is_waited_for_from_its_first_pose_heard_and_convergence_counts_from_there() {
        let scenario = Scenario::load("robot-joins").unwrap(); // robot 4 joins at 4 s
        let period = scenario.file.retarget_period_s;
        let k_join = (4.0 / period).round() as u64;
        let at4 = [0.9, 0.9];
        let mut rounds = CompleteRounds::new(&scenario);
        rounds.add(&round_of(k_join + 2, 0..4, at4));
        assert_eq!(rounds.latest, k_join + 2, "a joiner not yet heard is not waited for");
        // Its start-up pose (round 0) does not count as heard.
        rounds.add(&[pose(4, 0, at4[0], at4[1], 0.0)]);
        rounds.add(&round_of(k_join + 3, 0..4, at4));
        assert_eq!(rounds.latest, k_join + 3);
        rounds.add(&round_of(k_join + 4, 4..5, at4));
        rounds.add(&round_of(k_join + 5, 0..4, at4));
        assert_eq!(rounds.latest, k_join + 3, "once heard, the joiner is waited for");
        assert_eq!(rounds.roster().settled_from_s(&scenario), (k_join + 4) as f64 * period);
        assert_eq!(Roster::new(&scenario, Mode::Sync).settled_from_s(&scenario), f64::INFINITY, "never heard");
    }

    #[test]
    fn sync_rounds_the_swarm_went_on_without_a_cut_off_robot_are_records_and_a_lost_pose_is_not() {
        let scenario = Scenario::load("paper").unwrap();
        let mut poses: Vec<ObservedPose> = Vec::new();
        for k in 0..=10 {
            // Robot 3 is cut off in rounds 4..=6 and back at 7; the observer lost robot
            // 2's round-8 pose.
            let missing = |r: u32| (r == 3 && (4..=6).contains(&k)) || (r == 2 && k == 8);
            poses.extend((0..4).filter(|&r| !missing(r)).map(|r| pose(r, k, 0.2 * f64::from(r) + 0.1, 0.5, k as f64)));
        }
        let r = reconstruct(&scenario, Mode::Sync, &Observations { poses, ..Observations::default() }).unwrap();
        let times: Vec<f64> = r.rounds.iter().map(|x| (x.t_s / 0.2).round()).collect();
        // Rounds 4 and 5 without robot 3 (it is missing from the next round too); round 6
        // is left out (robot 3 is back at 7, so its round-6 pose was lost, not skipped),
        // and so is round 8; round 10 is the final state.
        assert_eq!(times, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 9.0]);
        let mut rounds = CompleteRounds::new(&scenario);
        rounds.add(&round_of(1, 0..3, [0.0, 0.0]));
        assert_eq!(rounds.latest, 0, "robot 3's round-1 pose may still come");
        rounds.add(&round_of(2, 0..1, [0.0, 0.0]));
        assert_eq!(rounds.latest, 1, "the swarm went on from round 1 without robot 3");
    }

    #[test]
    fn rounds_past_the_runs_last_are_not_records() {
        let scenario = Scenario::load("paper").unwrap();
        let last = sync_rounds(&scenario);
        let mut poses: Vec<ObservedPose> = (0..=last).flat_map(|k| round_of(k, 0..4, [0.0, 0.0])).collect();
        // A late joiner's rounds alone after the others have left.
        poses.extend((last + 1..last + 4).map(|k| pose(0, k, 0.9, 0.9, k as f64)));
        let r = reconstruct(&scenario, Mode::Sync, &Observations { poses, ..Observations::default() }).unwrap();
        assert_eq!(r.rounds.len() as u64, last, "rounds 0..last, the last one the final state");
        assert_eq!(r.final_positions[0], Point::new(0.1, 0.5));
    }

    #[test]
    fn async_snapshots_leave_out_a_robot_the_agents_have_forgotten() {
        let file = Scenario::load_file_with("paper", &["async.max-pose-age-s=1.0".to_owned()]).unwrap();
        let scenario = Scenario::from_file(file).unwrap();
        // Robot 3 is last heard at 1.0 s; the others every 0.2 s until 4 s.
        let mut poses: Vec<ObservedPose> = (0..=20)
            .flat_map(|j| (0..3).map(move |r| pose(r, j, 0.2 * f64::from(r) + 0.1, 0.5, 0.2 * j as f64)))
            .collect();
        poses.extend((0..=5).map(|j| pose(3, j, 0.8, 0.8, 0.2 * j as f64)));
        let r = reconstruct(&scenario, Mode::Async, &Observations { poses, ..Observations::default() }).unwrap();
        assert_eq!(r.rounds.len(), 22, "a snapshot every 0.2 s from 0 s to 4.2 s, one past the last pose");
        let frozen = Scenario::load("paper").unwrap(); // poses never forgotten
        let poses_again: Vec<ObservedPose> = r.steps.iter().map(|s| pose(s.robot, 0, s.x, s.y, s.t_s)).collect();
        let kept =
            reconstruct(&frozen, Mode::Async, &Observations { poses: poses_again, ..Observations::default() }).unwrap();
        // With robot 3 forgotten after 2 s, the cost of the three differs from the four's.
        let at = |sim: &Simulation, t: f64| sim.rounds.iter().find(|x| (x.t_s - t).abs() < 1e-9).unwrap().cost_h;
        assert!((at(&r, 3.0) - at(&kept, 3.0)).abs() > 1e-9, "robot 3 still counted at 3 s");
        assert!((at(&r, 0.6) - at(&kept, 0.6)).abs() < 1e-12, "robot 3 counted while fresh");
    }

    #[test]
    fn barrier_latency_runs_from_the_first_pose_of_a_round_to_the_last_barrier_opening() {
        let round = |robot, round, ready_ms: u64, published_ms: u64| ReportedRound {
            robot,
            round,
            ready_unix_ns: ready_ms * 1_000_000,
            published_unix_ns: published_ms * 1_000_000,
        };
        let rounds = vec![
            round(0, 1, 10, 11),
            round(1, 1, 10, 13),
            round(0, 2, 15, 16),
            round(1, 2, 17, 18),
            // Round 3 is incomplete: robot 1 never reported it.
            round(0, 3, 20, 21),
        ];
        // Round 1: first published at 11 ms, last ready for round 2 at 17 ms.
        assert_eq!(barrier_latencies(|_| 2, &rounds), vec![0.006]);
        assert!(barrier_latencies(|_| 3, &rounds).is_empty(), "a third robot never reported");
        let report = serde_json::json!({
            "id": 4,
            "timings": [
                {"round": 1, "ready_unix_ns": 5, "started_unix_ns": 6, "published_unix_ns": 7, "wait_s": 0.0},
                {"round": 2, "started_unix_ns": 8}
            ]
        });
        assert_eq!(
            reported_rounds(&report),
            vec![ReportedRound { robot: 4, round: 1, ready_unix_ns: 5, published_unix_ns: 7 }]
        );
    }

    #[test]
    fn run_files_name_their_harness() {
        assert_eq!(run_pid("sh123t456_abc_node.0_10_0.global_mgmt"), Some((123, "sh123t456_")));
        assert_eq!(run_pid("sh123t_x"), None);
        assert_eq!(run_pid("sh12xt4_x"), None);
        assert_eq!(run_pid("pf24741_node"), None);
        let name = run_swarm_name();
        let file = format!("{name}_svc");
        let (pid, prefix) = run_pid(&file).expect("own name parses");
        assert_eq!(pid, std::process::id());
        assert_eq!(prefix, format!("{name}_"));
    }

    #[test]
    fn a_missing_binary_folder_says_how_to_build() {
        let err = locate_binaries(Some(Path::new("/nonexistent-cvt-bin"))).unwrap_err().to_string();
        assert!(err.contains("cargo build --workspace"), "{err}");
    }
}

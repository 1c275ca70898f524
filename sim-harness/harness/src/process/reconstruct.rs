//! Rebuilding a multi-process run's records from what the observer heard, with the
//! robots' own maths:
//!
//! Why one long file: the sync and async rebuilding, the roster and the latencies read
//! the same observed poses; about 560 lines (the tests are in `reconstruct/tests.rs`).
//!
//! - **sync**: the snapshot of round `k` is the robots' first `Round(k)` poses, at body
//!   time `k * retarget-period-s`; a pose `Round(k)` is the pose after round `k`'s move,
//!   so `Round(0)` is the start and the last round's poses are the final positions.
//! - **async**: snapshots every `retarget-period-s` of observer wall time: each robot's
//!   latest pose received by then, unless older than `[async] max-pose-age-s`.
//!
//! Which robots a snapshot needs is the [`Roster`]'s, and which rounds count is the
//! snapshots' rule (a robot the swarm went on without is excused). For each snapshot one
//! [`AgentCore`] per robot (the agents' own core) is set to the observed pose, fed the
//! readings the observer heard before the snapshot, and retargeted against the snapshot's
//! poses: the cost H, the centroid residual, the trace targets and `converged_at_s` come
//! from that. The light estimate is the one the observer computes from the readings it
//! hears; the true light is used only for `light_true_final` and the tracking error.

use std::collections::BTreeMap;

use robot::core::{AgentCore, SensorReading};
use robot::density::CellTarget;
use robot::geometry::{Point, Site, Vector};
use robot::node::NodeReport;

use crate::process::observer::{Observations, ObservedPose, ObservedReading};
use crate::scenario::Scenario;
use crate::sim::{
    CELLS_RECORDED_UP_TO, CellRecord, Mode, Proximity, ReadingRecord, ResidualMax, RoundRecord, SimulateError,
    Simulation, StepRecord,
};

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
            period_s: scenario.file.parameters.retarget_period_s,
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

/// Per-round timings seen by the observer (sync): for round `k >=`
/// [`FIRST_MEASURED_ROUND`], from the first `Round(k)` pose to the last robot's
/// `Round(k + 1)` pose, seconds, over rounds every robot completed (`robots(k)` of them
/// in round `k`). Rounds 0 and 1 are left out: their spans are the start-up of every
/// process; so are rounds with a pose carried by the next frame (its arrival time is
/// not its own).
pub fn sync_round_latencies(robots: impl Fn(u64) -> usize, poses: &[ObservedPose]) -> Vec<f64> {
    let mut first: BTreeMap<u64, f64> = BTreeMap::new();
    let mut last: BTreeMap<u64, (usize, f64)> = BTreeMap::new();
    for p in poses.iter().filter(|p| !p.carried) {
        let f = first.entry(p.stamp).or_insert(p.received_s);
        *f = f.min(p.received_s);
        let l = last.entry(p.stamp).or_insert((0, f64::NEG_INFINITY));
        l.0 += 1;
        l.1 = l.1.max(p.received_s);
    }
    first
        .iter()
        .filter(|(k, _)| **k >= FIRST_MEASURED_ROUND)
        .filter_map(|(k, &t0)| {
            let &(n, t1) = last.get(&(k + 1))?;
            (n >= robots(k + 1)).then_some(t1 - t0)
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

/// The rounds of an agent's report.
#[must_use]
pub fn reported_rounds(report: &NodeReport) -> Vec<ReportedRound> {
    report
        .timings
        .iter()
        .map(|t| ReportedRound {
            robot: report.id,
            round: t.round,
            ready_unix_ns: t.ready_unix_ns,
            published_unix_ns: t.published_unix_ns,
        })
        .collect()
}

/// The first round whose rounds after it the measures of a round's time count
/// ([`barrier_latencies`], [`robot_round_times`]). A robot publishes round 1 as soon as
/// it has started and round 2 only once the robots it waits on have published their
/// round 1, so the time from a robot's round 1 to its round 2 is the start-up of the
/// robots it waits on (the run's start-up, measured apart), not a round.
pub const FIRST_MEASURED_ROUND: u64 = 2;

/// Sync round latency as the agents measured it: for round `k >=`
/// [`FIRST_MEASURED_ROUND`], from the first robot publishing its round-`k` pose to the
/// last robot's barrier opening for round `k + 1`, seconds, over rounds that all robots
/// reported (`robots(k)` in round `k`). This is the cost of the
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
        .filter(|(k, (n, _))| **k >= FIRST_MEASURED_ROUND && *n >= robots(**k))
        .filter_map(|(k, &(_, t0))| {
            let &(n, t1) = last_ready.get(&(k + 1))?;
            (n >= robots(k + 1)).then(|| t1.saturating_sub(t0) as f64 * 1e-9)
        })
        .collect()
}

/// Each robot's own round time: from its publishing round `k`'s pose to its publishing
/// round `k + 1`'s, seconds, for every robot and `k >=` [`FIRST_MEASURED_ROUND`] with
/// both rounds reported. With a local barrier robots far apart may be rounds
/// apart, so this, not [`barrier_latencies`] (a swarm-wide span), is the pace a robot
/// keeps: its neighbourhood's barrier plus its own computing.
pub fn robot_round_times(rounds: &[ReportedRound]) -> Vec<f64> {
    let mut by_robot: BTreeMap<u32, BTreeMap<u64, u64>> = BTreeMap::new();
    for r in rounds {
        by_robot.entry(r.robot).or_default().insert(r.round, r.published_unix_ns);
    }
    by_robot
        .values()
        .flat_map(|published| {
            published.iter().filter(|(k, _)| **k >= FIRST_MEASURED_ROUND).filter_map(|(k, &t0)| {
                let &t1 = published.get(&(k + 1))?;
                Some(t1.saturating_sub(t0) as f64 * 1e-9)
            })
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
    let period = scenario.file.parameters.retarget_period_s;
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
            for (&k, round) in by_round.range(..=scenario.sync_rounds()) {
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
            let max_age_s = scenario.max_pose_age_s();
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

/// Rebuilds a run's records from what the observer heard, with the agent core functions
/// (see the module docs). Counters (messages, bytes, rejections) are left at zero for the
/// caller.
///
/// # Errors
/// [`SimulateError::Robot`] if a robot's core cannot be built.
pub fn reconstruct(scenario: &Scenario, mode: Mode, obs: &Observations) -> Result<Simulation, SimulateError> {
    let n = scenario.robots.len();
    let mut cores: Vec<AgentCore> = (0..n)
        .map(|i| {
            let id = i as u32;
            let params = scenario
                .agent_config(id, mode, robot::config::Pacing::AsFastAsPossible, 1)
                .validate()
                .map_err(|e| SimulateError::Robot { id, reason: e.to_string() })?;
            AgentCore::new(params.core, params.start).map_err(|e| SimulateError::Robot { id, reason: e.to_string() })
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
        light_true_final: scenario.light.position,
        min_pair_distance: f64::INFINITY,
        ..Simulation::default()
    };
    let light_at = |t: f64| scenario.light_path.state_at(t).0;
    // Sync targets by (robot, round), for the trace.
    let mut targets: BTreeMap<(u32, u64), Point> = BTreeMap::new();
    let mut tracking_sum = 0.0;
    let mut proximity = Proximity::new(scenario.file.parameters.robot_radius_m);
    let last_index = snaps.len().saturating_sub(1);
    let settled_from_s = roster.settled_from_s(scenario);
    let record_cells = n <= CELLS_RECORDED_UP_TO;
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
            // Sync: at the body time of the first retarget that could use it; async: when
            // it was heard.
            let t_s = if mode == Mode::Sync { snap.t_s } else { r.received_s };
            out.readings.push(ReadingRecord {
                t_s,
                sensor: r.sensor,
                position: reading.position,
                intensity: r.intensity,
            });
            next_reading += 1;
        }
        // The robots running at this snapshot (a dead one's last pose and a joiner not yet
        // started are out, as in the in-process run).
        let sites: Vec<Site> = snap
            .poses
            .iter()
            .map(|p| Site { id: p.robot, position: Point::new(p.position[0], p.position[1]) })
            .collect();
        let (mut cost_h, mut max_residual, mut fallbacks) = (0.0, ResidualMax::default(), 0_u32);
        let mut cells = Vec::new();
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
            max_residual.add((r.target.point() - me.position).norm(), scenario.tolerance_in(&r.cell));
            if !matches!(r.target, CellTarget::Centroid(_)) {
                fallbacks += 1;
            }
            if mode == Mode::Sync {
                targets.insert((p.robot, p.stamp), r.target.point());
            }
            if record_cells {
                cells.push(CellRecord {
                    t_s: snap.t_s,
                    robot: p.robot,
                    position: me.position,
                    target: r.target.point(),
                    cell: r.cell.vertices().to_vec(),
                    estimate: r.light.estimate().map(|e| e.position),
                });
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
            let mean = Point::from(mean);
            out.rounds.push(RoundRecord::at(snap.t_s, cost_h, max_residual, light, estimate, fallbacks, Some(mean)));
            out.cells.append(&mut cells);
        }
        if index == last_index {
            last_snapshot = sites;
            out.light_true_final = light;
        }
    }
    // Async: the readings heard after the last snapshot are records too (a sync run's
    // have no round to be stamped with).
    if mode == Mode::Async {
        out.readings.extend(readings[next_reading..].iter().map(|r| ReadingRecord {
            t_s: r.received_s,
            sensor: r.sensor,
            position: Point::new(r.position[0], r.position[1]),
            intensity: r.intensity,
        }));
    }
    out.mark_convergence(settled_from_s);
    out.mean_tracking_error = tracking_sum / snaps.len().max(1) as f64;
    out.min_pair_distance = proximity.min_pair_distance;
    out.contacts = proximity.contacts;
    // Every robot's last pose heard (or its start: a joiner never heard), then the last
    // snapshot's poses: a dead robot stays where it was last heard.
    out.final_positions = scenario.robots.clone();
    let mut heard = vec![false; n];
    for p in &obs.poses {
        if (p.robot as usize) < n {
            out.final_positions[p.robot as usize] = Point::new(p.position[0], p.position[1]);
            heard[p.robot as usize] = true;
        }
    }
    out.never_started = (0..n as u32).filter(|&i| !heard[i as usize]).collect();
    for s in &last_snapshot {
        out.final_positions[s.id as usize] = s.position;
    }
    out.light_estimate_final = last_snapshot
        .first()
        .map_or(cores.first(), |s| cores.get(s.id as usize))
        .and_then(|c| c.light_estimate())
        .map(|e| e.position);
    let period = scenario.file.parameters.retarget_period_s;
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

#[cfg(test)]
mod tests;

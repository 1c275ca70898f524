//! The real process loop: one [`AgentCore`] on the wall clock and a real transport.
//!
//! [`run`] drives the same core as the simulator. On start it subscribes to the membership
//! topic, to the pose topics of robots `0..max-robots` (every possible robot; subscribing
//! to neighbours only is a later optimisation) and, polled, to the reading topics of
//! sensors `0..max-sensors` (taken with every receive, they never wake the loop on their
//! own: [`Bus::subscribe_polled`]), then announces a Join and its round-0 (sync) or sequence-0 (async)
//! pose. Then:
//!
//! - **sync**: the [`SyncBarrier`] decides when round `k+1` starts; the core retargets
//!   against the barrier's round-`k` poses, the body moves `retarget-period-s` of body time
//!   (`steps_per_retarget` calls of [`AgentCore::step`] with `dt-s`), and the pose stamped
//!   `Round(k+1)` is published. While waiting the robot re-publishes its pose every quarter
//!   peer timeout (a heartbeat, so the peers do not drop it, and a second chance for a
//!   frame published before a peer subscribed). With `real-time` pacing round `k + 2`
//!   starts one period after the first wall-clock period boundary (a multiple of
//!   `retarget-period-s` since the Unix epoch, [`next_boundary_s`]) that follows the
//!   first round-`k` pose sent, or at once if the barrier opens later than that; every robot computes that instant
//!   from the same poses, so robots sharing a clock start rounds together; `as-fast-as-possible` starts the next round as soon as the barrier opens. After its last round (`max-rounds`) a robot
//!   lingers, still heartbeating, until every member has published the last round too (or
//!   left, or been dropped), so no peer is left waiting for its final pose.
//! - **async**: the [`AsyncSchedule`] decides when to update; the core retargets against
//!   the latest poses it holds (optionally forgetting those older than `max-pose-age-s`),
//!   the body moves until the next scheduled update, and the pose stamped `Sequence(n)` is
//!   published.
//!
//! Between decisions the loop blocks in [`Bus::receive`] with a timeout up to the next
//! deadline (barrier timeout, heartbeat, pacing, schedule, duration), capped at
//! [`MAX_BLOCK_S`] so a shutdown request is seen within that time; it never spins. On
//! shutdown (the flag, set by the binary's SIGINT/SIGTERM handler), the duration or the
//! round limit it publishes a Leave and returns a [`RunReport`].
//!
//! Clocks: monotonic seconds since the start drive the barrier and the schedule; pose
//! timestamps are wall-clock Unix nanoseconds, and a pose's age (async) is measured on
//! that wall clock, so it assumes the hosts' clocks agree.

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus_schema::message::{JoinMsg, LeaveMsg, Message, PoseMsg, ReadingMsg, Stamp};
use bus_schema::topic::{SwarmName, SwarmNameParseError, TopicKind};
use bus_transport::transport::{Bus, BusStats, Received, Transport, TransportError};
use rand::SeedableRng;

use robot::config::{AgentParams, Mode, Pacing};
use robot::core::{AgentBuildError, AgentCore, NeighbourPose, Rejections, SensorReading};
use robot::geometry::{Point, Vector};
use robot::membership::{BarrierDecision, DropReason, PoseVerdict, SyncBarrier};
use robot::schedule::{AsyncSchedule, next_boundary_s};

/// Longest single block in `receive`, seconds: bounds the reaction time to a shutdown.
pub const MAX_BLOCK_S: f64 = 0.05;

/// Shortest block, seconds, so a deadline that is due "now" does not spin.
const MIN_BLOCK_S: f64 = 0.000_2;

/// How long the final drain after the Leave waits for the transport to send, seconds.
const FINAL_DRAIN_S: f64 = 0.1;

use bus_transport::clock;

/// Why a run could not start or went wrong.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The swarm name is invalid.
    #[error("swarm: {0}")]
    Swarm(#[from] SwarmNameParseError),
    /// The core refused the configuration.
    #[error(transparent)]
    Build(#[from] AgentBuildError),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// `max-rounds` reached.
    MaxRounds,
    /// `duration-s` passed.
    Duration,
    /// The shutdown flag was raised (SIGINT/SIGTERM).
    Shutdown,
}

/// Timing of one sync round (or async update) of this robot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RoundTiming {
    /// The round (sync) or sequence number (async) computed.
    pub round: u64,
    /// Sync: when the barrier first opened for it (every live member's previous-round
    /// pose held), Unix ns; with `real-time` pacing the round may start later. Async:
    /// equal to `started_unix_ns`.
    pub ready_unix_ns: u64,
    /// When it started (barrier opened and pacing allowed / update due and taken), Unix ns.
    pub started_unix_ns: u64,
    /// When its pose was published, Unix ns.
    pub published_unix_ns: u64,
    /// Sync: wall time from publishing the previous round to the barrier opening,
    /// seconds (the wait for the slowest peer). Async: how late the update was.
    pub wait_s: f64,
}

/// Members that left this robot's membership (sync).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct MemberDrop {
    /// The member.
    pub id: u32,
    /// `true` for a Leave, `false` for silence past the peer timeout (sync) or for a pose
    /// older than the max pose age (async).
    pub left: bool,
    /// This robot's round (sync) or update sequence (async) when it happened.
    pub at_round: u64,
}

/// Bus counters in a serialisable form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct BusCounters {
    /// Frames published.
    pub frames_sent: u64,
    /// Bytes published.
    pub bytes_sent: u64,
    /// Frames received.
    pub frames_received: u64,
    /// Bytes received.
    pub bytes_received: u64,
    /// Frames dropped for a full receive buffer (where the backend sees it).
    pub frames_overflowed: u64,
    /// Frames dropped because they did not decode.
    pub malformed: u64,
    /// Frames dropped because their message belongs on another topic.
    pub misrouted: u64,
}

impl From<BusStats> for BusCounters {
    fn from(s: BusStats) -> Self {
        Self {
            frames_sent: s.transport.frames_sent,
            bytes_sent: s.transport.bytes_sent,
            frames_received: s.transport.frames_received,
            bytes_received: s.transport.bytes_received,
            frames_overflowed: s.transport.frames_overflowed,
            malformed: s.malformed.total(),
            misrouted: s.misrouted,
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RunReport {
    /// This robot's id.
    pub id: u32,
    /// Coordination mode.
    pub mode: Mode,
    /// Why it ended.
    pub stop: StopReason,
    /// Rounds (sync) or updates (async) computed.
    pub rounds: u64,
    /// The last round (sync) or sequence (async) published.
    pub last_stamp: u64,
    /// Final position `[x, y]`, metres.
    pub final_position: [f64; 2],
    /// Final velocity `[vx, vy]`, m/s.
    pub final_velocity: [f64; 2],
    /// The last light estimate `[x, y]`, if any.
    pub light_estimate: Option<[f64; 2]>,
    /// Per round / update timing, in order.
    pub timings: Vec<RoundTiming>,
    /// Input refused by the core.
    pub rejections: Rejections,
    /// Bus counters.
    pub bus: BusCounters,
    /// Members dropped (sync).
    pub dropped: Vec<MemberDrop>,
    /// Poses of this run's swarm ignored for carrying the other mode's stamp.
    pub wrong_mode_poses: u64,
    /// Wall time of the run, seconds.
    pub wall_time_s: f64,
}

/// The loop's state shared by both modes.
struct Agent<'a, T: Transport> {
    params: &'a AgentParams,
    bus: Bus<T>,
    core: AgentCore,
    clock: clock::Monotonic,
    shutdown: &'a AtomicBool,
    inbox: Vec<Received>,
    timings: Vec<RoundTiming>,
    dropped: Vec<MemberDrop>,
    wrong_mode_poses: u64,
    stamp: u64,
    sensors_heard: BTreeSet<u32>,
}

/// An event the loop hands to the mode-specific handler.
enum Heard {
    Pose(NeighbourPose, Stamp),
    Join { id: u32, round: u64 },
    Leave { id: u32, round: u64 },
}

impl<T: Transport> Agent<'_, T> {
    fn id(&self) -> u32 {
        self.params.core.id
    }

    fn stamp_of(&self, value: u64) -> Stamp {
        match self.params.mode {
            Mode::Sync => Stamp::Round(value),
            Mode::Async => Stamp::Sequence(value),
        }
    }

    fn publish_pose(&mut self) -> Result<u64, TransportError> {
        let body = self.core.body();
        let now_ns = clock::unix_ns();
        let pose = PoseMsg {
            robot_id: self.id(),
            stamp: self.stamp_of(self.stamp),
            position: [body.position.x, body.position.y],
            velocity: [body.velocity.x, body.velocity.y],
            timestamp_ns: now_ns,
        };
        self.bus.publish(&Message::Pose(pose))?;
        Ok(now_ns)
    }

    fn publish_join(&mut self) -> Result<(), TransportError> {
        self.bus.publish(&Message::Join(JoinMsg {
            robot_id: self.id(),
            round: self.stamp,
            timestamp_ns: clock::unix_ns(),
        }))
    }

    fn publish_leave(&mut self) -> Result<(), TransportError> {
        self.bus.publish(&Message::Leave(LeaveMsg {
            robot_id: self.id(),
            round: self.stamp,
            timestamp_ns: clock::unix_ns(),
        }))
    }

    /// Blocks up to `timeout_s` (clamped to `[MIN_BLOCK_S, MAX_BLOCK_S]`), feeds readings
    /// into the core and returns the rest.
    fn receive(&mut self, timeout_s: f64, heard: &mut Vec<Heard>) -> Result<(), TransportError> {
        let timeout = Duration::from_secs_f64(timeout_s.clamp(MIN_BLOCK_S, MAX_BLOCK_S));
        self.inbox.clear();
        self.bus.receive(timeout, &mut self.inbox)?;
        let now_s = self.clock.now_s();
        for r in std::mem::take(&mut self.inbox) {
            match r.message {
                Message::Reading(ReadingMsg { sensor_id, position, intensity, sequence, .. }) => {
                    let reading = SensorReading {
                        sensor_id,
                        position: Point::new(position[0], position[1]),
                        intensity,
                        sequence,
                    };
                    match self.core.on_reading(reading) {
                        Ok(()) => {
                            self.sensors_heard.insert(sensor_id);
                        }
                        Err(e) => tracing::debug!(error = %e, "reading refused"),
                    }
                }
                Message::Pose(p) if p.robot_id != self.id() => {
                    let pose = NeighbourPose {
                        id: p.robot_id,
                        position: Point::new(p.position[0], p.position[1]),
                        velocity: Vector::new(p.velocity[0], p.velocity[1]),
                        stamp: p.stamp.value(),
                        sent_at_s: p.timestamp_ns as f64 * 1e-9,
                    };
                    // Out of the region, absurdly fast, or another publisher's id: refused
                    // (and counted) before the barrier or the core act on it.
                    match self.core.screen_pose(&pose, r.source, now_s) {
                        Ok(()) => heard.push(Heard::Pose(pose, p.stamp)),
                        Err(e) => tracing::debug!(error = %e, "pose refused"),
                    }
                }
                Message::Join(j) if j.robot_id != self.id() => {
                    heard.push(Heard::Join { id: j.robot_id, round: j.round })
                }
                Message::Leave(l) if l.robot_id != self.id() => {
                    heard.push(Heard::Leave { id: l.robot_id, round: l.round })
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn retarget_and_move(&mut self, body_time_s: f64) {
        // Pose ages (for a cell buffer) are taken on the swarm clock the poses carry.
        let r = self.core.retarget_at(clock::unix_ns() as f64 * 1e-9);
        tracing::trace!(target = ?r.target, cost = r.cost, "retarget");
        let steps = (body_time_s / self.params.dt_s).round().max(1.0) as u64;
        for _ in 0..steps {
            self.core.step(self.params.dt_s);
        }
    }

    /// Whether the readings wanted before the first round are in, or the wait is over.
    fn readings_ready(&self, now_s: f64) -> bool {
        self.sensors_heard.len() >= self.params.start_readings as usize || now_s >= self.params.sync.start_timeout_s
    }

    fn stop_reason(&self, deadline_s: Option<f64>) -> Option<StopReason> {
        if self.shutdown.load(Ordering::SeqCst) {
            Some(StopReason::Shutdown)
        } else if deadline_s.is_some_and(|d| self.clock.now_s() >= d) {
            Some(StopReason::Duration)
        } else {
            None
        }
    }

    fn run_sync(&mut self) -> Result<StopReason, TransportError> {
        let p = self.params;
        let mut barrier = SyncBarrier::new(self.id(), p.sync, self.clock.now_s());
        let heartbeat_s = p.sync.peer_timeout_s / 4.0;
        let deadline_s = p.duration_s;
        let mut next_heartbeat_s = self.clock.now_s() + heartbeat_s;
        let mut next_round_due_s = self.clock.now_s();
        let mut waiting_since_s = self.clock.now_s();
        let mut heard = Vec::new();
        let mut rounds = 0u64;
        let mut finishing = false;
        let mut ready_unix_ns = None;
        // When this robot published the pose of its current round, Unix seconds.
        let mut own_published_s = f64::INFINITY;
        loop {
            if let Some(reason) = self.stop_reason(deadline_s) {
                return Ok(reason);
            }
            let now = self.clock.now_s();
            for h in heard.drain(..) {
                match h {
                    Heard::Pose(pose, Stamp::Round(_)) => {
                        if let PoseVerdict::Jumped { round } = barrier.on_pose(pose, now) {
                            tracing::info!(
                                from = self.stamp,
                                to = round,
                                by = pose.id,
                                "swarm is ahead: entering at the next round"
                            );
                            self.stamp = round;
                            self.publish_join()?;
                            own_published_s = self.publish_pose()? as f64 * 1e-9;
                            waiting_since_s = now;
                            ready_unix_ns = None;
                        }
                    }
                    Heard::Pose(_, Stamp::Sequence(_)) => self.wrong_mode_poses += 1,
                    Heard::Join { id, round } => barrier.on_join(id, round, now),
                    Heard::Leave { id, round } => barrier.on_leave(id, round),
                }
            }
            let decision = barrier.poll(now);
            for d in barrier.take_dropped() {
                tracing::info!(member = d.id, reason = ?d.reason, round = barrier.round(), "member dropped");
                self.core.forget_neighbour(d.id);
                self.dropped.push(MemberDrop {
                    id: d.id,
                    left: d.reason == DropReason::Left,
                    at_round: barrier.round(),
                });
            }
            let mut wake_s = next_heartbeat_s;
            let may_start = rounds > 0 || self.readings_ready(now);
            if matches!(decision, BarrierDecision::Proceed { .. }) && may_start && ready_unix_ns.is_none() {
                ready_unix_ns = Some(clock::unix_ns());
            }
            match decision {
                BarrierDecision::Proceed { .. } if finishing => return Ok(StopReason::MaxRounds),
                // Readings do not wake the loop (polled); the wait is capped at
                // MAX_BLOCK_S, so they are looked at again by then.
                BarrierDecision::Proceed { .. } if !may_start => {}
                BarrierDecision::Proceed { round }
                    if p.pacing == Pacing::AsFastAsPossible || now >= next_round_due_s =>
                {
                    let started_unix_ns = clock::unix_ns();
                    let ready_unix_ns = ready_unix_ns.take().unwrap_or(started_unix_ns);
                    let wait_s = now - waiting_since_s;
                    let poses = barrier.poses_for_next_round();
                    // When the first pose of the finished round was sent: the same instant
                    // for every robot, since they all hold the same poses when it opens.
                    let finished = barrier.round();
                    let first_sent_s = poses
                        .iter()
                        .filter(|q| q.stamp == finished)
                        .map(|q| q.sent_at_s)
                        .fold(own_published_s, f64::min);
                    for pose in poses {
                        if let Err(e) = self.core.on_neighbour_pose(pose) {
                            tracing::debug!(error = %e, "pose refused");
                        }
                    }
                    self.retarget_and_move(p.retarget_period_s);
                    self.stamp = barrier.advance();
                    debug_assert_eq!(self.stamp, round);
                    let published_unix_ns = self.publish_pose()?;
                    let after = self.clock.now_s();
                    tracing::debug!(round, started_unix_ns, published_unix_ns, barrier_wait_s = wait_s, "round");
                    self.timings.push(RoundTiming { round, ready_unix_ns, started_unix_ns, published_unix_ns, wait_s });
                    rounds += 1;
                    waiting_since_s = after;
                    next_heartbeat_s = after + heartbeat_s;
                    // Round k+1 (this one) was due on the wall clock's first period
                    // boundary after the first round-k pose was sent, so round k+2 is due
                    // one period later. Every robot computes the same instant from the same
                    // poses, so the swarm starts each round together (a robot that paced
                    // from its own start would keep its own phase, and the barrier would
                    // wait for the phase spread); a late round does not shift the grid.
                    own_published_s = published_unix_ns as f64 * 1e-9;
                    let started_unix_s = started_unix_ns as f64 * 1e-9;
                    let first_sent_s = if first_sent_s.is_finite() { first_sent_s } else { started_unix_s };
                    let due_unix_s = next_boundary_s(first_sent_s, p.retarget_period_s) + p.retarget_period_s;
                    next_round_due_s = now + (due_unix_s - started_unix_s);
                    if p.max_rounds.is_some_and(|m| rounds >= m) {
                        finishing = true;
                    }
                    // Take in what arrived while computing before deciding again.
                    self.receive(0.0, &mut heard)?;
                    continue;
                }
                BarrierDecision::Proceed { .. } => wake_s = wake_s.min(next_round_due_s),
                BarrierDecision::Wait { until_s } => wake_s = wake_s.min(until_s),
            }
            if now >= next_heartbeat_s {
                self.publish_pose()?;
                next_heartbeat_s = now + heartbeat_s;
                wake_s = wake_s.min(next_heartbeat_s);
            }
            if let Some(d) = deadline_s {
                wake_s = wake_s.min(d);
            }
            self.receive(wake_s - now, &mut heard)?;
        }
    }

    fn run_async(&mut self) -> Result<StopReason, TransportError> {
        let p = self.params;
        let mut schedule: Option<AsyncSchedule> = None;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(p.seed);
        let deadline_s = p.duration_s;
        let mut heard = Vec::new();
        loop {
            if let Some(reason) = self.stop_reason(deadline_s) {
                return Ok(reason);
            }
            let now = self.clock.now_s();
            let Some(schedule) = schedule.as_mut() else {
                if self.readings_ready(now) {
                    schedule = Some(AsyncSchedule::new(p.async_, now));
                } else {
                    self.receive(MAX_BLOCK_S, &mut heard)?;
                }
                continue;
            };
            for h in heard.drain(..) {
                match h {
                    Heard::Pose(pose, Stamp::Sequence(_)) => {
                        if let Err(e) = self.core.on_neighbour_pose(pose) {
                            tracing::debug!(error = %e, "pose refused");
                        }
                    }
                    Heard::Pose(_, Stamp::Round(_)) => self.wrong_mode_poses += 1,
                    Heard::Join { .. } => {}
                    Heard::Leave { id, .. } => {
                        self.core.forget_neighbour(id);
                    }
                }
            }
            if let Some(u) = schedule.poll(now, &mut rng) {
                let started_unix_ns = clock::unix_ns();
                if let Some(age) = p.async_.max_pose_age_s {
                    let forgotten = self.core.forget_neighbours_older_than(started_unix_ns as f64 * 1e-9 - age);
                    if !forgotten.is_empty() {
                        tracing::info!(?forgotten, "poses too old, neighbours forgotten");
                    }
                    for id in forgotten {
                        self.dropped.push(MemberDrop { id, left: false, at_round: self.stamp });
                    }
                }
                self.retarget_and_move(u.interval_s);
                self.stamp = u.sequence;
                let published_unix_ns = self.publish_pose()?;
                tracing::debug!(sequence = u.sequence, late_s = u.late_s, "update");
                self.timings.push(RoundTiming {
                    round: u.sequence,
                    ready_unix_ns: started_unix_ns,
                    started_unix_ns,
                    published_unix_ns,
                    wait_s: u.late_s,
                });
                if p.max_rounds.is_some_and(|m| u.sequence >= m) {
                    return Ok(StopReason::MaxRounds);
                }
                continue;
            }
            let mut wake_s = schedule.next_due_s();
            if let Some(d) = deadline_s {
                wake_s = wake_s.min(d);
            }
            self.receive(wake_s - now, &mut heard)?;
        }
    }
}

/// Runs one robot until the round limit, the duration or `shutdown`.
///
/// `transport` must have been created on this thread (iceoryx2 ports are not `Send`).
///
/// # Errors
/// [`RunError::Swarm`] for a bad swarm name, [`RunError::Build`] if the core refuses the
/// parameters, [`RunError::Transport`] if the bus fails.
pub fn run<T: Transport>(params: &AgentParams, transport: T, shutdown: &AtomicBool) -> Result<RunReport, RunError> {
    let swarm = SwarmName::new(&params.swarm)?;
    let core = AgentCore::new(params.core.clone(), params.start)?;
    let mut agent = Agent {
        params,
        bus: Bus::new(swarm, transport),
        core,
        clock: clock::Monotonic::start(),
        shutdown,
        inbox: Vec::new(),
        timings: Vec::new(),
        dropped: Vec::new(),
        wrong_mode_poses: 0,
        stamp: 0,
        sensors_heard: BTreeSet::new(),
    };
    let id = params.core.id;
    agent.bus.advertise(TopicKind::Pose { robot_id: id })?;
    agent.bus.advertise(TopicKind::Membership)?;
    agent.bus.subscribe(TopicKind::Membership)?;
    for robot_id in (0..params.max_robots).filter(|&r| r != id) {
        agent.bus.subscribe(TopicKind::Pose { robot_id })?;
    }
    // Readings come at the sensors' rate (tens of Hz) and are used once per round: they
    // are taken with every receive but never wake the loop on their own.
    for sensor_id in 0..params.max_sensors {
        agent.bus.subscribe_polled(TopicKind::Reading { sensor_id })?;
    }
    agent.publish_join()?;
    agent.publish_pose()?;
    tracing::info!(id, mode = ?params.mode, swarm = %params.swarm, start = ?[params.start.x, params.start.y], "agent started");
    let stop = match params.mode {
        Mode::Sync => agent.run_sync()?,
        Mode::Async => agent.run_async()?,
    };
    agent.publish_leave()?;
    // Give the transport a moment to send the last frames (zenoh sends from its own
    // threads): block on it rather than sleeping; what arrives meanwhile is dropped.
    let mut sink = Vec::new();
    agent.bus.receive(Duration::from_secs_f64(FINAL_DRAIN_S), &mut sink)?;
    let body = agent.core.body();
    let report = RunReport {
        id,
        mode: params.mode,
        stop,
        rounds: agent.timings.len() as u64,
        last_stamp: agent.stamp,
        final_position: [body.position.x, body.position.y],
        final_velocity: [body.velocity.x, body.velocity.y],
        light_estimate: agent.core.light_estimate().map(|e| [e.position.x, e.position.y]),
        timings: std::mem::take(&mut agent.timings),
        rejections: agent.core.rejections(),
        bus: agent.bus.stats().into(),
        dropped: std::mem::take(&mut agent.dropped),
        wrong_mode_poses: agent.wrong_mode_poses,
        wall_time_s: agent.clock.now_s(),
    };
    tracing::info!(id, stop = ?report.stop, rounds = report.rounds, position = ?report.final_position, "agent stopped");
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_transport::memory::MemoryHub;

    fn params(id: u32, x: f64, y: f64, extra: &str) -> AgentParams {
        AgentParams::from_toml_str(&format!(
            "id = {id}\nstart = [{x}, {y}]\nswarm = \"rt\"\nmax-robots = 4\nmax-sensors = 9\n{extra}"
        ))
        .unwrap()
    }

    #[test]
    fn a_lone_robot_runs_its_rounds_and_reports_them() {
        let hub = MemoryHub::new();
        let stop = AtomicBool::new(false);
        let report =
            run(&params(0, 0.25, 0.25, "max-rounds = 5\npacing = \"as-fast-as-possible\""), hub.connect(), &stop)
                .unwrap();
        assert_eq!((report.stop, report.rounds, report.last_stamp), (StopReason::MaxRounds, 5, 5));
        // No readings: uniform density, a lone robot heads for the centre (0.5, 0.5).
        assert!(report.final_position[0] > 0.25 && report.final_position[1] > 0.25, "{:?}", report.final_position);
        assert_eq!(report.rejections.estimate_failed, 5);
    }

    #[test]
    fn a_raised_shutdown_flag_stops_at_once_and_says_leave() {
        let hub = MemoryHub::new();
        let swarm = SwarmName::new("rt").unwrap();
        let mut watcher = Bus::new(swarm, hub.connect());
        watcher.subscribe(TopicKind::Membership).unwrap();
        let stop = AtomicBool::new(true);
        let report =
            run(&params(1, 0.5, 0.5, "mode = \"async\"\npacing = \"real-time\""), hub.connect(), &stop).unwrap();
        assert_eq!(report.stop, StopReason::Shutdown);
        let mut got = Vec::new();
        watcher.receive(Duration::from_secs(1), &mut got).unwrap();
        assert!(got.iter().any(|r| matches!(r.message, Message::Leave(LeaveMsg { robot_id: 1, .. }))), "{got:?}");
    }

    #[test]
    fn two_robots_in_lockstep_mirror_each_other() {
        // Unit square, uniform density (no readings): the cells split at x = 0.5 and the
        // targets are (0.25, 0.5) and (0.75, 0.5). Robots at (0.25, 0.25) and (0.75, 0.25)
        // compute every round from the same poses, so they stay mirror images in x = 0.5.
        let hub = MemoryHub::new();
        let extra = "max-rounds = 10\npacing = \"as-fast-as-possible\"\n[sync]\nstart-quorum = 2";
        let stop = AtomicBool::new(false);
        let (a, b) = std::thread::scope(|s| {
            let (ta, tb) = (hub.connect(), hub.connect());
            let stop = &stop;
            let a = s.spawn(move || run(&params(0, 0.25, 0.25, extra), ta, stop).unwrap());
            let b = s.spawn(move || run(&params(1, 0.75, 0.25, extra), tb, stop).unwrap());
            (a.join().unwrap(), b.join().unwrap())
        });
        for r in [&a, &b] {
            assert_eq!((r.stop, r.rounds, r.last_stamp), (StopReason::MaxRounds, 10, 10));
            assert!(r.dropped.is_empty(), "{:?}", r.dropped);
        }
        let (pa, pb) = (a.final_position, b.final_position);
        assert!((pa[0] + pb[0] - 1.0).abs() < 1e-9 && (pa[1] - pb[1]).abs() < 1e-9, "{pa:?} {pb:?}");
        assert!(pa[1] > 0.4, "2 s of body time toward y = 0.5: {pa:?}");
    }
}

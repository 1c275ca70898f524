//! The robot node: one robot's whole behaviour as a deterministic, sans-IO state machine.
//!
//! Why one long file: the node's inputs, outputs and the state both protocol drivers
//! share are one API; about 650 lines, a third of them docs.
//!
//! A driver (the `agent` process, or the simulator) hands the node its inputs, each with
//! the current time, and carries out what it asks for:
//!
//! ```text
//!            Input::Message { message, source }   (a frame off the bus, decoded)
//!  driver ─▶ Input::Tick                          (after a batch of frames, or a wake-up)
//!            Input::Stop                          (shut down cleanly)
//!
//!  driver ◀─ poll_output():  Output::Publish(Message) | Subscribe | Unsubscribe | Unadvertise | Stopped
//!            poll_timeout(): when to call again with Input::Tick at the latest
//!            poll_event():   what the node did (retargets, drops, jumps), for logs and records
//! ```
//!
//! No clock, transport, thread or randomness of its own: time is [`Now`] (a monotonic
//! clock for timeouts, the swarm's wall clock for timestamps and pacing), and the async
//! jitter comes from a ChaCha8 stream seeded by the configuration. Everything the protocol
//! decides lives here: which topics to hear, the trust [`screen`], the sync [`barrier`]
//! (rounds, drops, rejoin, heartbeats, the shared pacing grid, lingering after the last
//! round), the async [`schedule`] (own clock, forgetting old poses), the start waits
//! (readings, quorum) and the stop. The maths it runs is [`crate::core::AgentCore`].
//!
//! # Layout
//! - [`screen`]: who may say what (identity, roster, plausible values, bounded steps).
//! - [`neighbourhood`]: whom the robot hears (everyone, or the robots within its
//!   communication range, found through tile beacons).
//! - [`barrier`]: the sync barrier and membership.
//! - [`schedule`]: the async update clock.
//! - `sync`, `asynchronous` (private): the two protocol drivers over the shared state.
//! - [`report`]: what a run did, as the node reports it.

pub mod barrier;
pub mod neighbourhood;
pub mod report;
pub mod schedule;
pub mod screen;

mod asynchronous;
mod sync;

use std::collections::{BTreeSet, VecDeque};

use bus_schema::message::{JoinMsg, LeaveMsg, Message, PoseMsg, PreviousPose, Stamp};
use bus_schema::topic::TopicKind;
use rand::SeedableRng;

use crate::config::{AgentParams, Mode};
use crate::control::BodyState;
use crate::core::{AgentBuildError, AgentCore, Retarget};

pub use report::{MemberDrop, NodeReport, RoundTiming, StopReason};
use screen::{RoundCeiling, Screen, ScreenParams, Screened, Source, Verdict};

/// Shortest wake-up delay when nothing can be done now, seconds: a deadline that falls
/// due a rounding error early is looked at again just after, never spun on.
const MIN_WAKE_S: f64 = 1e-4;

/// The time as the node sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Now {
    /// Monotonic seconds (any origin): timeouts, heartbeats, schedules.
    pub mono_s: f64,
    /// The swarm's wall clock, seconds since the Unix epoch (the simulator's virtual
    /// clock): pose timestamps, pose ages and the sync pacing grid.
    pub wall_s: f64,
}

impl Now {
    /// Both clocks at `t_s` (the simulator's virtual time, or a test).
    #[must_use]
    pub fn at(t_s: f64) -> Self {
        Self { mono_s: t_s, wall_s: t_s }
    }

    /// The wall clock as Unix nanoseconds (0 before the epoch), the stamp of messages.
    #[must_use]
    pub fn wall_ns(self) -> u64 {
        // Saturating float-to-int: a clock before the epoch stamps 0.
        (self.wall_s * 1e9).round().max(0.0) as u64
    }
}

/// One input to the node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input<'a> {
    /// A decoded message off the bus and the publisher the transport names.
    Message {
        /// The message.
        message: &'a Message,
        /// Its publisher.
        source: Source,
    },
    /// The body's measured state (a real robot's odometry or motion capture, in the
    /// region's frame): the next retarget starts from it instead of the state the node
    /// integrated. A retarget with no new measurement since the last one starts from the
    /// last measurement at rest (the robot's watchdog holds a robot whose pose went
    /// stale). Between retargets the published pose stays the one of the stamp. A state
    /// that is not finite or lies outside the region is refused and counted
    /// ([`NodeReport::body_refused`]).
    Body(BodyState),
    /// Time passed: act on whatever came due.
    Tick,
    /// Shut down cleanly: say Leave and stop.
    Stop,
}

/// Whether frames of a subscribed topic end the driver's wait for input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Every frame wakes the driver (poses, membership).
    OnArrival,
    /// Frames are taken with the next wake-up and never wake the driver on their own
    /// (readings: 50 Hz of them against a 5 Hz round; beacons).
    Polled,
}

/// What the node asks its driver to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Publish this message on its topic.
    Publish(Message),
    /// Start hearing a topic.
    Subscribe {
        /// The topic.
        topic: TopicKind,
        /// How its frames wake the driver.
        wake: Wake,
    },
    /// Stop hearing a topic.
    Unsubscribe(TopicKind),
    /// Stop publishing on a topic: its publisher, and the latest frame a later
    /// subscriber would get from it, go (a robot's beacons on a tile it left).
    Unadvertise(TopicKind),
    /// The node has stopped (after its Leave was published): the run is over.
    Stopped(StopReason),
}

/// What the node did, for logs, records and the simulator's invariant checks.
#[derive(Debug, Clone, PartialEq)]
pub enum NodeEvent {
    /// A round (sync) or update (async) was computed and its pose published.
    Retargeted {
        /// The round or sequence published.
        stamp: u64,
        /// When.
        at: Now,
        /// The neighbour poses the cell was built from.
        used: Vec<crate::core::NeighbourPose>,
        /// The retarget: cell, target, light in use.
        retarget: Box<Retarget>,
        /// The body before the move.
        from: BodyState,
        /// The body states after each integration step of the move, in order.
        path: Vec<BodyState>,
    },
    /// A member left this robot's membership.
    Dropped(MemberDrop),
    /// The swarm was ahead: the robot jumped to its round.
    Jumped {
        /// The own round before.
        from: u64,
        /// The round jumped to.
        to: u64,
    },
    /// A message was refused by the screen.
    Refused(screen::Refusal),
}

/// Why a node cannot start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NodeBuildError {
    /// The robot core refused the parameters.
    #[error(transparent)]
    Core(#[from] AgentBuildError),
}

/// What both protocol drivers share: the robot's maths, the screen, the outputs.
#[derive(Debug)]
struct Shared {
    params: AgentParams,
    core: AgentCore,
    screen: Screen,
    outputs: VecDeque<Output>,
    events: VecDeque<NodeEvent>,
    record_events: bool,
    /// The stamp (round or sequence) of the pose this robot last published.
    stamp: u64,
    /// The pose published for the current stamp's previous one (sync: round `stamp - 1`).
    previous: Option<PreviousPose>,
    sensors_heard: BTreeSet<u32>,
    started_at: Now,
    report: NodeReport,
    stopped: bool,
    /// The latest measured body state, and whether it is new since the last retarget.
    measured: Option<(BodyState, bool)>,
    /// Whom the robot hears when it has a communication range (`None`: everyone).
    neighbourhood: Option<neighbourhood::Neighbourhood>,
    /// The stamp the neighbourhood last followed the robot's position at.
    neighbourhood_stamp: Option<u64>,
}

impl Shared {
    fn id(&self) -> u32 {
        self.params.core.id
    }

    fn stamp_of(&self, value: u64) -> Stamp {
        match self.params.mode {
            Mode::Sync => Stamp::Round(value),
            Mode::Async => Stamp::Sequence(value),
        }
    }

    fn event(&mut self, e: impl FnOnce() -> NodeEvent) {
        if self.record_events {
            self.events.push_back(e());
        }
    }

    /// Publishes the pose of a new stamp at `now`; returns when (wall seconds).
    fn publish_pose(&mut self, now: Now) -> f64 {
        self.report.last_published_ns = now.wall_ns();
        self.publish_pose_again(now);
        now.wall_s
    }

    /// Re-publishes the pose of the current stamp unchanged, with the time it was first
    /// published (a heartbeat: the round's pose is one value).
    /// With a communication range, a beacon follows on the robot's tile when one is due.
    fn publish_pose_again(&mut self, now: Now) {
        let body = self.core.body();
        let stamp = self.stamp_of(self.stamp);
        self.outputs.push_back(Output::Publish(Message::Pose(PoseMsg {
            robot_id: self.id(),
            stamp,
            position: [body.position.x, body.position.y],
            velocity: [body.velocity.x, body.velocity.y],
            timestamp_ns: self.report.last_published_ns,
            previous: self.previous,
        })));
        let id = self.id();
        if let Some(beacon) = self.neighbourhood.as_mut().and_then(|n| n.beacon_due(id, stamp, body.position, now)) {
            self.outputs.push_back(Output::Publish(beacon));
        }
    }

    /// Whether robot `id`'s poses and membership messages are taken.
    fn hears(&self, id: u32) -> bool {
        self.neighbourhood.as_ref().is_none_or(|n| n.hears(id))
    }

    fn publish_join(&mut self, now: Now) {
        let m = Message::Join(JoinMsg { robot_id: self.id(), round: self.stamp, timestamp_ns: now.wall_ns() });
        self.outputs.push_back(Output::Publish(m));
    }

    /// Whether the readings wanted before the first round are in, or the wait is over.
    fn readings_ready(&self, now: Now) -> bool {
        // Against the deadline the node reports, not `now - start >= timeout`: in floats
        // the two disagree by a rounding error, and a driver woken at the deadline would
        // be told to wake at it again.
        self.sensors_heard.len() >= self.params.start_readings as usize || now.mono_s >= self.readings_deadline_s()
    }

    /// When the start-readings wait ends by itself (monotonic seconds).
    fn readings_deadline_s(&self) -> f64 {
        self.started_at.mono_s + self.params.sync.start_timeout_s
    }

    /// Retargets at `now` against the neighbours the core holds, moves the body for
    /// `body_time_s` of body time and records the event; returns the pose before the move.
    fn retarget_and_move(&mut self, now: Now, body_time_s: f64, stamp: u64) -> PreviousPose {
        // The pose broadcast for the stamp being left, which `previous` repeats.
        let published = self.core.body();
        if let Some((measured, fresh)) = self.measured.as_mut() {
            let start =
                if *fresh { *measured } else { BodyState { velocity: crate::geometry::Vector::zeros(), ..*measured } };
            *fresh = false;
            self.core.set_body(start);
        }
        let from = self.core.body();
        let used: Vec<crate::core::NeighbourPose> =
            if self.record_events { self.core.neighbours().values().copied().collect() } else { Vec::new() };
        // Pose ages (for a cell buffer) are taken on the swarm clock the poses carry.
        let retarget = self.core.retarget_at(now.wall_s);
        let steps = (body_time_s / self.params.dt_s).round().max(1.0) as u64;
        let mut path = Vec::with_capacity(if self.record_events { steps as usize } else { 0 });
        for _ in 0..steps {
            let b = self.core.step(self.params.dt_s);
            if self.record_events {
                path.push(b);
            }
        }
        self.event(|| NodeEvent::Retargeted { stamp, at: now, used, retarget: Box::new(retarget), from, path });
        PreviousPose {
            position: [published.position.x, published.position.y],
            velocity: [published.velocity.x, published.velocity.y],
            timestamp_ns: self.report.last_published_ns,
        }
    }

    /// Repeats the last pose, says Leave and stops.
    fn stop(&mut self, now: Now, reason: StopReason) {
        if self.stopped {
            return;
        }
        self.stopped = true;
        // The last pose goes out once more: no later pose carries it (as `previous`), so
        // one lost frame would otherwise cost every listener the last round.
        self.publish_pose_again(now);
        let m = Message::Leave(LeaveMsg { robot_id: self.id(), round: self.stamp, timestamp_ns: now.wall_ns() });
        self.outputs.push_back(Output::Publish(m));
        self.report.stop = Some(reason);
        self.outputs.push_back(Output::Stopped(reason));
    }

    /// The stop due at `now` by the duration limit, if any.
    fn duration_over(&self, now: Now) -> bool {
        self.duration_deadline_s().is_some_and(|deadline| now.mono_s >= deadline)
    }

    fn duration_deadline_s(&self) -> Option<f64> {
        self.params.duration_s.map(|d| self.started_at.mono_s + d)
    }
}

#[derive(Debug)]
enum Driver {
    Sync(sync::SyncDriver),
    Async(asynchronous::AsyncDriver),
}

/// One robot: the maths of [`AgentCore`], the trust [`Screen`] and the mode's protocol.
#[derive(Debug)]
pub struct Node {
    shared: Shared,
    driver: Driver,
}

impl Node {
    /// A node with `params`, started at `now`: it asks to hear every robot of the roster
    /// and every sensor, and to publish a Join and its start pose.
    ///
    /// # Errors
    /// [`NodeBuildError`] if the core refuses the parameters.
    pub fn new(params: AgentParams, now: Now) -> Result<Self, NodeBuildError> {
        let core = AgentCore::new(params.core.clone(), params.start)?;
        let screen = Screen::new(ScreenParams {
            me: Some(params.core.id),
            region: params.core.region.clone(),
            mode: params.mode,
            max_robots: params.max_robots,
            max_sensors: params.max_sensors,
            sensor_positions: params.sensor_positions.clone(),
            limits: params.core.pose_limits,
        });
        let report = NodeReport::new(params.core.id, params.mode);
        let rng = rand_chacha::ChaCha8Rng::seed_from_u64(params.seed);
        let driver = match params.mode {
            Mode::Sync => Driver::Sync(sync::SyncDriver::new(&params, now)),
            Mode::Async => Driver::Async(asynchronous::AsyncDriver::new(rng)),
        };
        let mut shared = Shared {
            core,
            screen,
            outputs: VecDeque::new(),
            events: VecDeque::new(),
            record_events: false,
            stamp: 0,
            previous: None,
            sensors_heard: BTreeSet::new(),
            started_at: now,
            report,
            stopped: false,
            measured: None,
            neighbourhood: None,
            neighbourhood_stamp: None,
            params,
        };
        let id = shared.id();
        if let Some(range_m) = shared.params.core.range_m {
            let (region, at) = (&shared.params.core.region, shared.core.body().position);
            let (n, outputs) = neighbourhood::Neighbourhood::new(range_m, region, at, shared.params.sync.heartbeat_s());
            shared.outputs.extend(outputs);
            shared.neighbourhood = Some(n);
            shared.neighbourhood_stamp = Some(0);
        } else {
            for robot_id in (0..shared.params.max_robots).filter(|&r| r != id) {
                shared
                    .outputs
                    .push_back(Output::Subscribe { topic: TopicKind::Robot { robot_id }, wake: Wake::OnArrival });
            }
        }
        for sensor_id in 0..shared.params.max_sensors {
            shared.outputs.push_back(Output::Subscribe { topic: TopicKind::Sensor { sensor_id }, wake: Wake::Polled });
        }
        shared.publish_join(now);
        shared.publish_pose(now);
        let mut node = Self { shared, driver };
        node.drive(now);
        Ok(node)
    }

    /// Keeps [`NodeEvent`]s for [`Node::poll_event`] (off by default: a process logs
    /// from the report, the simulator records from the events).
    pub fn record_events(&mut self, on: bool) {
        self.shared.record_events = on;
    }

    /// This robot's id.
    #[must_use]
    pub fn id(&self) -> u32 {
        self.shared.id()
    }

    /// The robot's maths and state (body, target, neighbours, estimate).
    #[must_use]
    pub fn core(&self) -> &AgentCore {
        &self.shared.core
    }

    /// The trust screen (its counters).
    #[must_use]
    pub fn screen(&self) -> &Screen {
        &self.shared.screen
    }

    /// The round (sync) or sequence (async) of the pose last published.
    #[must_use]
    pub fn stamp(&self) -> u64 {
        self.shared.stamp
    }

    /// Whether the node has stopped.
    #[must_use]
    pub fn is_stopped(&self) -> bool {
        self.shared.stopped
    }

    /// The sync barrier (sync mode only).
    #[must_use]
    pub fn barrier(&self) -> Option<&barrier::SyncBarrier> {
        match &self.driver {
            Driver::Sync(s) => Some(s.barrier()),
            Driver::Async(_) => None,
        }
    }

    /// Feeds one input at `now`. A message only updates what the node knows; a tick lets
    /// the protocol act on everything due. A driver hands over every frame that arrived
    /// together (one `receive`), then ticks once: the node decides on the whole batch
    /// (a robot resumed after a freeze jumps to where the swarm is now, not to where it
    /// was in the oldest frame buffered).
    pub fn handle(&mut self, now: Now, input: Input<'_>) {
        if self.shared.stopped {
            return;
        }
        match input {
            Input::Message { message, source } => self.on_message(now, message, source),
            Input::Body(body) => self.on_body(body),
            Input::Tick => self.drive(now),
            Input::Stop => {
                self.finish(now);
                self.shared.stop(now, StopReason::Shutdown);
            }
        }
    }

    /// The next thing to do, if any.
    pub fn poll_output(&mut self) -> Option<Output> {
        let out = self.shared.outputs.pop_front();
        if let Some(Output::Subscribe { topic: TopicKind::Robot { .. } | TopicKind::Tile { .. }, .. }) = out {
            self.shared.report.subscriptions += 1;
        }
        out
    }

    /// The next event, if any (see [`Node::record_events`]).
    pub fn poll_event(&mut self) -> Option<NodeEvent> {
        self.shared.events.pop_front()
    }

    /// When to call [`Node::handle`] with [`Input::Tick`] at the latest (monotonic
    /// seconds); `None` once stopped.
    #[must_use]
    pub fn poll_timeout(&self) -> Option<f64> {
        if self.shared.stopped {
            return None;
        }
        let mode_wake = match &self.driver {
            Driver::Sync(s) => s.wake_s(&self.shared),
            Driver::Async(a) => a.wake_s(&self.shared),
        };
        Some(self.shared.duration_deadline_s().map_or(mode_wake, |d| d.min(mode_wake)))
    }

    /// The report so far (final once stopped).
    #[must_use]
    pub fn report(&self) -> NodeReport {
        let mut r = self.shared.report.clone();
        let body = self.shared.core.body();
        r.rounds = r.timings.len() as u64;
        r.last_stamp = self.shared.stamp;
        r.final_position = [body.position.x, body.position.y];
        r.final_velocity = [body.velocity.x, body.velocity.y];
        r.light_estimate = self.shared.core.light_estimate().map(|e| [e.position.x, e.position.y]);
        r.core = self.shared.core.rejections();
        r.accepted = self.shared.screen.accepted();
        r.refused = self.shared.screen.refusals();
        r.ignored = self.shared.screen.ignored();
        r.neighbours_heard = self.shared.neighbourhood.as_ref().map(|n| n.heard().count() as u64);
        r
    }

    /// Whom the robot hears, when it has a communication range.
    #[must_use]
    pub fn neighbourhood(&self) -> Option<&neighbourhood::Neighbourhood> {
        self.shared.neighbourhood.as_ref()
    }

    fn ceiling(&self, now: Now) -> RoundCeiling {
        match &self.driver {
            Driver::Sync(s) => s.ceiling(&self.shared, now),
            Driver::Async(_) => RoundCeiling(u64::MAX),
        }
    }

    fn on_message(&mut self, now: Now, message: &Message, source: Source) {
        let ceiling = self.ceiling(now);
        let verdict = self.shared.screen.screen(message, source, now.mono_s, ceiling);
        let screened = match verdict {
            Verdict::Accepted(s) => s,
            Verdict::Ignored => return,
            Verdict::Refused(r) => {
                self.shared.event(|| NodeEvent::Refused(r));
                return;
            }
        };
        if let Screened::Reading(r) = screened {
            // Refusals (a sensor's glitch) are counted by the core.
            if self.shared.core.on_reading(r).is_ok() {
                self.shared.sensors_heard.insert(r.sensor_id);
            }
            return;
        }
        if !self.neighbourhood_takes(screened) {
            return;
        }
        match &mut self.driver {
            Driver::Sync(s) => s.on_screened(now, screened),
            Driver::Async(a) => a.on_screened(&mut self.shared, screened),
        }
    }

    fn on_body(&mut self, body: BodyState) {
        let finite = [body.position.x, body.position.y, body.velocity.x, body.velocity.y].iter().all(|v| v.is_finite());
        if finite && self.shared.params.core.region.contains(body.position) {
            self.shared.measured = Some((body, true));
            self.shared.report.body_measurements += 1;
        } else {
            self.shared.report.body_refused += 1;
        }
    }

    /// With a communication range: subscribes to robots a beacon or pose shows near,
    /// and tells whether a membership message or pose is from a robot heard (frames of a
    /// robot just unsubscribed may still be in flight).
    fn neighbourhood_takes(&mut self, screened: Screened) -> bool {
        let me = self.shared.core.body().position;
        let computed = !self.shared.report.timings.is_empty();
        let Some(n) = self.shared.neighbourhood.as_mut() else { return true };
        match screened {
            Screened::Beacon { id, position, .. } => {
                if let Some(out) = n.saw(id, position, me) {
                    self.shared.outputs.push_back(out);
                }
                false
            }
            Screened::Pose { pose, .. } => match n.posed(pose.id, pose.position) {
                None => false,
                Some(first) => {
                    if first && computed && (pose.position - me).norm() <= n.range_m() {
                        self.shared.report.late_neighbours += 1;
                    }
                    true
                }
            },
            Screened::Join { id, .. } | Screened::Leave { id, .. } => self.shared.hears(id),
            Screened::Reading(_) | Screened::LightTruth(_) => true,
        }
    }

    fn drive(&mut self, now: Now) {
        if self.shared.stopped {
            return;
        }
        if self.shared.duration_over(now) {
            self.finish(now);
            self.shared.stop(now, StopReason::Duration);
            return;
        }
        self.drive_mode(now);
        if self.follow_neighbourhood(now) {
            // Robots left the neighbourhood: the barrier may open without them.
            self.drive_mode(now);
        }
    }

    fn drive_mode(&mut self, now: Now) {
        match &mut self.driver {
            Driver::Sync(s) => s.drive(&mut self.shared, now),
            Driver::Async(a) => a.drive(&mut self.shared, now),
        }
    }

    /// After a new stamp, the neighbourhood follows the robot: its tiles (a robot that
    /// moved to another tile beacons there now; its pose of the stamp went out before),
    /// and the robots now too far to matter, which are forgotten. Returns whether any was.
    fn follow_neighbourhood(&mut self, now: Now) -> bool {
        let shared = &mut self.shared;
        if shared.stopped || shared.neighbourhood_stamp == Some(shared.stamp) {
            return false;
        }
        let me = shared.core.body().position;
        let (id, stamp) = (shared.id(), shared.stamp_of(shared.stamp));
        let Some(n) = shared.neighbourhood.as_mut() else { return false };
        shared.neighbourhood_stamp = Some(shared.stamp);
        let (outputs, gone) = n.moved(me);
        let retiled = outputs.iter().any(|o| matches!(o, Output::Unadvertise(_)));
        shared.outputs.extend(outputs);
        if retiled && let Some(beacon) = n.beacon_due(id, stamp, me, now) {
            shared.outputs.push_back(Output::Publish(beacon));
        }
        for &id in &gone {
            if let Driver::Sync(s) = &mut self.driver {
                s.release(id);
            }
            forget(shared, id);
        }
        !gone.is_empty()
    }

    fn finish(&mut self, now: Now) {
        self.shared.report.wall_time_s = now.mono_s - self.shared.started_at.mono_s;
    }
}

/// Forgets a neighbour everywhere the node holds it: the core's pose and the screen's
/// binding of its id to a source.
fn forget(shared: &mut Shared, id: u32) {
    shared.core.forget_neighbour(id);
    shared.screen.release_robot(id);
}

//! The node engine: N robot [`Node`]s and M simulated sensors on a simulated bus, in
//! virtual time, with the faults of a [`FaultPlan`].
//!
//! A discrete-event loop: every event (a frame arriving, a node's wake-up, a sensor's
//! sampling time, the start or end of a fault) has a virtual time, and events of one
//! time run in a fixed order (faults, sensors, frames, wake-ups), then in the order they
//! were scheduled, so a run is a pure function of the scenario and the plan. Each robot
//! runs on its own clock ([`ClockModel`]: offset and drift); its node is handed the time
//! on that clock. A robot's computing time ([`FaultPlan::compute_s`]) delays its
//! outputs. A frozen robot hears nothing until it resumes, then everything at once; a
//! crashed one is gone from the bus until its restart (a new process: new sources,
//! round 0).
//!
//! The records are built from what the nodes did (their [`NodeEvent`]s), not from a
//! second model: sync rounds at body time `round * retarget-period-s`, async updates at
//! the virtual time they ran. [`Checks`] sees every step of the run (the chaos
//! invariants hook in there).
//!
//! Why a long file: the event loop and one handler per event (start, deliver, wake, sensor,
//! fault, stranger) share the world's state; the records and the stranger are modules apart.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

use bus_schema::message::Message;
use bus_schema::topic::TopicKind;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot::config::{AgentParams, Mode, Pacing};
use robot::control::BodyState;
use robot::geometry::Point;
use robot::node::screen::Source;
use robot::node::{Input, Node, NodeEvent, Now, Output};
use sensor::config::{SensorParams, SourceParams};
use sensor::sensor::{ReadingSource, SensorCore};

use crate::scenario::Scenario;
use crate::sim::faults::{ClockModel, Fault, FaultPlan};
use crate::sim::network::{Delivery, Endpoint, Network};
use crate::sim::stranger::Stranger;

mod records;
use crate::sim::{CELLS_RECORDED_UP_TO, ReadingRecord, SimulateError, Simulation};

/// Source ids: robots' publishers, sensors' and the stranger's, never equal.
fn robot_source(robot: usize, incarnation: u32) -> u64 {
    (1 << 48) | (u64::from(incarnation) << 32) | robot as u64
}
fn sensor_source(sensor: usize) -> u64 {
    (2 << 48) | sensor as u64
}
fn stranger_source(k: u64) -> u64 {
    (3 << 48) | k
}
/// The simulated light's publisher (the harness's observer in a process run).
const LIGHT_SOURCE: u64 = 4 << 48;

/// What the run's checks see: every node after every step, and what it published.
pub trait Checks {
    /// Robot `robot`'s node after it handled an input at virtual time `t_s`.
    fn after_step(&mut self, _t_s: f64, _robot: usize, _node: &Node) {}
    /// Robot `robot` did `event` at virtual time `t_s`.
    fn on_event(&mut self, _t_s: f64, _robot: usize, _event: &NodeEvent) {}
    /// A genuine robot published `message` at `t_s`.
    fn on_publish(&mut self, _t_s: f64, _robot: usize, _message: &Message) {}
    /// Robot `robot`'s node was handed a message (to count deliveries).
    fn on_delivered(&mut self, _robot: usize) {}
    /// Robot `robot` crashed (its node and counts are gone) at `t_s`.
    fn on_crash(&mut self, _t_s: f64, _robot: usize, _node: &Node) {}
    /// Every retarget period of virtual time: the robots' nodes (`None`: not running).
    fn sample(&mut self, _t_s: f64, _nodes: &[Option<&Node>]) {}
    /// Robot `robot` asked to be woken at `t_s` again and again without time moving on
    /// (a livelock: the world stops the run there).
    fn on_livelock(&mut self, _t_s: f64, _robot: usize) {}
    /// The run is over at `t_s`.
    fn at_end(&mut self, _t_s: f64, _nodes: &[Option<&Node>]) {}
}

impl<C: Checks + ?Sized> Checks for &mut C {
    fn after_step(&mut self, t_s: f64, robot: usize, node: &Node) {
        (**self).after_step(t_s, robot, node);
    }
    fn on_event(&mut self, t_s: f64, robot: usize, event: &NodeEvent) {
        (**self).on_event(t_s, robot, event);
    }
    fn on_publish(&mut self, t_s: f64, robot: usize, message: &Message) {
        (**self).on_publish(t_s, robot, message);
    }
    fn on_delivered(&mut self, robot: usize) {
        (**self).on_delivered(robot);
    }
    fn on_crash(&mut self, t_s: f64, robot: usize, node: &Node) {
        (**self).on_crash(t_s, robot, node);
    }
    fn sample(&mut self, t_s: f64, nodes: &[Option<&Node>]) {
        (**self).sample(t_s, nodes);
    }
    fn on_livelock(&mut self, t_s: f64, robot: usize) {
        (**self).on_livelock(t_s, robot);
    }
    fn at_end(&mut self, t_s: f64, nodes: &[Option<&Node>]) {
        (**self).at_end(t_s, nodes);
    }
}

/// Wake-ups of one robot at one instant after which the world calls it a livelock (a
/// node asks for "now" once after it acted; a thousand times is a node that never
/// moves its timeout on).
const LIVELOCK_WAKES: u32 = 1000;

/// Checks nothing.
struct NoChecks;
impl Checks for NoChecks {}

#[derive(Debug, Clone, PartialEq)]
enum Event {
    Fault {
        index: usize,
        start: bool,
    },
    SensorTick(usize),
    /// Boxed: a message is hundreds of bytes, and the queue moves its entries on every
    /// push and pop.
    Deliver(Box<Delivery>),
    /// Robot `robot`'s wake-up, live while it is the robot's [`Robot::wake`] (`seq` is
    /// the queue's sequence number of both).
    Wake {
        robot: usize,
        seq: u64,
    },
    Hostile(usize),
    Start(usize),
    Sample,
}

impl Event {
    /// Events of one time run in this order.
    fn rank(&self) -> u8 {
        match self {
            Event::Fault { .. } => 0,
            Event::Start(_) => 1,
            Event::SensorTick(_) => 2,
            Event::Deliver(_) => 3,
            Event::Hostile(_) => 4,
            Event::Wake { .. } => WAKE_RANK,
            Event::Sample => 6,
        }
    }
}

/// [`Event::rank`] of a wake-up.
const WAKE_RANK: u8 = 5;

/// Where a robot's wake-up stands in the queue among the robot's others (all of one rank).
#[derive(Debug, Clone, Copy, PartialEq)]
struct WakeKey {
    t_s: f64,
    seq: u64,
}

impl WakeKey {
    /// Whether the queue pops `self` no later than `other`.
    fn precedes(self, other: WakeKey) -> bool {
        self.t_s.total_cmp(&other.t_s).then(self.seq.cmp(&other.seq)).is_le()
    }
}

#[derive(Debug)]
struct Scheduled {
    t_s: f64,
    rank: u8,
    seq: u64,
    event: Event,
}

impl PartialEq for Scheduled {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o).is_eq()
    }
}
impl Eq for Scheduled {}
impl PartialOrd for Scheduled {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Scheduled {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.t_s.total_cmp(&o.t_s).then(self.rank.cmp(&o.rank)).then(self.seq.cmp(&o.seq))
    }
}

/// One robot's slot: its node (while it runs), and what the world keeps of it.
#[derive(Debug)]
struct Robot {
    params: AgentParams,
    node: Option<Node>,
    incarnation: u32,
    clock: ClockModel,
    compute_s: f64,
    /// Virtual time the current process started.
    started_s: f64,
    /// Whether a process of it has started.
    ran: bool,
    /// The node's next wake-up, as the queue orders it; `None` once it fired or was
    /// called off (the node stopped, crashed, froze or restarted).
    wake: Option<WakeKey>,
    /// The keys of this robot's wake-ups in the queue (a few: each one queued came before
    /// all those already there). A new wake-up that comes after one of them is not
    /// queued: the earlier one, when it comes up, queues it (with its own key, so the
    /// order of the events that act is the same; only stale entries, which never acted,
    /// are no longer popped). Otherwise every frame, which moves a node's wake-up, left
    /// one more stale entry in the queue: at 32 robots, thousands of them, and a quarter
    /// of a run in the queue's pops.
    queued_wakes: Vec<WakeKey>,
    frozen_until_s: Option<f64>,
    held: Vec<Delivery>,
    /// Body states over time for the trace: (virtual time, state, target).
    timeline: Vec<(f64, BodyState, Point)>,
    /// Light estimate over time.
    estimates: Vec<(f64, Point)>,
}

impl Robot {
    fn now(&self, t_s: f64) -> Now {
        let local = self.clock.local_s(t_s);
        Now { mono_s: local, wall_s: local }
    }
}

/// One robot's retarget of a sync round.
#[derive(Debug, Clone, Copy)]
struct RoundPart {
    robot: u32,
    cost: f64,
    /// Distance to its target, metres.
    residual_m: f64,
    /// Its convergence tolerance in its cell, metres.
    tolerance_m: f64,
    fallback: bool,
    position: Point,
    estimate: Option<Point>,
}

/// What a run of the world produced.
#[derive(Debug)]
pub struct WorldRun {
    /// The records.
    pub simulation: Simulation,
    /// Frames the bus carried and lost.
    pub frames_published: u64,
    /// Frames lost by the links or cuts.
    pub frames_lost: u64,
    /// Frames refused at the publisher: a stranger's on a member's topic.
    pub frames_refused: u64,
    /// Each robot's final report, by id (of its last process).
    pub reports: Vec<Option<robot::node::NodeReport>>,
}

/// The world of one run.
pub struct World<'a> {
    scenario: &'a Scenario,
    mode: Mode,
    plan: FaultPlan,
    net: Network,
    rng: ChaCha8Rng,
    queue: BinaryHeap<Reverse<Scheduled>>,
    seq: u64,
    robots: Vec<Robot>,
    sensors: Vec<SensorCore>,
    end_s: f64,
    checks: Box<dyn Checks + 'a>,
    progress: Box<dyn FnMut(u32, u32) + 'a>,
    sim: Simulation,
    /// Sync: per round, the robots' retargets of that round.
    round_parts: BTreeMap<u64, Vec<RoundPart>>,
    record_cells: bool,
    hostile_sent: u64,
    /// Per fault of the plan: whether it was a crash that killed a running process.
    killed: Vec<bool>,
}

impl<'a> World<'a> {
    /// The world of `scenario` in `mode` with the faults of `plan`: robots start at their
    /// join times, sensors sample every retarget period.
    ///
    /// # Errors
    /// [`SimulateError::Robot`] if a robot's parameters are refused.
    pub fn new(scenario: &'a Scenario, mode: Mode, plan: FaultPlan) -> Result<Self, SimulateError> {
        let initial = scenario.lifetimes.iter().filter(|l| !l.joins_mid_run()).count();
        let mut robots = Vec::with_capacity(scenario.robots.len());
        for (i, life) in scenario.lifetimes.iter().enumerate() {
            let id = u32::try_from(i).unwrap_or(u32::MAX);
            let quorum = if life.joins_mid_run() { 1 } else { initial };
            let raw = scenario.agent_config(id, mode, Pacing::RealTime, quorum);
            let mut raw = raw;
            raw.swarm = "sim".to_owned();
            raw.swarm_size = scenario.robots.len() + scenario.sensors.len() + 1;
            let params = raw.validate().map_err(|e| SimulateError::Robot { id, reason: e.to_string() })?;
            robots.push(Robot {
                params,
                node: None,
                incarnation: 0,
                clock: plan.clock(i),
                compute_s: plan.compute_s(i),
                started_s: life.joins_at_s,
                ran: false,
                wake: None,
                queued_wakes: Vec::new(),
                frozen_until_s: None,
                held: Vec::new(),
                timeline: Vec::new(),
                estimates: Vec::new(),
            });
        }
        let sp = &scenario.file.sensors;
        let rate_hz = 1.0 / scenario.file.parameters.retarget_period_s;
        let sensors = scenario
            .sensors
            .iter()
            .enumerate()
            .map(|(j, q)| {
                let params = SensorParams {
                    id: u32::try_from(j).unwrap_or(u32::MAX),
                    position: [q.x, q.y],
                    swarm: None,
                    swarm_size: None,
                    rate_hz,
                    source: SourceParams::Simulated {
                        noise_std: sp.noise_std,
                        ambient: sp.ambient,
                        seed: scenario.file.seed,
                    },
                };
                let source = ReadingSource::new(&params, None, None);
                SensorCore::new(&params, source)
            })
            .collect();
        let mut world = Self {
            scenario,
            mode,
            net: Network::default(),
            rng: ChaCha8Rng::seed_from_u64(scenario.file.seed ^ 0x5EED_0FB0),
            queue: BinaryHeap::new(),
            seq: 0,
            robots,
            sensors,
            end_s: match mode {
                // A sync swarm runs its rounds to the end; a stalled one takes longer.
                Mode::Sync => scenario.file.duration_s + 120.0,
                Mode::Async => scenario.file.duration_s,
            },
            checks: Box::new(NoChecks),
            progress: Box::new(|_, _| {}),
            sim: Simulation {
                min_pair_distance: f64::INFINITY,
                contacts: scenario.file.parameters.robot_radius_m.map(|_| 0),
                light_true_final: scenario.light.position,
                ..Simulation::default()
            },
            round_parts: BTreeMap::new(),
            record_cells: scenario.robots.len() <= CELLS_RECORDED_UP_TO,
            hostile_sent: 0,
            killed: vec![false; plan.faults.len()],
            plan,
        };
        for i in 0..world.robots.len() {
            let robot_id = u32::try_from(i).unwrap_or(u32::MAX);
            world.net.reserve(TopicKind::Robot { robot_id }, Endpoint::Robot(i));
        }
        for j in 0..world.sensors.len() {
            let sensor_id = u32::try_from(j).unwrap_or(u32::MAX);
            world.net.reserve(TopicKind::Sensor { sensor_id }, Endpoint::Sensor(j));
        }
        world.net.reserve(TopicKind::Light, Endpoint::Observer);
        for (index, f) in world.plan.faults.clone().iter().enumerate() {
            let (from, to) = f.window_s();
            world.schedule(from, Event::Fault { index, start: true });
            if to.is_finite() {
                world.schedule(to, Event::Fault { index, start: false });
            }
        }
        for j in 0..world.sensors.len() {
            world.schedule(0.0, Event::SensorTick(j));
        }
        for (i, life) in scenario.lifetimes.iter().enumerate() {
            world.schedule(life.joins_at_s, Event::Start(i));
            if let Some(d) = life.dies_at_s {
                // The scenario's death: the process is killed, never restarted.
                let index = world.plan.faults.len();
                world.plan.faults.push(Fault::Crash { robot: i as u32, at_s: d, restart_after_s: None });
                world.killed.push(false);
                world.schedule(d, Event::Fault { index, start: true });
            }
        }
        Ok(world)
    }

    /// Runs `checks` at every step.
    #[must_use]
    pub fn with_checks(mut self, checks: impl Checks + 'a) -> Self {
        self.checks = Box::new(checks);
        self
    }

    /// Calls `progress(step, steps)` as virtual time passes.
    #[must_use]
    pub fn with_progress(mut self, progress: impl FnMut(u32, u32) + 'a) -> Self {
        self.progress = Box::new(progress);
        self
    }

    /// Keeps (or not) every robot's cell at every retarget in the records.
    #[must_use]
    pub fn record_cells(mut self, on: bool) -> Self {
        self.record_cells = on;
        self
    }

    fn schedule(&mut self, t_s: f64, event: Event) {
        self.seq += 1;
        let rank = event.rank();
        self.queue.push(Reverse(Scheduled { t_s, rank, seq: self.seq, event }));
    }

    /// Makes robot `i`'s next wake-up `t_s`, in place of the one it had; it is queued
    /// unless one of the robot's queued wake-ups comes before it.
    fn schedule_wake(&mut self, i: usize, t_s: f64) {
        self.seq += 1;
        let key = WakeKey { t_s, seq: self.seq };
        self.robots[i].wake = Some(key);
        self.queue_wake_unless_preceded(i, key);
    }

    /// Robot `i`'s queued wake-up `key` came up: whether it is the robot's wake-up (then
    /// it is used up). If the robot's wake-up is a later one that nothing queued comes
    /// before, that one is queued now.
    fn wake_came_up(&mut self, i: usize, key: WakeKey) -> bool {
        let r = &mut self.robots[i];
        r.queued_wakes.retain(|q| *q != key);
        match r.wake {
            Some(w) if w == key => {
                r.wake = None;
                r.frozen_until_s.is_none()
            }
            Some(w) => {
                self.queue_wake_unless_preceded(i, w);
                false
            }
            None => false,
        }
    }

    /// Queues robot `i`'s wake-up `key` (with its own key) unless one of the robot's
    /// queued wake-ups comes no later: that one queues it when it comes up.
    fn queue_wake_unless_preceded(&mut self, i: usize, key: WakeKey) {
        let r = &mut self.robots[i];
        if r.queued_wakes.iter().any(|q| q.precedes(key)) {
            return;
        }
        r.queued_wakes.push(key);
        let event = Event::Wake { robot: i, seq: key.seq };
        self.queue.push(Reverse(Scheduled { t_s: key.t_s, rank: WAKE_RANK, seq: key.seq, event }));
    }

    /// Runs to the scenario's end and builds the records.
    pub fn run(mut self) -> WorldRun {
        let dt = self.scenario.file.parameters.dt_s;
        let steps = self.scenario.steps;
        let mut next_progress = 0;
        let mut last_t = 0.0;
        // (robot, instant, wake-ups of it at that instant)
        let mut repeated_wake = (usize::MAX, f64::NAN, 0_u32);
        self.schedule(0.0, Event::Sample);
        while let Some(Reverse(s)) = self.queue.pop() {
            if s.t_s > self.end_s + 1e-9 || self.all_done(s.t_s) {
                break;
            }
            let step = (s.t_s / dt) as u32;
            if step >= next_progress {
                (self.progress)(step.min(steps), steps);
                next_progress = step + 64;
            }
            match s.event {
                Event::Fault { index, start } => self.fault(s.t_s, index, start),
                Event::Start(i) => self.start_robot(s.t_s, i),
                Event::SensorTick(j) => self.sensor_tick(s.t_s, j),
                Event::Deliver(d) => self.deliver(s.t_s, *d),
                Event::Wake { robot, seq } => {
                    if self.wake_came_up(robot, WakeKey { t_s: s.t_s, seq }) {
                        if (repeated_wake.0, repeated_wake.1) == (robot, s.t_s) {
                            repeated_wake.2 += 1;
                            if repeated_wake.2 >= LIVELOCK_WAKES {
                                self.checks.on_livelock(s.t_s, robot);
                                last_t = s.t_s;
                                break;
                            }
                        } else {
                            repeated_wake = (robot, s.t_s, 1);
                        }
                        self.step(s.t_s, robot, None);
                    }
                }
                Event::Hostile(index) => self.hostile(s.t_s, index),
                Event::Sample => {
                    let nodes: Vec<Option<&Node>> = self.robots.iter().map(|r| r.node.as_ref()).collect();
                    self.checks.sample(s.t_s, &nodes);
                    self.schedule(s.t_s + self.scenario.file.parameters.retarget_period_s, Event::Sample);
                }
            }
            last_t = s.t_s;
        }
        let nodes: Vec<Option<&Node>> = self.robots.iter().map(|r| r.node.as_ref()).collect();
        self.checks.at_end(last_t, &nodes);
        (self.progress)(steps, steps);
        self.finish()
    }

    /// Whether every robot that will ever run has run and stopped (a sync swarm ends
    /// with its rounds, however long a stall made them take).
    fn all_done(&self, t_s: f64) -> bool {
        // Asked at every event: the running robot that makes it false is found first (the
        // scan for robots yet to start reads every robot once all have).
        let stopped = || self.robots.iter().all(|r| r.node.as_ref().is_none_or(Node::is_stopped));
        let pending = || self.robots.iter().any(|r| !r.ran);
        let restarts = || self.plan.faults.iter().any(|f| matches!(f, Fault::Crash { .. }) && f.window_s().1 > t_s);
        stopped() && !restarts() && !pending()
    }

    /// The scenario time of the light at virtual time `t_s`: sync, the body time of the
    /// swarm's round (the lowest round of the running robots, which are within one of
    /// each other), as the multi-process harness plays it; async, `t_s`.
    fn light_time_s(&self, t_s: f64) -> f64 {
        match self.mode {
            Mode::Sync => {
                let round = self.robots.iter().filter_map(|r| r.node.as_ref()).map(Node::stamp).min().unwrap_or(0);
                round as f64 * self.scenario.file.parameters.retarget_period_s
            }
            Mode::Async => t_s,
        }
    }

    fn start_robot(&mut self, t_s: f64, i: usize) {
        let r = &mut self.robots[i];
        r.started_s = t_s;
        r.ran = true;
        r.wake = None;
        let now = r.now(t_s);
        let mut node = match Node::new(r.params.clone(), now) {
            Ok(n) => n,
            Err(_) => return,
        };
        node.record_events(true);
        let body = node.core().body();
        r.timeline.push((t_s, body, body.position));
        r.node = Some(node);
        self.flush(t_s, i);
    }

    /// Hands robot `i` an input (a message, or a tick when `None`) at `t_s`.
    fn step(&mut self, t_s: f64, i: usize, input: Option<(&Message, u64)>) {
        let r = &mut self.robots[i];
        let now = r.now(t_s);
        let Some(node) = r.node.as_mut() else { return };
        match input {
            Some((message, source)) => {
                if !node.is_stopped() {
                    self.checks.on_delivered(i);
                }
                node.handle(now, Input::Message { message, source: Source(source) });
            }
            None => node.handle(now, Input::Tick),
        }
        self.flush(t_s, i);
    }

    /// Carries out robot `i`'s outputs and events, then schedules its next wake-up.
    fn flush(&mut self, t_s: f64, i: usize) {
        let out_at = t_s + self.robots[i].compute_s;
        let source = robot_source(i, self.robots[i].incarnation);
        loop {
            let Some(node) = self.robots[i].node.as_mut() else { return };
            let Some(out) = node.poll_output() else { break };
            match out {
                Output::Publish(m) => {
                    self.checks.on_publish(out_at, i, &m);
                    self.sim.count_frame(&m);
                    let link = self.plan.link;
                    let deliveries = self.net.publish(Endpoint::Robot(i), source, &m, out_at, &link, &mut self.rng);
                    for d in deliveries {
                        self.schedule(d.at_s, Event::Deliver(Box::new(d)));
                    }
                }
                Output::Subscribe { topic, .. } => {
                    let link = self.plan.link;
                    for (from, m, src) in self.net.subscribe(Endpoint::Robot(i), topic) {
                        let mut out = Vec::new();
                        self.net.route(from, Endpoint::Robot(i), &m, src, out_at, &link, &mut self.rng, &mut out);
                        for d in out {
                            self.schedule(d.at_s, Event::Deliver(Box::new(d)));
                        }
                    }
                }
                Output::Unsubscribe(topic) => self.net.unsubscribe(Endpoint::Robot(i), topic),
                Output::Unadvertise(topic) => self.net.unadvertise(Endpoint::Robot(i), topic),
                Output::Stopped(_) => {}
            }
        }
        let mut events = Vec::new();
        if let Some(node) = self.robots[i].node.as_mut() {
            while let Some(e) = node.poll_event() {
                events.push(e);
            }
        }
        for e in &events {
            self.record(t_s, i, e);
            self.checks.on_event(t_s, i, e);
        }
        let r = &self.robots[i];
        let Some(node) = r.node.as_ref() else { return };
        self.checks.after_step(t_s, i, node);
        if let Some(local) = node.poll_timeout() {
            let at = r.clock.virtual_s(local).max(t_s);
            self.schedule_wake(i, at);
        }
    }

    fn deliver(&mut self, t_s: f64, d: Delivery) {
        let Endpoint::Robot(i) = d.to else { return };
        let r = &mut self.robots[i];
        if r.node.is_none() {
            return;
        }
        if r.frozen_until_s.is_some() {
            r.held.push(d);
            return;
        }
        self.step(t_s, i, Some((&d.message, d.source)));
        // The node acts once the frames of this instant are in (a tick after them).
        self.schedule_wake(i, t_s);
    }

    fn sensor_tick(&mut self, t_s: f64, j: usize) {
        let truth = Message::LightTruth(self.scenario.light_truth(self.light_time_s(t_s), wall_ns(t_s)));
        self.sensors[j].on_message(&truth, LIGHT_SOURCE);
        let mut no_files = |_: &std::path::Path| -> std::io::Result<String> {
            Err(std::io::Error::other("a simulated sensor reads no files"))
        };
        let mut readings = Vec::new();
        while let Some(result) = self.sensors[j].poll(t_s, wall_ns(t_s), &mut no_files) {
            readings.extend(result.ok());
        }
        {
            for reading in readings {
                self.sim.readings.push(ReadingRecord {
                    t_s,
                    sensor: reading.sensor_id,
                    position: Point::new(reading.position[0], reading.position[1]),
                    intensity: reading.intensity,
                });
                let m = Message::Reading(reading);
                self.sim.count_frame(&m);
                let link = self.plan.link;
                for d in self.net.publish(Endpoint::Sensor(j), sensor_source(j), &m, t_s, &link, &mut self.rng) {
                    self.schedule(d.at_s, Event::Deliver(Box::new(d)));
                }
            }
        }
        if let Some(next) = self.sensors[j].next_due_s() {
            self.schedule(next, Event::SensorTick(j));
        }
    }

    /// Robot `i`'s process dies: its node, subscriptions and held frames are gone.
    fn crash(&mut self, t_s: f64, i: usize) {
        if let Some(node) = self.robots[i].node.take() {
            self.checks.on_crash(t_s, i, &node);
        }
        self.net.remove(Endpoint::Robot(i));
        let r = &mut self.robots[i];
        r.wake = None;
        r.frozen_until_s = None;
        r.held.clear();
    }

    fn fault(&mut self, t_s: f64, index: usize, start: bool) {
        let fault = self.plan.faults[index].clone();
        match fault {
            Fault::Crash { robot, .. } => {
                let i = robot as usize;
                if i >= self.robots.len() {
                    return;
                }
                if start {
                    self.killed[index] = self.robots[i].node.is_some();
                    self.crash(t_s, i);
                } else {
                    // A new process with the same id: new sources, from its start
                    // position. Only for a crash that killed a process: crashes may
                    // overlap, come before a robot joins or after it died for good.
                    if !self.killed[index] || self.robots[i].node.is_some() || !self.scenario.lifetimes[i].alive_at(t_s)
                    {
                        return;
                    }
                    self.robots[i].incarnation += 1;
                    let r = &mut self.robots[i];
                    if self.mode == Mode::Async {
                        let left = self.scenario.file.duration_s - t_s;
                        r.params.duration_s = Some(left.max(self.scenario.file.parameters.retarget_period_s));
                    }
                    r.params.sync.start_quorum = 1;
                    self.start_robot(t_s, i);
                }
            }
            Fault::Freeze { robot, for_s, .. } => {
                let i = robot as usize;
                if i >= self.robots.len() {
                    return;
                }
                if start {
                    self.robots[i].frozen_until_s = Some(t_s + for_s);
                    self.robots[i].wake = None;
                } else if self.robots[i].frozen_until_s.take().is_some() {
                    let held = std::mem::take(&mut self.robots[i].held);
                    for d in held {
                        self.step(t_s, i, Some((&d.message, d.source)));
                    }
                    self.step(t_s, i, None);
                }
            }
            Fault::Partition { side, .. } => {
                let side: Vec<usize> = side.iter().map(|&r| r as usize).collect();
                for &a in &side {
                    for b in (0..self.robots.len()).filter(|b| !side.contains(b)) {
                        self.net.set_cut(a, b, start);
                    }
                }
            }
            Fault::Hostile { rate_hz, .. } => {
                if start && rate_hz > 0.0 {
                    self.schedule(t_s, Event::Hostile(index));
                }
            }
        }
    }

    /// One message from a stranger on the bus: what it can send, chosen at random.
    fn hostile(&mut self, t_s: f64, index: usize) {
        let Fault::Hostile { rate_hz, .. } = self.plan.faults[index] else { return };
        let (_, until) = self.plan.faults[index].window_s();
        if t_s >= until {
            return;
        }
        self.hostile_sent += 1;
        let k = self.hostile_sent;
        let stranger = Stranger { robots: self.robots.len() as u32, sensors: &self.scenario.sensors, mode: self.mode };
        let message = stranger.message(&mut self.rng, wall_ns(t_s));
        // It sends on the topic the message belongs on (a transport drops the rest as
        // misrouted), with a source of its own: it holds no member's identity.
        let source = stranger_source(k % 16);
        let link = self.plan.link;
        for d in self.net.publish(Endpoint::Stranger, source, &message, t_s, &link, &mut self.rng) {
            self.schedule(d.at_s, Event::Deliver(Box::new(d)));
        }
        self.schedule(t_s + 1.0 / rate_hz, Event::Hostile(index));
    }
}

/// Virtual seconds as the wire's nanoseconds.
fn wall_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round().max(0.0) as u64
}

#[cfg(test)]
mod tests;

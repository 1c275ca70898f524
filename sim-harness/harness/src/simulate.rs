//! The deterministic in-process simulator: N agent cores, M simulated sensors and the
//! light, in virtual time.
//!
//! Sync mode (the paper's): every `retarget-period-s` all sensors read the light, every
//! robot hears every reading and every robot's pose of that instant, and all robots
//! retarget at once; between retargets each robot's body integrates the control law with
//! step `dt-s`. Neighbours come from an R-tree of the instant's poses, nearest first, and
//! each robot reads only as many as its cell needs, so a round of N robots costs
//! O(N log N).
//!
//! Async mode (the paper's future work): every robot runs its own clock (period, jitter,
//! phase from the scenario's `[async]` table) and retargets with the latest poses it
//! holds, however stale; poses and readings cross a simulated network with delay and
//! loss (`[network]`). Each robot keeps its own neighbour table, so an async round costs
//! O(N^2); swarm metrics are computed from the true positions at every retarget period.

use bus_schema::{Message, PoseMsg, ReadingMsg, Stamp};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use robot::core::{AgentCore, SensorReading};
use robot::density::CellTarget;
use robot::geometry::{Point, Site};
use rstar::RTree;
use rstar::primitives::GeomWithData;

use crate::scenario::Scenario;

/// How robots are coordinated: sync rounds or async clocks.
pub use robot::config::Mode;

/// One robot at one integration step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepRecord {
    /// Simulated time, seconds.
    pub t_s: f64,
    /// Robot id.
    pub robot: u32,
    /// Position, metres.
    pub x: f64,
    /// Position, metres.
    pub y: f64,
    /// Velocity, m/s.
    pub vx: f64,
    /// Velocity, m/s.
    pub vy: f64,
    /// Target (centroid), metres.
    pub target_x: f64,
    /// Target (centroid), metres.
    pub target_y: f64,
}

/// The swarm at one retarget instant.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RoundRecord {
    /// Simulated time, seconds.
    pub t_s: f64,
    /// Coverage cost H (eq. 3) of the robots' positions under the density in use.
    pub cost_h: f64,
    /// Largest distance from a robot to its cell's centroid, metres.
    pub max_centroid_residual: f64,
    /// True light position.
    pub light_x: f64,
    /// True light position.
    pub light_y: f64,
    /// Robot 0's light estimate (NaN before the first).
    pub estimate_x: f64,
    /// Robot 0's light estimate (NaN before the first).
    pub estimate_y: f64,
    /// Robots whose target is a fallback instead of a centroid.
    pub fallbacks: u32,
    /// |mean robot position - true light|, metres.
    pub tracking_error: f64,
}

impl RoundRecord {
    /// The record at `t_s`: the swarm's cost and largest residual, the true light, the
    /// estimate in use (NaN when there is none yet) and the swarm's mean position (for the
    /// tracking error).
    pub fn at(
        t_s: f64,
        cost_h: f64,
        max_centroid_residual: f64,
        light: Point,
        estimate: Option<Point>,
        fallbacks: u32,
        mean_position: Option<Point>,
    ) -> Self {
        let e = estimate.unwrap_or(Point::new(f64::NAN, f64::NAN));
        let tracking_error = mean_position.map_or(f64::NAN, |m| (m - light).norm());
        Self {
            t_s,
            cost_h,
            max_centroid_residual,
            light_x: light.x,
            light_y: light.y,
            estimate_x: e.x,
            estimate_y: e.y,
            fallbacks,
            tracking_error,
        }
    }
}

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// Per-step trace, by time then robot.
    pub steps: Vec<StepRecord>,
    /// Per-retarget swarm metrics.
    pub rounds: Vec<RoundRecord>,
    /// Final positions, by robot id.
    pub final_positions: Vec<Point>,
    /// The light at the end.
    pub light_true_final: Point,
    /// Robot 0's final estimate.
    pub light_estimate_final: Option<Point>,
    /// First retarget time at which every robot was within tolerance of its centroid.
    pub converged_at_s: Option<f64>,
    /// Smallest distance between two robots over the run, metres.
    pub min_pair_distance: f64,
    /// With `robot-radius-m`: how many times two robots came into contact (closer than
    /// twice the radius; a pair that stays in contact counts once).
    pub contacts: Option<u64>,
    /// Time mean of |mean robot position - true light|, metres.
    pub mean_tracking_error: f64,
    /// Messages the run's robots and sensors broadcast.
    pub messages_sent: u64,
    /// Their encoded size in bytes (postcard frames).
    pub bytes_sent: u64,
    /// Input the agent cores refused, summed over robots.
    pub rejections: robot::core::Rejections,
}

/// Why a simulation could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// A robot's agent core could not be built.
    #[error("robot {id}: {source}")]
    Agent { id: u32, source: robot::core::AgentBuildError },
}

/// A message in flight on the simulated network.
#[derive(Debug, Clone, Copy)]
enum InFlight {
    Pose(robot::core::NeighbourPose),
    Reading(SensorReading),
}

/// Messages in flight, delivered in order of arrival time (then of sending).
#[derive(Debug, Default)]
struct Network {
    queue: std::collections::BinaryHeap<std::cmp::Reverse<(OrderedTime, u64, u32, usize)>>,
    payloads: Vec<InFlight>,
    sent: u64,
}

/// Seconds with a total order, for the delivery queue.
#[derive(Debug, Clone, Copy)]
struct OrderedTime(f64);
impl PartialEq for OrderedTime {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}
impl Eq for OrderedTime {}
impl PartialOrd for OrderedTime {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OrderedTime {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

impl Network {
    /// Sends `msg` to robot `to` at `now_s` through the scenario's delay and loss model.
    fn send(
        &mut self,
        spec: &crate::scenario::NetworkSpec,
        rng: &mut impl rand::Rng,
        now_s: f64,
        to: u32,
        msg: InFlight,
    ) {
        if spec.loss > 0.0 && rng.random::<f64>() < spec.loss {
            return;
        }
        let jitter = if spec.delay_jitter_s > 0.0 { rng.random_range(0.0..spec.delay_jitter_s) } else { 0.0 };
        self.payloads.push(msg);
        self.sent += 1;
        let key = (OrderedTime(now_s + spec.delay_s + jitter), self.sent, to, self.payloads.len() - 1);
        self.queue.push(std::cmp::Reverse(key));
    }

    /// Delivers everything due by `now_s` to the robots that are `alive` (the others
    /// are not listening).
    fn deliver(&mut self, now_s: f64, robots: &mut [AgentCore], alive: &[bool]) {
        while let Some(std::cmp::Reverse((OrderedTime(at), _, to, k))) = self.queue.peek().copied() {
            if at > now_s + 1e-12 {
                break;
            }
            self.queue.pop();
            if !alive.get(to as usize).copied().unwrap_or(false) {
                continue;
            }
            if let Some(robot) = robots.get_mut(to as usize) {
                // Refused input is counted by the core.
                let _ = match self.payloads[k] {
                    InFlight::Pose(p) => robot.on_neighbour_pose(p).map_err(|_| ()),
                    InFlight::Reading(r) => robot.on_reading(r).map_err(|_| ()),
                };
            }
        }
        if self.queue.is_empty() {
            self.payloads.clear();
        }
    }
}

type IndexedPoint = GeomWithData<[f64; 2], u32>;

/// Runs a scenario to its end in virtual time. Deterministic for a scenario (its seed
/// drives the sensor noise).
///
/// Robots that die (`[[events]]`) stop sending and stand still; joiners start at rest at
/// their time. Only the running robots count in the metrics, and convergence counts from
/// the last event ([`Scenario::settled_from_s`]).
///
/// # Errors
/// [`SimulateError`] if an agent core cannot be built.
pub fn simulate(scenario: &Scenario, mode: Mode) -> Result<Simulation, SimulateError> {
    simulate_with_progress(scenario, mode, |_, _| {})
}

/// [`simulate`], calling `progress(step, steps)` after every integration step (for a
/// progress bar on long runs).
///
/// # Errors
/// [`SimulateError`] if an agent core cannot be built.
pub fn simulate_with_progress(
    scenario: &Scenario,
    mode: Mode,
    mut progress: impl FnMut(u32, u32),
) -> Result<Simulation, SimulateError> {
    let mut robots: Vec<AgentCore> = scenario
        .robots
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            AgentCore::new(scenario.agent_config(i as u32), p)
                .map_err(|source| SimulateError::Agent { id: i as u32, source })
        })
        .collect::<Result<_, _>>()?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(scenario.file.seed);
    let dt = scenario.file.dt_s;
    let tolerance = scenario.file.convergence_tolerance;
    let settled_from_s = scenario.settled_from_s();
    let mut out = Simulation {
        steps: Vec::with_capacity(robots.len() * (scenario.steps as usize + 1)),
        rounds: Vec::new(),
        final_positions: Vec::new(),
        light_true_final: scenario.light.position,
        light_estimate_final: None,
        converged_at_s: None,
        min_pair_distance: f64::INFINITY,
        contacts: scenario.file.robot_radius_m.map(|_| 0),
        mean_tracking_error: 0.0,
        messages_sent: 0,
        bytes_sent: 0,
        rejections: robot::core::Rejections::default(),
    };
    let mut tracking_sum = 0.0;
    let mut tracking_samples = 0_u64;
    let mut round = 0_u64;
    let mut network = Network::default();
    let spec = scenario.file.network;
    let clock = scenario.file.async_clock;
    let period = clock.period_s.unwrap_or(scenario.file.retarget_period_s);
    let spread = clock.phase_spread_s.unwrap_or(period);
    // Async: each robot's clock, from the moment it runs.
    let mut schedules: Vec<Option<robot::schedule::AsyncSchedule>> = vec![None; robots.len()];
    let mut proximity = Proximity::new(scenario.file.robot_radius_m);
    let mut sequences = vec![0_u64; robots.len()];
    for step in 0..=scenario.steps {
        let t = f64::from(step) * dt;
        let (light_position, _) = scenario.light_path.state_at(t);
        let light = sensor::light::LightSource { position: light_position, ..scenario.light };
        let alive: Vec<bool> = scenario.lifetimes.iter().map(|l| l.alive_at(t)).collect();
        let running: Vec<usize> = (0..robots.len()).filter(|&i| alive[i]).collect();
        let retarget_instant = step % scenario.steps_per_retarget == 0 && step < scenario.steps;
        proximity.observe(&running.iter().map(|&i| (robots[i].id(), robots[i].body().position)).collect::<Vec<_>>());
        if mode == Mode::Async {
            for &i in &running {
                if schedules[i].is_none() {
                    let phase_s = rand::Rng::random_range(&mut rng, 0.0..spread);
                    let id = robots[i].id();
                    let slowdown = clock.straggler.filter(|st| st.robot == id).map_or(1.0, |st| st.slowdown);
                    let params = robot::schedule::AsyncParams {
                        period_s: period * slowdown,
                        jitter_s: clock.jitter_s,
                        phase_s,
                        max_pose_age_s: clock.max_pose_age_s,
                    };
                    schedules[i] = Some(robot::schedule::AsyncSchedule::new(params, t));
                    // A robot announces its start pose.
                    let body = robots[i].body();
                    broadcast_pose(id, body, 0, t, &alive, &mut network, &spec, &mut rng, &mut out);
                }
            }
            network.deliver(t, &mut robots, &alive);
            if retarget_instant {
                read_sensors(scenario, &light, round, &mut rng, &mut out, |reading, rng| {
                    for &to in &running {
                        network.send(&spec, rng, t, to as u32, InFlight::Reading(reading));
                    }
                });
                let record = true_swarm_metrics(&robots, &running, scenario, t, light_position);
                if out.converged_at_s.is_none() && t >= settled_from_s && record.max_centroid_residual < tolerance {
                    out.converged_at_s = Some(t);
                }
                out.rounds.push(record);
                round += 1;
            }
            for &i in &running {
                let Some(schedule) = schedules[i].as_mut() else { continue };
                if schedule.poll(t, &mut rng).is_some() {
                    if let Some(oldest) = schedule.forget_before_s(t) {
                        robots[i].forget_neighbours_older_than(oldest);
                    }
                    if scenario.file.onboard_sensors {
                        read_onboard(scenario, &light, &mut robots[i], sequences[i], &mut rng);
                    }
                    robots[i].retarget();
                    sequences[i] += 1;
                    let (id, body) = (robots[i].id(), robots[i].body());
                    broadcast_pose(id, body, sequences[i], t, &alive, &mut network, &spec, &mut rng, &mut out);
                }
            }
        }
        if mode == Mode::Sync && retarget_instant {
            // Sensors read the light and broadcast.
            read_sensors(scenario, &light, round, &mut rng, &mut out, |reading, _| {
                for &i in &running {
                    // Refusals (a glitching sensor) are counted by the core.
                    let _ = robots[i].on_reading(reading);
                }
            });
            if scenario.file.onboard_sensors {
                for &i in &running {
                    read_onboard(scenario, &light, &mut robots[i], round, &mut rng);
                }
            }
            let mut record = retarget_all(&mut robots, &running, t, light_position, round, &mut out);
            if scenario.file.communication_range_m.is_some() || scenario.file.buffered_cells {
                // The robots' own cells are range-limited or buffered: H is the coverage
                // of the whole region, over full cells.
                record.cost_h = true_swarm_metrics(&robots, &running, scenario, t, light_position).cost_h;
            }
            if out.converged_at_s.is_none() && t >= settled_from_s && record.max_centroid_residual < tolerance {
                out.converged_at_s = Some(t);
            }
            out.rounds.push(record);
            round += 1;
        }
        if let Some(mean) = mean_position(&robots, &running) {
            tracking_sum += (mean - light_position).norm();
            tracking_samples += 1;
        }
        for &i in &running {
            let r = &robots[i];
            let b = r.body();
            let target = r.target();
            out.steps.push(StepRecord {
                t_s: t,
                robot: r.id(),
                x: b.position.x,
                y: b.position.y,
                vx: b.velocity.x,
                vy: b.velocity.y,
                target_x: target.x,
                target_y: target.y,
            });
        }
        out.light_true_final = light_position;
        if step < scenario.steps {
            for &i in &running {
                robots[i].step(dt);
            }
        }
        progress(step, scenario.steps);
    }
    out.mean_tracking_error = tracking_sum / tracking_samples.max(1) as f64;
    out.min_pair_distance = proximity.min_pair_distance;
    out.contacts = proximity.contacts;
    out.final_positions = robots.iter().map(|r| r.body().position).collect();
    let last_t = f64::from(scenario.steps) * dt;
    out.light_estimate_final = reporter(&robots, scenario, last_t).and_then(|r| r.light_estimate()).map(|e| e.position);
    for r in &robots {
        out.rejections = out.rejections + r.rejections();
    }
    Ok(out)
}

/// The robot whose estimate a run reports: the lowest id running at `t_s`.
fn reporter<'a>(robots: &'a [AgentCore], scenario: &Scenario, t_s: f64) -> Option<&'a AgentCore> {
    robots.iter().zip(&scenario.lifetimes).find(|(_, l)| l.alive_at(t_s)).map(|(r, _)| r)
}

/// The mean position of the running robots.
fn mean_position(robots: &[AgentCore], running: &[usize]) -> Option<Point> {
    if running.is_empty() {
        return None;
    }
    let sum = running.iter().map(|&i| robots[i].body().position.coords).sum::<robot::geometry::Vector>();
    Some(Point::from(sum / running.len() as f64))
}

/// Every sensor reads the light (eq. 5, log-normal noise, ambient light), broadcasts, and
/// hands its reading to `deliver`.
fn read_sensors<R: rand::Rng>(
    scenario: &Scenario,
    light: &sensor::light::LightSource,
    round: u64,
    rng: &mut R,
    out: &mut Simulation,
    mut deliver: impl FnMut(SensorReading, &mut R),
) {
    for (id, &q) in scenario.sensors.iter().enumerate() {
        let intensity = sensed_intensity(scenario, light, q, rng);
        let sensor_id = id as u32;
        count_frame(
            out,
            &Message::Reading(ReadingMsg {
                sensor_id,
                position: [q.x, q.y],
                intensity,
                sequence: round,
                timestamp_ns: 0,
            }),
        );
        deliver(SensorReading { sensor_id, position: q, intensity, sequence: round }, rng);
    }
}

/// What a simulated sensor at `q` reads: eq. 5 times log-normal noise
/// (`sensors.noise-std`), plus the constant ambient light (`sensors.ambient`). Static and
/// onboard sensors share it.
fn sensed_intensity<R: rand::Rng>(
    scenario: &Scenario,
    light: &sensor::light::LightSource,
    q: Point,
    rng: &mut R,
) -> f64 {
    let noise: f64 = StandardNormal.sample(rng);
    light.intensity_at(q) * (scenario.file.sensors.noise_std * noise).exp() + scenario.file.sensors.ambient
}

/// Onboard readings a robot keeps: its readings at its last this many retargets.
pub const ONBOARD_HISTORY: u32 = 8;
/// Sensor ids from here up are onboard readings (robot `r`'s slot `k` is
/// `ONBOARD_SENSOR_BASE + r * ONBOARD_HISTORY + k`), far above any static sensor's id.
pub const ONBOARD_SENSOR_BASE: u32 = 1 << 30;

/// Robot `robot` reads the light where it stands (the static sensors' noise and ambient)
/// into the slot of its `k`-th reading. The reading stays its own: it is not broadcast.
fn read_onboard<R: rand::Rng>(
    scenario: &Scenario,
    light: &sensor::light::LightSource,
    robot: &mut robot::core::AgentCore,
    k: u64,
    rng: &mut R,
) {
    let q = robot.body().position;
    let intensity = sensed_intensity(scenario, light, q, rng);
    let slot = (k % u64::from(ONBOARD_HISTORY)) as u32;
    let sensor_id = ONBOARD_SENSOR_BASE + robot.id() * ONBOARD_HISTORY + slot;
    // A reading at the light itself is infinite: refused and counted by the core.
    let _ = robot.on_reading(SensorReading { sensor_id, position: q, intensity, sequence: k });
}

fn count_frame(out: &mut Simulation, frame: &Message) {
    out.messages_sent += 1;
    out.bytes_sent += bus_schema::encode(frame).len() as u64;
}

/// Async: robot `r` broadcasts its pose to every other running robot through the network.
#[allow(clippy::too_many_arguments)]
fn broadcast_pose(
    id: u32,
    b: robot::control::BodyState,
    sequence: u64,
    t: f64,
    alive: &[bool],
    network: &mut Network,
    spec: &crate::scenario::NetworkSpec,
    rng: &mut impl rand::Rng,
    out: &mut Simulation,
) {
    count_frame(
        out,
        &Message::Pose(PoseMsg {
            robot_id: id,
            stamp: Stamp::Sequence(sequence),
            position: [b.position.x, b.position.y],
            velocity: [b.velocity.x, b.velocity.y],
            timestamp_ns: 0,
        }),
    );
    let pose =
        robot::core::NeighbourPose { id, position: b.position, velocity: b.velocity, stamp: sequence, sent_at_s: t };
    for other in (0..alive.len() as u32).filter(|&o| o != id && alive[o as usize]) {
        network.send(spec, rng, t, other, InFlight::Pose(pose));
    }
}

/// Async: H and the centroid residuals of the *true* configuration (cells from the true
/// positions, density at robot 0's estimate, or the true light before it has one).
fn true_swarm_metrics(
    robots: &[AgentCore],
    running: &[usize],
    scenario: &Scenario,
    t: f64,
    light: Point,
) -> RoundRecord {
    let estimate = running.first().and_then(|&i| robots[i].light_estimate()).map(|e| e.position);
    let density = robot::density::Gaussian::new(estimate.unwrap_or(light), scenario.file.coverage_sigma);
    let points: Vec<IndexedPoint> = running
        .iter()
        .map(|&i| GeomWithData::new([robots[i].body().position.x, robots[i].body().position.y], robots[i].id()))
        .collect();
    let tree = RTree::bulk_load(points);
    let (mut cost_h, mut max_residual, mut fallbacks) = (0.0, 0.0_f64, 0_u32);
    let margin = scenario.cell_buffer().map_or(0.0, |b| b.robot_radius_m);
    for r in running.iter().map(|&i| &robots[i]) {
        let p = r.body().position;
        let me = Site { id: r.id(), position: p };
        let nearest = tree
            .nearest_neighbor_iter(&[p.x, p.y])
            .map(|g| Site { id: g.data, position: Point::new(g.geom()[0], g.geom()[1]) });
        let nearest: Vec<Site> = nearest.collect();
        let cell = robot::geometry::voronoi_cell_from_nearest(&me, nearest.iter().copied(), &scenario.region);
        let (target, moments) = robot::density::cell_target(&density, &cell, p, scenario.file.centroid_method, None);
        // H is the coverage of the whole region (full cells); the residual is measured
        // against the cells the robots use (range-limited, buffered with fresh poses), so
        // such swarms converge to theirs.
        cost_h += moments.cost_about(p);
        let target = if scenario.file.communication_range_m.is_some() || margin > 0.0 {
            let range = scenario.file.communication_range_m.unwrap_or(f64::INFINITY);
            let heard = nearest.iter().take_while(|o| (o.position - p).norm() <= range).map(|&o| (o, margin));
            let mut own = robot::geometry::buffered_voronoi_cell(&me, heard, &scenario.region, margin);
            if let Some(range) = scenario.file.communication_range_m {
                own = robot::geometry::within_range_disk(own, &me, range);
            }
            robot::density::cell_target(&density, &own, p, scenario.file.centroid_method, None).0
        } else {
            target
        };
        max_residual = max_residual.max((target.point() - p).norm());
        fallbacks += u32::from(!matches!(target, CellTarget::Centroid(_)));
    }
    RoundRecord::at(t, cost_h, max_residual, light, estimate, fallbacks, mean_position(robots, running))
}

/// Every running robot broadcasts its pose and retargets against the instant's poses.
fn retarget_all(
    robots: &mut [AgentCore],
    running: &[usize],
    t: f64,
    light: Point,
    round: u64,
    out: &mut Simulation,
) -> RoundRecord {
    let points: Vec<IndexedPoint> = running
        .iter()
        .map(|&i| {
            let p = robots[i].body().position;
            GeomWithData::new([p.x, p.y], robots[i].id())
        })
        .collect();
    for r in running.iter().map(|&i| &robots[i]) {
        let b = r.body();
        let pose = Message::Pose(PoseMsg {
            robot_id: r.id(),
            stamp: Stamp::Round(round),
            position: [b.position.x, b.position.y],
            velocity: [b.velocity.x, b.velocity.y],
            timestamp_ns: 0,
        });
        count_frame(out, &pose);
    }
    let tree = RTree::bulk_load(points);
    let (mut cost_h, mut max_residual, mut fallbacks) = (0.0, 0.0_f64, 0_u32);
    for &i in running {
        let r = &mut robots[i];
        let p = r.body().position;
        let nearest = tree
            .nearest_neighbor_iter(&[p.x, p.y])
            .map(|g| Site { id: g.data, position: Point::new(g.geom()[0], g.geom()[1]) });
        let result = r.retarget_with(nearest);
        cost_h += result.cost;
        max_residual = max_residual.max((result.target.point() - p).norm());
        if !matches!(result.target, CellTarget::Centroid(_)) {
            fallbacks += 1;
        }
    }
    let estimate = running.first().and_then(|&i| robots[i].light_estimate()).map(|e| e.position);
    RoundRecord::at(t, cost_h, max_residual, light, estimate, fallbacks, mean_position(robots, running))
}

/// How close the robots came: the smallest pair distance and, for robots of a radius,
/// the contacts (a pair closer than twice the radius; counted when it comes into contact,
/// once however long it stays). Fed one configuration at a time.
#[derive(Debug, Clone)]
pub struct Proximity {
    radius_m: Option<f64>,
    in_contact: std::collections::BTreeSet<(u32, u32)>,
    /// Smallest distance between two robots so far, metres.
    pub min_pair_distance: f64,
    /// Contacts so far (`Some` for robots of a radius).
    pub contacts: Option<u64>,
}

impl Proximity {
    /// For robots of `radius_m` (`None`: points, no contacts).
    pub fn new(radius_m: Option<f64>) -> Self {
        Self {
            radius_m,
            in_contact: std::collections::BTreeSet::new(),
            min_pair_distance: f64::INFINITY,
            contacts: radius_m.map(|_| 0),
        }
    }

    /// Takes in the robots' positions at one instant, by id.
    pub fn observe(&mut self, robots: &[(u32, Point)]) {
        let points: Vec<IndexedPoint> = robots.iter().map(|(id, p)| GeomWithData::new([p.x, p.y], *id)).collect();
        let tree = RTree::bulk_load(points.clone());
        for p in &points {
            if let Some(q) = tree.nearest_neighbor_iter(p.geom()).find(|q| q.data != p.data) {
                self.min_pair_distance = self.min_pair_distance.min(distance(p, q));
            }
        }
        if let (Some(radius), Some(contacts)) = (self.radius_m, self.contacts.as_mut()) {
            let reach = 2.0 * radius;
            let mut now = std::collections::BTreeSet::new();
            for p in &points {
                for q in tree.locate_within_distance(*p.geom(), reach * reach) {
                    if p.data < q.data && distance(p, q) < reach {
                        now.insert((p.data, q.data));
                    }
                }
            }
            *contacts += now.difference(&self.in_contact).count() as u64;
            self.in_contact = now;
        }
    }
}

fn distance(p: &IndexedPoint, q: &IndexedPoint) -> f64 {
    (Point::new(p.geom()[0], p.geom()[1]) - Point::new(q.geom()[0], q.geom()[1])).norm()
}

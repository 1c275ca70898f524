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

use agent::core::{AgentCore, SensorReading};
use agent::density::CellTarget;
use agent::geometry::{Point, Site};
use bus_schema::{Message, PoseMsg, ReadingMsg, Stamp};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rstar::RTree;
use rstar::primitives::GeomWithData;

use crate::scenario::Scenario;

/// How robots are coordinated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Rounds: all robots retarget at the same instants with the same poses.
    Sync,
    /// Each robot on its own clock with stale neighbour data.
    Async,
}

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
}

impl RoundRecord {
    /// The record at `t_s`: the swarm's cost and largest residual, the true light, and the
    /// estimate in use (NaN when there is none yet).
    pub fn at(
        t_s: f64,
        cost_h: f64,
        max_centroid_residual: f64,
        light: Point,
        estimate: Option<Point>,
        fallbacks: u32,
    ) -> Self {
        let e = estimate.unwrap_or(Point::new(f64::NAN, f64::NAN));
        Self {
            t_s,
            cost_h,
            max_centroid_residual,
            light_x: light.x,
            light_y: light.y,
            estimate_x: e.x,
            estimate_y: e.y,
            fallbacks,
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
    /// Time mean of |mean robot position - true light|, metres.
    pub mean_tracking_error: f64,
    /// Messages the run's robots and sensors broadcast.
    pub messages_sent: u64,
    /// Their encoded size in bytes (postcard frames).
    pub bytes_sent: u64,
    /// Input the agent cores refused, summed over robots.
    pub rejections: agent::core::Rejections,
}

/// Why a simulation could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// A robot's agent core could not be built.
    #[error("robot {id}: {source}")]
    Agent { id: u32, source: agent::core::AgentBuildError },
}

/// A message in flight on the simulated network.
#[derive(Debug, Clone, Copy)]
enum InFlight {
    Pose(agent::core::NeighbourPose),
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

    /// Delivers everything due by `now_s`.
    fn deliver(&mut self, now_s: f64, robots: &mut [AgentCore]) {
        while let Some(std::cmp::Reverse((OrderedTime(at), _, to, k))) = self.queue.peek().copied() {
            if at > now_s + 1e-12 {
                break;
            }
            self.queue.pop();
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
/// # Errors
/// [`SimulateError`] if an agent core cannot be built.
pub fn simulate(scenario: &Scenario, mode: Mode) -> Result<Simulation, SimulateError> {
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
    let mut out = Simulation {
        steps: Vec::with_capacity(robots.len() * (scenario.steps as usize + 1)),
        rounds: Vec::new(),
        final_positions: Vec::new(),
        light_true_final: scenario.light.position,
        light_estimate_final: None,
        converged_at_s: None,
        min_pair_distance: f64::INFINITY,
        mean_tracking_error: 0.0,
        messages_sent: 0,
        bytes_sent: 0,
        rejections: agent::core::Rejections::default(),
    };
    let mut tracking_sum = 0.0;
    let mut tracking_samples = 0_u64;
    let mut round = 0_u64;
    let mut network = Network::default();
    let spec = scenario.file.network;
    let clock = scenario.file.async_clock;
    let period = clock.period_s.unwrap_or(scenario.file.retarget_period_s);
    let mut schedules: Vec<agent::schedule::AsyncSchedule> = Vec::new();
    if mode == Mode::Async {
        let spread = clock.phase_spread_s.unwrap_or(period);
        for r in &robots {
            let phase_s = rand::Rng::random_range(&mut rng, 0.0..spread);
            let slowdown = clock.straggler.filter(|st| st.robot == r.id()).map_or(1.0, |st| st.slowdown);
            let params = agent::schedule::AsyncParams {
                period_s: period * slowdown,
                jitter_s: clock.jitter_s,
                phase_s,
                max_pose_age_s: clock.max_pose_age_s,
            };
            schedules.push(agent::schedule::AsyncSchedule::new(params, 0.0));
            // Every robot announces its start pose.
            broadcast_pose(r.id(), r.body(), 0, 0.0, robots.len(), &mut network, &spec, &mut rng, &mut out);
        }
    }
    let mut sequences = vec![0_u64; robots.len()];
    for step in 0..=scenario.steps {
        let t = f64::from(step) * dt;
        let (light_position, _) = scenario.file.light.motion.state_at(scenario.light.position, t);
        let light = agent::estimation::LightSource { position: light_position, ..scenario.light };
        out.min_pair_distance = out.min_pair_distance.min(min_pair_distance(&robots));
        if mode == Mode::Async {
            network.deliver(t, &mut robots);
            if step % scenario.steps_per_retarget == 0 && step < scenario.steps {
                read_sensors(scenario, &light, round, &mut rng, &mut out, |reading, rng| {
                    for to in 0..robots.len() {
                        network.send(&spec, rng, t, to as u32, InFlight::Reading(reading));
                    }
                });
                let record = true_swarm_metrics(&robots, scenario, t, light_position);
                if out.converged_at_s.is_none() && record.max_centroid_residual < tolerance {
                    out.converged_at_s = Some(t);
                }
                out.rounds.push(record);
                round += 1;
            }
            for i in 0..robots.len() {
                if schedules[i].poll(t, &mut rng).is_some() {
                    if let Some(oldest) = schedules[i].forget_before_s(t) {
                        robots[i].forget_neighbours_older_than(oldest);
                    }
                    if scenario.file.onboard_sensors {
                        read_onboard(scenario, &light, &mut robots[i], sequences[i], &mut rng);
                    }
                    robots[i].retarget();
                    sequences[i] += 1;
                    let (id, body) = (robots[i].id(), robots[i].body());
                    broadcast_pose(id, body, sequences[i], t, robots.len(), &mut network, &spec, &mut rng, &mut out);
                }
            }
        }
        if mode == Mode::Sync && step % scenario.steps_per_retarget == 0 && step < scenario.steps {
            // Sensors read the light and broadcast.
            read_sensors(scenario, &light, round, &mut rng, &mut out, |reading, _| {
                for robot in &mut robots {
                    // Refusals (a glitching sensor) are counted by the core.
                    let _ = robot.on_reading(reading);
                }
            });
            if scenario.file.onboard_sensors {
                for robot in &mut robots {
                    read_onboard(scenario, &light, robot, round, &mut rng);
                }
            }
            let mut record = retarget_all(&mut robots, t, light_position, round, &mut out);
            if scenario.file.communication_range_m.is_some() {
                // The robots' own cells are range-limited: H is the coverage of the whole
                // region, over full cells.
                record.cost_h = true_swarm_metrics(&robots, scenario, t, light_position).cost_h;
            }
            if out.converged_at_s.is_none() && record.max_centroid_residual < tolerance {
                out.converged_at_s = Some(t);
            }
            out.rounds.push(record);
            round += 1;
        }
        let mean =
            robots.iter().map(|r| r.body().position.coords).sum::<agent::geometry::Vector>() / robots.len() as f64;
        tracking_sum += (mean - light_position.coords).norm();
        tracking_samples += 1;
        for r in &robots {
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
            for r in &mut robots {
                r.step(dt);
            }
        }
    }
    out.mean_tracking_error = tracking_sum / tracking_samples.max(1) as f64;
    out.final_positions = robots.iter().map(|r| r.body().position).collect();
    out.light_estimate_final = robots.first().and_then(|r| r.light_estimate()).map(|e| e.position);
    for r in &robots {
        out.rejections = add_rejections(out.rejections, r.rejections());
    }
    Ok(out)
}

/// Every sensor reads the light (eq. 5, log-normal noise, ambient light), broadcasts, and
/// hands its reading to `deliver`.
fn read_sensors<R: rand::Rng>(
    scenario: &Scenario,
    light: &agent::estimation::LightSource,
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
    light: &agent::estimation::LightSource,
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
    light: &agent::estimation::LightSource,
    robot: &mut agent::core::AgentCore,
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

/// Async: robot `r` broadcasts its pose to every other robot through the network.
#[allow(clippy::too_many_arguments)]
fn broadcast_pose(
    id: u32,
    b: agent::control::BodyState,
    sequence: u64,
    t: f64,
    robots: usize,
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
        agent::core::NeighbourPose { id, position: b.position, velocity: b.velocity, stamp: sequence, sent_at_s: t };
    for other in (0..robots as u32).filter(|&o| o != id) {
        network.send(spec, rng, t, other, InFlight::Pose(pose));
    }
}

/// Async: H and the centroid residuals of the *true* configuration (cells from the true
/// positions, density at robot 0's estimate, or the true light before it has one).
fn true_swarm_metrics(robots: &[AgentCore], scenario: &Scenario, t: f64, light: Point) -> RoundRecord {
    let estimate = robots.first().and_then(|r| r.light_estimate()).map(|e| e.position);
    let density = agent::density::Gaussian::new(estimate.unwrap_or(light), scenario.file.coverage_sigma);
    let points: Vec<IndexedPoint> =
        robots.iter().map(|r| GeomWithData::new([r.body().position.x, r.body().position.y], r.id())).collect();
    let tree = RTree::bulk_load(points);
    let (mut cost_h, mut max_residual, mut fallbacks) = (0.0, 0.0_f64, 0_u32);
    for r in robots {
        let p = r.body().position;
        let me = Site { id: r.id(), position: p };
        let nearest = tree
            .nearest_neighbor_iter(&[p.x, p.y])
            .map(|g| Site { id: g.data, position: Point::new(g.geom()[0], g.geom()[1]) });
        let nearest: Vec<Site> = nearest.collect();
        let cell = agent::geometry::voronoi_cell_from_nearest(&me, nearest.iter().copied(), &scenario.region);
        let (target, moments) = agent::density::cell_target(&density, &cell, p, scenario.file.centroid_method, None);
        // H is the coverage of the whole region (full cells); the residual is measured
        // against the cells the robots use, so range-limited swarms converge to theirs.
        cost_h += moments.cost_about(p);
        let target = match scenario.file.communication_range_m {
            Some(range) => {
                let own = agent::geometry::range_limited_cell(&me, nearest.iter().copied(), &scenario.region, range);
                agent::density::cell_target(&density, &own, p, scenario.file.centroid_method, None).0
            }
            None => target,
        };
        max_residual = max_residual.max((target.point() - p).norm());
        fallbacks += u32::from(!matches!(target, CellTarget::Centroid(_)));
    }
    RoundRecord::at(t, cost_h, max_residual, light, estimate, fallbacks)
}

/// Every robot broadcasts its pose and retargets against the instant's poses.
fn retarget_all(robots: &mut [AgentCore], t: f64, light: Point, round: u64, out: &mut Simulation) -> RoundRecord {
    let points: Vec<IndexedPoint> = robots
        .iter()
        .map(|r| {
            let p = r.body().position;
            GeomWithData::new([p.x, p.y], r.id())
        })
        .collect();
    for r in robots.iter() {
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
    for r in robots.iter_mut() {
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
    let estimate = robots.first().and_then(|r| r.light_estimate()).map(|e| e.position);
    RoundRecord::at(t, cost_h, max_residual, light, estimate, fallbacks)
}

/// Smallest distance between two robots (R-tree nearest neighbours for large swarms).
fn min_pair_distance(robots: &[AgentCore]) -> f64 {
    let pts: Vec<Point> = robots.iter().map(|r| r.body().position).collect();
    if pts.len() < 2 {
        return f64::INFINITY;
    }
    if pts.len() <= 64 {
        let mut best = f64::INFINITY;
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                best = best.min((pts[i] - pts[j]).norm());
            }
        }
        return best;
    }
    let tree = RTree::bulk_load(pts.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>());
    pts.iter()
        .map(|p| {
            tree.nearest_neighbor_iter(&[p.x, p.y])
                .nth(1)
                .map_or(f64::INFINITY, |q| (Point::new(q[0], q[1]) - p).norm())
        })
        .fold(f64::INFINITY, f64::min)
}

fn add_rejections(a: agent::core::Rejections, b: agent::core::Rejections) -> agent::core::Rejections {
    agent::core::Rejections {
        pose_own_id: a.pose_own_id + b.pose_own_id,
        pose_non_finite: a.pose_non_finite + b.pose_non_finite,
        pose_outside_region: a.pose_outside_region + b.pose_outside_region,
        pose_stale: a.pose_stale + b.pose_stale,
        reading_non_finite: a.reading_non_finite + b.reading_non_finite,
        reading_non_positive: a.reading_non_positive + b.reading_non_positive,
        reading_stale: a.reading_stale + b.reading_stale,
        estimate_failed: a.estimate_failed + b.estimate_failed,
    }
}

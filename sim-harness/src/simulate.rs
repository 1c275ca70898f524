//! The deterministic in-process simulator: N agent cores, M simulated sensors and the
//! light, in virtual time.
//!
//! Sync mode (the paper's): every `retarget-period-s` all sensors read the light, every
//! robot hears every reading and every robot's pose of that instant, and all robots
//! retarget at once; between retargets each robot's body integrates the control law with
//! step `dt-s`. Neighbours come from an R-tree of the instant's poses, nearest first, and
//! each robot reads only as many as its cell needs, so a round of N robots costs
//! O(N log N).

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
    /// The mode is not available in-process yet.
    #[error("mode {0:?} is not implemented by the in-process simulator")]
    Unsupported(Mode),
}

type IndexedPoint = GeomWithData<[f64; 2], u32>;

/// Runs a scenario to its end in virtual time. Deterministic for a scenario (its seed
/// drives the sensor noise).
///
/// # Errors
/// [`SimulateError`] if an agent core cannot be built.
pub fn simulate(scenario: &Scenario, mode: Mode) -> Result<Simulation, SimulateError> {
    if mode != Mode::Sync {
        return Err(SimulateError::Unsupported(mode));
    }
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
    let noise_std = scenario.file.sensors.noise_std;
    let ambient = scenario.file.sensors.ambient;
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
    for step in 0..=scenario.steps {
        let t = f64::from(step) * dt;
        let (light_position, _) = scenario.file.light.motion.state_at(scenario.light.position, t);
        let light = agent::estimation::LightSource { position: light_position, ..scenario.light };
        out.min_pair_distance = out.min_pair_distance.min(min_pair_distance(&robots));
        if step % scenario.steps_per_retarget == 0 && step < scenario.steps {
            // Sensors read the light and broadcast.
            for (id, &q) in scenario.sensors.iter().enumerate() {
                let noise: f64 = StandardNormal.sample(&mut rng);
                let intensity = light.intensity_at(q) * (noise_std * noise).exp() + ambient;
                let reading = SensorReading { sensor_id: id as u32, position: q, intensity, sequence: round };
                let frame = Message::Reading(ReadingMsg {
                    sensor_id: id as u32,
                    position: [q.x, q.y],
                    intensity,
                    sequence: round,
                    timestamp_ns: 0,
                });
                out.messages_sent += 1;
                out.bytes_sent += bus_schema::encode(&frame).len() as u64;
                for robot in &mut robots {
                    // Refusals (a glitching sensor) are counted by the core.
                    let _ = robot.on_reading(reading);
                }
            }
            let record = retarget_all(&mut robots, t, light_position, round, &mut out);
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
        out.messages_sent += 1;
        out.bytes_sent += bus_schema::encode(&pose).len() as u64;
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
    let estimate =
        robots.first().and_then(|r| r.light_estimate()).map_or(Point::new(f64::NAN, f64::NAN), |e| e.position);
    RoundRecord {
        t_s: t,
        cost_h,
        max_centroid_residual: max_residual,
        light_x: light.x,
        light_y: light.y,
        estimate_x: estimate.x,
        estimate_y: estimate.y,
        fallbacks,
    }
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

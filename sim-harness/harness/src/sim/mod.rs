//! The in-process simulator: a scenario run in virtual time, deterministic for its seed.
//!
//! Two engines produce the same records ([`Simulation`]):
//!
//! - [`Engine::Nodes`] (the default): one [`robot::node::Node`] per robot, the same
//!   state machine the `agent` process runs, and the simulated sensors' own state machine,
//!   over a simulated bus ([`network`]) with per-link delay, jitter, loss, duplication and
//!   partitions, per-robot clocks, and the faults of a [`faults::FaultPlan`] (crashes and
//!   restarts, freezes, slow robots, a hostile stranger). Sync and async, every protocol
//!   rule included. See [`world`].
//! - [`Engine::Lockstep`]: the fast path for very large sync swarms. Every retarget
//!   period all robots retarget at once against the instant's positions from a grid of
//!   bins ([`site_grid`]; a round of N robots costs O(N)) and step their bodies together; no bus, no
//!   protocol, so no faults. Its sync results equal the nodes' (a test checks the paper
//!   scenario to rounding, `tests/engines.rs`). See [`lockstep`].
//!
//! # Layout
//! - [`network`]: topics, subscriptions and links.
//! - [`faults`]: link models, clocks and fault schedules.
//! - [`world`]: the node engine.
//! - [`lockstep`]: the fast path.
//! - [`site_grid`]: the instant's robots on a grid, nearest first.
//!
//! Why one long file (about 600 lines before the tests): it is the records both engines
//! share and the metrics computed over them (steps, rounds, cells, the trace plan,
//! residuals and tolerances, H, proximity), which belong together.

pub mod faults;
pub mod lockstep;
pub mod network;
pub mod site_grid;
mod stranger;
pub mod world;

use bus_schema::message::Message;
use rayon::prelude::*;
use robot::density::{CellTarget, Density, Gaussian, Uniform, cell_target};
use robot::geometry::{ConvexPolygon, Point, Site, robot_cell};

use crate::scenario::Scenario;
use site_grid::{NearestScratch, SiteGrid};

/// How robots are coordinated: sync rounds or async clocks.
pub use robot::config::Mode;

/// Which engine runs an in-process simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Engine {
    /// Robot nodes over a simulated bus (every protocol rule, faults).
    #[default]
    Nodes,
    /// All robots in lockstep from the instant's positions (sync only; very large swarms).
    Lockstep,
}

impl Engine {
    /// `nodes` or `lockstep`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Engine::Nodes => "nodes",
            Engine::Lockstep => "lockstep",
        }
    }
}

/// An engine name other than `nodes` and `lockstep`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not an engine (nodes, lockstep)")]
pub struct UnknownEngine(pub String);

impl std::str::FromStr for Engine {
    type Err = UnknownEngine;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "nodes" => Ok(Engine::Nodes),
            "lockstep" => Ok(Engine::Lockstep),
            other => Err(UnknownEngine(other.to_owned())),
        }
    }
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

impl StepRecord {
    /// Robot `robot`'s body and target at `t_s`.
    #[must_use]
    pub fn of(t_s: f64, robot: u32, body: &robot::control::BodyState, target: Point) -> Self {
        let (p, v) = (body.position, body.velocity);
        Self { t_s, robot, x: p.x, y: p.y, vx: v.x, vy: v.y, target_x: target.x, target_y: target.y }
    }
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
    /// Largest distance from a robot to its cell's centroid over that robot's tolerance
    /// ([`Scenario::tolerance_in`]): below 1, every robot is converged.
    pub max_residual_over_tolerance: f64,
    /// True light position.
    pub light_x: f64,
    /// True light position.
    pub light_y: f64,
    /// The reporting robot's light estimate (NaN before the first).
    pub estimate_x: f64,
    /// The reporting robot's light estimate (NaN before the first).
    pub estimate_y: f64,
    /// Robots whose target is a fallback instead of a centroid.
    pub fallbacks: u32,
    /// |mean robot position - true light|, metres.
    pub tracking_error: f64,
}

impl RoundRecord {
    /// The record at `t_s`: the swarm's cost and largest residuals, the true light, the
    /// estimate in use (NaN when there is none yet) and the swarm's mean position (for the
    /// tracking error).
    pub fn at(
        t_s: f64,
        cost_h: f64,
        residual: ResidualMax,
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
            max_centroid_residual: residual.metres,
            max_residual_over_tolerance: residual.over_tolerance,
            light_x: light.x,
            light_y: light.y,
            estimate_x: e.x,
            estimate_y: e.y,
            fallbacks,
            tracking_error,
        }
    }
}

/// The largest robot-to-centroid distance at one instant, in metres and over each
/// robot's own tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ResidualMax {
    /// Metres.
    pub metres: f64,
    /// Over the robot's tolerance ([`Scenario::tolerance_in`]).
    pub over_tolerance: f64,
}

impl ResidualMax {
    /// Takes in one robot's residual and tolerance, metres.
    pub fn add(&mut self, residual_m: f64, tolerance_m: f64) {
        self.metres = self.metres.max(residual_m);
        // A degenerate cell has no size and its robot holds still (residual 0): within.
        let ratio = if residual_m > 0.0 { residual_m / tolerance_m } else { 0.0 };
        self.over_tolerance = self.over_tolerance.max(ratio);
    }

    /// The larger of both.
    #[must_use]
    pub fn max(self, other: Self) -> Self {
        Self { metres: self.metres.max(other.metres), over_tolerance: self.over_tolerance.max(other.over_tolerance) }
    }
}

/// Trace rows (robot x instant) a run keeps at most, about: 64 MB in memory, 140 MB as
/// `trace.csv`. See [`TracePlan`].
pub const TRACE_ROWS_MAX: u64 = 1_000_000;

/// Robots a trace follows at most: each is a topic of `run.mcap` (which holds at most
/// 65,535 channels) and a trail in the player.
pub const TRACED_ROBOTS_MAX: u64 = 10_000;

/// Which robots and instants the trace ([`Simulation::steps`]) keeps, so that a run of
/// any size stays within [`TRACE_ROWS_MAX`] rows: every step of every robot when they
/// fit; else every robot at each retarget (and at the end); else, at each retarget, the
/// robots whose id is a multiple of `robot_stride`, at most [`TRACED_ROBOTS_MAX`] of them. The round records
/// ([`Simulation::rounds`]) and the final positions always cover every robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct TracePlan {
    /// Every integration step (else only the retargets and the last step).
    pub every_step: bool,
    /// Robots kept: those whose id is a multiple of this.
    pub robot_stride: u32,
}

impl TracePlan {
    /// The plan for `robots` robots over `steps` steps, retargeting every
    /// `steps_per_retarget`.
    #[must_use]
    pub fn for_run(robots: usize, steps: u32, steps_per_retarget: u32) -> Self {
        let robots = robots as u64;
        if robots <= TRACED_ROBOTS_MAX && robots * (u64::from(steps) + 1) <= TRACE_ROWS_MAX {
            return Self { every_step: true, robot_stride: 1 };
        }
        let instants = u64::from(steps / steps_per_retarget.max(1)) + 2;
        let stride = (robots * instants).div_ceil(TRACE_ROWS_MAX).max(robots.div_ceil(TRACED_ROBOTS_MAX)).max(1);
        Self { every_step: false, robot_stride: u32::try_from(stride).unwrap_or(u32::MAX) }
    }

    /// The plan for `scenario`.
    #[must_use]
    pub fn of(scenario: &Scenario) -> Self {
        Self::for_run(scenario.robots.len(), scenario.steps, scenario.steps_per_retarget)
    }

    /// Whether step `step` (of `steps`, retargeting every `steps_per_retarget`) is kept.
    #[must_use]
    pub fn keeps_step(&self, step: u32, steps: u32, steps_per_retarget: u32) -> bool {
        self.every_step || step.is_multiple_of(steps_per_retarget.max(1)) || step == steps
    }

    /// Whether robot `id`'s rows are kept.
    #[must_use]
    pub fn keeps_robot(&self, id: u32) -> bool {
        id.is_multiple_of(self.robot_stride)
    }
}

impl Default for TracePlan {
    fn default() -> Self {
        Self { every_step: true, robot_stride: 1 }
    }
}

/// Runs of up to this many robots record every robot's cell at every retarget
/// ([`Simulation::cells`]); larger runs record none (a 10,000-robot run would hold
/// hundreds of megabytes of polygons).
pub const CELLS_RECORDED_UP_TO: usize = 1_000;

/// A sensor's reading as it was published (in-process) or heard (multi-process).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadingRecord {
    /// Run time, seconds: when it was published in-process; in a multi-process sync run,
    /// the body time of the first retarget that could use it; else the observer's clock.
    pub t_s: f64,
    /// Sensor id.
    pub sensor: u32,
    /// Where the sensor stands, metres.
    pub position: Point,
    /// The intensity it read (the paper's `i(q)`, dimensionless).
    pub intensity: f64,
}

/// One robot's cell and target at one retarget, for the recordings and the player.
#[derive(Debug, Clone, PartialEq)]
pub struct CellRecord {
    /// Simulated time, seconds.
    pub t_s: f64,
    /// Robot id.
    pub robot: u32,
    /// Where the robot stood, metres.
    pub position: Point,
    /// Where it headed, metres.
    pub target: Point,
    /// Its cell, counter-clockwise.
    pub cell: Vec<Point>,
    /// Its light estimate, if any.
    pub estimate: Option<Point>,
}

/// Everything a run produced.
#[derive(Debug, Clone, Default)]
pub struct Simulation {
    /// Per-step trace, by time then robot: the rows [`Simulation::trace`] keeps.
    pub steps: Vec<StepRecord>,
    /// Which rows the trace keeps.
    pub trace: TracePlan,
    /// Per-retarget swarm metrics.
    pub rounds: Vec<RoundRecord>,
    /// Per-retarget cells and targets, by time then robot (runs of up to
    /// [`CELLS_RECORDED_UP_TO`] robots).
    pub cells: Vec<CellRecord>,
    /// The sensors' readings, by time.
    pub readings: Vec<ReadingRecord>,
    /// Final positions, by robot id.
    pub final_positions: Vec<Point>,
    /// Robots never heard (a joiner whose process never started before the run ended):
    /// their `final_positions` entry is their scenario start, not a position reached.
    pub never_started: Vec<u32>,
    /// The light at the end.
    pub light_true_final: Point,
    /// The reporting robot's final estimate.
    pub light_estimate_final: Option<Point>,
    /// Time from which every robot stayed within tolerance of its centroid to the end of
    /// the run (the last entry into tolerance), if it ended so.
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
    /// Input the robots' cores refused, summed over robots.
    pub rejections: robot::core::Rejections,
    /// Messages the robots' trust screens refused, summed over robots.
    pub refusals: robot::node::screen::Refusals,
}

/// A record time as whole nanoseconds, the key that matches a step, a round and a cell
/// record of one instant (run times are sums of the same steps, equal to far below a
/// nanosecond). Times before 0 map to 0.
#[must_use]
pub fn instant_ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

impl Simulation {
    /// The trace at each retarget (each time in `rounds`), in trace order, keyed by
    /// [`instant_ns`]; a retarget without trace rows has no entry.
    #[must_use]
    pub fn steps_at_retargets(&self) -> std::collections::BTreeMap<u64, Vec<&StepRecord>> {
        let mut at: std::collections::BTreeMap<u64, Vec<&StepRecord>> =
            self.rounds.iter().map(|r| (instant_ns(r.t_s), Vec::new())).collect();
        for s in &self.steps {
            if let Some(rows) = at.get_mut(&instant_ns(s.t_s)) {
                rows.push(s);
            }
        }
        at.retain(|_, rows| !rows.is_empty());
        at
    }

    /// Counts one broadcast frame.
    pub fn count_frame(&mut self, frame: &Message) {
        self.count_encoded(bus_schema::encoded_len(frame) as u64);
    }

    /// Counts one broadcast frame of `bytes` encoded bytes.
    pub fn count_encoded(&mut self, bytes: u64) {
        self.messages_sent += 1;
        self.bytes_sent += bytes;
    }

    /// Sets [`Simulation::converged_at_s`] from the round records: the first record from
    /// which in every later one (those at or after `settled_from_s`) every robot is within
    /// its tolerance.
    pub fn mark_convergence(&mut self, settled_from_s: f64) {
        let mut since = None;
        for r in self.rounds.iter().filter(|r| r.t_s >= settled_from_s - 1e-9) {
            if r.max_residual_over_tolerance < 1.0 {
                since.get_or_insert(r.t_s);
            } else {
                since = None;
            }
        }
        self.converged_at_s = since;
    }
}

/// Why a simulation could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// A robot's parameters were refused.
    #[error("robot {id}: {reason}")]
    Robot {
        /// The robot.
        id: u32,
        /// Why.
        reason: String,
    },
    /// The lockstep engine runs sync swarms only.
    #[error("the lockstep engine runs sync swarms only; use the nodes engine for async")]
    LockstepAsync,
}

/// Runs `scenario` in `mode` with the default engine for its size: the nodes up to
/// [`NODES_UP_TO`] robots, lockstep above (sync only; async always runs nodes).
///
/// # Errors
/// [`SimulateError`] if a robot's parameters are refused.
pub fn simulate(scenario: &Scenario, mode: Mode) -> Result<Simulation, SimulateError> {
    simulate_with_progress(scenario, mode, default_engine(scenario, mode), |_, _| {})
}

/// Robots up to which in-process sync runs use the node engine by default. The nodes
/// deliver every pose to every robot that hears it, each through its screen and barrier:
/// without a range a round is N squared deliveries (10 rounds of 300 robots take about
/// 3.4 s, of 500 about 14 s; docs/performance.md).
pub const NODES_UP_TO: usize = 300;

/// The engine [`simulate`] picks.
#[must_use]
pub fn default_engine(scenario: &Scenario, mode: Mode) -> Engine {
    if mode == Mode::Sync && (scenario.robots.len() > NODES_UP_TO || scenario.file.onboard_sensors) {
        Engine::Lockstep
    } else {
        Engine::Nodes
    }
}

/// [`simulate`] with an engine, calling `progress(done, total)` as simulated time passes
/// (in steps of `dt-s`).
///
/// # Errors
/// [`SimulateError`].
pub fn simulate_with_progress(
    scenario: &Scenario,
    mode: Mode,
    engine: Engine,
    progress: impl FnMut(u32, u32),
) -> Result<Simulation, SimulateError> {
    match engine {
        Engine::Lockstep if mode == Mode::Sync => lockstep::run(scenario, progress),
        Engine::Lockstep => Err(SimulateError::LockstepAsync),
        Engine::Nodes => {
            let plan = faults::FaultPlan::none(scenario.link_model());
            Ok(world::World::new(scenario, mode, plan)?.with_progress(progress).run().simulation)
        }
    }
}

/// H, the largest centroid residuals and the fallbacks of the robots at `positions` (id,
/// position), with the density at `estimate` (uniform without one). H is the coverage of
/// the whole region over full Voronoi cells; the residual is measured against the cells
/// the robots use ([`robot_cell`]: range-limited, buffered with fresh poses), so such
/// swarms converge to theirs. Robots are measured in parallel, and summed in order.
#[must_use]
pub fn swarm_metrics(
    scenario: &Scenario,
    positions: &[(u32, Point)],
    estimate: Option<Point>,
) -> (f64, ResidualMax, u32) {
    let sigma = scenario.file.parameters.coverage_sigma;
    let grid = SiteGrid::new(positions);
    let margin = scenario.cell_buffer().map_or(0.0, |b| b.robot_radius_m);
    let range = scenario.file.parameters.communication_range_m;
    let method = scenario.file.parameters.centroid_method;
    let per_robot: Vec<(f64, f64, f64, bool)> = positions
        .par_iter()
        .map_init(NearestScratch::default, |scratch, &(id, p)| {
            let (gaussian, uniform);
            let density: &dyn Density = match estimate {
                Some(e) => {
                    gaussian = Gaussian::new(e, sigma);
                    &gaussian
                }
                None => {
                    uniform = Uniform;
                    &uniform
                }
            };
            let me = Site { id, position: p };
            // Nearest first, read only as far as each cell needs.
            let full =
                robot_cell(&me, grid.nearest_with(p, &mut *scratch).map(|s| (s, 0.0)), &scenario.region, None, 0.0);
            let (target, moments) = cell_target(density, &full, p, method, None);
            let (target, own) = if range.is_some() || margin > 0.0 {
                let nearest = grid.nearest_with(p, &mut *scratch).map(|s| (s, margin));
                let own = robot_cell(&me, nearest, &scenario.region, range, margin);
                (cell_target(density, &own, p, method, None).0, own)
            } else {
                (target, full)
            };
            let tolerance = scenario.tolerance_in(&own);
            (moments.cost_about(p), (target.point() - p).norm(), tolerance, !matches!(target, CellTarget::Centroid(_)))
        })
        .collect();
    let (mut cost_h, mut residual, mut fallbacks) = (0.0, ResidualMax::default(), 0_u32);
    for (cost, r, tolerance, fallback) in per_robot {
        cost_h += cost;
        residual.add(r, tolerance);
        fallbacks += u32::from(fallback);
    }
    (cost_h, residual, fallbacks)
}

/// H alone (eq. 3) of the robots at `positions` over full Voronoi cells of the region,
/// with the density at `estimate` (uniform without one): [`swarm_metrics`]'s first
/// figure, for engines that have the residuals from the robots' own cells already.
#[must_use]
pub fn swarm_cost_h(scenario: &Scenario, positions: &[(u32, Point)], estimate: Option<Point>) -> f64 {
    let grid = SiteGrid::new(positions);
    let costs: Vec<f64> = positions
        .par_iter()
        .map_init(NearestScratch::default, |scratch, &(id, position)| {
            full_cell_cost(scenario, &grid, Site { id, position }, estimate, scratch)
        })
        .collect();
    costs.iter().sum()
}

/// Robot `site`'s term of H (eq. 3) over its full Voronoi cell of the region among the
/// robots in `grid`, with the density at `estimate` (uniform without one): H for engines
/// whose robots' own cells are range-limited or buffered.
#[must_use]
pub(crate) fn full_cell_cost(
    scenario: &Scenario,
    grid: &SiteGrid,
    site: Site,
    estimate: Option<Point>,
    scratch: &mut NearestScratch,
) -> f64 {
    let p = site.position;
    let method = scenario.file.parameters.centroid_method;
    let full = robot_cell(&site, grid.nearest_with(p, scratch).map(|s| (s, 0.0)), &scenario.region, None, 0.0);
    let moments = match estimate {
        Some(e) => cell_target(&Gaussian::new(e, scenario.file.parameters.coverage_sigma), &full, p, method, None).1,
        None => cell_target(&Uniform, &full, p, method, None).1,
    };
    moments.cost_about(p)
}

/// The mean of `positions`.
#[must_use]
pub fn mean_position(positions: &[(u32, Point)]) -> Option<Point> {
    if positions.is_empty() {
        return None;
    }
    let sum = positions.iter().map(|(_, p)| p.coords).sum::<robot::geometry::Vector>();
    Some(Point::from(sum / positions.len() as f64))
}

/// The region's polygon as the player and the recordings draw it.
#[must_use]
pub fn polygon_points(cell: &ConvexPolygon) -> Vec<Point> {
    cell.vertices().to_vec()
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
    /// The last instant's robots, binned (its buffers serve the next).
    grid: SiteGrid,
    /// The last instant's smallest pair distance, and the side of a bin of one robot
    /// then (about the robots' spacing), metres.
    last_pair: f64,
    last_spacing: f64,
}

/// Robots a bin the proximity check bins by: four, wider than an evenly spread swarm's
/// spacing, so its smallest pair comes from adjacent bins; one when the last instant's
/// smallest pair was well within a robot's spacing (robots move little in a step), which
/// compares each robot with a quarter of the robots. A guess that misses costs time, not
/// the answer ([`SiteGrid::min_pair_distance`] falls back to a full search).
fn proximity_sites_per_bin(last_pair: f64, last_spacing: f64) -> f64 {
    if last_pair < 0.5 * last_spacing { 1.0 } else { 4.0 }
}

impl Proximity {
    /// For robots of `radius_m` (`None`: points, no contacts).
    pub fn new(radius_m: Option<f64>) -> Self {
        Self {
            radius_m,
            in_contact: std::collections::BTreeSet::new(),
            min_pair_distance: f64::INFINITY,
            contacts: radius_m.map(|_| 0),
            grid: SiteGrid::empty(),
            last_pair: f64::INFINITY,
            last_spacing: 0.0,
        }
    }

    /// Takes in the robots' positions at one instant, (id, position) in any order.
    /// Positions that are not finite are left out (they are no robot's place).
    pub fn observe(&mut self, robots: &[(u32, Point)]) {
        let sites_per_bin = proximity_sites_per_bin(self.last_pair, self.last_spacing);
        self.grid.rebin(robots, sites_per_bin);
        let grid = &self.grid;
        let nearest = grid.min_pair_distance().unwrap_or(f64::INFINITY);
        self.min_pair_distance = self.min_pair_distance.min(nearest);
        (self.last_pair, self.last_spacing) = (nearest, grid.side() / sites_per_bin.sqrt());
        if let (Some(radius), Some(contacts)) = (self.radius_m, self.contacts.as_mut()) {
            let reach = 2.0 * radius;
            let pairs: Vec<Vec<(u32, u32)>> = grid
                .sites()
                .par_iter()
                .map(|s| {
                    grid.within(s.position, reach)
                        .filter(|q| s.id < q.id && (q.position - s.position).norm() < reach)
                        .map(|q| (s.id, q.id))
                        .collect()
                })
                .collect();
            let now: std::collections::BTreeSet<(u32, u32)> = pairs.into_iter().flatten().collect();
            *contacts += now.difference(&self.in_contact).count() as u64;
            self.in_contact = now;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each instant's smallest pair is found whatever bins the last instant chose: a
    /// random swarm (a pair well within the spacing: bins of one robot next), then a
    /// lattice whose closest pair is a whole spacing apart (the guess misses), then the
    /// random swarm again.
    #[test]
    fn the_proximity_check_finds_each_instants_smallest_pair() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let random: Vec<(u32, Point)> =
            (0..400).map(|i| (i, Point::new(rng.random::<f64>(), rng.random::<f64>()))).collect();
        let lattice: Vec<(u32, Point)> =
            (0..400).map(|i| (i, Point::new(f64::from(i % 20) * 0.05, f64::from(i / 20) * 0.05))).collect();
        let brute = |robots: &[(u32, Point)]| {
            let mut best = f64::INFINITY;
            for (i, (_, a)) in robots.iter().enumerate() {
                for (_, b) in &robots[i + 1..] {
                    best = best.min((a - b).norm());
                }
            }
            best
        };
        let mut p = Proximity::new(None);
        for robots in [&random, &random, &lattice, &lattice, &random] {
            p.observe(robots);
            assert_eq!(p.last_pair, brute(robots));
        }
        assert_eq!(p.min_pair_distance, brute(&random));
    }

    #[test]
    fn a_nan_position_does_not_break_the_proximity_count() {
        // A pose the screen would refuse, fed anyway: it is no robot's place.
        let mut p = Proximity::new(Some(0.05));
        p.observe(&[(0, Point::new(0.2, 0.2)), (1, Point::new(f64::NAN, 0.5)), (2, Point::new(0.25, 0.2))]);
        assert!((p.min_pair_distance - 0.05).abs() < 1e-12);
        assert_eq!(p.contacts, Some(1));
    }

    #[test]
    fn convergence_counts_from_the_last_entry_into_tolerance() {
        let mut sim = Simulation::default();
        let residual = |r: f64| {
            let mut m = ResidualMax::default();
            m.add(r, 0.01);
            m
        };
        for (t, r) in [(0.0, 0.5), (1.0, 0.005), (2.0, 0.5), (3.0, 0.005), (4.0, 0.001)] {
            sim.rounds.push(RoundRecord::at(t, 0.0, residual(r), Point::origin(), None, 0, None));
        }
        sim.mark_convergence(0.0);
        assert_eq!(sim.converged_at_s, Some(3.0), "the dip at 1 s was not convergence");
        sim.rounds.push(RoundRecord::at(5.0, 0.0, residual(0.5), Point::origin(), None, 0, None));
        sim.mark_convergence(0.0);
        assert_eq!(sim.converged_at_s, None, "it ended out of tolerance");
    }

    #[test]
    fn the_trace_plan_keeps_every_row_that_fits_and_thins_out_robots_beyond() {
        let full = TracePlan::for_run(4, 200, 4);
        assert_eq!(full, TracePlan { every_step: true, robot_stride: 1 });
        // 10,000 robots x 201 steps do not fit; x 52 retargets do.
        let retargets = TracePlan::for_run(10_000, 200, 4);
        assert_eq!(retargets, TracePlan { every_step: false, robot_stride: 1 });
        assert!(
            retargets.keeps_step(8, 200, 4) && retargets.keeps_step(200, 200, 4) && !retargets.keeps_step(9, 200, 4)
        );
        // 20,000 robots over 2 s: every robot's retargets would fit in the rows, but not
        // as run.mcap's topics: every second robot.
        assert_eq!(TracePlan::for_run(20_000, 40, 4).robot_stride, 2);
        // A million robots: every 100th, 10,000 robots.
        let sparse = TracePlan::for_run(1_000_000, 200, 4);
        assert_eq!(sparse.robot_stride, 100);
        assert!(sparse.keeps_robot(200) && !sparse.keeps_robot(201));
    }

    /// Issue 15: with the absolute tolerance alone, a dense swarm (here 1,000 random robots
    /// in a 0.2 m square: cells about 6 mm across, so every robot is within 1 cm of its
    /// centroid where it stands) counted as converged at 0 s.
    #[test]
    fn a_dense_swarm_is_not_converged_before_it_has_moved() {
        let overrides =
            ["robots.random=1000", "region=[0.0, 0.0, 0.2, 0.2]", "light.position=[0.1, 0.15]", "duration-s=0.4"]
                .map(str::to_owned);
        let scenario = Scenario::from_file(Scenario::load_file_with("swarm-1000", &overrides).unwrap()).unwrap();
        let sim = simulate_with_progress(&scenario, Mode::Sync, Engine::Lockstep, |_, _| {}).unwrap();
        let first = sim.rounds[0];
        assert!(first.max_centroid_residual < scenario.file.convergence_tolerance, "{first:?}");
        assert!(first.max_residual_over_tolerance > 1.0, "{first:?}");
        assert_ne!(sim.converged_at_s, Some(0.0));
    }
}

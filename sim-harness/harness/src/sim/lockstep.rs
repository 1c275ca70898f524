//! The fast path for very large sync swarms: every retarget period all robots' cores
//! retarget at once against the instant's positions, and step their bodies together.
//!
//! What the sync barrier guarantees when nothing goes wrong (every robot computes round
//! `k+1` from the round-`k` poses of all the others) is taken as given here: no bus, no
//! node, no faults. Neighbours come from the instant's positions binned on a grid
//! ([`SiteGrid`]), nearest first, and each robot reads only as many as its cell needs,
//! so a round of N robots costs O(N). With `onboard-sensors` every robot also reads the light where it
//! stands (a simulator-only sensor).
//!
//! The robots' work within an instant is independent (each reads the instant's positions
//! and changes only itself), so it runs on every core ([`rayon`]); whatever is summed
//! over robots is gathered in a fixed order first (the round's sums by robot id, the mean
//! position in the order the robots are kept), so a run is the same on any number of
//! cores. The robots are kept in the order of their starts' bins, so that neighbours are
//! read from nearby memory (`Swarm`). The trace keeps what [`TracePlan`] says.

use bus_schema::message::{Message, PoseMsg, ReadingMsg, Stamp};
use rand::SeedableRng;
use rayon::prelude::*;
use robot::core::{AgentCore, Retarget, SensorReading};
use robot::density::CellTarget;
use robot::geometry::{Point, Site, is_full_voronoi_cell};
use sensor::light::{LightSource, ReadingModel};

use crate::scenario::Scenario;
use crate::sim::{
    Proximity, ResidualMax, RoundRecord, SimulateError, Simulation, StepRecord, TracePlan, full_cell_cost,
    mean_position,
    site_grid::{NearestScratch, PARALLEL_FROM, SITES_PER_BIN, SiteGrid},
};

/// Onboard readings a robot keeps: its readings at its last this many retargets.
pub const ONBOARD_HISTORY: u32 = 8;
/// Sensor ids from here up are onboard readings (robot `r`'s slot `k` is
/// `ONBOARD_SENSOR_BASE + r * ONBOARD_HISTORY + k`), far above any static sensor's id.
pub const ONBOARD_SENSOR_BASE: u32 = 1 << 30;

/// Runs a sync scenario to its end, calling `progress(step, steps)` after every step.
///
/// Robots that die (`[[events]]`) stop and stand still; joiners start at rest at their
/// time. Only the running robots count in the metrics, and convergence counts from the
/// last event ([`Scenario::settled_from_s`]).
///
/// # Errors
/// [`SimulateError::Robot`] if a robot's core cannot be built.
pub fn run(scenario: &Scenario, mut progress: impl FnMut(u32, u32)) -> Result<Simulation, SimulateError> {
    let swarm = Swarm::new(scenario)?;
    let Swarm { mut robots, slot_of, id_of } = swarm;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(scenario.file.seed);
    let model = ReadingModel { noise_std: scenario.file.sensors.noise_std, ambient: scenario.file.sensors.ambient };
    let dt = scenario.file.parameters.dt_s;
    let trace = TracePlan::of(scenario);
    let traced_robots = robots.len().div_ceil(trace.robot_stride as usize);
    let traced_steps = if trace.every_step {
        scenario.steps as usize + 1
    } else {
        (scenario.steps / scenario.steps_per_retarget) as usize + 2
    };
    let mut out = Simulation {
        steps: Vec::with_capacity(traced_robots * traced_steps),
        trace,
        light_true_final: scenario.light.position,
        min_pair_distance: f64::INFINITY,
        contacts: scenario.file.parameters.robot_radius_m.map(|_| 0),
        ..Simulation::default()
    };
    let (mut tracking_sum, mut tracking_samples) = (0.0, 0_u64);
    let mut round = 0_u64;
    let mut proximity = Proximity::new(scenario.file.parameters.robot_radius_m);
    let mut grid = SiteGrid::empty();
    // Which robots run at `t`, by slot (where each robot is kept).
    let alive_at =
        |t: f64| -> Vec<bool> { id_of.iter().map(|&id| scenario.lifetimes[id as usize].alive_at(t)).collect() };
    // The slots of the robots that join or die: only theirs change from step to step.
    let eventful: Vec<usize> = (0..robots.len())
        .filter(|&s| {
            let lifetime = &scenario.lifetimes[id_of[s] as usize];
            lifetime.joins_mid_run() || lifetime.dies_at_s.is_some()
        })
        .collect();
    // The running robots' ids, in order.
    let running_of =
        |alive: &[bool]| -> Vec<usize> { (0..slot_of.len()).filter(|&id| alive[slot_of[id] as usize]).collect() };
    let mut alive_in_slot = alive_at(0.0);
    let mut running = running_of(&alive_in_slot);
    // The running robots' positions, by slot: gathered as the bodies step (reading every
    // robot's body misses the cache, so once a step, not twice).
    let mut positions: Vec<(u32, Point)> =
        robots.iter().zip(&alive_in_slot).filter(|(_, a)| **a).map(|(r, _)| (r.id(), r.body().position)).collect();
    for step in 0..=scenario.steps {
        let t = f64::from(step) * dt;
        let (light_position, _) = scenario.light_path.state_at(t);
        let light = LightSource { position: light_position, ..scenario.light };
        proximity.observe(&positions);
        if step % scenario.steps_per_retarget == 0 && step < scenario.steps {
            let mut readings = Vec::with_capacity(scenario.sensors.len());
            for (id, &q) in scenario.sensors.iter().enumerate() {
                let intensity = model.read(&light, q, &mut rng);
                let sensor_id = id as u32;
                out.count_frame(&Message::Reading(ReadingMsg {
                    sensor_id,
                    position: [q.x, q.y],
                    intensity,
                    sequence: round,
                    timestamp_ns: 0,
                }));
                readings.push(SensorReading { sensor_id, position: q, intensity, sequence: round });
            }
            robots.par_iter_mut().zip(&alive_in_slot).filter(|(_, a)| **a).for_each(|(r, _)| {
                for &reading in &readings {
                    // Refusals (a glitching sensor) are counted by the core.
                    let _ = r.on_reading(reading);
                }
            });
            if scenario.file.onboard_sensors {
                for &i in &running {
                    read_onboard(&model, &light, &mut robots[slot_of[i] as usize], round, &mut rng);
                }
            }
            let first = running.first().map(|&id| slot_of[id] as usize);
            let swarm = Slots { robots: &mut robots, alive: &alive_in_slot, first, slot_of: &slot_of, grid: &mut grid };
            let record = retarget_all(scenario, swarm, &positions, t, light_position, round, &mut out);
            out.rounds.push(record);
            round += 1;
        }
        if let Some(mean) = mean_position(&positions) {
            tracking_sum += (mean - light_position).norm();
            tracking_samples += 1;
        }
        if trace.keeps_step(step, scenario.steps, scenario.steps_per_retarget) {
            for &i in running.iter().filter(|&&i| trace.keeps_robot(i as u32)) {
                let r = &robots[slot_of[i] as usize];
                out.steps.push(StepRecord::of(t, r.id(), &r.body(), r.target()));
            }
        }
        out.light_true_final = light_position;
        if step < scenario.steps {
            let t_next = f64::from(step + 1) * dt;
            let changes =
                eventful.iter().any(|&s| alive_in_slot[s] != scenario.lifetimes[id_of[s] as usize].alive_at(t_next));
            let alive_next = changes.then(|| alive_at(t_next));
            let next = alive_next.as_deref().unwrap_or(&alive_in_slot);
            let step_body = |((r, &now), &next): ((&mut AgentCore, &bool), &bool)| {
                if now {
                    r.step(dt);
                }
                next.then(|| (r.id(), r.body().position))
            };
            if running.len() < PARALLEL_FROM {
                positions = robots.iter_mut().zip(&alive_in_slot).zip(next).filter_map(step_body).collect();
            } else if running.len() == robots.len() && !changes {
                // Everyone runs on: the positions in place (collecting filtered items
                // would join the workers' pieces on this thread).
                robots
                    .par_iter_mut()
                    .map(|r| {
                        r.step(dt);
                        (r.id(), r.body().position)
                    })
                    .collect_into_vec(&mut positions);
            } else {
                positions = robots.par_iter_mut().zip(&alive_in_slot).zip(next).filter_map(step_body).collect();
            }
            if let Some(next) = alive_next {
                running = running_of(&next);
                alive_in_slot = next;
            }
        }
        progress(step, scenario.steps);
    }
    out.mark_convergence(scenario.settled_from_s());
    out.mean_tracking_error = tracking_sum / tracking_samples.max(1) as f64;
    out.min_pair_distance = proximity.min_pair_distance;
    out.contacts = proximity.contacts;
    out.final_positions = slot_of.iter().map(|&s| robots[s as usize].body().position).collect();
    let last_t = f64::from(scenario.steps) * dt;
    let reporter = scenario.lifetimes.iter().position(|l| l.alive_at(last_t)).map(|i| &robots[slot_of[i] as usize]);
    out.light_estimate_final = reporter.and_then(|r| r.light_estimate()).map(|e| e.position);
    for r in &robots {
        out.rejections = out.rejections + r.rejections();
    }
    Ok(out)
}

/// The robots' cores, kept in the order of their start positions' bins
/// ([`SiteGrid::sites`]) rather than by id: robots that are neighbours are kept close
/// together (their cores, and what each core allocates as it is built), so a worker
/// going through a stretch of robots reads a few bins of the grid and a stretch of
/// memory, not the whole swarm's at random. (Robots move, so the order is their start's;
/// a swarm that travels far reads more of memory at random again.)
struct Swarm {
    robots: Vec<AgentCore>,
    /// Robot `id` is kept in `robots[slot_of[id]]`.
    slot_of: Vec<u32>,
    /// `robots[s]` is robot `id_of[s]`.
    id_of: Vec<u32>,
}

impl Swarm {
    fn new(scenario: &Scenario) -> Result<Self, SimulateError> {
        let starts: Vec<(u32, Point)> = scenario.robots.iter().enumerate().map(|(i, &p)| (i as u32, p)).collect();
        // Non-finite starts are not binned: they go last (and fail to build).
        let grid = SiteGrid::new(&starts);
        let mut binned = vec![false; starts.len()];
        let mut id_of: Vec<u32> = Vec::with_capacity(starts.len());
        for s in grid.sites() {
            binned[s.id as usize] = true;
            id_of.push(s.id);
        }
        id_of.extend((0..starts.len() as u32).filter(|&id| !binned[id as usize]));
        let mut slot_of = vec![0_u32; id_of.len()];
        for (slot, &id) in id_of.iter().enumerate() {
            slot_of[id as usize] = slot as u32;
        }
        let robots = id_of
            .par_iter()
            .map(|&id| {
                let params = scenario
                    .agent_config(id, robot::config::Mode::Sync, robot::config::Pacing::AsFastAsPossible, 1)
                    .validate()
                    .map_err(|e| SimulateError::Robot { id, reason: e.to_string() })?;
                AgentCore::new(params.core, params.start)
                    .map_err(|e| SimulateError::Robot { id, reason: e.to_string() })
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { robots, slot_of, id_of })
    }
}

/// The robots' cores in their slots ([`Swarm`]), with which are running.
struct Slots<'a> {
    robots: &'a mut [AgentCore],
    /// By slot.
    alive: &'a [bool],
    /// The slot of the running robot of the smallest id: it estimates first.
    first: Option<usize>,
    /// By id.
    slot_of: &'a [u32],
    /// The grid the round bins the robots on (its buffers kept from round to round).
    grid: &'a mut SiteGrid,
}

/// Robot `robot` reads the light where it stands (the static sensors' noise and ambient)
/// into the slot of its `k`-th reading. The reading stays its own: it is not broadcast.
fn read_onboard<R: rand::Rng>(model: &ReadingModel, light: &LightSource, robot: &mut AgentCore, k: u64, rng: &mut R) {
    let q = robot.body().position;
    let intensity = model.read(light, q, rng);
    let slot = (k % u64::from(ONBOARD_HISTORY)) as u32;
    let sensor_id = ONBOARD_SENSOR_BASE + robot.id() * ONBOARD_HISTORY + slot;
    // A reading at the light itself is infinite: refused and counted by the core.
    let _ = robot.on_reading(SensorReading { sensor_id, position: q, intensity, sequence: k });
}

/// Every running robot (`alive`, at `positions`) broadcasts its pose and retargets
/// against the instant's poses: the first one alone, then the others in parallel, each
/// taking the first one's light estimate when it holds the same readings (the static
/// sensors' broadcast: one search a round instead of one per robot, the same estimate).
///
/// H is the coverage of the whole region over full Voronoi cells, with the density at
/// the first robot's estimate. Where the robots' own cells are range-limited or
/// buffered, a robot's term is its own cell's cost only when that cell is its full cell
/// under that density ([`is_full_voronoi_cell`]: a dense swarm's cells, inside their
/// range disks), and is computed over its full cell otherwise.
fn retarget_all(
    scenario: &Scenario,
    swarm: Slots<'_>,
    positions: &[(u32, Point)],
    t: f64,
    light: Point,
    round: u64,
    out: &mut Simulation,
) -> RoundRecord {
    let Slots { robots, alive, first, slot_of, grid } = swarm;
    grid.rebin(positions, SITES_PER_BIN);
    let grid = &*grid;
    let parameters = &scenario.file.parameters;
    let own_cells_are_full = parameters.communication_range_m.is_none() && !parameters.buffered_cells;
    let own_cost_may_be_h = scenario.cell_buffer().is_none()
        && !matches!(parameters.centroid_method, robot::density::CentroidMethod::Sampled { .. });
    let retarget = |r: &mut AgentCore, scratch: &mut NearestScratch| {
        let b = r.body();
        let pose = Message::Pose(PoseMsg {
            robot_id: r.id(),
            stamp: Stamp::Round(round),
            position: [b.position.x, b.position.y],
            velocity: [b.velocity.x, b.velocity.y],
            timestamp_ns: 0,
            previous: None,
        });
        let bytes = bus_schema::encoded_len(&pose) as u64;
        let p = b.position;
        let result = r.retarget_with(grid.nearest_with(p, scratch));
        let fallback = !matches!(result.target, CellTarget::Centroid(_));
        let measured = ((result.target.point() - p).norm(), scenario.tolerance_in(&result.cell), fallback, bytes);
        (result, measured)
    };
    let cost_h = |site: Site, result: &Retarget, estimate: Option<Point>, scratch: &mut NearestScratch| {
        let full = own_cells_are_full
            || own_cost_may_be_h
                && result.density_centre == estimate
                && parameters
                    .communication_range_m
                    .is_some_and(|range| is_full_voronoi_cell(&result.cell, &site, range));
        if full { result.cost } else { full_cell_cost(scenario, grid, site, estimate, scratch) }
    };
    let (mut shared, mut estimate, mut first_measured) = (None, None, None);
    if let Some(i) = first {
        let site = Site { id: robots[i].id(), position: robots[i].body().position };
        let mut scratch = NearestScratch::default();
        let (result, measured) = retarget(&mut robots[i], &mut scratch);
        shared = robots[i].shared_estimate();
        estimate = robots[i].light_estimate().map(|e| e.position);
        first_measured = Some((cost_h(site, &result, estimate, &mut scratch), measured));
    }
    let others: Vec<_> = robots
        .par_iter_mut()
        .enumerate()
        .zip(alive)
        .filter(|((i, _), a)| **a && Some(*i) != first)
        .map_init(NearestScratch::default, |scratch, ((_, r), _)| {
            if let Some(s) = &shared {
                r.adopt_estimate(s);
            }
            let site = Site { id: r.id(), position: r.body().position };
            let (result, measured) = retarget(r, scratch);
            (site.id, (cost_h(site, &result, estimate, scratch), measured))
        })
        .collect();
    // Summed in robot order, whatever the slots' order.
    let mut per_robot = vec![None; slot_of.len()];
    if let (Some(i), Some(m)) = (first, first_measured) {
        per_robot[robots[i].id() as usize] = Some(m);
    }
    for (id, m) in others {
        per_robot[id as usize] = Some(m);
    }
    let (mut cost_h, mut residual, mut fallbacks) = (0.0, ResidualMax::default(), 0_u32);
    for (cost, (r, tolerance, fallback, bytes)) in per_robot.into_iter().flatten() {
        cost_h += cost;
        residual.add(r, tolerance);
        fallbacks += u32::from(fallback);
        out.count_encoded(bytes);
    }
    RoundRecord::at(t, cost_h, residual, light, estimate, fallbacks, mean_position(positions))
}

//! Deterministic fault simulation: each seed draws a fault schedule, runs the swarm of
//! robot nodes under it in virtual time ([`World`]), and checks invariants at every step.
//! Every failure replays from its seed.
//!
//! # Faults drawn per seed
//! Links with delay, jitter, loss and duplication; every robot's clock offset and drift;
//! one slow robot; and within the fault window (the first half of the run) up to
//! [`ChaosRates::max_faults`] of: a crash (with or without a restart under the same id), a
//! freeze (SIGSTOP, then SIGCONT), a partition that heals, a hostile stranger on the bus.
//!
//! # Invariants
//! - **Safety** (every step): every robot's body is finite and inside the region.
//! - **Nothing refused is used**: every neighbour pose a robot built a cell from is a pose
//!   a genuine robot published (same robot, stamp and position): no forged, NaN or
//!   out-of-region pose ever reaches a cell.
//! - **The barrier** (sync): a robot computing round `k+1` uses, of each neighbour, its
//!   round-`k` pose, or its round-`k+1` pose counted as a substitution (a member whose
//!   frame carried no previous pose). So two live robots computing the same round use
//!   the same pose of every robot both use, up to the substitutions counted.
//! - **Liveness**: once the last fault is over, every running robot computes a round (or
//!   update) again within the peer timeout plus two periods, and the running robots end
//!   within [`ChaosRates::tolerance_m`] of a CVT of themselves under a static light
//!   (re-convergence is timed).
//!   Time moves on: a robot woken at one instant a thousand times is a livelock, and the
//!   run stops there.
//! - **Nothing lost**: for every robot, the messages delivered to it equal those its
//!   trust screen accepted, refused and ignored.

use std::collections::{BTreeMap, HashSet};

use bus_schema::message::Message;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot::geometry::Point;
use robot::node::{Node, NodeEvent};
use serde::Serialize;

use crate::scenario::Scenario;
use crate::sim::faults::{ClockModel, Fault, FaultPlan};
use crate::sim::network::LinkModel;
use crate::sim::world::{Checks, World};
use crate::sim::{Mode, SimulateError, swarm_metrics};

/// How hard the chaos is, and what the swarm must reach after it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct ChaosRates {
    /// Faults (crash, freeze, partition, stranger) per seed, at most.
    pub max_faults: u32,
    /// Largest link delay, seconds.
    pub max_delay_s: f64,
    /// Largest link jitter, seconds.
    pub max_jitter_s: f64,
    /// Largest loss probability.
    pub max_loss: f64,
    /// Largest duplication probability.
    pub max_duplicate: f64,
    /// Largest clock offset, seconds.
    pub max_clock_offset_s: f64,
    /// Largest clock drift (rate error).
    pub max_drift: f64,
    /// Largest computing time of the slow robot, seconds.
    pub max_compute_s: f64,
    /// Largest length of a freeze, partition or stranger, seconds.
    pub max_fault_s: f64,
    /// The running robots must end within this of a CVT of themselves, metres.
    pub tolerance_m: f64,
    /// Seconds the swarm gets after the last fault to re-converge (the run is made long
    /// enough for it). The calm paper swarm converges in about 6 s; after a fault that
    /// leaves it spread unevenly (a robot frozen while the others re-spread without it,
    /// then back) it has taken up to 13 s (seed 1982).
    pub reconverge_within_s: f64,
}

impl Default for ChaosRates {
    fn default() -> Self {
        Self {
            max_faults: 3,
            max_delay_s: 0.02,
            max_jitter_s: 0.02,
            max_loss: 0.05,
            max_duplicate: 0.02,
            max_clock_offset_s: 0.02,
            max_drift: 1e-4,
            max_compute_s: 0.05,
            max_fault_s: 3.0,
            tolerance_m: 0.02,
            reconverge_within_s: 15.0,
        }
    }
}

/// A broken invariant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    /// Virtual time, seconds.
    pub t_s: f64,
    /// The robot, if one.
    pub robot: Option<u32>,
    /// Which invariant.
    pub kind: &'static str,
    /// What was seen.
    pub detail: String,
}

/// One seed's run.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// The faults drawn.
    pub plan: FaultPlan,
    /// When the last fault ended, seconds.
    pub quiet_from_s: f64,
    /// The first time from which the running robots stayed within tolerance of a CVT of
    /// themselves to the end, seconds after `quiet_from_s` (null if they did not, or if
    /// the light moves and it is not checked).
    pub reconverged_after_s: Option<f64>,
    /// The largest centroid residual of the running robots at the end, metres.
    pub final_residual_m: f64,
    /// Messages the robots' screens refused, all robots.
    pub refused: u64,
    /// Sync rounds computed with a substitution, all robots.
    pub substitutions: u64,
    /// Broken invariants.
    pub violations: Vec<Violation>,
    /// Each robot at the end.
    pub robots: Vec<RobotEnd>,
}

/// One robot at the end of a chaos run.
#[derive(Debug, Clone, Serialize)]
pub struct RobotEnd {
    /// The robot.
    pub id: u32,
    /// Whether its process runs (it was not crashed for good).
    pub running: bool,
    /// Its round or sequence.
    pub stamp: u64,
    /// Where it is, metres.
    pub position: [f64; 2],
    /// Rounds or updates its current process computed.
    pub rounds: u64,
    /// Jumps to the swarm's round.
    pub jumps: u64,
    /// Members it dropped: `(id, reason, at round)`.
    pub dropped: Vec<(u32, String, u64)>,
}

/// Draws seed `seed`'s fault plan for `scenario`.
#[must_use]
pub fn draw_plan(scenario: &Scenario, rates: &ChaosRates, seed: u64) -> FaultPlan {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = scenario.robots.len();
    let upto = |rng: &mut ChaCha8Rng, max: f64| if max > 0.0 { rng.random_range(0.0..max) } else { 0.0 };
    let link = LinkModel {
        delay_s: upto(&mut rng, rates.max_delay_s),
        jitter_s: upto(&mut rng, rates.max_jitter_s),
        loss: upto(&mut rng, rates.max_loss),
        duplicate: upto(&mut rng, rates.max_duplicate),
    };
    let clocks = (0..n)
        .map(|_| ClockModel {
            offset_s: upto(&mut rng, 2.0 * rates.max_clock_offset_s) - rates.max_clock_offset_s,
            drift: upto(&mut rng, 2.0 * rates.max_drift) - rates.max_drift,
        })
        .collect();
    let mut compute_s = vec![0.0; n];
    if n > 0 {
        let slow = rng.random_range(0..n);
        compute_s[slow] = upto(&mut rng, rates.max_compute_s);
    }
    let window = (0.5, (scenario.file.duration_s * 0.5).max(1.0));
    let mut faults = Vec::new();
    let count = if rates.max_faults > 0 { rng.random_range(0..=rates.max_faults) } else { 0 };
    for _ in 0..count {
        let at_s = rng.random_range(window.0..window.1);
        let for_s = rng.random_range(0.2..rates.max_fault_s.max(0.3));
        let robot = rng.random_range(0..n.max(1)) as u32;
        faults.push(match rng.random_range(0..4) {
            0 => {
                Fault::Crash { robot, at_s, restart_after_s: rng.random::<bool>().then(|| rng.random_range(0.2..2.0)) }
            }
            1 => Fault::Freeze { robot, at_s, for_s },
            2 => {
                let side: Vec<u32> = (0..n as u32).filter(|_| rng.random::<bool>()).collect();
                Fault::Partition { side, at_s, for_s }
            }
            _ => Fault::Hostile { at_s, for_s, rate_hz: rng.random_range(20.0..200.0) },
        });
    }
    FaultPlan { link, clocks, compute_s, faults }
}

/// The invariant checks of one run.
struct Invariants<'s> {
    scenario: &'s Scenario,
    mode: Mode,
    violations: Vec<Violation>,
    /// Every pose a genuine robot published: (robot, stamp, position bits).
    genuine: HashSet<(u32, u64, [u64; 2])>,
    delivered: BTreeMap<usize, u64>,
    screened_before: BTreeMap<usize, u64>,
    last_round_at: BTreeMap<usize, f64>,
    samples: Vec<(f64, f64)>,
    substitutions: u64,
    refused: u64,
    ends: Vec<RobotEnd>,
}

fn bits(p: Point) -> [u64; 2] {
    [p.x.to_bits(), p.y.to_bits()]
}

impl Invariants<'_> {
    fn violation(&mut self, t_s: f64, robot: Option<usize>, kind: &'static str, detail: String) {
        if self.violations.len() < 100 {
            self.violations.push(Violation { t_s, robot: robot.map(|r| r as u32), kind, detail });
        }
    }

    fn counts_add_up(&mut self, t_s: f64, robot: usize, node: &Node) {
        let delivered = self.delivered.get(&robot).copied().unwrap_or(0);
        let screened = self.screened_before.get(&robot).copied().unwrap_or(0) + node.screen().screened();
        if delivered != screened {
            self.violation(
                t_s,
                Some(robot),
                "counts",
                format!("{delivered} messages delivered, {screened} screened (accepted + refused + ignored)"),
            );
        }
    }
}

impl Checks for Invariants<'_> {
    fn after_step(&mut self, t_s: f64, robot: usize, node: &Node) {
        let b = node.core().body();
        let finite = [b.position.x, b.position.y, b.velocity.x, b.velocity.y].iter().all(|v| v.is_finite());
        if !finite || !self.scenario.region.contains(b.position) {
            self.violation(t_s, Some(robot), "safety", format!("body at {:?} moving {:?}", b.position, b.velocity));
        }
    }

    fn on_event(&mut self, t_s: f64, robot: usize, event: &NodeEvent) {
        match event {
            NodeEvent::Retargeted { stamp, used, .. } => {
                self.last_round_at.insert(robot, t_s);
                for p in used {
                    if !self.genuine.contains(&(p.id, p.stamp, bits(p.position))) {
                        self.violation(
                            t_s,
                            Some(robot),
                            "refused-pose-used",
                            format!(
                                "robot {}'s pose of stamp {} at {:?} was never published",
                                p.id, p.stamp, p.position
                            ),
                        );
                    }
                    if self.mode == Mode::Sync {
                        let k = stamp.saturating_sub(1);
                        if p.stamp == k + 1 {
                            self.substitutions += 1;
                        } else if p.stamp != k {
                            self.violation(
                                t_s,
                                Some(robot),
                                "barrier",
                                format!("round {stamp} computed with robot {}'s round-{} pose", p.id, p.stamp),
                            );
                        }
                    }
                }
            }
            NodeEvent::Refused(_) => self.refused += 1,
            NodeEvent::Dropped(_) | NodeEvent::Jumped { .. } => {}
        }
    }

    fn on_livelock(&mut self, t_s: f64, robot: usize) {
        self.violation(t_s, Some(robot), "livelock", "woken at one instant again and again: time stands still".into());
    }

    fn on_publish(&mut self, _t_s: f64, robot: usize, message: &Message) {
        if let Message::Pose(p) = message
            && p.robot_id as usize == robot
        {
            self.genuine.insert((p.robot_id, p.stamp.value(), [p.position[0].to_bits(), p.position[1].to_bits()]));
            if let Some(q) = p.previous {
                let prev = p.stamp.value().saturating_sub(1);
                self.genuine.insert((p.robot_id, prev, [q.position[0].to_bits(), q.position[1].to_bits()]));
            }
        }
    }

    fn on_delivered(&mut self, robot: usize) {
        *self.delivered.entry(robot).or_default() += 1;
    }

    fn on_crash(&mut self, t_s: f64, robot: usize, node: &Node) {
        self.counts_add_up(t_s, robot, node);
        let screened = node.screen().screened();
        *self.screened_before.entry(robot).or_default() += screened;
    }

    fn sample(&mut self, t_s: f64, nodes: &[Option<&Node>]) {
        let positions: Vec<(u32, Point)> =
            nodes.iter().enumerate().filter_map(|(i, n)| n.map(|n| (i as u32, n.core().body().position))).collect();
        if positions.is_empty() {
            return;
        }
        let estimate = nodes.iter().flatten().find_map(|n| n.core().light_estimate()).map(|e| e.position);
        let (_, residual, _) = swarm_metrics(self.scenario, &positions, estimate);
        self.samples.push((t_s, residual.metres));
    }

    fn at_end(&mut self, t_s: f64, nodes: &[Option<&Node>]) {
        for (i, n) in nodes.iter().enumerate() {
            let Some(n) = n else {
                self.ends.push(RobotEnd {
                    id: i as u32,
                    running: false,
                    stamp: 0,
                    position: [f64::NAN; 2],
                    rounds: 0,
                    jumps: 0,
                    dropped: Vec::new(),
                });
                continue;
            };
            self.counts_add_up(t_s, i, n);
            let r = n.report();
            self.ends.push(RobotEnd {
                id: i as u32,
                running: true,
                stamp: r.last_stamp,
                position: r.final_position,
                rounds: r.rounds,
                jumps: r.jumps,
                dropped: r.dropped.iter().map(|d| (d.id, format!("{:?}", d.reason), d.at_round)).collect(),
            });
        }
    }
}

/// Runs one seed of chaos on `scenario` in `mode`.
///
/// # Errors
/// [`SimulateError`] if a robot's parameters are refused.
pub fn run_seed(scenario: &Scenario, mode: Mode, rates: &ChaosRates, seed: u64) -> Result<SeedRun, SimulateError> {
    let plan = draw_plan(scenario, rates, seed);
    run_plan(scenario, mode, rates, seed, plan)
}

/// Runs `scenario` in `mode` under `plan` and checks the invariants.
///
/// Re-convergence is checked under a static light only: under a moving light no swarm
/// sits on a CVT (its residual is its tracking lag, which `run` measures), and the other
/// invariants are checked as always.
///
/// # Errors
/// [`SimulateError`] if a robot's parameters are refused.
pub fn run_plan(
    scenario: &Scenario,
    mode: Mode,
    rates: &ChaosRates,
    seed: u64,
    plan: FaultPlan,
) -> Result<SeedRun, SimulateError> {
    let static_light = scenario.file.light.motion == crate::light::LightMotion::Static;
    let quiet_from_s = plan.quiet_from_s().max(scenario.settled_from_s()).min(scenario.file.duration_s);
    // Long enough for the swarm to re-converge after the last fault.
    let mut file = scenario.file.clone();
    file.duration_s = file.duration_s.max(quiet_from_s + rates.reconverge_within_s);
    file.seed = seed;
    let scenario = Scenario::from_file(file).map_err(|e| SimulateError::Robot { id: 0, reason: e.to_string() })?;
    let mut checks = Invariants {
        scenario: &scenario,
        mode,
        violations: Vec::new(),
        genuine: HashSet::new(),
        delivered: BTreeMap::new(),
        screened_before: BTreeMap::new(),
        last_round_at: BTreeMap::new(),
        samples: Vec::new(),
        substitutions: 0,
        refused: 0,
        ends: Vec::new(),
    };
    let end_s = scenario.file.duration_s;
    World::new(&scenario, mode, plan.clone())?.record_cells(false).with_checks(&mut checks).run();
    // Liveness: after the last fault, every robot still running computes again soon.
    let period = scenario.file.parameters.retarget_period_s;
    let bound = quiet_from_s + scenario.peer_timeout_s() + 2.0 * period;
    if bound < end_s - period {
        let running: Vec<usize> = (0..scenario.robots.len())
            .filter(|&i| robot_runs_at_end(&plan, i) && scenario.lifetimes[i].alive_at(end_s))
            .collect();
        for i in running {
            let last = checks.last_round_at.get(&i).copied().unwrap_or(f64::NEG_INFINITY);
            if last < bound.min(end_s - 2.0 * period) {
                checks.violation(
                    end_s,
                    Some(i),
                    "liveness",
                    format!("last round at {last:.2} s, faults over at {quiet_from_s:.2} s"),
                );
            }
        }
    }
    let final_residual_m = checks.samples.last().map_or(f64::NAN, |s| s.1);
    let mut since = None;
    for &(t, r) in checks.samples.iter().filter(|(t, _)| *t >= quiet_from_s) {
        if r < rates.tolerance_m {
            since.get_or_insert(t);
        } else {
            since = None;
        }
    }
    let reconverged_after_s = since.filter(|_| static_light).map(|t| t - quiet_from_s);
    if reconverged_after_s.is_none() && static_light {
        checks.violation(
            end_s,
            None,
            "reconvergence",
            format!("residual {final_residual_m:.4} m at the end, {} s after the last fault", end_s - quiet_from_s),
        );
    }
    Ok(SeedRun {
        seed,
        plan,
        quiet_from_s,
        reconverged_after_s,
        final_residual_m,
        refused: checks.refused,
        substitutions: checks.substitutions,
        violations: checks.violations,
        robots: checks.ends,
    })
}

/// Whether robot `i` runs at the end of a run under `plan`: not crashed for good (the
/// scenario's own deaths aside).
fn robot_runs_at_end(plan: &FaultPlan, i: usize) -> bool {
    !plan.faults.iter().any(|f| matches!(f, Fault::Crash { robot, restart_after_s: None, .. } if *robot as usize == i))
}

/// The chaos report: every seed's run.
#[derive(Debug, Clone, Serialize)]
pub struct ChaosReport {
    /// The scenario's name.
    pub scenario: String,
    /// The mode.
    pub mode: Mode,
    /// The rates the plans were drawn with.
    pub rates: ChaosRates,
    /// Seeds run.
    pub seeds: u64,
    /// Seeds with a violation.
    pub failing: Vec<u64>,
    /// Wall time, seconds.
    pub wall_s: f64,
    /// Seeds per second of wall time.
    pub seeds_per_s: f64,
    /// Each seed.
    pub runs: Vec<SeedRun>,
}

/// Runs `seeds` seeds from `first` on two threads.
///
/// # Errors
/// [`SimulateError`] if a robot's parameters are refused.
pub fn run(
    scenario: &Scenario,
    mode: Mode,
    rates: &ChaosRates,
    first: u64,
    seeds: u64,
    progress: impl Fn() + Sync,
) -> Result<Vec<SeedRun>, SimulateError> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, 8) as u64;
    let results: Vec<Result<Vec<SeedRun>, SimulateError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let progress = &progress;
                s.spawn(move || {
                    let mut out = Vec::new();
                    let mut k = t;
                    while k < seeds {
                        out.push(run_seed(scenario, mode, rates, first + k)?);
                        progress();
                        k += threads;
                    }
                    Ok(out)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
    });
    let mut runs = Vec::with_capacity(seeds as usize);
    for r in results {
        runs.extend(r?);
    }
    runs.sort_by_key(|r| r.seed);
    Ok(runs)
}

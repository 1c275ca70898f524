//! Neighbour-only traffic and the local barrier, in-process: the robot nodes (which hear
//! only the robots within their listen radius and wait only for them) end where the
//! lockstep engine ends (every robot computes round k+1 from every robot's round-k
//! pose: a global barrier).

use harness::scenario::Scenario;
use harness::sim::faults::FaultPlan;
use harness::sim::world::World;
use harness::sim::{Engine, Mode, simulate_with_progress};

#[test]
fn a_spread_swarm_with_a_local_barrier_ends_where_the_global_barrier_ends() {
    let scenario = Scenario::load("spread-out").unwrap();
    let global = simulate_with_progress(&scenario, Mode::Sync, Engine::Lockstep, |_, _| {}).unwrap();
    let run = World::new(&scenario, Mode::Sync, FaultPlan::none(scenario.link_model())).unwrap().run();
    let n = scenario.robots.len();
    for (i, (a, b)) in run.simulation.final_positions.iter().zip(&global.final_positions).enumerate() {
        assert!((a - b).norm() <= 1e-12, "robot {i}: local {a:?}, global {b:?}");
    }
    // They moved: the comparison is not of two start grids.
    let moved = scenario.robots.iter().zip(&global.final_positions).filter(|(s, f)| (*s - *f).norm() > 0.01).count();
    assert!(moved > n / 2, "only {moved} of {n} robots moved");
    let reports: Vec<_> = run.reports.iter().map(|r| r.as_ref().expect("every robot reports")).collect();
    for r in &reports {
        assert_eq!(r.late_neighbours, 0, "robot {}: a neighbour came into range unheard", r.id);
        assert_eq!(r.rounds, 30, "robot {}", r.id);
        assert!(r.dropped.is_empty(), "robot {}: {:?}", r.id, r.dropped);
    }
    // Some pairs never heard each other: the ends hear a handful, not the swarm.
    let most = reports.iter().filter_map(|r| r.neighbours_heard).max().expect("a range: neighbourhoods");
    assert!(most < (n as u64 - 1) / 2, "a robot heard {most} of {}", n - 1);
}

#[test]
fn a_swarm_without_a_range_hears_everyone() {
    let scenario = Scenario::load("paper").unwrap();
    let run = World::new(&scenario, Mode::Sync, FaultPlan::none(scenario.link_model())).unwrap().run();
    assert!(run.reports.iter().flatten().all(|r| r.neighbours_heard.is_none() && r.late_neighbours == 0));
}

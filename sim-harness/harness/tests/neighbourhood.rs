//! Neighbour-only traffic and the local barrier, in-process: the robot nodes (which hear
//! only the robots within their listen radius and wait only for them) end where the
//! lockstep engine ends (every robot computes round k+1 from every robot's round-k
//! pose: a global barrier).

use harness::scenario::Scenario;
use harness::sim::faults::{Fault, FaultPlan};
use harness::sim::world::World;
use harness::sim::{Engine, Mode, simulate_with_progress};
use robot::node::barrier::DropReason;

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

/// With a local barrier the robots start as their neighbourhoods fill: here robot 0 is
/// cut off for the first 4 s, so its neighbours wait for it (their start quorum counts
/// it) at round 0, theirs compute round 1 and wait for them, and the robots beyond
/// compute round 2 and wait for those. A member one round behind that heartbeats is
/// waiting on members of its own, not stuck: before the barrier said so, the robots
/// two hops out dropped their waiting neighbours as stalled after the peer timeout (so
/// did 200 agents over iceoryx2, whose processes take seconds to come up).
#[test]
fn robots_waiting_on_a_late_starter_wait_and_are_not_dropped() {
    let scenario = Scenario::load("spread-out").unwrap();
    let mut plan = FaultPlan::none(scenario.link_model());
    // Cut off from the start: nobody hears it before 4 s, and it hears nobody.
    plan.faults.push(Fault::Partition { side: vec![0], at_s: 0.0, for_s: 4.0 });
    let run = World::new(&scenario, Mode::Sync, plan).unwrap().run();
    for r in run.reports.iter().flatten() {
        assert!(r.dropped.is_empty(), "robot {} dropped {:?}", r.id, r.dropped);
        assert_eq!(r.rounds, 30, "robot {}", r.id);
    }
    // Late, but every round computed from every neighbour's pose: the global barrier's end.
    let global = simulate_with_progress(&scenario, Mode::Sync, Engine::Lockstep, |_, _| {}).unwrap();
    for (i, (a, b)) in run.simulation.final_positions.iter().zip(&global.final_positions).enumerate() {
        assert!((a - b).norm() <= 1e-12, "robot {i}: local {a:?}, global {b:?}");
    }
}

/// A dead robot is dropped as silent by its neighbours, who meanwhile wait for it and are
/// waited for by theirs: nobody else is dropped.
#[test]
fn a_dead_robot_is_dropped_as_silent_and_nobody_else_is_dropped() {
    let scenario = Scenario::load("spread-out").unwrap();
    let mut plan = FaultPlan::none(scenario.link_model());
    plan.faults.push(Fault::Crash { robot: 0, at_s: 2.5, restart_after_s: None });
    let run = World::new(&scenario, Mode::Sync, plan).unwrap().run();
    for r in run.reports.iter().skip(1) {
        let r = r.as_ref().expect("every live robot reports");
        for d in &r.dropped {
            assert_eq!((d.id, d.reason), (0, DropReason::Silent), "robot {} dropped {d:?}", r.id);
        }
        assert_eq!(r.rounds, 30, "robot {}", r.id);
    }
    let dropped_it = run.reports.iter().flatten().filter(|r| r.dropped.iter().any(|d| d.id == 0)).count();
    assert!(dropped_it > 0, "nobody dropped robot 0: the crash was not mid-run");
}

//! The fault simulation: seeds that found defects stay fixed, a sweep of seeds holds
//! every invariant in both modes, and the invariants do catch a swarm that breaks them.

use harness::chaos::{self, ChaosRates};
use harness::scenario::Scenario;
use harness::sim::Mode;
use harness::sim::faults::{Fault, FaultPlan};
use harness::sim::network::LinkModel;

fn paper() -> Scenario {
    Scenario::load("paper").expect("the paper scenario loads")
}

fn kinds(run: &chaos::SeedRun) -> Vec<&'static str> {
    run.violations.iter().map(|v| v.kind).collect()
}

/// Seeds of `sim-harness chaos paper` that once failed, with what they found.
#[test]
fn the_seeds_that_found_defects_hold_every_invariant() {
    let scenario = paper();
    let rates = ChaosRates::default();
    for (mode, seed, max_faults, found) in [
        // A restarted robot heard a stranger's forged frames on two robots' topics from
        // the bus's history first, bound those ids to the stranger and refused the
        // genuine robots: it never re-joined (the network admitted a second publisher
        // on a robot's topic, which neither transport does).
        (Mode::Sync, 94, 3, "restart after a stranger"),
        (Mode::Sync, 126, 3, "restart after a stranger"),
        // A robot computed round 14 with a neighbour's round-17 pose: a pose two rounds
        // ahead stood in for the current round.
        (Mode::Sync, 199, 3, "a pose two rounds ahead"),
        // A node asked to be woken at its duration limit `start + d` but tested
        // `now - start >= d`, false there by a rounding error: it was woken at one
        // instant forever (the run hung; the world now calls that a livelock).
        (Mode::Async, 5, 3, "woken at one instant forever"),
        (Mode::Async, 327, 3, "woken at one instant forever"),
        // Robot 0 was frozen and robot 2 cut off; they dropped each other and ran on
        // alone, eight rounds apart. Robot 0 refused robot 2's poses as beyond reach (its
        // round ceiling counted from its own round, not from when it was last in step),
        // and both ended at the light, on top of each other.
        (Mode::Sync, 5168, 8, "a frozen robot never rejoins"),
        (Mode::Sync, 5289, 8, "a frozen robot never rejoins"),
        // Two crashes of robot 2 overlapped: the second restart replaced a running node
        // without killing it, and the counts of what it was handed were lost.
        (Mode::Sync, 792, 3, "overlapping crashes"),
        (Mode::Async, 852, 3, "overlapping crashes"),
    ] {
        let rates = ChaosRates { max_faults, ..rates };
        let run = chaos::run_seed(&scenario, mode, &rates, seed).expect("the robots' parameters are valid");
        assert!(run.violations.is_empty(), "{mode:?} seed {seed} ({found}): {:?}", run.violations);
    }
}

#[test]
fn forty_seeds_of_sync_and_of_async_chaos_hold_every_invariant() {
    let scenario = paper();
    let rates = ChaosRates::default();
    for mode in [Mode::Sync, Mode::Async] {
        let runs = chaos::run(&scenario, mode, &rates, 1_000, 40, || {}).expect("the robots' parameters are valid");
        assert_eq!(runs.len(), 40);
        let failing: Vec<_> =
            runs.iter().filter(|r| !r.violations.is_empty()).map(|r| (r.seed, &r.violations[0])).collect();
        assert!(failing.is_empty(), "{mode:?}: {failing:?}");
        // The sweep did meet faults: strangers refused, robots re-converging after them.
        assert!(runs.iter().map(|r| r.refused).sum::<u64>() > 0, "{mode:?}: no stranger's frame was refused");
        assert!(runs.iter().all(|r| r.reconverged_after_s.is_some()));
    }
}

/// The invariants are not vacuous: a robot frozen to the end breaks liveness, and a
/// tolerance no swarm can meet breaks re-convergence.
#[test]
fn the_invariants_catch_a_robot_that_never_wakes_and_a_swarm_that_never_settles() {
    let scenario = paper();
    let rates = ChaosRates::default();
    let calm = FaultPlan::none(LinkModel::default());
    let frozen = FaultPlan { faults: vec![Fault::Freeze { robot: 2, at_s: 1.0, for_s: 1.0e6 }], ..calm.clone() };
    let run = chaos::run_plan(&scenario, Mode::Sync, &rates, 7, frozen).expect("valid");
    assert!(
        run.violations.iter().any(|v| v.kind == "liveness" && v.robot == Some(2)),
        "a robot frozen to the end went unnoticed: {:?}",
        kinds(&run)
    );
    let strict = ChaosRates { tolerance_m: 0.0, ..rates };
    let run = chaos::run_plan(&scenario, Mode::Async, &strict, 7, calm).expect("valid");
    assert!(kinds(&run).contains(&"reconvergence"), "{:?}", kinds(&run));
}

//! The lockstep engine (all robots at once, on every core) is the robot nodes' sync run
//! without the bus: on a swarm where every robot hears every other, both end in the same
//! place and their round records agree, to rounding (the engines hand a cell its
//! neighbours in different orders, so clipping rounds differently in the last bits).

use harness::scenario::Scenario;
use harness::sim::{Engine, Mode, simulate_with_progress};

fn both(name: &str) -> (harness::sim::Simulation, harness::sim::Simulation) {
    let scenario = Scenario::load(name).unwrap();
    let nodes = simulate_with_progress(&scenario, Mode::Sync, Engine::Nodes, |_, _| {}).unwrap();
    let lockstep = simulate_with_progress(&scenario, Mode::Sync, Engine::Lockstep, |_, _| {}).unwrap();
    (nodes, lockstep)
}

#[test]
fn lockstep_ends_where_the_nodes_end_on_the_paper_scenario_and_a_32_robot_swarm() {
    for name in ["paper", "swarm32"] {
        let (nodes, lockstep) = both(name);
        for (a, b) in nodes.final_positions.iter().zip(&lockstep.final_positions) {
            assert!((a - b).norm() <= 1e-12, "{name}: nodes {a:?}, lockstep {b:?}");
        }
        assert_eq!(nodes.rounds.len(), lockstep.rounds.len(), "{name}");
        for (a, b) in nodes.rounds.iter().zip(&lockstep.rounds) {
            assert_eq!(a.t_s, b.t_s, "{name}");
            assert!((a.max_centroid_residual - b.max_centroid_residual).abs() <= 1e-12, "{name}: {a:?} {b:?}");
            assert!((a.cost_h - b.cost_h).abs() <= 1e-9 * a.cost_h.abs(), "{name}: {a:?} {b:?}");
        }
        assert_eq!(nodes.converged_at_s, lockstep.converged_at_s, "{name}");
        let (a, b) = (nodes.light_estimate_final.unwrap(), lockstep.light_estimate_final.unwrap());
        assert_eq!(a, b, "{name}: the same readings, the same estimate");
    }
}

/// The lockstep engine runs on every core; whatever it sums over robots it gathers in
/// robot order, so one core and several give the same run to the bit.
#[test]
fn lockstep_gives_the_same_run_on_one_core_and_on_several() {
    let overrides = ["robots.random=600", "duration-s=1.0"].map(str::to_owned);
    let scenario = Scenario::from_file(Scenario::load_file_with("swarm-100k", &overrides).unwrap()).unwrap();
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| simulate_with_progress(&scenario, Mode::Sync, Engine::Lockstep, |_, _| {}).unwrap())
    };
    let (one, several) = (on(1), on(4));
    assert_eq!(one.final_positions, several.final_positions);
    assert_eq!(one.rounds, several.rounds);
    assert_eq!(one.steps, several.steps);
    assert_eq!((one.min_pair_distance, one.bytes_sent), (several.min_pair_distance, several.bytes_sent));
    assert!(one.rounds.iter().any(|r| r.cost_h > 0.0), "the run did something");
}

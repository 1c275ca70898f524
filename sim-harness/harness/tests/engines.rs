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

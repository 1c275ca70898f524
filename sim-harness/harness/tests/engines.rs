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

/// The lockstep engine runs on every core; whatever it sums over robots it gathers in a
/// fixed order, so one core and several give the same run to the bit.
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

/// The lockstep engine keeps its robots in the order of their starts' bins, not by id
/// (robot 4 of `robot-dies`, in the middle, is kept third): a robot's death or joining
/// still happens to that robot, and the records are by id.
#[test]
fn lockstep_events_happen_to_their_robots() {
    let run = |name: &str, duration: &str| {
        let overrides = [format!("duration-s={duration}")];
        let scenario = Scenario::from_file(Scenario::load_file_with(name, &overrides).unwrap()).unwrap();
        simulate_with_progress(&scenario, Mode::Sync, Engine::Lockstep, |_, _| {}).unwrap()
    };
    let rows = |sim: &harness::sim::Simulation, id: u32| sim.steps.iter().filter(|s| s.robot == id).count();
    // Robot 4 dies at 4 s: it stands still from then on while the others re-converge.
    let (short, long) = (run("robot-dies", "6.0"), run("robot-dies", "12.0"));
    assert_eq!(short.final_positions[4], long.final_positions[4], "robot 4 stands where it died");
    assert!(rows(&short, 4) == rows(&long, 4) && rows(&long, 4) > 0, "and is traced only while it runs");
    for id in 0..4 {
        let moved = (short.final_positions[id] - long.final_positions[id]).norm();
        assert!(moved > 1e-4, "robot {id} moves on after the death ({moved} m)");
    }
    // Robot 4 joins at 4 s at (0.9, 0.9).
    let joins = run("robot-joins", "6.0");
    let joiner: Vec<_> = joins.steps.iter().filter(|s| s.robot == 4).collect();
    assert!(joiner[0].t_s >= 4.0 - 1e-9, "the joiner is not traced before it joins: {:?}", joiner[0]);
    assert_eq!((joiner[0].x, joiner[0].y), (0.9, 0.9), "the joiner starts where it joins");
    assert_eq!(joins.final_positions.len(), 5);
}

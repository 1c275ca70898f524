//! Robots that die or join, robots of a size (contacts and buffered cells), and the
//! random-walk light: the presets that show them, in-process.

use harness::scenario::Scenario;
use harness::sim::{Mode, Simulation, simulate};
use robot::geometry::Point;

fn last_seen_s(sim: &Simulation, robot: u32) -> Option<f64> {
    sim.steps.iter().filter(|s| s.robot == robot).map(|s| s.t_s).reduce(f64::max)
}

fn first_seen_s(sim: &Simulation, robot: u32) -> Option<f64> {
    sim.steps.iter().filter(|s| s.robot == robot).map(|s| s.t_s).reduce(f64::min)
}

/// The largest distance from a running robot to the centroid of its Voronoi cell among
/// the running robots at the end, under the true light's density.
fn final_residual(scenario: &Scenario, sim: &Simulation, running: &[u32]) -> f64 {
    let sites: Vec<robot::geometry::Site> =
        running.iter().map(|&id| robot::geometry::Site { id, position: sim.final_positions[id as usize] }).collect();
    let density = robot::density::Gaussian::new(sim.light_true_final, scenario.file.parameters.coverage_sigma);
    robot::density::max_centroid_residual(&sites, &scenario.region, &density)
}

#[test]
fn when_a_robot_dies_the_survivors_reconverge_to_a_cvt_of_four() {
    let scenario = Scenario::load("robot-dies").unwrap();
    for mode in [Mode::Sync, Mode::Async] {
        let sim = simulate(&scenario, mode).unwrap();
        // Robot 4 is last seen just before 4 s and stands still where it stopped.
        let last = last_seen_s(&sim, 4).unwrap();
        assert!((3.9..4.0).contains(&last), "{mode:?}: robot 4 last seen at {last}");
        let converged = sim.converged_at_s.expect("the survivors converge");
        assert!(converged >= 4.0, "{mode:?}: convergence counted from the death, got {converged}");
        let residual = final_residual(&scenario, &sim, &[0, 1, 2, 3]);
        assert!(residual < 0.01, "{mode:?}: the four are {residual} m from a CVT of four");
    }
}

#[test]
fn a_joining_robot_enters_at_its_time_and_the_five_converge() {
    let scenario = Scenario::load("robot-joins").unwrap();
    assert_eq!(scenario.robots.len(), 5);
    for mode in [Mode::Sync, Mode::Async] {
        let sim = simulate(&scenario, mode).unwrap();
        assert_eq!(first_seen_s(&sim, 4), Some(4.0), "{mode:?}");
        assert!(sim.converged_at_s.is_some_and(|t| t >= 4.0), "{mode:?}: {:?}", sim.converged_at_s);
        let residual = final_residual(&scenario, &sim, &[0, 1, 2, 3, 4]);
        assert!(residual < 0.02, "{mode:?}: the five are {residual} m from a CVT of five");
        // It moved in from its corner toward the light.
        assert!((sim.final_positions[4] - Point::new(0.9, 0.9)).norm() > 0.3, "{mode:?}");
    }
}

#[test]
fn buffered_cells_keep_a_crowded_async_swarm_free_of_contacts() {
    let run = |buffered: bool, seed: u64| {
        let overrides = [format!("buffered-cells={buffered}"), format!("seed={seed}")];
        let scenario = Scenario::from_file(Scenario::load_file_with("crowded", &overrides).unwrap()).unwrap();
        simulate(&scenario, Mode::Async).unwrap()
    };
    let (mut plain, mut buffered) = (0, 0);
    for seed in 0..3 {
        let p = run(false, seed);
        let b = run(true, seed);
        plain += p.contacts.unwrap();
        buffered += b.contacts.unwrap();
        // Radius 3 cm: apart means more than 6 cm between centres.
        assert!(b.min_pair_distance > 0.06, "seed {seed}: buffered min pair {}", b.min_pair_distance);
    }
    assert!(plain > 0, "the plain cells should let robots touch in this preset");
    assert_eq!(buffered, 0);
}

#[test]
fn point_robots_count_no_contacts_and_radius_robots_do() {
    let paper = Scenario::load("paper").unwrap();
    assert_eq!(simulate(&paper, Mode::Sync).unwrap().contacts, None);
    // The paper's square ends about 0.1 m wide: robots of radius 0.06 touch there.
    let big = Scenario::from_file(Scenario::load_file_with("paper", &["robot-radius-m=0.06".into()]).unwrap()).unwrap();
    assert!(simulate(&big, Mode::Sync).unwrap().contacts.unwrap() > 0);
}

#[test]
fn the_swarm_follows_a_random_walk_and_feed_forward_halves_the_error() {
    // 30 s of the preset's 60 (the global estimator runs every round: slow in debug).
    let load = |extra: &[&str]| {
        let mut set = vec!["duration-s=30.0".to_string()];
        set.extend(extra.iter().map(|s| s.to_string()));
        Scenario::from_file(Scenario::load_file_with("random-walk", &set).unwrap()).unwrap()
    };
    let lloyd = load(&[]);
    let ff = load(&["tracking={ kind = \"feed-forward\" }"]);
    let a = simulate(&lloyd, Mode::Sync).unwrap();
    let b = simulate(&ff, Mode::Sync).unwrap();
    // The light went somewhere, and stayed in the region.
    let moved = (a.light_true_final - lloyd.light.position).norm();
    assert!(moved > 0.05, "moved {moved}");
    assert!(a.rounds.iter().all(|r| lloyd.region.contains(Point::new(r.light_x, r.light_y))));
    assert!(
        b.mean_tracking_error < 0.5 * a.mean_tracking_error,
        "feed-forward {} vs Lloyd {}",
        b.mean_tracking_error,
        a.mean_tracking_error
    );
}

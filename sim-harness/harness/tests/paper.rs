//! The paper's Section V scenario, reproduced in-process.

use harness::scenario::Scenario;
use harness::sim::{Mode, simulate};

#[test]
fn paper_scenario_finds_the_corner_light_and_converges_in_formation() {
    let scenario = Scenario::load("paper").unwrap();
    let sim = simulate(&scenario, Mode::Sync).unwrap();

    // The light estimate lands within 1e-3 of the true light at (0, 0).
    let est = sim.light_estimate_final.expect("an estimate");
    assert!(est.coords.norm() < 1e-3, "estimate {est:?}");

    // Every robot reaches its centroid within the tolerance before the end.
    let t = sim.converged_at_s.expect("converged");
    assert!(t < scenario.file.duration_s, "converged at {t}");

    // H never increases under the sync run with a static light.
    for w in sim.rounds.windows(2) {
        assert!(
            w[1].cost_h <= w[0].cost_h * (1.0 + 1e-9),
            "H rose at t = {}: {} -> {}",
            w[1].t_s,
            w[0].cost_h,
            w[1].cost_h
        );
    }

    // They gather at the corner keeping their square: robot 0 (start 0.25, 0.25) nearest
    // the corner on the diagonal, 1 and 2 mirror images across it, 3 on the diagonal.
    let p = &sim.final_positions;
    assert!(p.iter().all(|q| q.coords.norm() < 0.2), "{p:?}");
    assert!((p[0].x - p[0].y).abs() < 1e-9 && (p[3].x - p[3].y).abs() < 1e-9);
    assert!((p[1].x - p[2].y).abs() < 1e-9 && (p[1].y - p[2].x).abs() < 1e-9);
    let side_a = (p[1] - p[0]).norm();
    let side_b = (p[3] - p[1]).norm();
    assert!((side_a - side_b).abs() < 1e-9, "square sides {side_a} and {side_b}");
    assert!(sim.min_pair_distance > 0.05, "no two robots come close: {}", sim.min_pair_distance);
}

#[test]
fn the_simulation_is_deterministic_for_a_seed() {
    let text = harness::scenario::PRESETS[0]
        .1
        .replace("[sensors]\ngrid = [3, 3]", "[sensors]\ngrid = [3, 3]\nnoise-std = 0.05");
    let scenario = Scenario::from_str(&text).unwrap();
    let a = simulate(&scenario, Mode::Sync).unwrap();
    let b = simulate(&scenario, Mode::Sync).unwrap();
    assert_eq!(a.final_positions, b.final_positions);
    assert_eq!(a.steps, b.steps);
}

#[test]
fn async_paper_run_lands_near_the_sync_one_and_reports_its_band() {
    let scenario = Scenario::load("paper").unwrap();
    let sync = simulate(&scenario, Mode::Sync).unwrap();
    let asynchronous = simulate(&scenario, Mode::Async).unwrap();
    for (a, s) in asynchronous.final_positions.iter().zip(&sync.final_positions) {
        assert!((a - s).norm() < 0.02, "async {a:?} vs sync {s:?}");
    }
    // Phases are spread over one period, so the robots never retarget together; the
    // residual still falls below the tolerance at some retarget.
    assert!(asynchronous.converged_at_s.is_some());
}

#[test]
fn a_lossy_delayed_network_slows_but_does_not_stop_async_convergence() {
    let text = format!(
        "{}\n[async]\njitter-s = 0.05\n[network]\ndelay-s = 0.1\ndelay-jitter-s = 0.1\nloss = 0.3\n",
        harness::scenario::PRESETS[0].1.replace("duration-s = 10.0", "duration-s = 20.0")
    );
    let scenario = Scenario::from_str(&text).unwrap();
    let sim = simulate(&scenario, Mode::Async).unwrap();
    // Stale, partial neighbour data: the swarm still gathers at the corner, apart.
    assert!(sim.final_positions.iter().all(|p| p.coords.norm() < 0.2), "{:?}", sim.final_positions);
    assert!(sim.min_pair_distance > 0.01, "min pair distance {}", sim.min_pair_distance);
    let last = sim.rounds.last().unwrap();
    assert!(last.max_centroid_residual < 0.05, "residual {}", last.max_centroid_residual);
}

/// Issue 5's target: the velocity filter with feed-forward of the density's motion
/// lowers the mean tracking error on the circle preset by at least 30 % (measured:
/// 0.193 m to 0.049 m in sync, 0.202 m to 0.056 m in async), and for a static light it
/// still converges to the paper's formation.
#[test]
fn feed_forward_tracking_cuts_the_circle_tracking_error_by_more_than_30_percent() {
    let lloyd = Scenario::load("circle").unwrap();
    let fed = Scenario::load("circle-feed-forward").unwrap();
    assert_eq!(format!("{:?}", lloyd.file.light), format!("{:?}", fed.file.light), "the same moving light");
    for mode in [Mode::Sync, Mode::Async] {
        let a = simulate(&lloyd, mode).unwrap().mean_tracking_error;
        let b = simulate(&fed, mode).unwrap().mean_tracking_error;
        assert!(b < 0.7 * a, "{mode:?}: feed-forward {b} m against Lloyd {a} m");
    }
    let paper = harness::scenario::PRESETS.iter().find(|(n, _)| *n == "paper").unwrap().1;
    let text = paper.replacen("[gains]", "tracking = { kind = \"feed-forward\" }\n\n[gains]", 1);
    let fed_paper = simulate(&Scenario::from_str(&text).unwrap(), Mode::Sync).unwrap();
    let plain = simulate(&Scenario::load("paper").unwrap(), Mode::Sync).unwrap();
    assert!(fed_paper.converged_at_s.is_some(), "a static light still gives a CVT");
    for (a, b) in fed_paper.final_positions.iter().zip(&plain.final_positions) {
        assert!((a - b).norm() < 0.01, "feed-forward {a:?} against Lloyd {b:?}");
    }
}

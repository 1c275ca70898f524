//! Tests of the records' reconstruction.
use super::*;
use crate::process::observer::ObservedReading;
use crate::process::reconstruct::ReportedRound;
use crate::sim::instant_ns;

fn pose(robot: u32, stamp: u64, x: f64, y: f64, received_s: f64) -> ObservedPose {
    ObservedPose { robot, stamp, position: [x, y], velocity: [0.0, 0.0], received_s, carried: false }
}

#[test]
fn reconstructing_the_in_process_poses_gives_the_in_process_records() {
    let scenario = Scenario::load("paper").unwrap();
    let sim = crate::sim::simulate(&scenario, Mode::Sync).unwrap();
    let mut obs = Observations::new(&scenario, Mode::Sync);
    // The light's readings (noise-free), heard first.
    for (k, q) in scenario.sensors.iter().enumerate() {
        obs.readings.push(ObservedReading {
            sensor: k as u32,
            position: [q.x, q.y],
            intensity: scenario.light.intensity_at(*q),
            sequence: 0,
            received_s: 0.0,
        });
    }
    for s in sim.steps.iter().filter(|s| (s.t_s / 0.2 - (s.t_s / 0.2).round()).abs() < 1e-9) {
        let k = (s.t_s / 0.2).round() as u64;
        obs.poses.push(ObservedPose {
            robot: s.robot,
            stamp: k,
            position: [s.x, s.y],
            velocity: [s.vx, s.vy],
            received_s: 1.0 + k as f64,
            carried: false,
        });
    }
    // Heard after the first rounds (a late subscription): still the estimate in use.
    for r in &mut obs.readings {
        r.received_s = 3.5;
    }
    let r = reconstruct(&scenario, Mode::Sync, &obs).unwrap();
    assert_eq!(r.rounds.len(), sim.rounds.len());
    for (a, b) in r.rounds.iter().zip(&sim.rounds) {
        assert!((a.cost_h - b.cost_h).abs() <= 1e-12 * b.cost_h.abs().max(1e-300), "{a:?} {b:?}");
        assert!((a.max_centroid_residual - b.max_centroid_residual).abs() < 1e-12);
    }
    assert_eq!(r.converged_at_s, sim.converged_at_s);
    assert_eq!(r.final_positions, sim.final_positions);
    assert_eq!(r.steps.len(), 51 * 4);
    assert!(r.steps.iter().filter(|s| s.t_s < 9.9).all(|s| s.target_x.is_finite()));
    // The cells rebuilt from the poses are the cells the robots used.
    assert_eq!(r.cells.len(), sim.cells.len());
    for (a, b) in r.cells.iter().zip(&sim.cells) {
        assert_eq!((a.robot, instant_ns(a.t_s)), (b.robot, instant_ns(b.t_s)));
        assert_eq!(a.cell.len(), b.cell.len(), "{a:?} {b:?}");
        for (p, q) in a.cell.iter().zip(&b.cell).chain([(&a.target, &b.target)]) {
            assert!((p - q).norm() < 1e-12, "{a:?} {b:?}");
        }
    }
    // Each reading is recorded at the first retarget that used it.
    assert_eq!(r.readings.len(), scenario.sensors.len());
    assert!(r.readings.iter().all(|x| x.t_s == 0.0));
    assert_eq!(r.readings[4].intensity, scenario.light.intensity_at(scenario.sensors[4]));
}

#[test]
fn incomplete_rounds_are_not_snapshots_and_latency_spans_two_rounds() {
    let scenario = Scenario::load("paper").unwrap();
    let obs = Observations::of(
        &scenario,
        Mode::Sync,
        vec![
            pose(0, 0, 0.25, 0.25, 0.0),
            pose(1, 0, 0.75, 0.25, 0.1),
            pose(2, 0, 0.25, 0.75, 0.1),
            pose(3, 0, 0.75, 0.75, 0.2),
            pose(0, 1, 0.24, 0.24, 0.3),
            pose(1, 1, 0.74, 0.24, 0.5),
            pose(2, 1, 0.24, 0.74, 0.4),
            pose(3, 1, 0.74, 0.74, 0.6),
            pose(0, 2, 0.23, 0.23, 0.7),
        ],
    );
    let r = reconstruct(&scenario, Mode::Sync, &obs).unwrap();
    assert_eq!(r.rounds.len(), 1, "round 1 is the final state, round 2 is incomplete");
    assert_eq!(r.final_positions[3], Point::new(0.74, 0.74));
    // Rounds 0 and 1 (the start-up) are not measured, and round 2 is incomplete.
    assert!(sync_round_latencies(|_| 4, &obs.poses).is_empty());
    let mut more = obs.poses.clone();
    more.extend((1..4).map(|r| pose(r, 2, 0.2, 0.2, 0.9)));
    assert!(sync_round_latencies(|_| 4, &more).is_empty(), "round 1 to 2 is the start-up");
    more.extend((0..4).map(|r| pose(r, 3, 0.2, 0.2, 1.0 + 0.1 * f64::from(r))));
    let lat = sync_round_latencies(|_| 4, &more);
    // Round 2: first pose at 0.7 s, the last round-3 pose at 1.3 s.
    assert_eq!(lat.len(), 1);
    assert!((lat[0] - 0.6).abs() < 1e-12, "{lat:?}");
    assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), Some(2.0));
    assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.99), Some(3.0));
}

/// Poses of `robots` in round `k`, all at (0.5, 0.5) but robot 4 at `at4`.
fn round_of(k: u64, robots: std::ops::Range<u32>, at4: [f64; 2]) -> Vec<ObservedPose> {
    robots
        .map(|r| {
            if r == 4 {
                pose(r, k, at4[0], at4[1], k as f64)
            } else {
                pose(r, k, 0.2 * f64::from(r) + 0.1, 0.5, k as f64)
            }
        })
        .collect()
}

#[test]
fn a_dead_robot_is_not_waited_for_after_its_death_and_stays_where_it_was_last_heard() {
    let scenario = Scenario::load("robot-dies").unwrap(); // robot 4 dies at 4 s
    let k_death = (4.0 / scenario.file.parameters.retarget_period_s).round() as u64;
    let at4 = [0.5, 0.9];
    let mut rounds = CompleteRounds::new(&scenario);
    rounds.add(&round_of(k_death - 1, 0..4, at4));
    assert_eq!(rounds.latest, 0, "robot 4 is expected before its death");
    rounds.add(&round_of(k_death - 1, 4..5, at4));
    assert_eq!(rounds.latest, k_death - 1);
    rounds.add(&round_of(k_death, 0..4, at4));
    assert_eq!(rounds.latest, k_death, "from its death the four complete a round");

    let mut poses: Vec<ObservedPose> = (0..k_death).flat_map(|k| round_of(k, 0..5, at4)).collect();
    poses.extend((k_death..k_death + 3).flat_map(|k| round_of(k, 0..4, at4)));
    let r = reconstruct(&scenario, Mode::Sync, &Observations::of(&scenario, Mode::Sync, poses)).unwrap();
    // Rounds 0..=k_death+1 are records (the last round is the final state).
    assert_eq!(r.rounds.len() as u64, k_death + 2);
    assert_eq!(r.final_positions.len(), 5);
    assert_eq!(r.final_positions[4], Point::new(at4[0], at4[1]));
}

#[test]
fn a_joiner_is_waited_for_from_its_first_pose_heard_and_convergence_counts_from_there() {
    let scenario = Scenario::load("robot-joins").unwrap(); // robot 4 joins at 4 s
    let period = scenario.file.parameters.retarget_period_s;
    let k_join = (4.0 / period).round() as u64;
    let at4 = [0.9, 0.9];
    let mut rounds = CompleteRounds::new(&scenario);
    rounds.add(&round_of(k_join + 2, 0..4, at4));
    assert_eq!(rounds.latest, k_join + 2, "a joiner not yet heard is not waited for");
    // Its start-up pose (round 0) does not count as heard.
    rounds.add(&[pose(4, 0, at4[0], at4[1], 0.0)]);
    rounds.add(&round_of(k_join + 3, 0..4, at4));
    assert_eq!(rounds.latest, k_join + 3);
    rounds.add(&round_of(k_join + 4, 4..5, at4));
    rounds.add(&round_of(k_join + 5, 0..4, at4));
    assert_eq!(rounds.latest, k_join + 3, "once heard, the joiner is waited for");
    assert_eq!(rounds.roster().settled_from_s(&scenario), (k_join + 4) as f64 * period);
    assert_eq!(Roster::new(&scenario, Mode::Sync).settled_from_s(&scenario), f64::INFINITY, "never heard");
}

/// Issue 12, item 15: a joiner whose process never started (the run stopped before its
/// join) was listed in `final_positions` at its start as if it had been there.
#[test]
fn a_joiner_never_heard_is_named_as_never_started() {
    let scenario = Scenario::load("robot-joins").unwrap(); // robot 4 joins at 4 s
    let poses: Vec<ObservedPose> = (0..5).flat_map(|k| round_of(k, 0..4, [0.9, 0.9])).collect();
    let r = reconstruct(&scenario, Mode::Sync, &Observations::of(&scenario, Mode::Sync, poses)).unwrap();
    assert_eq!(r.never_started, vec![4]);
    let summary = crate::report::Summary::of(&scenario, Mode::Sync, &r, 1.0);
    assert_eq!(summary.never_started, vec![4]);
    assert!(summary.human().contains("never started"), "{}", summary.human());
}

#[test]
fn sync_rounds_the_swarm_went_on_without_a_cut_off_robot_are_records_and_a_lost_pose_is_not() {
    let scenario = Scenario::load("paper").unwrap();
    let mut poses: Vec<ObservedPose> = Vec::new();
    for k in 0..=10 {
        // Robot 3 is cut off in rounds 4..=6 and back at 7; the observer lost robot
        // 2's round-8 pose.
        let missing = |r: u32| (r == 3 && (4..=6).contains(&k)) || (r == 2 && k == 8);
        poses.extend((0..4).filter(|&r| !missing(r)).map(|r| pose(r, k, 0.2 * f64::from(r) + 0.1, 0.5, k as f64)));
    }
    let r = reconstruct(&scenario, Mode::Sync, &Observations::of(&scenario, Mode::Sync, poses)).unwrap();
    let times: Vec<f64> = r.rounds.iter().map(|x| (x.t_s / 0.2).round()).collect();
    // Rounds 4 and 5 without robot 3 (it is missing from the next round too); round 6
    // is left out (robot 3 is back at 7, so its round-6 pose was lost, not skipped),
    // and so is round 8; round 10 is the final state.
    assert_eq!(times, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 9.0]);
    let mut rounds = CompleteRounds::new(&scenario);
    rounds.add(&round_of(1, 0..3, [0.0, 0.0]));
    assert_eq!(rounds.latest, 0, "robot 3's round-1 pose may still come");
    rounds.add(&round_of(2, 0..1, [0.0, 0.0]));
    assert_eq!(rounds.latest, 1, "the swarm went on from round 1 without robot 3");
}

#[test]
fn rounds_past_the_runs_last_are_not_records() {
    let scenario = Scenario::load("paper").unwrap();
    let last = scenario.sync_rounds();
    let mut poses: Vec<ObservedPose> = (0..=last).flat_map(|k| round_of(k, 0..4, [0.0, 0.0])).collect();
    // A late joiner's rounds alone after the others have left.
    poses.extend((last + 1..last + 4).map(|k| pose(0, k, 0.9, 0.9, k as f64)));
    let r = reconstruct(&scenario, Mode::Sync, &Observations::of(&scenario, Mode::Sync, poses)).unwrap();
    assert_eq!(r.rounds.len() as u64, last, "rounds 0..last, the last one the final state");
    assert_eq!(r.final_positions[0], Point::new(0.1, 0.5));
}

#[test]
fn async_snapshots_leave_out_a_robot_the_agents_have_forgotten() {
    let file = Scenario::load_file_with("paper", &["async.max-pose-age-s=1.0".to_owned()]).unwrap();
    let scenario = Scenario::from_file(file).unwrap();
    // Robot 3 is last heard at 1.0 s; the others every 0.2 s until 4 s.
    let mut poses: Vec<ObservedPose> =
        (0..=20).flat_map(|j| (0..3).map(move |r| pose(r, j, 0.2 * f64::from(r) + 0.1, 0.5, 0.2 * j as f64))).collect();
    poses.extend((0..=5).map(|j| pose(3, j, 0.8, 0.8, 0.2 * j as f64)));
    let r = reconstruct(&scenario, Mode::Async, &Observations::of(&scenario, Mode::Async, poses)).unwrap();
    assert_eq!(r.rounds.len(), 22, "a snapshot every 0.2 s from 0 s to 4.2 s, one past the last pose");
    let frozen = Scenario::load("paper").unwrap(); // poses never forgotten
    let poses_again: Vec<ObservedPose> = r.steps.iter().map(|s| pose(s.robot, 0, s.x, s.y, s.t_s)).collect();
    let kept = reconstruct(&frozen, Mode::Async, &Observations::of(&frozen, Mode::Async, poses_again)).unwrap();
    // With robot 3 forgotten after 2 s, the cost of the three differs from the four's.
    let at = |sim: &Simulation, t: f64| sim.rounds.iter().find(|x| (x.t_s - t).abs() < 1e-9).unwrap().cost_h;
    assert!((at(&r, 3.0) - at(&kept, 3.0)).abs() > 1e-9, "robot 3 still counted at 3 s");
    assert!((at(&r, 0.6) - at(&kept, 0.6)).abs() < 1e-12, "robot 3 counted while fresh");
}

#[test]
fn round_times_run_from_round_2_and_the_barrier_latency_from_a_rounds_first_pose_to_the_last_opening() {
    let round = |robot, round, ready_ms: u64, published_ms: u64| ReportedRound {
        robot,
        round,
        ready_unix_ns: ready_ms * 1_000_000,
        published_unix_ns: published_ms * 1_000_000,
    };
    let rounds = vec![
        // Robot 1 started 40 ms after robot 0: robot 0's round 2 waited for it.
        round(0, 1, 10, 11),
        round(1, 1, 50, 53),
        round(0, 2, 55, 56),
        round(1, 2, 57, 58),
        round(0, 3, 60, 61),
        round(1, 3, 62, 63),
        // Round 4 is incomplete: robot 1 never reported it.
        round(0, 4, 65, 66),
    ];
    // Round 2: first published at 56 ms, last ready for round 3 at 62 ms. Round 1 (11
    // to 57 ms) is the start-up, not a round.
    assert_eq!(barrier_latencies(|_| 2, &rounds), vec![0.006]);
    assert!(barrier_latencies(|_| 3, &rounds).is_empty(), "a third robot never reported");
    // Each robot's own pace from round 2: robot 0 published rounds 2, 3, 4 at 56, 61,
    // 66 ms; robot 1 rounds 2, 3 at 58, 63 ms. Robot 0's 45 ms from round 1 to 2 is
    // robot 1's start.
    let paces: Vec<f64> = robot_round_times(&rounds).iter().map(|s| (s * 1e3).round()).collect();
    assert_eq!(paces, vec![5.0, 5.0, 5.0]);
    let mut report = NodeReport::new(4, Mode::Sync);
    report.timings.push(robot::node::RoundTiming {
        round: 1,
        ready_unix_ns: 5,
        started_unix_ns: 6,
        published_unix_ns: 7,
        wait_s: 0.0,
    });
    assert_eq!(
        reported_rounds(&report),
        vec![ReportedRound { robot: 4, round: 1, ready_unix_ns: 5, published_unix_ns: 7 }]
    );
}

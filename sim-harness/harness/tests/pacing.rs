//! Real-time pacing in the simulated world (virtual time): the swarm keeps the period.

use harness::scenario::Scenario;
use harness::sim::Mode;
use harness::sim::faults::{ClockModel, FaultPlan};
use harness::sim::network::LinkModel;
use harness::sim::world::{Checks, World};
use robot::node::NodeEvent;

#[derive(Default)]
struct RoundTimes(Vec<f64>);

impl Checks for RoundTimes {
    fn on_event(&mut self, t_s: f64, robot: usize, event: &NodeEvent) {
        if robot == 0 && matches!(event, NodeEvent::Retargeted { .. }) {
            self.0.push(t_s);
        }
    }
}

/// Clocks 35 ms apart (well inside what NTP gives) once made the rounds' grid lose a
/// period whenever the slowest clock stamped a pose just before a boundary: the paper's
/// 100 rounds of 0.2 s took 12 s.
#[test]
fn a_sync_swarm_with_clocks_apart_keeps_the_period() {
    let paper = Scenario::load("paper").expect("the paper scenario loads");
    let mut file = paper.file.clone();
    file.duration_s = 20.0;
    let scenario = Scenario::from_file(file).expect("valid");
    let mut plan = FaultPlan::none(LinkModel { delay_s: 0.003, jitter_s: 0.005, ..LinkModel::default() });
    plan.clocks = [-0.018, 0.0056, 0.0167, 0.0054].map(|offset_s| ClockModel { offset_s, drift: 0.0 }).to_vec();
    let mut times = RoundTimes::default();
    World::new(&scenario, Mode::Sync, plan).expect("valid").with_checks(&mut times).run();
    let period = scenario.file.parameters.retarget_period_s;
    let rounds = scenario.sync_rounds() as usize;
    assert_eq!(times.0.len(), rounds);
    let took_s = times.0[rounds - 1] - times.0[0];
    let expected_s = (rounds - 1) as f64 * period;
    assert!(
        (took_s - expected_s).abs() <= 2.0 * period,
        "{rounds} rounds took {took_s:.2} s of virtual time, the grid says {expected_s:.2} s"
    );
}

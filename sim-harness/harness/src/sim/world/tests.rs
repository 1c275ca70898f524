//! Unit tests of the world's event queue: a robot's wake-ups.

use super::*;
use crate::scenario::Scenario;

/// A world of the `paper` scenario, nothing run yet.
fn paper_world(scenario: &Scenario) -> World<'_> {
    World::new(scenario, Mode::Sync, FaultPlan::none(scenario.link_model())).expect("valid")
}

/// Pops the queue to its end: the times robot 0's wake-ups came up as its own, and
/// the most entries of robot 0's wake-ups the queue held at once.
fn robot0_wake_ups(w: &mut World<'_>) -> (Vec<f64>, usize) {
    let (mut fired, mut most) = (Vec::new(), 0);
    while let Some(Reverse(s)) = w.queue.pop() {
        most = most.max(w.robots[0].queued_wakes.len());
        if let Event::Wake { robot: 0, seq } = s.event
            && w.wake_came_up(0, WakeKey { t_s: s.t_s, seq })
        {
            fired.push(s.t_s);
        }
    }
    (fired, most)
}

#[test]
fn a_wake_up_moved_later_a_hundred_times_is_one_entry_and_comes_up_at_its_last_time() {
    let scenario = Scenario::load("paper").expect("preset");
    let mut w = paper_world(&scenario);
    let before = w.queue.len();
    for k in 1..=100 {
        w.schedule_wake(0, f64::from(k));
    }
    assert_eq!(w.queue.len(), before + 1, "the later wake-ups are not queued");
    let (fired, most) = robot0_wake_ups(&mut w);
    assert_eq!(fired, vec![100.0]);
    assert_eq!(most, 1);
}

#[test]
fn an_earlier_wake_up_is_queued_at_once_and_the_later_one_it_replaces_never_comes_up() {
    let scenario = Scenario::load("paper").expect("preset");
    let mut w = paper_world(&scenario);
    w.schedule_wake(0, 5.0);
    w.schedule_wake(0, 1.0);
    let (fired, most) = robot0_wake_ups(&mut w);
    assert_eq!(fired, vec![1.0]);
    assert_eq!(most, 2);
}

#[test]
fn a_called_off_wake_up_never_comes_up() {
    let scenario = Scenario::load("paper").expect("preset");
    let mut w = paper_world(&scenario);
    w.schedule_wake(0, 1.0);
    w.schedule_wake(0, 2.0);
    w.robots[0].wake = None;
    let (fired, _) = robot0_wake_ups(&mut w);
    assert!(fired.is_empty(), "{fired:?}");
}

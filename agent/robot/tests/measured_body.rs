//! A node driving a real robot is told the body's measured state ([`Input::Body`]): each
//! retarget starts from the latest measurement, the pose of a stamp stays one value, and
//! measurements that are not finite or lie outside the region are refused and counted.
//! And a node's last pose, the one no later pose carries (as `previous`), goes out twice,
//! right before the Leave, so one lost frame does not cost a listener the last round.

use bus_schema::message::{Message, PoseMsg, Stamp};
use robot::config::{Mode, Pacing, RawConfig};
use robot::control::BodyState;
use robot::geometry::{Point, Vector};
use robot::node::{Input, Node, NodeEvent, Now, Output};

fn lone_robot() -> Node {
    let raw = RawConfig {
        id: Some(0),
        start: Some([0.25, 0.25]),
        max_robots: Some(1),
        mode: Mode::Sync,
        pacing: Pacing::AsFastAsPossible,
        max_rounds: Some(3),
        ..RawConfig::default()
    };
    let mut node =
        Node::new(raw.validate().expect("a valid config"), Now { mono_s: 0.0, wall_s: 0.0 }).expect("a node");
    node.record_events(true);
    node
}

fn poses(node: &mut Node) -> Vec<PoseMsg> {
    std::iter::from_fn(|| node.poll_output())
        .filter_map(|o| match o {
            Output::Publish(Message::Pose(p)) => Some(p),
            _ => None,
        })
        .collect()
}

fn retargets(node: &mut Node) -> Vec<(u64, BodyState)> {
    std::iter::from_fn(|| node.poll_event())
        .filter_map(|e| match e {
            NodeEvent::Retargeted { stamp, from, .. } => Some((stamp, from)),
            _ => None,
        })
        .collect()
}

fn body(x: f64, y: f64) -> BodyState {
    BodyState { position: Point::new(x, y), velocity: Vector::new(0.0, 0.0) }
}

#[test]
fn each_retarget_starts_from_the_latest_measurement() {
    let mut node = lone_robot();
    let _ = poses(&mut node);
    let at = |t: f64| Now { mono_s: t, wall_s: t };
    // Two measurements before the first round: the later one counts.
    node.handle(at(0.01), Input::Body(body(0.4, 0.4)));
    node.handle(at(0.02), Input::Body(body(0.6, 0.3)));
    node.handle(at(0.03), Input::Tick);
    let done = retargets(&mut node);
    assert!(!done.is_empty(), "a lone robot retargets at once");
    assert_eq!(done[0].1, body(0.6, 0.3));
    // The published pose is where the plan ends, not the measurement.
    let published = poses(&mut node);
    let last = published.last().expect("the round's pose");
    assert_ne!(last.position, [0.6, 0.3]);
    assert_eq!(node.report().body_measurements, 2);
}

#[test]
fn measurements_that_are_not_finite_or_outside_the_region_are_refused_and_counted() {
    let mut node = lone_robot();
    let _ = poses(&mut node);
    let at = |t: f64| Now { mono_s: t, wall_s: t };
    node.handle(at(0.01), Input::Body(body(0.5, 0.5)));
    for bad in [body(f64::NAN, 0.5), body(1.5, 0.5), body(0.5, f64::INFINITY), body(-0.1, 0.2)] {
        node.handle(at(0.02), Input::Body(bad));
    }
    let mut fast = body(0.5, 0.5);
    fast.velocity = Vector::new(f64::NAN, 0.0);
    node.handle(at(0.02), Input::Body(fast));
    node.handle(at(0.03), Input::Tick);
    let done = retargets(&mut node);
    assert_eq!(done[0].1, body(0.5, 0.5), "the last good measurement stands");
    let report = node.report();
    assert_eq!((report.body_measurements, report.body_refused), (1, 5));
    assert!(report.final_position.iter().all(|v| v.is_finite()));
}

#[test]
fn without_a_new_measurement_the_next_round_starts_from_the_last_one_at_rest() {
    let mut node = lone_robot();
    let _ = poses(&mut node);
    let at = |t: f64| Now { mono_s: t, wall_s: t };
    let mut moving = body(0.4, 0.4);
    moving.velocity = Vector::new(0.1, 0.0);
    node.handle(at(0.01), Input::Body(moving));
    // No pose after this one (a stale robot).
    let (mut done, mut published) = (Vec::new(), Vec::new());
    for k in 2..40 {
        node.handle(at(f64::from(k) * 0.01), Input::Tick);
        done.extend(retargets(&mut node));
        published.extend(poses(&mut node));
    }
    assert!(done.len() >= 2, "{done:?}");
    assert_eq!(done[0].1, moving);
    // The next round plans from where the robot was measured, at rest, not from the end
    // of the plan it may not have driven.
    assert_eq!(done[1].1, body(0.4, 0.4));
    // `previous` of the next pose is the pose that was broadcast, not the measurement.
    let k = done[0].0;
    let sent = published.iter().find(|p| p.stamp == Stamp::Round(k)).expect("round k's pose");
    let next = published.iter().find(|p| p.stamp == Stamp::Round(k + 1)).expect("round k + 1's pose");
    assert_eq!(next.previous.map(|p| p.position), Some(sent.position));
    assert_ne!(sent.position, [0.4, 0.4]);
}

#[test]
fn a_node_at_its_round_limit_repeats_its_last_pose_before_the_leave() {
    let mut node = lone_robot();
    let mut published = Vec::new();
    for k in 1..100 {
        node.handle(Now::at(f64::from(k) * 0.01), Input::Tick);
        while let Some(out) = node.poll_output() {
            if let Output::Publish(m) = out {
                published.push(m);
            }
        }
        if node.is_stopped() {
            break;
        }
    }
    assert!(node.is_stopped(), "the node stops at its round limit");
    let n = published.len();
    assert!(matches!(published[n - 1], Message::Leave(_)), "{:?}", published[n - 1]);
    let last_round = |m: &Message| matches!(m, Message::Pose(p) if p.stamp == Stamp::Round(3));
    assert!(last_round(&published[n - 2]), "the last pose right before the Leave: {:?}", published[n - 2]);
    assert_eq!(published.iter().filter(|m| last_round(m)).count(), 2, "{published:?}");
}

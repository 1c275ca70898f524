//! A node's last pose is the one no later pose carries (as `previous`): it goes out twice,
//! right before the Leave, so one lost frame does not cost a listener the last round.

use bus_schema::message::{Message, Stamp};
use robot::config::{Mode, Pacing, RawConfig};
use robot::node::{Input, Node, Now, Output};

#[test]
fn a_node_at_its_round_limit_repeats_its_last_pose_before_the_leave() {
    let raw = RawConfig {
        id: Some(0),
        start: Some([0.25, 0.25]),
        max_robots: Some(1),
        mode: Mode::Sync,
        pacing: Pacing::AsFastAsPossible,
        max_rounds: Some(3),
        ..RawConfig::default()
    };
    let mut node = Node::new(raw.validate().expect("valid"), Now::at(0.0)).expect("a node");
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

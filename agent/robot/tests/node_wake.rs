//! A driver that wakes the node when it asks to be woken always sees progress: the
//! deadline it was given has passed by the node's own arithmetic, in both modes.

use proptest::prelude::*;
use robot::config::{Mode, RawConfig};
use robot::node::{Input, Node, Now};

fn node(mode: Mode, start_s: f64) -> Node {
    let raw = RawConfig {
        id: Some(1),
        start: Some([0.25, 0.25]),
        max_robots: Some(4),
        mode,
        // Readings never come: the node waits for their deadline first.
        start_readings: 3,
        // Not a power of two: `start + timeout - start` then differs from `timeout`.
        start_timeout_s: 0.3,
        // Nor this: the stop is due at `start + duration`.
        duration_s: Some(0.7),
        ..RawConfig::default()
    };
    let params = raw.validate().expect("a valid config");
    Node::new(params, Now { mono_s: start_s, wall_s: start_s }).expect("a node")
}

proptest! {
    /// A run once stalled at one instant: the async node asked to be woken at its
    /// start-readings deadline `start + timeout`, but tested `now - start >= timeout`,
    /// which a rounding error makes false at `now = start + timeout`. The same held for
    /// the duration limit, and the node was woken at one instant forever.
    #[test]
    fn woken_at_its_timeout_a_node_moves_its_timeout_on(start_s in -10.0..1.0e6f64, async_ in any::<bool>()) {
        let mut n = node(if async_ { Mode::Async } else { Mode::Sync }, start_s);
        n.handle(Now { mono_s: start_s, wall_s: start_s }, Input::Tick);
        let mut last = start_s;
        let mut did = 0;
        for _ in 0..10_000 {
            let Some(t) = n.poll_timeout() else { break };
            // At once again only right after doing something (a round computed).
            prop_assert!(t > last || (t == last && did > 0), "woken at {last}, the node did nothing and asks for {t}");
            n.handle(Now { mono_s: t, wall_s: t }, Input::Tick);
            did = 0;
            while n.poll_output().is_some() {
                did += 1;
            }
            last = t;
        }
        prop_assert!(n.poll_timeout().is_none(), "the node stops at its duration limit");
    }
}

//! A robot that moves to another tile beacons there in the step it leaves the old one.

use bus_schema::message::{Message, ReadingMsg};
use bus_schema::topic::TopicKind;
use robot::config::RawConfig;
use robot::node::screen::Source;
use robot::node::{Input, Node, Now, Output};

/// The node published its round's pose (and any beacon due) before it followed its
/// neighbourhood to the new tile, so the beacon due at the crossing went to the old tile,
/// whose publisher the node then dropped: until its next publication the robot stood in
/// no tile's history, and a robot subscribing to the new tile did not find it.
#[test]
fn a_robot_that_changes_tiles_beacons_on_the_new_one_in_the_same_step() {
    // Range 0.1: tiles of 0.2 m, kept 0.0125 m beyond their edge; the light to the east.
    let raw = RawConfig::from_str(
        "id = 0\nstart = [0.39, 0.5]\nmax-robots = 1\nmax-sensors = 3\npacing = \"as-fast-as-possible\"\n\
         max-rounds = 400\ncommunication-range-m = 0.1\n",
    )
    .expect("config");
    let mut node = Node::new(raw.validate().expect("valid"), Now::at(0.0)).expect("node");
    let light = [0.95f64, 0.5];
    let sensors: [[f64; 2]; 3] = [[0.6, 0.2], [0.6, 0.8], [0.9, 0.45]];
    let mut crossings = 0;
    for step in 0..4000u32 {
        let now = Now::at(f64::from(step) * 0.01);
        for (id, p) in sensors.iter().enumerate() {
            let r = (p[0] - light[0]).hypot(p[1] - light[1]);
            let reading = Message::Reading(ReadingMsg {
                sensor_id: id as u32,
                position: *p,
                intensity: r.powf(-0.3),
                sequence: u64::from(step),
                timestamp_ns: 0,
            });
            node.handle(now, Input::Message { message: &reading, source: Source(100 + id as u64) });
        }
        node.handle(now, Input::Tick);
        let outputs: Vec<Output> = std::iter::from_fn(|| node.poll_output()).collect();
        let Some(at) = outputs.iter().position(|o| matches!(o, Output::Unadvertise(TopicKind::Tile { .. }))) else {
            continue;
        };
        let Output::Unadvertise(TopicKind::Tile { column, row }) = outputs[at] else { unreachable!() };
        let beacon = outputs[at..].iter().find_map(|o| match o {
            Output::Publish(Message::Beacon(b)) => Some(b.tile),
            _ => None,
        });
        assert!(
            beacon.is_some_and(|tile| tile != [column, row]),
            "left tile [{column}, {row}] without a beacon on the new one: {outputs:?}"
        );
        crossings += 1;
        if crossings == 2 {
            break;
        }
    }
    assert!(crossings >= 1, "the robot never left its first tile");
}

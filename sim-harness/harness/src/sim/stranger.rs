//! The stranger of the fault simulation: what a process on the bus that holds no
//! member's identity can send, drawn at random. Forged readings (at true sensor
//! positions, or for ids that do not exist), forged poses and beacons for members' and
//! unknown ids, ghost joins and leaves, huge sequence and round numbers (`u64::MAX`,
//! `2^63`, up to `10^9`), the other mode's stamps, a forged light, and NaN, infinite,
//! huge, negative and out-of-region values.

use bus_schema::message::{
    BeaconMsg, JoinMsg, LeaveMsg, LightTruthMsg, Message, PoseMsg, PreviousPose, ReadingMsg, Stamp,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use robot::config::Mode;
use robot::geometry::Point;

/// What the stranger knows: the swarm's size, the sensors' positions and the mode.
pub(crate) struct Stranger<'a> {
    /// Robots in the swarm.
    pub robots: u32,
    /// The sensors' true positions.
    pub sensors: &'a [Point],
    /// The swarm's mode (its stamps are mostly of that mode).
    pub mode: Mode,
}

impl Stranger<'_> {
    /// One message, stamped `timestamp_ns` where a stamp is sent.
    pub(crate) fn message(&self, rng: &mut ChaCha8Rng, timestamp_ns: u64) -> Message {
        let (n, m) = (self.robots, self.sensors.len() as u32);
        let id = |rng: &mut ChaCha8Rng| {
            if rng.random::<f64>() < 0.8 { rng.random_range(0..n.max(1)) } else { n + rng.random_range(0..1000) }
        };
        let huge = |rng: &mut ChaCha8Rng| match rng.random_range(0..3) {
            0 => u64::MAX,
            1 => 1 << 63,
            _ => rng.random_range(0..1_000_000_000),
        };
        let value = |rng: &mut ChaCha8Rng| match rng.random_range(0..5) {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => 1e308,
            3 => -0.5,
            _ => rng.random_range(0.0..1.0),
        };
        let mode = self.mode;
        let stamp = |rng: &mut ChaCha8Rng| {
            let v = huge(rng);
            if (mode == Mode::Sync) ^ (rng.random::<f64>() < 0.1) { Stamp::Round(v) } else { Stamp::Sequence(v) }
        };
        match rng.random_range(0..7) {
            0 => {
                let q = self.sensors.get(rng.random_range(0..m.max(1)) as usize).copied().unwrap_or(Point::origin());
                Message::Reading(ReadingMsg {
                    sensor_id: if rng.random::<f64>() < 0.8 { rng.random_range(0..m.max(1)) } else { m + 7 },
                    position: [q.x, q.y],
                    intensity: if rng.random::<f64>() < 0.5 { rng.random_range(0.1..10.0) } else { value(rng) },
                    sequence: huge(rng),
                    timestamp_ns,
                })
            }
            1 | 2 => Message::Pose(PoseMsg {
                robot_id: id(rng),
                stamp: stamp(rng),
                position: [value(rng), value(rng)],
                velocity: [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)],
                timestamp_ns,
                previous: if rng.random::<bool>() {
                    Some(PreviousPose { position: [value(rng), value(rng)], velocity: [0.0, 0.0], timestamp_ns: 0 })
                } else {
                    None
                },
            }),
            3 => Message::Join(JoinMsg { robot_id: id(rng), round: huge(rng), timestamp_ns }),
            4 => Message::Leave(LeaveMsg { robot_id: id(rng), round: rng.random_range(0..100), timestamp_ns: 0 }),
            5 => Message::LightTruth(LightTruthMsg {
                position: [value(rng), value(rng)],
                velocity: [0.0, 0.0],
                c: 1.0,
                sigma: 0.3,
                timestamp_ns: 0,
            }),
            _ => Message::Beacon(BeaconMsg {
                robot_id: id(rng),
                tile: [0, 0],
                stamp: stamp(rng),
                position: [value(rng), value(rng)],
                reach_m: value(rng),
                timestamp_ns: 0,
            }),
        }
    }
}

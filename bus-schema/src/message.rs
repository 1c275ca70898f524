//! The messages robots, sensors and the simulator exchange.
//!
//! Postcard is positional: the **declaration order of fields and variants below is the
//! wire format**. Reordering, inserting or removing a field or variant changes the bytes
//! and must bump [`SCHEMA_VERSION`](crate::codec::SCHEMA_VERSION) on purpose (the
//! golden-byte tests in `codec.rs` fail first).
//!
//! Units: positions in metres (region coordinates), velocities in metres per second,
//! timestamps in nanoseconds since the Unix epoch (wall clock) or since the start of a
//! simulated run (virtual clock), as the sender's clock says.

use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// One message on the bus. The variant index (varint, 0-based, in this order) is the
/// first byte after the schema version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub enum Message {
    /// 0: a robot's pose broadcast.
    Pose(PoseMsg),
    /// 1: a static sensor's light intensity reading.
    Reading(ReadingMsg),
    /// 2: the simulated light's true state (for observers and reports, not for control).
    LightTruth(LightTruthMsg),
    /// 3: a robot joins the swarm's membership (on its own topic).
    Join(JoinMsg),
    /// 4: a robot leaves the swarm's membership on purpose (clean shutdown; on its own
    /// topic).
    Leave(LeaveMsg),
    /// 5: a robot's presence in a tile of the region, for neighbour discovery (on the
    /// tile's topic, which every robot of the tile speaks on).
    Beacon(BeaconMsg),
}

/// How a pose is ordered: by synchronous round or by the robot's own sequence counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Stamp {
    /// 0: sync mode, the barrier round this pose belongs to (the pose *after* round k's move).
    Round(u64),
    /// 1: async mode, a per-robot counter increasing by one per broadcast.
    Sequence(u64),
}

impl Stamp {
    /// The counter, whatever the mode.
    ///
    /// ```
    /// use bus_schema::message::Stamp;
    /// assert_eq!(Stamp::Round(3).value(), 3);
    /// assert_eq!(Stamp::Sequence(9).value(), 9);
    /// ```
    #[must_use]
    pub fn value(self) -> u64 {
        match self {
            Stamp::Round(k) | Stamp::Sequence(k) => k,
        }
    }
}

/// A robot's pose. Wire order: `robot_id, stamp, position, velocity, timestamp_ns,
/// previous`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct PoseMsg {
    /// Robot id, unique within a swarm (varint).
    pub robot_id: u32,
    /// Sync round or async sequence number.
    pub stamp: Stamp,
    /// Position `[x, y]` in metres (two f64, little-endian).
    pub position: [f64; 2],
    /// Velocity `[vx, vy]` in metres per second.
    pub velocity: [f64; 2],
    /// Sender's clock when the pose was taken, nanoseconds (varint).
    pub timestamp_ns: u64,
    /// Sync: the sender's pose of the round before (`stamp - 1`), so one frame of round
    /// `k + 1` also gives round `k` to a receiver that lost that frame. `None` for a
    /// robot's first pose, a pose re-stamped by a jump to the swarm's round, and async
    /// poses.
    pub previous: Option<PreviousPose>,
}

/// A robot's pose of the round before, carried in its next pose. Wire order:
/// `position, velocity, timestamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct PreviousPose {
    /// Position `[x, y]` in metres.
    pub position: [f64; 2],
    /// Velocity `[vx, vy]` in metres per second.
    pub velocity: [f64; 2],
    /// Sender's clock when that pose was first published, nanoseconds (varint).
    pub timestamp_ns: u64,
}

/// A light sensor's reading. Wire order: `sensor_id, position, intensity, sequence, timestamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct ReadingMsg {
    /// Sensor id, unique within a swarm (varint).
    pub sensor_id: u32,
    /// Sensor position `[x, y]` in metres.
    pub position: [f64; 2],
    /// Measured intensity, the paper's `i(q) = c / |q - q_c|^sigma` (dimensionless, >= 0).
    pub intensity: f64,
    /// Per-sensor counter increasing by one per reading (varint).
    pub sequence: u64,
    /// Sender's clock when the reading was taken, nanoseconds (varint).
    pub timestamp_ns: u64,
}

/// The simulated light's true state. Wire order: `position, velocity, c, sigma, timestamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct LightTruthMsg {
    /// Light position `[x, y]` in metres.
    pub position: [f64; 2],
    /// Light velocity `[vx, vy]` in metres per second.
    pub velocity: [f64; 2],
    /// Intensity scale `c` of `i(q) = c / |q - q_c|^sigma`.
    pub c: f64,
    /// Drop-off exponent `sigma` of the same law (not a standard deviation).
    pub sigma: f64,
    /// Simulator clock, nanoseconds (varint).
    pub timestamp_ns: u64,
}

/// A robot joins. Wire order: `robot_id, round, timestamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct JoinMsg {
    /// Robot id (varint).
    pub robot_id: u32,
    /// First round (sync) or sequence (async) the robot will take part in (varint).
    pub round: u64,
    /// Sender's clock, nanoseconds (varint).
    pub timestamp_ns: u64,
}

/// A robot leaves. Wire order: `robot_id, round, timestamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct LeaveMsg {
    /// Robot id (varint).
    pub robot_id: u32,
    /// Last round (sync) or sequence (async) the robot took part in (varint).
    pub round: u64,
    /// Sender's clock, nanoseconds (varint).
    pub timestamp_ns: u64,
}

/// A robot announces where it is to the robots near it, on its tile's topic. A beacon is
/// only a hint to subscribe to the robot's own topic: cells are built from poses alone.
/// Wire order: `robot_id, tile, stamp, position, reach_m, timestamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct BeaconMsg {
    /// Robot id (varint).
    pub robot_id: u32,
    /// The tile `[column, row]` the robot is in, counted from the region's lower-left
    /// corner (two varints); names the beacon's topic.
    pub tile: [u32; 2],
    /// Sync round or async sequence of the pose the beacon repeats.
    pub stamp: Stamp,
    /// Position `[x, y]` in metres.
    pub position: [f64; 2],
    /// How far from the robot its neighbours' poses matter this round, metres: robots
    /// within it must be heard (twice its cell's radius plus the motion margin).
    pub reach_m: f64,
    /// Sender's clock, nanoseconds (varint).
    pub timestamp_ns: u64,
}

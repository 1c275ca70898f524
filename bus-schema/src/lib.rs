//! The wire of the CVT swarm: what robots, sensors and the harness say to each other.
//!
//! A versioned postcard [`codec`] of the [`message`] types and every per-swarm [`topic`]
//! name. Pure: no transport, no clock (the `bus-transport` crate moves these frames).
//!
//! # Layout
//! - [`message`]: the message structs; their field order is the wire.
//! - [`codec`]: `SCHEMA_VERSION`, the envelope and the only `encode`/`decode` pair.
//! - [`topic`]: swarm name validation and every topic name.
//!
//! # Wire format (schema version 2)
//!
//! A frame is the [postcard](https://postcard.jamesmunns.com/wire-format) encoding of
//! `Envelope { version: u16, body: Message }`, with no length prefix and nothing after it
//! (a transport message carries exactly one frame). Postcard rules used here:
//!
//! - `u16`, `u32`, `u64`: unsigned LEB128 varint: 7 bits per byte, least significant
//!   group first, high bit set on every byte but the last (`300` → `AC 02`). No zigzag:
//!   the schema has no signed integers.
//! - `f64`: 8 bytes, IEEE 754 little-endian (`0.25` → `00 00 00 00 00 00 D0 3F`).
//! - `[f64; 2]`: the two values back to back, no length.
//! - enum: variant index as a varint, then the variant's fields.
//! - struct: fields in declaration order, no names, no padding.
//!
//! Layout, in order:
//!
//! | field | encoding |
//! |---|---|
//! | version | varint, `2` |
//! | message kind | varint: 0 Pose, 1 Reading, 2 LightTruth, 3 Join, 4 Leave, 5 Beacon |
//! | **Pose**: robot_id | varint u32 |
//! | stamp kind | varint: 0 Round, 1 Sequence |
//! | stamp value | varint u64 |
//! | position x, y | 2 × f64 LE, metres |
//! | velocity x, y | 2 × f64 LE, m/s |
//! | timestamp_ns | varint u64 |
//! | previous | `00` (none), or `01` then position x y, velocity x y (4 × f64 LE), timestamp_ns (varint): the sender's pose of the round before |
//! | **Reading**: sensor_id, position x y, intensity, sequence, timestamp_ns | varint, 2 f64, f64, varint, varint |
//! | **LightTruth**: position x y, velocity x y, c, sigma, timestamp_ns | 4 f64, f64, f64, varint |
//! | **Join** / **Leave**: robot_id, round, timestamp_ns | varint, varint, varint |
//! | **Beacon**: robot_id, tile column and row, stamp kind and value, position x y, reach_m, timestamp_ns | varint, 2 varints, varint + varint, 2 f64, f64, varint |
//!
//! Example pose (robot 7, round 42, at (0.25, 0.75), velocity (-1, 0.5), t = 10^6 ns, no
//! previous pose), 41 bytes:
//!
//! ```text
//! 02 00 07 00 2A
//! 00 00 00 00 00 00 D0 3F   00 00 00 00 00 00 E8 3F
//! 00 00 00 00 00 00 F0 BF   00 00 00 00 00 00 E0 3F
//! C0 84 3D
//! 00
//! ```
//!
//! A decoder must reject a version other than 2 (read it first), a frame that ends inside
//! a field, and trailing bytes. `python/subscribe_poses.py` decodes poses this way.

pub mod codec;
pub mod message;
pub mod topic;

pub use codec::{FrameDecodeError, MAX_FRAME_LEN, SCHEMA_VERSION, decode, encode, encoded_len};
pub use message::{BeaconMsg, JoinMsg, LeaveMsg, LightTruthMsg, Message, PoseMsg, PreviousPose, ReadingMsg, Stamp};
pub use topic::{SwarmName, Topic, TopicKind};

//! ROS 2 wire formats, written without a ROS install: the one home of the project's ROS 2
//! facts, used by the simulator's MCAP recorder and by the bridge that publishes ROS 2
//! topics over Zenoh as `rmw_zenoh` does.
//!
//! - CDR (XCDR1, little endian, Fast-CDR layout) for a set of ROS 2 Jazzy messages.
//! - Per type: ROS name, DDS name, the `ros2msg` schema text and the RIHS01 type hash
//!   (REP 2016), all derived from the same field list as the CDR code.
//! - rmw_zenoh's topic key expressions, sample attachment and liveliness tokens.
//! - An MCAP recorder of typed messages.
//!
//! ```
//! use ros2_wire::{RosMessage, cdr};
//! use ros2_wire::msgs::builtin_interfaces::Time;
//! use ros2_wire::msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion};
//! use ros2_wire::msgs::std_msgs::Header;
//!
//! let pose = PoseStamped {
//!     header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "map".into() },
//!     pose: Pose { position: Point { x: 1.0, y: 2.0, z: 0.0 }, orientation: Quaternion::IDENTITY },
//! };
//! // Header 4 + stamp 8 + frame_id 4 + 4 + position 24 + orientation 32 bytes.
//! let bytes = cdr::encode(&pose).unwrap();
//! assert_eq!(bytes.len(), 76);
//! assert_eq!(cdr::decode::<PoseStamped>(&bytes).unwrap(), pose);
//! assert_eq!(PoseStamped::DESCRIPTION.ros_name, "geometry_msgs/msg/PoseStamped");
//! ```
//!
//! # Layout
//! - [`cdr`]: the CDR encoder and decoder (`CdrWrite`/`CdrRead`, `encode`, `decode`).
//! - [`description`]: `RosMessage`, type descriptions, `ros2msg` text, RIHS01 `TypeHash`.
//! - [`msgs`]: the message structs, one module per ROS package.
//! - [`rmw_zenoh`]: key expressions, attachment, liveliness tokens and their QoS field.
//! - `mcap_recorder`: `McapRecorder`, typed channels, file metadata (feature `mcap`, on by
//!   default).

pub mod cdr;
pub mod description;
#[cfg(feature = "mcap")]
pub mod mcap_recorder;
pub mod msgs;
pub mod rmw_zenoh;

pub use description::{RosMessage, TypeHash};

/// The frame of the swarm's region (metres, z = 0) in every message this workspace
/// writes: recordings, the agents' topics, the observer's mirror.
pub const WORLD_FRAME: &str = "world";

//! What `rmw_zenoh` (the Zenoh RMW of ROS 2) puts on the wire besides the CDR payload, as
//! pure functions: key expressions, the attachment of every sample, liveliness tokens.
//!
//! Source: ros2/rmw_zenoh `docs/design.md` and `rmw_zenoh_cpp/src/detail/`
//! (`liveliness_utils.cpp`, `attachment_helpers.cpp`, `qos.cpp`, `rmw_publisher_data.cpp`).
//!
//! | distro | rmw_zenoh | type hash in keys | attachment |
//! |---|---|---|---|
//! | Rolling, Kilted | ≥ 0.6.0 | RIHS01 | [`Attachment`] (33 bytes) |
//! | Jazzy | ≥ 0.2.4 (first released binary 0.2.5) | RIHS01 | [`Attachment`] (33 bytes) |
//! | Jazzy | 0.2.0 – 0.2.3 | RIHS01 | named fields: not produced here |
//! | Humble | ≥ 0.1.2 | `TypeHashNotSupported` | [`Attachment`] (33 bytes) |
//!
//! Peers of different attachment forms cannot read each other's samples.

mod attachment;
mod key_expr;
mod liveliness;
mod qos;

pub use attachment::{Attachment, AttachmentDecodeError, GID_LEN};
pub use key_expr::{
    KeyExprBuildError, RosDistro, TYPE_HASH_NOT_SUPPORTED, TopicType, check_name, mangle_name, topic_key_expr,
};
pub use liveliness::{ADMIN_SPACE, EntityKind, NodeIdentity, node_token, publisher_token, subscription_token};
pub use qos::{Durability, History, Liveliness, QosProfile, Reliability, RmwDuration};

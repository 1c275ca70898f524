//! Liveliness token key expressions: how rmw_zenoh announces nodes, publishers and
//! subscriptions to the ROS graph (`ros2 node list`, `ros2 topic list`, `ros2 topic info`).
//!
//! ```text
//! node:   @ros2_lv/<domain>/<session id>/<node id>/<node id>/NN/<enclave>/<namespace>/<node name>
//! entity: @ros2_lv/<domain>/<session id>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node name>
//!         /<topic>/<dds type>/<type hash>/<qos>
//! ```
//!
//! Enclave, namespace and topic are written with every `/` as `%` (the root namespace and
//! the default enclave `/` become `%`). Node and entity ids are integers unique within the
//! Zenoh session (rmw_zenoh counts them per context, nodes and entities alike).

use super::key_expr::{KeyExprBuildError, TopicType, check_ros_name, mangle_name};
use super::qos::QosProfile;

/// First chunk of every liveliness token (a Zenoh hermetic namespace: `*` and `**` do not
/// match it).
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// What a token announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EntityKind {
    /// A node, `NN`.
    Node,
    /// A message publisher, `MP`.
    Publisher,
    /// A message subscription, `MS`.
    Subscription,
    /// A service server, `SS`.
    ServiceServer,
    /// A service client, `SC`.
    ServiceClient,
}

impl EntityKind {
    /// The two-letter code in the token.
    pub const fn code(self) -> &'static str {
        match self {
            Self::Node => "NN",
            Self::Publisher => "MP",
            Self::Subscription => "MS",
            Self::ServiceServer => "SS",
            Self::ServiceClient => "SC",
        }
    }
}

/// The node part shared by all tokens of a node.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct NodeIdentity {
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The Zenoh session id as Zenoh prints it (lowercase hex, `session.zid().to_string()`).
    pub session_id: String,
    /// The node's id within the session.
    pub node_id: u64,
    /// SROS enclave; `/` when none (an empty string is taken as `/`).
    pub enclave: String,
    /// Namespace, `/` for none or `/robot1` (an empty string is taken as `/`).
    pub namespace: String,
    /// Node name (letters, digits, `_`).
    pub name: String,
}

impl NodeIdentity {
    /// A node in the default enclave.
    pub fn new(domain_id: u32, session_id: &str, node_id: u64, namespace: &str, name: &str) -> Self {
        Self {
            domain_id,
            session_id: session_id.to_owned(),
            node_id,
            enclave: "/".to_owned(),
            namespace: namespace.to_owned(),
            name: name.to_owned(),
        }
    }

    /// `@ros2_lv/<domain>/<session>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<name>`.
    fn prefix(&self, entity_id: u64, kind: EntityKind) -> Result<String, KeyExprBuildError> {
        let invalid = |what, name: &str, reason| KeyExprBuildError::InvalidName { what, name: name.to_owned(), reason };
        if self.session_id.is_empty() || !self.session_id.bytes().all(|byte| byte.is_ascii_alphanumeric()) {
            return Err(invalid("session id", &self.session_id, "it must be non-empty hex digits"));
        }
        let root_if_empty = |name: &str| if name.is_empty() { "/".to_owned() } else { name.to_owned() };
        let enclave = root_if_empty(&self.enclave);
        let namespace = root_if_empty(&self.namespace);
        check_ros_name("enclave", &enclave, true)?;
        check_ros_name("namespace", &namespace, true)?;
        if self.name.contains('/') {
            return Err(invalid("node name", &self.name, "a node name has no `/`"));
        }
        check_ros_name("node name", &self.name, false)?;
        Ok(format!(
            "{ADMIN_SPACE}/{}/{}/{}/{entity_id}/{}/{}/{}/{}",
            self.domain_id,
            self.session_id,
            self.node_id,
            kind.code(),
            mangle_name(&enclave),
            mangle_name(&namespace),
            self.name,
        ))
    }
}

/// The token of a node (`NN`); its entity id is its node id.
///
/// ```
/// use ros2_wire::rmw_zenoh::{NodeIdentity, node_token};
///
/// // The `listener` example of rmw_zenoh's design document.
/// let node = NodeIdentity::new(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "/", "listener");
/// assert_eq!(node_token(&node).unwrap(), "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener");
/// ```
///
/// # Errors
/// [`KeyExprBuildError::InvalidName`] for an invalid session id, enclave, namespace or name.
pub fn node_token(node: &NodeIdentity) -> Result<String, KeyExprBuildError> {
    node.prefix(node.node_id, EntityKind::Node)
}

/// The token of a message publisher (`MP`) with id `entity_id` on `topic` (fully
/// qualified, `/robot1/pose`).
///
/// ```
/// use ros2_wire::msgs::std_msgs::RosString;
/// use ros2_wire::rmw_zenoh::{NodeIdentity, QosProfile, RosDistro, TopicType, publisher_token};
///
/// // The `talker` example of rmw_zenoh's design document (`rclcpp::QoS(7)`).
/// let node = NodeIdentity::new(2, "8b20917502ee955ac4476e0266340d5c", 0, "/", "talker");
/// let token = publisher_token(&node, 10, "/chatter", &TopicType::of::<RosString>(RosDistro::Jazzy), &QosProfile::keep_last(7));
/// assert_eq!(
///     token.unwrap(),
///     "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/\
///      RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
/// );
/// ```
///
/// # Errors
/// [`KeyExprBuildError::InvalidName`] for an invalid node part or topic.
pub fn publisher_token(
    node: &NodeIdentity,
    entity_id: u64,
    topic: &str,
    topic_type: &TopicType,
    qos: &QosProfile,
) -> Result<String, KeyExprBuildError> {
    topic_entity_token(node, entity_id, EntityKind::Publisher, topic, topic_type, qos)
}

/// The token of a message subscription (`MS`); as [`publisher_token`].
///
/// # Errors
/// [`KeyExprBuildError::InvalidName`] for an invalid node part or topic.
pub fn subscription_token(
    node: &NodeIdentity,
    entity_id: u64,
    topic: &str,
    topic_type: &TopicType,
    qos: &QosProfile,
) -> Result<String, KeyExprBuildError> {
    topic_entity_token(node, entity_id, EntityKind::Subscription, topic, topic_type, qos)
}

fn topic_entity_token(
    node: &NodeIdentity,
    entity_id: u64,
    kind: EntityKind,
    topic: &str,
    topic_type: &TopicType,
    qos: &QosProfile,
) -> Result<String, KeyExprBuildError> {
    check_ros_name("topic", topic, false)?;
    let relative = topic.strip_prefix('/').unwrap_or(topic);
    let relative = relative.strip_suffix('/').unwrap_or(relative);
    Ok(format!(
        "{}/{}/{}/{}/{}",
        node.prefix(entity_id, kind)?,
        mangle_name(&format!("/{relative}")),
        mangle_name(&topic_type.dds_name),
        mangle_name(&topic_type.type_hash),
        qos.token_field(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::geometry_msgs::PoseStamped;
    use crate::msgs::std_msgs::RosString;
    use crate::rmw_zenoh::RosDistro;

    const CHATTER_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

    #[test]
    fn subscription_token_matches_the_design_document() {
        let node = NodeIdentity::new(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "/", "listener");
        let token = subscription_token(
            &node,
            10,
            "/chatter",
            &TopicType::of::<RosString>(RosDistro::Jazzy),
            &QosProfile::keep_last(10),
        )
        .unwrap();
        assert_eq!(
            token,
            format!(
                "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/\
                 std_msgs::msg::dds_::String_/{CHATTER_HASH}/::,10:,:,:,,"
            )
        );
    }

    #[test]
    fn namespace_and_topic_slashes_become_percent() {
        let node = NodeIdentity::new(0, "1f", 3, "/swarm/robot1", "agent");
        let topic_type = TopicType::of::<PoseStamped>(RosDistro::Humble);
        let token = publisher_token(&node, 4, "/swarm/robot1/pose", &topic_type, &QosProfile::keep_last(10)).unwrap();
        assert_eq!(
            token,
            "@ros2_lv/0/1f/3/4/MP/%/%swarm%robot1/agent/%swarm%robot1%pose/\
             geometry_msgs::msg::dds_::PoseStamped_/TypeHashNotSupported/::,10:,:,:,,"
        );
    }

    #[test]
    fn empty_namespace_and_enclave_are_the_root() {
        let mut node = NodeIdentity::new(0, "ab", 1, "", "n");
        node.enclave = String::new();
        assert_eq!(node_token(&node).unwrap(), "@ros2_lv/0/ab/1/1/NN/%/%/n");
    }

    #[test]
    fn invalid_node_parts_are_refused() {
        let good = NodeIdentity::new(0, "ab", 1, "/", "n");
        for node in [
            NodeIdentity { session_id: String::new(), ..good.clone() },
            NodeIdentity { session_id: "a/b".into(), ..good.clone() },
            NodeIdentity { name: "a/b".into(), ..good.clone() },
            NodeIdentity { name: String::new(), ..good.clone() },
            NodeIdentity { namespace: "/a//b".into(), ..good.clone() },
            NodeIdentity { namespace: "/a*".into(), ..good.clone() },
        ] {
            assert!(node_token(&node).is_err(), "{node:?}");
        }
        let topic_type = TopicType::of::<RosString>(RosDistro::Jazzy);
        assert!(publisher_token(&good, 2, "/a b", &topic_type, &QosProfile::keep_last(1)).is_err());
    }
}

//! Topic key expressions: `<domain>/<topic>/<dds type>/<type hash>`.

use crate::RosMessage;

/// Type hash field written by distributions without type hashes (Humble).
pub const TYPE_HASH_NOT_SUPPORTED: &str = "TypeHashNotSupported";

/// The ROS 2 distribution of the peers, where it changes the wire (`jazzy` or `humble` in
/// configuration files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RosDistro {
    /// Humble: no type hashes (`TypeHashNotSupported`).
    Humble,
    /// Jazzy, Kilted, Rolling: RIHS01 type hashes.
    #[default]
    Jazzy,
}

/// The type part of keys and tokens: DDS type name and type hash text.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct TopicType {
    /// `pkg::msg::dds_::Type_`.
    pub dds_name: String,
    /// `RIHS01_<64 hex>` or [`TYPE_HASH_NOT_SUPPORTED`].
    pub type_hash: String,
}

/// A distribution name other than `jazzy` and `humble`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not jazzy (Jazzy, Kilted, Rolling) or humble")]
pub struct UnknownDistro(pub String);

impl std::str::FromStr for RosDistro {
    type Err = UnknownDistro;

    /// `jazzy` or `humble`, the spelling of configuration files.
    ///
    /// ```
    /// use ros2_wire::rmw_zenoh::RosDistro;
    /// assert_eq!("humble".parse(), Ok(RosDistro::Humble));
    /// assert!("iron".parse::<RosDistro>().is_err());
    /// ```
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "jazzy" => Ok(Self::Jazzy),
            "humble" => Ok(Self::Humble),
            other => Err(UnknownDistro(other.to_owned())),
        }
    }
}

impl TopicType {
    /// The type part for messages of type `T` as peers of `distro` write it.
    ///
    /// ```
    /// use ros2_wire::msgs::std_msgs::RosString;
    /// use ros2_wire::rmw_zenoh::{RosDistro, TopicType};
    ///
    /// let humble = TopicType::of::<RosString>(RosDistro::Humble);
    /// assert_eq!(humble.dds_name, "std_msgs::msg::dds_::String_");
    /// assert_eq!(humble.type_hash, "TypeHashNotSupported");
    /// ```
    pub fn of<T: RosMessage>(distro: RosDistro) -> Self {
        let type_hash = match distro {
            RosDistro::Humble => TYPE_HASH_NOT_SUPPORTED.to_owned(),
            RosDistro::Jazzy => T::DESCRIPTION.type_hash().to_string(),
        };
        Self { dds_name: T::DESCRIPTION.dds_name(), type_hash }
    }
}

/// Why a key expression or token could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyExprBuildError {
    /// A topic or node name that is not a valid fully qualified ROS name.
    #[error("{what} {name:?} is not a valid ROS name: {reason}")]
    InvalidName {
        /// What the name is (topic, namespace, node name, enclave).
        what: &'static str,
        /// The name given.
        name: String,
        /// What is wrong with it.
        reason: &'static str,
    },
}

/// Checks a ROS topic name or namespace: `/`-separated tokens of ASCII letters, digits and
/// `_`, with at most one leading and one trailing `/`, no empty token, no leading digit.
/// `allow_root` accepts `/` alone (the root namespace).
pub(super) fn check_ros_name(what: &'static str, name: &str, allow_root: bool) -> Result<(), KeyExprBuildError> {
    let invalid = |reason| KeyExprBuildError::InvalidName { what, name: name.to_owned(), reason };
    if allow_root && name == "/" {
        return Ok(());
    }
    let inner = name.strip_prefix('/').unwrap_or(name);
    let inner = inner.strip_suffix('/').unwrap_or(inner);
    if inner.is_empty() {
        return Err(invalid("it is empty"));
    }
    for token in inner.split('/') {
        if token.is_empty() {
            return Err(invalid("it has an empty token (`//`)"));
        }
        if !token.bytes().all(|byte| byte.is_ascii_alphanumeric() || byte == b'_') {
            return Err(invalid("only ASCII letters, digits, `_` and `/` are allowed"));
        }
        if token.as_bytes()[0].is_ascii_digit() {
            return Err(invalid("a token starts with a digit"));
        }
    }
    Ok(())
}

/// Checks a topic name (`/robot_0/odom`, or relative `odom`) or, with `namespace`, a
/// namespace (`/robot_0`, or `/`): `/`-separated tokens of ASCII letters, digits and `_`,
/// none empty, none starting with a digit.
///
/// ```
/// use ros2_wire::rmw_zenoh::check_name;
/// assert!(check_name("/robot_0/odom", false).is_ok());
/// assert!(check_name("/", true).is_ok());
/// assert!(check_name("/robot 0", true).is_err());
/// ```
///
/// # Errors
/// [`KeyExprBuildError::InvalidName`] saying what is wrong.
pub fn check_name(name: &str, namespace: bool) -> Result<(), KeyExprBuildError> {
    check_ros_name(if namespace { "namespace" } else { "topic" }, name, namespace)
}

/// `name` with every `/` replaced by `%`, as rmw_zenoh writes names inside liveliness
/// tokens (the root namespace `/` becomes `%`).
///
/// ```
/// assert_eq!(ros2_wire::rmw_zenoh::mangle_name("/robot1/pose"), "%robot1%pose");
/// ```
pub fn mangle_name(name: &str) -> String {
    name.replace('/', "%")
}

/// The key expression rmw_zenoh publishes and subscribes a topic on:
/// `<domain_id>/<topic without leading and trailing '/'>/<dds type>/<type hash>`.
/// Inner `/` of the topic stay.
///
/// `topic` is the fully qualified topic name (`/robot1/pose`; the leading `/` may be left
/// out).
///
/// ```
/// use ros2_wire::msgs::std_msgs::RosString;
/// use ros2_wire::rmw_zenoh::{RosDistro, TopicType, topic_key_expr};
///
/// // The example of rmw_zenoh's design document.
/// let key = topic_key_expr(0, "/chatter", &TopicType::of::<RosString>(RosDistro::Jazzy)).unwrap();
/// assert_eq!(
///     key,
///     "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
/// );
/// ```
///
/// # Errors
/// [`KeyExprBuildError::InvalidName`] when `topic` is not a valid ROS topic name.
pub fn topic_key_expr(domain_id: u32, topic: &str, topic_type: &TopicType) -> Result<String, KeyExprBuildError> {
    check_ros_name("topic", topic, false)?;
    let stripped = topic.strip_prefix('/').unwrap_or(topic);
    let stripped = stripped.strip_suffix('/').unwrap_or(stripped);
    Ok(format!("{domain_id}/{stripped}/{}/{}", topic_type.dds_name, topic_type.type_hash))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::geometry_msgs::PoseStamped;

    #[test]
    fn inner_slashes_of_the_topic_stay() {
        let key = topic_key_expr(3, "/robot1/pose", &TopicType::of::<PoseStamped>(RosDistro::Jazzy)).unwrap();
        assert_eq!(
            key,
            "3/robot1/pose/geometry_msgs::msg::dds_::PoseStamped_/\
             RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
    }

    #[test]
    fn humble_keys_say_type_hash_not_supported() {
        let key = topic_key_expr(0, "pose", &TopicType::of::<PoseStamped>(RosDistro::Humble)).unwrap();
        assert_eq!(key, "0/pose/geometry_msgs::msg::dds_::PoseStamped_/TypeHashNotSupported");
    }

    #[test]
    fn bad_topic_names_are_refused() {
        let topic_type = TopicType::of::<PoseStamped>(RosDistro::Jazzy);
        for bad in ["", "/", "//a", "/a//b", "/a*", "/a b", "/1a", "/é"] {
            assert!(topic_key_expr(0, bad, &topic_type).is_err(), "{bad:?}");
        }
    }
}

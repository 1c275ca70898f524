//! Topic names: the only place they are spelled.
//!
//! Every topic lives under `cvt/<swarm>/`, so two swarms never mix. Poses and readings
//! have one topic per sender so a robot can subscribe to exactly the neighbours it needs
//! (iceoryx2 opens services by exact name and connects every publisher to every
//! subscriber of a service, so one shared pose service costs N^2 connections):
//!
//! | topic | carries |
//! |---|---|
//! | `cvt/<swarm>/pose/<robot_id>` | [`Message::Pose`] |
//! | `cvt/<swarm>/reading/<sensor_id>` | [`Message::Reading`] |
//! | `cvt/<swarm>/light` | [`Message::LightTruth`] |
//! | `cvt/<swarm>/membership` | [`Message::Join`], [`Message::Leave`] |
//! | `cvt/<swarm>/alive/<node>` | presence only (zenoh liveliness token), no messages |

use std::fmt;

use crate::message::Message;

/// Longest swarm name, bytes (keeps iceoryx2 service names well under 255 bytes).
pub const MAX_SWARM_NAME_LEN: usize = 64;

/// Root of every topic name.
pub const TOPIC_ROOT: &str = "cvt";

/// Why a swarm name was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SwarmNameParseError {
    /// The name is empty.
    #[error("swarm name is empty")]
    Empty,
    /// The name is longer than [`MAX_SWARM_NAME_LEN`] bytes.
    #[error("swarm name is {len} bytes, at most {MAX_SWARM_NAME_LEN} allowed")]
    TooLong {
        /// Length given, bytes.
        len: usize,
    },
    /// The name holds a character outside `[A-Za-z0-9_-]`.
    #[error("swarm name holds {found:?}; only A-Z, a-z, 0-9, '_' and '-' are allowed")]
    BadCharacter {
        /// The first offending character.
        found: char,
    },
}

/// A validated swarm name: 1 to [`MAX_SWARM_NAME_LEN`] characters of `[A-Za-z0-9_-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SwarmName(String);

impl SwarmName {
    /// Validates `name`.
    ///
    /// # Errors
    /// [`SwarmNameParseError`] if it is empty, too long or holds another character.
    ///
    /// ```
    /// use bus_schema::topic::SwarmName;
    /// assert!(SwarmName::new("lab-1").is_ok());
    /// assert!(SwarmName::new("a/b").is_err());
    /// ```
    pub fn new(name: &str) -> Result<Self, SwarmNameParseError> {
        if name.is_empty() {
            return Err(SwarmNameParseError::Empty);
        }
        if name.len() > MAX_SWARM_NAME_LEN {
            return Err(SwarmNameParseError::TooLong { len: name.len() });
        }
        if let Some(found) = name.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-')) {
            return Err(SwarmNameParseError::BadCharacter { found });
        }
        Ok(SwarmName(name.to_owned()))
    }

    /// The name as given.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::str::FromStr for SwarmName {
    type Err = SwarmNameParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SwarmName::new(s)
    }
}

impl fmt::Display for SwarmName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// What a topic carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TopicKind {
    /// One robot's poses.
    Pose {
        /// The publishing robot.
        robot_id: u32,
    },
    /// One sensor's readings.
    Reading {
        /// The publishing sensor.
        sensor_id: u32,
    },
    /// The simulated light's true state.
    Light,
    /// Join and leave announcements of every robot.
    Membership,
}

/// An exact topic name (no wildcards), built only by the constructors here. Cloning is a
/// reference-count increment (every received frame carries its topic).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Topic {
    name: std::sync::Arc<str>,
}

impl Topic {
    /// The topic of `kind` in `swarm`.
    ///
    /// ```
    /// use bus_schema::topic::{SwarmName, Topic, TopicKind};
    /// let s = SwarmName::new("lab").unwrap();
    /// assert_eq!(Topic::new(&s, TopicKind::Pose { robot_id: 3 }).as_str(), "cvt/lab/pose/3");
    /// assert_eq!(Topic::new(&s, TopicKind::Membership).as_str(), "cvt/lab/membership");
    /// ```
    #[must_use]
    pub fn new(swarm: &SwarmName, kind: TopicKind) -> Self {
        let s = swarm.as_str();
        let name = match kind {
            TopicKind::Pose { robot_id } => format!("{TOPIC_ROOT}/{s}/pose/{robot_id}"),
            TopicKind::Reading { sensor_id } => format!("{TOPIC_ROOT}/{s}/reading/{sensor_id}"),
            TopicKind::Light => format!("{TOPIC_ROOT}/{s}/light"),
            TopicKind::Membership => format!("{TOPIC_ROOT}/{s}/membership"),
        };
        Topic { name: name.into() }
    }

    /// `cvt/<swarm>/pose/<robot_id>`.
    #[must_use]
    pub fn pose(swarm: &SwarmName, robot_id: u32) -> Self {
        Topic::new(swarm, TopicKind::Pose { robot_id })
    }

    /// `cvt/<swarm>/reading/<sensor_id>`.
    #[must_use]
    pub fn reading(swarm: &SwarmName, sensor_id: u32) -> Self {
        Topic::new(swarm, TopicKind::Reading { sensor_id })
    }

    /// `cvt/<swarm>/light`.
    #[must_use]
    pub fn light(swarm: &SwarmName) -> Self {
        Topic::new(swarm, TopicKind::Light)
    }

    /// `cvt/<swarm>/membership`.
    #[must_use]
    pub fn membership(swarm: &SwarmName) -> Self {
        Topic::new(swarm, TopicKind::Membership)
    }

    /// The topic `message` is published on.
    #[must_use]
    pub fn for_message(swarm: &SwarmName, message: &Message) -> Self {
        let kind = match message {
            Message::Pose(p) => TopicKind::Pose { robot_id: p.robot_id },
            Message::Reading(r) => TopicKind::Reading { sensor_id: r.sensor_id },
            Message::LightTruth(_) => TopicKind::Light,
            Message::Join(_) | Message::Leave(_) => TopicKind::Membership,
        };
        Topic::new(swarm, kind)
    }

    /// `cvt/<swarm>/alive/<node>`: a presence key (zenoh liveliness token) of one
    /// process, `node` being e.g. `robot-3`. Not a message topic.
    ///
    /// # Errors
    /// [`SwarmNameParseError`] if `node` is not a valid name (same rules as a swarm name).
    pub fn alive(swarm: &SwarmName, node: &str) -> Result<Self, SwarmNameParseError> {
        let node = SwarmName::new(node)?;
        Ok(Topic { name: format!("{TOPIC_ROOT}/{swarm}/alive/{node}").into() })
    }

    /// The full name, e.g. `cvt/lab/pose/3`.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.name
    }
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::{JoinMsg, LeaveMsg};

    #[test]
    fn empty_swarm_name_is_rejected() {
        assert_eq!(SwarmName::new(""), Err(SwarmNameParseError::Empty));
    }

    #[test]
    fn slash_and_wildcard_in_swarm_name_are_rejected() {
        assert_eq!(SwarmName::new("a/b"), Err(SwarmNameParseError::BadCharacter { found: '/' }));
        assert_eq!(SwarmName::new("*"), Err(SwarmNameParseError::BadCharacter { found: '*' }));
        assert_eq!(SwarmName::new("é"), Err(SwarmNameParseError::BadCharacter { found: 'é' }));
    }

    #[test]
    fn swarm_name_of_65_bytes_is_too_long_and_64_is_fine() {
        assert_eq!(SwarmName::new(&"a".repeat(65)), Err(SwarmNameParseError::TooLong { len: 65 }));
        assert!(SwarmName::new(&"a".repeat(64)).is_ok());
    }

    #[test]
    fn two_swarms_never_share_a_topic() {
        let a = SwarmName::new("a").unwrap();
        let b = SwarmName::new("b").unwrap();
        assert_ne!(Topic::pose(&a, 1), Topic::pose(&b, 1));
        assert_ne!(Topic::membership(&a), Topic::membership(&b));
    }

    #[test]
    fn join_and_leave_go_to_membership() {
        let s = SwarmName::new("s").unwrap();
        let j = Message::Join(JoinMsg { robot_id: 1, round: 0, timestamp_ns: 0 });
        let l = Message::Leave(LeaveMsg { robot_id: 1, round: 0, timestamp_ns: 0 });
        assert_eq!(Topic::for_message(&s, &j).as_str(), "cvt/s/membership");
        assert_eq!(Topic::for_message(&s, &l), Topic::membership(&s));
        assert_eq!(Topic::reading(&s, 4).as_str(), "cvt/s/reading/4");
        assert_eq!(Topic::light(&s).as_str(), "cvt/s/light");
    }
}

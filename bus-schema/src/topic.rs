//! Topic names: the only place they are spelled.
//!
//! Every topic lives under `cvt/<swarm>/`, so two swarms never mix. Every robot and every
//! sensor has a topic of its own and says everything on it: a robot's poses, its Join and
//! its Leave. So a robot subscribes to exactly the neighbours it needs (iceoryx2 opens
//! services by exact name and connects every publisher to every subscriber of a service:
//! one shared service costs N^2 connections), and the topic is the speaker's identity
//! (an access-control list lets member `robot-3` publish on `robot/3` only; a message on
//! another's topic is dropped as misrouted).
//!
//! | topic | carries |
//! |---|---|
//! | `cvt/<swarm>/robot/<robot_id>` | [`Message::Pose`], [`Message::Join`], [`Message::Leave`] of that robot |
//! | `cvt/<swarm>/sensor/<sensor_id>` | [`Message::Reading`] of that sensor |
//! | `cvt/<swarm>/light` | [`Message::LightTruth`] (the simulated light, for sensors and observers) |
//! | `cvt/<swarm>/tile/<column>/<row>` | [`Message::Beacon`] of the robots in that tile (neighbour discovery) |
//! | `cvt/<swarm>/alive/<node>` | presence only (zenoh liveliness token), no messages |

use std::fmt;

use crate::message::{JoinMsg, LeaveMsg, Message, PoseMsg};

/// Longest swarm name, bytes (keeps iceoryx2 service names well under 255 bytes).
pub const MAX_SWARM_NAME_LEN: usize = 64;

/// The swarm name when none is given.
pub const DEFAULT_SWARM: &str = "cvt";

/// Processes on one swarm's bus when not given (iceoryx2 sizes its services for them).
pub const DEFAULT_SWARM_SIZE: usize = 64;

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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TopicKind {
    /// Everything one robot says: its poses, its Join and its Leave.
    Robot {
        /// The publishing robot.
        robot_id: u32,
    },
    /// One sensor's readings.
    Sensor {
        /// The publishing sensor.
        sensor_id: u32,
    },
    /// The simulated light's true state.
    Light,
    /// The beacons of the robots in one tile of the region.
    Tile {
        /// Column, from the region's left edge.
        column: u32,
        /// Row, from the region's bottom edge.
        row: u32,
    },
}

/// How many processes speak on a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Speakers {
    /// One: a robot's, a sensor's, the light's. Its speaker's identity is the topic's
    /// (a transport may admit one publisher only).
    One,
    /// Several: a tile's beacons.
    Many,
}

impl TopicKind {
    /// Who speaks on a topic of this kind.
    #[must_use]
    pub fn speakers(self) -> Speakers {
        match self {
            TopicKind::Robot { .. } | TopicKind::Sensor { .. } | TopicKind::Light => Speakers::One,
            TopicKind::Tile { .. } => Speakers::Many,
        }
    }
}

impl TopicKind {
    /// The topic kind `message` belongs on: the speaker's own topic.
    #[must_use]
    pub fn of(message: &Message) -> Self {
        match message {
            Message::Pose(PoseMsg { robot_id, .. })
            | Message::Join(JoinMsg { robot_id, .. })
            | Message::Leave(LeaveMsg { robot_id, .. }) => TopicKind::Robot { robot_id: *robot_id },
            Message::Reading(r) => TopicKind::Sensor { sensor_id: r.sensor_id },
            Message::LightTruth(_) => TopicKind::Light,
            Message::Beacon(b) => TopicKind::Tile { column: b.tile[0], row: b.tile[1] },
        }
    }
}

/// An exact topic name (no wildcards), built only by the constructors here. Cloning is a
/// reference-count increment (every received frame carries its topic).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Topic {
    name: std::sync::Arc<str>,
    speakers: Speakers,
    /// What it carries (`None`: a presence key).
    kind: Option<TopicKind>,
}

impl Topic {
    /// The topic of `kind` in `swarm`.
    ///
    /// ```
    /// use bus_schema::topic::{SwarmName, Topic, TopicKind};
    /// let s = SwarmName::new("lab").unwrap();
    /// assert_eq!(Topic::new(&s, TopicKind::Robot { robot_id: 3 }).as_str(), "cvt/lab/robot/3");
    /// assert_eq!(Topic::new(&s, TopicKind::Sensor { sensor_id: 0 }).as_str(), "cvt/lab/sensor/0");
    /// ```
    #[must_use]
    pub fn new(swarm: &SwarmName, kind: TopicKind) -> Self {
        let s = swarm.as_str();
        let name = match kind {
            TopicKind::Robot { robot_id } => format!("{TOPIC_ROOT}/{s}/robot/{robot_id}"),
            TopicKind::Sensor { sensor_id } => format!("{TOPIC_ROOT}/{s}/sensor/{sensor_id}"),
            TopicKind::Light => format!("{TOPIC_ROOT}/{s}/light"),
            TopicKind::Tile { column, row } => format!("{TOPIC_ROOT}/{s}/tile/{column}/{row}"),
        };
        Topic { name: name.into(), speakers: kind.speakers(), kind: Some(kind) }
    }

    /// Who speaks on this topic.
    #[must_use]
    pub fn speakers(&self) -> Speakers {
        self.speakers
    }

    /// What the topic carries; `None` for a presence key ([`Topic::alive`]).
    #[must_use]
    pub fn kind(&self) -> Option<TopicKind> {
        self.kind
    }

    /// Whether `message` belongs on this topic (its speaker's), without building a name.
    #[must_use]
    pub fn carries(&self, message: &Message) -> bool {
        self.kind == Some(TopicKind::of(message))
    }

    /// `cvt/<swarm>/robot/<robot_id>`.
    #[must_use]
    pub fn robot(swarm: &SwarmName, robot_id: u32) -> Self {
        Topic::new(swarm, TopicKind::Robot { robot_id })
    }

    /// `cvt/<swarm>/sensor/<sensor_id>`.
    #[must_use]
    pub fn sensor(swarm: &SwarmName, sensor_id: u32) -> Self {
        Topic::new(swarm, TopicKind::Sensor { sensor_id })
    }

    /// `cvt/<swarm>/sensor/*`: every sensor's topic (a key expression, not a topic).
    #[must_use]
    pub fn every_sensor(swarm: &SwarmName) -> String {
        format!("{TOPIC_ROOT}/{swarm}/sensor/*")
    }

    /// `cvt/<swarm>/light`.
    #[must_use]
    pub fn light(swarm: &SwarmName) -> Self {
        Topic::new(swarm, TopicKind::Light)
    }

    /// `cvt/<swarm>/tile/<column>/<row>`.
    #[must_use]
    pub fn tile(swarm: &SwarmName, column: u32, row: u32) -> Self {
        Topic::new(swarm, TopicKind::Tile { column, row })
    }

    /// The topic `message` is published on: its speaker's.
    #[must_use]
    pub fn for_message(swarm: &SwarmName, message: &Message) -> Self {
        Topic::new(swarm, TopicKind::of(message))
    }

    /// `cvt/<swarm>/alive/<node>`: a presence key (zenoh liveliness token) of one
    /// process, `node` being e.g. `robot-3`. Not a message topic.
    ///
    /// # Errors
    /// [`SwarmNameParseError`] if `node` is not a valid name (same rules as a swarm name).
    pub fn alive(swarm: &SwarmName, node: &str) -> Result<Self, SwarmNameParseError> {
        let node = SwarmName::new(node)?;
        Ok(Topic { name: format!("{TOPIC_ROOT}/{swarm}/alive/{node}").into(), speakers: Speakers::One, kind: None })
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
        assert_ne!(Topic::robot(&a, 1), Topic::robot(&b, 1));
        assert_ne!(Topic::light(&a), Topic::light(&b));
    }

    #[test]
    fn a_robot_says_everything_on_its_own_topic() {
        let s = SwarmName::new("s").unwrap();
        let j = Message::Join(JoinMsg { robot_id: 1, round: 0, timestamp_ns: 0 });
        let l = Message::Leave(LeaveMsg { robot_id: 1, round: 0, timestamp_ns: 0 });
        assert_eq!(Topic::for_message(&s, &j).as_str(), "cvt/s/robot/1");
        assert_eq!(Topic::for_message(&s, &l), Topic::robot(&s, 1));
        assert_eq!(Topic::sensor(&s, 4).as_str(), "cvt/s/sensor/4");
        assert_eq!(Topic::every_sensor(&s), "cvt/s/sensor/*");
        assert_eq!(Topic::light(&s).as_str(), "cvt/s/light");
    }
}

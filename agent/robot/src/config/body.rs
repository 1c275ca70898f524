//! The `[body]` and `[ros2]` tables: what the agent moves, and the agent as a ROS 2 node.
//!
//! ```toml
//! [ros2]                          # the agent as a ROS 2 node over Zenoh (rmw_zenoh's layout)
//! connect = ["tcp/127.0.0.1:7447"]  # the ROS 2 host's router (rmw_zenohd)
//! domain-id = 0                   # ROS_DOMAIN_ID
//! # namespace = "/robot_0"        # default /robot_<id>; topics below are relative to it
//! distro = "jazzy"                # "jazzy" (Jazzy, Kilted, Rolling: type hashes) or "humble"
//! publish = true                  # publish cvt/pose, cvt/cell, cvt/target, cvt/light_estimate
//!
//! [body]
//! kind = "simulated"              # the paper's double integrator, integrated by the agent
//! # kind = "ros2"                 # a ROS 2 robot (needs [ros2] and pacing = "real-time"):
//! # pose-topic = "odom"           #   its pose, nav_msgs/Odometry ...
//! # pose-type = "odometry"        #   ... or "pose-stamped" (motion capture)
//! # cmd-vel-topic = "cmd_vel"     #   geometry_msgs/Twist commands
//! # max-speed-m-per-s = 0.5       #   forward speed limit
//! # max-turn-rad-per-s = 3.0      #   turn rate limit
//! # tracking-gain-per-s = 3.0     #   pull toward the planned position
//! # turn-gain-per-s = 6.0         #   turn rate per radian of heading error
//! # control-rate-hz = 20.0        #   commands per second
//! # pose-timeout-s = 0.5          #   watchdog: zero velocity once the pose is this old
//! # first-pose-timeout-s = 10.0   #   the agent fails if no pose comes in this time
//! ```

use ros2_wire::rmw_zenoh::{RosDistro, check_name};

use super::{ConfigValidateError, invalid, positive};
use crate::unicycle::UnicycleTracker;

/// The `[ros2]` table as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawRos2 {
    /// Router endpoints. Default `["tcp/127.0.0.1:7447"]` (rmw_zenohd's default).
    #[serde(default = "default_connect")]
    pub connect: Vec<String>,
    /// `ROS_DOMAIN_ID`. Default 0.
    #[serde(default)]
    pub domain_id: u32,
    /// Namespace. Default `/robot_<id>`.
    #[serde(default)]
    pub namespace: Option<String>,
    /// Default jazzy.
    #[serde(default)]
    pub distro: RosDistro,
    /// Publish the swarm topics. Default true.
    #[serde(default = "yes")]
    pub publish: bool,
}

fn default_connect() -> Vec<String> {
    vec!["tcp/127.0.0.1:7447".to_owned()]
}

fn yes() -> bool {
    true
}

/// Where a ROS 2 robot's pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoseType {
    /// `nav_msgs/msg/Odometry` (a wheel-odometry or localisation node).
    #[default]
    Odometry,
    /// `geometry_msgs/msg/PoseStamped` (motion capture).
    PoseStamped,
}

/// `[body] kind = "simulated"`: no other key (a struct, so that serde refuses one; a unit
/// variant of an internally tagged enum would ignore it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SimulatedBody {}

/// The `[body]` table as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum RawBody {
    /// The paper's double integrator, integrated by the agent.
    Simulated(SimulatedBody),
    /// A ROS 2 robot.
    Ros2(RawRos2Body),
}

impl Default for RawBody {
    /// The simulated double integrator.
    fn default() -> Self {
        Self::Simulated(SimulatedBody {})
    }
}

/// `[body] kind = "ros2"` as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawRos2Body {
    /// Default `odom`.
    #[serde(default = "default_pose_topic")]
    pub pose_topic: String,
    /// Default odometry.
    #[serde(default)]
    pub pose_type: PoseType,
    /// Default `cmd_vel`.
    #[serde(default = "default_cmd_vel_topic")]
    pub cmd_vel_topic: String,
    /// Default 0.5 m/s.
    #[serde(default = "default_max_speed")]
    pub max_speed_m_per_s: f64,
    /// Default 3 rad/s.
    #[serde(default = "default_max_turn")]
    pub max_turn_rad_per_s: f64,
    /// Default 3 /s.
    #[serde(default = "default_tracking_gain")]
    pub tracking_gain_per_s: f64,
    /// Default 6 /s.
    #[serde(default = "default_turn_gain")]
    pub turn_gain_per_s: f64,
    /// Default 20 Hz.
    #[serde(default = "default_control_rate")]
    pub control_rate_hz: f64,
    /// Default 0.5 s.
    #[serde(default = "default_pose_timeout")]
    pub pose_timeout_s: f64,
    /// Default 10 s.
    #[serde(default = "default_first_pose_timeout")]
    pub first_pose_timeout_s: f64,
}

fn default_pose_topic() -> String {
    "odom".to_owned()
}
fn default_cmd_vel_topic() -> String {
    "cmd_vel".to_owned()
}
fn default_max_speed() -> f64 {
    UnicycleTracker::default().max_speed_m_per_s
}
fn default_max_turn() -> f64 {
    UnicycleTracker::default().max_turn_rad_per_s
}
fn default_tracking_gain() -> f64 {
    UnicycleTracker::default().tracking_gain_per_s
}
fn default_turn_gain() -> f64 {
    UnicycleTracker::default().turn_gain_per_s
}
fn default_control_rate() -> f64 {
    20.0
}
fn default_pose_timeout() -> f64 {
    0.5
}
fn default_first_pose_timeout() -> f64 {
    10.0
}

/// The agent as a ROS 2 node, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2Params {
    /// Router endpoints, at least one.
    pub connect: Vec<String>,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// Namespace, a valid ROS namespace.
    pub namespace: String,
    /// The peers' distribution.
    pub distro: RosDistro,
    /// Publish the swarm topics.
    pub publish: bool,
}

/// A ROS 2 robot as the body, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2BodyParams {
    /// The pose topic (relative to the namespace, or absolute).
    pub pose_topic: String,
    /// Its type.
    pub pose_type: PoseType,
    /// The command topic.
    pub cmd_vel_topic: String,
    /// Gains and limits.
    pub tracker: UnicycleTracker,
    /// Time between commands, seconds.
    pub control_period_s: f64,
    /// Watchdog: zero velocity once the latest pose is this old, seconds.
    pub pose_timeout_s: f64,
    /// The agent fails if no pose comes within this time of its start, seconds.
    pub first_pose_timeout_s: f64,
}

/// What the agent moves.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum BodyParams {
    /// The paper's double integrator.
    #[default]
    Simulated,
    /// A ROS 2 robot.
    Ros2(Ros2BodyParams),
}

impl RawRos2 {
    /// Validates the table of robot `id`.
    ///
    /// # Errors
    /// [`ConfigValidateError`] naming the field.
    pub fn validate(&self, id: u32) -> Result<Ros2Params, ConfigValidateError> {
        if self.connect.is_empty() {
            return Err(invalid("ros2.connect", "needs at least one router endpoint"));
        }
        let namespace = self.namespace.clone().unwrap_or_else(|| format!("/robot_{id}"));
        if !namespace.starts_with('/') {
            return Err(invalid("ros2.namespace", format!("{namespace:?} must be absolute (start with '/')")));
        }
        check_name(&namespace, true).map_err(|e| invalid("ros2.namespace", e.to_string()))?;
        Ok(Ros2Params {
            connect: self.connect.clone(),
            domain_id: self.domain_id,
            namespace,
            distro: self.distro,
            publish: self.publish,
        })
    }
}

impl RawRos2Body {
    /// Validates the table.
    ///
    /// # Errors
    /// [`ConfigValidateError`] naming the field.
    pub fn validate(&self) -> Result<Ros2BodyParams, ConfigValidateError> {
        check_name(&self.pose_topic, false).map_err(|e| invalid("body.pose-topic", e.to_string()))?;
        check_name(&self.cmd_vel_topic, false).map_err(|e| invalid("body.cmd-vel-topic", e.to_string()))?;
        let tracker = UnicycleTracker {
            max_speed_m_per_s: self.max_speed_m_per_s,
            max_turn_rad_per_s: self.max_turn_rad_per_s,
            tracking_gain_per_s: self.tracking_gain_per_s,
            turn_gain_per_s: self.turn_gain_per_s,
        };
        tracker.validate().map_err(|e| {
            let field = match e.key {
                "max-speed-m-per-s" => "body.max-speed-m-per-s",
                "max-turn-rad-per-s" => "body.max-turn-rad-per-s",
                "tracking-gain-per-s" => "body.tracking-gain-per-s",
                _ => "body.turn-gain-per-s",
            };
            invalid(field, e.problem)
        })?;
        Ok(Ros2BodyParams {
            pose_topic: self.pose_topic.clone(),
            pose_type: self.pose_type,
            cmd_vel_topic: self.cmd_vel_topic.clone(),
            tracker,
            control_period_s: 1.0 / positive("body.control-rate-hz", self.control_rate_hz)?,
            pose_timeout_s: positive("body.pose-timeout-s", self.pose_timeout_s)?,
            first_pose_timeout_s: positive("body.first-pose-timeout-s", self.first_pose_timeout_s)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{AgentParams, RawConfig};

    const BASE: &str = "id = 3\nstart = [0.5, 0.5]\nmax-robots = 4\n";

    #[test]
    fn the_documented_tables_parse_to_the_defaults() {
        let block = crate::config::documented_toml(include_str!("body.rs"));
        let raw = RawConfig::from_str(&format!("{BASE}{block}")).unwrap_or_else(|e| panic!("{e}\n{block}"));
        assert_eq!(raw.body, RawBody::default());
        let params = raw.validate().unwrap();
        let ros2 = params.ros2.unwrap();
        assert_eq!(
            ros2,
            Ros2Params {
                connect: vec!["tcp/127.0.0.1:7447".into()],
                domain_id: 0,
                namespace: "/robot_3".into(),
                distro: RosDistro::Jazzy,
                publish: true,
            }
        );
        // A ROS 2 body with every default.
        let p = AgentParams::from_toml_str(&format!("{BASE}[ros2]\n[body]\nkind = \"ros2\"")).unwrap();
        let BodyParams::Ros2(b) = p.body else { panic!("a ROS 2 body") };
        assert_eq!(
            (b.pose_topic.as_str(), b.pose_type, b.cmd_vel_topic.as_str()),
            ("odom", PoseType::Odometry, "cmd_vel")
        );
        assert_eq!(b.tracker, UnicycleTracker::default());
        assert!((b.control_period_s - 0.05).abs() < 1e-15);
    }

    #[test]
    fn a_ros2_body_needs_its_router_real_time_and_valid_names() {
        for (extra, field) in [
            ("[body]\nkind = \"ros2\"", "body.kind"),
            ("pacing = \"as-fast-as-possible\"\n[ros2]\n[body]\nkind = \"ros2\"", "pacing"),
            ("[ros2]\nconnect = []", "ros2.connect"),
            ("[ros2]\nnamespace = \"robot_0\"", "ros2.namespace"),
            ("[ros2]\nnamespace = \"/robot 0\"", "ros2.namespace"),
            ("[ros2]\n[body]\nkind = \"ros2\"\npose-topic = \"a//b\"", "body.pose-topic"),
            ("[ros2]\n[body]\nkind = \"ros2\"\nmax-speed-m-per-s = -1", "body.max-speed-m-per-s"),
            ("[ros2]\n[body]\nkind = \"ros2\"\ncontrol-rate-hz = nan", "body.control-rate-hz"),
            ("[ros2]\n[body]\nkind = \"ros2\"\npose-timeout-s = 0", "body.pose-timeout-s"),
        ] {
            let e = RawConfig::from_str(&format!("{BASE}{extra}")).unwrap().validate().unwrap_err();
            assert_eq!(e.field, field, "{extra}: {e}");
        }
        // Unknown keys and kinds are refused by the parser.
        assert!(RawConfig::from_str(&format!("{BASE}[body]\nkind = \"ros2\"\nspeed = 1")).is_err());
        assert!(RawConfig::from_str(&format!("{BASE}[body]\nkind = \"hover\"")).is_err());
        assert!(RawConfig::from_str(&format!("{BASE}[body]\nkind = \"simulated\"\npose-topic = \"odom\"")).is_err());
        assert!(RawConfig::from_str(&format!("{BASE}[ros2]\ndistro = \"iron\"")).is_err());
    }

    #[test]
    fn the_tables_serialise_back_to_the_same_config() {
        let text = format!("{BASE}[ros2]\ndomain-id = 7\n[body]\nkind = \"ros2\"\npose-type = \"pose-stamped\"");
        let raw = RawConfig::from_str(&text).unwrap();
        let again = RawConfig::from_str(&toml::to_string(&raw).unwrap()).unwrap();
        assert_eq!(again, raw);
    }
}

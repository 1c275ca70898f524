//! QoS profiles and their compact text in liveliness tokens.
//!
//! Enum values are those of `rmw/types.h`. rmw_zenoh first replaces "system default" and
//! "default" values by its own defaults (`qos.cpp`, `best_available_qos`): reliable,
//! volatile, keep last, depth 42 for depth 0, infinite deadline, lifespan and liveliness
//! lease, automatic liveliness. The token then holds
//! `<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>`
//! with each value left empty where it equals that default (`liveliness_utils.cpp`,
//! `qos_to_keyexpr`).

/// Reliability (`rmw_qos_reliability_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reliability {
    /// The middleware's default (rmw_zenoh: reliable).
    SystemDefault = 0,
    /// Every sample is delivered (retransmitted if need be).
    Reliable = 1,
    /// Samples may be lost.
    BestEffort = 2,
}

/// Durability (`rmw_qos_durability_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Durability {
    /// The middleware's default (rmw_zenoh: volatile).
    SystemDefault = 0,
    /// Late subscribers get the last `depth` samples.
    TransientLocal = 1,
    /// Only subscribers present at publication get a sample.
    Volatile = 2,
}

/// History (`rmw_qos_history_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum History {
    /// The middleware's default (rmw_zenoh: keep last).
    SystemDefault = 0,
    /// Keep the last `depth` samples.
    KeepLast = 1,
    /// Keep every sample.
    KeepAll = 2,
}

/// Liveliness (`rmw_qos_liveliness_policy_e`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Liveliness {
    /// The middleware's default (rmw_zenoh: automatic).
    SystemDefault = 0,
    /// The middleware asserts liveliness (the only kind rmw_zenoh supports).
    Automatic = 1,
    /// The application asserts liveliness by publishing.
    ManualByTopic = 3,
}

/// A duration as `rmw_time_t`: whole seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RmwDuration {
    /// Seconds, s.
    pub sec: u64,
    /// Nanoseconds past `sec`, ns.
    pub nsec: u64,
}

impl RmwDuration {
    /// `RMW_DURATION_UNSPECIFIED` (`{0, 0}`): "use the default" in a QoS profile.
    pub const UNSPECIFIED: Self = Self { sec: 0, nsec: 0 };
    /// `RMW_DURATION_INFINITE`: `{9223372036, 854775807}`, i64::MAX ns.
    pub const INFINITE: Self = Self { sec: 9_223_372_036, nsec: 854_775_807 };
}

/// A QoS profile as `rmw_qos_profile_t` holds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct QosProfile {
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// History.
    pub history: History,
    /// Samples kept under `KeepLast`; 0 means the middleware's default (rmw_zenoh: 42).
    pub depth: u64,
    /// Expected time between samples.
    pub deadline: RmwDuration,
    /// How long a sample stays valid.
    pub lifespan: RmwDuration,
    /// Liveliness kind.
    pub liveliness: Liveliness,
    /// Liveliness lease.
    pub liveliness_lease: RmwDuration,
}

impl QosProfile {
    /// The QoS of every topic this workspace publishes: `rclcpp::QoS(10)` (keep last 10,
    /// reliable, volatile).
    pub const SWARM_TOPICS: Self = Self::keep_last(10);

    /// rmw_zenoh's defaults, after its adaptation.
    pub const RMW_ZENOH_DEFAULT: Self = Self {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        history: History::KeepLast,
        depth: 42,
        deadline: RmwDuration::INFINITE,
        lifespan: RmwDuration::INFINITE,
        liveliness: Liveliness::Automatic,
        liveliness_lease: RmwDuration::INFINITE,
    };

    /// What `rclcpp::QoS(depth)` gives (`rmw_qos_profile_default` with that depth):
    /// keep last `depth`, reliable, volatile, the other fields unspecified.
    pub const fn keep_last(depth: u64) -> Self {
        Self {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            history: History::KeepLast,
            depth,
            deadline: RmwDuration::UNSPECIFIED,
            lifespan: RmwDuration::UNSPECIFIED,
            liveliness: Liveliness::SystemDefault,
            liveliness_lease: RmwDuration::UNSPECIFIED,
        }
    }

    /// This profile with system defaults and unspecified durations replaced by
    /// rmw_zenoh's defaults, as rmw_zenoh does before it writes a token.
    pub fn adapted_by_rmw_zenoh(&self) -> Self {
        let default = Self::RMW_ZENOH_DEFAULT;
        let or_infinite =
            |duration: RmwDuration| if duration == RmwDuration::UNSPECIFIED { RmwDuration::INFINITE } else { duration };
        Self {
            reliability: match self.reliability {
                Reliability::SystemDefault => default.reliability,
                other => other,
            },
            durability: match self.durability {
                Durability::SystemDefault => default.durability,
                other => other,
            },
            history: match self.history {
                History::SystemDefault => default.history,
                other => other,
            },
            depth: if self.depth == 0 { default.depth } else { self.depth },
            deadline: or_infinite(self.deadline),
            lifespan: or_infinite(self.lifespan),
            liveliness: match self.liveliness {
                Liveliness::SystemDefault => default.liveliness,
                other => other,
            },
            liveliness_lease: or_infinite(self.liveliness_lease),
        }
    }

    /// The QoS field of a liveliness token (after [`Self::adapted_by_rmw_zenoh`]).
    ///
    /// ```
    /// use ros2_wire::rmw_zenoh::{Durability, QosProfile, Reliability};
    ///
    /// // rclcpp::QoS(10): only the depth differs from rmw_zenoh's defaults.
    /// assert_eq!(QosProfile::keep_last(10).token_field(), "::,10:,:,:,,");
    /// let latched = QosProfile { durability: Durability::TransientLocal, reliability: Reliability::BestEffort, ..QosProfile::keep_last(1) };
    /// assert_eq!(latched.token_field(), "2:1:,1:,:,:,,");
    /// ```
    pub fn token_field(&self) -> String {
        let qos = self.adapted_by_rmw_zenoh();
        let default = Self::RMW_ZENOH_DEFAULT;
        let unless_default = |value: u64, default_value: u64| {
            if value == default_value { String::new() } else { value.to_string() }
        };
        format!(
            "{}:{}:{},{}:{},{}:{},{}:{},{},{}",
            unless_default(qos.reliability as u64, default.reliability as u64),
            unless_default(qos.durability as u64, default.durability as u64),
            unless_default(qos.history as u64, default.history as u64),
            unless_default(qos.depth, default.depth),
            unless_default(qos.deadline.sec, default.deadline.sec),
            unless_default(qos.deadline.nsec, default.deadline.nsec),
            unless_default(qos.lifespan.sec, default.lifespan.sec),
            unless_default(qos.lifespan.nsec, default.lifespan.nsec),
            unless_default(qos.liveliness as u64, default.liveliness as u64),
            unless_default(qos.liveliness_lease.sec, default.liveliness_lease.sec),
            unless_default(qos.liveliness_lease.nsec, default.liveliness_lease.nsec),
        )
    }

    /// rosbag2's text of this profile as an `offered_qos_profiles` entry: a one-element
    /// YAML list, enums as their `rmw/types.h` numbers and durations as `sec`/`nsec`, the
    /// form every rosbag2 release reads (Humble writes it; Jazzy and later also accept
    /// it). The MCAP `ros2` profile requires this key on every channel.
    ///
    /// ```
    /// use ros2_wire::rmw_zenoh::QosProfile;
    ///
    /// let yaml = QosProfile::keep_last(10).rosbag2_yaml();
    /// assert!(yaml.starts_with("- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n"));
    /// assert!(yaml.ends_with("  avoid_ros_namespace_conventions: false\n"));
    /// ```
    pub fn rosbag2_yaml(&self) -> String {
        let duration = |name: &str, d: RmwDuration| format!("  {name}:\n    sec: {}\n    nsec: {}\n", d.sec, d.nsec);
        format!(
            "- history: {}\n  depth: {}\n  reliability: {}\n  durability: {}\n{}{}  liveliness: {}\n{}  avoid_ros_namespace_conventions: false\n",
            self.history as u64,
            self.depth,
            self.reliability as u64,
            self.durability as u64,
            duration("deadline", self.deadline),
            duration("lifespan", self.lifespan),
            self.liveliness as u64,
            duration("liveliness_lease_duration", self.liveliness_lease),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmw_zenoh_defaults_give_an_all_empty_field() {
        assert_eq!(QosProfile::RMW_ZENOH_DEFAULT.token_field(), "::,:,:,:,,");
        // Depth 0 is replaced by 42, the default.
        assert_eq!(QosProfile::keep_last(0).token_field(), "::,:,:,:,,");
    }

    #[test]
    fn depth_seven_like_the_design_document_talker() {
        assert_eq!(QosProfile::keep_last(7).token_field(), "::,7:,:,:,,");
    }

    #[test]
    fn finite_durations_and_keep_all_are_written() {
        let qos = QosProfile {
            history: History::KeepAll,
            deadline: RmwDuration { sec: 1, nsec: 500 },
            lifespan: RmwDuration { sec: 0, nsec: 10 },
            liveliness: Liveliness::ManualByTopic,
            liveliness_lease: RmwDuration { sec: 2, nsec: 0 },
            ..QosProfile::keep_last(5)
        };
        assert_eq!(qos.token_field(), "::2,5:1,500:0,10:3,2,0");
    }
}

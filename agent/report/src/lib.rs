//! What an `agent` process prints as its last stdout line when it ends, as JSON: its
//! robot node's report, its bus counters and, when it is a ROS 2 node, its ROS 2 side.
//! The agent writes [`ProcessReport`]; the harness and the tests read it back with serde,
//! so the report has this one definition.
//!
//! ```
//! let line = r#"{"node":null,"bus":null}"#;
//! assert!(serde_json::from_str::<agent_report::ProcessReport>(line).is_err());
//! ```

use bus_transport::ros2::SubscriptionStats;
use bus_transport::transport::BusStats;
use robot::node::NodeReport;

/// What the process prints when it ends: the node's report and the bus counters.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ProcessReport {
    /// The node's report.
    pub node: NodeReport,
    /// The bus's counters.
    pub bus: BusStats,
    /// The ROS 2 side, when the agent is a ROS 2 node.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ros2: Option<RosReport>,
}

/// What the ROS 2 side did, for the agent's report.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RosReport {
    /// The node's namespace.
    pub namespace: String,
    /// Swarm-topic samples published (pose, cell, target, estimate).
    pub published: u64,
    /// The body, if it is a ROS 2 robot.
    pub body: Option<BodyReport>,
}

/// What a ROS 2 body did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodyReport {
    /// The pose topic's counters.
    pub poses: SubscriptionStats,
    /// Poses refused: not finite.
    pub poses_refused: u64,
    /// Velocity commands sent (zero commands included).
    pub commands: u64,
    /// Times the watchdog stopped the robot because its pose went stale.
    pub watchdog_stops: u64,
    /// The last measured pose `[x, y, heading]`.
    pub last_pose: Option<[f64; 3]>,
}

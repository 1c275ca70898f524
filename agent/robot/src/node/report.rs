//! What a node did in a run, as it reports it (the `agent` process prints it as JSON; the
//! harness reads it back with serde).

use crate::config::Mode;
use crate::core::Rejections;
use crate::node::barrier::DropReason;
use crate::node::screen::{Ignored, Refusals};

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// `max-rounds` reached.
    MaxRounds,
    /// `duration-s` passed.
    Duration,
    /// Asked to stop (SIGINT/SIGTERM in the process).
    Shutdown,
}

/// Timing of one sync round (or async update) of this robot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoundTiming {
    /// The round (sync) or sequence number (async) computed.
    pub round: u64,
    /// Sync: when the barrier first opened for it (every required member's
    /// previous-round pose held), Unix ns; with `real-time` pacing the round may start
    /// later. Async: equal to `started_unix_ns`.
    pub ready_unix_ns: u64,
    /// When it started (barrier opened and pacing allowed / update due and taken), Unix ns.
    pub started_unix_ns: u64,
    /// When its pose was published, Unix ns.
    pub published_unix_ns: u64,
    /// Sync: time from publishing the previous round to the barrier opening, seconds
    /// (the wait for the slowest peer). Async: how late the update was.
    pub wait_s: f64,
}

/// A member that left this robot's membership.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MemberDrop {
    /// The member.
    pub id: u32,
    /// Why.
    pub reason: DropReason,
    /// This robot's round (sync) or update sequence (async) when it happened.
    pub at_round: u64,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NodeReport {
    /// This robot's id.
    pub id: u32,
    /// Coordination mode.
    pub mode: Mode,
    /// Why it ended (`None` while it runs).
    pub stop: Option<StopReason>,
    /// Rounds (sync) or updates (async) computed.
    pub rounds: u64,
    /// The last round (sync) or sequence (async) published.
    pub last_stamp: u64,
    /// Final position `[x, y]`, metres.
    pub final_position: [f64; 2],
    /// Final velocity `[vx, vy]`, m/s.
    pub final_velocity: [f64; 2],
    /// The last light estimate `[x, y]`, if any.
    pub light_estimate: Option<[f64; 2]>,
    /// Per round / update timing, in order.
    pub timings: Vec<RoundTiming>,
    /// Messages the trust screen accepted.
    pub accepted: u64,
    /// Messages the trust screen refused, by kind.
    pub refused: Refusals,
    /// Messages the trust screen ignored (own, not for a robot), by kind.
    pub ignored: Ignored,
    /// Input the robot's core refused (bad readings, failed estimates).
    pub core: Rejections,
    /// Members dropped.
    pub dropped: Vec<MemberDrop>,
    /// Times the robot found the swarm ahead and jumped to its round (sync).
    pub jumps: u64,
    /// Sync rounds computed with a member's next-round pose standing in for a missing one.
    pub substitutions: u64,
    /// Measured body states taken ([`crate::node::Input::Body`]: a real robot's pose).
    #[serde(default)]
    pub body_measurements: u64,
    /// Measured body states refused: not finite, or outside the region.
    #[serde(default)]
    pub body_refused: u64,
    /// With a communication range: the robots heard, at the end (see
    /// [`crate::node::neighbourhood`]); `None` when every robot is heard.
    #[serde(default)]
    pub neighbours_heard: Option<u64>,
    /// With a communication range: robots first heard after this robot's first round
    /// already within the range (they came into range unheard, so a round may have been
    /// computed without them). Zero in a run whose cells are a global barrier's.
    #[serde(default)]
    pub late_neighbours: u64,
    /// Robot and tile topics subscribed over the run (the start's included): with a
    /// communication range, how often the neighbourhood changed.
    #[serde(default)]
    pub subscriptions: u64,
    /// Run time on the node's monotonic clock, seconds.
    pub wall_time_s: f64,
    /// When the pose of the current stamp was first published, Unix ns (heartbeats
    /// repeat it).
    #[serde(skip)]
    pub last_published_ns: u64,
}

impl NodeReport {
    /// An empty report of robot `id`.
    #[must_use]
    pub fn new(id: u32, mode: Mode) -> Self {
        Self {
            id,
            mode,
            stop: None,
            rounds: 0,
            last_stamp: 0,
            final_position: [0.0; 2],
            final_velocity: [0.0; 2],
            light_estimate: None,
            timings: Vec::new(),
            accepted: 0,
            refused: Refusals::default(),
            ignored: Ignored::default(),
            core: Rejections::default(),
            dropped: Vec::new(),
            jumps: 0,
            substitutions: 0,
            body_measurements: 0,
            body_refused: 0,
            neighbours_heard: None,
            late_neighbours: 0,
            subscriptions: 0,
            wall_time_s: 0.0,
            last_published_ns: 0,
        }
    }
}

//! The sync protocol: rounds behind the [`SyncBarrier`], heartbeats while waiting, the
//! shared wall-clock pacing grid, the jump-ahead rejoin, lingering after the last round.
//!
//! - **Rounds.** When the barrier opens for round `k+1` (and the start readings are in),
//!   the robot retargets against exactly the barrier's round-`k` poses, moves its body for
//!   `retarget-period-s` of body time, and publishes its pose stamped `Round(k+1)` (with
//!   its round-`k` pose as the frame's previous pose).
//! - **Heartbeats.** While waiting it re-publishes the pose of its round every quarter
//!   peer timeout, unchanged (same timestamp), so peers do not drop it and a frame
//!   published before a peer subscribed gets a second chance.
//! - **Pacing.** With `real-time` pacing, round 1 starts on the first wall-clock period
//!   boundary after the robot starts, and round `k+2` one period after the first
//!   wall-clock period boundary (a multiple of `retarget-period-s` since the Unix epoch)
//!   that follows the first round-`k` pose sent. Every robot computes that instant from
//!   the same poses, so robots sharing a clock start rounds together. A round is never
//!   due less than a period after the one before it, so clocks a little apart cannot
//!   speed the swarm up. A robot that is behind (a required member already holds the
//!   next round) computes at once.
//!   `as-fast-as-possible` starts the next round as soon as the barrier opens.
//! - **Reach.** A pose's round is bounded ([`SyncDriver::ceiling`]) by what the swarm can
//!   have reached since this robot entered its round: two rounds plus one per period
//!   (real time) or per [`AFAP_ROUNDS_PER_S`] (as fast as possible).
//! - **Finishing.** After the run's last round (`max-rounds`, a round number: a robot
//!   that joined or jumped stops with the others) a robot lingers, still
//!   heartbeating, until the barrier opens once more (every member has published the
//!   last round too, or left, or was dropped), so no peer is left waiting for its pose.

use crate::config::{AgentParams, Pacing};
use crate::node::barrier::{BarrierDecision, SyncBarrier};
use crate::node::schedule::next_boundary_s;
use crate::node::screen::{RoundCeiling, Screened};
use crate::node::{MIN_WAKE_S, MemberDrop, NodeEvent, Now, RoundTiming, Shared, StopReason, forget};

/// Rounds per second the swarm may advance as fast as possible, for the reach bound: far
/// above any measured rate (a 4-robot swarm over iceoryx2 runs about 3,000 rounds/s).
pub const AFAP_ROUNDS_PER_S: f64 = 10_000.0;

#[derive(Debug)]
pub(super) struct SyncDriver {
    barrier: SyncBarrier,
    heartbeat_s: f64,
    next_heartbeat_s: f64,
    next_round_due_s: f64,
    /// When the next round is due on the shared grid, wall seconds.
    next_round_due_wall_s: f64,
    waiting_since_s: f64,
    finishing: bool,
    ready_at: Option<Now>,
    /// When this robot published the pose of its current round, wall seconds.
    own_published_s: f64,
    /// Since when the robot is in step with the swarm (it computed a round or jumped to
    /// the swarm's): the round it was in then, and when (monotonic seconds).
    in_step_since: Option<(u64, f64)>,
    wake_s: f64,
}

impl SyncDriver {
    pub(super) fn new(params: &AgentParams, now: Now) -> Self {
        let heartbeat_s = params.sync.heartbeat_s();
        // Round 1 is due on the first period boundary after the start, so round k+1 comes
        // one period after round k's poses from the first round on.
        let first_due_wall_s = next_boundary_s(now.wall_s, params.retarget_period_s);
        let first_due_s = now.mono_s + (first_due_wall_s - now.wall_s);
        Self {
            barrier: SyncBarrier::new(params.core.id, params.sync, now.mono_s),
            heartbeat_s,
            next_heartbeat_s: now.mono_s + heartbeat_s,
            next_round_due_s: first_due_s,
            next_round_due_wall_s: first_due_wall_s,
            waiting_since_s: now.mono_s,
            finishing: false,
            ready_at: None,
            own_published_s: now.wall_s,
            in_step_since: None,
            wake_s: now.mono_s,
        }
    }

    pub(super) fn barrier(&self) -> &SyncBarrier {
        &self.barrier
    }

    pub(super) fn wake_s(&self, _shared: &Shared) -> f64 {
        self.wake_s
    }

    /// The highest round a pose may carry at `now`. A robot in step with the swarm (it
    /// computed a round or jumped to the swarm's) at round `r` at time `t` knows the swarm
    /// was then at most one round ahead, and rounds come at most once a period (pacing),
    /// so: `r + 2` plus the rounds of `now - t` (with room for clocks 1000 ppm apart).
    /// Counted from the time it got in step, not from its current round: a robot frozen
    /// or cut off and dropped runs on behind the swarm, and must still see the swarm's
    /// rounds to jump back to them. One not in step yet (just started) cannot tell, and
    /// relies on the barrier's majority rule for its jump.
    pub(super) fn ceiling(&self, shared: &Shared, now: Now) -> RoundCeiling {
        const CLOCK_RATE_SLACK: f64 = 1e-3;
        let Some((round, since_s)) = self.in_step_since else {
            return RoundCeiling(u64::MAX);
        };
        let elapsed = (now.mono_s - since_s).max(0.0);
        let per_s = match shared.params.pacing {
            Pacing::RealTime => 1.0 / shared.params.retarget_period_s,
            Pacing::AsFastAsPossible => AFAP_ROUNDS_PER_S,
        };
        // Saturating float-to-int: an absurdly long wait allows every round.
        let more = (elapsed * per_s * (1.0 + CLOCK_RATE_SLACK)).ceil() as u64;
        RoundCeiling(round.max(self.barrier.round()).saturating_add(2).saturating_add(more))
    }

    /// Robot `id` left the neighbourhood: no longer a member (not a drop).
    pub(super) fn release(&mut self, id: u32) {
        self.barrier.release(id);
    }

    pub(super) fn on_screened(&mut self, now: Now, screened: Screened) {
        match screened {
            Screened::Pose { pose, previous } => {
                self.barrier.on_pose(pose, previous, now.mono_s);
            }
            Screened::Join { id, round } => self.barrier.on_join(id, round, now.mono_s),
            Screened::Leave { id, round } => self.barrier.on_leave(id, round),
            Screened::Reading(_) | Screened::LightTruth(_) | Screened::Beacon { .. } => {}
        }
    }

    pub(super) fn drive(&mut self, shared: &mut Shared, now: Now) {
        let mut decision = self.barrier.poll(now.mono_s);
        if let BarrierDecision::Jump { round } = decision {
            let from = shared.stamp;
            shared.event(|| NodeEvent::Jumped { from, to: round });
            shared.report.jumps += 1;
            shared.stamp = round;
            self.in_step_since = Some((round, now.mono_s));
            if shared.params.max_rounds.is_some_and(|m| round >= m) {
                self.finishing = true;
            }
            // The same body, re-stamped: there is no previous round to carry.
            shared.previous = None;
            shared.publish_join(now);
            self.own_published_s = shared.publish_pose(now);
            self.waiting_since_s = now.mono_s;
            self.ready_at = None;
            decision = self.barrier.poll(now.mono_s);
        }
        for d in self.barrier.take_dropped() {
            forget(shared, d.id);
            let drop = MemberDrop { id: d.id, reason: d.reason, at_round: self.barrier.round() };
            shared.report.dropped.push(drop);
            shared.event(|| NodeEvent::Dropped(drop));
        }
        let computed = !shared.report.timings.is_empty();
        let may_start = computed || shared.readings_ready(now);
        if matches!(decision, BarrierDecision::Proceed { .. }) && may_start && self.ready_at.is_none() {
            self.ready_at = Some(now);
        }
        let mut wake = self.next_heartbeat_s;
        match decision {
            BarrierDecision::Proceed { .. } if self.finishing => {
                shared.report.wall_time_s = now.mono_s - shared.started_at.mono_s;
                shared.stop(now, StopReason::MaxRounds);
                return;
            }
            BarrierDecision::Proceed { .. } if !may_start => wake = wake.min(shared.readings_deadline_s()),
            BarrierDecision::Proceed { round }
                if shared.params.pacing == Pacing::AsFastAsPossible
                    || now.mono_s >= self.next_round_due_s
                    || self.barrier.behind() =>
            {
                self.compute_round(shared, now, round);
                // Done something: the driver takes in what arrived and calls again now.
                self.wake_s = now.mono_s;
                return;
            }
            BarrierDecision::Proceed { .. } => wake = wake.min(self.next_round_due_s),
            BarrierDecision::Wait { until_s } => wake = wake.min(until_s),
            // A second jump in one poll needs new poses: wait for them.
            BarrierDecision::Jump { .. } => wake = now.mono_s,
        }
        if now.mono_s >= self.next_heartbeat_s {
            shared.publish_pose_again(now);
            self.next_heartbeat_s = now.mono_s + self.heartbeat_s;
            wake = wake.min(self.next_heartbeat_s);
        }
        self.wake_s = wake.max(now.mono_s + MIN_WAKE_S);
    }

    fn compute_round(&mut self, shared: &mut Shared, now: Now, round: u64) {
        let p = &shared.params;
        let (period, max_rounds) = (p.retarget_period_s, p.max_rounds);
        let ready = self.ready_at.take().unwrap_or(now);
        let wait_s = ready.mono_s - self.waiting_since_s;
        let finished = self.barrier.round();
        let poses = self.barrier.poses_for_next_round();
        // When the first pose of the finished round was sent: the same instant for every
        // robot, since they all hold the same poses when the barrier opens. A timestamp
        // from a skewed or lying clock moves the grid by at most a period.
        let first_sent_s = poses
            .iter()
            .filter(|q| q.stamp == finished)
            .map(|q| q.sent_at_s)
            .fold(self.own_published_s, f64::min)
            .clamp(now.wall_s - 2.0 * period, now.wall_s);
        shared.core.set_neighbours(poses);
        self.in_step_since.get_or_insert((self.barrier.round(), now.mono_s));
        let previous = shared.retarget_and_move(now, period, round);
        shared.stamp = self.barrier.advance(now.mono_s);
        shared.previous = Some(previous);
        self.own_published_s = shared.publish_pose(now);
        shared.report.substitutions = self.barrier.substitutions();
        shared.report.timings.push(RoundTiming {
            round: shared.stamp,
            ready_unix_ns: ready.wall_ns(),
            started_unix_ns: now.wall_ns(),
            published_unix_ns: now.wall_ns(),
            wait_s,
        });
        self.waiting_since_s = now.mono_s;
        self.next_heartbeat_s = now.mono_s + self.heartbeat_s;
        // Round k+1 (this one) was due on the first period boundary after the first
        // round-k pose was sent, so round k+2 is due one period later; a late round does
        // not shift the grid. Never less than a period after this round was due: a pose
        // stamped by a clock running behind falls just before the boundary its round was
        // computed on, and would otherwise make the next round due at once (a swarm of
        // clocks 20 ms apart ran 1.7 times the rate).
        let due_wall_s = (next_boundary_s(first_sent_s, period) + period).max(self.next_round_due_wall_s + period);
        self.next_round_due_wall_s = due_wall_s;
        self.next_round_due_s = now.mono_s + (due_wall_s - now.wall_s);
        if max_rounds.is_some_and(|m| shared.stamp >= m) {
            self.finishing = true;
        }
    }
}

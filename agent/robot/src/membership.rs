//! The sync-mode barrier and the membership it is built on, as a pure state machine.
//!
//! Round `k` is the round of the pose a robot last published: its round-0 pose is its
//! start position, its round-`k+1` pose is where it stands after the move computed from
//! round-`k` poses. **Round `k+1` starts for a robot when it holds round-`k` poses from
//! every live member.** Membership is learned from the bus only; time (`now_s`, seconds on
//! any monotonic clock) is an argument, and nothing here reads a clock or a transport.
//!
//! # Rules
//!
//! - **Who is a member.** Any other robot heard from (a Join or a pose). A member is
//!   *required* at the barrier for starting round `k+1` only once it has *entered* a round
//!   `<= k`. A robot enters at the round of the first Join or pose of it this robot hears
//!   whose round is at least this robot's own round; a Join or pose of an older round
//!   only proves it is alive (it is a joiner that has not caught up yet).
//! - **Ready.** A required member is ready for round `k+1` when a pose of round `>= k` of
//!   it is held. Poses of rounds `< k` are stale and ignored. Round `k` is used when held;
//!   if only round `k+1` is held (its round-`k` frame was lost) that one is used, so a lost
//!   frame never deadlocks the swarm.
//! - **Ahead and behind by one.** A live member is never more than one round ahead (it
//!   needed this robot's round-`k` pose to publish `k+1`), so per member the poses of the
//!   last two rounds, `k` and `k+1`, are kept; advancing to `k+1` discards round `k`.
//! - **Silent members are dropped.** A member not heard for more than
//!   [`BarrierParams::peer_timeout_s`] is dropped, so a dead robot stalls the swarm for at
//!   most that long. A waiting robot must therefore re-publish its pose (a heartbeat) more
//!   often than the timeout; the runtime does it every quarter timeout.
//! - **Leave.** A Leave of round `L` drops the member as soon as this robot's own round
//!   passes `L` (at once if it already has: its last pose, of round `L`, is still used for
//!   round `L+1`). Poses of rounds `<= L` arriving after it (another topic, another order)
//!   do not bring it back; a Join of a later round does.
//! - **Joining mid-run.** A robot starts at round 0 and announces Join(0). Hearing a pose of
//!   round `r >= k + 2` (further ahead than a live member can be) means this robot is not in
//!   step with the swarm: it just joined, or it was dropped after a stall. It *jumps* to
//!   round `r`: it re-publishes its current pose stamped `r` with a Join(`r`)
//!   ([`PoseVerdict::Jumped`]) and enters at the next round, `r + 1`, the first one it
//!   computes. Jumping to `r` and not beyond matters: members one round behind (at `r - 1`,
//!   legal) then see a pose one round ahead, not two, and do not jump in turn. The robots
//!   at `r` take the Join(`r`) in and require the joiner's (held) round-`r` pose for
//!   `r + 1`; those at `r - 1` require it from `r + 1` on. A lag of exactly one round needs
//!   no jump: the robot holds the others' newer poses, so it proceeds at once and catches
//!   up by computing.
//! - **Start quorum.** Before its first round a robot waits until it knows
//!   [`BarrierParams::start_quorum`] robots (itself included) or until
//!   [`BarrierParams::start_timeout_s`] has passed since it was created, so the first
//!   robot up does not run the swarm's rounds alone.

use std::collections::BTreeMap;

use crate::core::NeighbourPose;

/// Parameters of the barrier.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarrierParams {
    /// A member not heard for longer than this is dropped, seconds (> 0).
    pub peer_timeout_s: f64,
    /// Robots, this one included, to know before the first round (1 = do not wait).
    pub start_quorum: usize,
    /// Longest wait for the quorum, seconds from creation.
    pub start_timeout_s: f64,
}

impl Default for BarrierParams {
    /// Timeout 1 s, no quorum, 10 s start timeout.
    fn default() -> Self {
        Self { peer_timeout_s: 1.0, start_quorum: 1, start_timeout_s: 10.0 }
    }
}

/// What the driver should do now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BarrierDecision {
    /// Every required member is ready: compute and publish round `round` (own round + 1).
    Proceed {
        /// The round to compute.
        round: u64,
    },
    /// Wait for poses; nothing changes by itself before `until_s` (the earliest time a
    /// member may be dropped or the start timeout fires).
    Wait {
        /// Seconds on the caller's clock; call [`SyncBarrier::poll`] again then at the latest.
        until_s: f64,
    },
}

/// What a pose did to the barrier.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseVerdict {
    /// Kept for the current or the next round.
    Held,
    /// Older than the current round (or this robot's own, or from a robot that left):
    /// ignored apart from proving the sender alive.
    Stale,
    /// The swarm is at least two rounds ahead: this robot jumped to `round` and must
    /// re-publish its pose stamped `round` with a Join of `round`.
    Jumped {
        /// The new own round.
        round: u64,
    },
}

/// Why a member left the membership.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// Silent past the peer timeout.
    Silent,
    /// It announced a Leave.
    Left,
}

/// A member that left the membership.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dropped {
    /// Its id.
    pub id: u32,
    /// Why.
    pub reason: DropReason,
}

#[derive(Debug, Clone)]
struct Member {
    last_heard_s: f64,
    entered: Option<u64>,
    left_after: Option<u64>,
    poses: BTreeMap<u64, NeighbourPose>,
}

/// The sync barrier of one robot (see the module docs for the rules).
#[derive(Debug, Clone)]
pub struct SyncBarrier {
    me: u32,
    params: BarrierParams,
    round: u64,
    started: bool,
    start_deadline_s: f64,
    members: BTreeMap<u32, Member>,
    departed: BTreeMap<u32, u64>,
    dropped: Vec<Dropped>,
}

impl SyncBarrier {
    /// The barrier of robot `me` at round 0, created at `now_s`.
    pub fn new(me: u32, params: BarrierParams, now_s: f64) -> Self {
        Self {
            me,
            params,
            round: 0,
            started: params.start_quorum <= 1,
            start_deadline_s: now_s + params.start_timeout_s,
            members: BTreeMap::new(),
            departed: BTreeMap::new(),
            dropped: Vec::new(),
        }
    }

    /// This robot's round: the round of the pose it last published.
    pub fn round(&self) -> u64 {
        self.round
    }

    /// The ids of the current members (required or not), ascending.
    pub fn members(&self) -> Vec<u32> {
        self.members.keys().copied().collect()
    }

    /// The members required for the next round, ascending.
    pub fn required_members(&self) -> Vec<u32> {
        self.members.iter().filter(|(_, m)| self.is_required(m)).map(|(id, _)| *id).collect()
    }

    /// Members dropped since the last call, in the order they were dropped (so the
    /// driver can forget their poses).
    pub fn take_dropped(&mut self) -> Vec<Dropped> {
        std::mem::take(&mut self.dropped)
    }

    fn is_required(&self, m: &Member) -> bool {
        m.entered.is_some_and(|e| e <= self.round)
    }

    fn member(&mut self, id: u32, now_s: f64) -> &mut Member {
        let m = self.members.entry(id).or_insert_with(|| Member {
            last_heard_s: now_s,
            entered: None,
            left_after: None,
            poses: BTreeMap::new(),
        });
        m.last_heard_s = m.last_heard_s.max(now_s);
        m
    }

    fn enter_if_current(&mut self, id: u32, round: u64, now_s: f64) {
        let own = self.round;
        let m = self.member(id, now_s);
        if m.entered.is_none() && round >= own {
            m.entered = Some(round);
        }
    }

    /// A Join of robot `id` for round `round`, heard at `now_s`.
    pub fn on_join(&mut self, id: u32, round: u64, now_s: f64) {
        if id == self.me {
            return;
        }
        if let Some(&left) = self.departed.get(&id)
            && !self.members.contains_key(&id)
        {
            if round <= left {
                return;
            }
            self.departed.remove(&id);
        }
        self.enter_if_current(id, round, now_s);
    }

    /// A Leave of robot `id` after its round `last_round`.
    pub fn on_leave(&mut self, id: u32, last_round: u64) {
        if id == self.me {
            return;
        }
        self.departed.insert(id, last_round);
        if let Some(m) = self.members.get_mut(&id) {
            m.left_after = Some(last_round);
        }
        self.drop_left();
    }

    fn drop_left(&mut self) {
        let own = self.round;
        let gone: Vec<u32> =
            self.members.iter().filter(|(_, m)| m.left_after.is_some_and(|l| l < own)).map(|(id, _)| *id).collect();
        for id in gone {
            self.members.remove(&id);
            self.dropped.push(Dropped { id, reason: DropReason::Left });
        }
    }

    /// A pose heard at `now_s`; its `stamp` is the sender's round.
    pub fn on_pose(&mut self, pose: NeighbourPose, now_s: f64) -> PoseVerdict {
        let (id, round) = (pose.id, pose.stamp);
        if id == self.me {
            return PoseVerdict::Stale;
        }
        if let Some(&left) = self.departed.get(&id)
            && !self.members.contains_key(&id)
        {
            if round <= left {
                return PoseVerdict::Stale;
            }
            self.departed.remove(&id);
        }
        if round >= self.round + 2 {
            let to = round;
            self.jump(to);
            self.enter_if_current(id, round, now_s);
            self.member(id, now_s).poses.insert(round, pose);
            return PoseVerdict::Jumped { round: to };
        }
        self.enter_if_current(id, round, now_s);
        if round < self.round {
            return PoseVerdict::Stale;
        }
        self.member(id, now_s).poses.insert(round, pose);
        PoseVerdict::Held
    }

    fn jump(&mut self, to: u64) {
        self.round = to;
        self.started = true;
        for m in self.members.values_mut() {
            m.poses.retain(|&r, _| r >= to);
        }
    }

    /// Drops silent members and tells whether round `round() + 1` can start.
    pub fn poll(&mut self, now_s: f64) -> BarrierDecision {
        let timeout = self.params.peer_timeout_s;
        let silent: Vec<u32> =
            self.members.iter().filter(|(_, m)| now_s - m.last_heard_s > timeout).map(|(id, _)| *id).collect();
        for id in silent {
            self.members.remove(&id);
            self.dropped.push(Dropped { id, reason: DropReason::Silent });
        }
        let mut until_s = f64::INFINITY;
        if !self.started {
            if self.members.len() + 1 >= self.params.start_quorum || now_s >= self.start_deadline_s {
                self.started = true;
            } else {
                until_s = self.start_deadline_s;
                for m in self.members.values() {
                    until_s = until_s.min(m.last_heard_s + timeout);
                }
                return BarrierDecision::Wait { until_s };
            }
        }
        let own = self.round;
        for m in self.members.values() {
            if self.is_required(m) && m.poses.range(own..).next().is_none() {
                until_s = until_s.min(m.last_heard_s + timeout);
            }
        }
        if until_s.is_finite() {
            BarrierDecision::Wait { until_s }
        } else {
            BarrierDecision::Proceed { round: own + 1 }
        }
    }

    /// The poses to compute the next round from: per member holding one of round `>=`
    /// the own round, the oldest such (round `k` if held, else `k + 1`), by id. Includes
    /// members that are alive but not yet required, when they already hold a current pose.
    pub fn poses_for_next_round(&self) -> Vec<NeighbourPose> {
        self.members.values().filter_map(|m| m.poses.range(self.round..).next().map(|(_, p)| *p)).collect()
    }

    /// Marks round `round() + 1` as computed and published: the own round advances and
    /// the poses of the finished round are discarded. Returns the new round.
    pub fn advance(&mut self) -> u64 {
        self.round += 1;
        let own = self.round;
        for m in self.members.values_mut() {
            m.poses.retain(|&r, _| r >= own);
        }
        self.drop_left();
        own
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Point, Vector};

    fn pose(id: u32, round: u64) -> NeighbourPose {
        NeighbourPose {
            id,
            position: Point::new(0.1 * f64::from(id), 0.5),
            velocity: Vector::zeros(),
            stamp: round,
            sent_at_s: 0.0,
        }
    }

    fn params() -> BarrierParams {
        BarrierParams { peer_timeout_s: 1.0, start_quorum: 1, start_timeout_s: 10.0 }
    }

    /// Robot 0 with members 1 and 2 that joined at round 0.
    fn three() -> SyncBarrier {
        let mut b = SyncBarrier::new(0, params(), 0.0);
        b.on_join(1, 0, 0.0);
        b.on_join(2, 0, 0.0);
        b
    }

    #[test]
    fn all_members_heard_proceeds() {
        let mut b = three();
        assert!(matches!(b.poll(0.1), BarrierDecision::Wait { .. }));
        assert_eq!(b.on_pose(pose(1, 0), 0.1), PoseVerdict::Held);
        assert!(matches!(b.poll(0.1), BarrierDecision::Wait { .. }));
        b.on_pose(pose(2, 0), 0.2);
        assert_eq!(b.poll(0.2), BarrierDecision::Proceed { round: 1 });
        let ids: Vec<u32> = b.poses_for_next_round().iter().map(|p| p.id).collect();
        assert_eq!(ids, vec![1, 2]);
        assert_eq!(b.advance(), 1);
        // Round 1 needs round-1 poses again.
        assert!(matches!(b.poll(0.3), BarrierDecision::Wait { .. }));
    }

    #[test]
    fn alone_proceeds_at_once() {
        let mut b = SyncBarrier::new(0, params(), 0.0);
        assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    }

    #[test]
    fn one_silent_member_waits_then_is_dropped_after_the_timeout() {
        let mut b = three();
        b.on_pose(pose(1, 0), 0.5);
        // Robot 2 was last heard (its Join) at 0.0: it may be dropped at 0.0 + 1.0.
        assert_eq!(b.poll(0.6), BarrierDecision::Wait { until_s: 1.0 });
        assert_eq!(b.poll(1.0), BarrierDecision::Wait { until_s: 1.0 }, "not past the timeout yet");
        // Robot 1 keeps heartbeating its round-0 pose; only robot 2 is silent.
        b.on_pose(pose(1, 0), 0.9);
        assert_eq!(b.poll(1.01), BarrierDecision::Proceed { round: 1 });
        assert_eq!(b.take_dropped(), vec![Dropped { id: 2, reason: DropReason::Silent }]);
        assert_eq!(b.members(), vec![1]);
        assert!(b.take_dropped().is_empty(), "reported once");
    }

    #[test]
    fn leave_drops_at_once() {
        let mut b = three();
        b.on_pose(pose(1, 0), 0.1);
        b.on_leave(2, 0);
        // Robot 2's last round (0) is not past the own round (0): its pose is still
        // wanted for round 1, so it is not dropped yet; it has none, and...
        assert!(b.take_dropped().is_empty());
        // ...a Leave after round L with the own round > L drops immediately.
        let mut c = three();
        c.on_pose(pose(1, 0), 0.1);
        c.on_pose(pose(2, 0), 0.1);
        assert_eq!(c.poll(0.1), BarrierDecision::Proceed { round: 1 });
        c.advance();
        c.on_pose(pose(1, 1), 0.2);
        c.on_leave(2, 0);
        assert_eq!(c.take_dropped(), vec![Dropped { id: 2, reason: DropReason::Left }]);
        assert_eq!(c.poll(0.2), BarrierDecision::Proceed { round: 2 });
        // A late pose of the leaver's last round does not bring it back.
        assert_eq!(c.on_pose(pose(2, 0), 0.3), PoseVerdict::Stale);
        assert_eq!(c.members(), vec![1]);
    }

    #[test]
    fn leave_of_the_current_round_keeps_its_last_pose_for_the_next_round() {
        let mut b = three();
        b.on_pose(pose(1, 0), 0.1);
        b.on_pose(pose(2, 0), 0.1);
        b.on_leave(2, 0);
        assert_eq!(b.poll(0.1), BarrierDecision::Proceed { round: 1 });
        assert_eq!(b.poses_for_next_round().len(), 2, "the leaver's round-0 pose is used for round 1");
        b.advance();
        assert_eq!(b.take_dropped(), vec![Dropped { id: 2, reason: DropReason::Left }]);
    }

    #[test]
    fn a_last_pose_arriving_after_the_leave_still_counts() {
        // Membership and pose topics are not ordered with each other: the Leave of the
        // last round can overtake that round's pose.
        let mut b = three();
        b.on_pose(pose(1, 0), 0.1);
        b.on_leave(2, 0);
        assert_eq!(b.on_pose(pose(2, 0), 0.1), PoseVerdict::Held);
        assert_eq!(b.poll(0.1), BarrierDecision::Proceed { round: 1 });
    }

    #[test]
    fn joiner_enters_at_the_next_round() {
        // Robots 0 and 1 are at round 5; robot 3 starts and says Join(0), pose round 0.
        let mut b = SyncBarrier::new(0, params(), 0.0);
        b.on_join(1, 0, 0.0);
        for k in 0..5 {
            b.on_pose(pose(1, k), 0.0);
            assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: k + 1 });
            b.advance();
        }
        b.on_join(3, 0, 0.1);
        assert_eq!(b.on_pose(pose(3, 0), 0.1), PoseVerdict::Stale);
        assert_eq!(b.required_members(), vec![1], "an old join does not hold the swarm up");
        // The joiner hears a round-5 pose and jumps to round 5: round 6 is its first.
        let mut j = SyncBarrier::new(3, params(), 0.1);
        assert_eq!(j.on_pose(pose(1, 5), 0.1), PoseVerdict::Jumped { round: 5 });
        assert_eq!(j.round(), 5);
        assert_eq!(j.poll(0.1), BarrierDecision::Proceed { round: 6 }, "it holds robot 1's round-5 pose");
        // Robot 0 (at round 5) hears Join(5) and the re-stamped pose: it takes the joiner in
        // and has its round-5 pose, so round 6 is not held up.
        b.on_join(3, 5, 0.2);
        b.on_pose(pose(3, 5), 0.2);
        assert_eq!(b.required_members(), vec![1, 3]);
        b.on_pose(pose(1, 5), 0.2);
        assert_eq!(b.poll(0.2), BarrierDecision::Proceed { round: 6 });
        let ids: Vec<u32> = b.poses_for_next_round().iter().map(|p| p.id).collect();
        assert_eq!(ids, vec![1, 3], "round 6 is computed with the joiner in it");
    }

    #[test]
    fn a_joiner_does_not_make_a_member_one_round_behind_jump() {
        // Robot 1 is at round 5, robot 0 one behind at 4 (legal). The joiner hears robot 1
        // and jumps to 5; robot 0 sees a round-5 pose: one ahead, no jump.
        let mut j = SyncBarrier::new(3, params(), 0.0);
        assert_eq!(j.on_pose(pose(1, 5), 0.0), PoseVerdict::Jumped { round: 5 });
        let mut b = SyncBarrier::new(0, params(), 0.0);
        b.on_join(1, 0, 0.0);
        for k in 0..4 {
            b.on_pose(pose(1, k), 0.0);
            assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: k + 1 });
            b.advance();
        }
        b.on_join(3, 5, 0.1);
        assert_eq!(b.on_pose(pose(3, 5), 0.1), PoseVerdict::Held);
        assert_eq!(b.round(), 4);
        assert_eq!(b.required_members(), vec![1], "the joiner is required from round 5 on");
    }

    #[test]
    fn stale_rounds_are_ignored() {
        let mut b = SyncBarrier::new(0, params(), 0.0);
        b.on_join(1, 0, 0.0);
        b.on_pose(pose(1, 0), 0.0);
        assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
        b.advance();
        // A round-0 pose (a duplicate or a heartbeat that crossed) does not open round 2.
        assert_eq!(b.on_pose(pose(1, 0), 0.1), PoseVerdict::Stale);
        assert!(matches!(b.poll(0.1), BarrierDecision::Wait { .. }));
        // Its own poses are ignored too.
        assert_eq!(b.on_pose(pose(0, 1), 0.1), PoseVerdict::Stale);
    }

    #[test]
    fn a_member_one_round_ahead_is_kept_for_the_next_round() {
        let mut b = SyncBarrier::new(0, params(), 0.0);
        b.on_join(1, 0, 0.0);
        b.on_pose(pose(1, 0), 0.0);
        b.on_pose(pose(1, 1), 0.0);
        assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
        assert_eq!(b.poses_for_next_round()[0].stamp, 0, "round 1 is computed from round-0 poses");
        b.advance();
        assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 2 }, "its round-1 pose was kept");
    }

    #[test]
    fn a_lost_frame_is_replaced_by_the_next_round() {
        // Round-0 pose of robot 1 lost; its round-1 pose is used instead.
        let mut b = SyncBarrier::new(0, params(), 0.0);
        b.on_join(1, 0, 0.0);
        b.on_pose(pose(1, 1), 0.0);
        assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
        assert_eq!(b.poses_for_next_round()[0].stamp, 1);
    }

    #[test]
    fn first_round_waits_for_the_quorum_or_its_timeout() {
        let p = BarrierParams { start_quorum: 3, start_timeout_s: 2.0, ..params() };
        let mut b = SyncBarrier::new(0, p, 0.0);
        assert_eq!(b.poll(0.0), BarrierDecision::Wait { until_s: 2.0 });
        b.on_join(1, 0, 0.5);
        b.on_pose(pose(1, 0), 0.5);
        assert_eq!(b.poll(0.5), BarrierDecision::Wait { until_s: 1.5 }, "robot 1 may go silent first");
        b.on_join(2, 0, 0.6);
        b.on_pose(pose(2, 0), 0.6);
        assert_eq!(b.poll(0.6), BarrierDecision::Proceed { round: 1 });
        // Alone, the start timeout opens the first round.
        let mut c = SyncBarrier::new(0, p, 0.0);
        assert_eq!(c.poll(2.0), BarrierDecision::Proceed { round: 1 });
    }
}

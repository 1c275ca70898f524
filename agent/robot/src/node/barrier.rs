//! The sync-mode barrier and the membership it is built on, as a pure state machine.
//!
//! Round `k` is the round of the pose a robot last published: its round-0 pose is its
//! start position, its round-`k+1` pose is where it stands after the move computed from
//! round-`k` poses. **Round `k+1` starts for a robot when it holds round-`k` poses from
//! every required member.** Membership is learned from the bus only (from messages the
//! trust screen accepted); time (`now_s`, seconds on a monotonic clock) is an argument.
//!
//! # Rules
//!
//! - **Who is a member.** Any other robot heard from (a pose or a Join). A Join only
//!   proves the sender alive: a member becomes *required* only by a pose. A member that
//!   was never dropped enters at the round of its first pose whose round is at least this
//!   robot's round minus one (one behind: it is catching up, so this robot waits for its
//!   pose of the current round); a dropped member re-enters only with a pose of at least
//!   this robot's round. A member is required for round `k+1` once it has entered a round
//!   `<= k`. A pose of an older round only proves the sender alive (a joiner that has
//!   not caught up yet).
//! - **Ready.** A required member is ready for round `k+1` when its round-`k` pose is
//!   held. Every pose frame also carries the sender's pose of the round before, so one
//!   frame of round `k+1` gives round `k` as well: a lost frame does not change what is
//!   computed. Only a member whose round-`k+1` frame carries no previous pose (it jumped
//!   there) has its round-`k+1` pose used instead ([`SyncBarrier::substitutions`]).
//! - **Ahead and behind by one.** A live member is never more than one round ahead (it
//!   needed this robot's round-`k` pose to publish `k+1`), so per member the poses of the
//!   rounds `k` and `k+1` are kept; advancing to `k+1` discards round `k`. A robot that
//!   holds a member's pose of round `k+1` is behind and computes at once
//!   ([`SyncBarrier::behind`]), without waiting for its pacing.
//! - **Silent and stalled members are dropped.** A member not heard for
//!   [`BarrierParams::peer_timeout_s`] is dropped as silent; a required member heard (it
//!   heartbeats) but not ready that long after this robot entered its round (longer for
//!   one starting or behind, below) is dropped as stalled. A dead robot so holds the
//!   swarm up for at most the peer timeout, a stuck one for at most that after its
//!   stall timeout.
//!   A member that has not computed a round yet (its poses are of round 0) is starting:
//!   it waits for its own start quorum and readings, so it is dropped as stalled only
//!   after [`BarrierParams::start_timeout_s`] (with a local barrier, neighbours' quorums
//!   differ, so neighbours start at different times). A member whose latest round is
//!   behind this robot's is waiting on members of its own: a robot that holds a pose of
//!   a later round computes as soon as its barrier opens, pacing or not, so only its
//!   barrier can hold it. Its wait ends when its own members are ready or dropped, by
//!   these same rules, and began no later than this robot's round (this robot needed
//!   its pose of the round before), so it is dropped as stalled only after the start
//!   timeout plus the peer timeout. With a local barrier such waits chain: a robot
//!   waits on a neighbour that waits on a starting or dead robot this one does not
//!   hear. A waiting robot re-publishes its pose (a heartbeat) every quarter timeout.
//! - **Leave.** A Leave of round `L` drops the member as soon as this robot's own round
//!   passes `L` (at once if it already has: its last pose, of round `L`, is still used for
//!   round `L+1`). Poses of rounds `<= L` arriving after it do not bring it back; a pose
//!   of a later round does.
//! - **Joining mid-run.** A robot starts at round 0 and announces Join(0). When at least
//!   half its members (rounding up) are two or more rounds ahead of it (further than a
//!   live member can be), it is not in step with the swarm: it just joined, or it was
//!   frozen or cut off and dropped. It *jumps* to the round `r` of the least advanced of
//!   that half ([`BarrierDecision::Jump`]): it re-publishes its current pose stamped `r`
//!   with a Join(`r`) and enters at the next round, `r + 1`, the first one it computes.
//!   One robot alone cannot make a swarm jump (it is never half of anyone's members in a
//!   swarm of three or more), and the trust screen bounds `r` by what the run can have
//!   reached. Jumping to that round and not beyond matters: members one round behind it
//!   then see a pose one round ahead, not two.
//! - **Start quorum.** Before its first round a robot waits until it holds a pose of
//!   [`BarrierParams::start_quorum`] robots (itself included) or until
//!   [`BarrierParams::start_timeout_s`] has passed since it was created, so the first
//!   robot up does not run the swarm's rounds alone. Until then it judges no silence
//!   (there is no round a member could hold up): a member heard once counts for the
//!   quorum however late its next frame comes, and its silence counts from the start, so
//!   it has a peer timeout from there to send its round-1 pose (round 1 uses its start
//!   pose).
//!
//! # What the barrier guarantees
//!
//! Every robot publishes exactly one pose per round (heartbeats repeat it unchanged), so
//! "robot `m`'s round-`k` pose" is one value. Two robots that compute round `k+1` use the
//! same round-`k` pose of every member both use, save the substitutions counted above.
//! While no robot joins, leaves, stalls or is dropped, every robot computes round `k+1`
//! from the round-`k` poses of all the others: the result equals a global barrier's.

use std::collections::{BTreeMap, BTreeSet};

use crate::core::NeighbourPose;

/// Parameters of the barrier.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarrierParams {
    /// A member silent this long is dropped, seconds (> 0); a required one heard but not
    /// ready this long (longer while it starts or waits one round behind) too.
    pub peer_timeout_s: f64,
    /// Robots, this one included, to know before the first round (1 = do not wait).
    pub start_quorum: usize,
    /// Longest wait for the quorum, seconds from creation.
    pub start_timeout_s: f64,
}

impl BarrierParams {
    /// How often a robot says it is alive while it waits, seconds: it re-publishes its
    /// pose (a heartbeat) every quarter of the peer timeout, so a member is dropped only
    /// after four of its heartbeats in a row did not come.
    #[must_use]
    pub fn heartbeat_s(&self) -> f64 {
        self.peer_timeout_s / 4.0
    }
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
    /// The swarm is at least two rounds ahead: this robot has jumped to `round` and must
    /// re-publish its pose stamped `round` with a Join of `round`.
    Jump {
        /// The new own round.
        round: u64,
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
}

/// Why a member left the membership.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DropReason {
    /// Silent past the peer timeout.
    Silent,
    /// Heard, but required and not ready past its stall timeout (the peer timeout, or
    /// longer while it starts or waits one round behind: see the module docs).
    Stalled,
    /// It announced a Leave.
    Left,
    /// Async: its latest pose is older than the max pose age.
    TooOld,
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
    /// When it was last heard, or the start if later: its silence counts from here.
    last_heard_s: f64,
    /// The highest round heard from it (held or not).
    latest_round: Option<u64>,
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
    round_started_s: f64,
    started: bool,
    start_deadline_s: f64,
    members: BTreeMap<u32, Member>,
    departed: BTreeMap<u32, u64>,
    dropped_before: BTreeMap<u32, u64>,
    dropped: Vec<Dropped>,
    substitutions: u64,
    /// Kept as the members change, so that a poll (at every pose heard) reads only the
    /// members it waits on, not every member: see [`Tally`].
    tally: Tally,
}

/// What [`SyncBarrier::poll`] would otherwise count over every member.
#[derive(Debug, Clone, Default, PartialEq)]
struct Tally {
    /// The required members without a usable pose, the ones the barrier waits on, each
    /// with when it is dropped if nothing changes (silent, or stalled once the barrier
    /// has started): the earlier of `last_heard + timeout` and the stall deadline.
    waiting_on: BTreeMap<u32, f64>,
    /// The same deadlines, earliest first (as [`time_key`]s).
    deadlines: BTreeSet<(u64, u32)>,
    /// Members by the highest round heard from them (members heard of no round aside).
    latest_rounds: BTreeMap<u64, usize>,
    /// No member falls silent before this (a lower bound: last heard plus the timeout).
    silent_from_s: f64,
}

impl SyncBarrier {
    /// The barrier of robot `me` at round 0, created at `now_s`.
    pub fn new(me: u32, params: BarrierParams, now_s: f64) -> Self {
        Self {
            me,
            params,
            round: 0,
            round_started_s: now_s,
            started: params.start_quorum <= 1,
            start_deadline_s: now_s + params.start_timeout_s,
            members: BTreeMap::new(),
            departed: BTreeMap::new(),
            dropped_before: BTreeMap::new(),
            dropped: Vec::new(),
            substitutions: 0,
            tally: Tally { silent_from_s: f64::INFINITY, ..Tally::default() },
        }
    }

    /// This robot's round: the round of the pose it last published.
    pub fn round(&self) -> u64 {
        self.round
    }

    /// When this robot entered its round (seconds on the caller's clock).
    pub fn round_started_s(&self) -> f64 {
        self.round_started_s
    }

    /// The ids of the current members (required or not), ascending.
    pub fn members(&self) -> Vec<u32> {
        self.members.keys().copied().collect()
    }

    /// The members required for the next round, ascending.
    pub fn required_members(&self) -> Vec<u32> {
        self.members.iter().filter(|(_, m)| self.is_required(m)).map(|(id, _)| *id).collect()
    }

    /// Rounds computed with a member's next-round pose because its frame of the round
    /// carried no previous pose (it had jumped there).
    pub fn substitutions(&self) -> u64 {
        self.substitutions
    }

    /// Members dropped since the last call, in the order they were dropped (so the
    /// driver can forget their poses).
    pub fn take_dropped(&mut self) -> Vec<Dropped> {
        std::mem::take(&mut self.dropped)
    }

    fn is_required(&self, m: &Member) -> bool {
        m.entered.is_some_and(|e| e <= self.round)
    }

    /// The pose of `m` the next round can be computed from: of the own round, else of
    /// the round after (a substitution). A pose two or more rounds ahead is no stand-in
    /// for either: the round would be computed with where the member is rounds later.
    fn usable(m: &Member, own: u64) -> Option<&NeighbourPose> {
        // Two lookups, not a range: the barrier asks this of every member at every poll.
        m.poses.get(&own).or_else(|| own.checked_add(1).and_then(|next| m.poses.get(&next)))
    }

    /// How long a required member may be heard but not ready before it is dropped as
    /// stalled, from when this robot entered its round (see the module docs): the start
    /// timeout for a member that has not computed a round yet (its latest pose is of
    /// round 0), which waits for its own start quorum and readings; that plus the peer
    /// timeout for a member behind this robot's round, which waits on members of its own
    /// (a robot behind computes as soon as its barrier opens); the peer timeout for one
    /// that has left the round this robot needs.
    fn stall_timeout_s(&self, m: &Member) -> f64 {
        let (peer, start) = (self.params.peer_timeout_s, self.params.start_timeout_s);
        match m.latest_round {
            Some(0) => peer.max(start),
            Some(r) if r + 1 == self.round => peer.max(start) + peer,
            _ => peer,
        }
    }

    fn member(&mut self, id: u32, now_s: f64) -> &mut Member {
        if !self.members.contains_key(&id) {
            self.tally.silent_from_s = self.tally.silent_from_s.min(now_s + self.params.peer_timeout_s);
        }
        let m = self.members.entry(id).or_insert_with(|| Member {
            last_heard_s: now_s,
            latest_round: None,
            entered: None,
            left_after: None,
            poses: BTreeMap::new(),
        });
        m.last_heard_s = m.last_heard_s.max(now_s);
        m
    }

    /// The member enters at `round` if it is in step: at least the own round, or one
    /// behind for a member never dropped (see the module docs).
    fn enter_if_in_step(&mut self, id: u32, round: u64, now_s: f64) {
        let own = self.round;
        let in_step = round >= own || (round.saturating_add(1) == own && !self.dropped_before.contains_key(&id));
        let m = self.member(id, now_s);
        if m.entered.is_none() && in_step {
            m.entered = Some(round.max(own));
        }
    }

    /// A Join of robot `id` for round `round`, heard at `now_s`: it proves the robot
    /// alive, and a Join of a round after its Leave takes it back.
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
        self.member(id, now_s);
        // Heard: a member waited on is dropped later.
        self.recount(id);
    }

    /// Robot `id` is no longer heard (it left this robot's neighbourhood): it stops
    /// being a member at once. Not a drop: it may come back as a member never dropped.
    pub fn release(&mut self, id: u32) {
        self.remove_member(id);
    }

    /// Takes member `id` out, and out of the tally.
    fn remove_member(&mut self, id: u32) {
        if let Some(m) = self.members.remove(&id) {
            if let Some(d) = self.tally.waiting_on.remove(&id) {
                self.tally.deadlines.remove(&(time_key(d), id));
            }
            if let Some(l) = m.latest_round {
                Self::uncount_round(&mut self.tally.latest_rounds, l);
            }
        }
    }

    fn uncount_round(latest_rounds: &mut BTreeMap<u64, usize>, round: u64) {
        if let std::collections::btree_map::Entry::Occupied(mut e) = latest_rounds.entry(round) {
            *e.get_mut() -= 1;
            if *e.get() == 0 {
                e.remove();
            }
        }
    }

    /// Whether the barrier waits on member `id` (required, no usable pose), as the
    /// tally has it after the member changed.
    fn recount(&mut self, id: u32) {
        let deadline = self.members.get(&id).and_then(|m| self.waiting_deadline_s(m));
        let Tally { waiting_on, deadlines, .. } = &mut self.tally;
        if let Some(old) = waiting_on.remove(&id) {
            deadlines.remove(&(time_key(old), id));
        }
        if let Some(d) = deadline {
            waiting_on.insert(id, d);
            deadlines.insert((time_key(d), id));
        }
    }

    /// When member `m` is dropped if nothing changes, if the barrier waits on it.
    fn waiting_deadline_s(&self, m: &Member) -> Option<f64> {
        (self.is_required(m) && Self::usable(m, self.round).is_none()).then(|| {
            let stall_s = self.round_started_s + self.stall_timeout_s(m);
            (m.last_heard_s + self.params.peer_timeout_s).min(stall_s)
        })
    }

    /// The members the barrier waits on and their deadlines, counted from every member.
    fn counted_waiting(&self) -> (BTreeMap<u32, f64>, BTreeSet<(u64, u32)>) {
        let waiting_on: BTreeMap<u32, f64> =
            self.members.iter().filter_map(|(id, m)| Some((*id, self.waiting_deadline_s(m)?))).collect();
        let deadlines = waiting_on.iter().map(|(&id, &d)| (time_key(d), id)).collect();
        (waiting_on, deadlines)
    }

    /// The members the barrier waits on, counted afresh (the own round changed).
    fn recount_all(&mut self) {
        (self.tally.waiting_on, self.tally.deadlines) = self.counted_waiting();
    }

    /// The tally counted from every member (what it must equal).
    #[cfg(debug_assertions)]
    fn counted_tally(&self) -> Tally {
        let mut latest_rounds = BTreeMap::new();
        for r in self.members.values().filter_map(|m| m.latest_round) {
            *latest_rounds.entry(r).or_insert(0) += 1;
        }
        let (waiting_on, deadlines) = self.counted_waiting();
        Tally { waiting_on, deadlines, latest_rounds, silent_from_s: self.tally.silent_from_s }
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
            self.drop_member(id, DropReason::Left);
        }
    }

    fn drop_member(&mut self, id: u32, reason: DropReason) {
        self.remove_member(id);
        self.dropped_before.insert(id, self.round);
        self.dropped.push(Dropped { id, reason });
    }

    /// A pose heard at `now_s`; its `stamp` is the sender's round. `previous` is the
    /// sender's pose of the round before, when the frame carries it.
    pub fn on_pose(&mut self, pose: NeighbourPose, previous: Option<NeighbourPose>, now_s: f64) -> PoseVerdict {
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
        let m = self.member(id, now_s);
        let before = m.latest_round;
        m.latest_round = Some(before.map_or(round, |l| l.max(round)));
        let after = m.latest_round;
        if before != after {
            if let Some(l) = before {
                Self::uncount_round(&mut self.tally.latest_rounds, l);
            }
            *self.tally.latest_rounds.entry(round).or_insert(0) += 1;
        }
        self.enter_if_in_step(id, round, now_s);
        if round < self.round {
            self.recount(id);
            return PoseVerdict::Stale;
        }
        let own = self.round;
        let m = self.member(id, now_s);
        m.poses.insert(round, pose);
        if let Some(prev) = previous
            && prev.stamp >= own
        {
            m.poses.entry(prev.stamp).or_insert(prev);
        }
        self.recount(id);
        PoseVerdict::Held
    }

    /// The round to jump to, if at least half the members (rounding up) are two or more
    /// rounds ahead: the least advanced of them.
    fn jump_target(&self) -> Option<u64> {
        let half = self.members.len().div_ceil(2);
        let two_ahead = self.round.checked_add(2)?;
        // The half-th highest latest round, from the members counted by latest round.
        let mut seen = 0;
        for (&r, &n) in self.tally.latest_rounds.iter().rev() {
            if r < two_ahead {
                return None;
            }
            seen += n;
            if seen >= half {
                return (half > 0).then_some(r);
            }
        }
        None
    }

    fn jump(&mut self, to: u64, now_s: f64) {
        self.round = to;
        self.round_started_s = now_s;
        self.started = true;
        for m in self.members.values_mut() {
            m.poses.retain(|&r, _| r >= to);
        }
        self.recount_all();
    }

    /// Whether a member holds a pose of a round after the own one: the swarm is ahead,
    /// and the next round should be computed at once. Required or not: two robots that
    /// dropped each other (a partition, a freeze) and ran on alone, one round apart,
    /// would otherwise stay apart for good, the one ahead refusing the other's poses as
    /// behind it and the one behind never hurrying.
    pub fn behind(&self) -> bool {
        let own = self.round;
        let later = own.saturating_add(1);
        self.members.values().any(|m| m.poses.last_key_value().is_some_and(|(&round, _)| round >= later))
    }

    /// Drops silent and stalled members and tells whether round `round() + 1` can start.
    pub fn poll(&mut self, now_s: f64) -> BarrierDecision {
        #[cfg(debug_assertions)]
        {
            let counted = self.counted_tally();
            assert_eq!(self.tally, counted, "the barrier's tally differs from its members'");
            let silent_from = self.members.values().map(|m| m.last_heard_s + self.params.peer_timeout_s);
            assert!(silent_from.fold(f64::INFINITY, f64::min) >= self.tally.silent_from_s);
        }
        let timeout = self.params.peer_timeout_s;
        let stalled_since = self.round_started_s;
        let mut gone: Vec<(u32, DropReason)> = Vec::new();
        // Waited on (required, no usable pose) for longer than its stall timeout.
        let stalled = |id: &u32, m: &Member| {
            self.started && self.tally.waiting_on.contains_key(id) && now_s >= stalled_since + self.stall_timeout_s(m)
        };
        if self.started && now_s >= self.tally.silent_from_s {
            // Someone may have fallen silent: every member is looked at (in id order, as
            // the drops are reported).
            let mut silent_from_s = f64::INFINITY;
            for (id, m) in &self.members {
                if now_s >= m.last_heard_s + timeout {
                    gone.push((*id, DropReason::Silent));
                } else {
                    silent_from_s = silent_from_s.min(m.last_heard_s + timeout);
                    if stalled(id, m) {
                        gone.push((*id, DropReason::Stalled));
                    }
                }
            }
            self.tally.silent_from_s = silent_from_s;
        } else if self.started && now_s >= stalled_since + timeout {
            // Nobody is silent yet: only a member waited on can have stalled, and none
            // before the shortest stall timeout (the peer timeout) has passed.
            for id in self.tally.waiting_on.keys() {
                if self.members.get(id).is_some_and(|m| stalled(id, m)) {
                    gone.push((*id, DropReason::Stalled));
                }
            }
        }
        for (id, reason) in gone {
            self.drop_member(id, reason);
        }
        if let Some(round) = self.jump_target() {
            self.jump(round, now_s);
            return BarrierDecision::Jump { round };
        }
        let own = self.round;
        let mut until_s = f64::INFINITY;
        if !self.started {
            let known = self.members.values().filter(|m| m.latest_round.is_some()).count();
            if known + 1 >= self.params.start_quorum || now_s >= self.start_deadline_s {
                self.started = true;
                self.round_started_s = now_s;
                // Silence counts from here, as the stall deadlines do: before, none was
                // judged, and on a host busy starting hundreds of processes a member's
                // frames came tens of seconds apart (its round-1 pose gets a timeout).
                for m in self.members.values_mut() {
                    m.last_heard_s = m.last_heard_s.max(now_s);
                }
                self.recount_all();
            } else {
                return BarrierDecision::Wait { until_s: self.start_deadline_s };
            }
        }
        if let Some(&d) = self.tally.deadlines.first().and_then(|(_, id)| self.tally.waiting_on.get(id)) {
            until_s = until_s.min(d);
        }
        if until_s.is_finite() {
            BarrierDecision::Wait { until_s }
        } else {
            BarrierDecision::Proceed { round: own.saturating_add(1) }
        }
    }

    /// The poses to compute the next round from: per member, its pose of the own round
    /// `k` if held, else of `k + 1` (counted as a substitution), by id. Includes members that are alive but not yet required, when
    /// they already hold a current pose.
    pub fn poses_for_next_round(&mut self) -> Vec<NeighbourPose> {
        let own = self.round;
        let mut substituted = 0;
        let poses = self
            .members
            .values()
            .filter_map(|m| Self::usable(m, own).copied())
            .inspect(|p| substituted += u64::from(p.stamp != own))
            .collect();
        self.substitutions += substituted;
        poses
    }

    /// Marks round `round() + 1` as computed and published at `now_s`: the own round
    /// advances and the poses of the finished round are discarded. Returns the new round.
    pub fn advance(&mut self, now_s: f64) -> u64 {
        self.round = self.round.saturating_add(1);
        self.round_started_s = now_s;
        let own = self.round;
        for m in self.members.values_mut() {
            m.poses.retain(|&r, _| r >= own);
        }
        self.recount_all();
        self.drop_left();
        own
    }
}

/// A key that orders times (any `f64` but NaN) as they compare.
fn time_key(t: f64) -> u64 {
    let bits = t.to_bits();
    if bits >> 63 == 1 { !bits } else { bits | (1 << 63) }
}

#[cfg(test)]
mod tests;

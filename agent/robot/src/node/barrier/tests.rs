//! The barrier's rules, one test per rule (see the parent module's docs).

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

/// Robot 0 with members 1 and 2 whose round-0 poses are held.
fn three() -> SyncBarrier {
    let mut b = SyncBarrier::new(0, params(), 0.0);
    b.on_pose(pose(1, 0), None, 0.0);
    b.on_pose(pose(2, 0), None, 0.0);
    b
}

#[test]
fn all_members_heard_proceeds() {
    let mut b = SyncBarrier::new(0, params(), 0.0);
    b.on_pose(pose(1, 0), None, 0.1);
    b.on_pose(pose(2, 0), None, 0.2);
    assert_eq!(b.poll(0.2), BarrierDecision::Proceed { round: 1 });
    let ids: Vec<u32> = b.poses_for_next_round().iter().map(|p| p.id).collect();
    assert_eq!(ids, vec![1, 2]);
    assert_eq!(b.advance(0.2), 1);
    // Round 1 needs round-1 poses again.
    assert!(matches!(b.poll(0.3), BarrierDecision::Wait { .. }));
    b.on_pose(pose(1, 1), None, 0.3);
    assert!(matches!(b.poll(0.3), BarrierDecision::Wait { .. }), "robot 2 is missing");
}

/// Chaos seed 5168 (`--max-faults 8`): robots 0 and 2 dropped each other in a
/// partition and a freeze and ran on alone, robot 2 one round ahead; each ended at
/// the light, on top of the other.
#[test]
fn a_robot_behind_a_member_it_dropped_catches_up_at_once() {
    let mut b = SyncBarrier::new(0, params(), 0.0);
    b.on_pose(pose(1, 0), None, 0.0);
    b.poll(0.0);
    b.advance(0.0);
    assert_eq!(b.poll(2.0), BarrierDecision::Proceed { round: 2 });
    assert_eq!(b.take_dropped(), vec![Dropped { id: 1, reason: DropReason::Silent }]);
    for k in 2..5 {
        b.advance(f64::from(k));
    }
    // Robot 1 ran on alone and is one round ahead when the partition heals.
    b.on_pose(pose(1, 5), Some(pose(1, 4)), 5.0);
    assert!(b.behind(), "robot 0 must hurry to round 5, where robot 1 takes it back");
}

#[test]
fn alone_proceeds_at_once() {
    let mut b = SyncBarrier::new(0, params(), 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
}

#[test]
fn a_join_alone_never_makes_a_required_member() {
    // Ghost joins (ids with no robot behind them) prove nothing: no pose, no wait.
    let mut b = SyncBarrier::new(0, params(), 0.0);
    for k in 0..50 {
        b.on_join(1000 + k, 0, 0.0);
    }
    assert!(b.required_members().is_empty());
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
}

#[test]
fn one_silent_member_waits_then_is_dropped_after_the_timeout() {
    let mut b = SyncBarrier::new(0, params(), 0.0);
    b.on_pose(pose(1, 0), None, 0.0);
    b.on_pose(pose(2, 0), None, 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    b.advance(0.0);
    b.on_pose(pose(1, 1), None, 0.5);
    // Robot 2 was last heard at 0.0: it may be dropped at 0.0 + 1.0.
    assert_eq!(b.poll(0.6), BarrierDecision::Wait { until_s: 1.0 });
    b.on_pose(pose(1, 1), None, 0.9);
    assert_eq!(b.poll(1.0), BarrierDecision::Proceed { round: 2 });
    assert_eq!(b.take_dropped(), vec![Dropped { id: 2, reason: DropReason::Silent }]);
    assert_eq!(b.members(), vec![1]);
    assert!(b.take_dropped().is_empty(), "reported once");
}

#[test]
fn a_member_that_heartbeats_but_never_advances_is_dropped_as_stalled() {
    // Past the start: the start timeout (0.05 s) is over when the stall begins.
    let mut b = SyncBarrier::new(0, BarrierParams { start_timeout_s: 0.05, ..params() }, 0.0);
    b.on_pose(pose(1, 0), None, 0.0);
    b.on_pose(pose(2, 0), None, 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    b.advance(0.0);
    b.on_pose(pose(1, 1), None, 0.1);
    b.on_pose(pose(2, 1), None, 0.1);
    assert_eq!(b.poll(0.1), BarrierDecision::Proceed { round: 2 });
    b.advance(0.1);
    // Robot 1 goes on; robot 2 keeps re-sending its round-1 pose (alive, stuck). Behind
    // this robot, it may be waiting on members of its own: it has the start timeout
    // plus the peer timeout (0.05 s + 1 s, at least the peer timeout: 2 s) from 0.1 s.
    b.on_pose(pose(1, 2), None, 0.2);
    for t in [0.25, 0.5, 0.75, 1.1, 1.5, 2.09] {
        b.on_pose(pose(1, 2), None, t);
        b.on_pose(pose(2, 1), None, t);
        assert!(matches!(b.poll(t), BarrierDecision::Wait { .. }), "at {t} s");
    }
    b.on_pose(pose(1, 2), None, 2.1);
    b.on_pose(pose(2, 1), None, 2.1);
    assert_eq!(b.poll(2.1), BarrierDecision::Proceed { round: 3 });
    assert_eq!(b.take_dropped(), vec![Dropped { id: 2, reason: DropReason::Stalled }]);
    // Its old rounds do not bring it back; a pose of the current round does.
    b.on_pose(pose(2, 1), None, 2.2);
    assert_eq!(b.required_members(), vec![1]);
    b.advance(2.2);
    b.on_pose(pose(2, 2), None, 2.3);
    assert_eq!(b.required_members(), vec![1], "one behind is not enough after a drop");
    b.on_pose(pose(2, 3), None, 2.4);
    assert_eq!(b.required_members(), vec![1, 2]);
}

/// spread-out with robot 0 cut off for its first 4 s: its neighbours waited for it at
/// round 0 (their quorum counts it), theirs computed round 1 and waited for them, and
/// the robots beyond, at round 2, dropped those as stalled after the peer timeout.
#[test]
fn a_member_behind_waits_on_its_own_members_up_to_the_start_and_peer_timeouts() {
    let mut b = three();
    for k in 0..2 {
        b.on_pose(pose(1, k), None, 0.0);
        b.on_pose(pose(2, k), None, 0.0);
        assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: k + 1 });
        b.advance(0.0);
    }
    // Robot 1 keeps step; robot 2 heartbeats its round-1 pose, waiting on a starting
    // neighbour this robot does not hear.
    for k in 1..40 {
        let t = f64::from(k) * 0.25;
        b.on_pose(pose(1, 2), None, t);
        b.on_pose(pose(2, 1), None, t);
        assert_eq!(b.poll(t), BarrierDecision::Wait { until_s: (t + 1.0).min(11.0) }, "at {t} s");
    }
    assert!(b.take_dropped().is_empty());
    // Its neighbour started: it computes round 2, and this robot goes on.
    b.on_pose(pose(2, 2), Some(pose(2, 1)), 10.0);
    assert_eq!(b.poll(10.0), BarrierDecision::Proceed { round: 3 });
    assert!(b.take_dropped().is_empty());
}

/// spread-out over iceoryx2: robot 0 reached its start quorum (its seven neighbours)
/// and computed round 1, while neighbour 14, waiting for its own quorum of 17, sat at
/// round 0; robot 0 dropped it as stalled after the peer timeout.
#[test]
fn a_member_still_starting_is_waited_for_up_to_the_start_timeout() {
    let mut b = three();
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    b.advance(0.0);
    b.on_pose(pose(1, 1), None, 0.1);
    // Robot 2 heartbeats its start pose, waiting for its own quorum.
    for k in 1..40 {
        let t = f64::from(k) * 0.25;
        b.on_pose(pose(1, 1), None, t);
        b.on_pose(pose(2, 0), None, t);
        assert_eq!(b.poll(t), BarrierDecision::Wait { until_s: (t + 1.0).min(10.0) }, "at {t} s");
    }
    assert!(b.take_dropped().is_empty());
    b.on_pose(pose(1, 1), None, 10.0);
    b.on_pose(pose(2, 0), None, 10.0);
    assert_eq!(b.poll(10.0), BarrierDecision::Proceed { round: 2 });
    assert_eq!(b.take_dropped(), vec![Dropped { id: 2, reason: DropReason::Stalled }]);
}

#[test]
fn leave_drops_at_once() {
    let mut b = three();
    b.on_leave(2, 0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    let ids: Vec<u32> = b.poses_for_next_round().iter().map(|p| p.id).collect();
    assert_eq!(ids, vec![1, 2], "its last pose still counts for round 1");
    b.advance(0.0);
    assert_eq!(b.take_dropped(), vec![Dropped { id: 2, reason: DropReason::Left }]);
    assert_eq!(b.on_pose(pose(2, 0), None, 0.1), PoseVerdict::Stale, "an old pose does not bring it back");
}

#[test]
fn joiner_enters_at_the_next_round() {
    // Robots 0 and 1 are at round 5; robot 3 starts and says round 0.
    let mut b = SyncBarrier::new(0, params(), 0.0);
    for k in 0..5 {
        b.on_pose(pose(1, k), None, 0.0);
        assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: k + 1 });
        b.advance(0.0);
    }
    b.on_join(3, 0, 0.1);
    assert_eq!(b.on_pose(pose(3, 0), None, 0.1), PoseVerdict::Stale);
    assert_eq!(b.required_members(), vec![1], "an old pose does not hold the swarm up");
    // The joiner hears a round-5 pose and jumps to round 5: round 6 is its first.
    let mut j = SyncBarrier::new(3, params(), 0.1);
    assert_eq!(j.on_pose(pose(1, 5), None, 0.1), PoseVerdict::Held);
    assert_eq!(j.poll(0.1), BarrierDecision::Jump { round: 5 });
    assert_eq!(j.round(), 5);
    assert_eq!(j.poll(0.1), BarrierDecision::Proceed { round: 6 }, "it holds robot 1's round-5 pose");
    // Robot 0 (at round 5) hears the re-stamped pose: it takes the joiner in.
    b.on_join(3, 5, 0.2);
    b.on_pose(pose(3, 5), None, 0.2);
    assert_eq!(b.required_members(), vec![1, 3]);
    b.on_pose(pose(1, 5), None, 0.2);
    assert_eq!(b.poll(0.2), BarrierDecision::Proceed { round: 6 });
    let ids: Vec<u32> = b.poses_for_next_round().iter().map(|p| p.id).collect();
    assert_eq!(ids, vec![1, 3], "round 6 is computed with the joiner in it");
}

#[test]
fn a_robot_one_round_behind_is_taken_in_and_waited_for() {
    // Robot 0 at round 6 hears a new robot 3 at round 5 (it jumped to the round of a
    // robot one behind): robot 0 requires its round-6 pose, which it computes at once.
    let mut b = SyncBarrier::new(0, params(), 0.0);
    for k in 0..6 {
        b.on_pose(pose(1, k), None, 0.0);
        b.poll(0.0);
        b.advance(0.0);
    }
    b.on_pose(pose(3, 5), None, 0.1);
    assert_eq!(b.required_members(), vec![1, 3]);
    b.on_pose(pose(1, 6), None, 0.1);
    assert!(matches!(b.poll(0.1), BarrierDecision::Wait { .. }), "waits for robot 3's round 6");
    // Robot 3 holds robot 0's round-6 pose: it is behind and computes without pacing.
    let mut r = SyncBarrier::new(3, params(), 0.0);
    r.on_pose(pose(0, 5), None, 0.0);
    assert_eq!(r.poll(0.0), BarrierDecision::Jump { round: 5 });
    r.on_pose(pose(0, 6), None, 0.0);
    assert!(r.behind());
    assert_eq!(r.poll(0.0), BarrierDecision::Proceed { round: 6 });
}

#[test]
fn stale_rounds_are_ignored() {
    let mut b = SyncBarrier::new(0, params(), 0.0);
    b.on_pose(pose(1, 0), None, 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    b.advance(0.0);
    // A round-0 pose (a duplicate or a heartbeat that crossed) does not open round 2.
    assert_eq!(b.on_pose(pose(1, 0), None, 0.1), PoseVerdict::Stale);
    assert!(matches!(b.poll(0.1), BarrierDecision::Wait { .. }));
    // Its own poses are ignored too.
    assert_eq!(b.on_pose(pose(0, 1), None, 0.1), PoseVerdict::Stale);
}

#[test]
fn a_member_one_round_ahead_is_kept_for_the_next_round() {
    let mut b = SyncBarrier::new(0, params(), 0.0);
    b.on_pose(pose(1, 0), None, 0.0);
    b.on_pose(pose(1, 1), None, 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    assert_eq!(b.poses_for_next_round()[0].stamp, 0, "round 1 is computed from round-0 poses");
    b.advance(0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 2 }, "its round-1 pose was kept");
}

#[test]
fn a_pose_two_rounds_ahead_does_not_stand_in_for_the_current_round() {
    // Robot 1's frames of rounds 1 and 2 are late; its round-3 frame, without a
    // previous pose, arrives first. Round 2 cannot be computed from where robot 1 is
    // at round 3. (Robots 2 and 3 keep step, so there is no majority to jump with.)
    let mut b = SyncBarrier::new(0, params(), 0.0);
    for id in 1..4 {
        b.on_pose(pose(id, 0), None, 0.0);
    }
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    b.advance(0.0);
    b.on_pose(pose(2, 1), None, 0.1);
    b.on_pose(pose(3, 1), None, 0.1);
    b.on_pose(pose(1, 3), None, 0.1);
    assert!(matches!(b.poll(0.1), BarrierDecision::Wait { .. }), "a round-3 pose is not ready for round 2");
    assert!(b.poses_for_next_round().iter().all(|p| p.stamp <= 2));
    b.on_pose(pose(1, 2), Some(pose(1, 1)), 0.2);
    assert_eq!(b.poll(0.2), BarrierDecision::Proceed { round: 2 });
    assert!(b.poses_for_next_round().iter().all(|p| p.stamp == 1));
}

#[test]
fn a_lost_frame_is_recovered_from_the_next_frames_previous_pose() {
    // Robot 1's round-0 frame lost; its round-1 frame carries its round-0 pose.
    let mut b = SyncBarrier::new(0, params(), 0.0);
    b.on_pose(pose(1, 1), Some(pose(1, 0)), 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 });
    assert_eq!(b.poses_for_next_round()[0].stamp, 0, "the exact round-0 pose");
    assert_eq!(b.substitutions(), 0);
    // Without a previous pose (a jumped robot), the round-1 pose stands in, counted.
    let mut c = SyncBarrier::new(0, params(), 0.0);
    c.on_pose(pose(1, 1), None, 0.0);
    assert_eq!(c.poses_for_next_round()[0].stamp, 1);
    assert_eq!(c.substitutions(), 1);
}

#[test]
fn one_robot_ahead_cannot_make_a_swarm_of_three_jump_but_half_of_them_can() {
    // Robot 0 with members 1, 2, 3 at round 0; robot 1 claims round 1000.
    let mut b = SyncBarrier::new(0, params(), 0.0);
    for id in 1..4 {
        b.on_pose(pose(id, 0), None, 0.0);
    }
    b.on_pose(pose(1, 1000), None, 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: 1 }, "one of three is not half");
    // With robot 2 at round 41, two of three (robots 1 and 2) are ahead: it jumps to
    // the lesser of their rounds, 41 (robot 1's claim does not carry it further).
    b.on_pose(pose(2, 41), None, 0.1);
    assert_eq!(b.poll(0.1), BarrierDecision::Jump { round: 41 });
}

#[test]
fn huge_rounds_do_not_overflow() {
    let mut b = SyncBarrier::new(0, params(), 0.0);
    b.on_pose(pose(1, u64::MAX), None, 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Jump { round: u64::MAX });
    assert_eq!(b.poll(0.0), BarrierDecision::Proceed { round: u64::MAX });
    assert_eq!(b.advance(0.0), u64::MAX);
}

#[test]
fn first_round_waits_for_the_quorum_or_its_timeout() {
    let p = BarrierParams { start_quorum: 3, start_timeout_s: 2.0, ..params() };
    let mut b = SyncBarrier::new(0, p, 0.0);
    assert_eq!(b.poll(0.0), BarrierDecision::Wait { until_s: 2.0 });
    b.on_join(1, 0, 0.5);
    b.on_pose(pose(1, 0), None, 0.5);
    assert_eq!(b.poll(0.5), BarrierDecision::Wait { until_s: 2.0 });
    b.on_join(2, 0, 0.6);
    b.on_pose(pose(2, 0), None, 0.6);
    assert_eq!(b.poll(0.6), BarrierDecision::Proceed { round: 1 });
    // Alone, the start timeout opens the first round.
    let mut c = SyncBarrier::new(0, p, 0.0);
    assert_eq!(c.poll(2.0), BarrierDecision::Proceed { round: 1 });
}

/// Before its first round a robot has no round for a member to hold up, so it does not
/// judge silence: a member heard once counts for the quorum however long its next frame
/// takes (on a crowded host every member of every robot fell silent for longer than
/// the timeout a few times before the start, and no quorum was met), and is judged once
/// the barrier has started, with the first round computed from its start pose.
#[test]
fn a_member_silent_before_the_start_counts_for_the_quorum_and_is_judged_from_the_start() {
    // Peer timeout 1 s: member 1, heard at 0 s, is silent for 3 s before the start.
    let p = BarrierParams { start_quorum: 3, start_timeout_s: 10.0, ..params() };
    let mut b = SyncBarrier::new(0, p, 0.0);
    b.on_pose(pose(1, 0), None, 0.0);
    assert_eq!(b.poll(1.5), BarrierDecision::Wait { until_s: 10.0 });
    assert!(b.take_dropped().is_empty(), "dropped before the start");
    b.on_pose(pose(2, 0), None, 3.0);
    assert_eq!(b.poll(3.0), BarrierDecision::Proceed { round: 1 });
    let ids: Vec<u32> = b.poses_for_next_round().iter().map(|q| q.id).collect();
    assert_eq!(ids, [1, 2]);
    b.advance(3.0);
    // Its silence counts from the start: it has a timeout to send its round-1 pose, as
    // a member heard at the start would.
    b.on_pose(pose(2, 1), Some(pose(2, 0)), 3.1);
    assert_eq!(b.poll(3.1), BarrierDecision::Wait { until_s: 4.0 });
    assert!(b.take_dropped().is_empty(), "dropped for a silence before the start");
    assert_eq!(b.poll(4.0), BarrierDecision::Proceed { round: 2 });
    assert_eq!(b.take_dropped(), [Dropped { id: 1, reason: DropReason::Silent }]);
}

#[test]
fn a_member_heard_before_the_start_and_again_after_it_is_kept() {
    let p = BarrierParams { start_quorum: 3, start_timeout_s: 10.0, ..params() };
    let mut b = SyncBarrier::new(0, p, 0.0);
    b.on_pose(pose(1, 0), None, 0.0);
    b.on_pose(pose(2, 0), None, 3.0);
    assert_eq!(b.poll(3.0), BarrierDecision::Proceed { round: 1 });
    b.poses_for_next_round();
    b.advance(3.0);
    b.on_pose(pose(2, 1), Some(pose(2, 0)), 3.1);
    // Member 1's round-1 pose comes 3.5 s after the one before it, within a timeout of
    // the start.
    b.on_pose(pose(1, 1), Some(pose(1, 0)), 3.5);
    assert_eq!(b.poll(3.5), BarrierDecision::Proceed { round: 2 });
    assert!(b.take_dropped().is_empty());
}

/// The barrier keeps count, as members come, go, fall behind and jump ahead, of the
/// members it waits on (with their deadlines) and of the members by latest round, so a
/// poll reads only those: driven at random through poses, joins, leaves, releases,
/// silences, stalls, jumps and rounds, its tally must equal one counted afresh from the
/// members at every poll (checked there in builds with debug assertions, as tests are),
/// and its decisions must follow the rules (a Proceed only with no required member
/// waited on).
#[test]
fn a_barrier_driven_at_random_keeps_its_tally() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    let params = BarrierParams { peer_timeout_s: 1.0, start_quorum: 3, start_timeout_s: 2.0 };
    for _ in 0..40 {
        let mut b = SyncBarrier::new(0, params, 0.0);
        let mut now = 0.0;
        for _ in 0..400 {
            now += rng.random_range(0.0..0.2);
            let id = rng.random_range(1..8);
            let round = b.round().saturating_sub(1) + rng.random_range(0..4);
            match rng.random_range(0..10) {
                0 => b.on_join(id, round, now),
                1 => b.on_leave(id, round),
                2 => b.release(id),
                3 => {
                    b.on_pose(pose(id, round + 1), Some(pose(id, round)), now);
                }
                _ => {
                    b.on_pose(pose(id, round), None, now);
                }
            }
            match b.poll(now) {
                BarrierDecision::Proceed { round } => {
                    assert!(b.tally.waiting_on.is_empty());
                    assert_eq!(round, b.round() + 1);
                    if rng.random_bool(0.7) {
                        b.poses_for_next_round();
                        b.advance(now);
                    }
                }
                BarrierDecision::Wait { until_s } => assert!(until_s > now || !b.started, "{until_s} at {now}"),
                BarrierDecision::Jump { round } => assert_eq!(round, b.round()),
            }
            b.take_dropped();
        }
    }
}

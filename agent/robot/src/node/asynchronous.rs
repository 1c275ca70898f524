//! The async protocol: every robot on its own [`AsyncSchedule`], retargeting against the
//! latest pose it holds of each neighbour, however stale, and forgetting poses older than
//! `max-pose-age-s` (measured on the swarm's wall clock the poses carry).
//!
//! At each update the body moves until the next scheduled update, and the pose stamped
//! `Sequence(n)` is published. The clock starts once the start readings are in (or their
//! wait is over).

use rand_chacha::ChaCha8Rng;

use crate::node::barrier::DropReason;
use crate::node::schedule::AsyncSchedule;
use crate::node::screen::Screened;
use crate::node::{MIN_WAKE_S, MemberDrop, NodeEvent, Now, RoundTiming, Shared, StopReason, forget};

#[derive(Debug)]
pub(super) struct AsyncDriver {
    schedule: Option<AsyncSchedule>,
    rng: ChaCha8Rng,
    wake_s: f64,
}

impl AsyncDriver {
    pub(super) fn new(rng: ChaCha8Rng) -> Self {
        Self { schedule: None, rng, wake_s: f64::NEG_INFINITY }
    }

    pub(super) fn wake_s(&self, _shared: &Shared) -> f64 {
        self.wake_s
    }

    pub(super) fn on_screened(&mut self, shared: &mut Shared, screened: Screened) {
        match screened {
            // The screen keeps each neighbour's sequence increasing: the latest wins.
            Screened::Pose { pose, .. } => shared.core.set_neighbour(pose),
            Screened::Leave { id, .. } => forget(shared, id),
            Screened::Join { .. } | Screened::Reading(_) | Screened::LightTruth(_) | Screened::Beacon { .. } => {}
        }
    }

    pub(super) fn drive(&mut self, shared: &mut Shared, now: Now) {
        let schedule = match &mut self.schedule {
            Some(s) => s,
            None if shared.readings_ready(now) => {
                self.schedule.insert(AsyncSchedule::new(shared.params.async_, now.mono_s))
            }
            None => {
                self.wake_s = shared.readings_deadline_s().max(now.mono_s + MIN_WAKE_S);
                return;
            }
        };
        if let Some(u) = schedule.poll(now.mono_s, &mut self.rng) {
            if let Some(age) = shared.params.async_.max_pose_age_s {
                for id in shared.core.forget_neighbours_older_than(now.wall_s - age) {
                    shared.screen.release_robot(id);
                    let drop = MemberDrop { id, reason: DropReason::TooOld, at_round: shared.stamp };
                    shared.report.dropped.push(drop);
                    shared.event(|| NodeEvent::Dropped(drop));
                }
            }
            shared.retarget_and_move(now, u.interval_s, u.sequence);
            shared.stamp = u.sequence;
            shared.publish_pose(now);
            shared.report.timings.push(RoundTiming {
                round: u.sequence,
                ready_unix_ns: now.wall_ns(),
                started_unix_ns: now.wall_ns(),
                published_unix_ns: now.wall_ns(),
                wait_s: u.late_s,
            });
            if shared.params.max_rounds.is_some_and(|m| u.sequence >= m) {
                shared.report.wall_time_s = now.mono_s - shared.started_at.mono_s;
                shared.stop(now, StopReason::MaxRounds);
                return;
            }
        }
        self.wake_s = schedule.next_due_s().max(now.mono_s + MIN_WAKE_S);
    }
}

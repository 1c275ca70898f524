//! The async-mode clock of one robot, as a pure state machine.
//!
//! Every robot updates on its own clock: the first update at `start + phase_s`, then one
//! every `period_s` plus a jitter drawn uniformly from `[-jitter_s, +jitter_s]` (from a
//! seeded RNG the caller passes in, so a run is reproducible). A driver that falls behind
//! (a slow update, a stalled process) does not burst to catch up: the next update is
//! scheduled from the late one. At each update the robot uses the latest pose it holds of
//! each neighbour, however old ([`pose_ages`] says how old), and optionally forgets poses
//! older than `max_pose_age_s` ([`AsyncSchedule::forget_before_s`]).
//!
//! Times are seconds on the caller's clock (wall clock in the process, virtual time in
//! the simulator).

use std::collections::BTreeMap;

use rand::Rng;

use crate::core::NeighbourPose;

/// The first multiple of `period_s` strictly after `t_s` (both on one shared time axis,
/// e.g. Unix seconds). Sync rounds with `real-time` pacing start on these boundaries, so
/// robots that share a wall clock (one host, or hosts kept in step by NTP/PTP) start each
/// round together instead of each at its own phase from its own start; the barrier then
/// waits for computing and messages, not for the robots' phase spread.
///
/// ```
/// use robot::node::schedule::next_boundary_s;
/// assert!((next_boundary_s(10.05, 0.2) - 10.2).abs() < 1e-9);
/// assert!((next_boundary_s(10.2, 0.2) - 10.4).abs() < 1e-9, "strictly after a boundary");
/// ```
#[must_use]
pub fn next_boundary_s(t_s: f64, period_s: f64) -> f64 {
    let k = (t_s / period_s).floor() + 1.0;
    let b = k * period_s;
    // Rounding may land on `t_s` itself (or just below it) when `t_s` is a boundary.
    if b <= t_s + period_s * 1e-9 { b + period_s } else { b }
}

/// Parameters of the async clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AsyncParams {
    /// Mean time between updates, seconds (> 0).
    pub period_s: f64,
    /// Half-width of the uniform jitter added to each period, seconds (`0 <= jitter < period`).
    pub jitter_s: f64,
    /// Delay of the first update after the start, seconds (>= 0).
    pub phase_s: f64,
    /// Poses older than this are forgotten before an update, seconds; `None` keeps them.
    pub max_pose_age_s: Option<f64>,
}

/// One update the clock asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// The robot's sequence number for this update, 1 for the first.
    pub sequence: u64,
    /// When it was due, seconds.
    pub due_s: f64,
    /// How late the caller is, `now - due`, seconds (>= 0).
    pub late_s: f64,
    /// Time until the next update, seconds: how far the body moves before then.
    pub interval_s: f64,
}

/// How old a held pose is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseAge {
    /// The neighbour.
    pub id: u32,
    /// `now - sent_at`, seconds (negative if the clocks disagree).
    pub age_s: f64,
}

/// The update clock of one robot.
#[derive(Debug, Clone)]
pub struct AsyncSchedule {
    params: AsyncParams,
    next_due_s: f64,
    sequence: u64,
}

impl AsyncSchedule {
    /// A clock started at `start_s`: the first update is due at `start_s + phase_s`.
    pub fn new(params: AsyncParams, start_s: f64) -> Self {
        Self { params, next_due_s: start_s + params.phase_s, sequence: 0 }
    }

    /// When the next update is due, seconds.
    pub fn next_due_s(&self) -> f64 {
        self.next_due_s
    }

    /// Updates done so far.
    pub fn sequence(&self) -> u64 {
        self.sequence
    }

    /// The parameters.
    pub fn params(&self) -> &AsyncParams {
        &self.params
    }

    fn draw_interval(&self, rng: &mut impl Rng) -> f64 {
        let j = self.params.jitter_s;
        let jitter = if j > 0.0 { rng.random_range(-j..=j) } else { 0.0 };
        (self.params.period_s + jitter).max(f64::MIN_POSITIVE)
    }

    /// At `now_s`: the update to do now, if one is due, and the next one scheduled.
    ///
    /// ```
    /// use robot::node::schedule::{AsyncParams, AsyncSchedule};
    /// use rand::SeedableRng;
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// let p = AsyncParams { period_s: 0.2, jitter_s: 0.0, phase_s: 0.05, max_pose_age_s: None };
    /// let mut s = AsyncSchedule::new(p, 10.0);
    /// assert!(s.poll(10.0, &mut rng).is_none());
    /// let u = s.poll(10.06, &mut rng).unwrap();
    /// assert_eq!(u.sequence, 1);
    /// assert!((s.next_due_s() - 10.25).abs() < 1e-12); // 10.05 + 0.2
    /// ```
    pub fn poll(&mut self, now_s: f64, rng: &mut impl Rng) -> Option<Update> {
        if now_s < self.next_due_s {
            return None;
        }
        let due_s = self.next_due_s;
        let interval_s = self.draw_interval(rng);
        // Late by more than a period: schedule from now instead of bursting.
        let base = if now_s - due_s >= interval_s { now_s } else { due_s };
        self.next_due_s = base + interval_s;
        self.sequence += 1;
        Some(Update { sequence: self.sequence, due_s, late_s: now_s - due_s, interval_s: self.next_due_s - now_s })
    }

    /// The send time before which poses are too old to use at `now_s`, if a maximum age
    /// is set (pass it to [`AgentCore::forget_neighbours_older_than`](crate::core::AgentCore::forget_neighbours_older_than)).
    pub fn forget_before_s(&self, now_s: f64) -> Option<f64> {
        self.params.max_pose_age_s.map(|age| now_s - age)
    }
}

/// The age of every held pose at `now_s`, by id.
pub fn pose_ages(neighbours: &BTreeMap<u32, NeighbourPose>, now_s: f64) -> Vec<PoseAge> {
    neighbours.values().map(|p| PoseAge { id: p.id, age_s: now_s - p.sent_at_s }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Point, Vector};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn boundaries_are_strictly_later_multiples_of_the_period() {
        for (i, t) in [0.0, 1e-12, 0.1999999, 0.2, 3.7, 1.765e9 + 0.123, 1.765e9 + 0.4].into_iter().enumerate() {
            let b = next_boundary_s(t, 0.2);
            assert!(b > t && b - t <= 0.2 + 1e-6, "case {i}: {t} -> {b}");
            let k = b / 0.2;
            assert!((k - k.round()).abs() < 1e-6, "case {i}: {b} is a multiple of the period");
        }
        // Robots that finish a round at different moments of one period agree on the next start.
        assert_eq!(next_boundary_s(1.765e9 + 0.201, 0.2), next_boundary_s(1.765e9 + 0.399, 0.2));
    }

    fn params(jitter_s: f64) -> AsyncParams {
        AsyncParams { period_s: 0.2, jitter_s, phase_s: 0.1, max_pose_age_s: Some(0.5) }
    }

    #[test]
    fn first_update_waits_for_the_phase() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut s = AsyncSchedule::new(params(0.0), 1.0);
        assert!(s.poll(1.09, &mut rng).is_none());
        let u = s.poll(1.1, &mut rng).unwrap();
        assert_eq!((u.sequence, u.due_s, u.late_s), (1, 1.1, 0.0));
    }

    #[test]
    fn without_jitter_updates_come_every_period() {
        // Due at 0.1, 0.3, 0.5, ... (phase 0.1, period 0.2).
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut s = AsyncSchedule::new(params(0.0), 0.0);
        let mut dues = Vec::new();
        let mut t = 0.0;
        while dues.len() < 4 {
            if let Some(u) = s.poll(t, &mut rng) {
                dues.push(u.due_s);
            }
            t = s.next_due_s();
        }
        for (k, d) in dues.iter().enumerate() {
            assert!((d - (0.1 + 0.2 * k as f64)).abs() < 1e-12, "{dues:?}");
        }
    }

    #[test]
    fn jitter_stays_within_its_bound_and_is_reproducible_from_the_seed() {
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut s = AsyncSchedule::new(params(0.05), 0.0);
            let mut intervals = Vec::new();
            let mut t = 0.0;
            for _ in 0..200 {
                t = s.next_due_s();
                let u = s.poll(t, &mut rng).unwrap();
                intervals.push(u.interval_s);
            }
            let _ = t;
            intervals
        };
        let a = run(7);
        assert!(a.iter().all(|i| (0.15 - 1e-12..=0.25 + 1e-12).contains(i)), "{a:?}");
        assert!(a.iter().any(|i| (i - 0.2).abs() > 1e-3), "jitter is applied");
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
    }

    #[test]
    fn a_late_driver_does_not_burst() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut s = AsyncSchedule::new(params(0.0), 0.0);
        assert!(s.poll(0.1, &mut rng).is_some());
        // Stalled for a second: one update now, the next a period later, not five at once.
        let u = s.poll(1.3, &mut rng).unwrap();
        assert!((u.late_s - 1.0).abs() < 1e-12);
        assert!(s.poll(1.3, &mut rng).is_none());
        assert!((s.next_due_s() - 1.5).abs() < 1e-12);
    }

    #[test]
    fn pose_ages_and_the_forget_horizon_follow_the_clock() {
        let mut held = BTreeMap::new();
        held.insert(
            4,
            NeighbourPose {
                id: 4,
                position: Point::new(0.5, 0.5),
                velocity: Vector::zeros(),
                stamp: 3,
                sent_at_s: 9.25,
            },
        );
        let ages = pose_ages(&held, 10.0);
        assert_eq!(ages, vec![PoseAge { id: 4, age_s: 0.75 }]);
        let s = AsyncSchedule::new(params(0.0), 0.0);
        assert_eq!(s.forget_before_s(10.0), Some(9.5), "max age 0.5 s");
        let keep = AsyncSchedule::new(AsyncParams { max_pose_age_s: None, ..params(0.0) }, 0.0);
        assert_eq!(keep.forget_before_s(10.0), None);
    }
}

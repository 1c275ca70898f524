//! What can go wrong in a simulated run: the links' model, each robot's clock, and a
//! schedule of faults, all in virtual time. A [`FaultPlan`] is plain data (it goes to
//! `chaos.json` as drawn), so every run is replayed from its plan, and every plan from
//! its seed.

use serde::{Deserialize, Serialize};

use crate::sim::network::LinkModel;

/// One fault, at a virtual time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", rename_all_fields = "kebab-case", tag = "kind")]
pub enum Fault {
    /// The robot's process dies at `at-s` (SIGKILL); with `restart-after-s` a new process
    /// with the same id starts that much later, at its start position.
    Crash {
        /// The robot.
        robot: u32,
        /// When, seconds.
        at_s: f64,
        /// Restarted this long after, seconds, if at all.
        restart_after_s: Option<f64>,
    },
    /// The robot's process is frozen (SIGSTOP) from `at-s` for `for-s`: it hears nothing
    /// and does nothing, then takes in everything that arrived meanwhile (SIGCONT).
    Freeze {
        /// The robot.
        robot: u32,
        /// When, seconds.
        at_s: f64,
        /// How long, seconds.
        for_s: f64,
    },
    /// The robots of `side` cannot reach the others (nor the others them) from `at-s`
    /// for `for-s`; the observer still hears everyone.
    Partition {
        /// One side of the cut.
        side: Vec<u32>,
        /// When, seconds.
        at_s: f64,
        /// How long, seconds.
        for_s: f64,
    },
    /// A stranger on the bus sends what a stranger can send, from `at-s` for `for-s`, at
    /// `rate-hz` messages a second: forged readings and poses, claimed ids, huge sequence
    /// and round numbers, ghost joins and leaves, NaN and out-of-region values. It has
    /// sources of its own (it cannot take a member's identity).
    Hostile {
        /// When, seconds.
        at_s: f64,
        /// How long, seconds.
        for_s: f64,
        /// Messages a second.
        rate_hz: f64,
    },
}

impl Fault {
    /// When the fault starts and ends, seconds (a crash without restart never ends).
    #[must_use]
    pub fn window_s(&self) -> (f64, f64) {
        match *self {
            Fault::Crash { at_s, restart_after_s, .. } => (at_s, restart_after_s.map_or(f64::INFINITY, |r| at_s + r)),
            Fault::Freeze { at_s, for_s, .. }
            | Fault::Partition { at_s, for_s, .. }
            | Fault::Hostile { at_s, for_s, .. } => (at_s, at_s + for_s),
        }
    }
}

/// A robot's clock: `local = offset + (1 + drift) * t` for virtual time `t`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub struct ClockModel {
    /// Offset of its wall clock, seconds.
    pub offset_s: f64,
    /// Rate error, e.g. `1e-4` for a clock 100 ppm fast.
    pub drift: f64,
}

impl ClockModel {
    /// The robot's clock at virtual time `t_s`.
    #[must_use]
    pub fn local_s(&self, t_s: f64) -> f64 {
        self.offset_s + (1.0 + self.drift) * t_s
    }

    /// The first virtual time at which the robot's clock reads `local_s` or later (a node
    /// woken then sees its deadline reached, not a rounding error short of it).
    #[must_use]
    pub fn virtual_s(&self, local_s: f64) -> f64 {
        let mut t = (local_s - self.offset_s) / (1.0 + self.drift);
        // The inverse is off by a few ulps at most (the clock's rate is near 1).
        if !t.is_finite() {
            return t;
        }
        for _ in 0..64 {
            if self.local_s(t) >= local_s {
                break;
            }
            t = t.next_up();
        }
        for _ in 0..64 {
            if self.local_s(t.next_down()) < local_s {
                break;
            }
            t = t.next_down();
        }
        t
    }
}

/// Everything that can go wrong in one run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub struct FaultPlan {
    /// Every link between robots (and to the observer).
    pub link: LinkModel,
    /// Each robot's clock, by id (missing: exact).
    pub clocks: Vec<ClockModel>,
    /// Seconds each robot's computing takes, by id (missing: none): its outputs go out
    /// that much later.
    pub compute_s: Vec<f64>,
    /// The faults, in any order.
    pub faults: Vec<Fault>,
}

impl FaultPlan {
    /// The plan of a run without faults on `link`.
    #[must_use]
    pub fn none(link: LinkModel) -> Self {
        Self { link, ..Self::default() }
    }

    /// When the last fault ends (0 without faults; infinite if a crash never restarts).
    #[must_use]
    pub fn quiet_from_s(&self) -> f64 {
        self.faults.iter().map(|f| f.window_s().1).fold(0.0, f64::max)
    }

    /// Robot `id`'s clock.
    #[must_use]
    pub fn clock(&self, id: usize) -> ClockModel {
        self.clocks.get(id).copied().unwrap_or_default()
    }

    /// Robot `id`'s computing time, seconds.
    #[must_use]
    pub fn compute_s(&self, id: usize) -> f64 {
        self.compute_s.get(id).copied().unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn a_robot_woken_at_the_virtual_time_of_a_deadline_sees_it_reached() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..100_000 {
            let clock = ClockModel { offset_s: rng.random_range(-0.05..0.05), drift: rng.random_range(-1e-4..1e-4) };
            let deadline = rng.random_range(0.0..100.0);
            let t = clock.virtual_s(deadline);
            assert!(clock.local_s(t) >= deadline, "{clock:?}: woken at {t}, the clock reads {}", clock.local_s(t));
            assert!(clock.local_s(t.next_down()) < deadline || t == 0.0, "the first such time");
        }
    }
}

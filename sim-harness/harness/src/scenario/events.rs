//! Robots that die or join during a run, and each robot's lifetime.

use robot::geometry::{ConvexPolygon, Point};
use serde::Deserialize;

use super::{ScenarioFile, ScenarioLoadError, invalid};

/// A change of the swarm during a run.
///
/// ```toml
/// [[events]]
/// kind = "dies"       # robot 3 stops for good at 4 s: no more poses, its body stays
/// at-s = 4.0
/// robot = 3
/// [[events]]
/// kind = "joins"      # a new robot (the next id) starts at rest at (0.9, 0.9) at 2 s
/// at-s = 2.0
/// position = [0.9, 0.9]
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", rename_all_fields = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum SwarmEvent {
    /// Robot `robot` stops at `at-s`: it sends nothing more and stands where it stopped.
    Dies {
        /// When, seconds.
        at_s: f64,
        /// Its id.
        robot: u32,
    },
    /// A new robot starts at `at-s`, at rest at `position`; it takes the next free id
    /// (after the `[robots]` and the earlier joiners, in the order written).
    Joins {
        /// When, seconds.
        at_s: f64,
        /// Where, metres.
        position: [f64; 2],
    },
}

/// When a robot is part of the swarm: from `joins_at_s` until `dies_at_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lifetime {
    /// Start, seconds (0 for the `[robots]`).
    pub joins_at_s: f64,
    /// End, seconds, if it dies.
    pub dies_at_s: Option<f64>,
}

impl Lifetime {
    /// Whether the robot joins after the start (a `joins` event), rather than being one
    /// of the `[robots]`.
    pub fn joins_mid_run(&self) -> bool {
        self.joins_at_s > 0.0
    }

    /// Whether the robot is running at `t_s`.
    pub fn alive_at(&self, t_s: f64) -> bool {
        const EPS: f64 = 1e-9;
        self.joins_at_s <= t_s + EPS && self.dies_at_s.is_none_or(|d| t_s + EPS < d)
    }
}

/// Appends the joiners to `robots` and returns every robot's lifetime.
pub(super) fn lifetimes(
    file: &ScenarioFile,
    region: &ConvexPolygon,
    robots: &mut Vec<Point>,
) -> Result<Vec<Lifetime>, ScenarioLoadError> {
    let mut lifetimes = vec![Lifetime { joins_at_s: 0.0, dies_at_s: None }; robots.len()];
    let in_run = |at_s: f64| at_s.is_finite() && (0.0..=file.duration_s).contains(&at_s);
    for event in &file.events {
        if let SwarmEvent::Joins { at_s, position } = *event {
            let p = Point::new(position[0], position[1]);
            if !in_run(at_s) {
                return Err(invalid("events.at-s", format!("{at_s} is not within the run (0..={})", file.duration_s)));
            }
            if !(p.x.is_finite() && p.y.is_finite() && region.contains(p)) {
                return Err(invalid("events.position", format!("({}, {}) is not in the region", p.x, p.y)));
            }
            robots.push(p);
            lifetimes.push(Lifetime { joins_at_s: at_s, dies_at_s: None });
        }
    }
    for event in &file.events {
        if let SwarmEvent::Dies { at_s, robot } = *event {
            if !in_run(at_s) {
                return Err(invalid("events.at-s", format!("{at_s} is not within the run (0..={})", file.duration_s)));
            }
            let Some(life) = lifetimes.get_mut(robot as usize) else {
                return Err(invalid("events.robot", format!("robot {robot} does not exist ({} robots)", robots.len())));
            };
            if life.dies_at_s.is_some() || at_s <= life.joins_at_s {
                return Err(invalid("events.robot", format!("robot {robot} dies twice or before it joins")));
            }
            life.dies_at_s = Some(at_s);
        }
    }
    if !(0..robots.len()).any(|i| lifetimes[i].dies_at_s.is_none()) {
        return Err(invalid("events", "every robot dies"));
    }
    Ok(lifetimes)
}

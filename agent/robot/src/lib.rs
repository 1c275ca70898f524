//! One robot of a CVT phototaxis swarm, as a library.
//!
//! The pure core (no sockets, files, clocks, threads or OS randomness: time and
//! randomness are arguments) implements the paper's algorithm: the robot's Voronoi cell
//! from its neighbours' positions (eq. 1), the mass centroid of a density over it (eq. 2),
//! the coverage cost (eq. 3), the Gaussian density around the estimated light (eq. 4),
//! the light estimate from sensor readings (eq. 5-7) and the damped second-order control
//! law (eq. 8-9). Around that maths, [`node::Node`] is the robot's whole protocol as a
//! sans-IO state machine; the `agent` process and the simulator in `harness` drive the
//! same node.
//!
//! # Layout
//! - [`geometry`]: convex polygons, half-plane clipping, Voronoi cells.
//! - [`density`]: densities (Gaussian, uniform), cell mass, centroid and cost, exact and sampled.
//! - [`estimation`]: light position, intensity and drop-off from readings (zooming grid and global).
//! - [`control`]: the damped second-order law and the double-integrator body.
//! - [`tracking`]: following a moving light (velocity feed-forward).
//! - [`unicycle`]: driving a differential-drive robot along the planned motion.
//! - [`safety`]: buffered cells for robots of a radius (collision safety under stale poses).
//! - [`core`]: one robot's maths as a state machine: neighbours, readings, retarget, step.
//! - [`node`]: the robot node: trust screen, sync barrier, async schedule, the protocol.
//! - [`config`]: the robot's configuration: TOML in, validated parameters out.

pub mod config;
pub mod control;
pub mod core;
pub mod density;
pub mod estimation;
pub mod geometry;
pub mod node;
pub mod safety;
pub mod tracking;
pub mod unicycle;

/// A setting out of its range: which key, and what is wrong with its value. What every
/// `validate` of a configuration value returns; the config loaders wrap it with the path
/// of the table it is in (`estimator`, `gains`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key} {problem}")]
pub struct InvalidValue {
    /// The key, kebab-case as written (`points-per-side`).
    pub key: &'static str,
    /// What is wrong (`must be 1 to 1000, got 0`).
    pub problem: String,
}

impl InvalidValue {
    /// `key` is wrong: `problem`.
    pub fn new(key: &'static str, problem: impl Into<String>) -> Self {
        Self { key, problem: problem.into() }
    }
}

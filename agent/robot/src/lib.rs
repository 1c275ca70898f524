//! One robot of a CVT phototaxis swarm, as a library.
//!
//! The pure core (no sockets, files, clocks, threads or OS randomness: time and
//! randomness are arguments) implements the paper's algorithm: the robot's Voronoi cell
//! from its neighbours' positions (eq. 1), the mass centroid of a density over it (eq. 2),
//! the coverage cost (eq. 3), the Gaussian density around the estimated light (eq. 4),
//! the light estimate from sensor readings (eq. 5-7) and the damped second-order control
//! law (eq. 8-9). The deterministic simulator in `sim-harness` and the real process loop
//! both drive the same [`core::AgentCore`].
//!
//! # Layout
//! - [`geometry`]: convex polygons, half-plane clipping, Voronoi cells.
//! - [`density`]: densities (Gaussian, uniform), cell mass, centroid and cost, exact and sampled.
//! - [`estimation`]: light position, intensity and drop-off from readings (zooming grid and global).
//! - [`control`]: the damped second-order law and the double-integrator body.
//! - [`core`]: the sans-IO agent state machine.
//! - [`membership`]: the sync-mode barrier and membership (pure: time is an argument).
//! - [`safety`]: buffered cells for robots of a radius (collision safety under stale poses).
//! - [`schedule`]: the async-mode update clock (pure: time and a seeded RNG are arguments).
//! - [`config`]: the `agent` process configuration: TOML and flags in, validated parameters out.
//! - `runtime` (feature `runtime`, default): the real process loop on the wall clock and a transport.
//!
//! The binary `agent` (feature `runtime`) is a thin shell over [`config`] and `runtime`.

pub mod config;
pub mod control;
pub mod core;
pub mod density;
pub mod estimation;
pub mod geometry;
pub mod membership;
pub mod safety;
pub mod schedule;
pub mod tracking;

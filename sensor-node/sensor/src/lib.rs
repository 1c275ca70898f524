//! One static light sensor of the CVT swarm, pure: the light it measures, what it reads,
//! and the sans-IO state machine that turns a sampling schedule into `Message::Reading`s.
//!
//! Three sources: the simulated light (eq. 5 of the `LightTruth` heard on the bus, with
//! multiplicative log-normal noise and additive ambient light from a seeded RNG), a Linux
//! IIO illuminance file, and a CSV replay. The `sensor-node` binary drives
//! [`sensor::SensorCore`] with the wall clock and a transport; the simulator in
//! `harness` drives the same core in virtual time.
//!
//! # Layout
//! - [`light`]: the light law of eq. 5 and the reading model (noise, ambient).
//! - [`config`]: the TOML configuration, its documented defaults and validation into
//!   [`config::SensorParams`].
//! - [`sensor`]: the reading sources and [`sensor::SensorCore`] (sampling schedule,
//!   sequence numbers, skip counters).
//! - [`iio`]: IIO value parsing and the device lookup.
//! - [`replay`]: the replay CSV format, its parser and the replay state machine.

pub mod config;
pub mod iio;
pub mod light;
pub mod replay;
pub mod sensor;

pub use config::{SensorConfig, SensorConfigError, SensorParams};
pub use sensor::{ReadingSource, SensorCore, SensorReadError};

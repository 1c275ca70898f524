//! One static light sensor of the CVT swarm: takes a light intensity reading at a
//! configured rate and publishes it on the bus as `Message::Reading` on
//! `cvt/<swarm>/reading/<id>`.
//!
//! Three sources: the simulated light (eq. 5 of the `LightTruth` heard on the bus, with
//! multiplicative log-normal noise and additive ambient light from a seeded RNG), a Linux
//! IIO illuminance file, and a CSV replay. The sensor itself is a sans-IO state machine
//! ([`sensor::SensorCore`]); [`runtime::run`] drives it with the wall clock and a
//! transport, and the `sensor-node` binary only parses arguments and calls it.
//!
//! # Layout
//! - [`config`]: the TOML configuration, its documented defaults and validation into
//!   [`config::SensorParams`].
//! - [`sensor`]: the reading sources and [`sensor::SensorCore`] (sampling schedule,
//!   sequence numbers, skip counters); pure.
//! - [`iio`]: IIO value parsing (pure) and the one-time device lookup.
//! - [`replay`]: the replay CSV format, its pure parser and the replay state machine.
//! - [`runtime`]: the process loop `run`, the wall clock, opening a source's files.

pub mod config;
pub mod iio;
pub mod replay;
pub mod runtime;
pub mod sensor;

pub use config::{SensorConfig, SensorConfigError, SensorParams};
pub use runtime::{RunEnd, RunReport, SensorRunError, StopWhen, WallClock, run};
pub use sensor::{ReadingSource, SensorCore, SensorReadError};

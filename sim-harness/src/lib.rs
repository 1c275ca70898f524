//! Scenarios, the simulated light and sensors, the deterministic in-process simulator,
//! run records and the `sim-harness` command line.
//!
//! # Layout
//! - [`scenario`]: scenario TOML, presets, validation.
//! - [`light`]: the simulated light's motion.
//! - [`simulate`]: the in-process simulator (virtual time, seeded).
//! - [`report`]: `summary.json`, trace and round CSVs, written atomically.
//! - [`tools`]: the `cells` and `estimate` JSON tools.
//! - [`study`]: the estimator study (how often the zooming grid misses the global minimum).

pub mod light;
pub mod report;
pub mod scenario;
pub mod simulate;
pub mod study;
pub mod tools;

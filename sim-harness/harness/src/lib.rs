//! Scenarios, the simulated light and sensors, the deterministic in-process simulator,
//! run records and the `sim-harness` command line.
//!
//! # Layout
//! - [`scenario`]: scenario TOML, presets, validation.
//! - [`light`]: the simulated light's motion.
//! - [`sim`]: the in-process simulator: robot nodes on a simulated bus, or the lockstep fast path.
//! - [`process`]: multi-process runs: `agent` and `sensor-node` children on iceoryx2 or
//!   zenoh, the harness playing the light and rebuilding the records from the bus.
//! - [`observe`]: watch a swarm that runs elsewhere (other hosts) and write the same
//!   records; optionally play the simulated light for its sensor-nodes.
//! - [`chaos`]: deterministic fault simulation: fault schedules per seed, invariants.
//! - [`compare`]: sync against async on the same scenario and seeds.
//! - [`deploy`]: a swarm deployed from one file: validation, member commands, certificates
//!   and the per-host launcher's supervision.
//! - [`page`]: a run's `index.html`, the run player fed from its records.
//! - [`plot`]: SVG and PNG plots of runs, comparisons and sweeps.
//! - [`report`]: `summary.json`, trace and round CSVs, written atomically.
//! - [`recording`]: `run.mcap`, the run as ROS 2 messages.
//! - [`tools`]: the `cells` and `estimate` JSON tools.
//! - [`study`]: the estimator study (how often the zooming grid misses the global minimum).

pub mod chaos;
pub mod compare;
pub mod deploy;
pub mod light;
pub mod observe;
pub mod page;
pub mod plot;
pub mod process;
pub mod recording;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod study;
pub mod sweep;
pub mod tools;

//! The `agent` process configuration: TOML (or command-line flags) in, validated
//! [`AgentParams`] out, once, at the edge.
//!
//! Why one long file: every key of the agent config is parsed, defaulted and validated
//! here, once; about 600 lines before the tests, most of them docs.
//!
//! Parsing ([`RawConfig::from_str`], [`AgentParams::from_toml_str`]) is pure and tested on
//! literals; [`load`] only reads the file. Every key is kebab-case, unknown keys are
//! refused, and every key but `id` and `start` has a default:
//!
//! ```toml
//! id = 0                          # required, unique in the swarm
//! start = [0.25, 0.25]            # required, metres, inside the region
//! swarm = "cvt"                   # topics live under cvt/<swarm>/
//! swarm-size = 64                 # processes on the bus (iceoryx2 QoS, same in every process)
//! max-robots = 64                 # pose topics 0..max-robots are subscribed (default swarm-size)
//! max-sensors = 16                # reading topics 0..max-sensors are subscribed
//! mode = "sync"                   # "sync" (barrier rounds) or "async" (own clock)
//! region = [0.0, 0.0, 1.0, 1.0]   # rectangle [x0, y0, x1, y1], metres
//! coverage-sigma = 100.0          # drop-off of the coverage Gaussian (eq. 4), 1/m^2
//! dt-s = 0.05                     # body integration step, seconds (> 0)
//! retarget-period-s = 0.2         # body time per round / update, a multiple of dt-s
//! pacing = "real-time"            # or "as-fast-as-possible" (sync only)
//! # duration-s = 10.0             # stop after this much wall time (optional)
//! # max-rounds = 50               # the last round (sync) / update (async); stop after it (optional)
//! # seed = 0                      # async jitter RNG seed (default: the id)
//! start-readings = 0              # sensors to hear from before the first round / update
//! start-timeout-s = 10.0          # longest wait for start-readings and sync.start-quorum
//! estimator = { kind = "global" } # or { kind = "zooming-grid" }, see robot::estimation
//! centroid-method = { kind = "exact" }  # or { kind = "sampled", points-per-side = 100 }
//!
//! [gains]                         # see robot::control::ControlGains
//! kp = 3.0
//! kd = 3.0
//!
//! [sync]
//! peer-timeout-s = 1.0            # a silent member is dropped after this long
//! start-quorum = 1                # robots (self included) to know before round 1
//!
//! [async]
//! # period-s = 0.2                # default retarget-period-s
//! jitter-s = 0.0                  # uniform in [-jitter, +jitter], < period
//! phase-s = 0.0                   # first update this long after the start
//! # max-pose-age-s = 1.0          # forget older poses (default sync.peer-timeout-s)
//! ```
//!
//! The `[body]` and `[ros2]` tables (a ROS 2 robot as the body, the agent as a ROS 2
//! node) are in [`body`].

use std::path::Path;

use serde::Deserialize;

pub mod body;
pub mod parameters;

pub use body::{BodyParams, PoseType, RawBody, RawRos2, RawRos2Body, Ros2BodyParams, Ros2Params, SimulatedBody};
pub use parameters::{Parameters, ValidParameters};

use crate::core::AgentConfig;
use crate::geometry::Point;
use crate::node::barrier::BarrierParams;
use crate::node::schedule::AsyncParams;

/// Coordination mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Rounds behind a decentralised barrier.
    #[default]
    Sync,
    /// Every robot on its own clock, with the latest poses it holds.
    Async,
}

/// How rounds or updates are paced against the wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pacing {
    /// One round (sync) or one update period (async) per retarget period of wall time.
    #[default]
    RealTime,
    /// Sync only: the next round as soon as the barrier opens. Body time still advances
    /// by `retarget-period-s` per round.
    AsFastAsPossible,
}

/// A mode or pacing name that is not one of the documented ones.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {given:?}: expected {expected}")]
pub struct NameParseError {
    what: &'static str,
    given: String,
    expected: &'static str,
}

impl Mode {
    /// The name used in configuration files and on command lines.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Sync => "sync",
            Mode::Async => "async",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = NameParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "sync" => Ok(Mode::Sync),
            "async" => Ok(Mode::Async),
            other => Err(NameParseError { what: "mode", given: other.to_owned(), expected: "sync or async" }),
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Pacing {
    /// The name used in configuration files and on command lines.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Pacing::RealTime => "real-time",
            Pacing::AsFastAsPossible => "as-fast-as-possible",
        }
    }
}

impl std::str::FromStr for Pacing {
    type Err = NameParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "real-time" => Ok(Pacing::RealTime),
            "as-fast-as-possible" => Ok(Pacing::AsFastAsPossible),
            other => Err(NameParseError {
                what: "pacing",
                given: other.to_owned(),
                expected: "real-time or as-fast-as-possible",
            }),
        }
    }
}

impl std::fmt::Display for Pacing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The `[sync]` table.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct RawSync {
    /// Default 1.0 s.
    pub peer_timeout_s: f64,
    /// Default 1.
    pub start_quorum: usize,
}

impl Default for RawSync {
    fn default() -> Self {
        let b = BarrierParams::default();
        Self { peer_timeout_s: b.peer_timeout_s, start_quorum: b.start_quorum }
    }
}

/// The `[async]` table.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct RawAsync {
    /// Default: `retarget-period-s`.
    pub period_s: Option<f64>,
    /// Default 0.
    pub jitter_s: f64,
    /// Default 0.
    pub phase_s: f64,
    /// Default: `sync.peer-timeout-s` (a neighbour silent that long is gone, in both
    /// modes).
    pub max_pose_age_s: Option<f64>,
}

/// The configuration as written (TOML keys, or command-line flags laid over them). It
/// serialises back to the same TOML (the harness writes its children's configurations
/// from it).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub struct RawConfig {
    /// Robot id (required).
    pub id: Option<u32>,
    /// Start position `[x, y]`, metres (required).
    pub start: Option<[f64; 2]>,
    /// Swarm name. Default `cvt`.
    #[serde(default = "default_swarm")]
    pub swarm: String,
    /// Processes expected on the bus. Default 64.
    #[serde(default = "default_swarm_size")]
    pub swarm_size: usize,
    /// Pose topics `0..max-robots` are subscribed. Default: `swarm-size`.
    #[serde(default)]
    pub max_robots: Option<u32>,
    /// Reading topics `0..max-sensors` are subscribed. Default 16.
    #[serde(default = "default_max_sensors")]
    pub max_sensors: u32,
    /// Default sync.
    #[serde(default)]
    pub mode: Mode,
    /// The shared robot parameters ([`Parameters`]: region, coverage-sigma, dt-s,
    /// retarget-period-s, gains, estimator, centroid-method, tracking,
    /// communication-range-m, robot-radius-m, buffered-cells, pose-limits).
    #[serde(flatten)]
    pub parameters: Parameters,
    /// Default real-time.
    #[serde(default)]
    pub pacing: Pacing,
    /// Default none.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Default none.
    #[serde(default)]
    pub max_rounds: Option<u64>,
    /// Default: the id.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Sensors to hear from before the first round / update. Default 0.
    #[serde(default)]
    pub start_readings: u32,
    /// Where the static sensors are, `[[x, y], ...]` by id (metres). Default none: each
    /// sensor's position is bound by its first accepted reading. With it, a reading
    /// claiming another position is refused.
    #[serde(default)]
    pub sensor_positions: Option<Vec<[f64; 2]>>,
    /// Longest wait for `start-readings` and `sync.start-quorum`, seconds. Default 10.
    #[serde(default = "default_start_timeout")]
    pub start_timeout_s: f64,
    /// The `[sync]` table.
    #[serde(default)]
    pub sync: RawSync,
    /// The `[async]` table.
    #[serde(default, rename = "async")]
    pub async_: RawAsync,
    /// The `[ros2]` table. Default none: the agent is no ROS 2 node.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ros2: Option<RawRos2>,
    /// The `[body]` table. Default the simulated double integrator.
    #[serde(default)]
    pub body: RawBody,
    /// Keys neither this file nor the shared section knows: refused by
    /// [`RawConfig::from_str`].
    #[serde(flatten, skip_serializing)]
    pub unknown: toml::Table,
}

fn default_swarm() -> String {
    bus_schema::topic::DEFAULT_SWARM.to_owned()
}
fn default_swarm_size() -> usize {
    bus_schema::topic::DEFAULT_SWARM_SIZE
}
fn default_max_sensors() -> u32 {
    16
}
fn default_start_timeout() -> f64 {
    BarrierParams::default().start_timeout_s
}

impl Default for RawConfig {
    /// Every default; `id` and `start` unset.
    fn default() -> Self {
        // An empty document parses: every field has a default or is optional.
        toml::from_str("").unwrap_or_else(|e| unreachable!("the empty config parses: {e}"))
    }
}

/// Why a configuration is unusable; names the offending field (kebab-case, as in TOML).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct ConfigValidateError {
    /// The field, e.g. `dt-s` or `gains.kp`.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

fn invalid(field: &'static str, reason: impl Into<String>) -> ConfigValidateError {
    ConfigValidateError { field, reason: reason.into() }
}

/// Why a configuration could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigLoadError {
    /// The file could not be read.
    #[error("cannot read {path}")]
    Read {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not valid TOML, or a key is unknown or has the wrong type (the message names it).
    #[error(transparent)]
    Parse(#[from] toml::de::Error),
    /// A value is out of range.
    #[error(transparent)]
    Invalid(#[from] ConfigValidateError),
}

/// Validated parameters of one `agent` process.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentParams {
    /// What the core needs (id, region, gains, sigma, estimator, centroid method).
    pub core: AgentConfig,
    /// Start position, metres.
    pub start: Point,
    /// Swarm name.
    pub swarm: String,
    /// Processes expected on the bus.
    pub swarm_size: usize,
    /// Pose topics of robots `0..max_robots` are subscribed.
    pub max_robots: u32,
    /// Reading topics of sensors `0..max_sensors` are subscribed.
    pub max_sensors: u32,
    /// Coordination mode.
    pub mode: Mode,
    /// Body integration step, seconds.
    pub dt_s: f64,
    /// Body time per round (sync) or default update period (async), seconds.
    pub retarget_period_s: f64,
    /// `retarget_period_s / dt_s`, an integer.
    pub steps_per_retarget: u32,
    /// Pacing against the wall clock.
    pub pacing: Pacing,
    /// Stop after this much wall time, seconds.
    pub duration_s: Option<f64>,
    /// The run's last round (sync) or this robot's last update (async): it stops after
    /// it. A round number, not a count: a robot that joined or jumped stops with the
    /// others.
    pub max_rounds: Option<u64>,
    /// Seed of the async jitter RNG.
    pub seed: u64,
    /// Sensors to hear from before the first round / update (waiting at most
    /// `sync.start_timeout_s`, which the config's top-level `start-timeout-s` sets).
    pub start_readings: u32,
    /// Where the static sensors are, by id, when configured.
    pub sensor_positions: Option<Vec<Point>>,
    /// Barrier parameters (sync).
    pub sync: BarrierParams,
    /// Clock parameters (async).
    pub async_: AsyncParams,
    /// The agent as a ROS 2 node, if it is one.
    pub ros2: Option<Ros2Params>,
    /// What the agent moves.
    pub body: BodyParams,
}

fn positive(field: &'static str, v: f64) -> Result<f64, ConfigValidateError> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(invalid(field, format!("must be a positive number, got {v}"))) }
}

fn non_negative(field: &'static str, v: f64) -> Result<f64, ConfigValidateError> {
    if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(invalid(field, format!("must be a number >= 0, got {v}"))) }
}

impl RawConfig {
    /// Parses TOML; unknown keys and wrong types are refused (the error names the key).
    ///
    /// # Errors
    /// [`toml::de::Error`].
    #[allow(clippy::should_implement_trait)] // mirrors `toml::from_str`; FromStr would hide the error type
    pub fn from_str(text: &str) -> Result<Self, toml::de::Error> {
        let raw: Self = toml::from_str(text)?;
        parameters::refuse_unknown(&raw.unknown).map_err(serde::de::Error::custom)?;
        Ok(raw)
    }

    /// Checks every value and builds the parameters.
    ///
    /// # Errors
    /// [`ConfigValidateError`] naming the first offending field.
    pub fn validate(&self) -> Result<AgentParams, ConfigValidateError> {
        let id = self.id.ok_or_else(|| invalid("id", "is required"))?;
        let [sx, sy] = self.start.ok_or_else(|| invalid("start", "is required ([x, y], metres)"))?;
        if let Err(e) = bus_schema::topic::SwarmName::new(&self.swarm) {
            return Err(invalid("swarm", format!("{:?}: {e}", self.swarm)));
        }
        if self.swarm_size == 0 {
            return Err(invalid("swarm-size", "must be at least 1"));
        }
        let max_robots = self.max_robots.unwrap_or(u32::try_from(self.swarm_size).unwrap_or(u32::MAX));
        if id >= max_robots {
            return Err(invalid(
                "max-robots",
                format!("must exceed the id {id} (pose topics 0..max-robots are subscribed), got {max_robots}"),
            ));
        }
        let shared = &self.parameters;
        let ValidParameters { region, dt_s, retarget_period_s, steps_per_retarget } = shared.validate()?;
        let start = Point::new(sx, sy);
        if !(sx.is_finite() && sy.is_finite() && region.contains(start)) {
            return Err(invalid("start", format!("({sx}, {sy}) is not a point of the region {:?}", shared.region)));
        }
        if self.mode == Mode::Async && self.pacing == Pacing::AsFastAsPossible {
            return Err(invalid(
                "pacing",
                "as-fast-as-possible needs mode = \"sync\" (async robots run on the wall clock)",
            ));
        }
        if let Some(d) = self.duration_s {
            positive("duration-s", d)?;
        }
        if self.max_rounds == Some(0) {
            return Err(invalid("max-rounds", "must be at least 1"));
        }
        if self.sync.start_quorum == 0 || self.sync.start_quorum > max_robots as usize {
            return Err(invalid(
                "sync.start-quorum",
                format!("must be 1 (this robot) to max-robots = {max_robots}, got {}", self.sync.start_quorum),
            ));
        }
        let sync = BarrierParams {
            peer_timeout_s: positive("sync.peer-timeout-s", self.sync.peer_timeout_s)?,
            start_quorum: self.sync.start_quorum,
            start_timeout_s: non_negative("start-timeout-s", self.start_timeout_s)?,
        };
        let period_s = positive("async.period-s", self.async_.period_s.unwrap_or(retarget_period_s))?;
        let jitter_s = non_negative("async.jitter-s", self.async_.jitter_s)?;
        if jitter_s >= period_s {
            return Err(invalid(
                "async.jitter-s",
                format!("must be below async.period-s = {period_s}, got {jitter_s}"),
            ));
        }
        let async_ = AsyncParams {
            period_s,
            jitter_s,
            phase_s: non_negative("async.phase-s", self.async_.phase_s)?,
            // A neighbour silent for the peer timeout is gone in both modes.
            max_pose_age_s: Some(match self.async_.max_pose_age_s {
                Some(a) => positive("async.max-pose-age-s", a)?,
                None => sync.peer_timeout_s,
            }),
        };
        let sensor_positions = match &self.sensor_positions {
            Some(list) => {
                if list.len() > self.max_sensors as usize {
                    return Err(invalid(
                        "sensor-positions",
                        format!("{} positions for max-sensors = {}", list.len(), self.max_sensors),
                    ));
                }
                if let Some(i) = list.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
                    return Err(invalid("sensor-positions", format!("position {i} is not finite")));
                }
                Some(list.iter().map(|p| Point::new(p[0], p[1])).collect())
            }
            None => None,
        };
        let ros2 = self.ros2.as_ref().map(|r| r.validate(id)).transpose()?;
        let body = match &self.body {
            RawBody::Simulated(_) => BodyParams::Simulated,
            RawBody::Ros2(b) => {
                if ros2.is_none() {
                    return Err(invalid("body.kind", "\"ros2\" needs a [ros2] table (the router to reach the robot)"));
                }
                if self.pacing != Pacing::RealTime {
                    return Err(invalid("pacing", "a ROS 2 body moves in real time: pacing must be \"real-time\""));
                }
                BodyParams::Ros2(b.validate()?)
            }
        };
        let core = AgentConfig {
            id,
            region,
            gains: shared.gains,
            coverage_sigma: shared.coverage_sigma,
            estimator: shared.estimator,
            centroid_method: shared.centroid_method,
            tracking: shared.tracking,
            range_m: shared.communication_range_m,
            cell_buffer: shared.cell_buffer(),
            pose_limits: shared.pose_limits,
        };
        Ok(AgentParams {
            core,
            start,
            swarm: self.swarm.clone(),
            swarm_size: self.swarm_size,
            max_robots,
            max_sensors: self.max_sensors,
            mode: self.mode,
            dt_s,
            retarget_period_s,
            steps_per_retarget,
            pacing: self.pacing,
            duration_s: self.duration_s,
            max_rounds: self.max_rounds,
            seed: self.seed.unwrap_or(u64::from(id)),
            start_readings: self.start_readings,
            sensor_positions,
            sync,
            async_,
            ros2,
            body,
        })
    }
}

impl AgentParams {
    /// Parses and validates a TOML document.
    ///
    /// # Errors
    /// [`ConfigLoadError::Parse`] or [`ConfigLoadError::Invalid`].
    ///
    /// ```
    /// use robot::config::{AgentParams, Mode};
    /// let p = AgentParams::from_toml_str("id = 2\nstart = [0.25, 0.75]").unwrap();
    /// assert_eq!((p.core.id, p.mode, p.steps_per_retarget), (2, Mode::Sync, 4)); // 0.2 / 0.05
    /// ```
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigLoadError> {
        Ok(RawConfig::from_str(text)?.validate()?)
    }
}

/// Reads a TOML file into a [`RawConfig`] (validate it after laying flags over it).
///
/// # Errors
/// [`ConfigLoadError::Read`] or [`ConfigLoadError::Parse`].
pub fn load(path: &Path) -> Result<RawConfig, ConfigLoadError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| ConfigLoadError::Read { path: path.display().to_string(), source })?;
    Ok(RawConfig::from_str(&text)?)
}

/// The first ```` ```toml ```` block of a module's docs (`source`), as TOML text: the
/// documented examples the config tests parse.
#[cfg(test)]
pub(crate) fn documented_toml(source: &str) -> String {
    source
        .lines()
        .skip_while(|l| !l.starts_with("//! ```toml"))
        .skip(1)
        .take_while(|l| !l.starts_with("//! ```"))
        .map(|l| l.trim_start_matches("//!").trim_start())
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density::CentroidMethod;
    use crate::estimation::Estimator;

    fn field_of(text: &str) -> &'static str {
        match AgentParams::from_toml_str(text) {
            Err(ConfigLoadError::Invalid(e)) => e.field,
            other => panic!("expected a validation error, got {other:?}"),
        }
    }

    #[test]
    fn minimal_config_takes_the_documented_defaults() {
        let p = AgentParams::from_toml_str("id = 0\nstart = [0.25, 0.25]").unwrap();
        assert_eq!(p.swarm, "cvt");
        assert_eq!((p.swarm_size, p.max_robots, p.max_sensors), (64, 64, 16));
        assert_eq!((p.mode, p.pacing), (Mode::Sync, Pacing::RealTime));
        assert_eq!((p.dt_s, p.retarget_period_s, p.steps_per_retarget), (0.05, 0.2, 4));
        assert_eq!(p.core.coverage_sigma, 100.0);
        assert_eq!((p.core.gains.kp, p.core.gains.kd), (3.0, 3.0));
        assert_eq!(p.core.estimator, Estimator::global());
        assert_eq!(p.core.centroid_method, CentroidMethod::Exact);
        assert_eq!(p.sync, BarrierParams::default());
        assert_eq!(p.async_, AsyncParams { period_s: 0.2, jitter_s: 0.0, phase_s: 0.0, max_pose_age_s: Some(1.0) });
        assert_eq!((p.duration_s, p.max_rounds, p.seed, p.start_readings), (None, None, 0, 0));
    }

    #[test]
    fn full_config_is_read() {
        let p = AgentParams::from_toml_str(
            r#"
            id = 3
            start = [1.5, 0.5]
            swarm = "lab-1"
            swarm-size = 16
            max-robots = 4
            max-sensors = 9
            mode = "async"
            region = [0.0, 0.0, 2.0, 1.0]
            coverage-sigma = 50.0
            dt-s = 0.01
            retarget-period-s = 0.1
            duration-s = 5.0
            max-rounds = 20
            seed = 42
            estimator = { kind = "zooming-grid" }
            centroid-method = { kind = "sampled", points-per-side = 50 }
            [gains]
            kp = 2.0
            kd = 1.0
            [sync]
            peer-timeout-s = 0.5
            [async]
            period-s = 0.15
            jitter-s = 0.05
            phase-s = 0.02
            max-pose-age-s = 1.0
            "#,
        )
        .unwrap();
        assert_eq!((p.core.id, p.start, p.swarm.as_str()), (3, Point::new(1.5, 0.5), "lab-1"));
        assert_eq!((p.max_robots, p.max_sensors, p.mode, p.steps_per_retarget), (4, 9, Mode::Async, 10));
        assert_eq!(p.core.estimator, Estimator::zooming_grid());
        assert_eq!(p.core.centroid_method, CentroidMethod::Sampled { points_per_side: 50 });
        assert_eq!(p.sync.peer_timeout_s, 0.5);
        assert_eq!(p.async_, AsyncParams { period_s: 0.15, jitter_s: 0.05, phase_s: 0.02, max_pose_age_s: Some(1.0) });
        assert_eq!((p.duration_s, p.max_rounds, p.seed), (Some(5.0), Some(20), 42));
    }

    #[test]
    fn unknown_keys_are_refused_by_name() {
        let e = AgentParams::from_toml_str("id = 0\nstart = [0.5, 0.5]\ndt = 0.1").unwrap_err();
        assert!(e.to_string().contains("dt"), "{e}");
        let e = AgentParams::from_toml_str("id = 0\nstart = [0.5, 0.5]\n[sync]\ntimeout = 1").unwrap_err();
        assert!(e.to_string().contains("timeout"), "{e}");
    }

    #[test]
    fn missing_id_and_start_are_named() {
        assert_eq!(field_of("start = [0.5, 0.5]"), "id");
        assert_eq!(field_of("id = 1"), "start");
    }

    #[test]
    fn out_of_range_values_are_named() {
        let base = "id = 1\nstart = [0.5, 0.5]\n";
        assert_eq!(field_of(&format!("{base}dt-s = 0.0")), "dt-s");
        assert_eq!(field_of(&format!("{base}dt-s = -1.0")), "dt-s");
        // 0.2 / 0.03 = 6.67 steps: not a whole multiple.
        assert_eq!(field_of(&format!("{base}dt-s = 0.03")), "retarget-period-s");
        assert_eq!(field_of(&format!("{base}region = [1.0, 0.0, 0.0, 1.0]")), "region");
        assert_eq!(field_of("id = 1\nstart = [1.5, 0.5]"), "start");
        assert_eq!(field_of(&format!("{base}coverage-sigma = -1.0")), "coverage-sigma");
        assert_eq!(field_of(&format!("{base}swarm = \"a/b\"")), "swarm");
        assert_eq!(field_of(&format!("{base}max-robots = 1")), "max-robots");
        assert_eq!(field_of(&format!("{base}max-rounds = 0")), "max-rounds");
        assert_eq!(field_of(&format!("{base}[gains]\nkp = 0.0\nkd = 3.0")), "gains.kp");
        assert_eq!(field_of(&format!("{base}[sync]\npeer-timeout-s = 0.0")), "sync.peer-timeout-s");
        assert_eq!(field_of(&format!("{base}[async]\njitter-s = 0.3")), "async.jitter-s");
        assert_eq!(field_of(&format!("{base}mode = \"async\"\npacing = \"as-fast-as-possible\"")), "pacing");
    }

    #[test]
    fn the_documented_example_parses_to_the_defaults() {
        // The module docs' TOML block, with `id` and `start` set and every other key at its
        // documented default: it must mean exactly what an empty file means.
        let block = documented_toml(include_str!("mod.rs"));
        let documented = RawConfig::from_str(&block).unwrap_or_else(|e| panic!("{e}\n{block}"));
        let defaults =
            RawConfig { id: Some(0), start: Some([0.25, 0.25]), max_robots: Some(64), ..RawConfig::default() };
        assert_eq!(documented, defaults);
    }

    #[test]
    fn bad_mode_is_refused() {
        let e = AgentParams::from_toml_str("id = 0\nstart = [0.5, 0.5]\nmode = \"lockstep\"").unwrap_err();
        assert!(e.to_string().contains("lockstep") || e.to_string().contains("mode"), "{e}");
    }

    /// Issue 12, bad config: each was accepted (a quorum of nobody, gains that overflow
    /// the body, a robot larger than the region, grids that abort on allocation).
    #[test]
    fn values_beyond_what_a_run_can_use_are_refused_by_field() {
        let base = "id = 0\nstart = [0.5, 0.5]\nmax-robots = 4\n";
        for (extra, field) in [
            ("[sync]\nstart-quorum = 0", "sync.start-quorum"),
            ("[sync]\nstart-quorum = 5", "sync.start-quorum"),
            ("[gains]\nkp = 1e300", "gains.kp"),
            ("robot-radius-m = 10.0\nbuffered-cells = true", "robot-radius-m"),
            ("buffered-cells = true", "buffered-cells"),
            ("estimator = { kind = \"global\", grid-per-side = 1000000 }", "estimator"),
            ("estimator = { kind = \"zooming-grid\", initial-step-fraction = 0.0 }", "estimator"),
            ("centroid-method = { kind = \"sampled\", points-per-side = 0 }", "centroid-method"),
        ] {
            assert_eq!(field_of(&format!("{base}{extra}")), field, "{extra}");
        }
    }
}

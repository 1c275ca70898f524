//! Scenarios: what a run simulates, as TOML with documented defaults.
//!
//! Why one long file: the scenario file, its validation and the configuration it
//! hands each robot are one type's; about 540 lines before the tests, half of them docs.
//!
//! A scenario names a region, a light (possibly moving), robots and static sensors, the
//! controller's parameters and how long to run. [`Scenario::from_str`] parses and
//! validates a TOML literal (every error names the field); [`Scenario::load`] reads a
//! file or a shipped preset by name.
//!
//! ```toml
//! name = "example"
//! region = [0.0, 0.0, 1.0, 1.0]      # [x0, y0, x1, y1], metres
//! duration-s = 10.0                  # default 10
//! dt-s = 0.05                        # body integration step, default 0.05
//! retarget-period-s = 0.2            # new targets every 0.2 s (a multiple of dt-s)
//! coverage-sigma = 100.0             # drop-off of the coverage Gaussian, 1/m^2
//! convergence-tolerance = 0.01       # metres between a robot and its centroid (at most a fifth of its cell's size)
//! seed = 0                           # RNG seed (noise, random placements)
//! estimator = { kind = "global" }    # or { kind = "zooming-grid" }
//! centroid-method = { kind = "exact" } # or { kind = "sampled", points-per-side = 100 }
//! [gains]                            # kp = kd = 3 by default
//! [light]                            # position, c = 1, sigma = 0.3; motion = static
//! position = [0.0, 0.0]
//! motion = { kind = "circle", center = [0.5, 0.5], radius = 0.3, period-s = 20.0 }
//! # or { kind = "line", to = [x, y], period-s }, or
//! # { kind = "random-walk", speed-m-per-s = 0.03, turn-std-rad = 0.5, step-s = 0.5 }
//! [robots]                           # grid = [nx, ny], or positions = [[x, y], ...], or random = n
//! grid = [2, 2]
//! [sensors]                          # the same three forms; noise-std, ambient
//! grid = [3, 3]
//! noise-std = 0.0                    # multiplicative log-normal noise, std of log(i)
//! ```
//!
//! A scenario's keys, defaults, validation and presets are here (about 600 lines before
//! the tests); placements (`placement`), joins and deaths (`events`) and `--set`
//! (`overrides`) in modules of their own.

use std::path::Path;

use rand::{Rng, SeedableRng};
use robot::config::Parameters;
use robot::config::{Mode, Pacing, RawAsync, RawConfig, RawSync};
use robot::geometry::{ConvexPolygon, Point};
use sensor::light::LightSource;
use serde::Deserialize;

use crate::light::{LightMotion, LightPath};

mod events;
mod overrides;
mod placement;

use events::lifetimes;
pub use events::{Lifetime, SwarmEvent};
use overrides::apply_override;
use placement::place;
pub use placement::{MAX_PLACED, Placement};

/// Scenario runs give their robots this many times the agent's own peer timeout
/// ([`robot::node::barrier::BarrierParams`]'s default) unless `[sync] peer-timeout-s` says
/// otherwise: a scenario's processes share one host, often a loaded CI machine or a
/// debug build, where a robot's round can take longer than on its own computer.
/// Multi-process runs of many agents a core lengthen it further
/// (`crate::process::shared_host_peer_timeout_s`).
pub const PEER_TIMEOUT_FACTOR: f64 = 2.0;

/// The peer timeout of a scenario that gives none, seconds: [`PEER_TIMEOUT_FACTOR`] times
/// the agent's default.
#[must_use]
pub fn default_peer_timeout_s() -> f64 {
    PEER_TIMEOUT_FACTOR * robot::node::barrier::BarrierParams::default().peer_timeout_s
}

/// A robot is converged once its centroid is within this share of its cell's size (or
/// `convergence-tolerance`, whichever is smaller): see [`Scenario::tolerance_in`].
pub const CONVERGENCE_SHARE_OF_CELL: f64 = 0.2;

/// The scenario's `[sync]` table.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct SyncSpec {
    /// A sync member silent this long is dropped, and by default an async neighbour's
    /// pose this old is forgotten, seconds (default: [`Scenario::peer_timeout_s`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peer_timeout_s: Option<f64>,
}

/// Shipped presets: name and TOML text.
pub const PRESETS: &[(&str, &str)] = &[
    ("paper", include_str!("../../scenarios/paper.toml")),
    ("light-middle", include_str!("../../scenarios/light-middle.toml")),
    ("light-edge", include_str!("../../scenarios/light-edge.toml")),
    ("light-corner", include_str!("../../scenarios/light-corner.toml")),
    ("circle", include_str!("../../scenarios/circle.toml")),
    ("circle-feed-forward", include_str!("../../scenarios/circle-feed-forward.toml")),
    ("line", include_str!("../../scenarios/line.toml")),
    ("random-walk", include_str!("../../scenarios/random-walk.toml")),
    ("swarm-100", include_str!("../../scenarios/swarm-100.toml")),
    ("straggler", include_str!("../../scenarios/straggler.toml")),
    ("lossy-network", include_str!("../../scenarios/lossy-network.toml")),
    ("crowded", include_str!("../../scenarios/crowded.toml")),
    ("robot-dies", include_str!("../../scenarios/robot-dies.toml")),
    ("robot-joins", include_str!("../../scenarios/robot-joins.toml")),
    ("range-limited", include_str!("../../scenarios/range-limited.toml")),
    ("swarm-1000", include_str!("../../scenarios/swarm-1000.toml")),
    ("swarm32", include_str!("../../scenarios/swarm32.toml")),
    ("spread-out", include_str!("../../scenarios/spread-out.toml")),
    ("swarm-local", include_str!("../../scenarios/swarm-local.toml")),
    ("swarm-100k", include_str!("../../scenarios/swarm-100k.toml")),
];

/// Why a scenario is unusable. Every variant names the field.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioLoadError {
    /// The TOML does not parse or has unknown or mistyped keys.
    #[error("scenario TOML")]
    Toml(#[from] toml::de::Error),
    /// Neither a readable file nor a preset name.
    #[error("scenario {name:?} is neither a readable file ({io}) nor a preset ({presets})")]
    NotFound { name: String, io: std::io::Error, presets: String },
    /// A field has a value out of range.
    #[error("scenario field `{field}`: {problem}")]
    Invalid { field: &'static str, problem: String },
    /// A `KEY=VALUE` override is malformed.
    #[error("override {text:?}: {problem}")]
    Override { text: String, problem: String },
}

fn invalid(field: &'static str, problem: impl Into<String>) -> ScenarioLoadError {
    ScenarioLoadError::Invalid { field, problem: problem.into() }
}

/// The light: eq. 5's source and how it moves.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct LightSpec {
    /// Position at t = 0 (or the start of the motion), metres.
    pub position: [f64; 2],
    /// Intensity `c`, default 1.
    #[serde(default = "one")]
    pub c: f64,
    /// Drop-off exponent, default 0.3 (the paper's).
    #[serde(default = "paper_drop_off")]
    pub sigma: f64,
    /// Motion, default static.
    #[serde(default)]
    pub motion: LightMotion,
}

fn one() -> f64 {
    1.0
}
fn paper_drop_off() -> f64 {
    0.3
}
fn default_duration() -> f64 {
    10.0
}
fn default_tolerance() -> f64 {
    0.01
}

/// The scenario as written in TOML.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub struct ScenarioFile {
    /// Short name, used in reports.
    pub name: String,
    /// One line on what the scenario shows.
    #[serde(default)]
    pub description: String,
    /// Simulated time, seconds (default 10).
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Convergence tolerance, metres (default 0.01).
    #[serde(default = "default_tolerance")]
    pub convergence_tolerance: f64,
    /// RNG seed (default 0).
    #[serde(default)]
    pub seed: u64,
    /// Robots carry a light sensor of their own (simulator only): at every retarget each
    /// robot reads the light where it stands (with the sensors' noise and ambient) and
    /// keeps its last [`crate::sim::lockstep::ONBOARD_HISTORY`] such readings next to the
    /// static ones. Default false.
    #[serde(default)]
    pub onboard_sensors: bool,
    /// The light.
    pub light: LightSpec,
    /// Robot placement.
    pub robots: Placement,
    /// Sensor placement and noise.
    pub sensors: Placement,
    /// Sync mode: the robots' peer timeout.
    #[serde(default)]
    pub sync: SyncSpec,
    /// Async mode: the robots' own clocks (defaults: the retarget period, no jitter,
    /// phases spread over one period).
    #[serde(default, rename = "async")]
    pub async_clock: AsyncClockSpec,
    /// The simulated network (default: no delay, no loss).
    #[serde(default)]
    pub network: NetworkSpec,
    /// Robots that die or join during the run, `[[events]]` (default: none).
    #[serde(default)]
    pub events: Vec<SwarmEvent>,
    /// The robots' parameters, the section the agent config shares
    /// ([`robot::config::Parameters`]: region, coverage-sigma, dt-s, retarget-period-s,
    /// gains, estimator, centroid-method, tracking, communication-range-m,
    /// robot-radius-m, buffered-cells, pose-limits), one spelling and one set of defaults.
    #[serde(flatten)]
    pub parameters: Parameters,
    /// Keys neither the scenario nor the shared section knows: refused when loaded.
    #[serde(flatten)]
    pub unknown: toml::Table,
}

/// Async mode: each robot's clock.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct AsyncClockSpec {
    /// Update period, seconds (default: `retarget-period-s`).
    pub period_s: Option<f64>,
    /// Each interval is the period plus uniform noise in [-jitter, +jitter], seconds.
    pub jitter_s: f64,
    /// Phases are drawn uniformly in [0, phase-spread-s) (default: one period).
    pub phase_spread_s: Option<f64>,
    /// Forget a neighbour whose latest pose is older than this, seconds (default: the
    /// peer timeout, `[sync] peer-timeout-s`).
    pub max_pose_age_s: Option<f64>,
    /// One robot whose clock runs `slowdown` times slower than the others (async only:
    /// in sync the barrier waits for it and virtual time does not see the wait).
    pub straggler: Option<StragglerSpec>,
}

/// A slow robot: `straggler = { robot = 0, slowdown = 10.0 }` in `[async]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct StragglerSpec {
    /// Its id (index in `[robots]`).
    pub robot: u32,
    /// Its update period over everyone else's (>= 1).
    pub slowdown: f64,
}

/// The simulated network between robots (poses) and from sensors (readings).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct NetworkSpec {
    /// Delivery delay, seconds.
    pub delay_s: f64,
    /// Extra delay drawn uniformly in [0, delay-jitter-s), seconds.
    pub delay_jitter_s: f64,
    /// Probability that a message is lost, in [0, 1).
    pub loss: f64,
}

/// A validated scenario, ready to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The file it came from, as parsed.
    pub file: ScenarioFile,
    /// The region.
    pub region: ConvexPolygon,
    /// Robot start positions, by id (the `[robots]`, then the joiners).
    pub robots: Vec<Point>,
    /// When each robot runs, by id.
    pub lifetimes: Vec<Lifetime>,
    /// Sensor positions, by id.
    pub sensors: Vec<Point>,
    /// The light at t = 0.
    pub light: LightSource,
    /// Where the light is at any time.
    pub light_path: LightPath,
    /// Steps of `dt-s` between retargets.
    pub steps_per_retarget: u32,
    /// Total steps.
    pub steps: u32,
}

impl Scenario {
    /// Parses and validates a TOML scenario.
    ///
    /// # Errors
    /// [`ScenarioLoadError`] naming the field for unknown keys, bad types or bad values.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(toml_text: &str) -> Result<Self, ScenarioLoadError> {
        let file: ScenarioFile = toml::from_str(toml_text)?;
        Self::validate(file)
    }

    /// Loads a scenario file, or a preset by name when no such file exists.
    ///
    /// # Errors
    /// [`ScenarioLoadError::NotFound`] if it is neither; parse and validation errors.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioLoadError> {
        Self::validate(Self::load_file(name_or_path)?)
    }

    /// Reads and parses (without validating) a scenario file or preset, so that a caller
    /// can override fields (the seed, say) before [`Scenario::from_file`].
    ///
    /// # Errors
    /// [`ScenarioLoadError::NotFound`] or a TOML error.
    pub fn load_file(name_or_path: &str) -> Result<ScenarioFile, ScenarioLoadError> {
        Self::load_file_with(name_or_path, &[])
    }

    /// [`Scenario::load_file`] with `KEY=VALUE` overrides applied to the TOML before it is
    /// read: `KEY` is a dotted path (`seed`, `robots.random`, `async.jitter-s`), `VALUE`
    /// a TOML value (`3`, `true`, `[0.5, 0.5]`, `{ kind = "feed-forward" }`; anything
    /// else is a string).
    ///
    /// ```
    /// use harness::scenario::Scenario;
    /// let file = Scenario::load_file_with("paper", &["seed=7".into(), "robots.random=6".into()]).unwrap();
    /// assert_eq!((file.seed, file.robots.random), (7, Some(6)));
    /// ```
    ///
    /// # Errors
    /// [`ScenarioLoadError::NotFound`], a TOML error, or
    /// [`ScenarioLoadError::Override`] for a malformed override.
    pub fn load_file_with(name_or_path: &str, overrides: &[String]) -> Result<ScenarioFile, ScenarioLoadError> {
        let text = match std::fs::read_to_string(Path::new(name_or_path)) {
            Ok(text) => text,
            Err(io) => match PRESETS.iter().find(|(n, _)| *n == name_or_path) {
                Some((_, text)) => (*text).to_string(),
                None => {
                    return Err(ScenarioLoadError::NotFound {
                        name: name_or_path.to_string(),
                        io,
                        presets: PRESETS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
                    });
                }
            },
        };
        let mut table: toml::Table = toml::from_str(&text)?;
        for text in overrides {
            apply_override(&mut table, text)?;
        }
        let file: ScenarioFile = table.try_into()?;
        robot::config::parameters::refuse_unknown(&file.unknown)
            .map_err(|e| ScenarioLoadError::Toml(<toml::de::Error as serde::de::Error>::custom(e)))?;
        Ok(file)
    }

    /// Validates a parsed scenario.
    ///
    /// # Errors
    /// [`ScenarioLoadError::Invalid`] naming the field.
    pub fn from_file(file: ScenarioFile) -> Result<Self, ScenarioLoadError> {
        Self::validate(file)
    }

    fn validate(file: ScenarioFile) -> Result<Self, ScenarioLoadError> {
        let shared = file.parameters.validate().map_err(|e| invalid(e.field, e.reason))?;
        let region = shared.region;
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(field, format!("must be positive and finite, got {v}")))
            }
        };
        positive("duration-s", file.duration_s)?;
        positive("convergence-tolerance", file.convergence_tolerance)?;
        positive("light.c", file.light.c)?;
        // sigma = 0 would put all the light at one point and none at the sensors: every
        // reading underflows and the estimate is hollow.
        positive("light.sigma", file.light.sigma)?;
        if let Some(t) = file.sync.peer_timeout_s {
            positive("sync.peer-timeout-s", t)?;
        }
        let steps_per_retarget = f64::from(shared.steps_per_retarget);
        let steps = (file.duration_s / shared.dt_s).round();
        if steps > 1e8 {
            return Err(invalid("duration-s", "more than 1e8 steps"));
        }
        let light_position = Point::new(file.light.position[0], file.light.position[1]);
        if !region.contains(light_position) {
            return Err(invalid("light.position", "must lie in the region"));
        }
        file.light.motion.validate().map_err(|p| invalid("light.motion", p.to_string()))?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(file.seed);
        let mut robots = place("robots", &file.robots, &region, &mut rng)?;
        let sensors = place("sensors", &file.sensors, &region, &mut rng)?;
        if robots.is_empty() {
            return Err(invalid("robots", "no robots"));
        }
        if !(file.sensors.noise_std.is_finite() && file.sensors.noise_std >= 0.0) {
            return Err(invalid("sensors.noise-std", "must be finite and >= 0"));
        }
        if !(file.sensors.ambient.is_finite() && file.sensors.ambient >= 0.0) {
            return Err(invalid("sensors.ambient", "must be finite and >= 0"));
        }
        let a = &file.async_clock;
        for (field, v) in [
            ("async.period-s", a.period_s),
            ("async.phase-spread-s", a.phase_spread_s),
            ("async.max-pose-age-s", a.max_pose_age_s),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(invalid(field, format!("must be positive and finite, got {v}")));
            }
        }
        if let Some(st) = a.straggler {
            if !(st.slowdown.is_finite() && st.slowdown >= 1.0) {
                return Err(invalid(
                    "async.straggler.slowdown",
                    format!("must be finite and >= 1, got {}", st.slowdown),
                ));
            }
            if st.robot as usize >= robots.len() {
                return Err(invalid(
                    "async.straggler.robot",
                    format!("robot {} does not exist ({} robots)", st.robot, robots.len()),
                ));
            }
        }
        let period = a.period_s.unwrap_or(file.parameters.retarget_period_s);
        if !(a.jitter_s.is_finite() && a.jitter_s >= 0.0 && a.jitter_s < period) {
            return Err(invalid("async.jitter-s", format!("must be in [0, period = {period}), got {}", a.jitter_s)));
        }
        let n = &file.network;
        for (field, v) in [("network.delay-s", n.delay_s), ("network.delay-jitter-s", n.delay_jitter_s)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(field, format!("must be finite and >= 0, got {v}")));
            }
        }
        if !(n.loss >= 0.0 && n.loss < 1.0) {
            return Err(invalid("network.loss", format!("must be in [0, 1), got {}", n.loss)));
        }
        let lifetimes = lifetimes(&file, &region, &mut robots)?;
        let light = LightSource { position: light_position, c: file.light.c, sigma: file.light.sigma };
        let light_path =
            LightPath::new(file.light.motion, light_position, region.bounding_box(), file.duration_s, file.seed);
        Ok(Self {
            light_path,
            region,
            robots,
            lifetimes,
            sensors,
            light,
            steps_per_retarget: steps_per_retarget as u32,
            steps: steps as u32,
            file,
        })
    }

    /// The links of the scenario's `[network]` (delay, jitter, loss).
    #[must_use]
    pub fn link_model(&self) -> crate::sim::network::LinkModel {
        let n = self.file.network;
        crate::sim::network::LinkModel { delay_s: n.delay_s, jitter_s: n.delay_jitter_s, loss: n.loss, duplicate: 0.0 }
    }

    /// Sync rounds in the run: `duration-s / retarget-period-s`, at least 1.
    #[must_use]
    pub fn sync_rounds(&self) -> u64 {
        (self.file.duration_s / self.file.parameters.retarget_period_s).round().max(1.0) as u64
    }

    /// The phase of robot `id`'s async clock, seconds: drawn uniformly over
    /// `[async] phase-spread-s` (default one period) from the scenario's seed, the same in
    /// every run of the scenario.
    #[must_use]
    pub fn async_phase_s(&self, id: u32) -> f64 {
        let clock = self.file.async_clock;
        let period = clock.period_s.unwrap_or(self.file.parameters.retarget_period_s);
        let spread = clock.phase_spread_s.unwrap_or(period);
        if spread <= 0.0 {
            return 0.0;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.file.seed);
        rng.set_stream(0xA5);
        let mut phase = 0.0;
        for _ in 0..=id {
            phase = rng.random_range(0.0..spread);
        }
        phase
    }

    /// The simulated light at scenario time `t_s` as the sensors hear it, stamped
    /// `timestamp_ns`.
    #[must_use]
    pub fn light_truth(&self, t_s: f64, timestamp_ns: u64) -> bus_schema::message::LightTruthMsg {
        let (p, v) = self.light_path.state_at(t_s);
        bus_schema::message::LightTruthMsg {
            position: [p.x, p.y],
            velocity: [v.x, v.y],
            c: self.light.c,
            sigma: self.light.sigma,
            timestamp_ns,
        }
    }

    /// The convergence tolerance of a robot in `cell`, metres: `convergence-tolerance`,
    /// or a [`CONVERGENCE_SHARE_OF_CELL`] of the cell's size (the square root of its
    /// area) when that is smaller, so a dense swarm, whose cells are smaller than the
    /// absolute tolerance, is not converged before it has moved.
    #[must_use]
    pub fn tolerance_in(&self, cell: &ConvexPolygon) -> f64 {
        self.file.convergence_tolerance.min(CONVERGENCE_SHARE_OF_CELL * cell.area().max(0.0).sqrt())
    }

    /// How old an async neighbour's latest pose may be before it is forgotten, seconds.
    #[must_use]
    pub fn max_pose_age_s(&self) -> f64 {
        self.file.async_clock.max_pose_age_s.unwrap_or_else(|| self.peer_timeout_s())
    }

    /// A sync member silent this long is dropped, seconds: `[sync] peer-timeout-s`, or
    /// [`default_peer_timeout_s`].
    #[must_use]
    pub fn peer_timeout_s(&self) -> f64 {
        self.file.sync.peer_timeout_s.unwrap_or_else(default_peer_timeout_s)
    }

    /// The configuration robot `id` runs with: the one place a scenario becomes a robot's
    /// parameters. The in-process simulator validates it into the node's parameters;
    /// multi-process runs write it as the `agent` child's TOML. `mode` and `pacing` are the
    /// run's, `start_quorum` the robots it waits to know (itself included); a sync robot
    /// stops after the run's last round, however late it joined.
    #[must_use]
    pub fn agent_config(&self, id: u32, mode: Mode, pacing: Pacing, start_quorum: usize) -> RawConfig {
        let f = &self.file;
        let i = id as usize;
        let start = self.robots.get(i).map(|p| [p.x, p.y]);
        let joins_at_s = self.lifetimes.get(i).map_or(0.0, |l| l.joins_at_s);
        let clock = f.async_clock;
        let period = clock.period_s.unwrap_or(f.parameters.retarget_period_s);
        let slowdown = clock.straggler.filter(|st| st.robot == id).map_or(1.0, |st| st.slowdown);
        let (duration_s, max_rounds) = match mode {
            Mode::Sync => (None, Some(self.sync_rounds())),
            Mode::Async => (Some((f.duration_s - joins_at_s).max(f.parameters.retarget_period_s)), None),
        };
        RawConfig {
            id: Some(id),
            start,
            max_robots: Some(u32::try_from(self.robots.len()).unwrap_or(u32::MAX)),
            max_sensors: u32::try_from(self.sensors.len()).unwrap_or(u32::MAX),
            mode,
            parameters: f.parameters.clone(),
            pacing: if mode == Mode::Async { Pacing::RealTime } else { pacing },
            duration_s,
            max_rounds,
            seed: Some(f.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ u64::from(id)),
            start_readings: u32::try_from(self.sensors.len()).unwrap_or(u32::MAX),
            sensor_positions: Some(self.sensors.iter().map(|q| [q.x, q.y]).collect()),
            // 32 debug agents on 2 cores take ~25 s to all come up.
            start_timeout_s: 120.0,
            sync: RawSync { peer_timeout_s: self.peer_timeout_s(), start_quorum: self.local_quorum(i, start_quorum) },
            async_: RawAsync {
                period_s: Some(period * slowdown),
                jitter_s: clock.jitter_s,
                // Drawn in id order (O(id) per robot): only async robots have a phase.
                phase_s: if mode == Mode::Async { self.async_phase_s(id) } else { 0.0 },
                max_pose_age_s: Some(self.max_pose_age_s()),
            },
            ..RawConfig::default()
        }
    }

    /// The start quorum of robot `i` given the swarm's, `quorum`: with a communication
    /// range a robot hears only the robots near it (`robot::node::neighbourhood`), so it
    /// waits for those within its listen radius at the start; a robot that joins mid-run
    /// cannot know who is near then, and waits for nobody (it jumps to its neighbours'
    /// round once it hears them).
    fn local_quorum(&self, i: usize, quorum: usize) -> usize {
        let Some(range_m) = self.file.parameters.communication_range_m else { return quorum };
        if quorum <= 1 {
            // Nobody to wait for: the O(N) count below would make a swarm's configs O(N^2).
            return quorum;
        }
        if self.lifetimes.get(i).is_some_and(|l| l.joins_mid_run()) {
            return 1;
        }
        let Some(&me) = self.robots.get(i) else { return quorum };
        let radius = robot::node::neighbourhood::listen_radius_m(range_m);
        let near = self
            .robots
            .iter()
            .enumerate()
            .filter(|&(j, p)| {
                j != i && !self.lifetimes.get(j).is_some_and(|l| l.joins_mid_run()) && (*p - me).norm() <= radius
            })
            .count();
        quorum.min(near + 1)
    }

    /// The time of the last `[[events]]` entry (0 without events): convergence counts from
    /// there.
    pub fn settled_from_s(&self) -> f64 {
        self.file
            .events
            .iter()
            .map(|e| match *e {
                SwarmEvent::Dies { at_s, .. } | SwarmEvent::Joins { at_s, .. } => at_s,
            })
            .fold(0.0, f64::max)
    }

    /// The robots' cell buffer: their radius when `buffered-cells` is on.
    pub fn cell_buffer(&self) -> Option<robot::safety::CellBuffer> {
        self.file.parameters.cell_buffer()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot::density::CentroidMethod;
    use robot::estimation::Estimator;

    /// An error and its causes, as the command line prints them.
    fn told(e: &dyn std::error::Error) -> String {
        let mut text = e.to_string();
        let mut cause = e.source();
        while let Some(c) = cause {
            text += ": ";
            text += &c.to_string();
            cause = c.source();
        }
        text
    }

    #[test]
    fn the_paper_preset_is_section_v() {
        let s = Scenario::load("paper").unwrap();
        assert_eq!(
            s.robots,
            vec![Point::new(0.25, 0.25), Point::new(0.75, 0.25), Point::new(0.25, 0.75), Point::new(0.75, 0.75)]
        );
        assert_eq!(s.sensors.len(), 9);
        assert!((s.sensors[0] - Point::new(1.0 / 6.0, 1.0 / 6.0)).norm() < 1e-15);
        assert!((s.sensors[4] - Point::new(0.5, 0.5)).norm() < 1e-15);
        assert_eq!((s.steps_per_retarget, s.steps), (4, 200));
        assert_eq!(
            (s.file.parameters.gains.kp, s.file.parameters.gains.kd, s.file.parameters.coverage_sigma),
            (3.0, 3.0, 100.0)
        );
        assert_eq!(s.light, LightSource { position: Point::new(0.0, 0.0), c: 1.0, sigma: 0.3 });
    }

    const MINIMAL: &str = "name = \"m\"\nregion = [0.0, 0.0, 1.0, 1.0]\n[light]\nposition = [0.5, 0.5]\n[robots]\ngrid = [1, 1]\n[sensors]\ngrid = [2, 2]\n";

    #[test]
    fn every_preset_is_valid() {
        for (name, text) in PRESETS {
            let s = Scenario::from_str(text).unwrap_or_else(|e| panic!("preset {name}: {e}"));
            assert_eq!(s.file.name, *name);
        }
    }

    #[test]
    fn defaults_are_the_papers() {
        let s = Scenario::from_str(MINIMAL).unwrap();
        assert_eq!((s.file.parameters.dt_s, s.file.parameters.retarget_period_s, s.file.duration_s), (0.05, 0.2, 10.0));
        assert_eq!(s.light.sigma, 0.3);
    }

    #[test]
    fn a_straggler_must_exist_and_be_slower() {
        let paper = PRESETS.iter().find(|(n, _)| *n == "paper").unwrap().1;
        let with = |s: &str| Scenario::from_str(&format!("{paper}\n[async]\nstraggler = {s}\n"));
        assert!(with("{ robot = 3, slowdown = 10.0 }").is_ok());
        let err = with("{ robot = 4, slowdown = 10.0 }").unwrap_err().to_string();
        assert!(err.contains("async.straggler.robot"), "{err}");
        let err = with("{ robot = 0, slowdown = 0.5 }").unwrap_err().to_string();
        assert!(err.contains("async.straggler.slowdown"), "{err}");
    }

    #[test]
    fn unknown_keys_are_refused_by_name() {
        let err = Scenario::from_str(&format!("{MINIMAL}\n[gains]\nkp = 1.0\nkq = 2.0\n")).unwrap_err();
        assert!(told(&err).contains("kq"), "{err}");
    }

    #[test]
    fn bad_values_name_their_field() {
        let zero_dt = MINIMAL.replace("region", "dt-s = 0.0\nregion");
        assert!(Scenario::from_str(&zero_dt).unwrap_err().to_string().contains("dt-s"));
        let negative_gain = format!("{MINIMAL}\n[gains]\nkp = -3.0\nkd = 3.0\n");
        assert!(Scenario::from_str(&negative_gain).unwrap_err().to_string().contains("gains"));
        let odd_period = MINIMAL.replace("region", "retarget-period-s = 0.07\nregion");
        assert!(Scenario::from_str(&odd_period).unwrap_err().to_string().contains("retarget-period-s"));
        let outside = MINIMAL.replace("grid = [1, 1]", "positions = [[2.0, 0.5]]");
        assert!(Scenario::from_str(&outside).unwrap_err().to_string().contains("robots"));
    }

    #[test]
    fn nested_options_are_kebab_case_and_partial_gains_keep_defaults() {
        let text = MINIMAL.replace(
            "[light]",
            "centroid-method = { kind = \"sampled\", points-per-side = 50 }\nestimator = { kind = \"zooming-grid\", min-step-fraction = 1e-4 }\n[gains]\nkd = 2.0\n[light]",
        );
        let s = Scenario::from_str(&text).unwrap();
        assert_eq!(s.file.parameters.centroid_method, CentroidMethod::Sampled { points_per_side: 50 });
        assert!(
            matches!(s.file.parameters.estimator, Estimator::ZoomingGrid { min_step_fraction, .. } if min_step_fraction == 1e-4)
        );
        assert_eq!((s.file.parameters.gains.kp, s.file.parameters.gains.kd), (3.0, 2.0));
    }

    #[test]
    fn overrides_set_nested_keys_replace_placements_and_name_bad_ones() {
        let file = Scenario::load_file_with(
            "paper",
            &["async.jitter-s=0.01".into(), "tracking={ kind = \"feed-forward\" }".into(), "name=other".into()],
        )
        .unwrap();
        assert_eq!(file.async_clock.jitter_s, 0.01);
        assert!(matches!(file.parameters.tracking, robot::tracking::Tracking::FeedForward { .. }));
        assert_eq!(file.name, "other");
        // `robots.random` replaces the preset's grid instead of conflicting with it.
        let s = Scenario::from_file(Scenario::load_file_with("paper", &["robots.random=7".into()]).unwrap()).unwrap();
        assert_eq!(s.robots.len(), 7);
        let err = Scenario::load_file_with("paper", &["seed".into()]).unwrap_err();
        assert!(matches!(err, ScenarioLoadError::Override { .. }), "{err}");
        let err = Scenario::load_file_with("paper", &["seed.x=1".into()]).unwrap_err();
        assert!(err.to_string().contains("not a table"), "{err}");
        let err = Scenario::load_file_with("paper", &["no-such-key=1".into()]).unwrap_err();
        assert!(told(&err).contains("no-such-key"), "{err}");
    }

    #[test]
    fn events_add_joiners_after_the_robots_and_end_lifetimes() {
        let text = format!(
            "{MINIMAL}\n[[events]]\nkind = \"joins\"\nat-s = 2.0\nposition = [0.9, 0.9]\n[[events]]\nkind = \"dies\"\nat-s = 3.0\nrobot = 0\n"
        );
        let s = Scenario::from_str(&text).unwrap();
        assert_eq!(s.robots, vec![Point::new(0.5, 0.5), Point::new(0.9, 0.9)]);
        assert!(s.lifetimes[0].alive_at(2.95) && !s.lifetimes[0].alive_at(3.0));
        assert!(!s.lifetimes[1].alive_at(1.95) && s.lifetimes[1].alive_at(2.0));
        assert_eq!(s.settled_from_s(), 3.0);
        for (bad, field) in [
            ("kind = \"dies\"\nat-s = 3.0\nrobot = 5", "events.robot"),
            ("kind = \"dies\"\nat-s = 30.0\nrobot = 0", "events.at-s"),
            ("kind = \"joins\"\nat-s = 1.0\nposition = [2.0, 0.5]", "events.position"),
        ] {
            let err = Scenario::from_str(&format!("{MINIMAL}\n[[events]]\n{bad}\n")).unwrap_err().to_string();
            assert!(err.contains(field), "{bad}: {err}");
        }
    }

    #[test]
    fn buffered_cells_need_a_radius() {
        let err = Scenario::from_str(&MINIMAL.replace("region", "buffered-cells = true\nregion")).unwrap_err();
        assert!(err.to_string().contains("buffered-cells"), "{err}");
        let ok = Scenario::from_str(&MINIMAL.replace("region", "buffered-cells = true\nrobot-radius-m = 0.05\nregion"));
        assert_eq!(ok.unwrap().cell_buffer(), Some(robot::safety::CellBuffer { robot_radius_m: 0.05 }));
    }

    #[test]
    fn a_missing_file_that_is_no_preset_is_reported() {
        let err = Scenario::load("/no/such/scenario.toml").unwrap_err();
        assert!(matches!(err, ScenarioLoadError::NotFound { .. }));
        assert!(err.to_string().contains("paper"));
    }
}

//! The sensor's TOML configuration and its validation into [`SensorParams`].
//!
//! ```toml
//! id = 3                    # sensor id, unique within the swarm (required)
//! position = [0.5, 0.5]     # sensor position [x, y], metres (required)
//! swarm = "lab"             # swarm name (optional; default: the --swarm argument, "cvt")
//! swarm-size = 64           # processes on the bus, iceoryx2 QoS, the same in every
//!                           # process (optional; default: --swarm-size, 64)
//! rate-hz = 10.0            # readings per second, > 0 (default 10)
//!
//! # Exactly one source table; default: [source.simulated] with its defaults.
//! [source.simulated]
//! noise-std = 0.0           # std of log(intensity): multiplicative log-normal noise (default 0)
//! ambient = 0.0             # constant interference added after the noise, >= 0 (default 0)
//! seed = 0                  # RNG seed; the stream is also keyed by the id (default 0)
//!
//! # [source.iio]
//! # path = "/sys/bus/iio/devices/iio:device0/in_illuminance_raw"
//! #                         # default: the first /sys/bus/iio/devices/*/in_illuminance_raw
//! # scale = 1.0             # reading = (raw + offset) * scale; scale > 0 (default 1)
//! # offset = 0.0            # (default 0)
//!
//! # [source.replay]
//! # path = "readings.csv"   # CSV, header `t_s,intensity` or `intensity` (required)
//! # at-end = "stop"         # "stop" (the node exits) or "loop" (default "stop")
//! ```
//!
//! Parsing ([`SensorConfig::from_str`]) is pure; [`SensorConfig::load`] only adds the file
//! read. [`SensorConfig::validate`] turns the raw values into [`SensorParams`] once and
//! names the offending field in its [`SensorConfigError`].

use std::path::{Path, PathBuf};

use bus_schema::topic::{SwarmName, SwarmNameParseError};
use serde::Deserialize;

/// Default readings per second.
pub const DEFAULT_RATE_HZ: f64 = 10.0;

/// The configuration as written in TOML (kebab-case keys, unknown keys refused).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct SensorConfig {
    /// Sensor id, unique within the swarm.
    pub id: u32,
    /// Sensor position `[x, y]`, metres.
    pub position: [f64; 2],
    /// Swarm name; `None` leaves it to the command line (`--swarm`, default `cvt`).
    #[serde(default)]
    pub swarm: Option<String>,
    /// Processes on the bus (iceoryx2 QoS), >= 1; `None` leaves it to `--swarm-size`.
    #[serde(default)]
    pub swarm_size: Option<usize>,
    /// Readings per second, > 0. Default [`DEFAULT_RATE_HZ`].
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// Where readings come from. Default: [`SourceConfig::Simulated`] with its defaults.
    #[serde(default)]
    pub source: SourceConfig,
}

fn default_rate_hz() -> f64 {
    DEFAULT_RATE_HZ
}

/// Where readings come from: a TOML table `[source.simulated]`, `[source.iio]` or
/// `[source.replay]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum SourceConfig {
    /// The simulated light heard on the bus (`LightTruth`), with noise and ambient light.
    Simulated(SimulatedConfig),
    /// A Linux IIO illuminance file, read every period.
    Iio(IioConfig),
    /// Readings replayed from a CSV file.
    Replay(ReplayConfig),
}

impl Default for SourceConfig {
    fn default() -> Self {
        SourceConfig::Simulated(SimulatedConfig::default())
    }
}

/// `[source.simulated]`: reading = `i(q) * exp(noise-std * z) + ambient`, `z ~ N(0, 1)`,
/// with `i(q) = c / |q - q_c|^sigma` (eq. 5) of the latest light truth heard.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct SimulatedConfig {
    /// Standard deviation of `log(intensity)` (multiplicative log-normal noise), >= 0.
    /// Default 0 (noise-free).
    pub noise_std: f64,
    /// Constant interference added to every reading, >= 0. Default 0.
    pub ambient: f64,
    /// RNG seed. The ChaCha8 stream is keyed by the sensor id too, so sensors sharing a
    /// seed still draw independent noise. Default 0.
    pub seed: u64,
}

/// `[source.iio]`: reading = `(raw + offset) * scale` where `raw` is the file's number.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct IioConfig {
    /// The file to read; `None`: the first `/sys/bus/iio/devices/*/in_illuminance_raw`
    /// (found once at start).
    pub path: Option<PathBuf>,
    /// Multiplier, > 0. Default 1.
    pub scale: f64,
    /// Added to the raw value before scaling. Default 0.
    pub offset: f64,
}

impl Default for IioConfig {
    fn default() -> Self {
        IioConfig { path: None, scale: 1.0, offset: 0.0 }
    }
}

/// `[source.replay]`: a CSV of readings (see [`crate::replay`] for the format).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ReplayConfig {
    /// The CSV file.
    pub path: PathBuf,
    /// What happens after the last row. Default [`AtEnd::Stop`].
    #[serde(default)]
    pub at_end: AtEnd,
}

/// What a replay does after its last row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AtEnd {
    /// The source is finished and the node's run ends (exit code 0).
    #[default]
    Stop,
    /// Start again from the first row (timed rows: one period after the last row).
    Loop,
}

/// An `at-end` name that is not `stop` or `loop`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown at-end {0:?}: expected stop or loop")]
pub struct AtEndParseError(String);

impl std::str::FromStr for AtEnd {
    type Err = AtEndParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "stop" => Ok(AtEnd::Stop),
            "loop" => Ok(AtEnd::Loop),
            other => Err(AtEndParseError(other.to_owned())),
        }
    }
}

/// Why a configuration was refused. Every variant names the field.
#[derive(Debug, thiserror::Error)]
pub enum SensorConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {error}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key, a missing or mistyped field (toml's
    /// message names the key and the line).
    #[error("bad config: {0}")]
    Parse(toml::de::Error),
    /// A number is out of its range.
    #[error("{field} = {value}: must be {expected}")]
    OutOfRange {
        /// The TOML key, e.g. `rate-hz` or `source.simulated.noise-std`.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range in words.
        expected: &'static str,
    },
    /// The swarm name is not a valid name.
    #[error("swarm: {0}")]
    Swarm(SwarmNameParseError),
}

// The messages above already include the inner error, so it is not also a `source`
// (an error chain would print it twice).
impl From<toml::de::Error> for SensorConfigError {
    fn from(e: toml::de::Error) -> Self {
        SensorConfigError::Parse(e)
    }
}

impl From<SwarmNameParseError> for SensorConfigError {
    fn from(e: SwarmNameParseError) -> Self {
        SensorConfigError::Swarm(e)
    }
}

/// Validated sensor parameters (built by [`SensorConfig::validate`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorParams {
    /// Sensor id.
    pub id: u32,
    /// Position `[x, y]`, metres, finite.
    pub position: [f64; 2],
    /// Swarm name, if the configuration gave one.
    pub swarm: Option<SwarmName>,
    /// Processes on the bus, >= 1, if the configuration gave it.
    pub swarm_size: Option<usize>,
    /// Readings per second, finite and > 0.
    pub rate_hz: f64,
    /// The source.
    pub source: SourceParams,
}

impl SensorParams {
    /// Seconds between readings, `1 / rate_hz`.
    #[must_use]
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

/// A validated source.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceParams {
    /// See [`SimulatedConfig`]; `noise_std >= 0`, `ambient >= 0`, both finite.
    Simulated {
        /// Std of `log(intensity)`.
        noise_std: f64,
        /// Additive interference.
        ambient: f64,
        /// RNG seed.
        seed: u64,
    },
    /// See [`IioConfig`]; `scale > 0`, both finite.
    Iio {
        /// The file, or `None` to look for one at start.
        path: Option<PathBuf>,
        /// Multiplier.
        scale: f64,
        /// Offset added before scaling.
        offset: f64,
    },
    /// See [`ReplayConfig`].
    Replay {
        /// The CSV file.
        path: PathBuf,
        /// After the last row.
        at_end: AtEnd,
    },
}

fn check(field: &'static str, value: f64, ok: bool, expected: &'static str) -> Result<(), SensorConfigError> {
    if ok && value.is_finite() { Ok(()) } else { Err(SensorConfigError::OutOfRange { field, value, expected }) }
}

impl SensorConfig {
    /// Parses TOML text (pure). Defaults apply to missing optional keys.
    ///
    /// # Errors
    /// [`SensorConfigError::Parse`] for malformed TOML, unknown keys, missing `id` or
    /// `position`, wrong types.
    ///
    /// ```
    /// use sensor::config::{SensorConfig, SourceConfig};
    /// let c = SensorConfig::from_str("id = 2\nposition = [0.5, 0.25]").unwrap();
    /// assert_eq!((c.id, c.position, c.rate_hz), (2, [0.5, 0.25], 10.0));
    /// assert!(matches!(c.source, SourceConfig::Simulated(_)));
    /// ```
    #[allow(clippy::should_implement_trait)] // mirrors the other crates' config API
    pub fn from_str(text: &str) -> Result<Self, SensorConfigError> {
        Ok(toml::from_str(text)?)
    }

    /// Reads and parses a TOML file.
    ///
    /// # Errors
    /// [`SensorConfigError::Read`] if the file cannot be read, else as [`Self::from_str`].
    pub fn load(path: &Path) -> Result<Self, SensorConfigError> {
        let text =
            std::fs::read_to_string(path).map_err(|error| SensorConfigError::Read { path: path.to_owned(), error })?;
        Self::from_str(&text)
    }

    /// Checks every value once and returns the parameters the node runs on.
    ///
    /// # Errors
    /// [`SensorConfigError::OutOfRange`] naming the field (non-finite position,
    /// `rate-hz <= 0`, negative `noise-std` or `ambient`, `scale <= 0`, non-finite
    /// `offset`); [`SensorConfigError::Swarm`] for a bad swarm name.
    ///
    /// ```
    /// use sensor::config::SensorConfig;
    /// let c = SensorConfig::from_str("id = 0\nposition = [0, 0]\nrate-hz = 4").unwrap();
    /// assert_eq!(c.validate().unwrap().period_s(), 0.25);
    /// let bad = SensorConfig::from_str("id = 0\nposition = [0, 0]\nrate-hz = 0").unwrap();
    /// assert!(bad.validate().unwrap_err().to_string().starts_with("rate-hz"));
    /// ```
    pub fn validate(&self) -> Result<SensorParams, SensorConfigError> {
        let [x, y] = self.position;
        check("position[0]", x, true, "a finite number (metres)")?;
        check("position[1]", y, true, "a finite number (metres)")?;
        check("rate-hz", self.rate_hz, self.rate_hz > 0.0, "a finite number > 0")?;
        let swarm = self.swarm.as_deref().map(SwarmName::new).transpose()?;
        if self.swarm_size == Some(0) {
            return Err(SensorConfigError::OutOfRange { field: "swarm-size", value: 0.0, expected: "at least 1" });
        }
        let source = match &self.source {
            SourceConfig::Simulated(s) => {
                check("source.simulated.noise-std", s.noise_std, s.noise_std >= 0.0, "a finite number >= 0")?;
                check("source.simulated.ambient", s.ambient, s.ambient >= 0.0, "a finite number >= 0")?;
                SourceParams::Simulated { noise_std: s.noise_std, ambient: s.ambient, seed: s.seed }
            }
            SourceConfig::Iio(s) => {
                check("source.iio.scale", s.scale, s.scale > 0.0, "a finite number > 0")?;
                check("source.iio.offset", s.offset, true, "a finite number")?;
                SourceParams::Iio { path: s.path.clone(), scale: s.scale, offset: s.offset }
            }
            SourceConfig::Replay(s) => SourceParams::Replay { path: s.path.clone(), at_end: s.at_end },
        };
        Ok(SensorParams {
            id: self.id,
            position: self.position,
            swarm,
            swarm_size: self.swarm_size,
            rate_hz: self.rate_hz,
            source,
        })
    }
}

impl std::str::FromStr for SensorConfig {
    type Err = SensorConfigError;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        SensorConfig::from_str(text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SensorParams, SensorConfigError> {
        SensorConfig::from_str(text)?.validate()
    }

    #[test]
    fn minimal_config_takes_the_documented_defaults() {
        let p = parse("id = 1\nposition = [0.25, 0.75]").unwrap();
        assert_eq!(p.id, 1);
        assert_eq!(p.position, [0.25, 0.75]);
        assert_eq!(p.swarm, None);
        assert_eq!(p.swarm_size, None);
        assert_eq!(p.rate_hz, 10.0);
        assert_eq!(p.source, SourceParams::Simulated { noise_std: 0.0, ambient: 0.0, seed: 0 });
    }

    #[test]
    fn shipped_example_config_is_valid() {
        let p = parse(include_str!("../../sensor.example.toml")).unwrap();
        assert_eq!((p.id, p.rate_hz), (0, 10.0));
        assert_eq!(p.swarm.unwrap().as_str(), "cvt");
    }

    #[test]
    fn full_simulated_config_is_read() {
        let p = parse(
            r#"
            id = 4
            position = [0.5, 0.5]
            swarm = "lab-1"
            rate-hz = 20
            [source.simulated]
            noise-std = 0.1
            ambient = 0.02
            seed = 7
            "#,
        )
        .unwrap();
        assert_eq!(p.swarm.unwrap().as_str(), "lab-1");
        assert_eq!(p.rate_hz, 20.0);
        assert_eq!(p.source, SourceParams::Simulated { noise_std: 0.1, ambient: 0.02, seed: 7 });
    }

    #[test]
    fn iio_and_replay_sources_are_read_with_defaults() {
        let p = parse("id = 0\nposition = [0, 0]\n[source.iio]\npath = \"/tmp/x\"").unwrap();
        assert_eq!(p.source, SourceParams::Iio { path: Some("/tmp/x".into()), scale: 1.0, offset: 0.0 });
        let p = parse("id = 0\nposition = [0, 0]\n[source.iio]").unwrap();
        assert!(matches!(p.source, SourceParams::Iio { path: None, .. }));
        let p = parse("id = 0\nposition = [0, 0]\n[source.replay]\npath = \"r.csv\"").unwrap();
        assert_eq!(p.source, SourceParams::Replay { path: "r.csv".into(), at_end: AtEnd::Stop });
        let p = parse("id = 0\nposition = [0, 0]\n[source.replay]\npath = \"r.csv\"\nat-end = \"loop\"").unwrap();
        assert!(matches!(p.source, SourceParams::Replay { at_end: AtEnd::Loop, .. }));
    }

    #[test]
    fn unknown_key_is_refused_and_named() {
        let e = parse("id = 1\nposition = [0, 0]\nrate = 5").unwrap_err();
        assert!(matches!(e, SensorConfigError::Parse(_)));
        assert!(e.to_string().contains("rate"), "{e}");
        let e = parse("id = 1\nposition = [0, 0]\n[source.simulated]\nnoise = 1").unwrap_err();
        assert!(e.to_string().contains("noise"), "{e}");
    }

    #[test]
    fn two_sources_are_refused() {
        let e = parse("id = 1\nposition = [0, 0]\n[source.iio]\n[source.replay]\npath = \"a\"");
        assert!(e.is_err());
    }

    #[test]
    fn missing_id_is_refused_and_named() {
        let e = parse("position = [0, 0]").unwrap_err();
        assert!(e.to_string().contains("id"), "{e}");
    }

    #[test]
    fn negative_id_is_refused() {
        assert!(parse("id = -1\nposition = [0, 0]").is_err());
    }

    #[test]
    fn negative_and_zero_rates_are_refused_and_named() {
        for rate in ["-1", "0", "nan", "inf"] {
            let e = parse(&format!("id = 1\nposition = [0, 0]\nrate-hz = {rate}")).unwrap_err();
            assert!(matches!(e, SensorConfigError::OutOfRange { field: "rate-hz", .. }), "{rate}: {e}");
            assert!(e.to_string().starts_with("rate-hz = "), "{e}");
        }
    }

    #[test]
    fn non_finite_position_is_refused() {
        let e = parse("id = 1\nposition = [0, nan]").unwrap_err();
        assert!(e.to_string().starts_with("position[1]"), "{e}");
    }

    #[test]
    fn negative_noise_and_ambient_are_refused_and_named() {
        let e = parse("id = 1\nposition = [0, 0]\n[source.simulated]\nnoise-std = -0.1").unwrap_err();
        assert!(e.to_string().contains("source.simulated.noise-std"), "{e}");
        let e = parse("id = 1\nposition = [0, 0]\n[source.simulated]\nambient = -1").unwrap_err();
        assert!(e.to_string().contains("source.simulated.ambient"), "{e}");
    }

    #[test]
    fn swarm_size_is_read_and_zero_is_refused() {
        let p = parse("id = 1\nposition = [0, 0]\nswarm-size = 12").unwrap();
        assert_eq!(p.swarm_size, Some(12));
        let e = parse("id = 1\nposition = [0, 0]\nswarm-size = 0").unwrap_err();
        assert!(e.to_string().starts_with("swarm-size"), "{e}");
    }

    #[test]
    fn zero_iio_scale_is_refused() {
        let e = parse("id = 1\nposition = [0, 0]\n[source.iio]\nscale = 0").unwrap_err();
        assert!(e.to_string().contains("source.iio.scale"), "{e}");
    }

    #[test]
    fn bad_swarm_name_is_refused() {
        let e = parse("id = 1\nposition = [0, 0]\nswarm = \"a/b\"").unwrap_err();
        assert!(matches!(e, SensorConfigError::Swarm(_)));
        assert!(e.to_string().starts_with("swarm"), "{e}");
    }

    #[test]
    fn missing_file_is_a_read_error_naming_the_path() {
        let path = Path::new("/nonexistent/sensor-node/config.toml");
        let e = SensorConfig::load(path).unwrap_err();
        assert!(matches!(e, SensorConfigError::Read { .. }));
        assert!(e.to_string().contains("/nonexistent/sensor-node/config.toml"));
    }
}

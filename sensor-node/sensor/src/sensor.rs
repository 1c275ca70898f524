//! The sans-IO sensor: reading sources and [`SensorCore`], the state machine the process
//! loop drives.
//!
//! Time (`now_s`, seconds since the run started, and a message timestamp), randomness
//! (a seeded ChaCha8 stream) and file reads (a `read_text` callback) are arguments; the
//! core never touches a clock, a file or the bus.
//!
//! Every reading, whatever its source, must be finite and `> 0` (the estimators take its
//! logarithm): anything else is skipped and counted by reason, never clamped.

use std::path::{Path, PathBuf};

use crate::light::Point;
use crate::light::{LightSource, ReadingModel};
use bus_schema::message::{LightTruthMsg, Message, ReadingMsg};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::{SensorParams, SourceParams};
use crate::iio::{IioReadError, iio_reading};
use crate::replay::{ReplaySource, ReplayTrack};

/// Why no reading was published at a sampling time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorReadError {
    /// Simulated source: no `LightTruth` heard yet.
    #[error("no light truth heard yet")]
    NoTruthYet,
    /// IIO source: the file could not be read or parsed.
    #[error(transparent)]
    Iio(#[from] IioReadError),
    /// The value is `<= 0` (the light model has no such readings).
    #[error("reading {value} is not positive")]
    NonPositive {
        /// The value.
        value: f64,
    },
    /// The value is infinite or NaN (e.g. a simulated light exactly on the sensor).
    #[error("reading {value} is not finite")]
    NotFinite {
        /// The value.
        value: f64,
    },
}

/// Readings skipped, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SkipCounts {
    /// [`SensorReadError::NoTruthYet`].
    pub no_truth_yet: u64,
    /// [`IioReadError::Unreadable`].
    pub iio_unreadable: u64,
    /// [`IioReadError::Unparsable`].
    pub iio_unparsable: u64,
    /// [`SensorReadError::NonPositive`].
    pub non_positive: u64,
    /// [`SensorReadError::NotFinite`].
    pub not_finite: u64,
}

impl SkipCounts {
    /// All skipped readings.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.no_truth_yet + self.iio_unreadable + self.iio_unparsable + self.non_positive + self.not_finite
    }

    fn count(&mut self, e: &SensorReadError) {
        let slot = match e {
            SensorReadError::NoTruthYet => &mut self.no_truth_yet,
            SensorReadError::Iio(IioReadError::Unreadable { .. }) => &mut self.iio_unreadable,
            SensorReadError::Iio(IioReadError::Unparsable { .. }) => &mut self.iio_unparsable,
            SensorReadError::NonPositive { .. } => &mut self.non_positive,
            SensorReadError::NotFinite { .. } => &mut self.not_finite,
        };
        *slot += 1;
    }
}

/// Counters of a [`SensorCore`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SensorCounts {
    /// Readings handed out for publishing.
    pub published: u64,
    /// Sampling times without a reading, by reason.
    pub skipped: SkipCounts,
    /// Periods dropped because the loop was late by more than a period (no burst).
    pub late_periods: u64,
    /// `LightTruth` messages heard.
    pub truths_heard: u64,
    /// `LightTruth` messages refused: a position, `c` or `sigma` that is not finite, or
    /// `c` negative or `sigma` not positive (the light model has no such light; a light
    /// of `c = 0` is off, and its zero readings are skipped as non-positive).
    pub truths_refused: u64,
    /// `LightTruth` messages refused because they came from another publisher than the
    /// light's: the first publisher of a valid light holds the light topic for the run
    /// (one light per run; a second publisher is a stranger).
    pub truths_foreign_source: u64,
}

/// The simulated source: eq. 5 at the sensor for the latest light truth, times
/// log-normal noise `exp(noise_std * z)`, `z ~ N(0, 1)`, plus `ambient`.
///
/// The light's reported position is used as is (no extrapolation with its velocity:
/// the simulator's clock is not ours).
#[derive(Debug, Clone)]
pub struct SimulatedSource {
    position: Point,
    model: ReadingModel,
    rng: ChaCha8Rng,
    light: Option<LightSource>,
}

impl SimulatedSource {
    /// A source at `position` whose noise comes from ChaCha8 seeded with `seed`, on
    /// stream `sensor_id` (so two sensors with one seed draw different noise).
    #[must_use]
    pub fn new(position: [f64; 2], noise_std: f64, ambient: f64, seed: u64, sensor_id: u32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(u64::from(sensor_id));
        let model = ReadingModel { noise_std, ambient };
        SimulatedSource { position: Point::new(position[0], position[1]), model, rng, light: None }
    }

    /// Takes the light's true state (the latest one wins).
    pub fn on_truth(&mut self, truth: &LightTruthMsg) {
        self.light = Some(LightSource {
            position: Point::new(truth.position[0], truth.position[1]),
            c: truth.c,
            sigma: truth.sigma,
        });
    }

    /// One noisy reading of the latest light. Draws one normal variate per call.
    ///
    /// # Errors
    /// [`SensorReadError::NoTruthYet`] before the first truth (no variate is drawn).
    ///
    /// ```
    /// use bus_schema::message::LightTruthMsg;
    /// use sensor::sensor::SimulatedSource;
    /// // Light 2 / r^1 at (0, 0), sensor at (3, 4): r = 5, i = 0.4, plus ambient 0.1.
    /// let mut s = SimulatedSource::new([3.0, 4.0], 0.0, 0.1, 0, 0);
    /// s.on_truth(&LightTruthMsg { position: [0.0, 0.0], velocity: [0.0, 0.0],
    ///     c: 2.0, sigma: 1.0, timestamp_ns: 0 });
    /// assert!((s.next_reading().unwrap() - 0.5).abs() < 1e-12);
    /// ```
    pub fn next_reading(&mut self) -> Result<f64, SensorReadError> {
        let light = self.light.ok_or(SensorReadError::NoTruthYet)?;
        Ok(self.model.read(&light, self.position, &mut self.rng))
    }
}

/// The IIO source: `(raw + offset) * scale` of a file read each period.
#[derive(Debug, Clone, PartialEq)]
pub struct IioSource {
    /// The file.
    pub path: PathBuf,
    /// Multiplier.
    pub scale: f64,
    /// Added before scaling.
    pub offset: f64,
}

impl IioSource {
    /// Reads the file through `read_text` and converts it.
    ///
    /// # Errors
    /// [`IioReadError::Unreadable`] if `read_text` fails, [`IioReadError::Unparsable`]
    /// if the text is not a number.
    pub fn next_reading(&self, read_text: ReadText<'_>) -> Result<f64, SensorReadError> {
        let text = read_text(&self.path)
            .map_err(|e| IioReadError::Unreadable { path: self.path.clone(), reason: e.to_string() })?;
        Ok(iio_reading(&self.path, &text, self.scale, self.offset)?)
    }
}

/// Reads a whole text file (`std::fs::read_to_string` in the process, a literal in tests).
pub type ReadText<'a> = &'a mut dyn FnMut(&Path) -> std::io::Result<String>;

/// Where a [`SensorCore`]'s readings come from.
#[derive(Debug, Clone)]
pub enum ReadingSource {
    /// The simulated light (boxed: the ChaCha state is ~300 bytes).
    Simulated(Box<SimulatedSource>),
    /// An IIO file.
    Iio(IioSource),
    /// A CSV replay.
    Replay(ReplaySource),
}

impl ReadingSource {
    /// The source `params` describe. `iio_path` is the IIO file (resolved by the caller
    /// when the configuration left it out) and `replay` the parsed replay file; each is
    /// used only by its own source.
    #[must_use]
    pub fn new(params: &SensorParams, iio_path: Option<PathBuf>, replay: Option<ReplayTrack>) -> Self {
        match &params.source {
            SourceParams::Simulated { noise_std, ambient, seed } => ReadingSource::Simulated(Box::new(
                SimulatedSource::new(params.position, *noise_std, *ambient, *seed, params.id),
            )),
            SourceParams::Iio { path, scale, offset } => ReadingSource::Iio(IioSource {
                // Resolved by `runtime::open_source`; with neither, every read fails
                // and is counted.
                path: iio_path.or_else(|| path.clone()).unwrap_or_default(),
                scale: *scale,
                offset: *offset,
            }),
            SourceParams::Replay { at_end, .. } => ReadingSource::Replay(ReplaySource::new(
                replay.unwrap_or(ReplayTrack::Paced(Vec::new())),
                *at_end,
                params.period_s(),
            )),
        }
    }
}

/// One sensor as a state machine: feed it bus messages with [`SensorCore::on_message`],
/// ask when it next wants to sample with [`SensorCore::next_due_s`], and call
/// [`SensorCore::poll`] until it returns `None` whenever that time has come.
///
/// Simulated and IIO sources sample every `1 / rate_hz` seconds from time 0; a loop late
/// by more than a period drops the missed periods (counted) instead of bursting.
#[derive(Debug, Clone)]
pub struct SensorCore {
    id: u32,
    position: [f64; 2],
    period_s: f64,
    source: ReadingSource,
    sequence: u64,
    next_tick_s: f64,
    counts: SensorCounts,
    /// The publisher whose light is taken (the first of a valid light).
    light_source: Option<u64>,
}

impl SensorCore {
    /// A sensor with `params`' id, position and rate reading from `source`.
    #[must_use]
    pub fn new(params: &SensorParams, source: ReadingSource) -> Self {
        SensorCore {
            id: params.id,
            position: params.position,
            period_s: params.period_s(),
            source,
            sequence: 0,
            next_tick_s: 0.0,
            counts: SensorCounts::default(),
            light_source: None,
        }
    }

    /// Whether the source listens to the bus (only the simulated one does).
    #[must_use]
    pub fn wants_light_truth(&self) -> bool {
        matches!(self.source, ReadingSource::Simulated(_))
    }

    /// Takes a message off the bus from publisher `source` (the transport's identity,
    /// the bus's `ReceivedFrame::source`); only `LightTruth` matters, to a
    /// simulated source, and only from the light's own publisher.
    pub fn on_message(&mut self, message: &Message, source: u64) {
        if let (Message::LightTruth(t), ReadingSource::Simulated(s)) = (message, &mut self.source) {
            self.counts.truths_heard += 1;
            let finite = t.position.iter().chain(&[t.c, t.sigma]).all(|v| v.is_finite());
            if !(finite && t.c >= 0.0 && t.sigma > 0.0) {
                self.counts.truths_refused += 1;
            } else if self.light_source.is_some_and(|owner| owner != source) {
                self.counts.truths_foreign_source += 1;
            } else {
                self.light_source = Some(source);
                s.on_truth(t);
            }
        }
    }

    /// When the core next wants [`Self::poll`] called, seconds since the run started;
    /// `None` once a stopping replay has finished (the run should end).
    #[must_use]
    pub fn next_due_s(&self) -> Option<f64> {
        match &self.source {
            ReadingSource::Replay(r) => r.next_due_s(),
            _ => Some(self.next_tick_s),
        }
    }

    /// Takes the reading due at `now_s` (seconds since the run started), if any:
    /// `Some(Ok(msg))` to publish (stamped `timestamp_ns`, next sequence number),
    /// `Some(Err(why))` for a skipped reading (already counted), `None` when nothing
    /// more is due. `read_text` is called only by an IIO source.
    ///
    /// ```
    /// use bus_schema::message::{LightTruthMsg, Message};
    /// use sensor::config::SensorConfig;
    /// use sensor::sensor::{ReadingSource, SensorCore, SensorReadError};
    /// let params = SensorConfig::from_str("id = 5\nposition = [1, 0]\nrate-hz = 2")
    ///     .unwrap().validate().unwrap();
    /// let mut core = SensorCore::new(&params, ReadingSource::new(&params, None, None));
    /// let mut no_files = |_: &std::path::Path| -> std::io::Result<String> { unreachable!() };
    /// assert_eq!(core.poll(0.0, 0, &mut no_files), Some(Err(SensorReadError::NoTruthYet)));
    /// core.on_message(&Message::LightTruth(LightTruthMsg { position: [0.0, 0.0],
    ///     velocity: [0.0, 0.0], c: 3.0, sigma: 0.3, timestamp_ns: 0 }), 1);
    /// // Next sample at 0.5 s; at r = 1 the reading is c = 3.
    /// assert_eq!(core.poll(0.4, 0, &mut no_files), None);
    /// let r = core.poll(0.5, 7, &mut no_files).unwrap().unwrap();
    /// assert_eq!((r.sensor_id, r.intensity, r.sequence, r.timestamp_ns), (5, 3.0, 0, 7));
    /// ```
    pub fn poll(
        &mut self,
        now_s: f64,
        timestamp_ns: u64,
        read_text: ReadText<'_>,
    ) -> Option<Result<ReadingMsg, SensorReadError>> {
        let value = match &mut self.source {
            ReadingSource::Replay(r) => Ok(r.next_reading(now_s)?),
            periodic => {
                if now_s < self.next_tick_s {
                    return None;
                }
                let late = ((now_s - self.next_tick_s) / self.period_s).floor();
                if late >= 1.0 {
                    // `late` is a whole, non-negative, finite count of periods.
                    self.counts.late_periods += late as u64;
                    self.next_tick_s += late * self.period_s;
                }
                self.next_tick_s += self.period_s;
                match periodic {
                    ReadingSource::Simulated(s) => s.next_reading(),
                    ReadingSource::Iio(s) => s.next_reading(read_text),
                    ReadingSource::Replay(_) => unreachable!("handled above"),
                }
            }
        };
        let result = value.and_then(|v| {
            if !v.is_finite() {
                Err(SensorReadError::NotFinite { value: v })
            } else if v <= 0.0 {
                Err(SensorReadError::NonPositive { value: v })
            } else {
                Ok(v)
            }
        });
        Some(match result {
            Ok(intensity) => {
                let msg = ReadingMsg {
                    sensor_id: self.id,
                    position: self.position,
                    intensity,
                    sequence: self.sequence,
                    timestamp_ns,
                };
                self.sequence += 1;
                self.counts.published += 1;
                Ok(msg)
            }
            Err(e) => {
                self.counts.skipped.count(&e);
                Err(e)
            }
        })
    }

    /// Counters so far.
    #[must_use]
    pub fn counts(&self) -> SensorCounts {
        self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SensorConfig;

    /// The light's publisher in these tests.
    const LIGHT: u64 = 1;

    fn params(text: &str) -> SensorParams {
        SensorConfig::from_str(text).unwrap().validate().unwrap()
    }

    fn truth(position: [f64; 2], c: f64, sigma: f64) -> Message {
        Message::LightTruth(LightTruthMsg { position, velocity: [0.0, 0.0], c, sigma, timestamp_ns: 0 })
    }

    fn no_files(_: &Path) -> std::io::Result<String> {
        panic!("no file should be read")
    }

    #[test]
    fn simulated_reading_is_eq5_at_the_sensor() {
        // Paper light 1 / r^0.3 at (0, 0), sensor at (1/6, 1/6): r = sqrt(2)/6,
        // i = r^-0.3 = (sqrt(2)/6)^-0.3.
        let p = params("id = 0\nposition = [0.16666666666666666, 0.16666666666666666]");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        core.on_message(&truth([0.0, 0.0], 1.0, 0.3), LIGHT);
        let r = core.poll(0.0, 0, &mut no_files).unwrap().unwrap();
        let expected = (2.0_f64.sqrt() / 6.0).powf(-0.3);
        assert!((r.intensity - expected).abs() < 1e-12, "{}", r.intensity);
        assert_eq!(r.position, [1.0 / 6.0, 1.0 / 6.0]);
    }

    #[test]
    fn no_truth_yet_publishes_nothing_and_counts() {
        let p = params("id = 0\nposition = [0, 0]\nrate-hz = 1");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        assert_eq!(core.poll(0.0, 0, &mut no_files), Some(Err(SensorReadError::NoTruthYet)));
        assert_eq!(core.poll(1.0, 0, &mut no_files), Some(Err(SensorReadError::NoTruthYet)));
        assert_eq!(core.counts().skipped.no_truth_yet, 2);
        assert_eq!(core.counts().published, 0);
    }

    #[test]
    fn light_on_the_sensor_is_skipped_as_not_finite() {
        let p = params("id = 0\nposition = [0.5, 0.5]");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        core.on_message(&truth([0.5, 0.5], 1.0, 0.3), LIGHT);
        assert!(matches!(core.poll(0.0, 0, &mut no_files), Some(Err(SensorReadError::NotFinite { .. }))));
        assert_eq!(core.counts().skipped.not_finite, 1);
    }

    #[test]
    fn zero_light_is_skipped_as_non_positive() {
        let p = params("id = 0\nposition = [1, 0]");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        core.on_message(&truth([0.0, 0.0], 0.0, 0.3), LIGHT);
        assert_eq!(core.poll(0.0, 0, &mut no_files), Some(Err(SensorReadError::NonPositive { value: 0.0 })));
    }

    #[test]
    fn noise_is_deterministic_for_a_seed_and_differs_across_seeds_and_ids() {
        let draw = |seed: u64, id: u32| -> Vec<f64> {
            let mut s = SimulatedSource::new([1.0, 0.0], 0.2, 0.0, seed, id);
            s.on_truth(&LightTruthMsg {
                position: [0.0, 0.0],
                velocity: [0.0, 0.0],
                c: 1.0,
                sigma: 0.3,
                timestamp_ns: 0,
            });
            (0..5).map(|_| s.next_reading().unwrap()).collect()
        };
        assert_eq!(draw(7, 1), draw(7, 1));
        assert_ne!(draw(7, 1), draw(8, 1));
        assert_ne!(draw(7, 1), draw(7, 2));
        // At r = 1 the noise-free reading is 1, so each reading is exp(0.2 z) > 0.
        assert!(draw(7, 1).iter().all(|&v| v > 0.0 && v != 1.0));
    }

    #[test]
    fn zero_noise_std_gives_the_exact_reading_plus_ambient() {
        // r = 1: i = c = 2, plus ambient 0.25.
        let mut s = SimulatedSource::new([0.0, 1.0], 0.0, 0.25, 3, 0);
        s.on_truth(&LightTruthMsg { position: [0.0, 0.0], velocity: [0.0, 0.0], c: 2.0, sigma: 0.3, timestamp_ns: 0 });
        assert_eq!(s.next_reading(), Ok(2.25));
    }

    /// Issue 12, item 13: a forged light with NaN, infinite or non-positive values was
    /// taken as the light; now it is refused, counted, and the last good light stays.
    #[test]
    fn a_light_truth_the_model_cannot_have_is_refused_and_counted() {
        let p = params("id = 2\nposition = [1, 0]\nrate-hz = 10");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        core.on_message(&truth([0.0, 0.0], 1.0, 0.3), LIGHT);
        let good = core.poll(0.1, 0, &mut no_files).unwrap().unwrap().intensity;
        for bad in [
            truth([f64::NAN, 0.0], 1.0, 0.3),
            truth([0.0, f64::INFINITY], 1.0, 0.3),
            truth([0.0, 0.0], -1.0, 0.3),
            truth([0.0, 0.0], 1.0, 0.0),
            truth([0.0, 0.0], f64::NAN, 0.3),
        ] {
            core.on_message(&bad, LIGHT);
        }
        assert_eq!((core.counts().truths_heard, core.counts().truths_refused), (6, 5));
        assert_eq!(core.poll(0.2, 0, &mut no_files).unwrap().unwrap().intensity, good);
    }

    /// Issue 12, item 13 (found again by the Python stranger, `tests/stranger.rs`): a
    /// second publisher's light of the same law at another place was taken, so the
    /// sensors read a light that was not there. Now the light's first publisher holds
    /// the light topic; another's light is refused and counted.
    #[test]
    fn a_light_from_another_publisher_than_the_lights_is_refused_and_counted() {
        let p = params("id = 2\nposition = [1, 0]\nrate-hz = 10");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        core.on_message(&truth([0.0, 0.0], 1.0, 0.3), LIGHT);
        let good = core.poll(0.1, 0, &mut no_files).unwrap().unwrap().intensity;
        core.on_message(&truth([0.9, 0.0], 1.0, 0.3), LIGHT + 1);
        assert_eq!(core.counts().truths_foreign_source, 1);
        assert_eq!(core.poll(0.2, 0, &mut no_files).unwrap().unwrap().intensity, good);
        // The light's own publisher still moves it.
        core.on_message(&truth([0.9, 0.0], 1.0, 0.3), LIGHT);
        assert!(core.poll(0.35, 0, &mut no_files).unwrap().unwrap().intensity > good);
    }

    #[test]
    fn sequence_increments_only_on_published_readings() {
        let p = params("id = 2\nposition = [1, 0]\nrate-hz = 10");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        assert!(matches!(core.poll(0.0, 0, &mut no_files), Some(Err(_))));
        core.on_message(&truth([0.0, 0.0], 1.0, 0.3), LIGHT);
        let a = core.poll(0.1, 0, &mut no_files).unwrap().unwrap();
        let b = core.poll(0.2, 0, &mut no_files).unwrap().unwrap();
        assert_eq!((a.sequence, b.sequence), (0, 1));
        assert_eq!(core.counts().published, 2);
        assert_eq!(core.counts().truths_heard, 1);
    }

    #[test]
    fn late_loop_drops_missed_periods_without_a_burst() {
        let p = params("id = 0\nposition = [1, 0]\nrate-hz = 10");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        core.on_message(&truth([0.0, 0.0], 1.0, 0.3), LIGHT);
        assert!(matches!(core.poll(0.0, 0, &mut no_files), Some(Ok(_))));
        // Due at 0.1 s, polled at 0.35 s: 2 whole periods late (0.1, 0.2 dropped), one
        // reading now, the next due at 0.4 s.
        assert!(matches!(core.poll(0.35, 0, &mut no_files), Some(Ok(_))));
        assert_eq!(core.poll(0.35, 0, &mut no_files), None);
        assert_eq!(core.counts().late_periods, 2);
        assert!((core.next_due_s().unwrap() - 0.4).abs() < 1e-12);
    }

    #[test]
    fn iio_source_reads_scales_and_counts_failures() {
        let p = params("id = 0\nposition = [0, 0]\n[source.iio]\npath = \"/lux\"\nscale = 2\noffset = 1");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        let mut texts = vec![
            Ok("garbage\n".to_owned()),
            Err(std::io::Error::from(std::io::ErrorKind::NotFound)),
            Ok("-5\n".to_owned()),
            Ok("2.5\n".to_owned()),
            Ok("9\n".to_owned()),
        ]
        .into_iter();
        let mut read = |path: &Path| {
            assert_eq!(path, Path::new("/lux"));
            texts.next().unwrap()
        };
        let out: Vec<_> = (0..5).map(|k| core.poll(f64::from(k) * 0.1, 0, &mut read).unwrap()).collect();
        assert!(matches!(out[0], Err(SensorReadError::Iio(IioReadError::Unparsable { .. }))));
        assert!(matches!(out[1], Err(SensorReadError::Iio(IioReadError::Unreadable { .. }))));
        // (-5 + 1) * 2 = -8
        assert_eq!(out[2], Err(SensorReadError::NonPositive { value: -8.0 }));
        // (2.5 + 1) * 2 = 7, (9 + 1) * 2 = 20
        assert_eq!(out[3].as_ref().unwrap().intensity, 7.0);
        assert_eq!(out[4].as_ref().unwrap().intensity, 20.0);
        let c = core.counts();
        assert_eq!(
            (c.published, c.skipped.iio_unparsable, c.skipped.iio_unreadable, c.skipped.non_positive),
            (2, 1, 1, 1)
        );
    }

    #[test]
    fn resolved_iio_path_overrides_a_missing_one() {
        let p = params("id = 0\nposition = [0, 0]\n[source.iio]");
        let ReadingSource::Iio(s) = ReadingSource::new(&p, Some("/found".into()), None) else {
            panic!("not iio");
        };
        assert_eq!(s.path, PathBuf::from("/found"));
    }

    #[test]
    fn replay_core_publishes_rows_at_their_times_and_finishes() {
        let p = params("id = 1\nposition = [0, 0]\n[source.replay]\npath = \"x.csv\"");
        let track = ReplayTrack::Timed(vec![(0.0, 1.0), (0.5, 0.0), (1.0, 2.0)]);
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, Some(track)));
        assert_eq!(core.poll(0.0, 0, &mut no_files).unwrap().unwrap().intensity, 1.0);
        assert_eq!(core.poll(0.2, 0, &mut no_files), None);
        assert_eq!(core.next_due_s(), Some(0.5));
        // The 0 row is skipped and counted; the sequence goes on from 1.
        assert_eq!(core.poll(1.0, 0, &mut no_files), Some(Err(SensorReadError::NonPositive { value: 0.0 })));
        let last = core.poll(1.0, 0, &mut no_files).unwrap().unwrap();
        assert_eq!((last.intensity, last.sequence), (2.0, 1));
        assert_eq!(core.next_due_s(), None);
        assert_eq!(core.poll(5.0, 0, &mut no_files), None);
    }

    #[test]
    fn only_the_simulated_source_listens_to_light_truth() {
        let p = params("id = 0\nposition = [0, 0]\n[source.iio]");
        let mut core = SensorCore::new(&p, ReadingSource::new(&p, None, None));
        assert!(!core.wants_light_truth());
        core.on_message(&truth([0.0, 0.0], 1.0, 0.3), LIGHT);
        assert_eq!(core.counts().truths_heard, 0);
    }
}

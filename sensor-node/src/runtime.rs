//! The process loop: drives a [`SensorCore`] with the wall clock, a real transport and the
//! file system.
//!
//! The loop never spins and never sleeps to synchronise: it waits in the transport's
//! blocking `receive` until the core's next sampling time, at most
//! [`MAX_WAIT`] at a time so a shutdown request is seen within that bound.

// Runtime module: reads the monotonic and wall clocks (the core gets them as arguments).
#![allow(clippy::disallowed_methods)]

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus_schema::message::Message;
use bus_schema::topic::TopicKind;
use bus_transport::transport::{Bus, BusStats, Received, Transport, TransportError};

use sensor::config::{SensorParams, SourceParams};
use sensor::iio::{IIO_DEVICES_DIR, find_illuminance_file};
use sensor::replay::{ReplayParseError, ReplayTrack, parse_replay_csv};
use sensor::sensor::{ReadingSource, SensorCore, SensorCounts, SensorReadError};

/// Longest single wait in `receive`: bounds how late a shutdown request is seen.
pub const MAX_WAIT: Duration = Duration::from_millis(100);

/// Time as the run loop sees it.
pub trait Clock {
    /// Monotonic seconds since an arbitrary origin.
    fn now_s(&self) -> f64;
    /// Timestamp to stamp a reading with, nanoseconds.
    fn timestamp_ns(&self) -> u64;
}

/// The process clock: `Instant` for pacing, Unix-epoch nanoseconds for timestamps.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    origin: Instant,
}

impl WallClock {
    /// A clock whose `now_s` counts from now.
    #[must_use]
    pub fn new() -> Self {
        WallClock { origin: Instant::now() }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for WallClock {
    fn now_s(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }
    fn timestamp_ns(&self) -> u64 {
        bus_transport::clock::unix_ns()
    }
}

/// When a run stops besides a finished replay.
#[derive(Debug, Clone, Copy)]
pub struct StopWhen<'a> {
    /// Set (e.g. by a SIGINT/SIGTERM handler) to stop; checked at least every [`MAX_WAIT`].
    pub shutdown: &'a AtomicBool,
    /// Stop after this many seconds, if given.
    pub duration_s: Option<f64>,
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The shutdown flag was set.
    Shutdown,
    /// `duration_s` passed.
    Duration,
    /// A stopping replay played its last row.
    SourceFinished,
}

/// What a run did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunReport {
    /// Why it ended.
    pub end: RunEnd,
    /// The core's counters (published, skipped by reason, late periods, truths heard).
    pub counts: SensorCounts,
    /// Readings the transport refused to publish (logged at warn).
    pub publish_failed: u64,
    /// The bus's counters (frames, bytes, malformed frames dropped).
    pub bus: BusStats,
    /// Seconds the loop ran.
    pub elapsed_s: f64,
}

/// Why a run could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum SensorRunError {
    /// The replay file could not be read.
    #[error("cannot read replay file {path}: {error}")]
    ReplayRead {
        /// The file.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// The replay file is larger than [`MAX_REPLAY_BYTES`] (or endless, like a device).
    #[error("replay file {path} is larger than {max_bytes} bytes (an endless device, or not a replay)")]
    ReplayTooLarge {
        /// The file.
        path: PathBuf,
        /// The limit.
        max_bytes: u64,
    },
    /// The replay file is malformed.
    #[error("replay file {path}: {error}")]
    ReplayParse {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        error: ReplayParseError,
    },
    /// `source.iio.path` was left out and no IIO illuminance device exists.
    #[error("source.iio.path not given and no {IIO_DEVICES_DIR}/*/in_illuminance_raw found")]
    NoIioDevice,
    /// Subscribing or receiving failed.
    #[error("transport: {0}")]
    Transport(TransportError),
}

// The message already includes the inner error, so it is not also a `source`.
impl From<TransportError> for SensorRunError {
    fn from(e: TransportError) -> Self {
        SensorRunError::Transport(e)
    }
}

/// Builds the source of `params`: reads and parses a replay file, finds the IIO device
/// if no path was given (warns if a given IIO file is missing now; it is retried each
/// period).
///
/// # Errors
/// [`SensorRunError::ReplayRead`], [`SensorRunError::ReplayParse`],
/// [`SensorRunError::NoIioDevice`].
pub fn open_source(params: &SensorParams) -> Result<ReadingSource, SensorRunError> {
    match &params.source {
        SourceParams::Simulated { .. } => Ok(ReadingSource::new(params, None, None)),
        SourceParams::Iio { path, .. } => {
            let path = match path {
                Some(p) => p.clone(),
                None => {
                    find_illuminance_file(std::path::Path::new(IIO_DEVICES_DIR)).ok_or(SensorRunError::NoIioDevice)?
                }
            };
            if !path.is_file() {
                tracing::warn!(path = %path.display(), "IIO file missing now; retrying every period");
            }
            Ok(ReadingSource::new(params, Some(path), None))
        }
        SourceParams::Replay { path, .. } => {
            let text = read_replay_file(path)?;
            let track: ReplayTrack =
                parse_replay_csv(&text).map_err(|error| SensorRunError::ReplayParse { path: path.clone(), error })?;
            Ok(ReadingSource::new(params, None, Some(track)))
        }
    }
}

/// The largest replay file read, bytes: 64 MiB, about four million rows of
/// `t_s,intensity` (a day at 50 Hz). A larger file, or an endless one (`/dev/zero`), is
/// refused before it fills the memory.
pub const MAX_REPLAY_BYTES: u64 = 64 << 20;

fn read_replay_file(path: &std::path::Path) -> Result<String, SensorRunError> {
    use std::io::Read;
    let read_err = |error| SensorRunError::ReplayRead { path: path.to_path_buf(), error };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .map_err(read_err)?
        .take(MAX_REPLAY_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(read_err)?;
    if bytes.len() as u64 > MAX_REPLAY_BYTES {
        return Err(SensorRunError::ReplayTooLarge { path: path.to_path_buf(), max_bytes: MAX_REPLAY_BYTES });
    }
    String::from_utf8(bytes).map_err(|e| read_err(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

/// Runs one sensor on `bus` until `stop` says so or a stopping replay ends: subscribes
/// to the light topic if the source is simulated, advertises its reading topic, and
/// publishes `Message::Reading` whenever the core has one, paced by the transport's
/// blocking receive.
///
/// Readings published before any subscriber is connected are lost, as for any
/// periodic sender (the next period brings a fresh one).
///
/// Skipped readings are counted (and logged at debug, IIO failures at warn once per
/// kind of error in a row); publish failures are counted and logged at warn.
///
/// # Errors
/// [`SensorRunError::Transport`] if subscribing, advertising or receiving fails.
pub fn run<T: Transport>(
    params: &SensorParams,
    source: ReadingSource,
    bus: &mut Bus<T>,
    clock: &impl Clock,
    stop: StopWhen<'_>,
) -> Result<RunReport, SensorRunError> {
    let mut core = SensorCore::new(params, source);
    if core.wants_light_truth() {
        bus.subscribe(TopicKind::Light)?;
    }
    let topic = bus.advertise(TopicKind::Sensor { sensor_id: params.id })?;
    tracing::info!(%topic, id = params.id, rate_hz = params.rate_hz, "sensor running");
    let start_s = clock.now_s();
    let mut read_text = |p: &std::path::Path| std::fs::read_to_string(p);
    let mut inbox: Vec<Received> = Vec::new();
    let mut publish_failed = 0_u64;
    let mut last_error: Option<String> = None;
    let end = loop {
        if stop.shutdown.load(Ordering::SeqCst) {
            break RunEnd::Shutdown;
        }
        let now_s = clock.now_s() - start_s;
        if stop.duration_s.is_some_and(|d| now_s >= d) {
            break RunEnd::Duration;
        }
        let Some(due_s) = core.next_due_s() else {
            break RunEnd::SourceFinished;
        };
        if now_s >= due_s {
            while let Some(outcome) = core.poll(now_s, clock.timestamp_ns(), &mut read_text) {
                match outcome {
                    Ok(reading) => {
                        last_error = None;
                        if let Err(e) = bus.publish(&Message::Reading(reading)) {
                            publish_failed += 1;
                            tracing::warn!(error = %e, "publish failed");
                        }
                    }
                    Err(SensorReadError::Iio(e)) => {
                        let text = e.to_string();
                        if last_error.as_deref() != Some(text.as_str()) {
                            tracing::warn!(error = %text, "IIO sample skipped");
                            last_error = Some(text);
                        }
                    }
                    Err(e) => tracing::debug!(error = %e, "reading skipped"),
                }
            }
            continue;
        }
        let mut wait_s = due_s - now_s;
        if let Some(d) = stop.duration_s {
            wait_s = wait_s.min(d - now_s);
        }
        // Clamped in f64 first: a far-off replay row must not overflow `Duration`.
        let wait = Duration::from_secs_f64(wait_s.clamp(0.0, MAX_WAIT.as_secs_f64()));
        inbox.clear();
        bus.receive(wait, &mut inbox)?;
        for r in &inbox {
            core.on_message(&r.message, r.source);
        }
    };
    Ok(RunReport { end, counts: core.counts(), publish_failed, bus: bus.stats(), elapsed_s: clock.now_s() - start_s })
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_schema::message::LightTruthMsg;
    use bus_schema::topic::SwarmName;
    use bus_transport::memory::MemoryHub;
    use sensor::config::SensorConfig;

    #[test]
    fn run_over_memory_publishes_eq5_readings_of_the_truth_until_shutdown() {
        let params =
            SensorConfig::from_str("id = 3\nposition = [0.6, 0.8]\nrate-hz = 100").unwrap().validate().unwrap();
        let hub = MemoryHub::new();
        let swarm = SwarmName::new("rt").unwrap();
        let mut light = Bus::new(swarm.clone(), hub.connect());
        let mut observer = Bus::new(swarm.clone(), hub.connect());
        observer.subscribe(TopicKind::Sensor { sensor_id: 3 }).unwrap();
        // Published before the sensor subscribes: history depth 1 delivers it late.
        light
            .publish(&Message::LightTruth(LightTruthMsg {
                position: [0.0, 0.0],
                velocity: [0.0, 0.0],
                c: 2.0,
                sigma: 0.3,
                timestamp_ns: 0,
            }))
            .unwrap();
        let mut sensor = Bus::new(swarm, hub.connect());
        let shutdown = std::sync::Arc::new(AtomicBool::new(false));
        let flag = std::sync::Arc::clone(&shutdown);
        let sensor_thread = std::thread::spawn(move || {
            let source = open_source(&params).unwrap();
            let stop = StopWhen { shutdown: &flag, duration_s: Some(60.0) };
            run(&params, source, &mut sensor, &WallClock::new(), stop).unwrap()
        });
        // Wait (deadline 20 s) for three readings, then stop the sensor.
        let mut readings = Vec::new();
        let mut got = Vec::new();
        let end = Instant::now() + Duration::from_secs(20);
        while readings.len() < 3 {
            let now = Instant::now();
            assert!(now < end, "only {} readings", readings.len());
            got.clear();
            observer.receive(end - now, &mut got).unwrap();
            readings.extend(got.iter().filter_map(|r| match r.message {
                Message::Reading(m) => Some(m),
                _ => None,
            }));
        }
        shutdown.store(true, Ordering::SeqCst);
        let report = sensor_thread.join().unwrap();
        assert_eq!(report.end, RunEnd::Shutdown);
        assert_eq!(report.counts.truths_heard, 1);
        assert!(report.counts.published >= 3, "{report:?}");
        // |(0.6, 0.8)| = 1 (to rounding), so i = c = 2.
        assert!(readings.iter().all(|m| (m.intensity - 2.0).abs() < 1e-12 && m.sensor_id == 3));
        assert!(readings.windows(2).all(|w| w[1].sequence == w[0].sequence + 1));
    }

    #[test]
    fn run_stops_at_once_when_shutdown_is_already_set() {
        let params = SensorConfig::from_str("id = 0\nposition = [0, 0]").unwrap().validate().unwrap();
        let hub = MemoryHub::new();
        let mut bus = Bus::new(SwarmName::new("rt2").unwrap(), hub.connect());
        let shutdown = AtomicBool::new(true);
        let report = run(
            &params,
            open_source(&params).unwrap(),
            &mut bus,
            &WallClock::new(),
            StopWhen { shutdown: &shutdown, duration_s: None },
        )
        .unwrap();
        assert_eq!(report.end, RunEnd::Shutdown);
        assert_eq!(report.counts.published, 0);
    }

    #[test]
    fn missing_replay_file_is_a_read_error_naming_it() {
        let params =
            SensorConfig::from_str("id = 0\nposition = [0, 0]\n[source.replay]\npath = \"/nonexistent/r.csv\"")
                .unwrap()
                .validate()
                .unwrap();
        let e = open_source(&params).unwrap_err();
        assert!(matches!(e, SensorRunError::ReplayRead { .. }));
        assert!(e.to_string().contains("/nonexistent/r.csv"));
    }

    /// Issue 12, item 10: `--replay-path /dev/zero` (an endless device) was read into
    /// memory to the end, which never came. Now it is refused at the size limit.
    #[test]
    fn an_endless_replay_file_is_refused_at_the_size_limit() {
        let params = SensorConfig::from_str("id = 0\nposition = [0, 0]\n[source.replay]\npath = \"/dev/zero\"")
            .unwrap()
            .validate()
            .unwrap();
        let e = open_source(&params).unwrap_err();
        assert!(matches!(e, SensorRunError::ReplayTooLarge { max_bytes: MAX_REPLAY_BYTES, .. }), "{e}");
        assert!(e.to_string().contains("/dev/zero"), "{e}");
    }
}

//! `sensor-node`: one static light sensor process.
//!
//! ```text
//! sensor-node --config sensor.toml [--id 3] [--position 0.5 0.5] [TRANSPORT ARGS]
//! sensor-node --id 0 --position 0.1667 0.1667 --rate-hz 10 --source simulated --noise-std 0.05
//! sensor-node --id 1 --position 0.5 0.5 --source iio --iio-path /sys/bus/iio/devices/iio:device0/in_illuminance_raw --iio-scale 0.01
//! sensor-node --id 2 --position 0.8 0.2 --source replay --replay-path readings.csv --replay-at-end loop
//! sensor-node ... --transport zenoh --connect tcp/10.0.0.1:7447 --swarm lab --duration-s 60
//! ```
//!
//! Inline `--id`, `--position` and `--rate-hz` override the file; `--source` replaces the
//! file's source with one built from the inline source flags. `--swarm` and
//! `--swarm-size` given on the command line override the file's `swarm` and `swarm-size`. Exits 0 on SIGINT/SIGTERM, at
//! `--duration-s`, or when a stopping replay ends; non-zero with a message naming the
//! field on a bad configuration.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result, bail};
use bus_schema::topic::SwarmName;
use bus_transport::backend::open_transport;
use bus_transport::transport::Bus;
use clap::parser::ValueSource;
use clap::{ArgMatches, CommandFactory, FromArgMatches, Parser, ValueEnum};
use runtime::{RunReport, StopWhen, WallClock, open_source, run};
use sensor::config::{AtEnd, IioConfig, ReplayConfig, SensorConfig, SimulatedConfig, SourceConfig};
use transport_args::{ChildArgs, TransportArgs, parse_from_str};

mod runtime;
#[path = "../../bus-schema/transport/cli/transport_args.rs"]
mod transport_args;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SourceKind {
    /// The simulated light heard on the bus (LightTruth) plus noise and ambient light.
    Simulated,
    /// A Linux IIO illuminance file.
    Iio,
    /// A CSV replay (`t_s,intensity` or `intensity`).
    Replay,
}

#[derive(Debug, Parser)]
#[command(name = "sensor-node", about = "One static light sensor: publishes intensity readings on the CVT bus")]
struct Cli {
    /// TOML configuration file (see the sensor::config docs); inline flags override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Sensor id, unique within the swarm (required without --config).
    #[arg(long)]
    id: Option<u32>,
    /// Sensor position X Y, metres (required without --config).
    #[arg(long, num_args = 2, value_names = ["X", "Y"], allow_negative_numbers = true)]
    position: Option<Vec<f64>>,
    /// Readings per second (default 10).
    #[arg(long, allow_negative_numbers = true)]
    rate_hz: Option<f64>,
    /// Reading source (default simulated); replaces the file's source.
    #[arg(long, value_enum)]
    source: Option<SourceKind>,
    /// simulated: std of log(intensity), multiplicative log-normal noise (default 0).
    #[arg(long, allow_negative_numbers = true)]
    noise_std: Option<f64>,
    /// simulated: constant interference added to each reading (default 0).
    #[arg(long, allow_negative_numbers = true)]
    ambient: Option<f64>,
    /// simulated: RNG seed (default 0; the stream is keyed by --id too).
    #[arg(long)]
    seed: Option<u64>,
    /// iio: file to read (default: first /sys/bus/iio/devices/*/in_illuminance_raw).
    #[arg(long)]
    iio_path: Option<PathBuf>,
    /// iio: reading = (raw + offset) * scale (default 1).
    #[arg(long, allow_negative_numbers = true)]
    iio_scale: Option<f64>,
    /// iio: offset added to the raw value (default 0).
    #[arg(long, allow_negative_numbers = true)]
    iio_offset: Option<f64>,
    /// replay: the CSV file.
    #[arg(long)]
    replay_path: Option<PathBuf>,
    /// replay: what happens after the last row (default stop: the node exits).
    #[arg(long, value_parser = parse_from_str::<AtEnd>, value_name = "stop|loop")]
    replay_at_end: Option<AtEnd>,
    /// Stop after this many seconds.
    #[arg(long)]
    duration_s: Option<f64>,
    #[command(flatten)]
    transport: TransportArgs,
    /// Started by a harness or a launcher.
    #[command(flatten)]
    child: ChildArgs,
}

impl SourceKind {
    fn name(self) -> &'static str {
        match self {
            SourceKind::Simulated => "simulated",
            SourceKind::Iio => "iio",
            SourceKind::Replay => "replay",
        }
    }
}

impl Cli {
    /// The inline source, checking that no flag of another source was given.
    fn inline_source(&self, kind: SourceKind) -> Result<SourceConfig> {
        let sim = [
            ("--noise-std", self.noise_std.is_some()),
            ("--ambient", self.ambient.is_some()),
            ("--seed", self.seed.is_some()),
        ];
        let iio = [
            ("--iio-path", self.iio_path.is_some()),
            ("--iio-scale", self.iio_scale.is_some()),
            ("--iio-offset", self.iio_offset.is_some()),
        ];
        let replay = [("--replay-path", self.replay_path.is_some()), ("--replay-at-end", self.replay_at_end.is_some())];
        let foreign: Vec<&(&str, bool)> = match kind {
            SourceKind::Simulated => iio.iter().chain(&replay).collect(),
            SourceKind::Iio => sim.iter().chain(&replay).collect(),
            SourceKind::Replay => sim.iter().chain(&iio).collect(),
        };
        if let Some((flag, _)) = foreign.into_iter().find(|(_, given)| *given) {
            bail!("{flag} does not apply to --source {}", kind.name());
        }
        Ok(match kind {
            SourceKind::Simulated => {
                let d = SimulatedConfig::default();
                SourceConfig::Simulated(SimulatedConfig {
                    noise_std: self.noise_std.unwrap_or(d.noise_std),
                    ambient: self.ambient.unwrap_or(d.ambient),
                    seed: self.seed.unwrap_or(d.seed),
                })
            }
            SourceKind::Iio => {
                let d = IioConfig::default();
                SourceConfig::Iio(IioConfig {
                    path: self.iio_path.clone(),
                    scale: self.iio_scale.unwrap_or(d.scale),
                    offset: self.iio_offset.unwrap_or(d.offset),
                })
            }
            SourceKind::Replay => SourceConfig::Replay(ReplayConfig {
                path: self.replay_path.clone().context("--source replay needs --replay-path")?,
                at_end: self.replay_at_end.unwrap_or_default(),
            }),
        })
    }

    /// The configuration: the file (if any) with the inline flags applied.
    fn sensor_config(&self) -> Result<SensorConfig> {
        let mut config = match &self.config {
            Some(path) => SensorConfig::load(path).with_context(|| format!("loading --config {}", path.display()))?,
            None => SensorConfig {
                id: self.id.context("--id is required without --config")?,
                position: [0.0, 0.0],
                swarm: None,
                swarm_size: None,
                rate_hz: sensor::config::DEFAULT_RATE_HZ,
                source: SourceConfig::default(),
            },
        };
        if self.config.is_none() && self.position.is_none() {
            bail!("--position X Y is required without --config");
        }
        if let Some(id) = self.id {
            config.id = id;
        }
        if let Some(p) = &self.position {
            // clap's num_args = 2 guarantees two values.
            config.position = [p[0], p[1]];
        }
        if let Some(r) = self.rate_hz {
            config.rate_hz = r;
        }
        match self.source {
            Some(kind) => config.source = self.inline_source(kind)?,
            None if self.config.is_none() => {
                config.source = self.inline_source(SourceKind::Simulated)?;
            }
            None => {
                if let Some(flag) = [
                    ("--noise-std", self.noise_std.is_some()),
                    ("--ambient", self.ambient.is_some()),
                    ("--seed", self.seed.is_some()),
                    ("--iio-path", self.iio_path.is_some()),
                    ("--iio-scale", self.iio_scale.is_some()),
                    ("--iio-offset", self.iio_offset.is_some()),
                    ("--replay-path", self.replay_path.is_some()),
                    ("--replay-at-end", self.replay_at_end.is_some()),
                ]
                .iter()
                .find(|(_, given)| *given)
                {
                    bail!("{} with --config needs --source too", flag.0);
                }
            }
        }
        Ok(config)
    }
}

/// `--swarm` given on the command line wins over the file's `swarm`, which wins over
/// `--swarm`'s default (`swarm-size` follows the same rule, in `main`).
fn resolve_swarm(from_file: Option<&SwarmName>, cli_swarm: &str, cli_explicit: bool) -> Result<SwarmName> {
    match from_file {
        Some(s) if !cli_explicit => Ok(s.clone()),
        _ => SwarmName::new(cli_swarm).context("invalid --swarm"),
    }
}

fn log_report(report: &RunReport) {
    let c = &report.counts;
    let s = &c.skipped;
    tracing::info!(
        end = ?report.end,
        elapsed_s = report.elapsed_s,
        published = c.published,
        skipped = s.total(),
        skipped_no_truth_yet = s.no_truth_yet,
        skipped_iio_unreadable = s.iio_unreadable,
        skipped_iio_unparsable = s.iio_unparsable,
        skipped_non_positive = s.non_positive,
        skipped_not_finite = s.not_finite,
        late_periods = c.late_periods,
        truths_heard = c.truths_heard,
        truths_refused = c.truths_refused,
        truths_foreign_source = c.truths_foreign_source,
        publish_failed = report.publish_failed,
        malformed_frames = report.bus.malformed.total(),
        frames_sent = report.bus.transport.frames_sent,
        "sensor stopped"
    );
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| format!("info,zenoh=warn,{}", bus_transport::QUIET_LOG_DIRECTIVES).into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only on a terminal: logs redirected to files stay plain text.
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    // iceoryx2 logs through its own logger; keep it to errors unless IOX2_LOG_LEVEL says
    // otherwise (silences "No config file was loaded" on every start).
    bus_transport::ipc::quiet_logs();

    let matches: ArgMatches = Cli::command().get_matches();
    let mut cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    cli.child.apply()?;
    let given = |id: &str| matches.value_source(id) == Some(ValueSource::CommandLine);

    let config = cli.sensor_config()?;
    let params = config.validate().context("invalid sensor configuration")?;
    if let Some(d) = cli.duration_s
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration-s = {d}: must be a finite number > 0");
    }
    let swarm = resolve_swarm(params.swarm.as_ref(), &cli.transport.swarm, given("swarm"))?;
    if let (Some(n), false) = (params.swarm_size, given("swarm_size")) {
        cli.transport.swarm_size = n;
    }
    let source = open_source(&params).context("opening the reading source")?;

    let backend = cli.transport.backend(&format!("sensor-{}", params.id)).context("invalid transport arguments")?;
    let transport = open_transport(&backend).context("opening the transport")?;
    let mut bus = Bus::new(swarm, transport);

    // Registered after the transport is open, so no backend handler can replace ours.
    let shutdown = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&shutdown)).context("installing the signal handler")?;
    }

    let report =
        run(&params, source, &mut bus, &WallClock::new(), StopWhen { shutdown: &shutdown, duration_s: cli.duration_s })
            .context("running the sensor")?;
    // Release the transport (iceoryx2 node, zenoh session) before reporting.
    drop(bus);
    log_report(&report);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cli(args: &[&str]) -> Cli {
        Cli::try_parse_from(std::iter::once("sensor-node").chain(args.iter().copied())).expect("parse")
    }

    fn example_config() -> String {
        concat!(env!("CARGO_MANIFEST_DIR"), "/sensor.example.toml").to_owned()
    }

    #[test]
    fn inline_flags_make_a_simulated_sensor_with_defaults() {
        let c = cli(&["--id", "3", "--position", "-0.5", "1", "--noise-std", "0.1"]).sensor_config().unwrap();
        assert_eq!((c.id, c.position, c.rate_hz), (3, [-0.5, 1.0], 10.0));
        assert_eq!(c.source, SourceConfig::Simulated(SimulatedConfig { noise_std: 0.1, ambient: 0.0, seed: 0 }));
    }

    #[test]
    fn inline_flags_override_the_file_and_source_replaces_its_source() {
        let path = example_config();
        let c =
            cli(&["--config", &path, "--id", "8", "--source", "iio", "--iio-scale", "0.5"]).sensor_config().unwrap();
        assert_eq!(c.id, 8);
        assert_eq!(c.position, [1.0 / 6.0, 1.0 / 6.0]);
        assert_eq!(c.source, SourceConfig::Iio(IioConfig { path: None, scale: 0.5, offset: 0.0 }));
    }

    #[test]
    fn a_flag_of_another_source_is_refused() {
        let e = cli(&["--id", "1", "--position", "0", "0", "--iio-path", "/x"]).sensor_config().unwrap_err();
        assert_eq!(e.to_string(), "--iio-path does not apply to --source simulated");
        let path = example_config();
        let e = cli(&["--config", &path, "--seed", "3"]).sensor_config().unwrap_err();
        assert!(e.to_string().contains("needs --source"), "{e}");
    }

    #[test]
    fn replay_needs_a_path() {
        let e = cli(&["--id", "1", "--position", "0", "0", "--source", "replay"]).sensor_config().unwrap_err();
        assert!(e.to_string().contains("--replay-path"), "{e}");
    }

    #[test]
    fn explicit_swarm_beats_the_file_which_beats_the_default() {
        let file = SwarmName::new("from-file").unwrap();
        assert_eq!(resolve_swarm(Some(&file), "cvt", false).unwrap().as_str(), "from-file");
        assert_eq!(resolve_swarm(Some(&file), "cli", true).unwrap().as_str(), "cli");
        assert_eq!(resolve_swarm(None, "cvt", false).unwrap().as_str(), "cvt");
        assert!(resolve_swarm(None, "a/b", true).is_err());
    }
}

//! The `agent` command line: every important setting inline, or `--config FILE` with
//! flags laid over the file. Raw flags become validated parameters once, in
//! [`CommandLine::raw_config`] and `RawConfig::validate`.

use robot::config::{ConfigLoadError, Mode, Pacing, RawConfig, load};

#[path = "../../bus-schema/transport/cli/transport_args.rs"]
pub mod transport_args;

use transport_args::parse_from_str;

/// The command line of the `agent` binary: every important setting inline, or
/// `--config FILE` with flags overriding the file.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "agent",
    about = "One CVT phototaxis robot on a real bus (iceoryx2 or zenoh)",
    allow_negative_numbers = true
)]
pub struct Cli {
    /// TOML configuration file (flags given here override it).
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
    /// Robot id.
    #[arg(long)]
    pub id: Option<u32>,
    /// Start position x,y in metres.
    #[arg(long, value_parser = parse_numbers::<2>, allow_hyphen_values = true)]
    pub start: Option<[f64; 2]>,
    /// Coordination mode.
    #[arg(long, value_parser = parse_from_str::<Mode>, value_name = "sync|async")]
    pub mode: Option<Mode>,
    /// Region rectangle x0,y0,x1,y1 in metres.
    #[arg(long, value_parser = parse_numbers::<4>, allow_hyphen_values = true)]
    pub region: Option<[f64; 4]>,
    /// Drop-off of the coverage Gaussian, 1/m^2.
    #[arg(long)]
    pub coverage_sigma: Option<f64>,
    /// Proportional gain.
    #[arg(long)]
    pub kp: Option<f64>,
    /// Damping gain.
    #[arg(long)]
    pub kd: Option<f64>,
    /// Body integration step, seconds.
    #[arg(long)]
    pub dt_s: Option<f64>,
    /// Body time per round / update, seconds.
    #[arg(long)]
    pub retarget_period_s: Option<f64>,
    /// Pacing against the wall clock.
    #[arg(long, value_parser = parse_from_str::<Pacing>, value_name = "real-time|as-fast-as-possible")]
    pub pacing: Option<Pacing>,
    /// Stop after this much wall time, seconds.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Stop after this many rounds / updates.
    #[arg(long)]
    pub max_rounds: Option<u64>,
    /// Pose topics 0..max-robots are subscribed.
    #[arg(long)]
    pub max_robots: Option<u32>,
    /// Reading topics 0..max-sensors are subscribed.
    #[arg(long)]
    pub max_sensors: Option<u32>,
    /// Async jitter RNG seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Sync: a silent member is dropped after this many seconds.
    #[arg(long)]
    pub peer_timeout_s: Option<f64>,
    /// Sync: robots (self included) to know before round 1.
    #[arg(long)]
    pub start_quorum: Option<usize>,
    /// Sensors to hear from before the first round / update.
    #[arg(long)]
    pub start_readings: Option<u32>,
    /// Longest wait for --start-readings and --start-quorum, seconds.
    #[arg(long)]
    pub start_timeout_s: Option<f64>,
    /// Async: update period, seconds.
    #[arg(long)]
    pub period_s: Option<f64>,
    /// Async: jitter half-width, seconds.
    #[arg(long)]
    pub jitter_s: Option<f64>,
    /// Async: phase of the first update, seconds.
    #[arg(long)]
    pub phase_s: Option<f64>,
    /// Async: forget poses older than this, seconds.
    #[arg(long)]
    pub max_pose_age_s: Option<f64>,
    /// The bus.
    #[command(flatten)]
    pub transport: transport_args::TransportArgs,
    /// Started by a harness or a launcher.
    #[command(flatten)]
    pub child: transport_args::ChildArgs,
}

/// A parsed command line, with whether the shared `--swarm` / `--swarm-size` flags were
/// given explicitly (they have defaults, which must not override a config file).
#[derive(Debug, Clone)]
pub struct CommandLine {
    /// The flags.
    pub cli: Cli,
    /// `--swarm` was given.
    pub swarm_given: bool,
    /// `--swarm-size` was given.
    pub swarm_size_given: bool,
}

impl CommandLine {
    /// Parses `args` (the program name first).
    ///
    /// # Errors
    /// The clap error (print it with `exit()`), for `--help` too.
    pub fn parse_from<I, T>(args: I) -> Result<Self, clap::Error>
    where
        I: IntoIterator<Item = T>,
        T: Into<std::ffi::OsString> + Clone,
    {
        use clap::{CommandFactory, FromArgMatches, parser::ValueSource};
        let matches = Cli::command().try_get_matches_from(args)?;
        let cli = Cli::from_arg_matches(&matches)?;
        let given = |id: &str| matches.value_source(id) == Some(ValueSource::CommandLine);
        Ok(Self { swarm_given: given("swarm"), swarm_size_given: given("swarm_size"), cli })
    }

    /// The configuration: `--config FILE` (or the defaults) with the flags laid over it.
    ///
    /// # Errors
    /// [`ConfigLoadError::Read`] or [`ConfigLoadError::Parse`] for the file.
    pub fn raw_config(&self) -> Result<RawConfig, ConfigLoadError> {
        let mut raw = match &self.cli.config {
            Some(path) => load(path)?,
            None => RawConfig::default(),
        };
        self.cli.apply(&mut raw, self.swarm_given, self.swarm_size_given);
        Ok(raw)
    }
}

impl Cli {
    /// Lays the flags given over `raw`. `swarm` and `swarm_size` come from the shared
    /// transport flags and override the file only when given explicitly (`*_given`).
    pub fn apply(&self, raw: &mut RawConfig, swarm_given: bool, swarm_size_given: bool) {
        fn set<T: Clone>(slot: &mut T, v: &Option<T>) {
            if let Some(v) = v {
                *slot = v.clone();
            }
        }
        if let Some(id) = self.id {
            raw.id = Some(id);
        }
        if self.start.is_some() {
            raw.start = self.start;
        }
        set(&mut raw.mode, &self.mode);
        set(&mut raw.parameters.region, &self.region);
        set(&mut raw.parameters.coverage_sigma, &self.coverage_sigma);
        set(&mut raw.parameters.gains.kp, &self.kp);
        set(&mut raw.parameters.gains.kd, &self.kd);
        set(&mut raw.parameters.dt_s, &self.dt_s);
        set(&mut raw.parameters.retarget_period_s, &self.retarget_period_s);
        set(&mut raw.pacing, &self.pacing);
        if self.duration_s.is_some() {
            raw.duration_s = self.duration_s;
        }
        if self.max_rounds.is_some() {
            raw.max_rounds = self.max_rounds;
        }
        if self.max_robots.is_some() {
            raw.max_robots = self.max_robots;
        }
        set(&mut raw.max_sensors, &self.max_sensors);
        if self.seed.is_some() {
            raw.seed = self.seed;
        }
        set(&mut raw.sync.peer_timeout_s, &self.peer_timeout_s);
        set(&mut raw.sync.start_quorum, &self.start_quorum);
        set(&mut raw.start_timeout_s, &self.start_timeout_s);
        set(&mut raw.start_readings, &self.start_readings);
        if self.period_s.is_some() {
            raw.async_.period_s = self.period_s;
        }
        set(&mut raw.async_.jitter_s, &self.jitter_s);
        set(&mut raw.async_.phase_s, &self.phase_s);
        if self.max_pose_age_s.is_some() {
            raw.async_.max_pose_age_s = self.max_pose_age_s;
        }
        if swarm_given {
            raw.swarm.clone_from(&self.transport.swarm);
        }
        if swarm_size_given {
            raw.swarm_size = self.transport.swarm_size;
        }
    }
}

/// Parses `N` comma-separated numbers, e.g. `0.25,0.75` (a flag's value; clap shows
/// the message).
fn parse_numbers<const N: usize>(text: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated numbers, got {text:?}"));
    }
    let mut out = [0.0; N];
    for (slot, part) in out.iter_mut().zip(parts) {
        *slot = part.parse().map_err(|e| format!("{part:?}: {e}"))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot::geometry::Point;

    #[test]
    fn comma_separated_numbers_parse_with_their_count() {
        assert_eq!(parse_numbers::<2>("0.25, -0.75"), Ok([0.25, -0.75]));
        assert!(parse_numbers::<2>("0.25").is_err());
        assert!(parse_numbers::<4>("0,0,1,x").is_err());
    }

    #[test]
    fn flags_override_the_file_and_transport_defaults_do_not() {
        let file =
            RawConfig::from_str("id = 1\nstart = [0.5, 0.5]\nswarm = \"lab\"\nswarm-size = 8\ndt-s = 0.1").unwrap();
        let line = CommandLine::parse_from(["agent", "--id", "3", "--start", "0.2,0.3", "--mode", "async"]).unwrap();
        let mut raw = file.clone();
        line.cli.apply(&mut raw, line.swarm_given, line.swarm_size_given);
        let p = raw.validate().unwrap();
        assert_eq!((p.core.id, p.start, p.mode), (3, Point::new(0.2, 0.3), Mode::Async));
        assert_eq!((p.swarm.as_str(), p.swarm_size, p.dt_s), ("lab", 8, 0.1), "not given: the file's values stay");
        let line = CommandLine::parse_from(["agent", "--swarm", "other", "--swarm-size", "4"]).unwrap();
        let mut raw = file;
        line.cli.apply(&mut raw, line.swarm_given, line.swarm_size_given);
        assert_eq!((raw.swarm.as_str(), raw.swarm_size), ("other", 4));
    }

    #[test]
    fn an_iceoryx2_receive_yields_before_it_sleeps_unless_told_not_to() {
        let yields = |args: &[&str]| {
            let line = CommandLine::parse_from(std::iter::once("agent").chain(args.iter().copied())).unwrap();
            match line.cli.transport.backend("robot-1").unwrap() {
                bus_transport::backend::BackendConfig::Ipc(c) => c.yield_before_blocking,
                _ => panic!("not iceoryx2"),
            }
        };
        assert!(yields(&["--transport", "ipc"]));
        assert!(!yields(&["--transport", "ipc", "--ipc-no-yield"]));
    }

    #[test]
    fn every_setting_can_be_given_inline() {
        let line = CommandLine::parse_from([
            "agent",
            "--id",
            "2",
            "--start",
            "0.1,0.9",
            "--region",
            "0,0,2,1",
            "--coverage-sigma",
            "50",
            "--kp",
            "2",
            "--kd",
            "1",
            "--dt-s",
            "0.01",
            "--retarget-period-s",
            "0.1",
            "--pacing",
            "as-fast-as-possible",
            "--max-rounds",
            "7",
            "--peer-timeout-s",
            "0.5",
            "--start-quorum",
            "4",
            "--start-readings",
            "9",
            "--max-robots",
            "4",
            "--max-sensors",
            "9",
        ])
        .unwrap();
        let p = line.raw_config().unwrap().validate().unwrap();
        assert_eq!((p.core.id, p.start, p.core.coverage_sigma), (2, Point::new(0.1, 0.9), 50.0));
        assert_eq!(
            (p.core.gains.kp, p.core.gains.kd, p.steps_per_retarget, p.pacing),
            (2.0, 1.0, 10, Pacing::AsFastAsPossible)
        );
        assert_eq!((p.max_rounds, p.sync.peer_timeout_s, p.sync.start_quorum, p.start_readings), (Some(7), 0.5, 4, 9));
        assert_eq!((p.max_robots, p.max_sensors), (4, 9));
    }
}

//! The command line: one file per subcommand, the arguments they share here.

mod cells;
mod certs;
mod chaos;
mod compare;
mod estimate;
mod estimator_study;
mod launch;
mod observe;
mod range_sweep;
mod router;
mod run;
mod scenarios;
mod sweep;
#[path = "../../../bus-schema/transport/cli/transport_args.rs"]
pub mod transport_args;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, bail};
use bus_transport::backend::TransportKind;
use harness::process::{Options, ZenohSecurity};
use harness::scenario::{Scenario, ScenarioFile};
use robot::config::{Mode, Pacing};
use transport_args::parse_from_str;

#[derive(Debug, clap::Parser)]
#[command(
    name = "sim-harness",
    version,
    about = "CVT phototaxis swarm: scenarios, simulator, multi-process runs, reports",
    allow_negative_numbers = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Run a scenario (a TOML file or a preset name) and write its records.
    Run(run::RunArgs),
    /// The same scenario and seeds in sync and async mode, side by side.
    Compare(compare::CompareArgs),
    /// Deterministic fault simulation: every seed draws a fault schedule (crashes,
    /// freezes, partitions, a hostile stranger, lossy links, clock drift), runs the robot
    /// nodes under it in virtual time, and checks invariants at every step.
    Chaos(chaos::ChaosArgs),
    /// How few static sensors still find the light: a sweep over the number of static
    /// sensors (random placements), reading noise, and robots' onboard readings off and on.
    Sweep(sweep::SweepArgs),
    /// What communication range the swarm needs: the scenario with each range
    /// (range-limited cells) and without a limit.
    RangeSweep(range_sweep::RangeSweepArgs),
    /// Watch a swarm running elsewhere (its agents and sensor-nodes on other hosts) and
    /// write the same records, plots and index.html; starts nothing.
    Observe(observe::ObserveArgs),
    /// A zenoh router for a swarm spread over hosts: agents, sensor-nodes and observers
    /// connect to it as clients. Runs until SIGINT/SIGTERM.
    Router(router::RouterArgs),
    /// Start, supervise and stop this host's members of a swarm file: its router,
    /// observer, sensor-nodes and agents (restarted when they fail). Runs until
    /// SIGINT/SIGTERM, which every member gets to leave cleanly.
    Launch(launch::LaunchArgs),
    /// Make a swarm file's certificates: a CA, the router's identity and one per member
    /// (the common name is the member's name, which the router's ACL matches).
    Certs(certs::CertsArgs),
    /// List the shipped scenario presets.
    Scenarios,
    /// Voronoi cells, masses and centroids: JSON on stdin, JSON on stdout.
    Cells,
    /// Light estimate from readings: JSON on stdin, JSON on stdout.
    Estimate,
    /// How often the zooming grid lands in a local minimum, against the global search.
    EstimatorStudy(estimator_study::StudyArgs),
}

impl Command {
    /// Runs the command.
    pub fn run(self) -> anyhow::Result<()> {
        match self {
            Command::Run(a) => a.run(),
            Command::Compare(a) => a.run(),
            Command::Chaos(a) => a.run(),
            Command::Sweep(a) => a.run(),
            Command::RangeSweep(a) => a.run(),
            Command::Observe(a) => a.run(),
            Command::Router(a) => a.run(),
            Command::Launch(a) => a.run(),
            Command::Certs(a) => a.run(),
            Command::Scenarios => scenarios::run(),
            Command::Cells => cells::run(),
            Command::Estimate => estimate::run(),
            Command::EstimatorStudy(a) => a.run(),
        }
    }
}

/// The scenario and its overrides, as every scenario command takes them.
#[derive(Debug, Clone, clap::Args)]
pub struct ScenarioArgs {
    /// Scenario file or preset name (see `sim-harness scenarios`).
    pub scenario: String,
    /// Override a scenario field, `KEY=VALUE` with a dotted key and a TOML value
    /// (`--set robot-radius-m=0.03 --set robots.random=50`); repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
}

impl ScenarioArgs {
    /// The scenario as written, overrides applied, not yet validated.
    pub fn file(&self) -> anyhow::Result<ScenarioFile> {
        let mut file = Scenario::load_file_with(&self.scenario, &self.set)
            .with_context(|| format!("scenario {:?}", self.scenario))?;
        if let Some(seed) = self.seed {
            file.seed = seed;
        }
        Ok(file)
    }

    /// The validated scenario.
    pub fn load(&self) -> anyhow::Result<Scenario> {
        Scenario::from_file(self.file()?).with_context(|| format!("scenario {:?}", self.scenario))
    }
}

/// Where the robots run: `mem` in-process, `ipc` or `zenoh` one process per robot and
/// sensor, and the settings only multi-process runs use.
#[derive(Debug, Clone, clap::Args)]
pub struct MultiArgs {
    /// Where the robots run: mem (in-process, virtual time), ipc (iceoryx2 processes on
    /// this host) or zenoh (processes over Zenoh).
    #[arg(long, default_value = "mem", value_parser = parse_from_str::<TransportKind>, value_name = "mem|ipc|zenoh")]
    pub transport: TransportKind,
    /// Multi-process sync runs: agent pacing.
    #[arg(long, default_value = "as-fast-as-possible", value_parser = parse_from_str::<Pacing>, value_name = "as-fast-as-possible|real-time")]
    pub pacing: Pacing,
    /// Multi-process runs: folder holding `agent` and `sensor-node` (default: next to
    /// this executable, or $CVT_BIN_DIR).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Multi-process runs: readings per second of each sensor-node (default: over
    /// iceoryx2 50, more than a deployed sensor's default, so rounds run as fast as
    /// possible get fresh readings; over Zenoh two per round period, what a robot takes).
    #[arg(long)]
    pub sensor_rate_hz: Option<f64>,
    /// Zenoh runs: tls (mutual TLS over QUIC with a certificate per member, made for the
    /// run, and the router's per-member access-control list) or none (plain TCP on loopback: any
    /// process on the host can publish as any member).
    #[arg(long, default_value = "tls", value_parser = parse_from_str::<ZenohSecurity>, value_name = "tls|none")]
    pub zenoh_security: ZenohSecurity,
    /// iceoryx2 runs: iceoryx2's directory for the run's files (default: iceoryx2's own,
    /// /tmp/iceoryx2, or /dev/shm/iceoryx2 when that is not on a tmpfs and /dev/shm is).
    #[arg(long, value_name = "DIR")]
    pub ipc_root: Option<PathBuf>,
    /// iceoryx2 runs: every process's receive sleeps at once when it has nothing to take,
    /// without first yielding the CPU once (passed to the children as --ipc-no-yield).
    #[arg(long)]
    pub ipc_no_yield: bool,
}

impl MultiArgs {
    /// The multi-process options (`None` for in-process runs).
    pub fn options(&self, mode: Mode) -> anyhow::Result<Option<Options>> {
        if self.transport == TransportKind::Mem {
            return Ok(None);
        }
        if let Some(hz) = self.sensor_rate_hz
            && !(hz.is_finite() && hz > 0.0)
        {
            bail!("--sensor-rate-hz must be a positive number, got {hz}");
        }
        if let Some(root) = &self.ipc_root {
            bus_transport::ipc::validate_root(root).context("--ipc-root")?;
        }
        Ok(Some(Options {
            backend: self.transport,
            mode,
            pacing: self.pacing,
            bin_dir: self.bin_dir.clone(),
            sensor_rate_hz: self.sensor_rate_hz,
            zenoh_security: self.zenoh_security,
            ipc_root: self.ipc_root.clone(),
            ipc_yield: !self.ipc_no_yield,
        }))
    }
}

/// SIGINT/SIGTERM set the returned flag: long runs then stop (children included) and
/// write partial records.
pub fn stop_on_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    Ok(stop)
}

/// A progress bar on stderr for `len` units of `unit` (hidden when stderr is not a
/// terminal).
pub fn progress_bar(len: u64, unit: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {unit}, {{eta}} left"))
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// All of stdin, for the commands that read JSON there.
fn stdin() -> anyhow::Result<String> {
    let mut s = String::new();
    std::io::Read::read_to_string(&mut std::io::stdin(), &mut s).context("reading stdin")?;
    Ok(s)
}

//! `sim-harness`: run scenarios, compare modes, and the `cells` / `estimate` JSON tools.

use std::io::Read;
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use sim_harness::report::{Summary, write_run};
use sim_harness::scenario::{PRESETS, Scenario};
use sim_harness::simulate::{Mode, simulate};

#[derive(Debug, Parser)]
#[command(name = "sim-harness", version, about = "CVT phototaxis swarm: scenarios, simulator, reports")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Where the robots run and how they talk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TransportKind {
    /// In-process simulator (virtual time).
    Mem,
    /// One process per robot and sensor over iceoryx2 (this host).
    Ipc,
    /// One process per robot and sensor over Zenoh.
    Zenoh,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario (a TOML file or a preset name) and write its records.
    Run {
        /// Scenario file or preset name (see `sim-harness scenarios`).
        scenario: String,
        /// Coordination mode.
        #[arg(long, value_enum, default_value = "sync")]
        mode: Mode,
        /// Transport.
        #[arg(long, value_enum, default_value = "mem")]
        transport: TransportKind,
        /// Output folder for summary.json, trace.csv and rounds.csv.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// List the shipped scenario presets.
    Scenarios,
    /// Voronoi cells, masses and centroids: JSON on stdin, JSON on stdout.
    Cells,
    /// Light estimate from readings: JSON on stdin, JSON on stdout.
    Estimate,
    /// How often the zooming grid lands in a local minimum, against the global search.
    EstimatorStudy {
        /// Random layouts to try.
        #[arg(long, default_value_t = 1000)]
        trials: u32,
        /// Sensors per layout.
        #[arg(long, default_value_t = 9)]
        sensors: u32,
        /// RNG seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Run { scenario, mode, transport, out, seed } => run(&scenario, mode, transport, &out, seed),
        Command::Scenarios => {
            for (name, text) in PRESETS {
                let s = Scenario::from_str(text).with_context(|| format!("preset {name}"))?;
                println!("{name:<12} {}", s.file.description);
            }
            Ok(())
        }
        Command::Cells => {
            println!("{}", sim_harness::tools::cells_json(&stdin()?)?);
            Ok(())
        }
        Command::Estimate => {
            println!("{}", sim_harness::tools::estimate_json(&stdin()?)?);
            Ok(())
        }
        Command::EstimatorStudy { trials, sensors, seed } => {
            let study = sim_harness::study::run(trials, sensors, seed);
            println!("{}", serde_json::to_string_pretty(&study)?);
            Ok(())
        }
    }
}

fn stdin() -> anyhow::Result<String> {
    let mut s = String::new();
    std::io::stdin().read_to_string(&mut s).context("reading stdin")?;
    Ok(s)
}

fn run(
    name: &str,
    mode: Mode,
    transport: TransportKind,
    out: &std::path::Path,
    seed: Option<u64>,
) -> anyhow::Result<()> {
    let mut file = Scenario::load_file(name).with_context(|| format!("loading scenario {name:?}"))?;
    if let Some(seed) = seed {
        file.seed = seed;
    }
    let scenario = Scenario::from_file(file).with_context(|| format!("validating scenario {name:?}"))?;
    if transport != TransportKind::Mem {
        bail!("--transport {transport:?}: multi-process runs are not available yet; use --transport mem");
    }
    // The harness times the run on the wall clock; the simulation itself is virtual time.
    #[allow(clippy::disallowed_methods)]
    let started = std::time::Instant::now();
    let sim = simulate(&scenario, mode)?;
    let summary = Summary::of(&scenario, mode, &sim, started.elapsed().as_secs_f64());
    write_run(out, &summary, &sim)?;
    println!("{}", summary.human());
    println!("records in {}", out.display());
    Ok(())
}

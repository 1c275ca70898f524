//! `sim-harness`: run scenarios, compare modes, and the `cells` / `estimate` JSON tools.
//!
//! `run SCENARIO --transport ipc|zenoh [--mode sync|async] [--pacing as-fast-as-possible|real-time]
//! [--bin-dir DIR] --out DIR` runs one `agent` process per robot and one `sensor-node` per
//! sensor (see `sim_harness::multiprocess`); SIGINT/SIGTERM stop the children and write
//! the records with `partial: true`.

use std::io::Read;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use sim_harness::multiprocess::{Backend, Options, SyncPacing};
use sim_harness::report::Summary;
use sim_harness::scenario::{PRESETS, Scenario};
use sim_harness::simulate::{Mode, simulate_with_progress};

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
        /// Override a scenario field, `KEY=VALUE` with a dotted key and a TOML value
        /// (`--set robot-radius-m=0.03 --set robots.random=50`); repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[command(flatten)]
        multi: MultiArgs,
    },
    /// The same scenario and seeds in sync and async mode, in-process, side by side.
    Compare {
        /// Scenario file or preset name.
        scenario: String,
        /// Number of seeds, starting at the scenario's.
        #[arg(long, default_value_t = 1)]
        seeds: u32,
        /// Override a scenario field, `KEY=VALUE` with a dotted key and a TOML value
        /// (`--set robot-radius-m=0.03 --set robots.random=50`); repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Transport: in-process (default), or one process per robot and sensor.
        #[arg(long, value_enum, default_value = "mem")]
        transport: TransportKind,
        /// Output folder for compare.json, the plots and index.html (multi-process runs
        /// keep each run's records in `seed-S-sync`, `seed-S-async` below it).
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
        #[command(flatten)]
        multi: MultiArgs,
    },
    /// How few static sensors still find the light: a sweep over the number of static
    /// sensors (random placements), reading noise, and robots' onboard readings off and on.
    Sweep {
        /// Scenario file or preset name (its light, robots and estimator are kept).
        scenario: String,
        /// Static sensor counts, `FIRST..=LAST`.
        #[arg(long, default_value = "1..=25", value_parser = parse_range)]
        sensors: std::ops::RangeInclusive<u32>,
        /// Reading noise levels (log-intensity standard deviation), comma separated.
        #[arg(long, value_delimiter = ',', default_value = "0,0.05")]
        noise: Vec<f64>,
        /// Placements (seeds) per point, starting at the scenario's seed.
        #[arg(long, default_value_t = 3)]
        seeds: u32,
        /// Override a scenario field, `KEY=VALUE` with a dotted key and a TOML value
        /// (`--set robot-radius-m=0.03 --set robots.random=50`); repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output folder for sweep.csv, sweep.json and sweep.svg.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
    },
    /// What communication range the swarm needs: the scenario with each range
    /// (range-limited cells) and without a limit.
    RangeSweep {
        /// Scenario file or preset name.
        scenario: String,
        /// Communication ranges, metres, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "0.1,0.2,0.3,0.4,0.6,0.8,1.2")]
        ranges: Vec<f64>,
        /// Override a scenario field, `KEY=VALUE` with a dotted key and a TOML value
        /// (`--set robot-radius-m=0.03 --set robots.random=50`); repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output folder for range-sweep.csv.
        #[arg(long, default_value = "out/range-sweep")]
        out: PathBuf,
    },
    /// Watch a swarm running elsewhere (its agents and sensor-nodes on other hosts) and
    /// write the same records, plots and index.html; starts nothing.
    Observe {
        /// The scenario the swarm runs (robot and sensor counts, region, light).
        scenario: String,
        /// The swarm's coordination mode.
        #[arg(long, value_enum, default_value = "sync")]
        mode: Mode,
        /// Longest observation, seconds (it also ends when every robot heard has left).
        #[arg(long, default_value_t = 60.0)]
        duration_s: f64,
        /// Also play the scenario's light, for `sensor-node --source simulated`.
        #[arg(long)]
        publish_light: bool,
        /// Override a scenario field, `KEY=VALUE` (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output folder.
        #[arg(long, default_value = "out/observe")]
        out: PathBuf,
        #[command(flatten)]
        transport: bus_schema::backend::TransportArgs,
    },
    /// A zenoh router for a swarm spread over hosts: agents, sensor-nodes and observers
    /// connect to it as clients. Runs until SIGINT/SIGTERM.
    Router {
        /// Endpoints to listen on (repeatable), e.g. tcp/0.0.0.0:7447 or tls/0.0.0.0:7448.
        #[arg(long, default_value = "tcp/0.0.0.0:7447")]
        listen: Vec<String>,
        /// A zenoh json5 config file (TLS, access control); `--listen` overrides its
        /// endpoints.
        #[arg(long)]
        zenoh_config: Option<PathBuf>,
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
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        // Colour codes only on a terminal: logs redirected to files stay plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match Cli::parse().command {
        Command::Run { scenario, mode, transport, out, seed, set, multi } => {
            run(&scenario, &set, mode, transport, &out, seed, multi)
        }
        Command::Compare { scenario, seeds, set, transport, out, multi } => {
            compare(&scenario, &set, seeds, transport, &out, multi)
        }
        Command::Sweep { scenario, sensors, noise, seeds, set, out } => {
            sweep(&scenario, &set, sensors, &noise, seeds, &out)
        }
        Command::RangeSweep { scenario, ranges, set, out } => range_sweep(&scenario, &set, &ranges, &out),
        Command::Observe { scenario, mode, duration_s, publish_light, set, out, transport } => {
            observe(&scenario, &set, mode, duration_s, publish_light, &out, &transport)
        }
        Command::Router { listen, zenoh_config } => router(listen, zenoh_config),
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

/// Settings only multi-process runs use.
#[derive(Debug, Clone, clap::Args)]
struct MultiArgs {
    /// Multi-process sync runs: agent pacing.
    #[arg(long, value_enum, default_value = "as-fast-as-possible")]
    pacing: SyncPacing,
    /// Multi-process runs: folder holding `agent` and `sensor-node` (default: next to
    /// this executable, or $CVT_BIN_DIR).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Multi-process runs: readings per second of each sensor-node.
    #[arg(long, default_value_t = 50.0)]
    sensor_rate_hz: f64,
}

impl MultiArgs {
    /// The multi-process options for `transport` (`None` for in-process runs).
    fn options(&self, transport: TransportKind, mode: Mode) -> anyhow::Result<Option<Options>> {
        let backend = match transport {
            TransportKind::Mem => return Ok(None),
            TransportKind::Ipc => Backend::Ipc,
            TransportKind::Zenoh => Backend::Zenoh,
        };
        if !(self.sensor_rate_hz.is_finite() && self.sensor_rate_hz > 0.0) {
            bail!("--sensor-rate-hz must be a positive number, got {}", self.sensor_rate_hz);
        }
        Ok(Some(Options {
            backend,
            mode,
            pacing: self.pacing,
            bin_dir: self.bin_dir.clone(),
            sensor_rate_hz: self.sensor_rate_hz,
        }))
    }
}

/// SIGINT/SIGTERM set the returned flag: multi-process runs then stop their children and
/// write partial records.
fn stop_on_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    Ok(stop)
}

fn run(
    name: &str,
    set: &[String],
    mode: Mode,
    transport: TransportKind,
    out: &std::path::Path,
    seed: Option<u64>,
    multi: MultiArgs,
) -> anyhow::Result<()> {
    let mut file = Scenario::load_file_with(name, set).with_context(|| format!("loading scenario {name:?}"))?;
    if let Some(seed) = seed {
        file.seed = seed;
    }
    let scenario = Scenario::from_file(file).with_context(|| format!("validating scenario {name:?}"))?;
    if let Some(opts) = multi.options(transport, mode)? {
        let stop = stop_on_signals()?;
        let (summary, facts, _) = sim_harness::multiprocess::run(&scenario, &opts, out, &stop)?;
        println!("{}", summary.human());
        let ms = |v: Option<f64>| v.map_or("n/a".to_owned(), |v| format!("{v:.2} ms"));
        println!(
            "swarm {} | {} poses, {} readings observed | start-up {} | sync barrier latency p50 {} p99 {} max {} ({} rounds), observed round span p50 {} p99 {} | children CPU {:.2} s ({:.2} cores), harness CPU {:.2} s | stop: {}{}",
            facts.swarm,
            facts.poses_observed,
            facts.readings_observed,
            facts.startup_s.map_or("n/a".to_owned(), |s| format!("{s:.2} s")),
            ms(facts.round_latency_ms_p50),
            ms(facts.round_latency_ms_p99),
            ms(facts.round_latency_ms_max),
            facts.round_latency_samples,
            ms(facts.observed_round_span_ms_p50),
            ms(facts.observed_round_span_ms_p99),
            facts.children_cpu_s,
            facts.children_cores_used,
            facts.harness_cpu_s,
            facts.stop,
            if summary.partial { " (partial)" } else { "" }
        );
        println!("records in {}", out.display());
        if summary.partial {
            bail!("the run stopped early ({}); partial records in {}", facts.stop, out.display());
        }
        return Ok(());
    }
    // The harness times the run on the wall clock; the simulation itself is virtual time.
    #[allow(clippy::disallowed_methods)]
    let started = std::time::Instant::now();
    // A progress bar for long runs (hidden when stderr is not a terminal).
    let bar = indicatif::ProgressBar::new(u64::from(scenario.steps) + 1);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} steps, {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let sim = simulate_with_progress(&scenario, mode, |step, _| {
        if step % 64 == 0 {
            bar.set_position(u64::from(step));
        }
    })?;
    bar.finish_and_clear();
    let summary = Summary::of(&scenario, mode, &sim, started.elapsed().as_secs_f64());
    sim_harness::report::write_report(out, &scenario, &summary, &sim)?;
    println!("{}", summary.human());
    println!("records, plots (paths, metrics: SVG and PNG) and index.html in {}", out.display());
    Ok(())
}

fn compare(
    name: &str,
    set: &[String],
    seeds: u32,
    transport: TransportKind,
    out: &std::path::Path,
    multi: MultiArgs,
) -> anyhow::Result<()> {
    let file = Scenario::load_file_with(name, set).with_context(|| format!("loading scenario {name:?}"))?;
    let seeds: Vec<u64> = (0..u64::from(seeds.max(1))).map(|k| file.seed + k).collect();
    let (comparison, sync, asynchronous) = if transport == TransportKind::Mem {
        sim_harness::compare::compare(&file, &seeds)?
    } else {
        let stop = stop_on_signals()?;
        sim_harness::compare::compare_with(&file, &seeds, |scenario, mode| {
            let opts = multi.options(transport, mode)?.context("a multi-process transport")?;
            let mode_name = if mode == Mode::Sync { "sync" } else { "async" };
            let dir = out.join(format!("seed-{}-{mode_name}", scenario.file.seed));
            let (summary, _, sim) = sim_harness::multiprocess::run(scenario, &opts, &dir, &stop)?;
            if summary.partial {
                bail!("the {mode_name} run stopped early; partial records in {}", dir.display());
            }
            Ok((summary, sim))
        })?
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    sim_harness::report::write_atomically(&out.join("compare.json"), &serde_json::to_vec_pretty(&comparison)?)?;
    let first = Scenario::from_file(file.clone())?;
    let figures = sim_harness::plot::write_compare_plot(out, &first, &sync, &asynchronous)?;
    let title = format!("{}: sync against async", comparison.scenario);
    sim_harness::report::write_index(out, &title, &comparison.table(), &figures, &["compare.json"])?;
    print!("{}", comparison.table());
    println!("compare.json, plots (compare, paths-sync, paths-async: SVG and PNG) and index.html in {}", out.display());
    Ok(())
}

fn observe(
    name: &str,
    set: &[String],
    mode: Mode,
    duration_s: f64,
    publish_light: bool,
    out: &std::path::Path,
    transport: &bus_schema::backend::TransportArgs,
) -> anyhow::Result<()> {
    if !(duration_s.is_finite() && duration_s > 0.0) {
        bail!("--duration-s must be positive, got {duration_s}");
    }
    let file = Scenario::load_file_with(name, set).with_context(|| format!("loading scenario {name:?}"))?;
    let scenario = Scenario::from_file(file).with_context(|| format!("validating scenario {name:?}"))?;
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let opts = sim_harness::observe::ObserveOptions {
        mode,
        swarm: transport.swarm_name()?,
        backend: transport.backend("observer")?,
        duration_s,
        publish_light,
    };
    let stop = stop_on_signals()?;
    let (summary, facts, _) = sim_harness::observe::observe(&scenario, &opts, out, &stop)?;
    println!("{}", summary.human());
    println!(
        "observed {:.1} s ({}): robots {:?}, sensors {:?}, {} poses, {} readings",
        facts.observed_s,
        facts.stop,
        facts.robots_heard,
        facts.sensors_heard,
        facts.poses_observed,
        facts.readings_observed
    );
    println!("records, plots, observe.json and index.html in {}", out.display());
    Ok(())
}

fn router(listen: Vec<String>, zenoh_config: Option<PathBuf>) -> anyhow::Result<()> {
    use bus_schema::Transport;
    use bus_schema::zenoh_transport::{ZenohConfig, ZenohMode, ZenohTransport};
    let config = ZenohConfig {
        mode: ZenohMode::Router,
        listen: listen.clone(),
        config_file: zenoh_config,
        ..ZenohConfig::default()
    };
    let mut router = ZenohTransport::new(&config).context("starting the zenoh router")?;
    println!("zenoh router {} listening on {}", router.session().zid(), listen.join(", "));
    let stop = stop_on_signals()?;
    let mut nothing = Vec::new();
    // Nothing is subscribed: receive only waits, in slices, for the stop flag.
    while !stop.load(std::sync::atomic::Ordering::SeqCst) {
        router.receive(std::time::Duration::from_millis(200), &mut nothing)?;
    }
    println!("zenoh router stopped");
    Ok(())
}

fn parse_range(text: &str) -> Result<std::ops::RangeInclusive<u32>, String> {
    let (a, b) = text.split_once("..=").ok_or_else(|| format!("expected FIRST..=LAST, got {text:?}"))?;
    let (a, b): (u32, u32) =
        (a.trim().parse().map_err(|e| format!("{a:?}: {e}"))?, b.trim().parse().map_err(|e| format!("{b:?}: {e}"))?);
    if a == 0 || a > b {
        return Err(format!("need 1 <= FIRST <= LAST, got {a}..={b}"));
    }
    Ok(a..=b)
}

fn sweep(
    name: &str,
    set: &[String],
    sensors: std::ops::RangeInclusive<u32>,
    noise: &[f64],
    seeds: u32,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    if let Some(n) = noise.iter().find(|n| !(n.is_finite() && **n >= 0.0)) {
        bail!("--noise: every level must be finite and >= 0, got {n}");
    }
    if seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let base = Scenario::load_file_with(name, set).with_context(|| format!("loading scenario {name:?}"))?;
    Scenario::from_file(base.clone()).with_context(|| format!("validating scenario {name:?}"))?;
    let total = (sensors.end() - sensors.start() + 1) as u64 * noise.len() as u64 * 2 * u64::from(seeds);
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let runs = sim_harness::sweep::run(&base, sensors, noise, seeds, || bar.inc(1))?;
    bar.finish_and_clear();
    let lines = sim_harness::sweep::lines(&runs);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    sim_harness::report::write_atomically(&out.join("sweep.csv"), sim_harness::sweep::csv(&runs).as_bytes())?;
    sim_harness::report::write_atomically(&out.join("sweep.json"), &serde_json::to_vec_pretty(&lines)?)?;
    let figures = sim_harness::plot::write_sweep_plot(out, &lines)?;
    let mut table = format!("{name}: {} runs ({} seeds per point)\n", runs.len(), seeds);
    table += &format!(
        "| noise | onboard readings | least static sensors (from there on, {:.0} % of placements succeed) |\n",
        sim_harness::sweep::ENOUGH_RATE * 100.0
    );
    table += "|---|---|---|\n";
    for l in &lines {
        let least = l.least_sensors.map_or("none in range".to_owned(), |n| n.to_string());
        table += &format!("| {} | {} | {least} |\n", l.noise_std, if l.onboard { "yes" } else { "no" });
    }
    let title = format!("{name}: how few static sensors");
    sim_harness::report::write_index(out, &title, &table, &figures, &["sweep.csv", "sweep.json"])?;
    print!("{table}");
    println!("sweep.csv, sweep.json, sweep.svg|png and index.html in {}", out.display());
    Ok(())
}

fn range_sweep(name: &str, set: &[String], ranges: &[f64], out: &std::path::Path) -> anyhow::Result<()> {
    if let Some(r) = ranges.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        bail!("--ranges: every range must be positive and finite, got {r}");
    }
    let base = Scenario::load_file_with(name, set).with_context(|| format!("loading scenario {name:?}"))?;
    Scenario::from_file(base.clone()).with_context(|| format!("validating scenario {name:?}"))?;
    let bar = indicatif::ProgressBar::new(ranges.len() as u64 + 1);
    let runs = sim_harness::sweep::range_sweep(&base, ranges, || bar.inc(1))?;
    bar.finish_and_clear();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    sim_harness::report::write_atomically(
        &out.join("range-sweep.csv"),
        sim_harness::sweep::range_csv(&runs).as_bytes(),
    )?;
    println!("| range | converged at | final H | mean tracking error | min pair distance |");
    println!("|---|---|---|---|---|");
    for r in &runs {
        println!(
            "| {} | {} | {:.4e} | {:.4} m | {:.4} m |",
            r.range_m.map_or("unlimited".to_owned(), |m| format!("{m} m")),
            r.converged_at_s.map_or("not converged".to_owned(), |t| format!("{t:.2} s")),
            r.final_cost_h,
            r.mean_tracking_error_m,
            r.min_pair_distance_m
        );
    }
    println!("range-sweep.csv in {}", out.display());
    Ok(())
}

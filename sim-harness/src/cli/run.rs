//! `sim-harness run SCENARIO [--mode sync|async] [--engine nodes|lockstep]
//! [--transport mem|ipc|zenoh] [--out DIR]`.

use std::path::PathBuf;

use anyhow::bail;
use harness::report::Summary;
use harness::sim::Engine;
use robot::config::Mode;

use super::{MultiArgs, ScenarioArgs, parse_from_str, progress_bar, stop_on_signals};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Coordination mode.
    #[arg(long, default_value = "sync", value_parser = parse_from_str::<Mode>, value_name = "sync|async")]
    mode: Mode,
    /// Output folder for summary.json, trace.csv, rounds.csv, the plots and index.html.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// In-process runs: the engine (default: robot nodes up to 300 robots and in async,
    /// lockstep above and for onboard sensors in sync).
    #[arg(long, value_parser = parse_from_str::<Engine>, value_name = "nodes|lockstep")]
    engine: Option<Engine>,
    #[command(flatten)]
    multi: MultiArgs,
}

impl RunArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let scenario = self.scenario.load()?;
        let out = &self.out;
        if let Some(opts) = self.multi.options(self.mode)? {
            if self.engine.is_some() {
                bail!("--engine chooses the in-process engine; --transport {} runs processes", opts.backend);
            }
            let stop = stop_on_signals()?;
            let (summary, facts, _) = harness::process::run(&scenario, &opts, out, &stop)?;
            println!("{}", summary.human());
            println!("{}{}", facts.human(), if summary.partial { " (partial)" } else { "" });
            println!("records in {}", out.display());
            if summary.partial {
                bail!("the run stopped early ({}); partial records in {}", facts.stop, out.display());
            }
            return Ok(());
        }
        // The harness times the run on the wall clock; the simulation itself is virtual time.
        #[allow(clippy::disallowed_methods)]
        let started = std::time::Instant::now();
        let bar = progress_bar(u64::from(scenario.steps) + 1, "steps");
        let engine = self.engine.unwrap_or_else(|| harness::sim::default_engine(&scenario, self.mode));
        let sim = harness::sim::simulate_with_progress(&scenario, self.mode, engine, |step, _| {
            if step % 64 == 0 {
                bar.set_position(u64::from(step));
            }
        })?;
        bar.finish_and_clear();
        let summary = Summary::of(&scenario, self.mode, &sim, started.elapsed().as_secs_f64());
        harness::report::write_report(out, &scenario, &summary, &sim)?;
        println!("{}", summary.human());
        println!("records, plots (paths, metrics: SVG and PNG) and index.html in {}", out.display());
        Ok(())
    }
}

//! `sim-harness compare SCENARIO [--seeds N] [--transport mem|ipc|zenoh] [--out DIR]`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use bus_transport::backend::TransportKind;
use harness::scenario::Scenario;

use super::{MultiArgs, ScenarioArgs, stop_on_signals};

#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Number of seeds, starting at the scenario's.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    seeds: u32,
    /// Output folder for compare.json, the plots and index.html (multi-process runs
    /// keep each run's records in `seed-S-sync`, `seed-S-async` below it).
    #[arg(long, default_value = "out/compare")]
    out: PathBuf,
    #[command(flatten)]
    multi: MultiArgs,
}

impl CompareArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let file = self.scenario.file()?;
        Scenario::from_file(file.clone()).with_context(|| format!("scenario {:?}", self.scenario.scenario))?;
        let out = &self.out;
        let seeds: Vec<u64> = (0..u64::from(self.seeds)).map(|k| file.seed + k).collect();
        let (comparison, sync, asynchronous) = if self.multi.transport == TransportKind::Mem {
            harness::compare::compare(&file, &seeds)?
        } else {
            let stop = stop_on_signals()?;
            harness::compare::compare_with(&file, &seeds, |scenario, mode| {
                let opts = self.multi.options(mode)?.context("a multi-process transport")?;
                let dir = out.join(format!("seed-{}-{mode}", scenario.file.seed));
                let (summary, _, sim) = harness::process::run(scenario, &opts, &dir, &stop)?;
                if summary.partial {
                    bail!("the {mode} run stopped early; partial records in {}", dir.display());
                }
                Ok((summary, sim))
            })?
        };
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        harness::report::write_atomically(&out.join("compare.json"), &serde_json::to_vec_pretty(&comparison)?)?;
        let first = Scenario::from_file(file)?;
        // The first seed's runs as ROS 2 recordings, one per mode (a multi-process run
        // wrote its own with its records).
        let recordings: Vec<String> = ["sync", "async"]
            .iter()
            .map(|mode| format!("seed-{}-{mode}/{}", first.file.seed, harness::recording::FILE))
            .collect();
        if self.multi.transport == TransportKind::Mem {
            for ((summary, sim), path) in comparison.runs.iter().zip([&sync, &asynchronous]).zip(&recordings) {
                let dir = out.join(path).parent().map(std::path::Path::to_path_buf).context("recording folder")?;
                std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
                harness::recording::write_run_mcap(&dir, &first, summary, sim)?;
            }
        }
        let figures = harness::plot::write_compare_plot(out, &first, &sync, &asynchronous)?;
        let title = format!("{}: sync against async", comparison.scenario);
        let runs = [
            harness::page::player_run("sync", &first, &sync),
            harness::page::player_run("async", &first, &asynchronous),
        ];
        let files: Vec<&str> = std::iter::once("compare.json").chain(recordings.iter().map(String::as_str)).collect();
        harness::page::write_player_index(out, &title, &runs, &comparison.table(), &files, &figures)?;
        print!("{}", comparison.table());
        println!(
            "compare.json, run.mcap per mode, plots (compare, paths-sync, paths-async: SVG and PNG) and index.html (the \
             player, both modes on one clock) in {}",
            out.display()
        );
        Ok(())
    }
}

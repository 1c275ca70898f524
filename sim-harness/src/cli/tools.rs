//! `sim-harness scenarios | cells | estimate | estimator-study`: the small tools.

use std::io::Read;

use anyhow::Context;
use harness::scenario::{PRESETS, Scenario};

/// Lists the presets with their one-line descriptions.
pub fn scenarios() -> anyhow::Result<()> {
    for (name, text) in PRESETS {
        let s = Scenario::from_str(text).with_context(|| format!("preset {name}"))?;
        println!("{name:<20} {}", s.file.description);
    }
    Ok(())
}

/// Cells, masses and centroids: JSON on stdin, JSON on stdout.
pub fn cells() -> anyhow::Result<()> {
    println!("{}", harness::tools::cells_json(&stdin()?)?);
    Ok(())
}

/// A light estimate: JSON on stdin, JSON on stdout.
pub fn estimate() -> anyhow::Result<()> {
    println!("{}", harness::tools::estimate_json(&stdin()?)?);
    Ok(())
}

fn stdin() -> anyhow::Result<String> {
    let mut s = String::new();
    std::io::stdin().read_to_string(&mut s).context("reading stdin")?;
    Ok(s)
}

#[derive(Debug, clap::Args)]
pub struct StudyArgs {
    /// Random layouts to try.
    #[arg(long, default_value_t = 1000)]
    trials: u32,
    /// Sensors per layout (at least 3: three unknowns).
    #[arg(long, default_value_t = 9, value_parser = clap::value_parser!(u32).range(3..))]
    sensors: u32,
    /// RNG seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl StudyArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let study = harness::study::run(self.trials, self.sensors, self.seed);
        println!("{}", serde_json::to_string_pretty(&study)?);
        Ok(())
    }
}

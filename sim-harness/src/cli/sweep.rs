//! `sim-harness sweep SCENARIO --sensors 1..=25 --noise 0,0.01 --seeds 5`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use harness::scenario::Scenario;

use super::{ScenarioArgs, progress_bar};

#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Static sensor counts, `FIRST..=LAST`.
    #[arg(long, default_value = "1..=25", value_parser = parse_range)]
    sensors: std::ops::RangeInclusive<u32>,
    /// Reading noise levels (log-intensity standard deviation), comma separated.
    #[arg(long, value_delimiter = ',', default_value = "0,0.05")]
    noise: Vec<f64>,
    /// Placements (seeds) per point, starting at the scenario's seed.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    seeds: u32,
    /// Output folder for sweep.csv, sweep.json and sweep.svg.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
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

impl SweepArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let (sensors, noise, seeds, out) = (self.sensors, &self.noise, self.seeds, &self.out);
        let name = &self.scenario.scenario;
        if let Some(n) = noise.iter().find(|n| !(n.is_finite() && **n >= 0.0)) {
            bail!("--noise: every level must be finite and >= 0, got {n}");
        }
        let base = self.scenario.file()?;
        Scenario::from_file(base.clone()).with_context(|| format!("scenario {name:?}"))?;
        let total = (sensors.end() - sensors.start() + 1) as u64 * noise.len() as u64 * 2 * u64::from(seeds);
        let bar = progress_bar(total, "runs");
        let runs = harness::sweep::run(&base, sensors, noise, seeds, || bar.inc(1))?;
        bar.finish_and_clear();
        let lines = harness::sweep::lines(&runs);
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        harness::report::write_atomically(&out.join("sweep.csv"), harness::sweep::csv(&runs).as_bytes())?;
        harness::report::write_atomically(&out.join("sweep.json"), &serde_json::to_vec_pretty(&lines)?)?;
        let figures = harness::plot::write_sweep_plot(out, &lines)?;
        let mut table = format!("{name}: {} runs ({} seeds per point)\n", runs.len(), seeds);
        table += &format!(
            "| noise | onboard readings | least static sensors (from there on, {:.0} % of placements succeed) |\n",
            harness::sweep::ENOUGH_RATE * 100.0
        );
        table += "|---|---|---|\n";
        for l in &lines {
            let least = l.least_sensors.map_or("none in range".to_owned(), |n| n.to_string());
            table += &format!("| {} | {} | {least} |\n", l.noise_std, if l.onboard { "yes" } else { "no" });
        }
        let title = format!("{name}: how few static sensors");
        harness::report::write_index(out, &title, &table, &figures, &["sweep.csv", "sweep.json"])?;
        print!("{table}");
        println!("sweep.csv, sweep.json, sweep.svg|png and index.html in {}", out.display());
        Ok(())
    }
}

//! `sim-harness range-sweep SCENARIO [--ranges 0.1,0.2,...]`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use harness::scenario::Scenario;

use super::{ScenarioArgs, progress_bar};

#[derive(Debug, clap::Args)]
pub struct RangeSweepArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Communication ranges, metres, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "0.1,0.2,0.3,0.4,0.6,0.8,1.2")]
    ranges: Vec<f64>,
    /// Output folder for range-sweep.csv.
    #[arg(long, default_value = "out/range-sweep")]
    out: PathBuf,
}

impl RangeSweepArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let (ranges, out) = (&self.ranges, &self.out);
        if let Some(r) = ranges.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
            bail!("--ranges: every range must be positive and finite, got {r}");
        }
        let base = self.scenario.file()?;
        Scenario::from_file(base.clone()).with_context(|| format!("scenario {:?}", self.scenario.scenario))?;
        let bar = progress_bar(ranges.len() as u64 + 1, "runs");
        let runs = harness::sweep::range_sweep(&base, ranges, || bar.inc(1))?;
        bar.finish_and_clear();
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        harness::report::write_atomically(&out.join("range-sweep.csv"), harness::sweep::range_csv(&runs).as_bytes())?;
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
}

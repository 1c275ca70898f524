//! `sim-harness chaos SCENARIO --seeds N [--seed S] [--mode sync|async] [--out DIR]`:
//! deterministic fault simulation (see `harness::chaos`). Exits non-zero on any
//! violation, printing for every failing seed the command that replays it.

use std::path::PathBuf;

use anyhow::{Context, bail};
use harness::chaos::{ChaosRates, ChaosReport};
use robot::config::Mode;

use super::{ScenarioArgs, parse_from_str, progress_bar};

#[derive(Debug, clap::Args)]
pub struct ChaosArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Coordination mode.
    #[arg(long, default_value = "sync", value_parser = parse_from_str::<Mode>, value_name = "sync|async")]
    mode: Mode,
    /// Seeds to run, from `--seed` (default the scenario's seed) on.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: u64,
    /// Faults per seed, at most.
    #[arg(long)]
    max_faults: Option<u32>,
    /// Largest link loss probability.
    #[arg(long)]
    max_loss: Option<f64>,
    /// Output folder for chaos.json.
    #[arg(long, default_value = "out/chaos")]
    out: PathBuf,
}

impl ChaosArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let scenario = self.scenario.load()?;
        let mut rates = ChaosRates::default();
        if let Some(f) = self.max_faults {
            rates.max_faults = f;
        }
        if let Some(l) = self.max_loss {
            if !(0.0..1.0).contains(&l) {
                bail!("--max-loss must be in [0, 1), got {l}");
            }
            rates.max_loss = l;
        }
        let first = scenario.file.seed;
        // The harness times the chaos on the wall clock; each run is virtual time.
        #[allow(clippy::disallowed_methods)]
        let started = std::time::Instant::now();
        let bar = progress_bar(self.seeds, "seeds");
        let runs = harness::chaos::run(&scenario, self.mode, &rates, first, self.seeds, || bar.inc(1))?;
        bar.finish_and_clear();
        let wall_s = started.elapsed().as_secs_f64();
        let failing: Vec<u64> = runs.iter().filter(|r| !r.violations.is_empty()).map(|r| r.seed).collect();
        let report = ChaosReport {
            scenario: scenario.file.name.clone(),
            mode: self.mode,
            rates,
            seeds: self.seeds,
            failing: failing.clone(),
            wall_s,
            seeds_per_s: self.seeds as f64 / wall_s.max(1e-9),
            runs,
        };
        std::fs::create_dir_all(&self.out).with_context(|| format!("creating {}", self.out.display()))?;
        harness::report::write_atomically(&self.out.join("chaos.json"), &serde_json::to_vec_pretty(&report)?)?;
        let reconverged: Vec<f64> = report.runs.iter().filter_map(|r| r.reconverged_after_s).collect();
        let settling = if scenario.file.light.motion == harness::light::LightMotion::Static {
            let worst = reconverged.iter().copied().fold(0.0, f64::max);
            format!("re-converged after the last fault within {worst:.2} s (worst)")
        } else {
            "re-convergence not checked (the light moves)".to_owned()
        };
        println!(
            "{}: {} seeds in {:.1} s ({:.1} seeds/s), {} failing; {settling}",
            report.scenario,
            report.seeds,
            wall_s,
            report.seeds_per_s,
            failing.len(),
        );
        for run in report.runs.iter().filter(|r| !r.violations.is_empty()) {
            let v = &run.violations[0];
            println!(
                "seed {} failed: {} at {:.2} s{}: {}",
                run.seed,
                v.kind,
                v.t_s,
                v.robot.map_or(String::new(), |r| format!(" (robot {r})")),
                v.detail
            );
            let sets: String = self.scenario.set.iter().map(|s| format!(" --set '{s}'")).collect();
            println!(
                "  replay: sim-harness chaos {} --mode {} --seeds 1 --seed {}{sets}",
                self.scenario.scenario, self.mode, run.seed
            );
        }
        println!("chaos.json in {}", self.out.display());
        if !failing.is_empty() {
            bail!("{} of {} seeds broke an invariant", failing.len(), report.seeds);
        }
        Ok(())
    }
}

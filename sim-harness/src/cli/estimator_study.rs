//! `sim-harness estimator-study`: how often the zooming grid lands in a local minimum,
//! against the global search.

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

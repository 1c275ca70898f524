//! `sim-harness observe SCENARIO --transport zenoh --connect ... [--publish-light]`.

use std::path::PathBuf;

use anyhow::bail;
use robot::config::Mode;

use super::transport_args::TransportArgs;
use super::{ScenarioArgs, parse_from_str, stop_on_signals};

#[derive(Debug, clap::Args)]
pub struct ObserveArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// The swarm's coordination mode.
    #[arg(long, default_value = "sync", value_parser = parse_from_str::<Mode>, value_name = "sync|async")]
    mode: Mode,
    /// Longest observation, seconds (it also ends when every robot heard has left).
    #[arg(long, default_value_t = 60.0)]
    duration_s: f64,
    /// Also play the scenario's light, for `sensor-node --source simulated`.
    #[arg(long)]
    publish_light: bool,
    /// Output folder.
    #[arg(long, default_value = "out/observe")]
    out: PathBuf,
    #[command(flatten)]
    transport: TransportArgs,
}

impl ObserveArgs {
    pub fn run(self) -> anyhow::Result<()> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            bail!("--duration-s must be positive, got {}", self.duration_s);
        }
        let scenario = self.scenario.load()?;
        iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
        let opts = harness::observe::ObserveOptions {
            mode: self.mode,
            swarm: self.transport.swarm_name()?,
            backend: self.transport.backend("observer")?,
            duration_s: self.duration_s,
            publish_light: self.publish_light,
        };
        let stop = stop_on_signals()?;
        let (summary, facts, _) = harness::observe::observe(&scenario, &opts, &self.out, &stop)?;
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
        println!("records, plots, observe.json and index.html in {}", self.out.display());
        Ok(())
    }
}

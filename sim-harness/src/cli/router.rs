//! `sim-harness router [--listen ENDPOINT]... [--zenoh-config FILE]`: the one zenoh
//! router of a swarm spread over hosts.

use std::path::PathBuf;

use anyhow::Context;
use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport};

use super::stop_on_signals;

#[derive(Debug, clap::Args)]
pub struct RouterArgs {
    /// Endpoints to listen on (repeatable), e.g. tcp/0.0.0.0:7447 or tls/0.0.0.0:7448.
    #[arg(long, default_value = "tcp/0.0.0.0:7447")]
    listen: Vec<String>,
    /// A zenoh json5 config file (TLS, access control); `--listen` overrides its
    /// endpoints.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
}

impl RouterArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let config = ZenohConfig {
            mode: ZenohMode::Router,
            listen: self.listen.clone(),
            config_file: self.zenoh_config,
            ..ZenohConfig::default()
        };
        let mut router = ZenohTransport::new(&config).context("starting the zenoh router")?;
        println!("zenoh router {} listening on {}", router.session().zid(), self.listen.join(", "));
        let stop = stop_on_signals()?;
        router.serve_until(&stop)?;
        println!("zenoh router stopped");
        Ok(())
    }
}

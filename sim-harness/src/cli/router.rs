//! `sim-harness router [--listen ENDPOINT]... [--zenoh-config FILE] [--swarm NAME --sensors N
//! --retarget-period-s S] [--accept-pending N]`: the one zenoh router of a swarm spread over
//! hosts, rate-limiting its sensors' readings to each client when told how many there are.

use std::path::PathBuf;

use anyhow::Context;
use bus_schema::topic::SwarmName;
use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport, readings_rate_limits};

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
    /// The swarm whose readings `--sensors` rate-limits.
    #[arg(long, default_value = bus_schema::topic::DEFAULT_SWARM)]
    swarm: String,
    /// Rate-limit the readings of sensors 0..N to each client: two per sensor and
    /// `--retarget-period-s` (zenoh egress downsampling). 0: every reading goes out. Only
    /// behind an access-control list that keeps each sensor's key to its certificate
    /// (`--zenoh-config`): the budget goes to whoever publishes on the key first, so on
    /// an open bus a stranger flooding a sensor's key crowds the sensor out.
    #[arg(long, default_value_t = 0)]
    sensors: u32,
    /// The robots' round period, seconds, for `--sensors`.
    #[arg(long, default_value_t = 0.2)]
    retarget_period_s: f64,
    /// Sessions let open at once (zenoh's `transport/unicast/accept_pending`, its own
    /// default 100): robots started together connect together, and those beyond it are
    /// refused.
    #[arg(long, default_value_t = 1000)]
    accept_pending: usize,
}

impl RouterArgs {
    pub fn run(self) -> anyhow::Result<()> {
        if !(self.retarget_period_s.is_finite() && self.retarget_period_s > 0.0) {
            anyhow::bail!("--retarget-period-s must be a positive number of seconds, not {}", self.retarget_period_s);
        }
        let swarm = SwarmName::new(&self.swarm).context("--swarm")?;
        if self.sensors > 0 && self.zenoh_config.is_none() {
            tracing::warn!(
                "--sensors without --zenoh-config: on a bus without an access-control list a stranger flooding a \
                 sensor's key takes the rate limit's budget from the sensor"
            );
        }
        let config = ZenohConfig {
            mode: ZenohMode::Router,
            listen: self.listen.clone(),
            config_file: self.zenoh_config,
            rate_limits: readings_rate_limits(&swarm, self.sensors, self.retarget_period_s),
            accept_pending: Some(self.accept_pending),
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

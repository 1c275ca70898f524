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
    /// Also mirror the swarm as ROS 2 topics (rmw_zenoh's layout) through this Zenoh
    /// router, e.g. a ROS 2 host's rmw_zenohd at tcp/127.0.0.1:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    ros2_connect: Vec<String>,
    /// With --ros2-connect: ROS_DOMAIN_ID.
    #[arg(long, default_value_t = 0)]
    ros2_domain_id: u32,
    /// With --ros2-connect: the namespace of the mirrored topics.
    #[arg(long, default_value = "/swarm")]
    ros2_namespace: String,
    /// With --ros2-connect: the peers' distribution (type hashes since Jazzy).
    #[arg(long, default_value = "jazzy", value_parser = parse_from_str::<ros2_wire::rmw_zenoh::RosDistro>, value_name = "jazzy|humble")]
    ros2_distro: ros2_wire::rmw_zenoh::RosDistro,
    #[command(flatten)]
    transport: TransportArgs,
}

impl ObserveArgs {
    pub fn run(self) -> anyhow::Result<()> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            bail!("--duration-s must be positive, got {}", self.duration_s);
        }
        let scenario = self.scenario.load()?;
        bus_transport::ipc::quiet_logs();
        let opts = harness::observe::ObserveOptions {
            mode: self.mode,
            swarm: self.transport.swarm_name()?,
            backend: self.transport.backend("observer")?,
            duration_s: self.duration_s,
            publish_light: self.publish_light,
            ros2: (!self.ros2_connect.is_empty()).then(|| bus_transport::ros2::RosNodeConfig {
                connect: self.ros2_connect.clone(),
                domain_id: self.ros2_domain_id,
                namespace: self.ros2_namespace.clone(),
                name: "cvt_observer".to_owned(),
                distro: self.ros2_distro,
            }),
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

//! `agent`: one CVT phototaxis robot process.
//!
//! ```text
//! agent --id 0 --start 0.25,0.25 --mode sync --swarm lab --transport ipc
//! agent --config robot0.toml --transport zenoh --zenoh-mode client --connect tcp/10.0.0.1:7447
//! ```
//!
//! Parses the flags (and `--config FILE`, flags override it), validates them once
//! (exit code 2 and a message naming the field on bad configuration), opens the
//! transport, runs [`runtime::run`] until the round limit, the duration or
//! SIGINT/SIGTERM, and prints one JSON line to stdout with the final state:
//! `{"id":0,"stop":"max-rounds","rounds":50,"final_position":[x,y],"rejections":{...},...}`.
//! Logs go to stderr through tracing (`RUST_LOG`, default `info`).

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

mod cli;
mod ros2;
mod runtime;

use anyhow::{Context, Result};
use bus_schema::topic::{SwarmName, Topic};
use bus_transport::backend::{BackendConfig, open_transport};
use cli::{Cli, CommandLine};

/// Exit code for a configuration the agent refuses.
const EXIT_BAD_CONFIG: u8 = 2;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| format!("info,{}", bus_transport::QUIET_LOG_DIRECTIVES).into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only on a terminal: logs redirected to files stay plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    // iceoryx2 logs through its own logger; keep it to errors unless IOX2_LOG_LEVEL says
    // otherwise (silences "No config file was loaded" on every start).
    bus_transport::ipc::quiet_logs();

    let line = CommandLine::parse_from(std::env::args_os()).unwrap_or_else(|e| e.exit());
    if let Err(e) = line.cli.child.apply() {
        eprintln!("agent: {e}");
        return ExitCode::FAILURE;
    }
    let params = match line.raw_config().and_then(|raw| Ok(raw.validate()?)) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("agent: bad configuration: {e:#}");
            return ExitCode::from(EXIT_BAD_CONFIG);
        }
    };
    match run(&line.cli, params) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: &Cli, params: robot::config::AgentParams) -> Result<()> {
    let shutdown = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // The first signal asks the loop to stop (it publishes a Leave and exits 0); a
        // second one while it is still stopping exits at once with status 1.
        signal_hook::flag::register_conditional_shutdown(signal, 1, Arc::clone(&shutdown))
            .context("installing the signal handler")?;
        signal_hook::flag::register(signal, Arc::clone(&shutdown)).context("installing the signal handler")?;
    }
    let mut args = cli.transport.clone();
    args.swarm.clone_from(&params.swarm);
    args.swarm_size = params.swarm_size;
    let node = format!("robot-{}", params.core.id);
    let mut backend = args.backend(&node).context("transport")?;
    if let BackendConfig::Zenoh(z) = &mut backend {
        let swarm = SwarmName::new(&params.swarm)?;
        z.liveliness_token = Some(Topic::alive(&swarm, &node)?);
        // A robot hears every sensor: one subscription for the router.
        z.aggregated_subscriptions.push(Topic::every_sensor(&swarm));
    }
    // With a communication range the robot hears only its neighbours: woken by them only.
    if let BackendConfig::Ipc(c) = &mut backend {
        c.wake_per_topic = params.core.range_m.is_some();
    }
    let transport = open_transport(&backend).context("opening the transport")?;
    let ros = match &params.ros2 {
        Some(ros2) => {
            let body = match &params.body {
                robot::config::BodyParams::Ros2(b) => Some(b),
                robot::config::BodyParams::Simulated => None,
            };
            Some(ros2::RosSide::open(params.core.id, ros2, body).context("opening the ROS 2 node")?)
        }
        None => None,
    };
    let report = runtime::run(params, transport, ros, &shutdown)?;
    let line = serde_json::to_string(&report).context("encoding the report")?;
    println!("{line}");
    Ok(())
}

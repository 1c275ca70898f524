//! `sim-harness`: run scenarios in-process or as one process per robot and sensor,
//! compare modes, sweep parameters, observe a swarm running elsewhere, and the `cells` /
//! `estimate` JSON tools. One file per command in `cli/`; the work is done by the
//! `harness` library.

mod cli;

use clap::Parser;

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| format!("warn,{}", bus_transport::QUIET_LOG_DIRECTIVES).into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only on a terminal: logs redirected to files stay plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    cli::Cli::parse().command.run()
}

//! The bus flags every binary shares (`agent`, `sensor-node`, `sim-harness`, `bus-probe`),
//! flattened into each binary's clap parser. This file is not part of the `bus-transport`
//! library (no library depends on clap): each binary includes it with
//! `#[path = ".../bus-schema/transport/cli/transport_args.rs"] mod transport_args;`.
// Not every binary uses every helper.
#![allow(dead_code)]

use std::path::PathBuf;

use bus_schema::topic::{SwarmName, SwarmNameParseError};
use bus_transport::backend::{BackendConfig, TransportKind};
use bus_transport::ipc::{IpcPrefixError, IpcRootError};
use bus_transport::memory::MemoryHub;
use bus_transport::zenoh::ZenohMode;

/// Why command-line transport arguments were refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TransportArgsParseError {
    /// Bad `--swarm`.
    #[error("--swarm: {0}")]
    Swarm(#[from] SwarmNameParseError),
    /// Bad `--ipc-prefix`.
    #[error("--ipc-prefix: {0}")]
    IpcPrefix(#[from] IpcPrefixError),
    /// Bad `--ipc-root`.
    #[error("--ipc-root: {0}")]
    IpcRoot(#[from] IpcRootError),
}

/// Parses a flag's value with the type's `FromStr`, its error as the message.
pub fn parse_from_str<T: std::str::FromStr>(text: &str) -> Result<T, String>
where
    T::Err: std::fmt::Display,
{
    text.parse().map_err(|e: T::Err| e.to_string())
}

/// The flags of a process another one starts and supervises (`agent`, `sensor-node`; the
/// harness passes them).
#[derive(Debug, Clone, clap::Args)]
pub struct ChildArgs {
    /// Exit (SIGKILL) when the process PID, which started this one, exits; refuse to
    /// start if it already has.
    #[arg(long, value_name = "PID")]
    pub exit_with_parent: Option<u32>,
}

impl ChildArgs {
    /// Applies `--exit-with-parent`; call first thing.
    ///
    /// # Errors
    /// The parent is gone, or the kernel refused.
    pub fn apply(&self) -> Result<(), bus_transport::parent::ParentError> {
        self.exit_with_parent.map_or(Ok(()), bus_transport::parent::exit_with_parent)
    }
}

/// Transport arguments shared by every binary (flatten with `#[command(flatten)]`).
#[derive(Debug, Clone, clap::Args)]
pub struct TransportArgs {
    /// Backend: ipc (iceoryx2, one host) or zenoh (hosts).
    #[arg(long, default_value = "ipc", value_parser = parse_from_str::<TransportKind>, value_name = "ipc|zenoh")]
    pub transport: TransportKind,
    /// Swarm name; topics live under `cvt/<swarm>/`.
    #[arg(long, default_value = bus_schema::topic::DEFAULT_SWARM)]
    pub swarm: String,
    /// Processes on the bus (iceoryx2 QoS; identical in every process of a swarm).
    #[arg(long, default_value_t = bus_schema::topic::DEFAULT_SWARM_SIZE)]
    pub swarm_size: usize,
    /// iceoryx2 file prefix isolating this run (default iceoryx2's `iox2_`).
    #[arg(long)]
    pub ipc_prefix: Option<String>,
    /// iceoryx2's directory for its files (default iceoryx2's config: `/tmp/iceoryx2`),
    /// e.g. /dev/shm/iceoryx2 when /tmp is on a disk; the same in every process of a swarm.
    #[arg(long, value_name = "DIR")]
    pub ipc_root: Option<PathBuf>,
    /// iceoryx2: a receive with nothing to take sleeps at once, without first giving up
    /// the CPU once to the processes runnable on it (the default yield saves wake-ups on a
    /// host with more agents than cores).
    #[arg(long)]
    pub ipc_no_yield: bool,
    /// zenoh mode.
    #[arg(long, default_value = "peer", value_parser = parse_from_str::<ZenohMode>, value_name = "peer|client|router")]
    pub zenoh_mode: ZenohMode,
    /// zenoh endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    pub listen: Vec<String>,
    /// zenoh endpoint to connect to (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// zenoh json5 config file (the flags above override it).
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Enable zenoh multicast scouting (off by default).
    #[arg(long)]
    pub zenoh_multicast: bool,
    /// zenoh link lease, seconds: the other end of a link silent this long is cut off
    /// (zenoh's default 10 s; longer on a host crowded with processes).
    #[arg(long, value_name = "S")]
    pub zenoh_lease_s: Option<f64>,
}

impl TransportArgs {
    /// The validated swarm name.
    ///
    /// # Errors
    /// [`TransportArgsParseError::Swarm`].
    pub fn swarm_name(&self) -> Result<SwarmName, TransportArgsParseError> {
        Ok(SwarmName::new(&self.swarm)?)
    }

    /// The backend these arguments describe; `node_name` names the iceoryx2 node.
    ///
    /// # Errors
    /// [`TransportArgsParseError`] for a bad prefix or directory.
    pub fn backend(&self, node_name: &str) -> Result<BackendConfig, TransportArgsParseError> {
        match self.transport {
            TransportKind::Mem => Ok(BackendConfig::Mem(MemoryHub::new())),
            TransportKind::Ipc => {
                let mut c = bus_transport::ipc::IpcConfig::new(self.swarm_size);
                if let Some(p) = &self.ipc_prefix {
                    bus_transport::ipc::validate_prefix(p)?;
                }
                c.prefix = self.ipc_prefix.clone();
                if let Some(r) = &self.ipc_root {
                    bus_transport::ipc::validate_root(r)?;
                }
                c.root = self.ipc_root.clone();
                c.yield_before_blocking = !self.ipc_no_yield;
                node_name.clone_into(&mut c.node_name);
                Ok(BackendConfig::Ipc(c))
            }
            TransportKind::Zenoh => {
                use bus_transport::zenoh::{Scouting, ZenohConfig};
                Ok(BackendConfig::Zenoh(ZenohConfig {
                    mode: self.zenoh_mode,
                    listen: self.listen.clone(),
                    connect: self.connect.clone(),
                    config_file: self.zenoh_config.clone(),
                    scouting: if self.zenoh_multicast { Scouting::Multicast } else { Scouting::Off },
                    lease_s: self.zenoh_lease_s,
                    ..ZenohConfig::default()
                }))
            }
        }
    }
}

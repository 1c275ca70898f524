//! Choosing and opening a backend at run time, and the command-line arguments for it
//! ([`TransportArgs`], flatten it into a binary's clap parser).

use std::path::PathBuf;

use crate::memory::MemoryHub;
use crate::topic::{SwarmName, SwarmNameParseError};
use crate::transport::{Transport, TransportError};

/// Which backend carries the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TransportKind {
    /// In-process hub (only meaningful inside one process).
    Mem,
    /// iceoryx2 shared memory, one host (feature `ipc`).
    Ipc,
    /// zenoh over TCP, across hosts (feature `zenoh`).
    Zenoh,
}

/// zenoh session mode on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ZenohModeArg {
    /// Peer.
    Peer,
    /// Client of a router.
    Client,
    /// Router.
    Router,
}

/// A backend with its settings, ready to open.
#[derive(Clone)]
pub enum BackendConfig {
    /// A new endpoint of this hub.
    Mem(MemoryHub),
    /// iceoryx2.
    #[cfg(feature = "ipc")]
    Ipc(crate::ipc::IpcConfig),
    /// zenoh.
    #[cfg(feature = "zenoh")]
    Zenoh(crate::zenoh_transport::ZenohConfig),
}

/// Opens an endpoint of `config`.
///
/// # Errors
/// [`TransportError::Start`] if the backend cannot start.
pub fn open_transport(config: &BackendConfig) -> Result<Box<dyn Transport>, TransportError> {
    Ok(match config {
        BackendConfig::Mem(hub) => Box::new(hub.connect()),
        #[cfg(feature = "ipc")]
        BackendConfig::Ipc(c) => Box::new(crate::ipc::IpcTransport::new(c.clone())?),
        #[cfg(feature = "zenoh")]
        BackendConfig::Zenoh(c) => Box::new(crate::zenoh_transport::ZenohTransport::new(c)?),
    })
}

/// Why command-line transport arguments were refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TransportArgsParseError {
    /// Bad `--swarm`.
    #[error("--swarm: {0}")]
    Swarm(#[from] SwarmNameParseError),
    /// The backend was not compiled in.
    #[error("transport {0:?} is not compiled in (enable the cargo feature)")]
    NotCompiledIn(TransportKind),
}

/// Transport arguments shared by every binary (flatten with `#[command(flatten)]`).
#[derive(Debug, Clone, clap::Args)]
pub struct TransportArgs {
    /// Backend: ipc (one host) or zenoh (hosts).
    #[arg(long, value_enum, default_value = "ipc")]
    pub transport: TransportKind,
    /// Swarm name; topics live under `cvt/<swarm>/`.
    #[arg(long, default_value = "cvt")]
    pub swarm: String,
    /// Processes on the bus (iceoryx2 QoS; identical in every process of a swarm).
    #[arg(long, default_value_t = 64)]
    pub swarm_size: usize,
    /// iceoryx2 file prefix isolating this run (default iceoryx2's `iox2_`).
    #[arg(long)]
    pub ipc_prefix: Option<String>,
    /// zenoh mode.
    #[arg(long, value_enum, default_value = "peer")]
    pub zenoh_mode: ZenohModeArg,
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
    /// [`TransportArgsParseError::NotCompiledIn`] for a backend without its feature.
    pub fn backend(&self, node_name: &str) -> Result<BackendConfig, TransportArgsParseError> {
        match self.transport {
            TransportKind::Mem => Ok(BackendConfig::Mem(MemoryHub::new())),
            #[cfg(feature = "ipc")]
            TransportKind::Ipc => {
                let mut c = crate::ipc::IpcConfig::new(self.swarm_size);
                c.prefix = self.ipc_prefix.clone();
                node_name.clone_into(&mut c.node_name);
                Ok(BackendConfig::Ipc(c))
            }
            #[cfg(feature = "zenoh")]
            TransportKind::Zenoh => {
                use crate::zenoh_transport::{Scouting, ZenohConfig, ZenohMode};
                Ok(BackendConfig::Zenoh(ZenohConfig {
                    mode: match self.zenoh_mode {
                        ZenohModeArg::Peer => ZenohMode::Peer,
                        ZenohModeArg::Client => ZenohMode::Client,
                        ZenohModeArg::Router => ZenohMode::Router,
                    },
                    listen: self.listen.clone(),
                    connect: self.connect.clone(),
                    config_file: self.zenoh_config.clone(),
                    scouting: if self.zenoh_multicast { Scouting::Multicast } else { Scouting::Off },
                    ..ZenohConfig::default()
                }))
            }
            #[allow(unreachable_patterns)]
            other => {
                let _ = node_name;
                Err(TransportArgsParseError::NotCompiledIn(other))
            }
        }
    }
}

/// A TCP port on 127.0.0.1 that was free a moment ago (bound, read, released), for tests
/// and launchers that hand a router's port to its clients.
///
/// # Errors
/// The OS error if no port can be bound.
pub fn free_loopback_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

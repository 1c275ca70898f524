//! Choosing and opening a backend at run time. The binaries' shared command-line flags
//! for it live in `transport/cli/transport_args.rs`, which each binary includes (no
//! library depends on clap).

use crate::memory::MemoryHub;
use crate::transport::{Transport, TransportError};

/// Which backend carries the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TransportKind {
    /// In-process hub: the endpoints of one process (tests, the simulator).
    Mem,
    /// iceoryx2 shared memory, one host (feature `ipc`).
    Ipc,
    /// zenoh over TCP or TLS, across hosts (feature `zenoh`).
    Zenoh,
}

impl TransportKind {
    /// The name used in configuration files and on command lines.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            TransportKind::Mem => "mem",
            TransportKind::Ipc => "ipc",
            TransportKind::Zenoh => "zenoh",
        }
    }
}

impl std::fmt::Display for TransportKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A transport name that is not `mem`, `ipc` or `zenoh`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown transport {0:?}: expected mem, ipc or zenoh")]
pub struct TransportKindParseError(String);

impl std::str::FromStr for TransportKind {
    type Err = TransportKindParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "mem" => Ok(TransportKind::Mem),
            "ipc" => Ok(TransportKind::Ipc),
            "zenoh" => Ok(TransportKind::Zenoh),
            other => Err(TransportKindParseError(other.to_owned())),
        }
    }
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
    Zenoh(crate::zenoh::ZenohConfig),
}

impl BackendConfig {
    /// Which backend this is.
    #[must_use]
    pub fn kind(&self) -> TransportKind {
        match self {
            BackendConfig::Mem(_) => TransportKind::Mem,
            #[cfg(feature = "ipc")]
            BackendConfig::Ipc(_) => TransportKind::Ipc,
            #[cfg(feature = "zenoh")]
            BackendConfig::Zenoh(_) => TransportKind::Zenoh,
        }
    }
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
        BackendConfig::Zenoh(c) => Box::new(crate::zenoh::ZenohTransport::new(c)?),
    })
}

/// A TCP port on 127.0.0.1 that was free a moment ago (bound, read, released), for tests
/// and launchers that hand a router's port to its clients.
///
/// # Errors
/// The OS error if no port can be bound.
pub fn free_loopback_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

//! The bus of the CVT swarm: moves the frames of `bus-schema` between processes.
//!
//! One [`transport::Transport`] trait (exact topic names, no wildcards: iceoryx2 opens
//! services by exact name) with an in-memory backend (always), an iceoryx2 backend
//! (feature `ipc`, one host, shared memory) and a zenoh backend (feature `zenoh`, TCP or
//! TLS, across hosts). [`transport::Bus`] is the typed layer over the one codec that a
//! process loop uses.
//!
//! # Layout
//! - [`transport`]: the `Transport` trait, its errors and stats, and the typed `Bus`.
//! - [`memory`]: the in-process hub backend.
//! - [`ipc`]: the iceoryx2 backend (feature `ipc`).
//! - [`zenoh`]: the zenoh backend (feature `zenoh`).
//! - [`backend`]: pick and open a backend at run time.
//! - [`acl`]: who may say what over Zenoh, the router's per-member access-control list.
//! - [`ros2`]: ROS 2 topics over Zenoh as rmw_zenoh speaks them: nodes, publishers,
//!   subscriptions (feature `zenoh`).
//! - [`tls`]: run-time certificates and configs for mutual TLS with the ACL (feature `zenoh`).
//! - [`clock`]: the monotonic and wall clocks of the processes (`timestamp_ns`).
//! - [`parent`]: a child process that dies with the process that started it.
//! - `inbox` (private): the bounded blocking frame queue the backends share.

pub mod acl;
pub mod backend;
pub mod clock;
mod inbox;
#[cfg(feature = "ipc")]
pub mod ipc;
pub mod memory;
pub mod parent;
#[cfg(feature = "zenoh")]
pub mod ros2;
#[cfg(feature = "zenoh")]
pub mod tls;
pub mod transport;
#[cfg(feature = "zenoh")]
pub mod zenoh;

/// Log directives every binary adds to its default filter (when `RUST_LOG` is unset).
///
/// A zenoh router warns once per latest-value query that a queryable answered too late
/// ("Didn't receive final reply for query"). Every `subscribe` asks every publisher of
/// its topic for its last frame, so at a few hundred agents on a loaded host that is
/// tens of thousands of warnings about a query whose answer the live frames replace
/// anyway; they are shown at `RUST_LOG=zenoh=debug`.
pub const QUIET_LOG_DIRECTIVES: &str = "zenoh::net::routing::dispatcher::queries=error";

pub use transport::{Bus, BusStats, Received, ReceivedFrame, Transport, TransportError, TransportStats};

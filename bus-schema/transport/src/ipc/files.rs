//! The iceoryx2 backend's files: the prefix that isolates a run's files, the directory
//! that holds them, the config that carries both, and removing what dead nodes and
//! finished prefixes leave behind in `/dev/shm` and iceoryx2's directories.

use std::path::{Path, PathBuf};

use iceoryx2::prelude::*;

use super::start_err;
use crate::transport::TransportError;

/// Longest iceoryx2 file prefix, bytes.
pub const MAX_PREFIX_LEN: usize = 40;

/// Why an iceoryx2 file prefix was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IpcPrefixError {
    /// Empty or longer than [`MAX_PREFIX_LEN`] bytes.
    #[error("{len} bytes; a prefix is 1 to {MAX_PREFIX_LEN} bytes long")]
    Length {
        /// Its length.
        len: usize,
    },
    /// A character outside `[A-Za-z0-9_.-]`.
    #[error("holds {found:?}; only A-Z, a-z, 0-9, '_', '.' and '-' are allowed")]
    BadCharacter {
        /// The first such character.
        found: char,
    },
}

/// Checks an iceoryx2 file prefix: 1 to [`MAX_PREFIX_LEN`] bytes of `[A-Za-z0-9_.-]`.
///
/// # Errors
/// [`IpcPrefixError`] saying what is wrong with it.
pub fn validate_prefix(prefix: &str) -> Result<(), IpcPrefixError> {
    if prefix.is_empty() || prefix.len() > MAX_PREFIX_LEN {
        return Err(IpcPrefixError::Length { len: prefix.len() });
    }
    if let Some(found) = prefix.chars().find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'))) {
        return Err(IpcPrefixError::BadCharacter { found });
    }
    Ok(())
}

/// iceoryx2's directory on the host's tmpfs, for a process whose iceoryx2 directory
/// (`/tmp/iceoryx2` unless iceoryx2's config file says otherwise) is on a disk: iceoryx2
/// keeps a file there for every port, service tag and event socket, and on a disk file
/// system creating them slows a crowded host's start (docs/performance.md has how much).
pub const TMPFS_ROOT: &str = "/dev/shm/iceoryx2/";

/// Longest iceoryx2 directory, bytes (iceoryx2 builds file paths of at most 255 under it).
pub const MAX_ROOT_LEN: usize = 128;

/// Why an iceoryx2 directory was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IpcRootError {
    /// Not an absolute UTF-8 path iceoryx2 takes (no control characters, none of
    /// `< > " | ? *`), or longer than [`MAX_ROOT_LEN`] bytes.
    #[error(
        "{0:?}: iceoryx2's directory is an absolute UTF-8 path of at most {MAX_ROOT_LEN} bytes, without control characters or any of < > \" | ? *"
    )]
    Invalid(PathBuf),
}

/// Checks an iceoryx2 directory: an absolute UTF-8 path of at most [`MAX_ROOT_LEN`]
/// bytes that iceoryx2's own path type takes.
///
/// # Errors
/// [`IpcRootError::Invalid`].
pub fn validate_root(root: &Path) -> Result<(), IpcRootError> {
    match root.to_str() {
        Some(s)
            if root.is_absolute() && s.len() <= MAX_ROOT_LEN && iceoryx2::prelude::Path::new(s.as_bytes()).is_ok() =>
        {
            Ok(())
        }
        _ => Err(IpcRootError::Invalid(root.to_owned())),
    }
}

/// `cfg` with its files under `root` (iceoryx2's `global.root-path`).
fn with_root(mut cfg: iceoryx2::config::Config, root: &Path) -> Result<iceoryx2::config::Config, TransportError> {
    validate_root(root).map_err(start_err)?;
    let mut dir = root.to_string_lossy().into_owned();
    if !dir.ends_with('/') {
        dir.push('/');
    }
    cfg.global.set_root_path(&iceoryx2::prelude::Path::new(dir.as_bytes()).map_err(start_err)?);
    Ok(cfg)
}

/// The iceoryx2 config for `prefix` and `root`: the global config (iceoryx2's config file
/// or its defaults), prefix and directory replaced where given, without iceoryx2's
/// implicit dead-node cleanups, and with [`EXPIRED_CONNECTIONS`] in place of the config's
/// expired-connection buffer (see the body).
///
/// # Errors
/// [`TransportError::Start`] if the prefix is not a valid file name or the directory not
/// a valid one ([`validate_root`]).
pub fn iceoryx2_config(prefix: Option<&str>, root: Option<&Path>) -> Result<iceoryx2::config::Config, TransportError> {
    let mut cfg = iceoryx2::config::Config::global_config().clone();
    if let Some(p) = prefix {
        cfg.global.prefix = FileName::new(p.as_bytes()).map_err(start_err)?;
    }
    if let Some(r) = root {
        cfg = with_root(cfg, r)?;
    }
    // iceoryx2 lists every node of the host (reading each one's TOML details) when a
    // service is opened and when a node or port goes away, to clean up after dead ones:
    // O(N) per subscription, O(N^2) to start a swarm (an agent opens a service per robot
    // it hears), and a 200-agent harness spent 12 minutes tearing down its transport.
    // This backend removes dead nodes when they are in its way (`remove_dead_nodes` when
    // a service or port cannot be opened), and the harness removes a run's leftovers by
    // its prefix.
    cfg.global.service.cleanup_dead_nodes_on_open = false;
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    // A subscriber keeps the connections of publishers that went away with frames it has
    // not read, up to this many; iceoryx2 allocates and clears room for them in every
    // subscriber, and its default of 128 made each subscription cost about half a
    // megabyte of private memory (docs/performance.md, iceoryx2 footprint).
    cfg.defaults.publish_subscribe.subscriber_expired_connection_buffer = EXPIRED_CONNECTIONS;
    Ok(cfg)
}

/// Connections of departed publishers a subscriber keeps until it has read their frames
/// (iceoryx2's `subscriber-expired-connection-buffer`). This backend takes every sample
/// of a topic off shared memory and drops it when it drains the topic, so a departed
/// publisher's connection holds unread frames only until the topic is next drained (its
/// wake-up, or the polled topics' look): one for a robot's or a sensor's topic (one
/// publisher, restarted), a few for a tile's (robots leaving it between two drains).
/// Past it iceoryx2 first removes a kept connection without unread frames, then drops
/// the new one's frames (a beacon of a robot that left the tile, superseded by its
/// next). Such a drop is not counted: iceoryx2 only logs it, and its logs are quietened
/// to errors ([`super::quiet_logs`]); the sequence gaps count frames per publisher.
pub const EXPIRED_CONNECTIONS: usize = 4;

/// Removes the resources of every dead node under `cfg`; returns how many it removed.
///
/// # Errors
/// [`TransportError::Start`] if the node list cannot be read.
pub fn remove_dead_nodes(cfg: &iceoryx2::config::Config) -> Result<usize, TransportError> {
    let mut removed = 0;
    Node::<ipc::Service>::list(cfg, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => removed += 1,
                Err(e) => tracing::warn!(error = ?e, "could not remove a dead iceoryx2 node"),
            }
        }
        CallbackProgression::Continue
    })
    .map_err(start_err)?;
    Ok(removed)
}

/// The directories iceoryx2 keeps files in for the processes of this host that use
/// iceoryx2's own directory, [`TMPFS_ROOT`] or `root`: each one, its `services/` and its
/// `nodes/`.
fn known_dirs(root: Option<&Path>) -> Vec<[PathBuf; 3]> {
    let global = iceoryx2::config::Config::global_config().clone();
    let dirs = |g: &iceoryx2::config::Global| {
        [g.root_path(), &g.service_dir(), &g.node_dir()].map(|p| PathBuf::from(p.to_string()))
    };
    let mut known = vec![dirs(&global.global)];
    for r in std::iter::once(Path::new(TMPFS_ROOT)).chain(root) {
        if let Ok(cfg) = with_root(global.clone(), r) {
            let d = dirs(&cfg.global);
            if !known.contains(&d) {
                known.push(d);
            }
        }
    }
    known
}

/// Deletes the files iceoryx2 leaves for `prefix` after every process of it has ended:
/// in `/dev/shm` (one 16-byte `global_mgmt` object per prefix survives a clean run; a
/// killed run leaves all its segments) and in iceoryx2's own directory and
/// [`TMPFS_ROOT`] (event sockets at the top, static service files in `services/`, node
/// monitors in `nodes/`, port and service tags in `nodes/<node>/`, the node directory
/// itself once empty). Returns
/// how many files it removed. Call it only when no process uses `prefix`, e.g. at the end
/// of a test or a benchmark with a prefix of its own.
///
/// # Errors
/// The I/O error if `/dev/shm` cannot be listed; files that vanish meanwhile, and an
/// iceoryx2 directory that does not exist, are ignored.
pub fn remove_prefix_leftovers(prefix: &str) -> std::io::Result<usize> {
    remove_prefix_leftovers_with(prefix, None)
}

/// [`remove_prefix_leftovers`], and in iceoryx2's directory `root` too (a process's
/// [`IpcConfig::root`](super::IpcConfig::root)).
///
/// # Errors
/// As [`remove_prefix_leftovers`].
pub fn remove_prefix_leftovers_with(prefix: &str, root: Option<&Path>) -> std::io::Result<usize> {
    if prefix.is_empty() {
        return Ok(0);
    }
    let remove_in = |dir: &Path| -> usize {
        let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
        entries
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(prefix) && std::fs::remove_file(e.path()).is_ok())
            .count()
    };
    std::fs::read_dir("/dev/shm")?;
    let mut removed = remove_in(Path::new("/dev/shm"));
    for [root, services, nodes] in known_dirs(root) {
        removed += remove_in(&root) + remove_in(&services) + remove_in(&nodes);
        if let Ok(entries) = std::fs::read_dir(&nodes) {
            for node in entries.flatten() {
                let n = remove_in(&node.path());
                if n > 0 {
                    removed += n;
                    // Empty now: the node was this prefix's alone (fails harmlessly if not).
                    let _ = std::fs::remove_dir(node.path());
                }
            }
        }
    }
    Ok(removed)
}

/// The iceoryx2 directory of a process given `root`: `root`, or iceoryx2's own
/// (`global.root-path` of its config, default `/tmp/iceoryx2/`).
#[must_use]
pub fn configured_root(root: Option<&Path>) -> PathBuf {
    match root {
        Some(r) => r.to_owned(),
        None => PathBuf::from(iceoryx2::config::Config::global_config().global.root_path().to_string()),
    }
}

/// [`configured_root`], or its nearest existing parent before a first run has made it:
/// the file system it is on.
#[must_use]
pub fn root_dir(root: Option<&Path>) -> PathBuf {
    let mut dir = configured_root(root);
    while !dir.exists() && dir.pop() {}
    dir
}

/// Whether [`root_dir`] of `root` is on a tmpfs, as iceoryx2 recommends: every port,
/// service tag and event socket is a file there, so on a disk file system every
/// subscription costs file creations (docs/performance.md). `None` if the file system
/// cannot be asked.
#[must_use]
pub fn root_dir_on_tmpfs(root: Option<&Path>) -> Option<bool> {
    on_tmpfs(&root_dir(root))
}

/// Whether `path` is on a tmpfs; `None` if `statfs` cannot tell (no such path).
fn on_tmpfs(path: &Path) -> Option<bool> {
    use std::os::unix::ffi::OsStrExt;
    let path = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    // SAFETY: statfs is plain data; all zeroes is a valid value.
    let mut fs: libc::statfs = unsafe { std::mem::zeroed() };
    // SAFETY: a NUL-terminated path and a struct we own.
    if unsafe { libc::statfs(path.as_ptr(), &mut fs) } != 0 {
        return None;
    }
    #[allow(clippy::unnecessary_cast)] // f_type's and the constant's types differ by target.
    Some(fs.f_type as i64 == libc::TMPFS_MAGIC as i64)
}

/// The names of the files in `/dev/shm`, at the top of iceoryx2's own directory, of
/// [`TMPFS_ROOT`] and of `root`, and in their `services/` and `nodes/`: where a caller
/// finds the prefixes of dead runs (it knows how its prefixes are made) to hand to
/// [`remove_prefix_leftovers_with`].
#[must_use]
pub fn leftover_file_names(root: Option<&Path>) -> Vec<String> {
    let mut names = Vec::new();
    for dir in std::iter::once(PathBuf::from("/dev/shm")).chain(known_dirs(root).into_iter().flatten()) {
        if let Ok(entries) = std::fs::read_dir(dir) {
            names.extend(entries.flatten().map(|e| e.file_name().to_string_lossy().into_owned()));
        }
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tmpfs_is_told_from_other_file_systems() {
        assert_eq!(on_tmpfs(Path::new("/dev/shm")), Some(true));
        assert_eq!(on_tmpfs(Path::new("/proc")), Some(false));
        assert_eq!(on_tmpfs(Path::new("/no/such/directory")), None);
        assert!(root_dir(None).is_dir(), "{}", root_dir(None).display());
        assert!(root_dir_on_tmpfs(None).is_some());
        assert_eq!(root_dir_on_tmpfs(Some(Path::new(TMPFS_ROOT))), Some(true), "/dev/shm or below it");
    }

    #[test]
    fn a_directory_is_absolute_utf8_and_short() {
        assert!(validate_root(Path::new(TMPFS_ROOT)).is_ok());
        assert!(validate_root(Path::new("/run/cvt")).is_ok());
        for bad in ["relative/dir", "", "/run/a|b", "/run/a\nb", &format!("/{}", "d".repeat(MAX_ROOT_LEN))] {
            assert_eq!(validate_root(Path::new(bad)), Err(IpcRootError::Invalid(bad.into())), "{bad:?}");
        }
    }

    #[test]
    fn the_config_puts_every_directory_under_the_root_given() {
        let cfg = iceoryx2_config(Some("t_"), Some(Path::new("/dev/shm/cvt-test"))).expect("valid");
        assert_eq!(cfg.global.root_path().to_string(), "/dev/shm/cvt-test/");
        assert_eq!(cfg.global.service_dir().to_string(), "/dev/shm/cvt-test/services");
        assert_eq!(cfg.global.prefix.to_string(), "t_");
        assert_eq!(cfg.defaults.publish_subscribe.subscriber_expired_connection_buffer, EXPIRED_CONNECTIONS);
        assert!(iceoryx2_config(None, Some(Path::new("no/root"))).is_err());
        let default = iceoryx2_config(None, None).expect("valid");
        assert_eq!(default.global.root_path(), iceoryx2::config::Config::global_config().global.root_path());
    }
}

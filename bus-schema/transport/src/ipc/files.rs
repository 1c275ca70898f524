//! The iceoryx2 backend's files: the prefix that isolates a run's files, the config that
//! carries it, and removing what dead nodes and finished prefixes leave behind in
//! `/dev/shm` and iceoryx2's own directory.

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

/// The iceoryx2 config for `prefix`: the global config, prefix replaced, without
/// iceoryx2's implicit dead-node cleanups (see the body).
///
/// # Errors
/// [`TransportError::Start`] if the prefix is not a valid file name.
pub fn iceoryx2_config(prefix: Option<&str>) -> Result<iceoryx2::config::Config, TransportError> {
    let mut cfg = iceoryx2::config::Config::global_config().clone();
    if let Some(p) = prefix {
        cfg.global.prefix = FileName::new(p.as_bytes()).map_err(start_err)?;
    }
    // iceoryx2 lists every node of the host (reading each one's TOML details) when a
    // service is opened and when a node or port goes away, to clean up after dead ones:
    // O(N) per subscription, O(N^2) to start a swarm (an agent opens a service per robot
    // it hears), and a 200-agent harness spent 12 minutes tearing down its transport.
    // This backend cleans up once, when its node is created (`remove_dead_nodes`), and
    // the harness removes a run's leftovers by its prefix.
    cfg.global.service.cleanup_dead_nodes_on_open = false;
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    Ok(cfg)
}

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

/// Deletes the files iceoryx2 leaves for `prefix` after every process of it has ended:
/// in `/dev/shm` (one 16-byte `global_mgmt` object per prefix survives a clean run; a
/// killed run leaves all its segments) and in iceoryx2's own directory (default
/// `/tmp/iceoryx2`: event sockets at the top, static service files in `services/`, node
/// monitors in `nodes/`, port and service tags in `nodes/<node>/`, the node directory
/// itself once empty). Returns
/// how many files it removed. Call it only when no process uses `prefix`, e.g. at the end
/// of a test or a benchmark with a prefix of its own.
///
/// # Errors
/// The I/O error if `/dev/shm` cannot be listed; files that vanish meanwhile, and an
/// iceoryx2 directory that does not exist, are ignored.
pub fn remove_prefix_leftovers(prefix: &str) -> std::io::Result<usize> {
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
    let global = &iceoryx2::config::Config::default().global;
    removed += remove_in(Path::new(&global.root_path().to_string()));
    removed += remove_in(Path::new(&global.service_dir().to_string()));
    removed += remove_in(Path::new(&global.node_dir().to_string()));
    if let Ok(nodes) = std::fs::read_dir(global.node_dir().to_string()) {
        for node in nodes.flatten() {
            let n = remove_in(&node.path());
            if n > 0 {
                removed += n;
                // Empty now: the node was this prefix's alone (fails harmlessly if not).
                let _ = std::fs::remove_dir(node.path());
            }
        }
    }
    Ok(removed)
}

/// iceoryx2's own directory (default `/tmp/iceoryx2`), or its nearest existing parent
/// before a first run has made it.
#[must_use]
pub fn root_dir() -> PathBuf {
    let mut dir = PathBuf::from(iceoryx2::config::Config::default().global.root_path().to_string());
    while !dir.exists() && dir.pop() {}
    dir
}

/// Whether [`root_dir`] is on a tmpfs, as iceoryx2 recommends: every port, service tag and
/// event socket is a file there, so on a disk file system every subscription costs file
/// creations (hundreds of agents start up to twice as slowly on ext4: docs/performance.md).
/// `None` if the file system cannot be asked.
#[must_use]
pub fn root_dir_on_tmpfs() -> Option<bool> {
    on_tmpfs(&root_dir())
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

/// The names of the files in `/dev/shm`, at the top of iceoryx2's own directory and in
/// its `services/` and `nodes/`: where a caller finds the prefixes of dead runs (it knows how its
/// prefixes are made) to hand to [`remove_prefix_leftovers`].
#[must_use]
pub fn leftover_file_names() -> Vec<String> {
    let global = &iceoryx2::config::Config::default().global;
    let mut names = Vec::new();
    for dir in [
        "/dev/shm".to_owned(),
        global.root_path().to_string(),
        global.service_dir().to_string(),
        global.node_dir().to_string(),
    ] {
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
        assert!(root_dir().is_dir(), "{}", root_dir().display());
        assert!(root_dir_on_tmpfs().is_some());
    }
}

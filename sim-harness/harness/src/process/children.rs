//! The children of a multi-process run: finding the binaries, spawning them so that none
//! outlives the harness, stopping and reaping them, and cleaning up after runs that
//! crashed.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::{Context, bail};
use bus_transport::clock;

/// Where the `agent` and `sensor-node` executables are: `bin_dir`, else `CVT_BIN_DIR`,
/// else this executable's directory.
///
/// # Errors
/// When either is missing, saying how to build them.
pub fn locate_binaries(bin_dir: Option<&Path>) -> anyhow::Result<(PathBuf, PathBuf)> {
    let dir = match bin_dir {
        Some(d) => d.to_path_buf(),
        None => match std::env::var_os("CVT_BIN_DIR") {
            Some(d) => PathBuf::from(d),
            None => std::env::current_exe()
                .context("locating this executable")?
                .parent()
                .context("this executable has no directory")?
                .to_path_buf(),
        },
    };
    let agent = dir.join("agent");
    let sensor = dir.join("sensor-node");
    for p in [&agent, &sensor] {
        if !p.is_file() {
            bail!(
                "{} not found: build with `cargo build --workspace` (or point --bin-dir / CVT_BIN_DIR at the folder \
                 holding `agent` and `sensor-node`)",
                p.display()
            );
        }
    }
    Ok((agent, sensor))
}

/// A child process killed (SIGKILL) and reaped when dropped; its stdout is collected by a
/// reader thread.
pub struct ChildGuard {
    name: String,
    child: Child,
    stdout: Option<std::thread::JoinHandle<String>>,
    status: Option<std::process::ExitStatus>,
}

/// A child's command with its log file (`<dir>/<name>.log`) open, ready to spawn: a run
/// makes every file before it spawns anyone.
pub struct Prepared {
    name: String,
    cmd: Command,
}

impl Prepared {
    /// `cmd` (an `agent` or a `sensor-node`) with stdout piped, stdin null, stderr to its
    /// log, and `--exit-with-parent` this process, so it dies with the harness
    /// ([`bus_transport::parent`]: the child asks for it, the harness `posix_spawn`s it
    /// instead of `fork`ing its whole address space).
    ///
    /// # Errors
    /// Log-file errors.
    pub fn new(name: String, mut cmd: Command, dir: &Path) -> anyhow::Result<Self> {
        let log = dir.join(format!("{name}.log"));
        let log_file = std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
        cmd.arg("--exit-with-parent").arg(std::process::id().to_string());
        cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::from(log_file));
        Ok(Self { name, cmd })
    }

    /// Starts it.
    ///
    /// # Errors
    /// Spawn errors.
    pub fn spawn(self) -> anyhow::Result<ChildGuard> {
        ChildGuard::start(self.name, self.cmd)
    }
}

impl ChildGuard {
    fn start(name: String, mut cmd: Command) -> anyhow::Result<Self> {
        let mut child = cmd.spawn().with_context(|| format!("spawning {name}"))?;
        let mut out = child.stdout.take().context("child stdout")?;
        let stdout = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        Ok(Self { name, child, stdout: Some(stdout), status: None })
    }

    /// The exit status, once known.
    pub fn status(&self) -> Option<std::process::ExitStatus> {
        self.status
    }

    /// The child's process id.
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// The exit status once it has exited (non-blocking).
    ///
    /// # Errors
    /// `waitpid` errors.
    pub fn poll(&mut self) -> anyhow::Result<Option<std::process::ExitStatus>> {
        if self.status.is_none() {
            self.status = self.child.try_wait().with_context(|| format!("waiting for {}", self.name))?;
        }
        Ok(self.status)
    }

    /// SIGKILL (a robot that dies: no clean stop, no report) and reap, if it still runs.
    pub fn kill(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
    }

    /// Sends SIGTERM (a clean stop) if it is still running.
    pub fn terminate(&mut self) {
        if self.status.is_none() {
            // SAFETY: kill(2) on our own, not yet reaped child (the pid cannot be reused).
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// Kills (if running), reaps, and returns everything it wrote on stdout.
    pub fn finish(&mut self) -> String {
        self.kill();
        self.stdout.take().and_then(|h| h.join().ok()).unwrap_or_default()
    }

    /// Its name (`agent-3`, `sensor-0`).
    pub fn name(&self) -> &str {
        &self.name
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A child's exit as people read it: `exit status: 0`, `signal: 9 (SIGKILL)`.
pub fn exit_text(status: Option<std::process::ExitStatus>) -> String {
    status.map_or_else(|| "not reaped".to_owned(), |s| s.to_string())
}

/// User + system CPU seconds of `who` (`RUSAGE_SELF`, `RUSAGE_CHILDREN`).
pub fn cpu_s(who: libc::c_int) -> f64 {
    // SAFETY: rusage is plain data; all zeroes is a valid value.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage fills the struct we own.
    if unsafe { libc::getrusage(who, &mut u) } != 0 {
        return f64::NAN;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// The swarm name of a run started now by this process: `sh<pid>t<unix ns mod 1e12>`.
/// Its iceoryx2 prefix is the name plus `_`; [`remove_dead_runs`] reads the pid back.
pub fn run_swarm_name() -> String {
    format!("sh{}t{}", std::process::id(), clock::unix_ns() % 1_000_000_000_000)
}

/// The harness pid in a run's iceoryx2 file name (`sh<pid>t<digits>_...`), if it is one.
pub fn run_pid(file_name: &str) -> Option<(u32, &str)> {
    let rest = file_name.strip_prefix("sh")?;
    let (pid, rest) = rest.split_once('t')?;
    let (stamp, _) = rest.split_once('_')?;
    if pid.is_empty() || stamp.is_empty() || !stamp.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let prefix_len = 2 + pid.len() + 1 + stamp.len() + 1;
    Some((pid.parse().ok()?, &file_name[..prefix_len]))
}

/// Removes the iceoryx2 shared memory (`/dev/shm`) that runs of harnesses no longer alive
/// left behind (a harness killed with SIGKILL cannot clean up; its children die with it).
/// Returns how many files it removed.
pub fn remove_dead_runs(ipc_root: Option<&Path>) -> usize {
    let mut dead_prefixes = std::collections::BTreeSet::new();
    for name in bus_transport::ipc::leftover_file_names(ipc_root) {
        if let Some((pid, prefix)) = run_pid(&name)
            && !Path::new(&format!("/proc/{pid}")).exists()
        {
            dead_prefixes.insert(prefix.to_owned());
        }
    }
    dead_prefixes.iter().map(|p| bus_transport::ipc::remove_prefix_leftovers_with(p, ipc_root).unwrap_or(0)).sum()
}

/// Open files an iceoryx2 agent holds per topic it hears, an upper bound (measured with
/// `bus-probe --transport ipc layout --robots 50 --neighbours 49`: 418 descriptors per
/// process, about 8 per topic).
pub const IPC_FILES_PER_TOPIC: u64 = 9;
/// Open files of an iceoryx2 process besides its topics.
pub const IPC_FILES_BASE: u64 = 64;

/// Checks, before anything starts, that an iceoryx2 run of `robots` and `sensors` fits
/// the open-file limit every child inherits, raising the soft limit toward the hard one
/// when that is enough. Returns the limit in force.
///
/// # Errors
/// A message naming `robots` with the need, the limit and the fix.
pub fn ensure_ipc_file_limit(robots: usize, sensors: usize) -> anyhow::Result<u64> {
    let need = IPC_FILES_BASE + IPC_FILES_PER_TOPIC * (robots + sensors + 1) as u64;
    // SAFETY: rlimit is plain data; all zeroes is a valid value.
    let mut lim: libc::rlimit = unsafe { std::mem::zeroed() };
    // SAFETY: getrlimit fills the struct we own.
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 {
        bail!("reading the open-file limit: {}", std::io::Error::last_os_error());
    }
    if lim.rlim_cur >= need {
        return Ok(lim.rlim_cur);
    }
    if lim.rlim_max >= need {
        let raised = libc::rlimit { rlim_cur: need.max(lim.rlim_cur), rlim_max: lim.rlim_max };
        // SAFETY: setrlimit reads the struct we own.
        if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &raised) } == 0 {
            tracing::info!(from = lim.rlim_cur, to = raised.rlim_cur, "raised the open-file limit for the agents");
            return Ok(raised.rlim_cur);
        }
    }
    bail!(
        "robots: {robots} robots and {sensors} sensors over iceoryx2 need about {need} open files per agent \
         ({IPC_FILES_PER_TOPIC} per topic heard), but the limit is {} (hard {}); raise it with `ulimit -n {need}` \
         or use --transport zenoh",
        lim.rlim_cur,
        lim.rlim_max
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_files_name_their_harness() {
        assert_eq!(run_pid("sh123t456_abc_node.0_10_0.global_mgmt"), Some((123, "sh123t456_")));
        assert_eq!(run_pid("sh123t_x"), None);
        assert_eq!(run_pid("sh12xt4_x"), None);
        assert_eq!(run_pid("pf24741_node"), None);
        let name = run_swarm_name();
        let file = format!("{name}_svc");
        let (pid, prefix) = run_pid(&file).expect("own name parses");
        assert_eq!(pid, std::process::id());
        assert_eq!(prefix, format!("{name}_"));
    }

    #[test]
    fn a_missing_binary_folder_says_how_to_build() {
        let err = locate_binaries(Some(Path::new("/nonexistent-cvt-bin"))).unwrap_err().to_string();
        assert!(err.contains("cargo build --workspace"), "{err}");
    }
}

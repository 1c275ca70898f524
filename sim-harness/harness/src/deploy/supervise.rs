//! Running a host's members: start, watch, restart, stop.
//!
//! - Each member runs with stdout and stderr appended to `<log-dir>/<name>.log` (a line
//!   `--- start N: <command>` before each start), and dies with the launcher
//!   (`PR_SET_PDEATHSIG` = SIGTERM, so it still leaves cleanly).
//! - A member that exits with a failure (a non-zero status or a signal) is restarted
//!   with the same command after a backoff that doubles per failure within the policy's
//!   window; when it fails again after `max-restarts` restarts within the window it is
//!   given up on and reported. A restart that cannot start counts as a failure.
//!   A member that exits with status 0 has finished (an agent at its round limit) and
//!   is not restarted.
//! - On SIGINT/SIGTERM (the `stop` flag) every running member gets SIGTERM, robots
//!   first and the router last (their Leaves go out through it), and has
//!   [`STOP_GRACE_S`] to exit before SIGKILL. A member that exits with status 0 then has
//!   left cleanly.
//! - Every change of state prints one status line and rewrites `<log-dir>/status.json`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use bus_transport::clock;

use super::{MemberCommand, RestartPolicy};

/// How long a member has to exit after SIGTERM before SIGKILL, seconds.
pub const STOP_GRACE_S: f64 = 10.0;

/// How often the launcher looks at its members, seconds.
const POLL_S: f64 = 0.1;

/// Where a member is.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", tag = "state")]
pub enum MemberState {
    /// Running.
    Running {
        /// Its process id.
        pid: u32,
    },
    /// Failed; restarts at `restart_in_s` from now (as of the status's time).
    Waiting {
        /// Seconds until the restart.
        restart_in_s: f64,
    },
    /// Exited with status 0 on its own.
    Finished,
    /// Failed too often.
    GivenUp,
    /// Exited with status 0 after the launcher's SIGTERM.
    Left,
    /// Did not exit cleanly when stopped (failed, killed after the grace time, or waiting
    /// for a restart after a failure).
    StoppedUnclean,
}

/// One member's status.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MemberStatus {
    /// Its name.
    pub name: String,
    /// Where it is.
    #[serde(flatten)]
    pub state: MemberState,
    /// Restarts so far.
    pub restarts: u32,
    /// How its last run ended (`exit status: 1`, `signal: 9 (SIGKILL)`), if it ended.
    pub last_exit: Option<String>,
}

/// What a launch did.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LaunchReport {
    /// The host.
    pub host: String,
    /// Every member, in start order.
    pub members: Vec<MemberStatus>,
    /// No member was given up on, and every member that ran at the stop left cleanly.
    pub clean: bool,
}

enum Slot {
    Running(Child),
    Waiting(f64),
    Done(MemberState),
}

struct Supervised {
    command: MemberCommand,
    log: PathBuf,
    slot: Slot,
    restarts: u32,
    starts: u32,
    failures: Vec<f64>,
    last_exit: Option<String>,
}

impl Supervised {
    fn status(&self, now_s: f64) -> MemberStatus {
        let state = match &self.slot {
            Slot::Running(c) => MemberState::Running { pid: c.id() },
            Slot::Waiting(at) => MemberState::Waiting { restart_in_s: (at - now_s).max(0.0) },
            Slot::Done(s) => s.clone(),
        };
        MemberStatus {
            name: self.command.member.name.clone(),
            state,
            restarts: self.restarts,
            last_exit: self.last_exit.clone(),
        }
    }

    /// Counts a failure at `now`: a restart after the backoff, or, past `max-restarts`
    /// failures within the window, given up.
    fn fail(&mut self, now: f64, policy: &RestartPolicy) {
        self.failures.push(now);
        self.failures.retain(|t| now - t <= policy.window_s);
        self.slot = if self.failures.len() > policy.max_restarts as usize {
            Slot::Done(MemberState::GivenUp)
        } else {
            Slot::Waiting(now + backoff_s(policy, self.failures.len()))
        };
    }

    fn start(&mut self) -> anyhow::Result<()> {
        use std::io::Write;
        use std::os::unix::process::CommandExt;
        self.starts += 1;
        let mut log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)
            .with_context(|| format!("opening {}", self.log.display()))?;
        writeln!(log, "--- start {}: {}", self.starts, self.command.shell_line())?;
        let mut cmd = Command::new(&self.command.program);
        // Its own process group: a Ctrl-C at the launcher's terminal reaches the launcher
        // only, which then stops the members in order (a second signal would make an
        // agent exit at once, before it could stop its robot).
        cmd.process_group(0)
            .args(&self.command.args)
            .stdin(Stdio::null())
            .stdout(log.try_clone().context("the log for stdout")?)
            .stderr(log);
        // SAFETY: prctl(2) only sets a flag of the child; the closure allocates nothing.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd.spawn().with_context(|| format!("starting {}", self.command.shell_line()))?;
        self.slot = Slot::Running(child);
        Ok(())
    }
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit status: {code}"),
        (None, Some(9)) => "signal: 9 (SIGKILL)".to_owned(),
        (None, Some(15)) => "signal: 15 (SIGTERM)".to_owned(),
        (None, Some(s)) => format!("signal: {s}"),
        (None, None) => "unknown".to_owned(),
    }
}

/// The delay before the restart after `failures` failures within the window.
#[must_use]
pub fn backoff_s(policy: &RestartPolicy, failures: usize) -> f64 {
    let doublings = failures.saturating_sub(1).min(30) as i32;
    (policy.backoff_initial_s * 2f64.powi(doublings)).min(policy.backoff_max_s)
}

/// Runs `commands` on `host` until `stop` is raised or every member has finished or been
/// given up on; logs and `status.json` go to `log_dir`. `say` gets each status line.
///
/// # Errors
/// The log folder or a log cannot be written, or a member cannot be started at all (its
/// program is missing).
pub fn supervise(
    host: &str,
    commands: Vec<MemberCommand>,
    policy: RestartPolicy,
    log_dir: &Path,
    stop: &AtomicBool,
    mut say: impl FnMut(&str),
) -> anyhow::Result<LaunchReport> {
    std::fs::create_dir_all(log_dir).with_context(|| format!("creating {}", log_dir.display()))?;
    let clock = clock::Monotonic::start();
    let mut members: Vec<Supervised> = commands
        .into_iter()
        .map(|command| Supervised {
            log: log_dir.join(format!("{}.log", command.member.name)),
            command,
            slot: Slot::Waiting(0.0),
            restarts: 0,
            starts: 0,
            failures: Vec::new(),
            last_exit: None,
        })
        .collect();
    for m in &mut members {
        m.start()?;
    }
    let status_path = log_dir.join("status.json");
    let report = |members: &[Supervised], now_s: f64, clean: bool| LaunchReport {
        host: host.to_owned(),
        members: members.iter().map(|m| m.status(now_s)).collect(),
        clean,
    };
    let mut line = |m: &Supervised, now_s: f64| {
        let s = m.status(now_s);
        let state = match &s.state {
            MemberState::Running { pid } => format!("running (pid {pid})"),
            MemberState::Waiting { restart_in_s } => format!("failed, restarting in {restart_in_s:.1} s"),
            MemberState::Finished => "finished".to_owned(),
            MemberState::GivenUp => "given up".to_owned(),
            MemberState::Left => "left".to_owned(),
            MemberState::StoppedUnclean => "did not stop cleanly".to_owned(),
        };
        let exit = s.last_exit.as_deref().map(|e| format!(", last {e}")).unwrap_or_default();
        say(&format!("[{host}] {}: {state}, restarts {}{exit}", s.name, s.restarts));
    };
    let clean = |members: &[Supervised]| {
        members.iter().all(|m| !matches!(m.slot, Slot::Done(MemberState::GivenUp | MemberState::StoppedUnclean)))
    };
    // A status file that cannot be written is logged, never a reason to drop the members.
    let write_status = |members: &[Supervised], now_s: f64| {
        let written = serde_json::to_vec_pretty(&report(members, now_s, clean(members)))
            .map_err(anyhow::Error::from)
            .and_then(|text| crate::report::write_atomically(&status_path, &text));
        if let Err(e) = written {
            tracing::warn!(error = %e, path = %status_path.display(), "status.json not written");
        }
    };
    for m in &members {
        line(m, clock.now_s());
    }
    write_status(&members, clock.now_s());
    while !stop.load(Ordering::SeqCst) {
        let now = clock.now_s();
        let mut changed = false;
        for m in &mut members {
            let exited = match &mut m.slot {
                // A child that cannot be waited for is taken as gone (failed).
                Slot::Running(child) => match child.try_wait() {
                    Ok(status) => status.map(|s| (s.success(), describe(s))),
                    Err(e) => Some((false, format!("not waitable: {e}"))),
                },
                _ => None,
            };
            if let Some((success, how)) = exited {
                m.last_exit = Some(how);
                changed = true;
                if success {
                    m.slot = Slot::Done(MemberState::Finished);
                } else {
                    m.fail(now, &policy);
                }
                line(m, now);
            }
            if let Slot::Waiting(at) = m.slot
                && now >= at
            {
                m.restarts += 1;
                // A restart that cannot even start (its program gone mid-upgrade, its log
                // unwritable) is one more failure, not the end of the launcher.
                if let Err(e) = m.start() {
                    m.last_exit = Some(format!("not started: {e:#}"));
                    m.fail(now, &policy);
                }
                changed = true;
                line(m, now);
            }
        }
        if changed {
            write_status(&members, now);
        }
        if members.iter().all(|m| matches!(m.slot, Slot::Done(_))) {
            break;
        }
        // The supervision loop's pace; every wait is on a member's state, not a timer.
        #[allow(clippy::disallowed_methods)]
        std::thread::sleep(std::time::Duration::from_secs_f64(POLL_S));
    }
    // Stop: robots first, the router last.
    for m in members.iter_mut().rev() {
        let Slot::Running(child) = &mut m.slot else {
            // Failed and waiting for its restart: it did not leave cleanly.
            if let Slot::Waiting(_) = m.slot {
                m.slot = Slot::Done(MemberState::StoppedUnclean);
                line(m, clock.now_s());
            }
            continue;
        };
        // SAFETY: kill(2) on a child this process spawned and has not reaped.
        unsafe {
            libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
        }
        let deadline = clock.now_s() + STOP_GRACE_S;
        let status = loop {
            if let Some(s) = child.try_wait().context("waiting for a member")? {
                break s;
            }
            if clock.now_s() >= deadline {
                let _ = child.kill();
                break child.wait().context("reaping a member")?;
            }
            #[allow(clippy::disallowed_methods)]
            std::thread::sleep(std::time::Duration::from_secs_f64(POLL_S / 2.0));
        };
        m.last_exit = Some(describe(status));
        m.slot = Slot::Done(if status.success() { MemberState::Left } else { MemberState::StoppedUnclean });
        line(m, clock.now_s());
    }
    let now = clock.now_s();
    let clean = members.iter().all(|m| matches!(m.slot, Slot::Done(MemberState::Left | MemberState::Finished)));
    let final_report = report(&members, now, clean);
    crate::report::write_atomically(&status_path, &serde_json::to_vec_pretty(&final_report)?)?;
    Ok(final_report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_per_failure_up_to_the_limit() {
        let p = RestartPolicy { backoff_initial_s: 0.5, backoff_max_s: 3.0, ..RestartPolicy::default() };
        let delays: Vec<f64> = (1..=5).map(|k| backoff_s(&p, k)).collect();
        assert_eq!(delays, vec![0.5, 1.0, 2.0, 3.0, 3.0]);
        assert_eq!(backoff_s(&p, 10_000), 3.0);
    }
}

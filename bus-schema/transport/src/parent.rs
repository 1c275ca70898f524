//! A child process that must not outlive the process that started it (the harness's
//! agents and sensor-nodes): `--exit-with-parent PID` in the shared flags.
//!
//! The parent could ask for this itself between `fork` and `exec` (`pre_exec`), but a
//! `pre_exec` hook makes the standard library `fork` the whole parent, page tables and
//! all, instead of `posix_spawn`ing it: a harness holding a 200-agent run's shared memory
//! then paid most of its CPU for spawning in copying and dropping its address space.

/// Why this process must not run on.
#[derive(Debug, thiserror::Error)]
pub enum ParentError {
    /// The kernel refused the parent-death signal.
    #[error("asking to be killed with the parent: {0}")]
    Prctl(std::io::Error),
    /// The parent is not (or no longer) `expected`: it died before the request.
    #[error("the parent process {expected} is gone (parent now {actual})")]
    Gone {
        /// The parent named on the command line.
        expected: u32,
        /// This process's parent now.
        actual: u32,
    },
}

/// Asks the kernel to SIGKILL this process when its parent exits, then checks that the
/// parent is still `parent` (it may have died before the request, and this process been
/// re-parented).
///
/// # Errors
/// [`ParentError`]: the caller should exit at once.
pub fn exit_with_parent(parent: u32) -> Result<(), ParentError> {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number and no pointers.
    if unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong, 0, 0, 0) } != 0 {
        return Err(ParentError::Prctl(std::io::Error::last_os_error()));
    }
    // SAFETY: getppid has no arguments and cannot fail.
    let actual = unsafe { libc::getppid() }.cast_unsigned();
    if actual != parent {
        return Err(ParentError::Gone { expected: parent, actual });
    }
    Ok(())
}

//! `sim-harness launch SWARM_FILE --host NAME [--dry-run]`: a swarm deployed from one
//! file.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use harness::deploy::{Deployment, LaunchPaths, SwarmFile, certs, supervise};

use super::stop_on_signals;

/// Loads and validates the swarm file (every error names its entry).
pub(super) fn load(file: &Path) -> anyhow::Result<Deployment> {
    let swarm = SwarmFile::load(file)?;
    let dir = file.parent().unwrap_or(Path::new("."));
    Ok(swarm.validate(dir)?)
}

#[derive(Debug, clap::Args)]
pub struct LaunchArgs {
    /// The swarm file (TOML; see the harness's `deploy` module docs).
    swarm_file: PathBuf,
    /// This host's name in the file's `hosts`.
    #[arg(long)]
    host: String,
    /// Print the commands it would run, and run nothing.
    #[arg(long)]
    dry_run: bool,
    /// Where the members' logs and `status.json` go.
    #[arg(long, default_value = "logs")]
    log_dir: PathBuf,
    /// Where the members' generated configuration files go (default: LOG_DIR/config).
    #[arg(long)]
    state_dir: Option<PathBuf>,
    /// The folder of `agent`, `sensor-node` and `sim-harness` (default: this executable's).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

impl LaunchArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let deployment = load(&self.swarm_file)?;
        let members = deployment.members_on(&self.host)?;
        if members.is_empty() {
            bail!("host {:?} has no member in {}", self.host, self.swarm_file.display());
        }
        let bin_dir = match &self.bin_dir {
            Some(d) => d.clone(),
            None => std::env::current_exe()?.parent().context("this executable has no folder")?.to_path_buf(),
        };
        let state_dir = self.state_dir.clone().unwrap_or_else(|| self.log_dir.join("config"));
        let paths = LaunchPaths { bin_dir, state_dir: state_dir.clone() };
        let commands: Vec<_> = members.iter().map(|m| deployment.command(m, &paths)).collect();
        if self.dry_run {
            for c in &commands {
                println!("{}", c.shell_line());
            }
            return Ok(());
        }
        // Refuse to start anything before every member's certificate is in place.
        certs::check_host(&deployment, &self.host)?;
        deployment.write_member_files(&self.host, &state_dir)?;
        let stop = stop_on_signals()?;
        let report =
            supervise::supervise(&self.host, commands, deployment.file.restart, &self.log_dir, &stop, |line| {
                println!("{line}");
            })?;
        println!("{}", serde_json::to_string(&report)?);
        if !report.clean {
            bail!(
                "host {}: a member was given up on or did not stop cleanly (see {})",
                self.host,
                self.log_dir.display()
            );
        }
        Ok(())
    }
}

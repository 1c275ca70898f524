//! `sim-harness certs SWARM_FILE [--force]`: a swarm file's certificates.

use std::path::PathBuf;

use anyhow::bail;
use harness::deploy::certs;

use super::launch::load;

#[derive(Debug, clap::Args)]
pub struct CertsArgs {
    /// The swarm file.
    swarm_file: PathBuf,
    /// Replace an existing set.
    #[arg(long)]
    force: bool,
}

impl CertsArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let deployment = load(&self.swarm_file)?;
        if certs::exists(&deployment.certificates) && !self.force {
            bail!(
                "{} already holds a set (ca.pem); --force makes a new one, and every member then needs its new files",
                deployment.certificates.display()
            );
        }
        let names = certs::make(&deployment)?;
        println!(
            "wrote ca.pem and the identities of {} into {} (the router's valid for {:?})",
            names.join(", "),
            deployment.certificates.display(),
            deployment.router_names()
        );
        Ok(())
    }
}

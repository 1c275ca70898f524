//! The deployment's certificates: made from the swarm file in one command, and checked
//! before a member starts.
//!
//! `sim-harness certs SWARM_FILE` writes into the file's `certificates` folder `ca.pem`,
//! the router's identity (`router.pem`, `router.key`, valid for the host names and
//! addresses in `router.connect`) and one identity per member (`robot-<id>`,
//! `sensor-<id>`, `observer`: `NAME.pem`, `NAME.key`), each certificate's common name
//! being the member's name, which the router's ACL matches, and `acl.json5`, that ACL
//! (each member may speak only on its own topics). The CA's key is not kept:
//! adding a member means making the set again. Copy `ca.pem` and a host's members' files
//! to that host; the launcher writes the zenoh configs (and the router's ACL) itself.

use std::path::Path;

use super::{DeployError, Deployment, Member, MemberKind, Security};

/// Makes the CA and every identity of `deployment` in its certificates folder (created
/// with mode 0700 if missing). Returns the names written.
///
/// # Errors
/// The folder or a file cannot be written, or key generation fails.
pub fn make(deployment: &Deployment) -> anyhow::Result<Vec<String>> {
    use anyhow::Context;
    let dir = &deployment.certificates;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
            .with_context(|| format!("restricting {}", dir.display()))?;
    }
    let ca = bus_transport::tls::Authority::new(&format!("cvt swarm {} CA", deployment.swarm))?;
    std::fs::write(dir.join("ca.pem"), ca.pem()).context("writing ca.pem")?;
    ca.write_identity_for(dir, "router", "router", &deployment.router_names())?;
    let mut names = vec!["router".to_owned()];
    for name in deployment.member_names() {
        ca.write_identity(dir, name, name)?;
        names.push(name.to_owned());
    }
    // The router's access-control list, for reading: the launcher writes the same list
    // into the router's config when it starts it.
    let acl = bus_transport::acl::access_control_json5(&deployment.swarm, &deployment.member_names())?;
    std::fs::write(dir.join("acl.json5"), format!("{{\n  {acl}\n}}\n")).context("writing acl.json5")?;
    Ok(names)
}

/// Why a certificate's common name could not be read.
#[derive(Debug, thiserror::Error)]
enum CommonNameError {
    #[error("not a PEM certificate: {0}")]
    Pem(String),
    #[error("not an X.509 certificate: {0}")]
    X509(String),
    #[error("the certificate has no common name")]
    Missing,
    #[error("unreadable common name: {0}")]
    Unreadable(String),
}

/// The common name of the certificate in `pem`.
fn common_name(pem: &[u8]) -> Result<String, CommonNameError> {
    let (_, parsed) = x509_parser::pem::parse_x509_pem(pem).map_err(|e| CommonNameError::Pem(e.to_string()))?;
    let cert = parsed.parse_x509().map_err(|e| CommonNameError::X509(e.to_string()))?;
    let cn = cert.subject().iter_common_name().next().ok_or(CommonNameError::Missing)?;
    cn.as_str().map(str::to_owned).map_err(|e| CommonNameError::Unreadable(e.to_string()))
}

/// Checks that `member` has its certificate, key and the CA in the certificates folder,
/// and that the certificate is made out to its name (TLS deployments only).
///
/// # Errors
/// [`DeployError::Entry`] naming the member and the file.
pub fn check(deployment: &Deployment, member: &Member) -> Result<(), DeployError> {
    if deployment.file.security != Security::Tls {
        return Ok(());
    }
    let dir = &deployment.certificates;
    let fail = |reason: String| DeployError::Entry { entry: member.name.clone(), reason };
    let name = if member.kind == MemberKind::Router { "router" } else { member.name.as_str() };
    for file in ["ca.pem".to_owned(), format!("{name}.key")] {
        if !dir.join(&file).is_file() {
            return Err(fail(format!(
                "{} is missing (make the set with `sim-harness certs`)",
                dir.join(file).display()
            )));
        }
    }
    let pem_path = dir.join(format!("{name}.pem"));
    let pem = std::fs::read(&pem_path).map_err(|e| {
        fail(format!("{} is missing or unreadable ({e}); make the set with `sim-harness certs`", pem_path.display()))
    })?;
    let cn = common_name(&pem).map_err(|e| fail(format!("{}: {e}", pem_path.display())))?;
    if cn != name {
        return Err(fail(format!("{} is made out to {cn:?}, not {name:?}", pem_path.display())));
    }
    Ok(())
}

/// [`check`] for every member on `host`.
///
/// # Errors
/// The first member whose certificate is missing or another's.
pub fn check_host(deployment: &Deployment, host: &str) -> Result<(), DeployError> {
    for m in deployment.members_on(host)? {
        check(deployment, m)?;
    }
    Ok(())
}

/// Whether `path` exists (for the CLI's refusal to overwrite a set).
#[must_use]
pub fn exists(path: &Path) -> bool {
    path.join("ca.pem").exists()
}

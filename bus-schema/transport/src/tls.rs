//! Mutual TLS for a Zenoh swarm, made at run time: a certificate authority, one
//! certificate per member named by the [`acl`](crate::acl) table, the router's config
//! (TLS, client certificates demanded, the per-member access-control list) and each
//! member's client config.
//!
//! `sim-harness run --transport zenoh` makes a fresh set for every run (the keys never
//! leave the run's temporary directory), so its members are identified by the transport,
//! not by what their frames claim. `deploy/make-certs.sh` writes the same files, with
//! the same names, for a deployment.
//!
//! The files in the directory:
//!
//! | file | what |
//! |---|---|
//! | `ca.pem` | the swarm's CA certificate (its key is never written) |
//! | `router.pem`, `router.key`, `router.json5` | the router's identity and config |
//! | `<member>.pem`, `<member>.key`, `<member>.json5` | a member's identity and client config |

use std::path::{Path, PathBuf};

use bus_schema::topic::SwarmName;
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa, KeyPair,
    KeyUsagePurpose,
};

use crate::acl::{AclError, access_control_json5};

/// Why credentials could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// rcgen refused a key or certificate.
    #[error("making a certificate: {0}")]
    Certificate(#[from] rcgen::Error),
    /// A member outside the ACL's table.
    #[error(transparent)]
    Acl(#[from] AclError),
    /// Writing a file.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// A certificate authority held in memory; it signs identities.
pub struct Authority(CertifiedIssuer<'static, KeyPair>);

impl Authority {
    /// A new self-signed CA whose common name is `name`.
    ///
    /// # Errors
    /// Key generation or signing.
    pub fn new(name: &str) -> Result<Self, TlsError> {
        let mut params = CertificateParams::new(Vec::<String>::new())?;
        params.distinguished_name.push(DnType::CommonName, name);
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params.key_usages =
            vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign, KeyUsagePurpose::DigitalSignature];
        Ok(Self(CertifiedIssuer::self_signed(params, KeyPair::generate()?)?))
    }

    /// The CA certificate, PEM.
    #[must_use]
    pub fn pem(&self) -> String {
        self.0.pem()
    }

    /// Writes `<file>.pem` and `<file>.key` into `dir`: a certificate with common name
    /// `common_name`, for server and client use, valid for `localhost` and `127.0.0.1`.
    ///
    /// # Errors
    /// Key generation, signing or writing.
    pub fn write_identity(&self, dir: &Path, common_name: &str, file: &str) -> Result<(), TlsError> {
        self.write_identity_for(dir, common_name, file, &[])
    }

    /// [`Self::write_identity`], also valid for the host names and addresses in `names`
    /// (a router's, as its clients dial it).
    ///
    /// # Errors
    /// Key generation, signing or writing.
    pub fn write_identity_for(
        &self,
        dir: &Path,
        common_name: &str,
        file: &str,
        names: &[String],
    ) -> Result<(), TlsError> {
        let mut sans = vec!["localhost".to_owned(), "127.0.0.1".to_owned()];
        sans.extend(names.iter().filter(|n| !sans.contains(n)).cloned().collect::<Vec<_>>());
        let mut params = CertificateParams::new(sans)?;
        params.distinguished_name.push(DnType::CommonName, common_name);
        params.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature, KeyUsagePurpose::KeyEncipherment];
        let key = KeyPair::generate()?;
        let cert = params.signed_by(&key, &self.0)?;
        write(&dir.join(format!("{file}.pem")), &cert.pem())?;
        write(&dir.join(format!("{file}.key")), &key.serialize_pem())
    }
}

fn write(path: &Path, text: &str) -> Result<(), TlsError> {
    std::fs::write(path, text).map_err(|source| TlsError::Write { path: path.to_path_buf(), source })
}

fn quoted(dir: &Path, file: &str) -> String {
    format!("{:?}", dir.join(file).display().to_string())
}

/// Writes `<file>.json5`: a client's zenoh config that checks the router against
/// `ca.pem` and presents `<file>.pem` (mutual TLS). Returns its path.
///
/// # Errors
/// Writing the file.
pub fn write_client_config(dir: &Path, file: &str) -> Result<PathBuf, TlsError> {
    let path = dir.join(format!("{file}.json5"));
    write(&path, &client_config_json5(dir, file))?;
    Ok(path)
}

/// The text of a client's zenoh config that checks the router against `certs/ca.pem` and
/// presents `certs/<file>.pem` (mutual TLS).
#[must_use]
pub fn client_config_json5(certs: &Path, file: &str) -> String {
    format!(
        "{{ transport: {{ link: {{ tls: {{ root_ca_certificate: {}, connect_certificate: {}, connect_private_key: {}, enable_mtls: true }} }} }} }}\n",
        quoted(certs, "ca.pem"),
        quoted(certs, &format!("{file}.pem")),
        quoted(certs, &format!("{file}.key")),
    )
}

/// Writes `router.json5`: TLS with client certificates checked against `ca.pem`, and the
/// access-control list of `members` ([`access_control_json5`]). Returns its path.
///
/// # Errors
/// A member outside the ACL's table, or writing the file.
pub fn write_router_config(dir: &Path, swarm: &SwarmName, members: &[&str]) -> Result<PathBuf, TlsError> {
    let path = dir.join("router.json5");
    write(&path, &router_config_json5(dir, swarm, members)?)?;
    Ok(path)
}

/// The text of the router's zenoh config: TLS with client certificates checked against
/// `certs/ca.pem`, its identity `certs/router.pem`, and the access-control list of
/// `members` ([`access_control_json5`]).
///
/// # Errors
/// A member outside the ACL's table.
pub fn router_config_json5(certs: &Path, swarm: &SwarmName, members: &[&str]) -> Result<String, TlsError> {
    let acl = access_control_json5(swarm, members)?;
    Ok(format!(
        "{{\n  transport: {{ link: {{ tls: {{ root_ca_certificate: {}, listen_certificate: {}, listen_private_key: {}, enable_mtls: true }} }} }},\n  {acl},\n}}\n",
        quoted(certs, "ca.pem"),
        quoted(certs, "router.pem"),
        quoted(certs, "router.key"),
    ))
}

/// A swarm's credentials in one directory (the table in the module docs).
#[derive(Debug, Clone)]
pub struct SwarmCredentials {
    dir: PathBuf,
}

impl SwarmCredentials {
    /// Makes a new CA, the router's identity and one identity per member, with the
    /// router's and every member's config, in `dir` (which must exist).
    ///
    /// # Errors
    /// A member outside the ACL's table (checked before anything is written), key
    /// generation, signing or writing.
    pub fn create(dir: &Path, swarm: &SwarmName, members: &[&str]) -> Result<Self, TlsError> {
        access_control_json5(swarm, members)?;
        let ca = Authority::new(&format!("cvt swarm {swarm} CA"))?;
        write(&dir.join("ca.pem"), &ca.pem())?;
        ca.write_identity(dir, "router", "router")?;
        for m in members {
            ca.write_identity(dir, m, m)?;
            write_client_config(dir, m)?;
        }
        write_router_config(dir, swarm, members)?;
        Ok(Self { dir: dir.to_path_buf() })
    }

    /// The router's zenoh config.
    #[must_use]
    pub fn router_config(&self) -> PathBuf {
        self.dir.join("router.json5")
    }

    /// Member `name`'s zenoh client config.
    #[must_use]
    pub fn member_config(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{name}.json5"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn credentials_name_every_member_and_refuse_one_outside_the_table() {
        let dir = std::env::temp_dir().join(format!("tls-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let swarm = SwarmName::new("lab").unwrap();
        assert!(matches!(SwarmCredentials::create(&dir, &swarm, &["robot-0", "me"]), Err(TlsError::Acl(_))));
        assert!(!dir.join("ca.pem").exists(), "nothing written for a refused member list");
        let c = SwarmCredentials::create(&dir, &swarm, &["robot-0", "observer"]).unwrap();
        for f in ["ca.pem", "router.pem", "router.key", "robot-0.pem", "robot-0.key", "observer.key"] {
            assert!(dir.join(f).is_file(), "{f}");
        }
        let router = std::fs::read_to_string(c.router_config()).unwrap();
        assert!(router.contains("enable_mtls: true") && router.contains("cvt/lab/robot/0"), "{router}");
        let member = std::fs::read_to_string(c.member_config("robot-0")).unwrap();
        assert!(member.contains("robot-0.key"), "{member}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

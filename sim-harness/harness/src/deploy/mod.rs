//! Deploying a swarm from one file: the swarm file, its validation as a whole, and the
//! command line of every member on a host (`sim-harness launch`, `sim-harness certs`).
//!
//! Why one long file: the swarm file's entries are validated against each other (hosts,
//! ids, the agents' shared configuration) and every member's command is built from that
//! one validated whole; about 630 lines, a quarter of them docs of the file's keys.
//!
//! Why one file of 600 lines: the format, its checks and the members' command lines are
//! one description of a deployment; a fifth of it is the format's documentation.
//!
//! ```toml
//! swarm = "lab"                     # topics live under cvt/lab/
//! mode = "sync"                     # or "async"
//! hosts = ["a", "b", "c"]           # the hosts the members are on
//! security = "tls"                  # mutual TLS and the per-member ACL ("none": plain)
//! certificates = "certs"            # `sim-harness certs` writes them here (relative to this file)
//!
//! [router]                          # the swarm's Zenoh router
//! host = "a"
//! listen = ["quic/0.0.0.0:7448"]    # where it listens
//! connect = ["quic/10.0.0.2:7448"]  # where the members dial it (its certificate names these hosts)
//!
//! [agent]                           # every robot's agent configuration: the keys of the
//! retarget-period-s = 0.2           # agent config file (docs/configuration.md), one spelling
//! pacing = "real-time"
//! [agent.gains]
//! kp = 3.0
//!
//! [[robots]]
//! id = 0
//! start = [0.25, 0.25]
//! host = "a"
//!
//! [[sensors]]                       # the keys of the sensor config file, and its host
//! id = 0
//! position = [0.1667, 0.1667]
//! host = "b"
//! # [sensors.source.replay]         # default: simulated (the observer plays the light)
//! # path = "/data/sensor-0.csv"
//!
//! [observer]                        # optional: records the run (and plays the light)
//! host = "a"
//! scenario = "paper"                # the scenario whose light it plays and records
//! out = "out/lab"
//! publish-light = true
//!
//! [restart]                         # how the launcher restarts a member that fails
//! max-restarts = 5                  # restarts before giving up ...
//! window-s = 60.0                   # ... within this many seconds
//! backoff-initial-s = 0.5           # the first restart's delay, doubled per failure
//! backoff-max-s = 10.0
//! ```
//!
//! [`SwarmFile::validate`] checks the whole file before anything starts: duplicate ids, a
//! member on a host not in `hosts`, an id beyond `max-robots` or `max-sensors`, a sensor
//! without a position, and every member's own configuration, with errors naming the
//! entry (`robots[2] (robot-2)`). [`Deployment::members_on`] gives a host's members with
//! their command lines; `supervise` runs them.

pub mod certs;
pub mod supervise;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use bus_schema::topic::SwarmName;
use robot::config::{AgentParams, Mode, RawConfig};
use sensor::config::SensorConfig;

/// Why a swarm file is unusable; names the entry.
#[derive(Debug, thiserror::Error)]
pub enum DeployError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not TOML, or a key or type the file does not have.
    #[error("{path}: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (with the line).
        source: Box<toml::de::Error>,
    },
    /// An entry is wrong.
    #[error("{entry}: {reason}")]
    Entry {
        /// The entry, e.g. `robots[2] (robot-2)` or `router.host`.
        entry: String,
        /// What is wrong.
        reason: String,
    },
}

fn entry(entry: impl Into<String>, reason: impl Into<String>) -> DeployError {
    DeployError::Entry { entry: entry.into(), reason: reason.into() }
}

/// Whether the bus is secured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Security {
    /// Mutual TLS with a certificate per member and the router's per-member ACL.
    #[default]
    Tls,
    /// Plain links: anyone who reaches the router may speak as anyone.
    None,
}

/// `[router]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RouterEntry {
    /// The host it runs on.
    pub host: String,
    /// Endpoints it listens on.
    pub listen: Vec<String>,
    /// Endpoints the members dial.
    pub connect: Vec<String>,
}

/// `[[robots]]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RobotEntry {
    /// Robot id.
    pub id: u32,
    /// Start position `[x, y]`, metres.
    pub start: [f64; 2],
    /// Its host.
    pub host: String,
}

/// `[[sensors]]`: the sensor config's keys, and the host.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub struct SensorEntry {
    /// Its host.
    pub host: String,
    /// The rest: the sensor config file's keys (`id`, `position`, `rate-hz`, `source`).
    #[serde(flatten)]
    pub config: toml::Table,
}

/// `[observer]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ObserverEntry {
    /// Its host.
    pub host: String,
    /// The scenario it records against (and whose light it plays).
    pub scenario: String,
    /// Where it writes the records.
    pub out: PathBuf,
    /// Play the scenario's light for simulated sensors. Default true.
    #[serde(default = "yes")]
    pub publish_light: bool,
}

fn yes() -> bool {
    true
}

/// `[restart]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct RestartPolicy {
    /// Restart a failing member at most this many times within `window-s`; the next
    /// failure gives it up. Default 5.
    pub max_restarts: u32,
    /// Seconds. Default 60.
    pub window_s: f64,
    /// Delay of the first restart, seconds; doubled per failure in the window. Default 0.5.
    pub backoff_initial_s: f64,
    /// Longest delay, seconds. Default 10.
    pub backoff_max_s: f64,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self { max_restarts: 5, window_s: 60.0, backoff_initial_s: 0.5, backoff_max_s: 10.0 }
    }
}

/// The swarm file as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct SwarmFile {
    /// Swarm name.
    pub swarm: String,
    /// Coordination mode. Default sync.
    #[serde(default)]
    pub mode: Mode,
    /// The hosts.
    pub hosts: Vec<String>,
    /// Default tls.
    #[serde(default)]
    pub security: Security,
    /// The certificates' folder, relative to the file. Default `certs`.
    #[serde(default = "default_certificates")]
    pub certificates: PathBuf,
    /// The router.
    pub router: RouterEntry,
    /// Every robot's agent configuration (agent config keys, without `id` and `start`).
    #[serde(default)]
    pub agent: toml::Table,
    /// The robots.
    #[serde(default)]
    pub robots: Vec<RobotEntry>,
    /// The sensors.
    #[serde(default)]
    pub sensors: Vec<SensorEntry>,
    /// The observer, if any.
    #[serde(default)]
    pub observer: Option<ObserverEntry>,
    /// Restarts.
    #[serde(default)]
    pub restart: RestartPolicy,
}

fn default_certificates() -> PathBuf {
    PathBuf::from("certs")
}

/// What a member is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum MemberKind {
    /// The Zenoh router.
    Router,
    /// The observer.
    Observer,
    /// A sensor-node.
    Sensor(u32),
    /// An agent.
    Robot(u32),
}

/// One process of the deployment.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    /// What it is.
    pub kind: MemberKind,
    /// Its name: its certificate's common name (`robot-0`, `sensor-3`, `observer`,
    /// `router`), and its log's.
    pub name: String,
    /// Its host.
    pub host: String,
}

impl Member {
    /// The binary it runs.
    #[must_use]
    pub fn program(&self) -> &'static str {
        match self.kind {
            MemberKind::Router | MemberKind::Observer => "sim-harness",
            MemberKind::Sensor(_) => "sensor-node",
            MemberKind::Robot(_) => "agent",
        }
    }
}

/// A validated swarm file.
#[derive(Debug, Clone)]
pub struct Deployment {
    /// The file as written.
    pub file: SwarmFile,
    /// The swarm's name.
    pub swarm: SwarmName,
    /// The certificates' folder (resolved against the file's folder).
    pub certificates: PathBuf,
    /// Every robot's agent configuration, by robot (in file order).
    pub agents: Vec<(RobotEntry, RawConfig)>,
    /// Every sensor's configuration file, by sensor (in file order): its name and table.
    pub sensor_configs: Vec<(String, toml::Table)>,
    /// Processes on the bus: robots, sensors, the observer and the router.
    pub swarm_size: usize,
    /// Every member.
    pub members: Vec<Member>,
}

impl SwarmFile {
    /// Reads and parses `path`.
    ///
    /// # Errors
    /// [`DeployError::Read`] or [`DeployError::Parse`].
    pub fn load(path: &Path) -> Result<Self, DeployError> {
        let text = std::fs::read_to_string(path).map_err(|source| DeployError::Read { path: path.into(), source })?;
        toml::from_str(&text).map_err(|e| DeployError::Parse { path: path.into(), source: Box::new(e) })
    }

    /// Checks the whole file; `dir` is the file's folder (for `certificates`).
    ///
    /// # Errors
    /// The first [`DeployError::Entry`] found, naming the entry.
    pub fn validate(&self, dir: &Path) -> Result<Deployment, DeployError> {
        let swarm = SwarmName::new(&self.swarm).map_err(|e| entry("swarm", e.to_string()))?;
        if self.hosts.is_empty() {
            return Err(entry("hosts", "names no host"));
        }
        let mut hosts = BTreeSet::new();
        for h in &self.hosts {
            if h.is_empty() || !hosts.insert(h.as_str()) {
                return Err(entry("hosts", format!("{h:?} is empty or named twice")));
            }
        }
        let on_host = |what: &str, host: &str| {
            if hosts.contains(host) {
                Ok(())
            } else {
                Err(entry(what, format!("host {host:?} is not in hosts = {:?}", self.hosts)))
            }
        };
        on_host("router.host", &self.router.host)?;
        if self.router.listen.is_empty() || self.router.connect.is_empty() {
            return Err(entry("router", "needs listen and connect endpoints"));
        }
        // TLS settings apply to tls/ and quic/ links only: a tcp/ endpoint under TLS would
        // match no certificate, and the ACL would silently drop everything.
        for (what, endpoints) in [("router.listen", &self.router.listen), ("router.connect", &self.router.connect)] {
            for e in endpoints {
                let secured = e.starts_with("tls/") || e.starts_with("quic/");
                match self.security {
                    Security::Tls if !secured => {
                        return Err(entry(what, format!("{e:?}: security = \"tls\" needs tls/ or quic/ endpoints")));
                    }
                    Security::None if secured => {
                        return Err(entry(what, format!("{e:?}: security = \"none\" needs tcp/ endpoints")));
                    }
                    _ => {}
                }
            }
        }
        if let Some(o) = &self.observer {
            on_host("observer.host", &o.host)?;
        }
        let robots = self.robots.len();
        let sensors = self.sensors.len();
        if robots == 0 {
            return Err(entry("robots", "the swarm has no robot"));
        }
        // Every process on the bus: robots, sensors, the observer, the router.
        let swarm_size = robots + sensors + 2;
        let mut members =
            vec![Member { kind: MemberKind::Router, name: "router".into(), host: self.router.host.clone() }];
        if let Some(o) = &self.observer {
            members.push(Member { kind: MemberKind::Observer, name: "observer".into(), host: o.host.clone() });
        }
        let mut agents = Vec::with_capacity(robots);
        let mut ids = BTreeSet::new();
        for (k, r) in self.robots.iter().enumerate() {
            let name = format!("robot-{}", r.id);
            let here = format!("robots[{k}] ({name})");
            if !ids.insert(r.id) {
                return Err(entry(here, format!("robot id {} is used twice", r.id)));
            }
            on_host(&here, &r.host)?;
            let raw = self.agent_config(&here, r, swarm_size)?;
            let params: AgentParams = raw.validate().map_err(|e| entry(&here, e.to_string()))?;
            if params.pacing != robot::config::Pacing::RealTime {
                return Err(entry(&here, "pacing: a deployed robot runs in real time"));
            }
            members.push(Member { kind: MemberKind::Robot(r.id), name, host: r.host.clone() });
            agents.push((r.clone(), raw));
        }
        let max_sensors = agents.first().map_or(0, |(_, raw)| raw.max_sensors);
        let mut sensor_configs = Vec::with_capacity(sensors);
        let mut ids = BTreeSet::new();
        for (k, s) in self.sensors.iter().enumerate() {
            let id = s.config.get("id").and_then(toml::Value::as_integer);
            let here = format!("sensors[{k}]{}", id.map(|i| format!(" (sensor-{i})")).unwrap_or_default());
            let Some(id) = id.and_then(|i| u32::try_from(i).ok()) else {
                return Err(entry(here, "needs an id (a whole number >= 0)"));
            };
            if !s.config.contains_key("position") {
                return Err(entry(here, "needs a position [x, y]"));
            }
            if !ids.insert(id) {
                return Err(entry(here, format!("sensor id {id} is used twice")));
            }
            if id >= max_sensors {
                return Err(entry(here, format!("id {id} is beyond the agents' max-sensors = {max_sensors}")));
            }
            on_host(&here, &s.host)?;
            let mut table = s.config.clone();
            table.insert("swarm".into(), toml::Value::String(self.swarm.clone()));
            table.insert("swarm-size".into(), toml::Value::Integer(swarm_size as i64));
            let text = toml::to_string(&table).map_err(|e| entry(&here, e.to_string()))?;
            let config = SensorConfig::from_str(&text).map_err(|e| entry(&here, e.to_string()))?;
            config.validate().map_err(|e| entry(&here, e.to_string()))?;
            let name = format!("sensor-{id}");
            members.push(Member { kind: MemberKind::Sensor(id), name: name.clone(), host: s.host.clone() });
            sensor_configs.push((name, table));
        }
        let p = self.restart;
        let restart_ok = p.window_s.is_finite()
            && p.window_s > 0.0
            && p.backoff_initial_s.is_finite()
            && p.backoff_initial_s >= 0.0
            && p.backoff_max_s.is_finite()
            && p.backoff_max_s >= p.backoff_initial_s;
        if !restart_ok {
            return Err(entry("restart", "window-s > 0 and 0 <= backoff-initial-s <= backoff-max-s, all finite"));
        }
        Ok(Deployment {
            file: self.clone(),
            swarm,
            certificates: dir.join(&self.certificates),
            agents,
            sensor_configs,
            swarm_size,
            members,
        })
    }

    /// Robot `r`'s agent configuration: the `[agent]` table with the robot's id and start,
    /// the swarm's name, mode and size; `max-robots` and `max-sensors` default to the
    /// file's robots and sensors.
    fn agent_config(&self, here: &str, r: &RobotEntry, swarm_size: usize) -> Result<RawConfig, DeployError> {
        let mut table = self.agent.clone();
        for key in ["id", "start", "swarm", "mode", "swarm-size"] {
            if table.contains_key(key) {
                return Err(entry(here, format!("[agent] sets {key}, which the swarm file decides")));
            }
        }
        // Shared by every robot: a namespace or an absolute robot topic would put every
        // robot on one robot's topics (each gets `/robot_<id>` and relative topics).
        if table.get("ros2").and_then(|t| t.get("namespace")).is_some() {
            return Err(entry(
                here,
                "[agent.ros2] sets namespace, which would be every robot's (each gets /robot_<id>)",
            ));
        }
        for key in ["pose-topic", "cmd-vel-topic"] {
            let topic = table.get("body").and_then(|t| t.get(key)).and_then(toml::Value::as_str);
            if topic.is_some_and(|t| t.starts_with('/')) {
                return Err(entry(
                    here,
                    format!("[agent.body] {key} is absolute: every robot would use it (make it relative)"),
                ));
            }
        }
        table.insert("id".into(), toml::Value::Integer(i64::from(r.id)));
        table.insert("start".into(), toml::Value::Array(r.start.iter().map(|&v| toml::Value::Float(v)).collect()));
        table.insert("swarm".into(), toml::Value::String(self.swarm.clone()));
        table.insert("mode".into(), toml::Value::String(self.mode.to_string()));
        table.insert("swarm-size".into(), toml::Value::Integer(swarm_size as i64));
        table.entry("max-robots").or_insert(toml::Value::Integer(self.robots.len() as i64));
        table.entry("max-sensors").or_insert(toml::Value::Integer(self.sensors.len() as i64));
        let text = toml::to_string(&table).map_err(|e| entry(here, e.to_string()))?;
        RawConfig::from_str(&text).map_err(|e| entry(here, format!("[agent]: {e}")))
    }
}

/// Where a launch keeps its files on a host.
#[derive(Debug, Clone)]
pub struct LaunchPaths {
    /// The binaries (`agent`, `sensor-node`, `sim-harness`).
    pub bin_dir: PathBuf,
    /// Member configs and generated zenoh configs.
    pub state_dir: PathBuf,
}

/// A member's command: program and arguments.
#[derive(Debug, Clone, PartialEq)]
pub struct MemberCommand {
    /// The member.
    pub member: Member,
    /// The program's path.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<String>,
}

impl MemberCommand {
    /// The command as one shell line (arguments quoted where they need it).
    #[must_use]
    pub fn shell_line(&self) -> String {
        let quote = |a: &str| {
            if !a.is_empty() && a.bytes().all(|b| b.is_ascii_alphanumeric() || b"-_./:=,+@%".contains(&b)) {
                a.to_owned()
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        };
        std::iter::once(self.program.display().to_string())
            .chain(self.args.iter().cloned())
            .map(|a| quote(&a))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

impl Deployment {
    /// The members on `host`, router first, then the observer, sensors and robots.
    ///
    /// # Errors
    /// [`DeployError::Entry`] for a host not in the file.
    pub fn members_on(&self, host: &str) -> Result<Vec<&Member>, DeployError> {
        if !self.file.hosts.iter().any(|h| h == host) {
            return Err(entry("--host", format!("{host:?} is not in hosts = {:?}", self.file.hosts)));
        }
        let mut here: Vec<&Member> = self.members.iter().filter(|m| m.host == host).collect();
        here.sort_by_key(|m| m.kind);
        Ok(here)
    }

    /// The names every certificate is made for (the ACL's members).
    #[must_use]
    pub fn member_names(&self) -> Vec<&str> {
        self.members.iter().filter(|m| m.kind != MemberKind::Router).map(|m| m.name.as_str()).collect()
    }

    /// The host names and addresses the members dial the router at (its certificate's).
    #[must_use]
    pub fn router_names(&self) -> Vec<String> {
        (self.file.router.connect.iter())
            .filter_map(|e| {
                let addr = e.split_once('/').map_or(e.as_str(), |(_, a)| a);
                let host = match addr.rsplit_once(':') {
                    Some((h, _)) => h,
                    None => addr,
                };
                let host = host.trim_start_matches('[').trim_end_matches(']');
                (!host.is_empty()).then(|| host.to_owned())
            })
            .collect()
    }

    /// `member`'s command line; its configuration files are in `paths.state_dir` (see
    /// [`Self::write_member_files`]).
    #[must_use]
    pub fn command(&self, member: &Member, paths: &LaunchPaths) -> MemberCommand {
        let state = |file: String| paths.state_dir.join(file).display().to_string();
        let tls = self.file.security == Security::Tls;
        let zenoh_client = |name: &str| {
            let mut a = vec!["--transport".into(), "zenoh".into(), "--zenoh-mode".into(), "client".into()];
            for c in &self.file.router.connect {
                a.extend(["--connect".into(), c.clone()]);
            }
            if tls {
                a.extend(["--zenoh-config".into(), state(format!("{name}.json5"))]);
            }
            a
        };
        let args: Vec<String> = match member.kind {
            MemberKind::Router => {
                let mut a = vec!["router".to_owned()];
                for l in &self.file.router.listen {
                    a.extend(["--listen".into(), l.clone()]);
                }
                // Readings rate-limited to each client (the agents' sensors and rounds),
                // behind the ACL only: on an open bus a stranger's flood would take the
                // budget (`bus_transport::zenoh::RateLimit`).
                if let Some((_, raw)) = self.agents.first().filter(|_| tls) {
                    a.extend(["--swarm".into(), self.file.swarm.clone()]);
                    a.extend(["--sensors".into(), raw.max_sensors.to_string()]);
                    a.extend(["--retarget-period-s".into(), raw.parameters.retarget_period_s.to_string()]);
                }
                if tls {
                    a.extend(["--zenoh-config".into(), state("router.json5".into())]);
                }
                a
            }
            MemberKind::Observer => {
                let o = self.file.observer.as_ref();
                let mut a = vec![
                    "observe".to_owned(),
                    o.map_or_else(String::new, |o| o.scenario.clone()),
                    "--mode".into(),
                    self.file.mode.to_string(),
                    "--duration-s".into(),
                    "31536000".into(),
                    "--out".into(),
                    o.map_or_else(String::new, |o| o.out.display().to_string()),
                    "--swarm".into(),
                    self.file.swarm.clone(),
                ];
                if o.is_some_and(|o| o.publish_light) {
                    a.push("--publish-light".into());
                }
                a.extend(zenoh_client(&member.name));
                a
            }
            MemberKind::Sensor(_) => {
                let mut a = vec!["--config".to_owned(), state(format!("{}.toml", member.name))];
                a.extend(zenoh_client(&member.name));
                a.extend(["--swarm".into(), self.file.swarm.clone()]);
                a
            }
            MemberKind::Robot(_) => {
                let mut a = vec!["--config".to_owned(), state(format!("{}.toml", member.name))];
                a.extend(zenoh_client(&member.name));
                a
            }
        };
        MemberCommand { member: member.clone(), program: paths.bin_dir.join(member.program()), args }
    }

    /// Writes the configuration files of `host`'s members into `state_dir`: each agent's
    /// and sensor's TOML, and with TLS each member's zenoh config (and the router's, with
    /// the ACL), pointing at the certificates.
    ///
    /// # Errors
    /// A file that cannot be written, or a member outside the ACL's table.
    pub fn write_member_files(&self, host: &str, state_dir: &Path) -> anyhow::Result<()> {
        use anyhow::Context;
        std::fs::create_dir_all(state_dir).with_context(|| format!("creating {}", state_dir.display()))?;
        let write = |file: &str, text: &str| {
            let path = state_dir.join(file);
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
        };
        for member in self.members_on(host)? {
            match member.kind {
                MemberKind::Robot(id) => {
                    let (_, raw) = self.agents.iter().find(|(r, _)| r.id == id).context("a robot of the file")?;
                    write(&format!("{}.toml", member.name), &toml::to_string(raw)?)?;
                }
                MemberKind::Sensor(_) => {
                    let (_, table) =
                        self.sensor_configs.iter().find(|(n, _)| *n == member.name).context("a sensor of the file")?;
                    write(&format!("{}.toml", member.name), &toml::to_string(table)?)?;
                }
                MemberKind::Router | MemberKind::Observer => {}
            }
            if self.file.security == Security::Tls {
                let text = match member.kind {
                    MemberKind::Router => {
                        bus_transport::tls::router_config_json5(&self.certificates, &self.swarm, &self.member_names())?
                    }
                    _ => bus_transport::tls::client_config_json5(&self.certificates, &member.name),
                };
                write(&format!("{}.json5", member.name), &text)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_router_rate_limits_the_swarms_readings_to_two_a_round() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy");
        let d = SwarmFile::load(&root.join("paper-swarm.toml")).unwrap().validate(&root).unwrap();
        let router = d.members.iter().find(|m| m.kind == MemberKind::Router).unwrap();
        let paths = LaunchPaths { bin_dir: "bin".into(), state_dir: "state".into() };
        let args = d.command(router, &paths).args.join(" ");
        assert!(args.contains("--swarm paper --sensors 9 --retarget-period-s 0.2"), "{args}");
    }
}

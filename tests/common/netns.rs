//! Several hosts on one machine: network namespaces joined by a bridge (needs root), and
//! a watcher of the swarm's poses from the root namespace.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bus_schema::message::Message;
use bus_schema::topic::{SwarmName, TopicKind};
use bus_transport::transport::Bus;
use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport};

pub fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("run ip");
    assert!(out.status.success(), "ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
}

/// Whether this process may create network namespaces.
pub fn can_make_namespaces() -> bool {
    let probe = format!("cvtprobe{}", std::process::id());
    let ok = Command::new("ip").args(["netns", "add", &probe]).output().is_ok_and(|o| o.status.success());
    if ok {
        let _ = Command::new("ip").args(["netns", "del", &probe]).status();
    }
    ok
}

/// The namespaces and links of one test; removed on drop.
pub struct Hosts {
    tag: String,
    /// `10.<net>.<k>`: the bridge is `.1`, hosts a, b, c are `.2`, `.3`, `.4`, the test `.254`.
    pub subnet: String,
}

impl Hosts {
    pub const HOSTS: [&'static str; 3] = ["a", "b", "c"];

    /// Namespaces named after this process, on the subnet `10.<net>.<pid % 250 + 1>.0/24`
    /// (each test its own `net`: the root namespace routes every test's subnet).
    pub fn new(net: u8) -> Self {
        let pid = std::process::id();
        let tag = format!("cvt{}", pid % 100_000);
        let subnet = format!("10.{net}.{}", pid % 250 + 1);
        let hosts = Hosts { tag, subnet };
        let r = hosts.ns("r");
        ip(&["netns", "add", &r]);
        ip(&["-n", &r, "link", "set", "lo", "up"]);
        ip(&["-n", &r, "link", "add", "br0", "type", "bridge"]);
        ip(&["-n", &r, "addr", "add", &format!("{}.1/24", hosts.subnet), "dev", "br0"]);
        ip(&["-n", &r, "link", "set", "br0", "up"]);
        for (k, h) in Self::HOSTS.iter().enumerate() {
            let ns = hosts.ns(h);
            ip(&["netns", "add", &ns]);
            ip(&["-n", &ns, "link", "set", "lo", "up"]);
            let (inner, outer) = (hosts.veth(h), format!("{}p{h}", hosts.tag));
            ip(&["link", "add", &inner, "netns", &ns, "type", "veth", "peer", "name", &outer, "netns", &r]);
            ip(&["-n", &ns, "addr", "add", &format!("{}.{}/24", hosts.subnet, k + 2), "dev", &inner]);
            ip(&["-n", &ns, "link", "set", &inner, "up"]);
            ip(&["-n", &r, "link", "set", &outer, "master", "br0"]);
            ip(&["-n", &r, "link", "set", &outer, "up"]);
        }
        // The test process's own link, from the root namespace.
        let (inner, outer) = (format!("{}t", hosts.tag), format!("{}pt", hosts.tag));
        ip(&["link", "add", &inner, "type", "veth", "peer", "name", &outer, "netns", &r]);
        ip(&["addr", "add", &format!("{}.254/24", hosts.subnet), "dev", &inner]);
        ip(&["link", "set", &inner, "up"]);
        ip(&["-n", &r, "link", "set", &outer, "master", "br0"]);
        ip(&["-n", &r, "link", "set", &outer, "up"]);
        hosts
    }

    pub fn ns(&self, host: &str) -> String {
        format!("{}{host}", self.tag)
    }

    fn veth(&self, host: &str) -> String {
        format!("{}v{host}", self.tag)
    }

    pub fn router(&self) -> String {
        format!("tcp/{}.1:7447", self.subnet)
    }

    /// `program args` inside host `host`'s namespace, output to `log`.
    pub fn spawn(&self, host: &str, program: &Path, args: &[String], log: &Path) -> super::Proc {
        let log_file = std::fs::File::create(log).expect("log file");
        let child = Command::new("ip")
            .args(["netns", "exec", &self.ns(host)])
            .arg(program)
            .args(args)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(log_file)
            .spawn()
            .expect("spawn in namespace");
        super::Proc(child)
    }

    pub fn set_link(&self, host: &str, up: bool) {
        ip(&["-n", &self.ns(host), "link", "set", &self.veth(host), if up { "up" } else { "down" }]);
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace kills nothing, but removes its links (and their peers).
        let _ = Command::new("ip").args(["link", "del", &format!("{}t", self.tag)]).status();
        for h in ["a", "b", "c", "r"] {
            let _ = Command::new("ip").args(["netns", "del", &self.ns(h)]).status();
        }
    }
}

/// Robot id -> (latest sequence, when it arrived), as the test sees the bus.
pub struct Watch {
    bus: Bus<ZenohTransport>,
    /// Robot id -> (latest stamp, when it arrived, where).
    pub latest: std::collections::BTreeMap<u32, (u64, Instant, [f64; 2])>,
}

impl Watch {
    /// A client of `router` hearing robots 0..4 (`zenoh_config`: its TLS config, if any).
    pub fn new(router: &str, swarm: &SwarmName, zenoh_config: Option<std::path::PathBuf>) -> Self {
        let t = ZenohTransport::new(&ZenohConfig {
            mode: ZenohMode::Client,
            connect: vec![router.to_owned()],
            config_file: zenoh_config,
            ..ZenohConfig::default()
        })
        .expect("the test's zenoh client");
        let mut bus = Bus::new(swarm.clone(), t);
        for id in 0..4 {
            bus.subscribe(TopicKind::Robot { robot_id: id }).expect("subscribe");
        }
        Watch { bus, latest: Default::default() }
    }

    /// Receives until `done` holds or `within` passes (then fails, saying `what`).
    pub fn until(&mut self, what: &str, within: Duration, mut done: impl FnMut(&Self) -> bool) {
        let end = Instant::now() + within;
        let mut heard = Vec::new();
        while !done(self) {
            assert!(Instant::now() < end, "{what}: not within {within:?}; latest {:?}", self.seqs());
            heard.clear();
            self.bus.receive(Duration::from_millis(50), &mut heard).expect("receive");
            for r in &heard {
                if let Message::Pose(p) = &r.message {
                    self.latest.insert(p.robot_id, (p.stamp.value(), Instant::now(), p.position));
                }
            }
        }
    }

    pub fn seq(&self, id: u32) -> u64 {
        self.latest.get(&id).map_or(0, |l| l.0)
    }

    pub fn silent_for(&self, id: u32) -> Duration {
        self.latest.get(&id).map_or(Duration::MAX, |l| l.1.elapsed())
    }

    pub fn seqs(&self) -> Vec<(u32, u64)> {
        self.latest.iter().map(|(&id, l)| (id, l.0)).collect()
    }
}

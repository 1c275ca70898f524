//! Multi-process runs: one `agent` process per robot and one `sensor-node` per sensor on a
//! real bus (iceoryx2 or zenoh), the harness playing the light and observing the bus.
//!
//! [`run`] spawns the children, publishes [`bus_schema::Message::LightTruth`] on the light
//! topic (moving per the scenario's [`crate::light::LightPath::state_at`]), subscribes to
//! every robot's and every sensor's topic, screens what it hears exactly as the agents do,
//! and when the agents have finished (or on a stop request) writes the same records as an
//! in-process run, rebuilt from the observed poses ([`reconstruct()`]).
//!
//! The scenario's `[[events]]` are played on real processes. A robot that dies is killed
//! with SIGKILL (no clean stop, no report) once the scenario time reaches its death (sync:
//! once the last round it is part of is complete), and is out of the snapshots from then;
//! a joiner's process is started at its join time and counts from its first pose heard.
//! `multiprocess.json` lists the events as played.
//!
//! Light time: sync runs publish the light at `k * retarget-period-s` for the latest round
//! `k` complete (body time, so `as-fast-as-possible` runs see the light move at body
//! speed); async runs publish it at the wall time since the agents started.
//!
//! Children: every child is started with `--exit-with-parent` (it asks the kernel for
//! `PR_SET_PDEATHSIG = SIGKILL` first thing), so none outlives the harness even if it is
//! killed with SIGKILL; [`children::ChildGuard`] kills
//! and reaps on drop. Each run has its own swarm name and iceoryx2 prefix (pid and clock),
//! and over zenoh its own router on a loopback port chosen at run time. The children's
//! configurations and logs go to `<out>/children/`.
//!
//! # Layout
//! - [`children`]: binaries, spawning, reaping, crash leftovers, open-file limits.
//! - [`observer`]: what the harness hears (screened), and the light it plays.
//! - [`mod@reconstruct`]: rebuilding the records, the roster, round completeness, latencies.
//! - [`facts`]: what `multiprocess.json` holds.

pub mod children;
pub mod facts;
pub mod observer;
pub mod reconstruct;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};

use agent_report::ProcessReport;
use anyhow::Context;
use bus_schema::topic::{SwarmName, TopicKind};
use bus_transport::backend::{BackendConfig, open_transport};
use bus_transport::clock;
use bus_transport::transport::{Bus, Received, Transport};
use robot::node::screen::RoundCeiling;

use crate::report::{Summary, write_atomically};
use crate::scenario::{Scenario, default_peer_timeout_s};
use crate::sim::{Mode, Simulation};
use children::{
    ChildGuard, Prepared, cpu_s, ensure_ipc_file_limit, exit_text, locate_binaries, remove_dead_runs, run_swarm_name,
};
use facts::{PlayedEvent, RunFacts};
use observer::{LightPlayer, Observations, SLICE, readings_by_sensor};
use reconstruct::{
    CompleteRounds, ReportedRound, Roster, barrier_latencies, quantile, reconstruct, reported_rounds,
    robot_round_times, sync_round_latencies,
};

/// The bus a multi-process run uses: [`TransportKind::Ipc`] (iceoryx2) or
/// [`TransportKind::Zenoh`] (loopback through a router the harness hosts).
pub use bus_transport::backend::TransportKind;
/// The agents' sync pacing (async is always real time).
pub use robot::config::Pacing;

/// Settings of a multi-process run.
#[derive(Debug, Clone)]
pub struct Options {
    /// The bus.
    pub backend: TransportKind,
    /// Coordination mode.
    pub mode: Mode,
    /// Sync pacing (ignored in async mode, which is always real time).
    pub pacing: Pacing,
    /// Where `agent` and `sensor-node` are (default: next to this executable, or
    /// `CVT_BIN_DIR`).
    pub bin_dir: Option<PathBuf>,
    /// Readings per second of every sensor-node (default [`default_sensor_rate_hz`]).
    pub sensor_rate_hz: Option<f64>,
    /// Zenoh runs: mutual TLS with the ACL (default), or plain TCP.
    pub zenoh_security: ZenohSecurity,
    /// iceoryx2 runs: iceoryx2's directory for the run's files (default [`ipc_run_root`]).
    pub ipc_root: Option<PathBuf>,
    /// iceoryx2 runs: every process yields the CPU once before a receive sleeps
    /// (`IpcConfig::yield_before_blocking`, on unless `--ipc-no-yield`).
    pub ipc_yield: bool,
}

/// iceoryx2's directory for a run's files when none is given: iceoryx2's own (`None`)
/// when it is on a tmpfs, else [`bus_transport::ipc::TMPFS_ROOT`] when `/dev/shm` is a
/// tmpfs. iceoryx2 keeps a file there for every port, service tag and event socket (about
/// a hundred an agent), and on a disk creating them slows a crowded start (how much:
/// docs/performance.md). Its children get it as `--ipc-root`, so they share it.
#[must_use]
pub fn ipc_run_root() -> Option<PathBuf> {
    use bus_transport::ipc::{TMPFS_ROOT, root_dir_on_tmpfs};
    let tmpfs = Path::new(TMPFS_ROOT);
    (root_dir_on_tmpfs(None) == Some(false) && root_dir_on_tmpfs(Some(tmpfs)) == Some(true)).then(|| tmpfs.to_owned())
}

/// Longest wait for children to stop after SIGTERM before they are killed.
const STOP_GRACE_S: f64 = 3.0;

/// How often the observing harness looks whether its children still run, seconds.
const CHILD_POLL_S: f64 = 0.05;

/// Agent processes a core up to which a run keeps the scenario's default peer timeout;
/// above, the timeout grows in proportion ([`shared_host_peer_timeout_s`]).
pub const AGENTS_PER_CORE_AT_DEFAULT_TIMEOUT: f64 = 25.0;

/// The peer timeout of `agents` agent processes sharing `cores` cores, for a scenario that
/// gives none, seconds: [`default_peer_timeout_s`] times the host's [`crowding`]. A frame
/// waits for the processes ahead of it on the cores (its sender's, the router's and its
/// receiver's), so the longest gap between a robot's heartbeats as its neighbours hear
/// them grows with the processes a core, and a shorter timeout drops live robots as
/// silent. On 2 cores over Zenoh, 300 agents with 2 s dropped 9,066 live members and
/// ended up to 2.3 mm from the in-process run; with 6 s they dropped 104 and ended where
/// it ends, with 8 s they dropped none (docs/performance.md). Heartbeats come every
/// quarter timeout, so a crowded host also carries fewer of them.
#[must_use]
pub fn shared_host_peer_timeout_s(agents: usize, cores: usize) -> f64 {
    default_peer_timeout_s() * crowding(agents, cores)
}

/// How many times longer than on a host of its own a frame or a round may take with
/// `agents` agent processes on `cores` cores: the agents a core over
/// [`AGENTS_PER_CORE_AT_DEFAULT_TIMEOUT`], at least 1. It stretches the peer timeout and
/// the run's watchdog.
#[must_use]
pub fn crowding(agents: usize, cores: usize) -> f64 {
    let per_core = agents as f64 / cores.max(1) as f64;
    (per_core / AGENTS_PER_CORE_AT_DEFAULT_TIMEOUT).max(1.0)
}

/// The zenoh link lease of `agents` agent processes sharing `cores` cores, seconds:
/// zenoh's default ([`bus_transport::zenoh::DEFAULT_LEASE_S`]) times the host's
/// [`crowding`]. Keep-alives wait on the cores as heartbeats do, and the router cuts off a
/// session it has not heard from within the lease: 500 agents over Zenoh on 2 cores had
/// 28-106 sessions closed and reopened a run (each one's subscriptions declared again,
/// its frames in flight lost), none with 100 s.
#[must_use]
pub fn shared_host_lease_s(agents: usize, cores: usize) -> f64 {
    bus_transport::zenoh::DEFAULT_LEASE_S * crowding(agents, cores)
}

/// `scenario` as run by `cores` cores, every robot its own process: a scenario without
/// `[sync] peer-timeout-s` gets [`shared_host_peer_timeout_s`].
#[must_use]
pub fn on_shared_host(scenario: &Scenario, cores: usize) -> Scenario {
    let mut s = scenario.clone();
    s.file.sync.peer_timeout_s.get_or_insert_with(|| shared_host_peer_timeout_s(scenario.robots.len(), cores));
    s
}

/// A run's sensor rate unless told, readings per second: over iceoryx2 five times a
/// deployed sensor's default (polled readings wake nobody, and rounds run as fast as
/// possible get fresh ones); over Zenoh [`bus_transport::zenoh::readings_hz`], what a
/// robot takes. A router could thin faster sensors to that, but
/// its budget per key goes to whoever publishes first: on a bus without the ACL a
/// stranger's flood took it and the sensors' ids (`tests/stranger.rs`); sent whole,
/// 50 Hz readings to 200 robots are most of the router's work (docs/performance.md).
#[must_use]
pub fn default_sensor_rate_hz(transport: TransportKind, retarget_period_s: f64) -> f64 {
    match transport {
        TransportKind::Zenoh => bus_transport::zenoh::readings_hz(retarget_period_s),
        TransportKind::Ipc | TransportKind::Mem => 5.0 * sensor::config::DEFAULT_RATE_HZ,
    }
}

/// The stop of a run whose agents all ran to their end.
const AGENTS_FINISHED: &str = "agents finished";

/// Who may speak on a multi-process Zenoh run's bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ZenohSecurity {
    /// Mutual TLS over QUIC with the per-member access-control list (default): the
    /// harness makes a CA and one certificate per member for the run ([`bus_transport::tls`]); each
    /// child connects with its own, and the router lets it speak only on its own topics.
    #[default]
    MutualTls,
    /// Plain TCP on loopback, no identities: any process on the host can publish as any
    /// member (see `docs/robustness.md`, "Trust model"). For tools that hold no
    /// certificate, e.g. the Python subscriber example.
    None,
}

/// A `--zenoh-security` value that is neither `tls` nor `none`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown zenoh security {0:?}: expected tls or none")]
pub struct ZenohSecurityParseError(String);

impl std::str::FromStr for ZenohSecurity {
    type Err = ZenohSecurityParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tls" => Ok(Self::MutualTls),
            "none" => Ok(Self::None),
            other => Err(ZenohSecurityParseError(other.to_owned())),
        }
    }
}

/// The bus of a run: the observer's endpoint (over zenoh, the router's session), the transport
/// flags every child gets, and each member's own credentials (mutual TLS).
struct RunBus {
    bus: Bus<Box<dyn Transport>>,
    router_endpoint: Option<String>,
    child_args: Vec<String>,
    prefix: String,
    /// The run's certificates and configs; the directory goes with the run.
    credentials: Option<(tempfile::TempDir, bus_transport::tls::SwarmCredentials)>,
}

impl RunBus {
    /// The transport flags of the child named `member` (`robot-<id>`, `sensor-<id>`).
    fn args_of(&self, member: &str) -> Vec<std::ffi::OsString> {
        let mut args: Vec<std::ffi::OsString> = self.child_args.iter().map(Into::into).collect();
        if let Some((_, c)) = &self.credentials {
            args.push("--zenoh-config".into());
            args.push(c.member_config(member).into());
        }
        args
    }
}

/// The members of a run by the ACL's names: every robot, then every sensor (the observer
/// is the router's own session).
fn run_members(robots: usize, sensors: usize) -> Vec<String> {
    (0..robots).map(|i| format!("robot-{i}")).chain((0..sensors).map(|j| format!("sensor-{j}"))).collect()
}

/// How a run's bus is set up: the backend and, for it, the settings the run chose.
struct BusPlan<'a> {
    backend: TransportKind,
    security: ZenohSecurity,
    /// The zenoh link lease, seconds.
    lease_s: f64,
    /// iceoryx2's directory (`None`: iceoryx2's own).
    ipc_root: Option<&'a Path>,
    /// iceoryx2: yield before a receive sleeps.
    ipc_yield: bool,
}

fn open_run_bus(
    plan: &BusPlan<'_>,
    swarm: &SwarmName,
    members: &[String],
    swarm_size: usize,
    (sensors, sensor_rate_hz, retarget_period_s): (usize, f64, f64),
) -> anyhow::Result<RunBus> {
    let BusPlan { backend, security, lease_s, ipc_root, ipc_yield } = *plan;
    let swarm_text = swarm.as_str().to_owned();
    let prefix = format!("{swarm_text}_");
    match backend {
        TransportKind::Ipc => {
            bus_transport::ipc::quiet_logs();
            let mut c = bus_transport::ipc::IpcConfig::new(swarm_size);
            c.prefix = Some(prefix.clone());
            c.root = ipc_root.map(Path::to_owned);
            c.node_name = "harness".into();
            c.yield_before_blocking = ipc_yield;
            let root_args = ipc_root.map(|r| ["--ipc-root".to_owned(), r.to_string_lossy().into_owned()]);
            let child_args = ["--transport", "ipc", "--swarm", &swarm_text, "--swarm-size", &swarm_size.to_string()]
                .into_iter()
                .map(str::to_owned)
                .chain(["--ipc-prefix".to_owned(), prefix.clone()])
                .chain(root_args.into_iter().flatten())
                .chain((!ipc_yield).then(|| "--ipc-no-yield".to_owned()))
                .collect();
            let transport = open_transport(&BackendConfig::Ipc(c)).context("opening the observer's transport")?;
            Ok(RunBus {
                bus: Bus::new(swarm.clone(), transport),
                router_endpoint: None,
                child_args,
                prefix,
                credentials: None,
            })
        }
        TransportKind::Zenoh => {
            use bus_transport::zenoh::{ZenohConfig, ZenohMode, ZenohTransport, readings_rate_limits};
            let port = bus_transport::backend::free_loopback_port().context("choosing a loopback port")?;
            let mut credentials = None;
            let (listen, endpoint, router_file) = match security {
                ZenohSecurity::MutualTls => {
                    let dir = tempfile::Builder::new()
                        .prefix("cvt-tls-")
                        .tempdir()
                        .context("a directory for the run's certificates")?;
                    let names: Vec<&str> = members.iter().map(String::as_str).collect();
                    let c = bus_transport::tls::SwarmCredentials::create(dir.path(), swarm, &names)
                        .context("making the run's certificates")?;
                    let file = c.router_config();
                    credentials = Some((dir, c));
                    // QUIC, not `tls/`: zenoh-link-tls 1.10 reads and writes one rustls
                    // connection from two tasks at once (eclipse-zenoh/zenoh#2557), and
                    // under load a process crashes (SIGSEGV in its `tx-0` thread; seen
                    // here). QUIC's send and receive streams are separate objects; it
                    // takes the same certificates, mutual authentication and ACL.
                    (format!("quic/127.0.0.1:{port}"), format!("quic/localhost:{port}"), Some(file))
                }
                ZenohSecurity::None => {
                    let e = format!("tcp/127.0.0.1:{port}");
                    (e.clone(), e, None)
                }
            };
            // The observer is the router's own session: it hears every member without a
            // link of its own (no queue between the router and the records to drop
            // frames from when the host is busy) and plays the light from it.
            // The records get every reading: the observer is inside the router. Sensors
            // faster than a robot takes readings are thinned for the robots, behind the
            // access-control list only: the limit is a budget per key and client, spent
            // by whoever publishes on the key first in each period, and on an open bus a
            // stranger flooding a sensor's key crowded the sensor out and took its id
            // (`tests/stranger.rs`). A limit at the sensors' own rate would drop the
            // readings that arrive a little early.
            let faster = sensor_rate_hz > bus_transport::zenoh::readings_hz(retarget_period_s);
            let rate_limits = match security {
                ZenohSecurity::MutualTls if faster => readings_rate_limits(swarm, sensors as u32, retarget_period_s),
                ZenohSecurity::MutualTls | ZenohSecurity::None => Vec::new(),
            };
            let router = ZenohTransport::new(&ZenohConfig {
                mode: ZenohMode::Router,
                listen: vec![listen],
                config_file: router_file,
                rate_limits,
                // Every member may be opening its session at once.
                accept_pending: Some(swarm_size),
                lease_s: Some(lease_s),
                ..ZenohConfig::default()
            })
            .context("starting the zenoh router")?;
            let lease = lease_s.to_string();
            let child_args = ["--transport", "zenoh", "--swarm", &swarm_text, "--zenoh-mode", "client"]
                .into_iter()
                .chain(["--connect", &endpoint, "--zenoh-lease-s", &lease])
                .map(str::to_owned)
                .collect();
            Ok(RunBus {
                bus: Bus::new(swarm.clone(), Box::new(router)),
                router_endpoint: Some(endpoint),
                child_args,
                prefix,
                credentials,
            })
        }
        TransportKind::Mem => anyhow::bail!("a multi-process run needs --transport ipc or zenoh"),
    }
}

/// Runs `scenario` as separate processes and writes `summary.json`, `trace.csv`,
/// `rounds.csv` and `multiprocess.json` into `out`. `stop` (set by a SIGINT/SIGTERM
/// handler) ends the run early with `partial: true`.
///
/// # Errors
/// Missing binaries, transport start-up, spawn and I/O errors.
pub fn run(
    scenario: &Scenario,
    opts: &Options,
    out: &Path,
    stop: &AtomicBool,
) -> anyhow::Result<(Summary, RunFacts, Simulation)> {
    let (agent_bin, sensor_bin) = locate_binaries(opts.bin_dir.as_deref())?;
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let scenario = &on_shared_host(scenario, cores);
    tracing::info!(peer_timeout_s = scenario.peer_timeout_s(), cores, "agents' sync peer timeout");
    let mut stale_files_removed = 0;
    let mut ipc_dir_on_tmpfs = None;
    let ipc_root = (opts.backend == TransportKind::Ipc).then(|| opts.ipc_root.clone().or_else(ipc_run_root)).flatten();
    let mut ipc_dir = None;
    if opts.backend == TransportKind::Ipc {
        let dir = bus_transport::ipc::configured_root(ipc_root.as_deref());
        tracing::info!(dir = %dir.display(), "iceoryx2's directory");
        ipc_dir_on_tmpfs = bus_transport::ipc::root_dir_on_tmpfs(ipc_root.as_deref());
        if ipc_dir_on_tmpfs == Some(false) && crowding(scenario.robots.len(), cores) > 1.0 {
            tracing::warn!(
                dir = %dir.display(),
                "iceoryx2's directory is not on a tmpfs: each subscription creates files there, and hundreds of \
                 agents start up to twice as slowly; give one with --ipc-root (docs/deploying.md, iceoryx2 host \
                 requirements)"
            );
        }
        ipc_dir = Some(dir);
        ensure_ipc_file_limit(scenario.robots.len(), scenario.sensors.len())?;
        stale_files_removed = remove_dead_runs(ipc_root.as_deref());
        if stale_files_removed > 0 {
            tracing::info!(files = stale_files_removed, "removed the shared memory of crashed runs");
        }
    }
    let children_dir = out.join("children");
    std::fs::create_dir_all(&children_dir).with_context(|| format!("creating {}", children_dir.display()))?;
    let wall = clock::Monotonic::start();
    let (n, m) = (scenario.robots.len(), scenario.sensors.len());
    let swarm_text = run_swarm_name();
    let swarm = SwarmName::new(&swarm_text).context("swarm name")?;
    let swarm_size = n + m + 4;
    let members = run_members(n, m);
    let period = scenario.file.parameters.retarget_period_s;
    let sensor_rate_hz = opts.sensor_rate_hz.unwrap_or_else(|| default_sensor_rate_hz(opts.backend, period));
    let readings = (m, sensor_rate_hz, period);
    let lease_s = shared_host_lease_s(n, cores);
    let plan = BusPlan {
        backend: opts.backend,
        security: opts.zenoh_security,
        lease_s,
        ipc_root: ipc_root.as_deref(),
        ipc_yield: opts.ipc_yield,
    };
    let run_bus = open_run_bus(&plan, &swarm, &members, swarm_size, readings)?;
    // In `members`' order: robots 0..n, then sensors.
    let member_args: Vec<Vec<std::ffi::OsString>> = members.iter().map(|name| run_bus.args_of(name)).collect();
    let RunBus { mut bus, router_endpoint, prefix, credentials, .. } = run_bus;
    for robot_id in 0..n as u32 {
        bus.subscribe(TopicKind::Robot { robot_id })?;
    }
    for sensor_id in 0..m as u32 {
        bus.subscribe(TopicKind::Sensor { sensor_id })?;
    }
    bus.advertise(TopicKind::Light)?;

    // Generous: start-up plus the run (real time) plus slack for a loaded host, longer on a
    // crowded one (500 agents on 2 cores run a round of the swarm in seconds).
    let watchdog_s = 60.0 + 4.0 * scenario.file.duration_s * crowding(n, cores);
    let mut light = LightPlayer::start(&mut bus, scenario, opts.mode)?;

    // Sensors first (they need the light), then the agents (they wait for readings).
    let mut sensors: Vec<ChildGuard> = Vec::with_capacity(m);
    let sp = &scenario.file.sensors;
    for (k, q) in scenario.sensors.iter().enumerate() {
        let mut cmd = Command::new(&sensor_bin);
        cmd.args(["--id", &k.to_string(), "--position", &q.x.to_string(), &q.y.to_string()])
            .args(["--rate-hz", &sensor_rate_hz.to_string(), "--source", "simulated"])
            .args(["--noise-std", &sp.noise_std.to_string(), "--ambient", &sp.ambient.to_string()])
            .args(["--seed", &scenario.file.seed.to_string(), "--duration-s", &(watchdog_s + 30.0).to_string()])
            .args(&member_args[n + k]);
        let name = format!("sensor-{k}");
        sensors.push(Prepared::new(name, cmd, &children_dir)?.spawn()?);
    }
    // Robot `i`'s process, ready to spawn: it waits to know `quorum` robots (itself
    // included) and runs to the end.
    let agent_command = |i: usize, quorum: usize| -> anyhow::Result<Prepared> {
        let mut cfg = scenario.agent_config(i as u32, opts.mode, opts.pacing, quorum);
        cfg.swarm.clone_from(&swarm_text);
        cfg.swarm_size = swarm_size;
        let path = children_dir.join(format!("agent-{i}.toml"));
        // An input the child reads at once, not a record: no sync to disk.
        std::fs::write(&path, toml::to_string(&cfg).context("agent config TOML")?)
            .with_context(|| format!("writing {}", path.display()))?;
        let mut cmd = Command::new(&agent_bin);
        cmd.arg("--config").arg(&path).args(&member_args[i]);
        Prepared::new(format!("agent-{i}"), cmd, &children_dir)
    };
    // The robots of the start; joiners are started, and the dying killed, as the run's
    // scenario time reaches their events (sync: the newest complete round's time).
    let mut agents: Vec<ChildGuard> = Vec::with_capacity(n);
    let mut agent_ids: Vec<usize> = Vec::with_capacity(n);
    let is_initial = |i: usize| !scenario.lifetimes[i].joins_mid_run();
    let initial: Vec<usize> = (0..n).filter(|&i| is_initial(i)).collect();
    // Every file first, then the spawns back to back: agents already up compete with the
    // harness for the cores.
    let prepared = initial.iter().map(|&i| agent_command(i, initial.len())).collect::<anyhow::Result<Vec<_>>>()?;
    let spawning = clock::Monotonic::start();
    for (p, &i) in prepared.into_iter().zip(&initial) {
        agents.push(p.spawn()?);
        agent_ids.push(i);
    }
    if opts.mode == Mode::Sync
        && opts.pacing == Pacing::AsFastAsPossible
        && scenario.lifetimes.iter().any(|l| l.joins_mid_run())
    {
        tracing::warn!(
            "sync as fast as possible: a joiner enters when its process is up, many rounds after its \
             join time; `--pacing real-time` keeps the join near its time"
        );
    }
    let mut killed = vec![false; n];
    let mut played: Vec<PlayedEvent> = Vec::new();
    let mut joiners_stopped = false;
    let spawn_s = spawning.now_s();
    let started = clock::Monotonic::start();
    // The observer takes sync rounds up to one past the run's last.
    let ceiling = match opts.mode {
        Mode::Sync => RoundCeiling(scenario.sync_rounds() + 1),
        Mode::Async => RoundCeiling(u64::MAX),
    };

    // Observe until every agent has exited, a stop request, or the watchdog.
    let mut obs = Observations::new(scenario, opts.mode);
    let mut heard: Vec<Received> = Vec::new();
    let mut rounds = CompleteRounds::new(scenario);
    let mut next_child_poll_s = 0.0;
    let stop_reason = loop {
        if stop.load(Ordering::SeqCst) {
            break "signal".to_owned();
        }
        let now = started.now_s();
        if now > watchdog_s {
            break format!("watchdog ({watchdog_s} s)");
        }
        // Scenario events. Sync: a robot dies once the last round it is part of is
        // complete, and joins once the swarm's round reaches its time.
        let (t_now, t_last) = match opts.mode {
            Mode::Sync => (rounds.latest as f64 * period, (rounds.latest + 1) as f64 * period),
            Mode::Async => (now, now),
        };
        let event = |i: usize, kind: &str, at_s| PlayedEvent {
            robot: i as u32,
            kind: kind.to_owned(),
            at_s,
            played_at_s: t_now,
            wall_s: now,
        };
        for (i, life) in scenario.lifetimes.iter().enumerate() {
            if let Some(d) = life.dies_at_s
                && !killed[i]
                && t_last + 1e-9 >= d
                && let Some(k) = agent_ids.iter().position(|&a| a == i)
            {
                agents[k].kill();
                killed[i] = true;
                played.push(event(i, "dies", d));
                tracing::info!(robot = i, at_s = d, "killed (the scenario's death)");
            }
        }
        // Joins after every death of this instant, so a joiner's start quorum counts only
        // the robots still running.
        for (i, life) in scenario.lifetimes.iter().enumerate() {
            if life.joins_mid_run() && !agent_ids.contains(&i) && t_now + 1e-9 >= life.joins_at_s {
                // It waits to know every robot running (and itself) before computing.
                let quorum = agent_ids.iter().filter(|&&a| !killed[a]).count() + 1;
                agents.push(agent_command(i, quorum)?.spawn()?);
                agent_ids.push(i);
                played.push(event(i, "joins", life.joins_at_s));
                tracing::info!(robot = i, at_s = life.joins_at_s, "started (the scenario's join)");
            }
        }
        light.tick(&mut bus, scenario, &rounds, now)?;
        heard.clear();
        bus.receive(SLICE, &mut heard)?;
        let before = obs.poses.len();
        obs.record(&heard, started.now_s(), ceiling);
        rounds.add(&obs.poses[before..]);
        // A look at every child is a `waitpid` each: at most every CHILD_POLL_S, not at
        // every frame (500 children, thousands of frames a second: a tenth of a core).
        if started.now_s() < next_child_poll_s {
            continue;
        }
        next_child_poll_s = started.now_s() + CHILD_POLL_S;
        let (mut running, mut initial_running) = (0, 0);
        for (a, &i) in agents.iter_mut().zip(&agent_ids) {
            if a.poll()?.is_none() {
                running += 1;
                initial_running += usize::from(is_initial(i));
            }
        }
        // Joiners end with the robots of the start that did not die (a joiner that
        // entered late would run its last rounds alone).
        let initial_survive = initial.iter().any(|&i| !killed[i]);
        if initial_survive && initial_running == 0 && running > 0 && !joiners_stopped {
            for (a, i) in agents.iter_mut().zip(&agent_ids) {
                if !is_initial(*i) {
                    a.terminate();
                }
            }
            joiners_stopped = true;
        }
        if running == 0 {
            // An agent the scenario did not kill that failed (a crash, a SIGKILL from
            // outside) ends the run with that said: its records stop where it did.
            let failed: Vec<String> = agents
                .iter()
                .zip(&agent_ids)
                .filter(|(a, i)| !killed[**i] && !a.status().is_some_and(|s| s.success()))
                .map(|(a, _)| format!("{} ({})", a.name(), exit_text(a.status())))
                .collect();
            if failed.is_empty() {
                break AGENTS_FINISHED.to_owned();
            }
            break format!("{} of the agents failed: {}", failed.len(), failed.join(", "));
        }
    };
    let partial = stop_reason != AGENTS_FINISHED;
    // Stop whatever still runs: agents first (a clean stop prints their report), then
    // the sensors; keep observing meanwhile.
    let stop_children = |children: &mut [ChildGuard], bus: &mut Bus<Box<dyn Transport>>, obs: &mut Observations| {
        for c in children.iter_mut() {
            c.terminate();
        }
        let end = started.now_s() + STOP_GRACE_S;
        let mut heard = Vec::new();
        loop {
            let mut running = 0;
            for c in children.iter_mut() {
                if c.poll()?.is_none() {
                    running += 1;
                }
            }
            if running == 0 || started.now_s() > end {
                return anyhow::Ok(());
            }
            heard.clear();
            bus.receive(SLICE, &mut heard)?;
            obs.record(&heard, started.now_s(), ceiling);
        }
    };
    stop_children(&mut agents, &mut bus, &mut obs)?;
    // Frames still in flight.
    heard.clear();
    bus.receive(SLICE, &mut heard)?;
    obs.record(&heard, started.now_s(), ceiling);
    stop_children(&mut sensors, &mut bus, &mut obs)?;

    let mut reports: Vec<ProcessReport> = Vec::new();
    let mut exits = Vec::new();
    for (a, &i) in agents.iter_mut().zip(&agent_ids) {
        let text = a.finish();
        if killed[i] {
            exits.push((a.name().to_owned(), format!("{} (killed: the scenario's death)", exit_text(a.status()))));
            continue;
        }
        exits.push((a.name().to_owned(), exit_text(a.status())));
        match text.lines().rev().find(|l| l.trim_start().starts_with('{')) {
            Some(line) => match serde_json::from_str::<ProcessReport>(line) {
                Ok(r) => {
                    // Kept as the agent wrote it: `children/agent-<id>.report.json`.
                    let path = children_dir.join(format!("{}.report.json", a.name()));
                    if let Err(e) = crate::report::write_atomically(&path, line.as_bytes()) {
                        tracing::warn!(agent = a.name(), error = %e, "could not keep the report");
                    }
                    reports.push(r);
                }
                Err(e) => tracing::warn!(agent = a.name(), error = %e, "unreadable report"),
            },
            None => tracing::warn!(agent = a.name(), "no report on stdout"),
        }
    }
    for s in &mut sensors {
        s.finish();
        exits.push((s.name().to_owned(), exit_text(s.status())));
    }
    let all_ok = agents
        .iter()
        .zip(&agent_ids)
        .filter(|(_, i)| !killed[**i])
        .map(|(a, _)| a)
        .chain(sensors.iter())
        .all(|c| c.status().is_some_and(|s| s.success()));
    let reports_expected = agent_ids.iter().filter(|&&i| !killed[i]).count();
    drop(agents);
    drop(sensors);
    let children_cpu_s = cpu_s(libc::RUSAGE_CHILDREN);
    let harness_cpu_s = cpu_s(libc::RUSAGE_SELF);
    let observer_bus = bus.stats();
    drop(bus);
    drop(credentials);
    if opts.backend == TransportKind::Ipc {
        let _ = bus_transport::ipc::remove_prefix_leftovers_with(&prefix, ipc_root.as_deref());
    }

    let sim = reconstruct(scenario, opts.mode, &obs)?;
    let agent_frames_sent: u64 = reports.iter().map(|r| r.bus.transport.frames_sent).sum();
    let agent_bytes_sent: u64 = reports.iter().map(|r| r.bus.transport.bytes_sent).sum();
    let wall_s = wall.now_s();
    let mut summary = Summary::of(scenario, opts.mode, &sim, wall_s);
    summary.transport = opts.backend.as_str().into();
    summary.messages_sent = agent_frames_sent + obs.readings.len() as u64;
    summary.bytes_sent = agent_bytes_sent + obs.reading_bytes;
    summary.rejections = reports.iter().map(|r| r.node.core).fold(robot::core::Rejections::default(), |a, b| a + b);
    summary.refusals = reports.iter().map(|r| r.node.refused).fold(obs.refusals(), |a, b| a + b);
    summary.malformed_frames = reports.iter().map(|r| r.bus.malformed.total()).sum();
    summary.misrouted_frames = reports.iter().map(|r| r.bus.misrouted).sum();
    summary.partial = partial || reports.len() < reports_expected;
    if let Some(r) = reports.iter().min_by_key(|r| r.node.id)
        && let Some(e) = r.node.light_estimate
    {
        summary.light_estimate_final = Some(e);
    }
    let (latencies, spans, paces): (Vec<f64>, Vec<f64>, Vec<f64>) = match opts.mode {
        Mode::Sync => {
            let reported_rounds: Vec<ReportedRound> = reports.iter().flat_map(|r| reported_rounds(&r.node)).collect();
            let mut roster = Roster::new(scenario, Mode::Sync);
            roster.hear(&obs.poses);
            let expected = |k: u64| roster.count(k as f64 * period);
            // A killed robot printed no report: the agents' rounds are the others'.
            let reported = |k: u64| roster.expected(k as f64 * period).filter(|&r| !killed[r as usize]).count();
            (
                barrier_latencies(reported, &reported_rounds).into_iter().map(|s| s * 1e3).collect(),
                sync_round_latencies(expected, &obs.poses).into_iter().map(|s| s * 1e3).collect(),
                robot_round_times(&reported_rounds).into_iter().map(|s| s * 1e3).collect(),
            )
        }
        Mode::Async => (Vec::new(), Vec::new(), Vec::new()),
    };
    let startup_s = {
        let mut first: BTreeMap<u32, f64> = BTreeMap::new();
        for p in obs.poses.iter().filter(|p| opts.mode == Mode::Async || p.stamp >= 1) {
            if (p.robot as usize) < n && is_initial(p.robot as usize) {
                first.entry(p.robot).or_insert(p.received_s);
            }
        }
        (first.len() == initial.len()).then(|| spawn_s + first.values().copied().fold(0.0, f64::max))
    };
    let facts = RunFacts {
        swarm: swarm_text,
        events: played,
        backend: opts.backend,
        pacing: opts.pacing,
        router: router_endpoint,
        observer_bus,
        zenoh_security: (opts.backend == TransportKind::Zenoh).then_some(match opts.zenoh_security {
            ZenohSecurity::MutualTls => "mutual-tls+acl".to_owned(),
            ZenohSecurity::None => "none".to_owned(),
        }),
        cells_density: "light estimated by the harness from the readings it heard (agent core estimator)".to_owned(),
        poses_observed: obs.poses.len(),
        readings_observed: obs.readings.len(),
        readings_by_sensor: readings_by_sensor(m, &obs.readings),
        agent_frames_sent,
        agent_bytes_sent,
        light_frames_sent: light.frames_sent,
        round_latency_ms_p50: quantile(&latencies, 0.5),
        round_latency_ms_p99: quantile(&latencies, 0.99),
        round_latency_ms_max: quantile(&latencies, 1.0),
        round_latency_samples: latencies.len(),
        round_latencies_ms: latencies.clone(),
        robot_round_ms_p50: quantile(&paces, 0.5),
        robot_round_ms_p99: quantile(&paces, 0.99),
        observed_round_span_ms_p50: quantile(&spans, 0.5),
        observed_round_span_ms_p99: quantile(&spans, 0.99),
        startup_s,
        spawn_s,
        children_cpu_s,
        harness_cpu_s,
        children_cores_used: children_cpu_s / wall_s,
        exits,
        stale_files_removed,
        ipc_dir,
        ipc_dir_on_tmpfs,
        ipc_yield_before_blocking: (opts.backend == TransportKind::Ipc).then_some(opts.ipc_yield),
        stop: stop_reason,
    };
    write_atomically(&out.join("multiprocess.json"), &serde_json::to_vec_pretty(&facts)?)?;
    crate::report::write_report(out, scenario, &summary, &sim)?;
    if !all_ok && !summary.partial {
        tracing::warn!("a child exited unsuccessfully; see {}", children_dir.display());
    }
    Ok((summary, facts, sim))
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot::config::Mode;

    fn scenario(overrides: &[&str]) -> Scenario {
        let overrides: Vec<String> = overrides.iter().map(|s| (*s).to_owned()).collect();
        Scenario::from_file(Scenario::load_file_with("swarm-local", &overrides).unwrap()).unwrap()
    }

    #[test]
    fn a_crowded_host_lengthens_the_peer_timeout_and_the_lease_in_proportion() {
        let default = default_peer_timeout_s();
        assert_eq!(shared_host_peer_timeout_s(32, 2), default);
        assert_eq!(shared_host_peer_timeout_s(50, 2), default);
        assert_eq!(shared_host_peer_timeout_s(100, 2), 2.0 * default);
        assert_eq!(shared_host_peer_timeout_s(300, 2), 6.0 * default);
        assert_eq!(shared_host_peer_timeout_s(300, 12), default);
        // No core count: one core.
        assert_eq!(shared_host_peer_timeout_s(100, 0), 4.0 * default);
        // The watchdog and zenoh's link lease stretch as much.
        assert_eq!(crowding(500, 2), 10.0);
        assert_eq!(crowding(8, 2), 1.0);
        assert_eq!(shared_host_lease_s(32, 2), bus_transport::zenoh::DEFAULT_LEASE_S);
        assert_eq!(shared_host_lease_s(500, 2), 10.0 * bus_transport::zenoh::DEFAULT_LEASE_S);
    }

    #[test]
    fn agents_on_a_shared_host_get_its_peer_timeout_unless_the_scenario_sets_one() {
        let crowded = on_shared_host(&scenario(&["robots.random=300"]), 2);
        let cfg = crowded.agent_config(7, Mode::Sync, Pacing::AsFastAsPossible, 1);
        assert_eq!(cfg.sync.peer_timeout_s, 6.0 * default_peer_timeout_s());
        // An async robot forgets poses as late as a sync one drops its members.
        assert_eq!(cfg.async_.max_pose_age_s, Some(cfg.sync.peer_timeout_s));

        let own = on_shared_host(&scenario(&["robots.random=300", "sync.peer-timeout-s=0.5"]), 2);
        assert_eq!(own.agent_config(7, Mode::Sync, Pacing::AsFastAsPossible, 1).sync.peer_timeout_s, 0.5);
        // In-process runs keep the scenario's default.
        let cfg = scenario(&["robots.random=300"]).agent_config(7, Mode::Sync, Pacing::AsFastAsPossible, 1);
        assert_eq!(cfg.sync.peer_timeout_s, default_peer_timeout_s());
    }
}

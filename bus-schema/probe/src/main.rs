//! `bus-probe`: publish, echo and benchmark poses over a real transport; measure the
//! iceoryx2 shared-memory footprint of topic layouts. A test and bench tool, not a robot.
//!
//! ```text
//! bus-probe [TRANSPORT ARGS] publish --robot-id 1 --count 10 --rate-hz 50
//! bus-probe [TRANSPORT ARGS] echo --robots 1,2 --count 10
//! bus-probe --transport zenoh --listen tcp/127.0.0.1:7447 router
//! bus-probe --transport ipc bench --publishers 32 --rate-hz 50 --count 250
//! bus-probe --transport ipc bench --count 5000 --rate-hz 1000 --wait busy
//! bus-probe --transport zenoh bench --count 5000 --rate-hz 1000 --wait busy --peer
//! bus-probe --transport zenoh --swarm bench --zenoh-config certs/router.json5 \
//!     bench --link tls --publisher-zenoh-config certs/robot-0.json5
//! bus-probe --transport ipc layout --robots 50 --neighbours 6
//! ```
//!
//! Why one long file: a test and bench tool whose subcommands (publish, echo, bench, layout)
//! share its flags and output; nothing else depends on it.

// A probe paces publishers and times deliveries: it reads the wall clock and sleeps.
#![allow(clippy::disallowed_methods)]

use std::collections::{BTreeMap, HashSet};
use std::io::{BufRead, Write};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use bus_transport::backend::{BackendConfig, TransportKind, open_transport};
use bus_transport::zenoh::{ZenohMode, ZenohTransport};
use transport_args::TransportArgs;

#[path = "../../transport/cli/transport_args.rs"]
mod transport_args;
use bus_schema::message::{Message, PoseMsg, Stamp};
use bus_schema::topic::{SwarmName, Topic};
use bus_transport::transport::{Bus, Received, Transport};
use clap::{Parser, Subcommand, ValueEnum};

#[derive(Parser)]
#[command(name = "bus-probe", about = "Publish, echo and benchmark CVT poses over iceoryx2 or zenoh")]
struct Cli {
    #[command(flatten)]
    transport: TransportArgs,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum, Debug)]
enum Layout {
    /// One pose topic per robot; each robot subscribes to `--neighbours` of them.
    PerRobot,
    /// Every robot publishes to and subscribes from one shared topic.
    Shared,
}

/// The zenoh link a bench runs on.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum, Debug, Default)]
enum Link {
    #[default]
    Tcp,
    /// TLS; needs the certificates named in the zenoh configs.
    Tls,
}

impl Link {
    fn scheme(self) -> &'static str {
        match self {
            Link::Tcp => "tcp",
            Link::Tls => "tls",
        }
    }
}

/// How the bench's subscriber waits for frames.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum, Debug)]
enum Wait {
    /// Block in `receive(100 ms)`: the transport's wake-up path (ppoll on iceoryx2's
    /// listener sockets, a condition variable behind zenoh's RX thread), as a robot waits.
    /// Measures OS scheduling and wake-up latency as much as the transport.
    Block,
    /// Spin on `receive(0)`: burns one core at 100 % (as iceoryx2's own benchmarks do) so
    /// no wake-up is on the subscriber's path and the transport's intrinsic latency is
    /// measured. iceoryx2: a poll of shared memory, no system call. zenoh: a mutex-guarded
    /// queue check; zenoh's own RX thread still wakes from epoll for every frame. On a
    /// machine with few cores the spinner competes with the publisher and the zenoh threads.
    Busy,
}

#[derive(Subcommand)]
enum Cmd {
    /// Publish poses of one robot.
    Publish {
        #[arg(long)]
        robot_id: u32,
        /// Poses to send (sequence 1..=count).
        #[arg(long, default_value_t = 10)]
        count: u64,
        /// Poses per second; 0 = as fast as possible.
        #[arg(long, default_value_t = 50.0)]
        rate_hz: f64,
        /// Wait up to this many seconds for a subscriber before the first pose (0 = don't).
        #[arg(long, default_value_t = 10.0)]
        wait_subscriber_s: f64,
        /// Wait for a line on stdin before the first pose (a start barrier for `bench`).
        #[arg(long)]
        start_on_stdin: bool,
        /// Start position x, metres.
        #[arg(long, default_value_t = 0.25)]
        x: f64,
        /// Start position y, metres.
        #[arg(long, default_value_t = 0.75)]
        y: f64,
    },
    /// Print received poses, one line each; prints `ready` once subscribed.
    Echo {
        /// Robot ids to subscribe to, comma separated.
        #[arg(long, value_delimiter = ',', required = true)]
        robots: Vec<u32>,
        /// Exit 0 after this many poses (0 = until timeout).
        #[arg(long, default_value_t = 0)]
        count: u64,
        /// Exit 1 if not done within this many seconds.
        #[arg(long, default_value_t = 30.0)]
        timeout_s: f64,
    },
    /// Run a zenoh router until stdin closes.
    Router,
    /// Spawn publisher processes and measure one-way latency, throughput and loss.
    Bench {
        #[arg(long, default_value_t = 1)]
        publishers: u32,
        #[arg(long, default_value_t = 1000)]
        count: u64,
        #[arg(long, default_value_t = 1000.0)]
        rate_hz: f64,
        /// How the subscriber waits: block (default) or busy (spins a core).
        #[arg(long, value_enum, default_value = "block")]
        wait: Wait,
        /// zenoh: publishers connect to the subscriber peer-to-peer (both in peer mode)
        /// instead of as clients of a router hosted by the subscriber's process.
        #[arg(long)]
        peer: bool,
        /// zenoh link between publishers and subscriber: tcp or tls (loopback either way).
        #[arg(long, value_enum, default_value = "tcp")]
        link: Link,
        /// zenoh config of the publisher processes; `--zenoh-config` is the subscriber's.
        /// For `--link tls` these are a member's and the router's config written by
        /// `deploy/make-certs.sh`. When given, the bench runs under `--swarm` as named (the
        /// access-control list names the swarm's keys), not a fresh per-run swarm.
        #[arg(long)]
        publisher_zenoh_config: Option<std::path::PathBuf>,
    },
    /// (internal) One swarm member for `layout`: runs until stdin closes.
    Member {
        #[arg(long)]
        robot_id: u32,
        #[arg(long)]
        robots: u32,
        #[arg(long)]
        neighbours: u32,
        #[arg(long, value_enum)]
        layout: Layout,
    },
    /// Spawn `--robots` members and report /dev/shm usage and open fds (iceoryx2).
    Layout {
        #[arg(long, default_value_t = 50)]
        robots: u32,
        /// Neighbours each robot subscribes to in the per-robot layout.
        #[arg(long, default_value_t = 6)]
        neighbours: u32,
        #[arg(long, value_enum, default_value = "per-robot")]
        layout: Layout,
    },
}

fn now_ns() -> u64 {
    bus_transport::clock::unix_ns()
}

fn open_bus(args: &TransportArgs, node: &str) -> Result<Bus<Box<dyn Transport>>> {
    let swarm = args.swarm_name()?;
    let transport = open_transport(&args.backend(node)?).context("opening the transport")?;
    Ok(Bus::new(swarm, transport))
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| format!("warn,{}", bus_transport::QUIET_LOG_DIRECTIVES).into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only on a terminal: logs redirected to files stay plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    // iceoryx2 logs through its own logger; keep it to errors unless IOX2_LOG_LEVEL says otherwise
    // (silences "No config file was loaded" on every start).
    bus_transport::ipc::quiet_logs();
    let cli = Cli::parse();
    match cli.command {
        Cmd::Publish { robot_id, count, rate_hz, wait_subscriber_s, start_on_stdin, x, y } => {
            if start_on_stdin {
                std::io::stdin().lock().read_line(&mut String::new())?;
            }
            publish(&cli.transport, robot_id, count, rate_hz, wait_subscriber_s, [x, y])
        }
        Cmd::Echo { robots, count, timeout_s } => echo(&cli.transport, &robots, count, timeout_s),
        Cmd::Router => router(&cli.transport),
        Cmd::Bench { publishers, count, rate_hz, wait, peer, link, publisher_zenoh_config } => {
            let topology = Topology { peer, link, publisher_zenoh_config };
            bench(&cli.transport, BenchOpts { publishers, count, rate_hz, wait, topology })
        }
        Cmd::Member { robot_id, robots, neighbours, layout } => {
            member(&cli.transport, robot_id, robots, neighbours, layout)
        }
        Cmd::Layout { robots, neighbours, layout } => measure_layout(&cli.transport, robots, neighbours, layout),
    }
}

fn publish(args: &TransportArgs, id: u32, count: u64, rate_hz: f64, wait_s: f64, start: [f64; 2]) -> Result<()> {
    let mut bus = open_bus(args, &format!("probe-pub-{id}"))?;
    let topic = Topic::robot(bus.swarm(), id);
    bus.advertise(bus_schema::TopicKind::Robot { robot_id: id })?;
    if wait_s > 0.0 {
        let end = Instant::now() + Duration::from_secs_f64(wait_s);
        while !bus.transport_mut().has_subscribers(&topic)? {
            if Instant::now() > end {
                bail!("no subscriber of {topic} within {wait_s} s");
            }
            // Poll interval of a condition wait with a deadline.
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    let period = if rate_hz > 0.0 { Some(Duration::from_secs_f64(1.0 / rate_hz)) } else { None };
    let mut due = Instant::now();
    for k in 1..=count {
        if let Some(p) = period {
            // Pace the loop like a robot: one pose per period, and after a stall carry on
            // from now instead of bursting to catch up (a burst longer than the
            // subscriber's buffer depth would overwrite poses before they are read).
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            } else {
                due = now;
            }
            due += p;
        }
        let pose = PoseMsg {
            robot_id: id,
            stamp: Stamp::Sequence(k),
            position: [start[0] + 0.001 * k as f64, start[1]],
            velocity: [0.1, 0.0],
            timestamp_ns: now_ns(),
            previous: None,
        };
        bus.publish(&Message::Pose(pose))?;
    }
    tracing::info!(count, %topic, "published");
    // Let the last frames leave (zenoh sends from its own threads; a subscriber may
    // still be connecting its history): wait on the transport, not on a timer.
    let mut sink = Vec::new();
    bus.receive(Duration::from_millis(200), &mut sink)?;
    Ok(())
}

fn echo(args: &TransportArgs, robots: &[u32], count: u64, timeout_s: f64) -> Result<()> {
    let mut bus = open_bus(args, "probe-echo")?;
    for &id in robots {
        bus.subscribe(bus_schema::TopicKind::Robot { robot_id: id })?;
    }
    println!("ready");
    std::io::stdout().flush()?;
    let end = Instant::now() + Duration::from_secs_f64(timeout_s);
    let mut seen = 0;
    let mut got = Vec::new();
    let mut out = std::io::stdout().lock();
    loop {
        let now = Instant::now();
        if now >= end {
            bail!("timeout after {timeout_s} s with {seen} of {count} poses");
        }
        got.clear();
        bus.receive(end - now, &mut got)?;
        for Received { message, .. } in &got {
            if let Message::Pose(p) = message {
                writeln!(
                    out,
                    "pose robot_id={} seq={} x={:.6} y={:.6} vx={:.6} vy={:.6} t_ns={}",
                    p.robot_id,
                    p.stamp.value(),
                    p.position[0],
                    p.position[1],
                    p.velocity[0],
                    p.velocity[1],
                    p.timestamp_ns
                )?;
                seen += 1;
            }
        }
        out.flush()?;
        if count > 0 && seen >= count {
            return Ok(());
        }
    }
}

/// Blocks until stdin reaches EOF, on a helper thread; the flag turns true then.
fn stdin_closed_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = Arc::clone(&flag);
    std::thread::spawn(move || {
        let mut line = String::new();
        let stdin = std::io::stdin();
        let mut lock = stdin.lock();
        while lock.read_line(&mut line).map(|n| n > 0).unwrap_or(false) {
            line.clear();
        }
        f.store(true, Ordering::SeqCst);
    });
    flag
}

fn router(args: &TransportArgs) -> Result<()> {
    if args.transport != TransportKind::Zenoh {
        bail!("router needs --transport zenoh");
    }
    let mut a = args.clone();
    a.zenoh_mode = ZenohMode::Router;
    let BackendConfig::Zenoh(config) = a.backend("router")? else { bail!("router needs --transport zenoh") };
    let mut router = ZenohTransport::new(&config)?;
    println!("ready");
    std::io::stdout().flush()?;
    router.serve_until(&stdin_closed_flag())?;
    Ok(())
}

/// Kills and reaps children still running when dropped (so a failed run leaves no orphans).
struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
    }
}

fn child_args(args: &TransportArgs) -> Vec<String> {
    let mut v = vec![
        "--transport".into(),
        args.transport.as_str().to_owned(),
        "--swarm".into(),
        args.swarm.clone(),
        "--swarm-size".into(),
        args.swarm_size.to_string(),
    ];
    if let Some(p) = &args.ipc_prefix {
        v.extend(["--ipc-prefix".into(), p.clone()]);
    }
    if let Some(r) = &args.ipc_root {
        v.extend(["--ipc-root".into(), r.to_string_lossy().into_owned()]);
    }
    if args.ipc_no_yield {
        v.push("--ipc-no-yield".into());
    }
    for c in &args.connect {
        v.extend(["--connect".into(), c.clone()]);
    }
    v.extend(["--zenoh-mode".into(), args.zenoh_mode.as_str().to_owned()]);
    if let Some(c) = &args.zenoh_config {
        v.extend(["--zenoh-config".into(), c.display().to_string()]);
    }
    v
}

fn percentile(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// How a bench or layout run connects its processes.
#[derive(Default)]
struct Topology {
    /// zenoh peer-to-peer instead of clients of the parent's router.
    peer: bool,
    /// tcp or tls between the processes.
    link: Link,
    /// The children's zenoh config (the parent's is `--zenoh-config`).
    publisher_zenoh_config: Option<std::path::PathBuf>,
}

/// For a bench or layout run: the parent's args (zenoh router on a fresh port, or with
/// `peer` a zenoh peer listening on it; or a fresh iceoryx2 prefix) and the args its
/// children use (zenoh clients of that router, or peers connecting to it).
fn run_topology(args: &TransportArgs, topology: &Topology) -> Result<(TransportArgs, TransportArgs)> {
    let Topology { peer, link, publisher_zenoh_config } = topology;
    let mut parent = args.clone();
    let mut child = args.clone();
    if publisher_zenoh_config.is_none() {
        parent.swarm = format!("bench{}", std::process::id());
        child.swarm = parent.swarm.clone();
    }
    child.zenoh_config = publisher_zenoh_config.clone();
    if args.transport != TransportKind::Zenoh && (*link != Link::Tcp || publisher_zenoh_config.is_some()) {
        bail!("--link and --publisher-zenoh-config are zenoh options");
    }
    if *link == Link::Tls && (publisher_zenoh_config.is_none() || args.zenoh_config.is_none()) {
        bail!(
            "--link tls needs the certificates: --zenoh-config ROUTER.json5 and \
             --publisher-zenoh-config MEMBER.json5 (deploy/make-certs.sh writes both)"
        );
    }
    let peer = *peer;
    match args.transport {
        TransportKind::Zenoh => {
            let port = bus_transport::backend::free_loopback_port()?;
            let ep = format!("{}/127.0.0.1:{port}", link.scheme());
            let (parent_mode, child_mode) =
                if peer { (ZenohMode::Peer, ZenohMode::Peer) } else { (ZenohMode::Router, ZenohMode::Client) };
            parent.zenoh_mode = parent_mode;
            parent.listen = vec![ep.clone()];
            child.zenoh_mode = child_mode;
            child.connect = vec![ep];
        }
        TransportKind::Ipc if peer => bail!("--peer is a zenoh option"),
        TransportKind::Ipc => {
            if parent.ipc_prefix.is_none() {
                parent.ipc_prefix = Some(format!("bench{}_", std::process::id()));
            }
            child.ipc_prefix = parent.ipc_prefix.clone();
        }
        TransportKind::Mem => bail!("the in-memory transport cannot cross processes"),
    }
    Ok((parent, child))
}

/// Options of `bench`.
struct BenchOpts {
    publishers: u32,
    count: u64,
    rate_hz: f64,
    wait: Wait,
    topology: Topology,
}

fn bench(args: &TransportArgs, opts: BenchOpts) -> Result<()> {
    let BenchOpts { publishers, count, rate_hz, wait, topology } = opts;
    let (parent, child) = run_topology(args, &topology)?;
    let mut bus = open_bus(&parent, "bench-sub")?;
    for id in 0..publishers {
        bus.subscribe(bus_schema::TopicKind::Robot { robot_id: id })?;
    }
    let exe = std::env::current_exe()?;
    let mut children = Children(Vec::new());
    for id in 0..publishers {
        let c = Command::new(&exe)
            .args(child_args(&child))
            .args(["publish", "--robot-id", &id.to_string(), "--count", &count.to_string()])
            .args(["--rate-hz", &rate_hz.to_string(), "--wait-subscriber-s", "30", "--start-on-stdin"])
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .context("spawning a publisher")?;
        children.0.push(c);
    }
    // Start barrier: every publisher process exists before the first pose, so the
    // subscriber is not busy spawning while the first poses arrive.
    for c in &mut children.0 {
        let mut stdin = c.stdin.take().context("publisher stdin")?;
        writeln!(stdin, "go")?;
    }
    let expected = u64::from(publishers) * count;
    let mut latencies_ns = Vec::with_capacity(expected as usize);
    let mut last_seq: BTreeMap<u32, u64> = BTreeMap::new();
    let (mut gaps, mut received) = (0u64, 0u64);
    let (mut first, mut last) = (None, Instant::now());
    let mut got = Vec::new();
    let mut exited_at: Option<Instant> = None;
    let hard_end = Instant::now() + Duration::from_secs(120);
    let timeout = match wait {
        Wait::Block => Duration::from_millis(100),
        Wait::Busy => Duration::ZERO,
    };
    // Busy: check the publishers' exit (a waitpid each) every 10 ms, not on every spin.
    let mut next_check = Instant::now();
    while received < expected && Instant::now() < hard_end {
        got.clear();
        bus.receive(timeout, &mut got)?;
        let t_ns = now_ns();
        if wait == Wait::Busy && got.is_empty() {
            if Instant::now() < next_check {
                std::hint::spin_loop();
                continue;
            }
            next_check = Instant::now() + Duration::from_millis(10);
        }
        for r in &got {
            if let Message::Pose(p) = &r.message {
                let now = Instant::now();
                first.get_or_insert(now);
                last = now;
                received += 1;
                latencies_ns.push(t_ns.saturating_sub(p.timestamp_ns));
                let prev = last_seq.insert(p.robot_id, p.stamp.value()).unwrap_or(0);
                let gap = p.stamp.value().saturating_sub(prev + 1);
                if gap > 0 {
                    tracing::info!(robot = p.robot_id, after = prev, missing = gap, "sequence gap");
                }
                gaps += gap;
            }
        }
        if exited_at.is_none() && children.0.iter_mut().all(|c| matches!(c.try_wait(), Ok(Some(_)))) {
            exited_at = Some(Instant::now());
        }
        // All publishers have exited: whatever has not arrived 1 s later is lost.
        if exited_at.is_some_and(|t| t.elapsed() > Duration::from_secs(1)) {
            break;
        }
    }
    for c in &mut children.0 {
        let status = c.wait()?;
        if !status.success() {
            bail!("a publisher failed: {status}");
        }
    }
    drop(children);
    drop(bus);
    if let (TransportKind::Ipc, Some(p)) = (args.transport, &parent.ipc_prefix) {
        let _ = bus_transport::ipc::remove_prefix_leftovers_with(p, parent.ipc_root.as_deref());
    }
    latencies_ns.sort_unstable();
    let span = first.map_or(0.0, |f| (last - f).as_secs_f64());
    let lost = expected - received.min(expected);
    println!(
        "transport={:?}{} wait={wait:?} publishers={publishers} count={count} rate_hz={rate_hz} \
         received={received}/{expected} lost={lost} seq_gaps={gaps} latency_us p50={:.1} p90={:.1} p99={:.1} max={:.1} throughput_msg_s={:.0}",
        args.transport,
        match (args.transport, topology.peer) {
            (TransportKind::Zenoh, true) => format!(" zenoh=peer-to-peer link={}", topology.link.scheme()),
            (TransportKind::Zenoh, false) => format!(" zenoh=client-via-router link={}", topology.link.scheme()),
            _ => String::new(),
        },
        percentile(&latencies_ns, 0.50) as f64 / 1e3,
        percentile(&latencies_ns, 0.90) as f64 / 1e3,
        percentile(&latencies_ns, 0.99) as f64 / 1e3,
        latencies_ns.last().copied().unwrap_or(0) as f64 / 1e3,
        if span > 0.0 { received as f64 / span } else { 0.0 },
    );
    Ok(())
}

fn neighbours_of(id: u32, robots: u32, k: u32) -> Vec<u32> {
    (1..=k.min(robots.saturating_sub(1))).map(|d| (id + d) % robots).collect()
}

fn member(args: &TransportArgs, id: u32, robots: u32, k: u32, layout: Layout) -> Result<()> {
    let mut bus = open_bus(args, &format!("member-{id}"))?;
    let swarm: SwarmName = bus.swarm().clone();
    let (pub_topic, subs): (Topic, Vec<Topic>) = match layout {
        Layout::PerRobot => (
            Topic::robot(&swarm, id),
            neighbours_of(id, robots, k).into_iter().map(|j| Topic::robot(&swarm, j)).collect(),
        ),
        Layout::Shared => (Topic::tile(&swarm, 0, 0), vec![Topic::tile(&swarm, 0, 0)]),
    };
    let t = bus.transport_mut();
    t.advertise(&pub_topic)?;
    for s in &subs {
        t.subscribe(s)?;
    }
    let want = match layout {
        Layout::PerRobot => subs.len(),
        Layout::Shared => robots as usize,
    };
    let closed = stdin_closed_flag();
    let mut heard: HashSet<u32> = HashSet::new();
    let mut ready = false;
    let mut seq = 0;
    let mut got = Vec::new();
    while !closed.load(Ordering::SeqCst) {
        seq += 1;
        let pose = PoseMsg {
            robot_id: id,
            stamp: Stamp::Sequence(seq),
            position: [0.0, 0.0],
            velocity: [0.0, 0.0],
            timestamp_ns: now_ns(),
            previous: None,
        };
        bus.transport_mut().publish(&pub_topic, &bus_schema::encode(&Message::Pose(pose)))?;
        let end = Instant::now() + Duration::from_millis(20);
        loop {
            let now = Instant::now();
            if now >= end {
                break;
            }
            got.clear();
            bus.receive(end - now, &mut got)?;
            for r in &got {
                if let Message::Pose(p) = &r.message {
                    heard.insert(p.robot_id);
                }
            }
        }
        if !ready && heard.len() >= want {
            ready = true;
            println!("ready");
            std::io::stdout().flush()?;
        }
    }
    Ok(())
}

/// A `kB` field of `/proc/<pid>/status` (0 if it cannot be read).
fn status_kb(pid: u32, field: &str) -> usize {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix(field))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

fn dir_usage(dir: &str, needle: &str) -> (usize, u64) {
    use std::os::unix::fs::MetadataExt;
    let mut files = 0;
    let mut bytes = 0;
    let mut stack = vec![std::path::PathBuf::from(dir)];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            let Ok(m) = e.metadata() else { continue };
            if m.is_dir() {
                stack.push(p);
            } else if p.to_string_lossy().contains(needle) {
                files += 1;
                bytes += m.blocks() * 512;
            }
        }
    }
    (files, bytes)
}

fn measure_layout(args: &TransportArgs, robots: u32, k: u32, layout: Layout) -> Result<()> {
    if args.transport != TransportKind::Ipc {
        bail!("layout measures iceoryx2 shared memory; use --transport ipc");
    }
    let (_, mut child) = run_topology(args, &Topology::default())?;
    child.swarm_size = robots as usize;
    let prefix = child.ipc_prefix.clone().unwrap_or_default();
    let exe = std::env::current_exe()?;
    let mut children = Children(Vec::new());
    let t0 = Instant::now();
    for id in 0..robots {
        let c = Command::new(&exe)
            .args(child_args(&child))
            .args(["member", "--robot-id", &id.to_string(), "--robots", &robots.to_string()])
            .args([
                "--neighbours",
                &k.to_string(),
                "--layout",
                if layout == Layout::Shared { "shared" } else { "per-robot" },
            ])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .context("spawning a member")?;
        children.0.push(c);
    }
    for c in &mut children.0 {
        let out = c.stdout.take().context("member stdout")?;
        let mut line = String::new();
        std::io::BufReader::new(out).read_line(&mut line)?;
        if line.trim() != "ready" {
            bail!("a member did not get ready (said {line:?})");
        }
    }
    let setup = t0.elapsed();
    let (shm_files, shm_bytes) = dir_usage("/dev/shm", &prefix);
    let (tmp_files, _) = dir_usage(&bus_transport::ipc::root_dir(child.ipc_root.as_deref()).to_string_lossy(), &prefix);
    let fds: Vec<usize> =
        children.0.iter().map(|c| std::fs::read_dir(format!("/proc/{}/fd", c.id())).map_or(0, |d| d.count())).collect();
    let maps: Vec<usize> = children
        .0
        .iter()
        .map(|c| std::fs::read_to_string(format!("/proc/{}/maps", c.id())).map_or(0, |m| m.lines().count()))
        .collect();
    // Resident private memory (heap and the like, not the shared segments), kB.
    let private_kb: Vec<usize> = children.0.iter().map(|c| status_kb(c.id(), "RssAnon:")).collect();
    let mean = |v: &[usize]| v.iter().sum::<usize>() as f64 / v.len().max(1) as f64;
    println!(
        "layout={layout:?} robots={robots} neighbours={} setup_s={:.2} shm_files={shm_files} shm_resident_mb={:.2} \
         tmp_iceoryx2_files={tmp_files} fds_per_proc mean={:.0} max={} maps_per_proc mean={:.0} \
         private_mb_per_proc mean={:.1}",
        if layout == Layout::Shared { robots - 1 } else { k.min(robots - 1) },
        setup.as_secs_f64(),
        shm_bytes as f64 / 1e6,
        mean(&fds),
        fds.iter().max().copied().unwrap_or(0),
        mean(&maps),
        mean(&private_kb) * 1024.0 / 1e6,
    );
    for c in &mut children.0 {
        drop(c.stdin.take());
    }
    for c in &mut children.0 {
        c.wait()?;
    }
    let (left, _) = dir_usage("/dev/shm", &prefix);
    println!("shm_files_after_clean_exit={left}");
    let _ = bus_transport::ipc::remove_prefix_leftovers_with(&prefix, child.ipc_root.as_deref());
    Ok(())
}

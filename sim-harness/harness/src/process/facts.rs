//! Facts of a multi-process run that the records do not hold, written to
//! `multiprocess.json`.

use std::path::PathBuf;

use serde::Serialize;

use crate::process::observer::SensorHeard;
use crate::process::{Pacing, TransportKind};

/// A scenario event as a multi-process run played it.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct PlayedEvent {
    /// The robot.
    pub robot: u32,
    /// `dies` (its process was killed with SIGKILL) or `joins` (its process was started).
    pub kind: String,
    /// The event's scenario time, seconds.
    pub at_s: f64,
    /// The scenario time it was played at (sync: the newest complete round's), seconds.
    pub played_at_s: f64,
    /// Observer time it was played at, seconds since the agents started.
    pub wall_s: f64,
}

/// Extra facts of a multi-process run, written to `multiprocess.json`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct RunFacts {
    /// Swarm name used.
    pub swarm: String,
    /// The scenario's `[[events]]` as played: robots killed and started.
    pub events: Vec<PlayedEvent>,
    /// Bus.
    pub backend: TransportKind,
    /// Sync pacing of the agents (async: real time).
    pub pacing: Pacing,
    /// zenoh router endpoint (zenoh runs).
    pub router: Option<String>,
    /// Zenoh runs: `"mutual-tls+acl"` (each member identified by its certificate and
    /// allowed to speak only on its own topics) or `"none"`.
    pub zenoh_security: Option<String>,
    /// The observer's bus counters: frames received, overflowed (its inbox full), without
    /// a publisher, malformed, misrouted.
    pub observer_bus: bus_transport::BusStats,
    /// Which light the records' cells use.
    pub cells_density: String,
    /// Poses observed (first copy of each robot and stamp).
    pub poses_observed: usize,
    /// Readings observed.
    pub readings_observed: usize,
    /// Readings observed per sensor, by id, and when each sensor was last heard (observer
    /// seconds since the agents started): a sensor that died stops early.
    pub readings_by_sensor: Vec<SensorHeard>,
    /// Frames and bytes the agents published (their reports).
    pub agent_frames_sent: u64,
    /// Bytes the agents published.
    pub agent_bytes_sent: u64,
    /// LightTruth frames the harness published.
    pub light_frames_sent: u64,
    /// Sync round latency from the agents' reports (first round-k pose published to
    /// the last robot's barrier opening for round k+1, from round 2,
    /// [`crate::process::reconstruct::barrier_latencies`]), ms.
    pub round_latency_ms_p50: Option<f64>,
    /// 99th percentile.
    pub round_latency_ms_p99: Option<f64>,
    /// Largest.
    pub round_latency_ms_max: Option<f64>,
    /// Rounds measured.
    pub round_latency_samples: usize,
    /// Every sync round latency, milliseconds, by round from 2
    /// ([`crate::process::reconstruct::FIRST_MEASURED_ROUND`]).
    pub round_latencies_ms: Vec<f64>,
    /// Each robot's own round time (its round-k pose to its round-k+1 pose, k >= 2,
    /// [`crate::process::reconstruct::robot_round_times`]) over every robot-round, ms, p50.
    #[serde(default)]
    pub robot_round_ms_p50: Option<f64>,
    /// 99th percentile.
    #[serde(default)]
    pub robot_round_ms_p99: Option<f64>,
    /// Round span from the observer's view (first Round(k) pose heard to last
    /// Round(k+1) pose heard, [`crate::process::reconstruct::sync_round_latencies`]): the barrier plus one round of
    /// computing, milliseconds, p50.
    pub observed_round_span_ms_p50: Option<f64>,
    /// 99th percentile.
    pub observed_round_span_ms_p99: Option<f64>,
    /// From spawning the first agent to the observer hearing every robot's Round(1)
    /// (async: first) pose, s: the spawning included.
    pub startup_s: Option<f64>,
    /// How long spawning the agents took, s (part of `startup_s`): on a loaded host the
    /// harness shares the cores with the agents already up.
    #[serde(default)]
    pub spawn_s: f64,
    /// User + system CPU of the reaped children, seconds (getrusage RUSAGE_CHILDREN).
    pub children_cpu_s: f64,
    /// User + system CPU of the harness itself, seconds.
    pub harness_cpu_s: f64,
    /// Children CPU over wall time: cores used on average.
    pub children_cores_used: f64,
    /// Exit status of each child, by name.
    pub exits: Vec<(String, String)>,
    /// iceoryx2 files of crashed runs (harness no longer alive) removed before the start.
    pub stale_files_removed: usize,
    /// iceoryx2 runs: iceoryx2's directory for the run's files (`--ipc-root`, or
    /// [`ipc_run_root`](crate::process::ipc_run_root)'s choice); a third-party iceoryx2
    /// client sets it as `global.root-path`, with the run's prefix.
    #[serde(default)]
    pub ipc_dir: Option<PathBuf>,
    /// iceoryx2 runs: whether that directory is on a tmpfs, which start-up depends on
    /// (`None`: not an iceoryx2 run, or it cannot be told).
    #[serde(default)]
    pub ipc_dir_on_tmpfs: Option<bool>,
    /// iceoryx2 runs: whether every process yields the CPU once before a receive sleeps
    /// (`IpcConfig::yield_before_blocking`; false with `--ipc-no-yield`).
    #[serde(default)]
    pub ipc_yield_before_blocking: Option<bool>,
    /// Why the observation stopped.
    pub stop: String,
}

impl RunFacts {
    /// One line for people: start-up, latencies, CPU and why the run stopped.
    pub fn human(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("n/a".to_owned(), |v| format!("{v:.2} ms"));
        format!(
            "swarm {} | {} poses, {} readings observed | start-up {} (spawning {:.2} s) | robot round time p50 {} p99 {} | sync barrier latency p50 {} p99 {} max {} ({} rounds), observed round span p50 {} p99 {} | children CPU {:.2} s ({:.2} cores), harness CPU {:.2} s | stop: {}",
            self.swarm,
            self.poses_observed,
            self.readings_observed,
            self.startup_s.map_or("n/a".to_owned(), |s| format!("{s:.2} s")),
            self.spawn_s,
            ms(self.robot_round_ms_p50),
            ms(self.robot_round_ms_p99),
            ms(self.round_latency_ms_p50),
            ms(self.round_latency_ms_p99),
            ms(self.round_latency_ms_max),
            self.round_latency_samples,
            ms(self.observed_round_span_ms_p50),
            ms(self.observed_round_span_ms_p99),
            self.children_cpu_s,
            self.children_cores_used,
            self.harness_cpu_s,
            self.stop,
        )
    }
}

//! The process adapter: a real transport and the real clocks around one robot [`Node`].
//!
//! Every protocol decision is the node's; this loop only carries it out:
//!
//! 1. carry out the node's outputs (publish, subscribe, unsubscribe; stop when it says so);
//! 2. block in the transport's `receive` until a frame arrives or the node's next wake-up
//!    (at most [`MAX_BLOCK_S`], so a shutdown request is seen within that time);
//! 3. hand every frame that arrived to the node, with the transport's publisher identity
//!    and the time, then a tick; on SIGINT/SIGTERM (the `shutdown` flag) a stop.
//!
//! With a ROS 2 side ([`crate::ros2`]) the loop also hands the robot's measured pose to
//! the node, publishes each round's swarm topics, and commands the robot at its control
//! rate (the loop then also wakes when the next command is due).
//!
//! Clocks: monotonic seconds since the start for the node's timeouts, the wall clock (Unix
//! time) for timestamps and the pacing grid, so hosts must keep their clocks in step
//! (NTP/PTP) for async pose ages and shared pacing.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus_schema::topic::{SwarmName, SwarmNameParseError};
use bus_transport::clock;
use bus_transport::transport::{Bus, Transport, TransportError};
use robot::config::AgentParams;
use robot::node::screen::Source;
use robot::node::{Input, Node, NodeBuildError, NodeEvent, NodeReport, Now, Output, Wake};

use crate::ros2::{FirstPose, RosSide, RosSideError};
pub use agent_report::ProcessReport;

/// Longest single block in `receive`, seconds: bounds the reaction time to a shutdown.
pub const MAX_BLOCK_S: f64 = 0.05;

/// How long the final receive after the Leave waits for the transport to send, seconds.
const FINAL_DRAIN_S: f64 = 0.1;

/// Why a run could not start or went wrong.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The ROS 2 side failed (no pose from the robot in time, Zenoh refused).
    #[error(transparent)]
    Ros2(#[from] RosSideError),
    /// The swarm name is invalid.
    #[error("swarm: {0}")]
    Swarm(#[from] SwarmNameParseError),
    /// The node refused the configuration.
    #[error(transparent)]
    Build(#[from] NodeBuildError),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// Both clocks, read together.
struct Clocks(clock::Monotonic);

impl Clocks {
    fn now(&self) -> Now {
        Now { mono_s: self.0.now_s(), wall_s: clock::unix_ns() as f64 * 1e-9 }
    }
}

/// Runs one robot until its node stops (round limit, duration, or `shutdown`).
///
/// `transport` must have been created on this thread (iceoryx2 ports are not `Send`).
/// With `ros`, the agent's ROS 2 node publishes its swarm topics, and a ROS 2 robot may
/// be the body: its first pose is the start, each round starts from its latest pose, the
/// body follows each round's plan and is stopped when the run ends.
///
/// # Errors
/// [`RunError`] for a bad swarm name, parameters the node refuses, a failing bus, or no
/// pose from the robot in time.
pub fn run<T: Transport>(
    mut params: AgentParams,
    transport: T,
    mut ros: Option<RosSide>,
    shutdown: &AtomicBool,
) -> Result<ProcessReport, RunError> {
    let mut bus = Bus::new(SwarmName::new(&params.swarm)?, transport);
    let clocks = Clocks(clock::Monotonic::start());
    let (id, mode, swarm, dt_s) = (params.core.id, params.mode, params.swarm.clone(), params.dt_s);
    if let Some(side) = &mut ros {
        match side.wait_first_pose(|| clocks.now().mono_s, shutdown)? {
            FirstPose::NoBody => {}
            FirstPose::Pose(first) => {
                if !params.core.region.contains(first.position) {
                    return Err(RosSideError::OutsideRegion { x: first.position.x, y: first.position.y }.into());
                }
                tracing::info!(id, position = ?first.position, "robot's first pose: the start");
                params.start = first.position;
            }
            FirstPose::Stopped => {
                // Asked to stop before the robot reported a pose: nothing was published.
                tracing::info!(id, "stopped while waiting for the robot's first pose");
                let mut node = NodeReport::new(id, mode);
                node.stop = Some(robot::node::StopReason::Shutdown);
                let ros2 = ros.as_ref().map(RosSide::report);
                return Ok(ProcessReport { node, bus: bus.stats(), ros2 });
            }
        }
    }
    let mut node = Node::new(params, clocks.now())?;
    node.record_events(ros.is_some() || tracing::enabled!(tracing::Level::INFO));
    let mut inbox = Vec::new();
    let mut started = false;
    loop {
        while let Some(out) = node.poll_output() {
            match out {
                Output::Publish(m) => bus.publish(&m)?,
                Output::Subscribe { topic, wake: Wake::OnArrival } => drop(bus.subscribe(topic)?),
                Output::Subscribe { topic, wake: Wake::Polled } => drop(bus.subscribe_polled(topic)?),
                Output::Unsubscribe(topic) => bus.unsubscribe(topic)?,
                Output::Unadvertise(topic) => bus.unadvertise(topic)?,
                Output::Stopped(reason) => {
                    if let Some(side) = &mut ros {
                        side.stop_body(clock::unix_ns()).map_err(RosSideError::from)?;
                    }
                    // zenoh sends from its own threads: give the Leave a moment to go out
                    // by blocking on the bus, not by sleeping.
                    inbox.clear();
                    bus.receive(Duration::from_secs_f64(FINAL_DRAIN_S), &mut inbox)?;
                    let report = ProcessReport {
                        node: node.report(),
                        bus: bus.stats(),
                        ros2: ros.as_ref().map(RosSide::report),
                    };
                    tracing::info!(id, ?reason, rounds = report.node.rounds, position = ?report.node.final_position, "agent stopped");
                    return Ok(report);
                }
            }
        }
        if !started {
            // Subscribed, and the Join and the start pose are out.
            tracing::info!(id, %mode, %swarm, "agent started");
            started = true;
        }
        while let Some(event) = node.poll_event() {
            log(&event);
            if let Some(side) = &mut ros {
                side.on_event(&event, dt_s).map_err(RosSideError::from)?;
            }
        }
        let now = clocks.now();
        if let Some(side) = &mut ros {
            side.control(now).map_err(RosSideError::from)?;
        }
        // The node's next wake-up, or the body's next command, whichever comes first.
        let due_s = match (node.poll_timeout(), ros.as_ref().and_then(RosSide::control_due_s)) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let wait_s = due_s.map_or(MAX_BLOCK_S, |t| (t - now.mono_s).clamp(0.0, MAX_BLOCK_S));
        inbox.clear();
        bus.receive(Duration::from_secs_f64(wait_s), &mut inbox)?;
        let now = clocks.now();
        if let Some(measured) = ros.as_mut().and_then(|side| side.measured(now.mono_s)) {
            node.handle(now, Input::Body(measured));
        }
        for r in &inbox {
            node.handle(now, Input::Message { message: &r.message, source: Source(r.source) });
        }
        node.handle(now, if shutdown.load(Ordering::SeqCst) { Input::Stop } else { Input::Tick });
    }
}

fn log(event: &NodeEvent) {
    match event {
        NodeEvent::Retargeted { stamp, retarget, .. } => {
            tracing::debug!(round = stamp, target = ?retarget.target.point(), cost = retarget.cost, "round");
        }
        NodeEvent::Dropped(d) => {
            tracing::info!(member = d.id, reason = ?d.reason, round = d.at_round, "member dropped")
        }
        NodeEvent::Jumped { from, to } => tracing::info!(from, to, "swarm is ahead: entering at its round"),
        NodeEvent::Refused(r) => tracing::debug!(refusal = %r, "message refused"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_schema::message::{LeaveMsg, Message};
    use bus_schema::topic::TopicKind;
    use bus_transport::memory::MemoryHub;
    use robot::node::StopReason;

    fn params(id: u32, x: f64, y: f64, extra: &str) -> AgentParams {
        AgentParams::from_toml_str(&format!(
            "id = {id}\nstart = [{x}, {y}]\nswarm = \"rt\"\nmax-robots = 4\nmax-sensors = 9\n{extra}"
        ))
        .unwrap()
    }

    #[test]
    fn a_lone_robot_runs_its_rounds_and_reports_them() {
        let hub = MemoryHub::new();
        let stop = AtomicBool::new(false);
        let report =
            run(params(0, 0.25, 0.25, "max-rounds = 5\npacing = \"as-fast-as-possible\""), hub.connect(), None, &stop)
                .unwrap()
                .node;
        assert_eq!((report.stop, report.rounds, report.last_stamp), (Some(StopReason::MaxRounds), 5, 5));
        // No readings: uniform density, a lone robot heads for the centre (0.5, 0.5).
        assert!(report.final_position[0] > 0.25 && report.final_position[1] > 0.25, "{:?}", report.final_position);
        assert_eq!(report.core.estimate_failed, 5);
    }

    #[test]
    fn a_raised_shutdown_flag_stops_at_once_and_says_leave() {
        let hub = MemoryHub::new();
        let swarm = SwarmName::new("rt").unwrap();
        let mut watcher = Bus::new(swarm, hub.connect());
        watcher.subscribe(TopicKind::Robot { robot_id: 1 }).unwrap();
        let stop = AtomicBool::new(true);
        let report =
            run(params(1, 0.5, 0.5, "mode = \"async\"\npacing = \"real-time\""), hub.connect(), None, &stop).unwrap();
        assert_eq!(report.node.stop, Some(StopReason::Shutdown));
        let mut got = Vec::new();
        watcher.receive(Duration::from_secs(1), &mut got).unwrap();
        assert!(got.iter().any(|r| matches!(r.message, Message::Leave(LeaveMsg { robot_id: 1, .. }))), "{got:?}");
    }

    #[test]
    fn two_robots_in_lockstep_mirror_each_other() {
        // Unit square, uniform density (no readings): the cells split at x = 0.5 and the
        // targets are (0.25, 0.5) and (0.75, 0.5). Robots at (0.25, 0.25) and (0.75, 0.25)
        // compute every round from the same poses, so they stay mirror images in x = 0.5.
        let hub = MemoryHub::new();
        let extra = "max-rounds = 10\npacing = \"as-fast-as-possible\"\n[sync]\nstart-quorum = 2";
        let stop = AtomicBool::new(false);
        let (a, b) = std::thread::scope(|s| {
            let (ta, tb) = (hub.connect(), hub.connect());
            let stop = &stop;
            let a = s.spawn(move || run(params(0, 0.25, 0.25, extra), ta, None, stop).unwrap().node);
            let b = s.spawn(move || run(params(1, 0.75, 0.25, extra), tb, None, stop).unwrap().node);
            (a.join().unwrap(), b.join().unwrap())
        });
        for r in [&a, &b] {
            assert_eq!((r.stop, r.rounds, r.last_stamp), (Some(StopReason::MaxRounds), 10, 10));
            assert!(r.dropped.is_empty(), "{:?}", r.dropped);
        }
        let (pa, pb) = (a.final_position, b.final_position);
        assert!((pa[0] + pb[0] - 1.0).abs() < 1e-9 && (pa[1] - pb[1]).abs() < 1e-9, "{pa:?} {pb:?}");
        assert!(pa[1] > 0.4, "2 s of body time toward y = 0.5: {pa:?}");
    }
}

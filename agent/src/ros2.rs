//! The agent as a ROS 2 node (`[ros2]`), and a ROS 2 robot as its body (`[body] kind =
//! "ros2"`).
//!
//! Topics, relative to the node's namespace (`/robot_<id>` by default):
//!
//! | topic | type | direction |
//! |---|---|---|
//! | `cvt/pose` | `geometry_msgs/msg/PoseStamped` | out, each round: the pose the robot broadcast to the swarm |
//! | `cvt/cell` | `geometry_msgs/msg/PolygonStamped` | out, each round: its Voronoi cell |
//! | `cvt/target` | `geometry_msgs/msg/PointStamped` | out, each round: its cell's centroid |
//! | `cvt/light_estimate` | `geometry_msgs/msg/PointStamped` | out, each round with an estimate |
//! | `odom` (`pose-topic`) | `nav_msgs/msg/Odometry` or `geometry_msgs/msg/PoseStamped` | in: the robot's pose (ROS 2 body) |
//! | `cmd_vel` (`cmd-vel-topic`) | `geometry_msgs/msg/Twist` | out, at `control-rate-hz`: the robot's command (ROS 2 body) |
//!
//! Frames: the region's coordinates are the robot's `odom` (or motion-capture) frame,
//! `header.frame_id` is `world`. Each round the node plans the paper's motion from the
//! measured pose ([`robot::node::Input::Body`]) and the body follows that plan with
//! [`robot::unicycle::UnicycleTracker`]. The watchdog commands zero velocity whenever the
//! latest pose is older than `pose-timeout-s`, when the agent stops, and when this value is
//! dropped (an error ends the run).

use ros2_wire::msgs::geometry_msgs::{
    Point as RosPoint, Point32, PointStamped, Polygon, PolygonStamped, Pose, PoseStamped, Quaternion, Twist, Vector3,
};
use std::sync::atomic::{AtomicBool, Ordering};

use ros2_wire::msgs::nav_msgs::Odometry;
use ros2_wire::msgs::std_msgs::Header;
use ros2_wire::rmw_zenoh::QosProfile;

pub use agent_report::{BodyReport, RosReport};
use bus_transport::ros2::{RosError, RosNode, RosNodeConfig, RosPublisher, RosSubscription, SubscriptionStats};
use robot::config::{PoseType, Ros2BodyParams, Ros2Params};
use robot::control::BodyState;
use robot::geometry::{Point, Vector};
use robot::node::{NodeEvent, Now};
use robot::unicycle::{Plan, UnicycleCommand, UnicyclePose};

/// Motion-capture poses closer than this (by their stamps) give no new velocity, s.
const MIN_POSE_INTERVAL_S: f64 = 1e-3;

/// The QoS of every topic: `rclcpp::QoS(10)`.
const QOS: QosProfile = QosProfile::SWARM_TOPICS;

fn header(wall_ns: u64) -> Header {
    Header::at(wall_ns, ros2_wire::WORLD_FRAME)
}

fn ros_point(p: Point) -> RosPoint {
    RosPoint { x: p.x, y: p.y, z: 0.0 }
}

/// The swarm topics of one robot.
struct SwarmTopics {
    pose: RosPublisher<PoseStamped>,
    cell: RosPublisher<PolygonStamped>,
    target: RosPublisher<PointStamped>,
    estimate: RosPublisher<PointStamped>,
}

/// What waiting for the body's first pose gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FirstPose {
    /// The body is simulated: nothing to wait for.
    NoBody,
    /// The robot's first pose.
    Pose(BodyState),
    /// The agent was asked to stop while it waited.
    Stopped,
}

/// The pose subscription of either type.
enum PoseInput {
    Odometry(RosSubscription<Odometry>),
    PoseStamped(RosSubscription<PoseStamped>),
}

/// A ROS 2 robot as the body.
struct RosBody {
    params: Ros2BodyParams,
    poses: PoseInput,
    cmd_vel: RosPublisher<Twist>,
    /// The latest pose: when it arrived (monotonic s), where, and the body state.
    latest: Option<(f64, UnicyclePose, BodyState)>,
    /// The previous motion-capture pose: its stamp (s) and position, and the velocity
    /// taken from it.
    previous: Option<(f64, Point, Vector)>,
    plan: Option<Plan>,
    last_command_s: f64,
    stopped_by_watchdog: bool,
    report: BodyReport,
}

/// The agent's ROS 2 node: its swarm topics and, optionally, its body.
pub struct RosSide {
    node: RosNode,
    topics: Option<SwarmTopics>,
    body: Option<RosBody>,
    published: u64,
}

/// Why the ROS 2 side failed.
#[derive(Debug, thiserror::Error)]
pub enum RosSideError {
    /// Zenoh or a name refused.
    #[error(transparent)]
    Ros(#[from] RosError),
    /// No pose came in time.
    #[error("no pose on {topic} within {waited_s} s (is the robot's driver running, on this domain and router?)")]
    NoPose {
        /// The topic.
        topic: String,
        /// How long the agent waited.
        waited_s: f64,
    },
    /// The robot's first pose is outside the region.
    #[error("the robot's first pose ({x}, {y}) is outside the region")]
    OutsideRegion {
        /// x, m.
        x: f64,
        /// y, m.
        y: f64,
    },
}

impl RosSide {
    /// Opens robot `id`'s node, its swarm publishers (with `ros2.publish`) and its body.
    ///
    /// # Errors
    /// [`RosSideError::Ros`] when Zenoh refuses a declaration.
    pub fn open(id: u32, ros2: &Ros2Params, body: Option<&Ros2BodyParams>) -> Result<Self, RosSideError> {
        let mut node = RosNode::open(&RosNodeConfig {
            connect: ros2.connect.clone(),
            domain_id: ros2.domain_id,
            namespace: ros2.namespace.clone(),
            name: format!("cvt_agent_{id}"),
            distro: ros2.distro,
        })?;
        let topics = if ros2.publish {
            Some(SwarmTopics {
                pose: node.publisher("cvt/pose", &QOS)?,
                cell: node.publisher("cvt/cell", &QOS)?,
                target: node.publisher("cvt/target", &QOS)?,
                estimate: node.publisher("cvt/light_estimate", &QOS)?,
            })
        } else {
            None
        };
        let body = match body {
            Some(params) => Some(RosBody {
                poses: match params.pose_type {
                    PoseType::Odometry => PoseInput::Odometry(node.subscription(&params.pose_topic, &QOS)?),
                    PoseType::PoseStamped => PoseInput::PoseStamped(node.subscription(&params.pose_topic, &QOS)?),
                },
                cmd_vel: node.publisher(&params.cmd_vel_topic, &QOS)?,
                params: params.clone(),
                latest: None,
                previous: None,
                plan: None,
                last_command_s: f64::NEG_INFINITY,
                stopped_by_watchdog: false,
                report: BodyReport::default(),
            }),
            None => None,
        };
        Ok(Self { node, topics, body, published: 0 })
    }

    /// Waits (blocking, up to `first-pose-timeout-s`) for the body's first pose; gives up
    /// at once when `stop` is raised.
    ///
    /// # Errors
    /// [`RosSideError::NoPose`] when none came in time.
    pub fn wait_first_pose(&mut self, now_s: impl Fn() -> f64, stop: &AtomicBool) -> Result<FirstPose, RosSideError> {
        let Some(body) = &mut self.body else { return Ok(FirstPose::NoBody) };
        let start = now_s();
        let deadline = start + body.params.first_pose_timeout_s;
        loop {
            let t = now_s();
            body.take_poses(t);
            if let Some((_, _, state)) = body.latest {
                return Ok(FirstPose::Pose(state));
            }
            if stop.load(Ordering::SeqCst) {
                return Ok(FirstPose::Stopped);
            }
            if t >= deadline {
                return Err(RosSideError::NoPose {
                    topic: self.node.resolve(&body.params.pose_topic),
                    waited_s: body.params.first_pose_timeout_s,
                });
            }
            // Zenoh's callbacks fill the queue on their own threads; look again shortly
            // (bounded by the deadline, never past it).
            std::thread::park_timeout(std::time::Duration::from_secs_f64((deadline - t).clamp(0.0, 0.01)));
        }
    }

    /// Takes the poses that arrived and returns the newest measured state, if a new one came.
    pub fn measured(&mut self, now_s: f64) -> Option<BodyState> {
        let body = self.body.as_mut()?;
        body.take_poses(now_s).then(|| body.latest.map(|(_, _, s)| s)).flatten()
    }

    /// Publishes the swarm topics of a round and starts following its plan.
    ///
    /// # Errors
    /// [`RosError`] when a sample cannot be sent.
    pub fn on_event(&mut self, event: &NodeEvent, dt_s: f64) -> Result<(), RosError> {
        let NodeEvent::Retargeted { at, retarget, from, path, .. } = event else { return Ok(()) };
        if let Some(body) = &mut self.body {
            body.plan = Some(Plan { start_s: at.mono_s, dt_s, from: *from, path: path.clone() });
        }
        let Some(topics) = &mut self.topics else { return Ok(()) };
        let ns = at.wall_ns();
        let end = path.last().copied().unwrap_or(*from);
        let orientation = Quaternion::facing(end.velocity.x, end.velocity.y);
        let pose = Pose { position: ros_point(end.position), orientation };
        topics.pose.publish(&PoseStamped { header: header(ns), pose }, ns)?;
        let points =
            retarget.cell.vertices().iter().map(|p| Point32 { x: p.x as f32, y: p.y as f32, z: 0.0 }).collect();
        topics.cell.publish(&PolygonStamped { header: header(ns), polygon: Polygon { points } }, ns)?;
        let target = retarget.target.point();
        topics.target.publish(&PointStamped { header: header(ns), point: ros_point(target) }, ns)?;
        self.published += 3;
        if let Some(estimate) = retarget.light.estimate() {
            topics.estimate.publish(&PointStamped { header: header(ns), point: ros_point(estimate.position) }, ns)?;
            self.published += 1;
        }
        Ok(())
    }

    /// Sends the body's command when one is due at `now`: toward the plan, or zero when
    /// the pose is stale (the watchdog).
    ///
    /// # Errors
    /// [`RosError`] when the command cannot be sent.
    pub fn control(&mut self, now: Now) -> Result<(), RosError> {
        let Some(body) = &mut self.body else { return Ok(()) };
        // Against the due time `control_due_s` reports, so a wake-up at it always sends.
        if now.mono_s < body.last_command_s + body.params.control_period_s {
            return Ok(());
        }
        let fresh = body.latest.filter(|(t, _, _)| now.mono_s - t <= body.params.pose_timeout_s);
        let command = match (fresh, &body.plan) {
            (Some((_, pose, _)), Some(plan)) => {
                body.stopped_by_watchdog = false;
                body.params.tracker.command(plan.reference_at(now.mono_s), pose)
            }
            (Some(_), None) => UnicycleCommand::STOP,
            (None, _) => {
                if !body.stopped_by_watchdog {
                    body.stopped_by_watchdog = true;
                    body.report.watchdog_stops += 1;
                    tracing::warn!(topic = body.poses.topic(), "pose stale: robot stopped");
                }
                UnicycleCommand::STOP
            }
        };
        body.send(command, now.wall_ns())?;
        body.last_command_s = now.mono_s;
        Ok(())
    }

    /// Stops the robot (a zero command), when there is one.
    ///
    /// # Errors
    /// [`RosError`] when the command cannot be sent.
    pub fn stop_body(&mut self, wall_ns: u64) -> Result<(), RosError> {
        match &mut self.body {
            Some(body) => body.send(UnicycleCommand::STOP, wall_ns),
            None => Ok(()),
        }
    }

    /// When [`Self::control`] is next due (monotonic seconds), with a ROS 2 body.
    pub fn control_due_s(&self) -> Option<f64> {
        self.body.as_ref().map(|b| b.last_command_s + b.params.control_period_s)
    }

    /// The report so far.
    pub fn report(&self) -> RosReport {
        RosReport {
            namespace: self.node.identity().namespace.clone(),
            published: self.published,
            body: self.body.as_ref().map(|b| {
                let mut r = b.report.clone();
                r.poses = b.poses.stats();
                r.last_pose = b.latest.map(|(_, p, _)| [p.position.x, p.position.y, p.heading_rad]);
                r
            }),
        }
    }
}

impl Drop for RosSide {
    fn drop(&mut self) {
        // However the run ends, the robot is left standing still.
        if let Some(body) = &mut self.body
            && let Err(e) = body.send(UnicycleCommand::STOP, bus_transport::clock::unix_ns())
        {
            tracing::warn!(error = %e, "could not send the final zero command");
        }
    }
}

impl PoseInput {
    fn topic(&self) -> &str {
        match self {
            Self::Odometry(s) => s.topic(),
            Self::PoseStamped(s) => s.topic(),
        }
    }

    fn stats(&self) -> SubscriptionStats {
        match self {
            Self::Odometry(s) => s.stats(),
            Self::PoseStamped(s) => s.stats(),
        }
    }
}

impl RosBody {
    fn send(&mut self, command: UnicycleCommand, wall_ns: u64) -> Result<(), RosError> {
        let twist = Twist {
            linear: Vector3 { x: command.forward_m_per_s, y: 0.0, z: 0.0 },
            angular: Vector3 { x: 0.0, y: 0.0, z: command.turn_rad_per_s },
        };
        self.cmd_vel.publish(&twist, wall_ns)?;
        self.report.commands += 1;
        Ok(())
    }

    /// Takes the poses that arrived at `now_s`; whether a new one was kept.
    fn take_poses(&mut self, now_s: f64) -> bool {
        // (position, heading, velocity if the message has one, else its stamp in s)
        let mut arrived: Vec<(Point, f64, Result<Vector, f64>)> = Vec::new();
        match &self.poses {
            PoseInput::Odometry(s) => {
                let mut got = Vec::new();
                s.drain(&mut got);
                arrived.extend(got.iter().map(|o| {
                    let p = o.pose.pose.position;
                    let heading = o.pose.pose.orientation.yaw();
                    // The twist is in the body frame: turn it into the region's.
                    let (v, w) = (o.twist.twist.linear.x, o.twist.twist.linear.y);
                    let (c, s) = (heading.cos(), heading.sin());
                    (Point::new(p.x, p.y), heading, Ok(Vector::new(c * v - s * w, s * v + c * w)))
                }));
            }
            PoseInput::PoseStamped(s) => {
                let mut got = Vec::new();
                s.drain(&mut got);
                arrived.extend(got.iter().map(|m| {
                    let p = m.pose.position;
                    let stamp_s = m.header.stamp.as_nanos() as f64 * 1e-9;
                    (Point::new(p.x, p.y), m.pose.orientation.yaw(), Err(stamp_s))
                }));
            }
        }
        let mut kept = false;
        for (position, heading, velocity) in arrived {
            let velocity = match velocity {
                Ok(v) => v,
                Err(stamp_s) => {
                    // Motion capture: the velocity between successive poses by their
                    // stamps (several arrive per drain), at most the robot's top speed;
                    // poses closer than 1 ms keep the last velocity.
                    let v = match self.previous {
                        Some((t, _, v)) if stamp_s - t < MIN_POSE_INTERVAL_S => v,
                        Some((t, q, _)) => (position - q) / (stamp_s - t),
                        None => Vector::zeros(),
                    };
                    let top = self.params.tracker.max_speed_m_per_s;
                    let v = if v.norm() > top { v * (top / v.norm()) } else { v };
                    if stamp_s.is_finite() && position.x.is_finite() && position.y.is_finite() {
                        self.previous = Some((stamp_s, position, v));
                    }
                    v
                }
            };
            let finite = [position.x, position.y, heading, velocity.x, velocity.y].iter().all(|v| v.is_finite());
            if !finite {
                self.report.poses_refused += 1;
                continue;
            }
            let pose = UnicyclePose { position, heading_rad: heading };
            self.latest = Some((now_s, pose, BodyState { position, velocity }));
            kept = true;
        }
        kept
    }
}

//! The sans-IO agent core: one robot's state machine.
//!
//! Fed with neighbour poses ([`AgentCore::on_neighbour_pose`]), sensor readings
//! ([`AgentCore::on_reading`]) and two kinds of tick from its driver:
//! [`AgentCore::retarget`] (estimate the light, build the cell, pick the centroid; the
//! paper does this every 0.2 s) and [`AgentCore::step`] (apply the control law to the body
//! for one time step; 0.05 s in the paper). It never reads a clock or touches a transport:
//! time is an argument, and the driver (simulator or process loop) decides when to tick.
//!
//! Input that cannot be trusted is rejected with a typed error *and counted* in
//! [`Rejections`], so a driver can log it and a run's summary can show it.
//!
//! Why one long file: the core is one state (neighbours, readings, estimate, body) and the
//! few operations on it; about 690 lines, most of them docs (the tests are in
//! `core/tests.rs`).

use std::collections::BTreeMap;
use std::collections::btree_map::Entry;

use crate::control::{BodyState, ControlGains, control_input_following, integrate_double_integrator};
use crate::density::{CellMoments, CellTarget, CentroidMethod, Density, Gaussian, SampleGrid, Uniform, cell_target};
use crate::estimation::{Estimator, LightEstimate, LightEstimateError, Reading, estimate_light};
use crate::geometry::{ConvexPolygon, Point, Site, Vector, robot_cell};
use crate::safety::CellBuffer;
use crate::tracking::{AlphaBeta, Tracking};

/// What a robot needs to know about the task, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentConfig {
    /// This robot's id, unique in the swarm.
    pub id: u32,
    /// The region to cover (convex).
    pub region: ConvexPolygon,
    /// Control gains and limits.
    pub gains: ControlGains,
    /// Drop-off rate of the coverage Gaussian around the estimated light (eq. 4), 1/m^2.
    pub coverage_sigma: f64,
    /// How the light is estimated.
    pub estimator: Estimator,
    /// How the cell's centroid is computed.
    pub centroid_method: CentroidMethod,
    /// How a moving light is followed ([`Tracking::Lloyd`], the paper's law, by default).
    pub tracking: Tracking,
    /// Communication range, metres: `Some(R)` ignores neighbours farther than `R` and
    /// uses the range-limited cell ([`crate::geometry::range_limited_cell`]); `None` (default) is unlimited.
    pub range_m: Option<f64>,
    /// Robots of a radius: `Some` retargets in the buffered cell ([`CellBuffer`]), the
    /// cell shrunk by the radius plus the distance each neighbour may have moved since its
    /// pose was sent; `None` (default) is the paper's point robots.
    pub cell_buffer: Option<CellBuffer>,
    /// What a message off the network may claim ([`PoseLimits::default`]: 10 m/s, 2 s, 64).
    pub pose_limits: PoseLimits,
}

/// Sanity limits on the poses a robot takes in.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct PoseLimits {
    /// A pose reporting a faster speed is absurd and refused, m/s (default 10: no robot
    /// of a lab swarm goes that fast).
    pub max_speed_m_per_s: f64,
    /// A robot or sensor id belongs to the source (publisher) whose message was accepted
    /// for it last; another source's message with that id is refused until the owner has
    /// been silent this long, or was dropped, seconds (default 2: a restarted robot takes
    /// its id back). See `node::screen`.
    pub source_hold_s: f64,
    /// Largest step a sequence number (a reading's, an async pose's) may take past the
    /// last one accepted from its owner while the owner is heard: a gap of lost frames
    /// (default 64: 1.3 s of 50 Hz readings). A larger jump is refused until the owner has
    /// been silent for `source-hold-s`, so a forged huge sequence cannot silence it.
    pub max_sequence_step: u64,
}

impl Default for PoseLimits {
    fn default() -> Self {
        Self { max_speed_m_per_s: 10.0, source_hold_s: 2.0, max_sequence_step: 64 }
    }
}

impl PoseLimits {
    /// Checks that both limits are positive and finite.
    ///
    /// # Errors
    /// A description naming the field.
    pub fn validate(&self) -> Result<(), crate::InvalidValue> {
        for (name, v) in [("max-speed-m-per-s", self.max_speed_m_per_s), ("source-hold-s", self.source_hold_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::InvalidValue::new(name, format!("must be positive and finite, got {v}")));
            }
        }
        if self.max_sequence_step == 0 {
            return Err(crate::InvalidValue::new("max-sequence-step", "must be at least 1"));
        }
        Ok(())
    }
}

/// Why an agent cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentBuildError {
    /// The start position is not finite or lies outside the region.
    #[error("start position ({x}, {y}) is not a finite point of the region")]
    StartOutsideRegion { x: f64, y: f64 },
    /// Bad gains.
    #[error(transparent)]
    Gains(#[from] crate::control::GainsValidateError),
    /// The coverage drop-off is negative or not finite.
    #[error("coverage-sigma must be finite and >= 0, got {0}")]
    BadCoverageSigma(f64),
    /// Bad tracking filter gains.
    #[error("tracking: {0}")]
    Tracking(crate::InvalidValue),
    /// The communication range is not a positive finite distance.
    #[error("communication range must be positive and finite, got {0}")]
    BadRange(f64),
    /// The cell buffer's robot radius is not a positive finite distance.
    #[error("{0}")]
    BadCellBuffer(crate::InvalidValue),
    /// A pose limit is not a positive finite number.
    #[error("pose-limits: {0}")]
    BadPoseLimits(crate::InvalidValue),
}

/// A neighbour's broadcast pose as the robot holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourPose {
    /// The neighbour's id.
    pub id: u32,
    /// Position, metres.
    pub position: Point,
    /// Velocity, m/s.
    pub velocity: Vector,
    /// Round (sync) or sequence number (async) stamped by the sender.
    pub stamp: u64,
    /// When the sender took the pose, seconds on the swarm clock.
    pub sent_at_s: f64,
}

/// A light estimate and what it was computed from ([`AgentCore::shared_estimate`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SharedEstimate {
    readings: Vec<(u32, Point, f64)>,
    estimator: Estimator,
    region: ConvexPolygon,
    estimate: LightEstimate,
}

/// A light reading as the robot holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// The sensor's id.
    pub sensor_id: u32,
    /// Where it was taken, metres.
    pub position: Point,
    /// Intensity, positive.
    pub intensity: f64,
    /// The sensor's sequence number.
    pub sequence: u64,
}

/// Why a neighbour pose was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PoseRejectError {
    /// The pose carries this robot's own id.
    #[error("pose claims this robot's own id {0}")]
    OwnId(u32),
    /// Position or velocity is NaN or infinite.
    #[error("pose of robot {0} is not finite")]
    NonFinite(u32),
    /// The position lies outside the region.
    #[error("pose of robot {id} at ({x}, {y}) is outside the region")]
    OutsideRegion { id: u32, x: f64, y: f64 },
    /// Older than the pose already held for that robot.
    #[error("pose of robot {id} with stamp {stamp} is older than the held stamp {held}")]
    Stale { id: u32, stamp: u64, held: u64 },
    /// Faster than [`PoseLimits::max_speed_m_per_s`].
    #[error("pose of robot {id} reports an absurd speed of {speed} m/s")]
    AbsurdVelocity { id: u32, speed: f64 },
}

/// Why a reading was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ReadingRejectError {
    /// Position or intensity is NaN or infinite.
    #[error("reading of sensor {0} is not finite")]
    NonFinite(u32),
    /// Intensity zero or negative.
    #[error("reading of sensor {id} has non-positive intensity {intensity}")]
    NonPositive { id: u32, intensity: f64 },
    /// Older than the reading already held for that sensor.
    #[error("reading of sensor {id} with sequence {sequence} is older than the held {held}")]
    Stale { id: u32, sequence: u64, held: u64 },
}

/// Counts of refused input, by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Rejections {
    /// Poses claiming this robot's id.
    pub pose_own_id: u64,
    /// Poses with NaN or infinite values.
    pub pose_non_finite: u64,
    /// Poses outside the region.
    pub pose_outside_region: u64,
    /// Poses older than the one held.
    pub pose_stale: u64,
    /// Poses reporting an absurd speed ([`PoseLimits::max_speed_m_per_s`]).
    pub pose_absurd_velocity: u64,
    /// Readings with NaN or infinite values.
    pub reading_non_finite: u64,
    /// Readings with intensity <= 0.
    pub reading_non_positive: u64,
    /// Readings older than the one held.
    pub reading_stale: u64,
    /// Retargets whose light estimate failed.
    pub estimate_failed: u64,
}

impl std::ops::Add for Rejections {
    type Output = Self;

    /// Field by field: the counts of several robots.
    fn add(self, o: Self) -> Self {
        Self {
            pose_own_id: self.pose_own_id + o.pose_own_id,
            pose_non_finite: self.pose_non_finite + o.pose_non_finite,
            pose_outside_region: self.pose_outside_region + o.pose_outside_region,
            pose_stale: self.pose_stale + o.pose_stale,
            pose_absurd_velocity: self.pose_absurd_velocity + o.pose_absurd_velocity,
            reading_non_finite: self.reading_non_finite + o.reading_non_finite,
            reading_non_positive: self.reading_non_positive + o.reading_non_positive,
            reading_stale: self.reading_stale + o.reading_stale,
            estimate_failed: self.estimate_failed + o.estimate_failed,
        }
    }
}

/// Where the density of a retarget came from.
#[derive(Debug, Clone, PartialEq)]
pub enum LightKnowledge {
    /// Estimated from the readings held now.
    Fresh(LightEstimate),
    /// The readings held now do not give an estimate; the last good one is used.
    Previous(LightEstimate, LightEstimateError),
    /// No estimate yet: the robot covers the region with the uniform density (spreads
    /// out) until readings arrive.
    Unknown(LightEstimateError),
}

impl LightKnowledge {
    /// The estimate in use, if any.
    pub fn estimate(&self) -> Option<&LightEstimate> {
        match self {
            Self::Fresh(e) | Self::Previous(e, _) => Some(e),
            Self::Unknown(_) => None,
        }
    }
}

/// The outcome of one retarget.
#[derive(Debug, Clone, PartialEq)]
pub struct Retarget {
    /// Where the robot now heads.
    pub target: CellTarget,
    /// The robot's Voronoi cell (eq. 1).
    pub cell: ConvexPolygon,
    /// The cell's moments under the density in use.
    pub moments: CellMoments,
    /// This cell's term of the coverage cost H (eq. 3) at the robot's position.
    pub cost: f64,
    /// The light estimate in use.
    pub light: LightKnowledge,
    /// Where the Gaussian density was centred (`None`: the uniform density).
    pub density_centre: Option<Point>,
}

/// One robot's pure state machine.
#[derive(Debug, Clone)]
pub struct AgentCore {
    config: AgentConfig,
    samples: Option<SampleGrid>,
    body: BodyState,
    target: Point,
    neighbours: BTreeMap<u32, NeighbourPose>,
    readings: BTreeMap<u32, SensorReading>,
    readings_changed: bool,
    estimate: Option<LightEstimate>,
    rejections: Rejections,
    retargets: u64,
    /// Body time: the sum of every `step`, seconds (the feed-forward filter's clock).
    clock_s: f64,
    /// The light's filtered position and velocity (feed-forward tracking).
    light_filter: Option<AlphaBeta>,
    /// The previous retarget's target and body time.
    last_retarget: Option<(Point, f64)>,
    /// The target's velocity `c'` fed to the control law (zero under Lloyd).
    target_velocity: Vector,
}

impl AgentCore {
    /// A robot at rest at `start`.
    ///
    /// # Errors
    /// [`AgentBuildError`] if `start` is not a finite point of the region, the gains are
    /// invalid or the coverage drop-off is negative.
    pub fn new(config: AgentConfig, start: Point) -> Result<Self, AgentBuildError> {
        if !(start.x.is_finite() && start.y.is_finite() && config.region.contains(start)) {
            return Err(AgentBuildError::StartOutsideRegion { x: start.x, y: start.y });
        }
        config.gains.validate()?;
        if !(config.coverage_sigma.is_finite() && config.coverage_sigma >= 0.0) {
            return Err(AgentBuildError::BadCoverageSigma(config.coverage_sigma));
        }
        config.tracking.validate().map_err(AgentBuildError::Tracking)?;
        if let Some(r) = config.range_m
            && !(r.is_finite() && r > 0.0)
        {
            return Err(AgentBuildError::BadRange(r));
        }
        if let Some(b) = config.cell_buffer {
            b.validate().map_err(AgentBuildError::BadCellBuffer)?;
        }
        config.pose_limits.validate().map_err(AgentBuildError::BadPoseLimits)?;
        let samples = match config.centroid_method {
            CentroidMethod::Sampled { points_per_side } => Some(SampleGrid::new(&config.region, points_per_side)),
            CentroidMethod::Exact => None,
        };
        Ok(Self {
            config,
            samples,
            body: BodyState::at_rest(start),
            target: start,
            neighbours: BTreeMap::new(),
            readings: BTreeMap::new(),
            readings_changed: false,
            estimate: None,
            rejections: Rejections::default(),
            retargets: 0,
            clock_s: 0.0,
            light_filter: None,
            last_retarget: None,
            target_velocity: Vector::zeros(),
        })
    }

    /// This robot's id.
    pub fn id(&self) -> u32 {
        self.config.id
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// Current position and velocity.
    pub fn body(&self) -> BodyState {
        self.body
    }

    /// Replaces the body state (a hardware driver reporting the measured pose).
    pub fn set_body(&mut self, body: BodyState) {
        self.body = body;
    }

    /// The current target point.
    pub fn target(&self) -> Point {
        self.target
    }

    /// Number of retargets so far.
    pub fn retargets(&self) -> u64 {
        self.retargets
    }

    /// The refused-input counters.
    pub fn rejections(&self) -> Rejections {
        self.rejections
    }

    /// The neighbour poses held, by id.
    pub fn neighbours(&self) -> &BTreeMap<u32, NeighbourPose> {
        &self.neighbours
    }

    /// The last light estimate.
    pub fn light_estimate(&self) -> Option<&LightEstimate> {
        self.estimate.as_ref()
    }

    /// Takes in a neighbour's pose (replacing the one held for that id).
    ///
    /// # Errors
    /// [`PoseRejectError`] (also counted) for this robot's own id, non-finite values, a
    /// position outside the region, or a stamp older than the one held.
    pub fn on_neighbour_pose(&mut self, pose: NeighbourPose) -> Result<(), PoseRejectError> {
        let result = self.check_pose(&pose).and_then(|()| self.check_fresh(&pose));
        if result.is_ok() {
            self.neighbours.insert(pose.id, pose);
        }
        self.count(result)
    }

    /// Holds `pose` for its robot, replacing the one held, without checks: for a driver
    /// whose trust screen (`node::screen`) has already checked it, and whose protocol
    /// decides which pose of a robot is current.
    pub fn set_neighbour(&mut self, pose: NeighbourPose) {
        self.neighbours.insert(pose.id, pose);
    }

    /// Holds exactly `poses` (the sync barrier's set for a round), without checks.
    pub fn set_neighbours(&mut self, poses: impl IntoIterator<Item = NeighbourPose>) {
        self.neighbours = poses.into_iter().map(|p| (p.id, p)).collect();
    }

    /// Counts a refusal by kind and passes the result on.
    fn count(&mut self, result: Result<(), PoseRejectError>) -> Result<(), PoseRejectError> {
        let r = &mut self.rejections;
        match result {
            Ok(()) => {}
            Err(PoseRejectError::OwnId(_)) => r.pose_own_id += 1,
            Err(PoseRejectError::NonFinite(_)) => r.pose_non_finite += 1,
            Err(PoseRejectError::OutsideRegion { .. }) => r.pose_outside_region += 1,
            Err(PoseRejectError::Stale { .. }) => r.pose_stale += 1,
            Err(PoseRejectError::AbsurdVelocity { .. }) => r.pose_absurd_velocity += 1,
        }
        result
    }

    fn check_fresh(&self, pose: &NeighbourPose) -> Result<(), PoseRejectError> {
        if let Some(held) = self.neighbours.get(&pose.id)
            && pose.stamp < held.stamp
        {
            return Err(PoseRejectError::Stale { id: pose.id, stamp: pose.stamp, held: held.stamp });
        }
        Ok(())
    }

    fn check_pose(&self, pose: &NeighbourPose) -> Result<(), PoseRejectError> {
        if pose.id == self.config.id {
            return Err(PoseRejectError::OwnId(pose.id));
        }
        let finite = [pose.position.x, pose.position.y, pose.velocity.x, pose.velocity.y, pose.sent_at_s]
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return Err(PoseRejectError::NonFinite(pose.id));
        }
        if !self.config.region.contains(pose.position) {
            return Err(PoseRejectError::OutsideRegion { id: pose.id, x: pose.position.x, y: pose.position.y });
        }
        let speed = pose.velocity.norm();
        if speed > self.config.pose_limits.max_speed_m_per_s {
            return Err(PoseRejectError::AbsurdVelocity { id: pose.id, speed });
        }
        Ok(())
    }

    /// Forgets a neighbour (it left, or its pose is too old to trust).
    pub fn forget_neighbour(&mut self, id: u32) -> Option<NeighbourPose> {
        self.neighbours.remove(&id)
    }

    /// Forgets every neighbour whose pose was sent before `oldest_s`; returns their ids.
    pub fn forget_neighbours_older_than(&mut self, oldest_s: f64) -> Vec<u32> {
        let old: Vec<u32> = self.neighbours.values().filter(|p| p.sent_at_s < oldest_s).map(|p| p.id).collect();
        for id in &old {
            self.neighbours.remove(id);
        }
        old
    }

    /// Takes in a sensor reading (replacing the one held for that sensor).
    ///
    /// # Errors
    /// [`ReadingRejectError`] (also counted) for non-finite values, intensity <= 0, or a
    /// sequence older than the one held.
    pub fn on_reading(&mut self, reading: SensorReading) -> Result<(), ReadingRejectError> {
        let id = reading.sensor_id;
        if !(reading.position.x.is_finite() && reading.position.y.is_finite() && reading.intensity.is_finite()) {
            self.rejections.reading_non_finite += 1;
            return Err(ReadingRejectError::NonFinite(id));
        }
        if reading.intensity <= 0.0 {
            self.rejections.reading_non_positive += 1;
            return Err(ReadingRejectError::NonPositive { id, intensity: reading.intensity });
        }
        match self.readings.entry(id) {
            Entry::Occupied(mut held) => {
                let held = held.get_mut();
                if reading.sequence < held.sequence {
                    self.rejections.reading_stale += 1;
                    return Err(ReadingRejectError::Stale { id, sequence: reading.sequence, held: held.sequence });
                }
                self.readings_changed |= held.intensity != reading.intensity || held.position != reading.position;
                *held = reading;
            }
            Entry::Vacant(slot) => {
                self.readings_changed = true;
                slot.insert(reading);
            }
        }
        Ok(())
    }

    /// This robot's light estimate with what it was computed from, when it is up to date
    /// with the readings held (`None` before the first estimate, or once a reading
    /// changed since).
    #[must_use]
    pub fn shared_estimate(&self) -> Option<SharedEstimate> {
        let estimate = self.estimate.filter(|_| !self.readings_changed)?;
        Some(SharedEstimate {
            readings: self.readings.values().map(|r| (r.sensor_id, r.position, r.intensity)).collect(),
            estimator: self.config.estimator,
            region: self.config.region.clone(),
            estimate,
        })
    }

    /// Takes `shared` as this robot's estimate if this robot holds the same readings (ids,
    /// positions, intensities), region and estimator: the estimate is a function of those
    /// alone, so it is exactly what this robot's next retarget would compute, without the
    /// search. A simulator whose robots all hear the same sensors estimates once a round
    /// this way. Returns whether it took it.
    pub fn adopt_estimate(&mut self, shared: &SharedEstimate) -> bool {
        let same = self.readings_changed
            && self.readings.len() == shared.readings.len()
            && self.readings.values().zip(&shared.readings).all(|(r, &(id, position, intensity))| {
                r.sensor_id == id && r.position == position && r.intensity == intensity
            })
            && self.config.estimator == shared.estimator
            && self.config.region == shared.region;
        if same {
            self.estimate = Some(shared.estimate);
            self.readings_changed = false;
        }
        same
    }

    /// Drops a sensor's reading (the sensor went silent).
    pub fn forget_reading(&mut self, sensor_id: u32) {
        if self.readings.remove(&sensor_id).is_some() {
            self.readings_changed = true;
        }
    }

    /// Retargets against the neighbour poses held: estimate the light (only if the
    /// readings changed), build the Voronoi cell, take its centroid as the new target.
    /// With a [`CellBuffer`], a pose's age is taken on the body clock (the sum of every
    /// [`AgentCore::step`]), which is the simulator's; a process uses
    /// [`AgentCore::retarget_at`].
    pub fn retarget(&mut self) -> Retarget {
        self.retarget_at(self.clock_s)
    }

    /// [`AgentCore::retarget`] at `now_s` on the clock of the neighbours'
    /// [`NeighbourPose::sent_at_s`]: a [`CellBuffer`] adds to each neighbour's margin the
    /// distance it may have moved in `now_s - sent_at_s` (at the speed limit of the gains,
    /// or else at the speed it reported).
    pub fn retarget_at(&mut self, now_s: f64) -> Retarget {
        let me = self.site();
        let speed_limit = self.config.gains.max_speed_m_per_s;
        let now = now_s;
        let buffer = self.config.cell_buffer;
        let mut sorted: Vec<(Site, f64)> = self
            .neighbours
            .values()
            .map(|p| {
                let margin = buffer
                    .map_or(0.0, |b| b.margin(now - p.sent_at_s, speed_limit.unwrap_or_else(|| p.velocity.norm())));
                (Site { id: p.id, position: p.position }, margin)
            })
            .collect();
        sorted.sort_by(|(a, _), (b, _)| {
            (a.position - me.position).norm_squared().total_cmp(&(b.position - me.position).norm_squared())
        });
        let max_margin = sorted.iter().map(|(_, m)| *m).fold(0.0, f64::max);
        self.retarget_against(sorted, max_margin)
    }

    /// Retargets against neighbours given nearest first (for example by a spatial index
    /// in the simulator), reading only as many as the cell needs. Their poses count as
    /// fresh: a [`CellBuffer`]'s margin is the robot radius.
    pub fn retarget_with<I: IntoIterator<Item = Site>>(&mut self, nearest: I) -> Retarget {
        let margin = self.config.cell_buffer.map_or(0.0, |b| b.robot_radius_m);
        self.retarget_against(nearest.into_iter().map(|s| (s, margin)), margin)
    }

    fn retarget_against<I: IntoIterator<Item = (Site, f64)>>(&mut self, nearest: I, max_margin: f64) -> Retarget {
        let light = self.update_estimate();
        let me = self.site();
        let cell = robot_cell(&me, nearest, &self.config.region, self.config.range_m, max_margin);
        let position = self.body.position;
        let centre = light.estimate().map(|est| self.density_centre(est.position));
        let (target, moments) = match centre {
            Some(centre) => {
                let density = Gaussian::new(centre, self.config.coverage_sigma);
                cell_target(
                    &density as &dyn Density,
                    &cell,
                    position,
                    self.config.centroid_method,
                    self.samples.as_ref(),
                )
            }
            None => cell_target(
                &Uniform as &dyn Density,
                &cell,
                position,
                self.config.centroid_method,
                self.samples.as_ref(),
            ),
        };
        self.target = target.point();
        self.follow_target();
        self.retargets += 1;
        Retarget { target, cost: moments.cost_about(position), moments, cell, light, density_centre: centre }
    }

    /// Where the density goes: the estimate (Lloyd), or where the filtered light will be
    /// one retarget period from now (feed-forward), kept in the region.
    fn density_centre(&mut self, estimate: Point) -> Point {
        let Tracking::FeedForward { alpha, beta } = self.config.tracking else { return estimate };
        let now = self.clock_s;
        let filter = self.light_filter.get_or_insert_with(|| AlphaBeta::new(alpha, beta, estimate, now));
        filter.update(estimate, now);
        let period = self.last_retarget.map_or(0.0, |(_, t)| now - t);
        self.config.region.closest_point(filter.predict(period))
    }

    /// Feed-forward: the target's velocity over the last retarget period, at most twice
    /// the light's filtered speed (a first estimate or a jump of the cell is not a motion
    /// to follow; for a static light this is zero and the law is the paper's).
    fn follow_target(&mut self) {
        if self.config.tracking == Tracking::Lloyd {
            return;
        }
        let now = self.clock_s;
        self.target_velocity = match (self.last_retarget, self.light_filter) {
            (Some((c0, t0)), Some(f)) if now > t0 => {
                let v = (self.target - c0) / (now - t0);
                let cap = 2.0 * f.velocity.norm();
                if v.norm() > cap && v.norm() > 0.0 { v * (cap / v.norm()) } else { v }
            }
            _ => Vector::zeros(),
        };
        self.last_retarget = Some((self.target, now));
    }

    fn site(&self) -> Site {
        Site { id: self.config.id, position: self.body.position }
    }

    fn update_estimate(&mut self) -> LightKnowledge {
        if !self.readings_changed
            && let Some(est) = self.estimate
        {
            return LightKnowledge::Fresh(est);
        }
        let readings: Vec<Reading> =
            self.readings.values().map(|r| Reading { position: r.position, intensity: r.intensity }).collect();
        match estimate_light(&readings, &self.config.region, &self.config.estimator) {
            Ok(est) => {
                self.readings_changed = false;
                self.estimate = Some(est);
                LightKnowledge::Fresh(est)
            }
            Err(err) => {
                self.rejections.estimate_failed += 1;
                match self.estimate {
                    Some(est) => LightKnowledge::Previous(est, err),
                    None => LightKnowledge::Unknown(err),
                }
            }
        }
    }

    /// Applies the control law toward the current target for `dt_s` seconds and returns
    /// the new body state.
    pub fn step(&mut self, dt_s: f64) -> BodyState {
        let u = control_input_following(&self.body, self.target, self.target_velocity, &self.config.gains);
        self.clock_s += dt_s;
        self.body =
            integrate_double_integrator(&self.body, u, dt_s, self.config.gains.max_speed_m_per_s, &self.config.region);
        self.body
    }
}

#[cfg(test)]
mod tests;

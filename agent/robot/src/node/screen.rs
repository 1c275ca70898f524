//! Who may say what: the trust screen every message off the bus passes before anything
//! acts on it. The robot node and the harness's observer use the same screen.
//!
//! Why one long file: every refusal kind, its rule and its count live together; about
//! 600 lines before the tests.
//!
//! A claimed id in a frame is not an identity. Identity comes from the transport: the
//! topic a frame arrived on (every robot and sensor publishes on a topic of its own, and
//! the bus drops a message found on another's topic), and the [`Source`] the transport
//! names (the iceoryx2 publisher port; over Zenoh the publisher of the attachment, which
//! mutual TLS with an access-control list ties to the member's certificate). On top of
//! identity the screen checks, per message:
//!
//! - **Roster**: robot ids below [`ScreenParams::max_robots`], sensor ids below
//!   [`ScreenParams::max_sensors`]; anyone else is a stranger and cannot become a member.
//! - **One source per id**: an id belongs to the source whose message was accepted for it
//!   last; another source's message with that id is refused until the owner has been
//!   silent for [`PoseLimits::source_hold_s`] (a restarted robot takes its id back).
//! - **Plausible values**: finite, inside the region, slower than
//!   [`PoseLimits::max_speed_m_per_s`]; readings positive; a sensor stays where it first
//!   read (or where the configuration puts it).
//! - **Bounded steps**: a sequence number (readings, async poses) may move at most
//!   [`PoseLimits::max_sequence_step`] past the last one accepted from its owner while
//!   the owner is heard, and a sync round at most to the [`RoundCeiling`] the node gives:
//!   what the run can have reached by now. A huge stamp cannot freeze, silence or hijack
//!   anyone.
//!
//! Every refusal is counted by kind in [`Refusals`], and every message is either
//! accepted, ignored (counted in [`Ignored`]) or refused, so the counts add up to the
//! messages screened.

use std::collections::BTreeMap;

use bus_schema::message::{BeaconMsg, JoinMsg, LeaveMsg, LightTruthMsg, Message, PoseMsg, ReadingMsg, Stamp};

use crate::config::Mode;
use crate::core::{NeighbourPose, PoseLimits, SensorReading};
use crate::geometry::{ConvexPolygon, Point, Vector};

/// The publisher of a frame, as the transport names it: an opaque identity, never read
/// from the message itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
pub struct Source(pub u64);

/// What the screen knows of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct ScreenParams {
    /// The robot that screens (its own messages are ignored), `None` for an observer.
    pub me: Option<u32>,
    /// The region poses must lie in.
    pub region: ConvexPolygon,
    /// The run's coordination mode: sync poses carry rounds, async poses sequences.
    pub mode: Mode,
    /// Robot ids are below this.
    pub max_robots: u32,
    /// Sensor ids are below this.
    pub max_sensors: u32,
    /// Where each sensor is, by id, if the configuration says; otherwise a sensor's
    /// position is bound by its first accepted reading.
    pub sensor_positions: Option<Vec<Point>>,
    /// Speed, source-hold and sequence-step limits.
    pub limits: PoseLimits,
}

/// The highest sync round a pose may carry now: what the run can have reached. The
/// robot node computes it from its own round, the highest round it has accepted and the
/// time since, and the run's round limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoundCeiling(pub u64);

/// Why a message was refused. Each kind is counted in [`Refusals`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// A robot id at or above the roster's `max_robots`.
    #[error("robot {id} is not in the roster (ids below {max})")]
    UnknownRobot { id: u32, max: u32 },
    /// A sensor id at or above the roster's `max_sensors`.
    #[error("sensor {id} is not in the roster (ids below {max})")]
    UnknownSensor { id: u32, max: u32 },
    /// Another source holds the id.
    #[error("message for id {id} from source {from:x}, but source {owner:x} holds that id")]
    ForeignSource { id: u32, from: u64, owner: u64 },
    /// NaN or infinite values.
    #[error("message for id {id} is not finite")]
    NonFinite { id: u32 },
    /// A position outside the region.
    #[error("pose of robot {id} at ({x}, {y}) is outside the region")]
    OutsideRegion { id: u32, x: f64, y: f64 },
    /// Faster than [`PoseLimits::max_speed_m_per_s`].
    #[error("pose of robot {id} reports an absurd speed of {speed} m/s")]
    AbsurdVelocity { id: u32, speed: f64 },
    /// A sequence at or below the last one accepted from the owner.
    #[error("message for id {id} with sequence {stamp} is not after the held {held}")]
    Stale { id: u32, stamp: u64, held: u64 },
    /// A sequence further past the last one accepted than a gap of lost frames.
    #[error("message for id {id} jumps from sequence {held} to {stamp}")]
    SequenceJump { id: u32, stamp: u64, held: u64 },
    /// A sync round beyond what the run can have reached.
    #[error("message for robot {id} claims round {round}, beyond the reachable {ceiling}")]
    RoundBeyondReach { id: u32, round: u64, ceiling: u64 },
    /// A sequence beyond what any member can have counted ([`MAX_SEQUENCE`]).
    #[error("message for id {id} claims sequence {sequence}, beyond the reachable {ceiling}")]
    SequenceBeyondReach { id: u32, sequence: u64, ceiling: u64 },
    /// A pose carrying the other mode's stamp.
    #[error("pose of robot {id} carries the other mode's stamp")]
    WrongMode { id: u32 },
    /// A reading with intensity <= 0.
    #[error("reading of sensor {id} has non-positive intensity {intensity}")]
    NonPositiveReading { id: u32, intensity: f64 },
    /// A reading from another position than the sensor's.
    #[error("reading of sensor {id} at ({x}, {y}), away from the sensor")]
    SensorMoved { id: u32, x: f64, y: f64 },
    /// A light truth whose law (`c`, `sigma`) differs from the first one accepted.
    #[error("light truth changes the light's law")]
    LightChanged,
}

/// Refused messages, by [`Refusal`] kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Refusals {
    pub unknown_robot: u64,
    pub unknown_sensor: u64,
    pub foreign_source: u64,
    pub non_finite: u64,
    pub outside_region: u64,
    pub absurd_velocity: u64,
    pub stale: u64,
    pub sequence_jump: u64,
    pub round_beyond_reach: u64,
    pub sequence_beyond_reach: u64,
    pub wrong_mode: u64,
    pub non_positive_reading: u64,
    pub sensor_moved: u64,
    pub light_changed: u64,
}

impl Refusals {
    /// Every refused message.
    #[must_use]
    pub fn total(&self) -> u64 {
        let Refusals {
            unknown_robot,
            unknown_sensor,
            foreign_source,
            non_finite,
            outside_region,
            absurd_velocity,
            stale,
            sequence_jump,
            round_beyond_reach,
            sequence_beyond_reach,
            wrong_mode,
            non_positive_reading,
            sensor_moved,
            light_changed,
        } = *self;
        unknown_robot
            + unknown_sensor
            + foreign_source
            + non_finite
            + outside_region
            + absurd_velocity
            + stale
            + sequence_jump
            + round_beyond_reach
            + sequence_beyond_reach
            + wrong_mode
            + non_positive_reading
            + sensor_moved
            + light_changed
    }

    fn count(&mut self, r: &Refusal) {
        let slot = match r {
            Refusal::UnknownRobot { .. } => &mut self.unknown_robot,
            Refusal::UnknownSensor { .. } => &mut self.unknown_sensor,
            Refusal::ForeignSource { .. } => &mut self.foreign_source,
            Refusal::NonFinite { .. } => &mut self.non_finite,
            Refusal::OutsideRegion { .. } => &mut self.outside_region,
            Refusal::AbsurdVelocity { .. } => &mut self.absurd_velocity,
            Refusal::Stale { .. } => &mut self.stale,
            Refusal::SequenceJump { .. } => &mut self.sequence_jump,
            Refusal::RoundBeyondReach { .. } => &mut self.round_beyond_reach,
            Refusal::SequenceBeyondReach { .. } => &mut self.sequence_beyond_reach,
            Refusal::WrongMode { .. } => &mut self.wrong_mode,
            Refusal::NonPositiveReading { .. } => &mut self.non_positive_reading,
            Refusal::SensorMoved { .. } => &mut self.sensor_moved,
            Refusal::LightChanged => &mut self.light_changed,
        };
        *slot += 1;
    }
}

impl std::ops::Add for Refusals {
    type Output = Self;

    /// Field by field: the counts of several screens.
    fn add(self, o: Self) -> Self {
        Self {
            unknown_robot: self.unknown_robot + o.unknown_robot,
            unknown_sensor: self.unknown_sensor + o.unknown_sensor,
            foreign_source: self.foreign_source + o.foreign_source,
            non_finite: self.non_finite + o.non_finite,
            outside_region: self.outside_region + o.outside_region,
            absurd_velocity: self.absurd_velocity + o.absurd_velocity,
            stale: self.stale + o.stale,
            sequence_jump: self.sequence_jump + o.sequence_jump,
            round_beyond_reach: self.round_beyond_reach + o.round_beyond_reach,
            sequence_beyond_reach: self.sequence_beyond_reach + o.sequence_beyond_reach,
            wrong_mode: self.wrong_mode + o.wrong_mode,
            non_positive_reading: self.non_positive_reading + o.non_positive_reading,
            sensor_moved: self.sensor_moved + o.sensor_moved,
            light_changed: self.light_changed + o.light_changed,
        }
    }
}

/// Messages screened but not for this screen's owner, by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Ignored {
    /// This robot's own messages (a transport may echo them).
    pub own: u64,
    /// Light truths heard by a robot (they are for sensors and observers).
    pub light_truth: u64,
}

impl Ignored {
    /// Every ignored message.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.own + self.light_truth
    }
}

/// A message that passed the screen, in the robot's terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Screened {
    /// A neighbour's pose. Sync: `pose.stamp` is its round; with `previous` the pose of
    /// the round before, carried in the same frame.
    Pose { pose: NeighbourPose, previous: Option<NeighbourPose> },
    /// A sensor reading.
    Reading(SensorReading),
    /// A robot announces it takes part from `round` on.
    Join { id: u32, round: u64 },
    /// A robot leaves after `round`.
    Leave { id: u32, round: u64 },
    /// The simulated light's true state.
    LightTruth(LightTruthMsg),
    /// A robot says where it is, on its tile's topic (a hint for discovery only).
    Beacon {
        /// The robot.
        id: u32,
        /// Its round or sequence.
        stamp: u64,
        /// Where it is, metres.
        position: Point,
        /// How far its neighbours' poses matter, metres.
        reach_m: f64,
    },
}

/// The screen's verdict on one message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Passed: act on it.
    Accepted(Screened),
    /// Not for this screen's owner (counted in [`Ignored`]).
    Ignored,
    /// Refused (counted in [`Refusals`]).
    Refused(Refusal),
}

/// Whom an id belongs to, and how far its sequence has come.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Owner {
    source: Source,
    last_heard_s: f64,
    /// The highest sequence accepted from this owner (readings, async poses).
    sequence: Option<u64>,
}

/// The screen: per-id ownership, sequence progress and sensor positions.
#[derive(Debug, Clone)]
pub struct Screen {
    params: ScreenParams,
    robots: BTreeMap<u32, Owner>,
    sensors: BTreeMap<u32, Owner>,
    sensor_at: BTreeMap<u32, Point>,
    light: Option<(Source, f64, f64, f64)>,
    accepted: u64,
    refusals: Refusals,
    ignored: Ignored,
}

impl Screen {
    /// A screen that knows no one yet.
    #[must_use]
    pub fn new(params: ScreenParams) -> Self {
        let sensor_at = params
            .sensor_positions
            .iter()
            .flatten()
            .enumerate()
            .map(|(i, p)| (u32::try_from(i).unwrap_or(u32::MAX), *p))
            .collect();
        Self {
            params,
            robots: BTreeMap::new(),
            sensors: BTreeMap::new(),
            sensor_at,
            light: None,
            accepted: 0,
            refusals: Refusals::default(),
            ignored: Ignored::default(),
        }
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &ScreenParams {
        &self.params
    }

    /// Messages accepted so far.
    #[must_use]
    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Messages refused so far, by kind.
    #[must_use]
    pub fn refusals(&self) -> Refusals {
        self.refusals
    }

    /// Messages ignored so far, by kind.
    #[must_use]
    pub fn ignored(&self) -> Ignored {
        self.ignored
    }

    /// Every message screened: accepted + refused + ignored.
    #[must_use]
    pub fn screened(&self) -> u64 {
        self.accepted + self.refusals.total() + self.ignored.total()
    }

    /// Forgets who holds robot `id` (it left, or was dropped): the next source to speak
    /// for it takes it.
    pub fn release_robot(&mut self, id: u32) {
        self.robots.remove(&id);
    }

    /// Screens one message that `source` published, heard at `now_s` (monotonic seconds),
    /// with sync rounds bounded by `ceiling`.
    pub fn screen(&mut self, message: &Message, source: Source, now_s: f64, ceiling: RoundCeiling) -> Verdict {
        let verdict = match message {
            Message::Pose(p) => self.pose(p, source, now_s, ceiling),
            Message::Reading(r) => self.reading(r, source, now_s),
            Message::Join(JoinMsg { robot_id, round, .. }) => self
                .membership(*robot_id, *round, source, now_s, ceiling)
                .map(|()| Screened::Join { id: *robot_id, round: *round }),
            Message::Leave(LeaveMsg { robot_id, round, .. }) => self
                .membership(*robot_id, *round, source, now_s, ceiling)
                .map(|()| Screened::Leave { id: *robot_id, round: *round }),
            Message::LightTruth(t) => self.light_truth(t, source, now_s),
            Message::Beacon(b) => self.beacon(b, ceiling),
        };
        match verdict {
            Ok(s) => {
                self.accepted += 1;
                Verdict::Accepted(s)
            }
            Err(None) => Verdict::Ignored,
            Err(Some(r)) => {
                self.refusals.count(&r);
                Verdict::Refused(r)
            }
        }
    }

    fn own(&mut self, id: u32) -> Result<(), Option<Refusal>> {
        if self.params.me == Some(id) {
            self.ignored.own += 1;
            return Err(None);
        }
        Ok(())
    }

    fn robot_in_roster(&self, id: u32) -> Result<(), Option<Refusal>> {
        if id >= self.params.max_robots {
            return Err(Some(Refusal::UnknownRobot { id, max: self.params.max_robots }));
        }
        Ok(())
    }

    fn pose(
        &mut self,
        p: &PoseMsg,
        source: Source,
        now_s: f64,
        ceiling: RoundCeiling,
    ) -> Result<Screened, Option<Refusal>> {
        let id = p.robot_id;
        self.own(id)?;
        self.robot_in_roster(id)?;
        let pose = neighbour_pose(id, p.stamp.value(), p.position, p.velocity, p.timestamp_ns);
        self.check_motion(&pose)?;
        let previous = match &p.previous {
            Some(q) => {
                let prev =
                    neighbour_pose(id, p.stamp.value().saturating_sub(1), q.position, q.velocity, q.timestamp_ns);
                self.check_motion(&prev)?;
                Some(prev)
            }
            None => None,
        };
        let sequence = match (self.params.mode, p.stamp) {
            (Mode::Sync, Stamp::Round(r)) => {
                if r > ceiling.0 {
                    return Err(Some(Refusal::RoundBeyondReach { id, round: r, ceiling: ceiling.0 }));
                }
                None
            }
            (Mode::Async, Stamp::Sequence(s)) => Some(s),
            _ => return Err(Some(Refusal::WrongMode { id })),
        };
        claim(&mut self.robots, id, source, sequence, now_s, &self.params.limits)?;
        Ok(Screened::Pose { pose, previous })
    }

    fn check_motion(&self, pose: &NeighbourPose) -> Result<(), Option<Refusal>> {
        let id = pose.id;
        let finite = [pose.position.x, pose.position.y, pose.velocity.x, pose.velocity.y, pose.sent_at_s]
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return Err(Some(Refusal::NonFinite { id }));
        }
        if !self.params.region.contains(pose.position) {
            return Err(Some(Refusal::OutsideRegion { id, x: pose.position.x, y: pose.position.y }));
        }
        let speed = pose.velocity.norm();
        if speed > self.params.limits.max_speed_m_per_s {
            return Err(Some(Refusal::AbsurdVelocity { id, speed }));
        }
        Ok(())
    }

    fn reading(&mut self, r: &ReadingMsg, source: Source, now_s: f64) -> Result<Screened, Option<Refusal>> {
        let id = r.sensor_id;
        if id >= self.params.max_sensors {
            return Err(Some(Refusal::UnknownSensor { id, max: self.params.max_sensors }));
        }
        let [x, y] = r.position;
        if !(x.is_finite() && y.is_finite() && r.intensity.is_finite()) {
            return Err(Some(Refusal::NonFinite { id }));
        }
        if r.intensity <= 0.0 {
            return Err(Some(Refusal::NonPositiveReading { id, intensity: r.intensity }));
        }
        let at = Point::new(x, y);
        if let Some(bound) = self.sensor_at.get(&id)
            && (bound - at).norm() > 1e-9 * (1.0 + bound.coords.norm())
        {
            return Err(Some(Refusal::SensorMoved { id, x, y }));
        }
        claim(&mut self.sensors, id, source, Some(r.sequence), now_s, &self.params.limits)?;
        self.sensor_at.entry(id).or_insert(at);
        Ok(Screened::Reading(SensorReading {
            sensor_id: id,
            position: at,
            intensity: r.intensity,
            sequence: r.sequence,
        }))
    }

    fn membership(
        &mut self,
        id: u32,
        round: u64,
        source: Source,
        now_s: f64,
        ceiling: RoundCeiling,
    ) -> Result<(), Option<Refusal>> {
        self.own(id)?;
        self.robot_in_roster(id)?;
        if self.params.mode == Mode::Sync && round > ceiling.0 {
            return Err(Some(Refusal::RoundBeyondReach { id, round, ceiling: ceiling.0 }));
        }
        claim(&mut self.robots, id, source, None, now_s, &self.params.limits)
    }

    /// A beacon is a hint (it only makes the robot subscribe to the speaker's own topic,
    /// where poses come from that robot alone), so it binds no id to its publisher: a
    /// robot's beacons come from one publisher per tile it passes through, and a stranger
    /// that spoke first for an id must not keep the robot's own beacons out.
    fn beacon(&mut self, b: &BeaconMsg, ceiling: RoundCeiling) -> Result<Screened, Option<Refusal>> {
        let id = b.robot_id;
        self.own(id)?;
        self.robot_in_roster(id)?;
        let [x, y] = b.position;
        if !(x.is_finite() && y.is_finite() && b.reach_m.is_finite() && b.reach_m >= 0.0) {
            return Err(Some(Refusal::NonFinite { id }));
        }
        let position = Point::new(x, y);
        if !self.params.region.contains(position) {
            return Err(Some(Refusal::OutsideRegion { id, x, y }));
        }
        match (self.params.mode, b.stamp) {
            (Mode::Sync, Stamp::Round(r)) if r > ceiling.0 => {
                return Err(Some(Refusal::RoundBeyondReach { id, round: r, ceiling: ceiling.0 }));
            }
            (Mode::Sync, Stamp::Round(_)) | (Mode::Async, Stamp::Sequence(_)) => {}
            _ => return Err(Some(Refusal::WrongMode { id })),
        }
        Ok(Screened::Beacon { id, stamp: b.stamp.value(), position, reach_m: b.reach_m })
    }

    fn light_truth(&mut self, t: &LightTruthMsg, source: Source, now_s: f64) -> Result<Screened, Option<Refusal>> {
        if self.params.me.is_some() {
            self.ignored.light_truth += 1;
            return Err(None);
        }
        let values = [t.position[0], t.position[1], t.velocity[0], t.velocity[1], t.c, t.sigma];
        if !values.iter().all(|v| v.is_finite()) {
            return Err(Some(Refusal::NonFinite { id: 0 }));
        }
        let hold = self.params.limits.source_hold_s;
        if let Some((owner, last_s, c, sigma)) = self.light {
            if owner != source && now_s - last_s < hold {
                return Err(Some(Refusal::ForeignSource { id: 0, from: source.0, owner: owner.0 }));
            }
            if c != t.c || sigma != t.sigma {
                return Err(Some(Refusal::LightChanged));
            }
        }
        self.light = Some((source, now_s, t.c, t.sigma));
        Ok(Screened::LightTruth(*t))
    }
}

/// The largest sequence (a reading's, an async pose's) any member can have reached: one
/// counting from 0 at a kilohertz gets there in 285,000 years. A sequence has no shared
/// reference a bound could be tighter against (a robot joining late first hears sensors
/// that have long been counting), so this refuses only the absurd: a forged 2^63 took
/// the id on first contact, or from an owner silent for the hold, and was used until the
/// owner's next message after a second hold. A plausible forged sequence still can
/// (see docs/robustness.md, what the screen alone cannot stop).
pub const MAX_SEQUENCE: u64 = 1 << 53;

/// `source` claims `id` with `sequence` (if the message has one) at `now_s`: refused if
/// the sequence is beyond [`MAX_SEQUENCE`], if another source holds the id and has been
/// heard within the hold, or, while the owner is heard, if the sequence is not after the
/// owner's or jumps more than the step.
fn claim(
    owners: &mut BTreeMap<u32, Owner>,
    id: u32,
    source: Source,
    sequence: Option<u64>,
    now_s: f64,
    limits: &PoseLimits,
) -> Result<(), Option<Refusal>> {
    let (hold_s, step) = (limits.source_hold_s, limits.max_sequence_step);
    if let Some(s) = sequence.filter(|&s| s > MAX_SEQUENCE) {
        return Err(Some(Refusal::SequenceBeyondReach { id, sequence: s, ceiling: MAX_SEQUENCE }));
    }
    let fresh = Owner { source, last_heard_s: now_s, sequence };
    let Some(owner) = owners.get_mut(&id) else {
        owners.insert(id, fresh);
        return Ok(());
    };
    let silent = now_s - owner.last_heard_s >= hold_s;
    if owner.source != source {
        if !silent {
            return Err(Some(Refusal::ForeignSource { id, from: source.0, owner: owner.source.0 }));
        }
        // The owner has been silent for the hold: a restarted process (new source, its
        // sequence starts again) takes the id over.
        *owner = fresh;
        return Ok(());
    }
    // After the hold of silence the owner's sequence re-synchronises either way: a forged
    // one far ahead under a copied id must not leave every genuine one stale.
    if let (Some(s), Some(held), false) = (sequence, owner.sequence, silent) {
        if s <= held {
            return Err(Some(Refusal::Stale { id, stamp: s, held }));
        }
        if s - held > step {
            return Err(Some(Refusal::SequenceJump { id, stamp: s, held }));
        }
    }
    owner.last_heard_s = now_s;
    if sequence.is_some() {
        owner.sequence = sequence;
    }
    Ok(())
}

/// A pose off the wire in the robot's terms; the timestamp becomes seconds on the swarm
/// clock.
fn neighbour_pose(id: u32, stamp: u64, position: [f64; 2], velocity: [f64; 2], timestamp_ns: u64) -> NeighbourPose {
    NeighbourPose {
        id,
        position: Point::new(position[0], position[1]),
        velocity: Vector::new(velocity[0], velocity[1]),
        stamp,
        sent_at_s: timestamp_ns as f64 * 1e-9,
    }
}

#[cfg(test)]
mod tests;

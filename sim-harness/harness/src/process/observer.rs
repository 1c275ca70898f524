//! What the harness hears of a swarm running as processes, and the light it plays for
//! the simulated sensor-nodes.
//!
//! The observer screens what it records exactly as the agents screen what they act on:
//! the robot node's [`Screen`] with the scenario's roster, region and sensor positions
//! (as an observer, with no id of its own). A forged, NaN, out-of-region or foreign
//! message never reaches the records; each refusal is counted.

use std::collections::HashSet;
use std::time::Duration;

use bus_schema::message::Message;
use bus_transport::transport::{Bus, Received, Transport, TransportError};
use robot::config::Mode;
use robot::core::PoseLimits;
use robot::node::screen::{Refusals, RoundCeiling, Screen, ScreenParams, Screened, Source, Verdict};
use serde::Serialize;

use crate::process::reconstruct::CompleteRounds;
use crate::scenario::Scenario;

/// Longest single receive of the observer loop; the light is republished this often.
pub const SLICE: Duration = Duration::from_millis(20);

/// One pose the observer heard (first copy of each robot and stamp).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedPose {
    /// Robot id.
    pub robot: u32,
    /// Round (sync) or sequence (async).
    pub stamp: u64,
    /// Position, metres.
    pub position: [f64; 2],
    /// Velocity, m/s.
    pub velocity: [f64; 2],
    /// Observer clock when it arrived, seconds since the agents were started.
    pub received_s: f64,
    /// Sync: taken from the `previous` of the robot's next pose (its own frame was lost
    /// on the way to the observer); `received_s` is then when the next one arrived.
    pub carried: bool,
}

/// One sensor reading the observer heard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedReading {
    /// Sensor id.
    pub sensor: u32,
    /// Sensor position, metres.
    pub position: [f64; 2],
    /// Intensity.
    pub intensity: f64,
    /// Per-sensor sequence.
    pub sequence: u64,
    /// Observer clock when it arrived, seconds since the agents were started.
    pub received_s: f64,
}

/// What the observer heard and accepted, in arrival order.
#[derive(Debug, Clone)]
pub struct Observations {
    /// Poses, first copy of each (robot, stamp).
    pub poses: Vec<ObservedPose>,
    /// Readings.
    pub readings: Vec<ObservedReading>,
    /// Encoded bytes of the readings heard.
    pub reading_bytes: u64,
    /// Join and Leave messages heard.
    pub membership_messages: u64,
    /// Robots that said Leave.
    pub left: HashSet<u32>,
    seen: HashSet<(u32, u64)>,
    screen: Screen,
}

impl Observations {
    /// An observer of `scenario` in `mode`: robots and sensors of its roster, its region,
    /// its sensors where the scenario puts them.
    #[must_use]
    pub fn new(scenario: &Scenario, mode: Mode) -> Self {
        let screen = Screen::new(ScreenParams {
            me: None,
            region: scenario.region.clone(),
            mode,
            max_robots: u32::try_from(scenario.robots.len()).unwrap_or(u32::MAX),
            max_sensors: u32::try_from(scenario.sensors.len()).unwrap_or(u32::MAX),
            sensor_positions: Some(scenario.sensors.clone()),
            limits: PoseLimits::default(),
        });
        Self {
            poses: Vec::new(),
            readings: Vec::new(),
            reading_bytes: 0,
            membership_messages: 0,
            left: HashSet::new(),
            seen: HashSet::new(),
            screen,
        }
    }

    /// Observations already screened (a recording's, a test's): `poses` in arrival order.
    #[must_use]
    pub fn of(scenario: &Scenario, mode: Mode, poses: Vec<ObservedPose>) -> Self {
        let mut obs = Self::new(scenario, mode);
        obs.seen = poses.iter().map(|p| (p.robot, p.stamp)).collect();
        obs.poses = poses;
        obs
    }

    /// Messages refused by the observer's screen, by kind.
    #[must_use]
    pub fn refusals(&self) -> Refusals {
        self.screen.refusals()
    }

    /// Takes in what the bus delivered; `now_s` is the observer clock. Only what the
    /// screen accepts is recorded; sync rounds are bounded by the run's last round.
    pub fn record(&mut self, heard: &[Received], now_s: f64, ceiling: RoundCeiling) {
        for r in heard {
            let Verdict::Accepted(screened) = self.screen.screen(&r.message, Source(r.source), now_s, ceiling) else {
                continue;
            };
            match screened {
                Screened::Pose { pose, previous } => {
                    // A sync frame also carries the robot's pose of the round before: a
                    // round whose own frame the observer lost is still recorded.
                    let carried = previous.filter(|p| p.stamp + 1 == pose.stamp).map(|p| (p, true));
                    for (p, carried) in carried.into_iter().chain([(pose, false)]) {
                        if self.seen.insert((p.id, p.stamp)) {
                            self.poses.push(ObservedPose {
                                robot: p.id,
                                stamp: p.stamp,
                                position: [p.position.x, p.position.y],
                                velocity: [p.velocity.x, p.velocity.y],
                                received_s: now_s,
                                carried,
                            });
                        }
                    }
                }
                Screened::Reading(q) => {
                    self.reading_bytes += bus_schema::encoded_len(&r.message) as u64;
                    self.readings.push(ObservedReading {
                        sensor: q.sensor_id,
                        position: [q.position.x, q.position.y],
                        intensity: q.intensity,
                        sequence: q.sequence,
                        received_s: now_s,
                    });
                }
                Screened::Join { .. } => self.membership_messages += 1,
                Screened::Leave { id, .. } => {
                    self.membership_messages += 1;
                    self.left.insert(id);
                }
                Screened::LightTruth(_) | Screened::Beacon { .. } => {}
            }
        }
    }
}

/// What the observer heard of one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct SensorHeard {
    /// The sensor.
    pub sensor: u32,
    /// Readings heard.
    pub readings: usize,
    /// Observer time of the last one, seconds since the agents started (None: never).
    pub last_s: Option<f64>,
}

/// Per-sensor counts of `readings`, for sensors `0..sensors`.
#[must_use]
pub fn readings_by_sensor(sensors: usize, readings: &[ObservedReading]) -> Vec<SensorHeard> {
    (0..sensors as u32)
        .map(|sensor| {
            let mine = readings.iter().filter(|r| r.sensor == sensor);
            SensorHeard { sensor, readings: mine.clone().count(), last_s: mine.map(|r| r.received_s).reduce(f64::max) }
        })
        .collect()
}

/// Plays the simulated light for the sensor-nodes: once at the start, then whenever its
/// scenario time moves (sync: with the newest [`CompleteRounds`] round; async: with
/// the wall clock), and at least every 20 ms for late subscribers.
#[derive(Debug)]
pub struct LightPlayer {
    mode: Mode,
    t: f64,
    last_sent_s: f64,
    /// Light frames published.
    pub frames_sent: u64,
}

impl LightPlayer {
    /// Publishes the light at scenario time 0.
    ///
    /// # Errors
    /// The bus's publish error.
    pub fn start<T: Transport>(bus: &mut Bus<T>, scenario: &Scenario, mode: Mode) -> Result<Self, TransportError> {
        bus.publish(&light_truth(scenario, 0.0))?;
        Ok(Self { mode, t: 0.0, last_sent_s: 0.0, frames_sent: 1 })
    }

    /// Republishes the light if it is due at observer time `now_s`.
    ///
    /// # Errors
    /// The bus's publish error.
    pub fn tick<T: Transport>(
        &mut self,
        bus: &mut Bus<T>,
        scenario: &Scenario,
        rounds: &CompleteRounds,
        now_s: f64,
    ) -> Result<(), TransportError> {
        let t = match self.mode {
            Mode::Sync => rounds.latest as f64 * scenario.file.parameters.retarget_period_s,
            Mode::Async => now_s,
        };
        if t != self.t || now_s - self.last_sent_s >= SLICE.as_secs_f64() {
            (self.t, self.last_sent_s) = (t, now_s);
            bus.publish(&light_truth(scenario, t))?;
            self.frames_sent += 1;
        }
        Ok(())
    }
}

/// The simulated light at scenario time `t`, as the sensor-nodes hear it.
fn light_truth(scenario: &Scenario, t: f64) -> Message {
    Message::LightTruth(scenario.light_truth(t, (t * 1e9) as u64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_schema::message::{PoseMsg, Stamp};
    use bus_schema::topic::{SwarmName, Topic};

    fn pose(robot_id: u32, round: u64, x: f64) -> Received {
        let s = SwarmName::new("o").unwrap();
        Received {
            topic: Topic::robot(&s, robot_id),
            message: Message::Pose(PoseMsg {
                robot_id,
                stamp: Stamp::Round(round),
                position: [x, 0.5],
                velocity: [0.0, 0.0],
                timestamp_ns: 0,
                previous: None,
            }),
            source: u64::from(robot_id) + 100,
        }
    }

    #[test]
    fn the_observer_records_only_what_the_screen_accepts() {
        let scenario = Scenario::load("paper").unwrap();
        let mut obs = Observations::new(&scenario, Mode::Sync);
        let far = RoundCeiling(50);
        let mut forged = pose(2, 3, 0.9);
        forged.source = 999;
        obs.record(&[pose(2, 3, 0.5), forged, pose(1, 3, f64::NAN), pose(1, 4, 1e308), pose(3, 10_000, 0.5)], 0.0, far);
        assert_eq!(obs.poses.len(), 1, "{:?}", obs.poses);
        assert_eq!(obs.poses[0].position, [0.5, 0.5]);
        let r = obs.refusals();
        assert_eq!((r.foreign_source, r.non_finite, r.outside_region, r.round_beyond_reach), (1, 1, 1, 1));
    }

    /// The Python stranger's run (`tests/stranger.rs`) lost whole rounds from the records
    /// whenever the observer missed one robot's frame, though the next frame carried the
    /// lost pose: now the round is recorded from it, marked `carried`, once.
    #[test]
    fn a_pose_lost_on_the_way_to_the_observer_is_recorded_from_the_next_frame() {
        let scenario = Scenario::load("paper").unwrap();
        let mut obs = Observations::new(&scenario, Mode::Sync);
        let mut next = pose(2, 4, 0.6);
        if let Message::Pose(p) = &mut next.message {
            p.previous = Some(bus_schema::message::PreviousPose {
                position: [0.55, 0.5],
                velocity: [0.0, 0.0],
                timestamp_ns: 0,
            });
        }
        obs.record(&[pose(2, 2, 0.5), next.clone(), next], 1.0, RoundCeiling(50));
        let got: Vec<(u64, f64, bool)> = obs.poses.iter().map(|p| (p.stamp, p.position[0], p.carried)).collect();
        assert_eq!(got, vec![(2, 0.5, false), (3, 0.55, true), (4, 0.6, false)]);
    }
}

//! The trust screen's rules, one test per refusal (see the parent module's docs).

use super::*;
use bus_schema::message::PreviousPose;

fn params(mode: Mode) -> ScreenParams {
    ScreenParams {
        me: Some(0),
        region: ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap(),
        mode,
        max_robots: 4,
        max_sensors: 9,
        sensor_positions: None,
        limits: PoseLimits { max_sequence_step: 8, ..PoseLimits::default() },
    }
}

fn pose(id: u32, stamp: Stamp, x: f64) -> Message {
    Message::Pose(PoseMsg {
        robot_id: id,
        stamp,
        position: [x, 0.5],
        velocity: [0.0, 0.0],
        timestamp_ns: 1_000_000_000,
        previous: None,
    })
}

fn reading(id: u32, x: f64, intensity: f64, sequence: u64) -> Message {
    Message::Reading(ReadingMsg { sensor_id: id, position: [x, 0.5], intensity, sequence, timestamp_ns: 0 })
}

const FAR: RoundCeiling = RoundCeiling(1_000);

/// A robot's beacons come from one publisher per tile it passes through; bound to the
/// first, the beacons of its next tile were refused for the hold (2 s), and a
/// stranger beaconing first for an id kept the robot's own beacons out.
#[test]
fn beacons_bind_no_id_to_a_publisher() {
    let mut s = Screen::new(params(Mode::Sync));
    let beacon = |tile: [u32; 2], x: f64| {
        Message::Beacon(BeaconMsg {
            robot_id: 1,
            tile,
            stamp: Stamp::Round(0),
            position: [x, 0.5],
            reach_m: 0.3,
            timestamp_ns: 0,
        })
    };
    // A stranger first, then the robot from two tiles' publishers: all hints, all taken.
    for (tile, x, source) in [([0, 0], 0.1, 9), ([1, 0], 0.5, 7), ([2, 0], 0.9, 8)] {
        assert!(matches!(s.screen(&beacon(tile, x), Source(source), 1.0, FAR), Verdict::Accepted(_)));
    }
    assert_eq!(s.refusals().foreign_source, 0);
    // Poses are still bound to one source.
    assert!(matches!(s.screen(&pose(1, Stamp::Round(0), 0.5), Source(7), 1.0, FAR), Verdict::Accepted(_)));
    assert!(matches!(s.screen(&pose(1, Stamp::Round(0), 0.5), Source(9), 1.0, FAR), Verdict::Refused(_)));
}

#[test]
fn strangers_outside_the_roster_are_refused() {
    let mut s = Screen::new(params(Mode::Sync));
    let join = Message::Join(JoinMsg { robot_id: 1000, round: 0, timestamp_ns: 0 });
    assert!(matches!(s.screen(&join, Source(9), 0.0, FAR), Verdict::Refused(Refusal::UnknownRobot { id: 1000, .. })));
    assert!(matches!(
        s.screen(&reading(9, 0.5, 1.0, 0), Source(9), 0.0, FAR),
        Verdict::Refused(Refusal::UnknownSensor { id: 9, .. })
    ));
    assert_eq!((s.refusals().unknown_robot, s.refusals().unknown_sensor), (1, 1));
}

#[test]
fn an_id_belongs_to_one_source_until_it_is_silent_for_the_hold() {
    let mut s = Screen::new(params(Mode::Sync));
    assert!(matches!(s.screen(&pose(1, Stamp::Round(3), 0.5), Source(7), 10.0, FAR), Verdict::Accepted(_)));
    // A forged pose, a forged leave: another source.
    assert!(matches!(
        s.screen(&pose(1, Stamp::Round(3), 0.9), Source(8), 10.5, FAR),
        Verdict::Refused(Refusal::ForeignSource { id: 1, from: 8, owner: 7 })
    ));
    let leave = Message::Leave(LeaveMsg { robot_id: 1, round: 3, timestamp_ns: 0 });
    assert!(matches!(s.screen(&leave, Source(8), 11.0, FAR), Verdict::Refused(Refusal::ForeignSource { .. })));
    // Silent for 2 s: a restarted robot (source 8) takes the id back.
    assert!(matches!(s.screen(&pose(1, Stamp::Round(0), 0.5), Source(8), 12.1, FAR), Verdict::Accepted(_)));
    assert!(matches!(s.screen(&pose(1, Stamp::Round(4), 0.5), Source(7), 12.2, FAR), Verdict::Refused(_)));
    assert_eq!(s.refusals().foreign_source, 3);
}

#[test]
fn huge_sequences_cannot_silence_an_owner_that_keeps_talking() {
    let mut s = Screen::new(params(Mode::Sync));
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 5), Source(3), 0.0, FAR), Verdict::Accepted(_)));
    // 2^40 from the owner's own source (a copied id): a jump, refused.
    assert!(matches!(
        s.screen(&reading(2, 0.5, 9.0, 1 << 40), Source(3), 0.1, FAR),
        Verdict::Refused(Refusal::SequenceJump { .. })
    ));
    // The genuine next reading still passes.
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 6), Source(3), 0.2, FAR), Verdict::Accepted(_)));
    // A gap of lost frames within the step passes; an older one is stale.
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 14), Source(3), 0.3, FAR), Verdict::Accepted(_)));
    assert!(matches!(
        s.screen(&reading(2, 0.5, 1.0, 13), Source(3), 0.4, FAR),
        Verdict::Refused(Refusal::Stale { .. })
    ));
    // After the hold of silence a jump re-synchronises.
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 500), Source(3), 2.5, FAR), Verdict::Accepted(_)));
    // So does a sequence below the held one (a forged jump under the copied id would
    // otherwise leave every genuine reading stale for good): refused while the jump's
    // sender is heard, taken after the hold.
    assert!(matches!(
        s.screen(&reading(2, 0.5, 1.0, 20), Source(3), 3.0, FAR),
        Verdict::Refused(Refusal::Stale { .. })
    ));
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 21), Source(3), 4.6, FAR), Verdict::Accepted(_)));
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 22), Source(3), 4.7, FAR), Verdict::Accepted(_)));
}

/// A stranger flooding a sensor's key past a router's rate limit (zenoh's downsampling
/// keeps the first frame of each period, whoever sent it) made the sensor silent to a
/// robot for the hold; its next forged reading, sequence 2^63, took the id over and was
/// used until the sensor's own next reading after a second hold: on an open bus a robot
/// ended 0.115 m from the undisturbed run (`tests/stranger.rs`).
#[test]
fn a_sequence_beyond_any_members_reach_takes_no_id_first_or_after_the_hold() {
    let mut s = Screen::new(params(Mode::Sync));
    let huge = [MAX_SEQUENCE + 1, 1 << 63, u64::MAX];
    for (k, &seq) in huge.iter().enumerate() {
        let t = k as f64 * 0.01;
        assert!(matches!(
            s.screen(&reading(2, 0.5, 9.0, seq), Source(9), t, FAR),
            Verdict::Refused(Refusal::SequenceBeyondReach { id: 2, .. })
        ));
    }
    // First contact belongs to the sensor's own reading, then the sensor falls silent.
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 40_000), Source(3), 1.0, FAR), Verdict::Accepted(_)));
    for (k, &seq) in huge.iter().enumerate() {
        let t = 3.5 + k as f64 * 0.01;
        assert!(matches!(
            s.screen(&reading(2, 0.5, 9.0, seq), Source(9), t, FAR),
            Verdict::Refused(Refusal::SequenceBeyondReach { id: 2, .. })
        ));
    }
    assert_eq!(s.refusals().sequence_beyond_reach, 6);
    // The sensor itself comes back, and a restarted one (a new source counting from 0)
    // takes over after the hold, as before.
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 40_200), Source(3), 3.6, FAR), Verdict::Accepted(_)));
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 0), Source(4), 5.7, FAR), Verdict::Accepted(_)));
}

#[test]
fn a_sensor_stays_where_it_first_read() {
    let mut s = Screen::new(params(Mode::Sync));
    assert!(matches!(s.screen(&reading(2, 0.5, 1.0, 0), Source(3), 0.0, FAR), Verdict::Accepted(_)));
    assert!(matches!(
        s.screen(&reading(2, 0.6, 1.0, 1), Source(3), 0.1, FAR),
        Verdict::Refused(Refusal::SensorMoved { id: 2, .. })
    ));
    // Configured positions bind from the start.
    let mut p = params(Mode::Sync);
    p.sensor_positions = Some(vec![Point::new(0.1, 0.5)]);
    let mut s = Screen::new(p);
    assert!(matches!(
        s.screen(&reading(0, 0.5, 1.0, 0), Source(3), 0.0, FAR),
        Verdict::Refused(Refusal::SensorMoved { .. })
    ));
    assert!(matches!(s.screen(&reading(0, 0.1, 1.0, 0), Source(3), 0.0, FAR), Verdict::Accepted(_)));
}

#[test]
fn rounds_beyond_reach_and_the_other_modes_stamps_are_refused() {
    let mut s = Screen::new(params(Mode::Sync));
    assert!(matches!(
        s.screen(&pose(1, Stamp::Round(u64::MAX), 0.5), Source(1), 0.0, RoundCeiling(30)),
        Verdict::Refused(Refusal::RoundBeyondReach { round: u64::MAX, ceiling: 30, .. })
    ));
    assert!(matches!(
        s.screen(&pose(1, Stamp::Sequence(3), 0.5), Source(1), 0.0, FAR),
        Verdict::Refused(Refusal::WrongMode { .. })
    ));
    let mut a = Screen::new(params(Mode::Async));
    assert!(matches!(a.screen(&pose(1, Stamp::Sequence(3), 0.5), Source(1), 0.0, FAR), Verdict::Accepted(_)));
    assert!(matches!(
        a.screen(&pose(1, Stamp::Sequence(3), 0.5), Source(1), 0.1, FAR),
        Verdict::Refused(Refusal::Stale { .. })
    ));
}

#[test]
fn implausible_poses_and_previous_poses_are_refused() {
    let mut s = Screen::new(params(Mode::Sync));
    assert!(matches!(
        s.screen(&pose(1, Stamp::Round(1), f64::NAN), Source(1), 0.0, FAR),
        Verdict::Refused(Refusal::NonFinite { .. })
    ));
    assert!(matches!(
        s.screen(&pose(1, Stamp::Round(1), 1e308), Source(1), 0.0, FAR),
        Verdict::Refused(Refusal::OutsideRegion { .. })
    ));
    let bad_previous = Message::Pose(PoseMsg {
        robot_id: 1,
        stamp: Stamp::Round(2),
        position: [0.5, 0.5],
        velocity: [0.0, 0.0],
        timestamp_ns: 0,
        previous: Some(PreviousPose { position: [2.0, 0.5], velocity: [0.0, 0.0], timestamp_ns: 0 }),
    });
    assert!(matches!(s.screen(&bad_previous, Source(1), 0.0, FAR), Verdict::Refused(Refusal::OutsideRegion { .. })));
    // Own messages are ignored; the counts add up.
    assert_eq!(s.screen(&pose(0, Stamp::Round(1), 0.5), Source(1), 0.0, FAR), Verdict::Ignored);
    assert_eq!(s.screened(), 4);
    assert_eq!(s.refusals().total(), 3);
}

//! The only encode/decode pair for bus frames: a schema version followed by a [`Message`].
//!
//! A frame is `varint(u16 version) ++ postcard(Message)` with nothing after it. Decoding
//! reads the version first, so a frame from a future schema is rejected as
//! [`FrameDecodeError::UnsupportedVersion`] rather than misread.

use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::message::Message;

/// The schema version stamped on every frame. Bump it on any wire change.
///
/// Version 2: a pose carries its sender's pose of the round before (`previous`), and a
/// robot's Join and Leave travel on its own topic.
pub const SCHEMA_VERSION: u16 = 2;

/// The envelope every frame carries: `version` first, then the body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct Envelope {
    /// Schema version, [`SCHEMA_VERSION`] when this build encodes.
    pub version: u16,
    /// The message.
    pub body: Message,
}

/// Largest encoded frame of this schema, bytes (sizes iceoryx2's `initial_max_slice_len`).
pub const MAX_FRAME_LEN: usize = Envelope::POSTCARD_MAX_SIZE;

/// Why a frame could not be decoded. Each variant is counted separately by the typed
/// layer, so a flood of one kind points at its cause.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameDecodeError {
    /// The frame has no bytes at all.
    #[error("empty frame")]
    Empty,
    /// The frame ends in the middle of a field (a truncated or short write).
    #[error("frame truncated: ended inside a field")]
    Truncated,
    /// The frame was written by another schema version; upgrade one side.
    #[error("unsupported schema version {found} (this build speaks {expected})")]
    UnsupportedVersion {
        /// Version found in the frame.
        found: u16,
        /// Version this build speaks, [`SCHEMA_VERSION`].
        expected: u16,
    },
    /// A valid message was followed by extra bytes (framing bug or foreign publisher).
    #[error("{count} trailing bytes after the message")]
    TrailingBytes {
        /// Number of extra bytes.
        count: usize,
    },
    /// The bytes are not a message of this schema (bad varint, unknown variant, ...).
    #[error("malformed frame: {0}")]
    Malformed(postcard::Error),
}

/// Kinds of [`FrameDecodeError`], for counting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameDecodeErrorKind {
    /// [`FrameDecodeError::Empty`]
    Empty,
    /// [`FrameDecodeError::Truncated`]
    Truncated,
    /// [`FrameDecodeError::UnsupportedVersion`]
    UnsupportedVersion,
    /// [`FrameDecodeError::TrailingBytes`]
    TrailingBytes,
    /// [`FrameDecodeError::Malformed`]
    Malformed,
}

impl FrameDecodeError {
    /// The kind of this error, without its details.
    #[must_use]
    pub fn kind(&self) -> FrameDecodeErrorKind {
        match self {
            FrameDecodeError::Empty => FrameDecodeErrorKind::Empty,
            FrameDecodeError::Truncated => FrameDecodeErrorKind::Truncated,
            FrameDecodeError::UnsupportedVersion { .. } => FrameDecodeErrorKind::UnsupportedVersion,
            FrameDecodeError::TrailingBytes { .. } => FrameDecodeErrorKind::TrailingBytes,
            FrameDecodeError::Malformed(_) => FrameDecodeErrorKind::Malformed,
        }
    }
}

fn map_postcard(e: postcard::Error) -> FrameDecodeError {
    match e {
        postcard::Error::DeserializeUnexpectedEnd => FrameDecodeError::Truncated,
        other => FrameDecodeError::Malformed(other),
    }
}

#[derive(Serialize)]
struct EnvelopeRef<'a> {
    version: u16,
    body: &'a Message,
}

/// Encodes `message` as one frame stamped with [`SCHEMA_VERSION`].
///
/// The result is at most [`MAX_FRAME_LEN`] bytes.
///
/// ```
/// use bus_schema::codec::{decode, encode};
/// use bus_schema::message::{JoinMsg, Message};
/// let m = Message::Join(JoinMsg { robot_id: 3, round: 0, timestamp_ns: 5 });
/// // version 2, variant Join = 3, robot 3, round 0, time 5: five one-byte varints.
/// assert_eq!(encode(&m), vec![2, 3, 3, 0, 5]);
/// assert_eq!(decode(&encode(&m)), Ok(m));
/// ```
#[must_use]
pub fn encode(message: &Message) -> Vec<u8> {
    let envelope = EnvelopeRef { version: SCHEMA_VERSION, body: message };
    // Cannot fail: the schema holds only integers, floats, fixed arrays and enums, which
    // postcard serialises into a growable Vec without any error path.
    postcard::to_allocvec(&envelope).expect("postcard cannot fail on fixed-shape messages")
}

/// The length of [`encode`]'s frame for `message`, without building it (what a
/// simulator counts as sent).
pub fn encoded_len(message: &Message) -> usize {
    let envelope = EnvelopeRef { version: SCHEMA_VERSION, body: message };
    // Cannot fail, as for `encode`: postcard's size flavour has no error path either.
    postcard::experimental::serialized_size(&envelope).expect("postcard cannot fail on fixed-shape messages")
}

/// Decodes one frame.
///
/// # Errors
/// [`FrameDecodeError`] for an empty, truncated, foreign-version or malformed frame, or
/// one with trailing bytes. Never panics, whatever the input.
pub fn decode(frame: &[u8]) -> Result<Message, FrameDecodeError> {
    if frame.is_empty() {
        return Err(FrameDecodeError::Empty);
    }
    let (version, rest) = postcard::take_from_bytes::<u16>(frame).map_err(map_postcard)?;
    if version != SCHEMA_VERSION {
        return Err(FrameDecodeError::UnsupportedVersion { found: version, expected: SCHEMA_VERSION });
    }
    let (body, rest) = postcard::take_from_bytes::<Message>(rest).map_err(map_postcard)?;
    if !rest.is_empty() {
        return Err(FrameDecodeError::TrailingBytes { count: rest.len() });
    }
    Ok(body)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::{BeaconMsg, JoinMsg, LeaveMsg, LightTruthMsg, PoseMsg, PreviousPose, ReadingMsg, Stamp};
    use proptest::prelude::*;

    // f64 little-endian byte patterns used below (IEEE 754 binary64):
    // 0.25 = 0x3FD0_0000_0000_0000, 0.75 = 0x3FE8_.., 0.5 = 0x3FE0_.., -1.0 = 0xBFF0_..,
    // 1.0 = 0x3FF0_.., 2.0 = 0x4000_.., 0.3 = 0x3FD3_3333_3333_3333, 100.0 = 0x4059_0000_0000_0000.
    const F_0_25: [u8; 8] = [0, 0, 0, 0, 0, 0, 0xD0, 0x3F];
    const F_0_75: [u8; 8] = [0, 0, 0, 0, 0, 0, 0xE8, 0x3F];
    const F_0_5: [u8; 8] = [0, 0, 0, 0, 0, 0, 0xE0, 0x3F];
    const F_M1: [u8; 8] = [0, 0, 0, 0, 0, 0, 0xF0, 0xBF];
    const F_1: [u8; 8] = [0, 0, 0, 0, 0, 0, 0xF0, 0x3F];
    const F_2: [u8; 8] = [0, 0, 0, 0, 0, 0, 0x00, 0x40];
    const F_0_3: [u8; 8] = [0x33, 0x33, 0x33, 0x33, 0x33, 0x33, 0xD3, 0x3F];
    const F_100: [u8; 8] = [0, 0, 0, 0, 0, 0, 0x59, 0x40];
    // varint(1_000_000): 1_000_000 = 61*128^2 + 4*128 + 64 -> groups 64, 4, 61 low first,
    // continuation bit on all but the last: 0xC0, 0x84, 0x3D.
    const V_1E6: [u8; 3] = [0xC0, 0x84, 0x3D];

    fn cat(parts: &[&[u8]]) -> Vec<u8> {
        parts.concat()
    }

    fn pose() -> Message {
        Message::Pose(PoseMsg {
            robot_id: 7,
            stamp: Stamp::Round(42),
            position: [0.25, 0.75],
            velocity: [-1.0, 0.5],
            timestamp_ns: 1_000_000,
            previous: None,
        })
    }

    #[test]
    fn pose_golden_bytes_are_pinned() {
        // version 2 | variant Pose 0 | robot 7 | Stamp::Round 0 | 42 = 0x2A | 4 x f64 LE |
        // varint 1e6 | previous None = 0x00
        let expected = cat(&[&[0x02, 0x00, 0x07, 0x00, 0x2A], &F_0_25, &F_0_75, &F_M1, &F_0_5, &V_1E6, &[0x00]]);
        assert_eq!(encode(&pose()), expected);
        assert_eq!(expected.len(), 41);
        assert_eq!(decode(&expected), Ok(pose()));
    }

    #[test]
    fn a_pose_carries_the_previous_rounds_pose_after_a_some_tag() {
        let m = Message::Pose(PoseMsg {
            robot_id: 7,
            stamp: Stamp::Round(43),
            position: [0.25, 0.75],
            velocity: [-1.0, 0.5],
            timestamp_ns: 1_000_000,
            previous: Some(PreviousPose { position: [0.5, 0.25], velocity: [1.0, 2.0], timestamp_ns: 100 }),
        });
        // ... | previous Some = 0x01 | x y vx vy | time 100 = 0x64
        let expected = cat(&[
            &[0x02, 0x00, 0x07, 0x00, 0x2B],
            &F_0_25,
            &F_0_75,
            &F_M1,
            &F_0_5,
            &V_1E6,
            &[0x01],
            &F_0_5,
            &F_0_25,
            &F_1,
            &F_2,
            &[0x64],
        ]);
        assert_eq!(encode(&m), expected);
        assert_eq!(decode(&expected), Ok(m));
    }

    #[test]
    fn async_pose_uses_sequence_tag_one() {
        let m = Message::Pose(PoseMsg {
            robot_id: 300,
            stamp: Stamp::Sequence(1),
            position: [1.0, 2.0],
            velocity: [0.0, 0.0],
            timestamp_ns: 0,
            previous: None,
        });
        // robot 300 = 2*128 + 44 -> 0xAC (44|0x80), 0x02; Stamp::Sequence = 1, value 1.
        let zero = [0u8; 8];
        let expected = cat(&[&[0x02, 0x00, 0xAC, 0x02, 0x01, 0x01], &F_1, &F_2, &zero, &zero, &[0x00, 0x00]]);
        assert_eq!(encode(&m), expected);
    }

    #[test]
    fn reading_golden_bytes_are_pinned() {
        let m = Message::Reading(ReadingMsg {
            sensor_id: 2,
            position: [0.5, 0.25],
            intensity: 2.0,
            sequence: 5,
            timestamp_ns: 1_000_000,
        });
        // version 2 | variant Reading 1 | sensor 2 | x, y | intensity | seq 5 | time
        let expected = cat(&[&[0x02, 0x01, 0x02], &F_0_5, &F_0_25, &F_2, &[0x05], &V_1E6]);
        assert_eq!(encode(&m), expected);
        assert_eq!(decode(&expected), Ok(m));
    }

    #[test]
    fn light_truth_golden_bytes_are_pinned() {
        let m = Message::LightTruth(LightTruthMsg {
            position: [0.0, 1.0],
            velocity: [0.5, -1.0],
            c: 1.0,
            sigma: 0.3,
            timestamp_ns: 100,
        });
        let zero = [0u8; 8];
        // version 2 | variant 2 | x y vx vy c sigma | time 100 = 0x64 (< 128, one byte)
        let expected = cat(&[&[0x02, 0x02], &zero, &F_1, &F_0_5, &F_M1, &F_1, &F_0_3, &[0x64]]);
        assert_eq!(encode(&m), expected);
        assert_eq!(decode(&expected), Ok(m));
        let _ = F_100;
    }

    #[test]
    fn join_and_leave_golden_bytes_are_pinned() {
        let j = Message::Join(JoinMsg { robot_id: 1, round: 128, timestamp_ns: 9 });
        // round 128 = 0x80 0x01 (low group 0 with continuation, then 1)
        assert_eq!(encode(&j), vec![0x02, 0x03, 0x01, 0x80, 0x01, 0x09]);
        let l = Message::Leave(LeaveMsg { robot_id: 1, round: 127, timestamp_ns: 9 });
        assert_eq!(encode(&l), vec![0x02, 0x04, 0x01, 0x7F, 0x09]);
    }

    #[test]
    fn beacon_golden_bytes_are_pinned() {
        let m = Message::Beacon(BeaconMsg {
            robot_id: 3,
            tile: [1, 2],
            stamp: Stamp::Round(9),
            position: [0.25, 0.75],
            reach_m: 0.5,
            timestamp_ns: 100,
        });
        // version 2 | variant Beacon 5 | robot 3 | tile 1, 2 | Round 9 | x y | reach | time
        let expected = cat(&[&[0x02, 0x05, 0x03, 0x01, 0x02, 0x00, 0x09], &F_0_25, &F_0_75, &F_0_5, &[0x64]]);
        assert_eq!(encode(&m), expected);
        assert_eq!(decode(&expected), Ok(m));
    }

    #[test]
    fn max_frame_len_bounds_the_largest_pose() {
        let m = Message::Pose(PoseMsg {
            robot_id: u32::MAX,
            stamp: Stamp::Sequence(u64::MAX),
            position: [f64::MAX; 2],
            velocity: [f64::MIN; 2],
            timestamp_ns: u64::MAX,
            previous: Some(PreviousPose { position: [f64::MAX; 2], velocity: [f64::MIN; 2], timestamp_ns: u64::MAX }),
        });
        // 1 (version 2) + 1 (variant) + 5 (u32::MAX) + 1 + 10 (stamp) + 32 (4 f64) + 10
        // + 1 (Some) + 32 + 10 = 103 bytes.
        assert_eq!(encode(&m).len(), 103);
        // MAX_FRAME_LEN = 3 (u16 varint) + 1 (6 variants) + largest body 101 (Pose:
        // 5 + 1 + 10 + 32 + 10 + 1 + 32 + 10) = 105.
        assert_eq!(MAX_FRAME_LEN, 105);
    }

    #[test]
    fn empty_frame_is_rejected() {
        assert_eq!(decode(&[]), Err(FrameDecodeError::Empty));
    }

    #[test]
    fn unknown_version_is_rejected_before_the_body() {
        let mut f = encode(&pose());
        f[0] = 1;
        assert_eq!(decode(&f), Err(FrameDecodeError::UnsupportedVersion { found: 1, expected: 2 }), "version 1 frames");
        f[0] = 3;
        assert_eq!(decode(&f), Err(FrameDecodeError::UnsupportedVersion { found: 3, expected: 2 }));
    }

    #[test]
    fn trailing_bytes_are_rejected() {
        let mut f = encode(&pose());
        f.extend_from_slice(&[0, 0]);
        assert_eq!(decode(&f), Err(FrameDecodeError::TrailingBytes { count: 2 }));
    }

    #[test]
    fn every_truncation_of_a_pose_is_typed_truncated() {
        let f = encode(&pose());
        for n in 1..f.len() {
            assert_eq!(decode(&f[..n]), Err(FrameDecodeError::Truncated), "prefix of {n} bytes");
        }
    }

    #[test]
    fn unknown_variant_is_malformed() {
        let f = [0x02, 0x09, 0x00];
        assert_eq!(decode(&f).map_err(|e| e.kind()), Err(FrameDecodeErrorKind::Malformed));
    }

    fn arb_f64() -> impl Strategy<Value = f64> {
        prop_oneof![any::<f64>().prop_filter("NaN != NaN", |x| !x.is_nan()), -10.0..10.0f64]
    }

    fn arb_stamp() -> impl Strategy<Value = Stamp> {
        prop_oneof![any::<u64>().prop_map(Stamp::Round), any::<u64>().prop_map(Stamp::Sequence)]
    }

    pub(crate) fn arb_message() -> impl Strategy<Value = Message> {
        let xy = || [arb_f64(), arb_f64()];
        prop_oneof![
            (any::<u32>(), arb_stamp(), xy(), xy(), any::<u64>(), proptest::option::of((xy(), xy(), any::<u64>())))
                .prop_map(|(robot_id, stamp, position, velocity, timestamp_ns, previous)| {
                    let previous = previous.map(|(position, velocity, timestamp_ns)| PreviousPose {
                        position,
                        velocity,
                        timestamp_ns,
                    });
                    Message::Pose(PoseMsg { robot_id, stamp, position, velocity, timestamp_ns, previous })
                }),
            (any::<u32>(), xy(), arb_f64(), any::<u64>(), any::<u64>()).prop_map(
                |(sensor_id, position, intensity, sequence, timestamp_ns)| {
                    Message::Reading(ReadingMsg { sensor_id, position, intensity, sequence, timestamp_ns })
                }
            ),
            (xy(), xy(), arb_f64(), arb_f64(), any::<u64>()).prop_map(
                |(position, velocity, c, sigma, timestamp_ns)| {
                    Message::LightTruth(LightTruthMsg { position, velocity, c, sigma, timestamp_ns })
                }
            ),
            (any::<u32>(), any::<u64>(), any::<u64>())
                .prop_map(|(robot_id, round, timestamp_ns)| Message::Join(JoinMsg { robot_id, round, timestamp_ns })),
            (any::<u32>(), any::<u64>(), any::<u64>())
                .prop_map(|(robot_id, round, timestamp_ns)| Message::Leave(LeaveMsg { robot_id, round, timestamp_ns })),
            (any::<u32>(), any::<[u32; 2]>(), arb_stamp(), xy(), arb_f64(), any::<u64>()).prop_map(
                |(robot_id, tile, stamp, position, reach_m, timestamp_ns)| {
                    Message::Beacon(BeaconMsg { robot_id, tile, stamp, position, reach_m, timestamp_ns })
                }
            ),
        ]
    }

    proptest! {
        #[test]
        fn encode_then_decode_is_identity(m in arb_message()) {
            let f = encode(&m);
            prop_assert!(f.len() <= MAX_FRAME_LEN);
            prop_assert_eq!(encoded_len(&m), f.len());
            prop_assert_eq!(decode(&f), Ok(m));
        }

        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..128)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn truncated_frames_are_typed_errors(m in arb_message(), cut in any::<prop::sample::Index>()) {
            let f = encode(&m);
            let n = cut.index(f.len());
            let r = decode(&f[..n]);
            prop_assert!(r.is_err());
            let kind = r.unwrap_err().kind();
            prop_assert!(matches!(kind, FrameDecodeErrorKind::Empty | FrameDecodeErrorKind::Truncated), "{:?}", kind);
        }

        #[test]
        fn extended_frames_are_rejected_as_trailing(m in arb_message(), extra in proptest::collection::vec(any::<u8>(), 1..16)) {
            let mut f = encode(&m);
            f.extend_from_slice(&extra);
            prop_assert_eq!(decode(&f), Err(FrameDecodeError::TrailingBytes { count: extra.len() }));
        }

        #[test]
        fn bit_flipped_frames_never_panic(m in arb_message(), at in any::<prop::sample::Index>(), bit in 0u8..8) {
            let mut f = encode(&m);
            let i = at.index(f.len());
            f[i] ^= 1 << bit;
            // Either another valid message (a flipped float bit) or a typed error.
            let _ = decode(&f);
        }
    }
}

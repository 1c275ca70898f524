//! CDR round trips of every message type, and decoding of truncated and random input.

mod common;

use common::{Sample, SampleVisitor, visit_samples};
use proptest::prelude::*;
use ros2_wire::cdr::{self, CdrDecodeError};
use ros2_wire::msgs::builtin_interfaces::Time;
use ros2_wire::msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion};
use ros2_wire::msgs::nav_msgs::Odometry;
use ros2_wire::msgs::std_msgs::Header;
use ros2_wire::msgs::visualization_msgs::{Marker, MarkerArray};

struct RoundTrip {
    types_seen: std::collections::BTreeSet<&'static str>,
}

impl SampleVisitor for RoundTrip {
    fn visit<T: Sample>(&mut self, message: &T) {
        let name = T::DESCRIPTION.ros_name;
        self.types_seen.insert(name);
        let bytes = cdr::encode(message).unwrap();
        assert_eq!(&cdr::decode::<T>(&bytes).unwrap(), message, "{name}");
        // Every proper prefix lacks part of some field: an error, never a panic.
        for len in 0..bytes.len() {
            assert!(cdr::decode::<T>(&bytes[..len]).is_err(), "{name} cut to {len} of {} bytes decoded", bytes.len());
        }
        // Four bytes of padding are refused, three are not.
        let mut padded = bytes.clone();
        padded.extend_from_slice(&[0; 3]);
        assert_eq!(&cdr::decode::<T>(&padded).unwrap(), message, "{name} with 3 padding bytes");
        padded.push(0);
        assert_eq!(cdr::decode::<T>(&padded), Err(CdrDecodeError::TrailingBytes { count: 4 }), "{name}");
    }
}

#[test]
fn every_type_round_trips_and_every_prefix_is_an_error() {
    let mut visitor = RoundTrip { types_seen: Default::default() };
    visit_samples(&mut visitor);
    // Every type the crate defines: the 21 that the recorder and the bridge publish, the 4
    // that only Marker uses (Duration, CompressedImage, UVCoordinate, MeshFile) and
    // std_msgs/String.
    assert_eq!(visitor.types_seen.len(), 26, "{:?}", visitor.types_seen);
}

#[test]
fn decoding_as_the_wrong_type_is_an_error_not_a_panic() {
    let bytes = cdr::encode(&Time { sec: 1, nanosec: 2 }).unwrap();
    assert!(cdr::decode::<PoseStamped>(&bytes).is_err());
    assert!(cdr::decode::<Marker>(&bytes).is_err());
}

fn arb_text() -> impl Strategy<Value = String> {
    proptest::string::string_regex("[a-z_/é ]{0,12}").unwrap()
}

fn arb_pose_stamped() -> impl Strategy<Value = PoseStamped> {
    (any::<i32>(), any::<u32>(), arb_text(), proptest::array::uniform7(-1.0e9f64..1.0e9)).prop_map(
        |(sec, nanosec, frame_id, v)| PoseStamped {
            header: Header { stamp: Time { sec, nanosec }, frame_id },
            pose: Pose {
                position: Point { x: v[0], y: v[1], z: v[2] },
                orientation: Quaternion { x: v[3], y: v[4], z: v[5], w: v[6] },
            },
        },
    )
}

fn arb_marker() -> impl Strategy<Value = Marker> {
    (
        arb_pose_stamped(),
        arb_text(),
        any::<i32>(),
        any::<bool>(),
        proptest::collection::vec(-10.0f64..10.0, 0..9),
        proptest::collection::vec(any::<u8>(), 0..9),
    )
        .prop_map(|(pose, text, id, frame_locked, coords, data)| {
            let mut marker =
                Marker { header: pose.header, pose: pose.pose, text, id, frame_locked, ..Marker::default() };
            marker.points = coords.chunks(3).map(|c| Point { x: c[0], y: *c.get(1).unwrap_or(&0.0), z: 0.0 }).collect();
            marker.texture.data = data.clone();
            marker.mesh_file.data = data;
            marker
        })
}

proptest! {
    #[test]
    fn pose_stamped_round_trips(pose in arb_pose_stamped()) {
        let bytes = cdr::encode(&pose).unwrap();
        prop_assert_eq!(cdr::decode::<PoseStamped>(&bytes).unwrap(), pose);
    }

    #[test]
    fn marker_array_round_trips(markers in proptest::collection::vec(arb_marker(), 0..4)) {
        let array = MarkerArray { markers };
        let bytes = cdr::encode(&array).unwrap();
        prop_assert_eq!(cdr::decode::<MarkerArray>(&bytes).unwrap(), array);
    }

    /// Random bytes after a valid header: decoding returns, Ok or Err, and never panics
    /// or allocates past the input.
    #[test]
    fn random_bodies_never_panic(body in proptest::collection::vec(any::<u8>(), 0..256)) {
        let mut payload = vec![0, 1, 0, 0];
        payload.extend_from_slice(&body);
        let _ = cdr::decode::<MarkerArray>(&payload);
        let _ = cdr::decode::<Odometry>(&payload);
        let _ = cdr::decode::<PoseStamped>(&payload);
    }

    /// A valid MarkerArray with one byte changed: still no panic.
    #[test]
    fn corrupted_marker_arrays_never_panic(marker in arb_marker(), index in any::<prop::sample::Index>(), byte in any::<u8>()) {
        let mut bytes = cdr::encode(&MarkerArray { markers: vec![marker] }).unwrap();
        let at = index.index(bytes.len());
        bytes[at] = byte;
        let _ = cdr::decode::<MarkerArray>(&bytes);
    }
}

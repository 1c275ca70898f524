//! `geometry_msgs`: points, orientations, poses, polygons and velocities.
//!
//! Lengths are metres, angles radians, velocities m/s and rad/s (REP 103).

use super::fixed_array_serde;
use super::std_msgs::Header;

ros_message! {
    /// A position, m.
    #[derive(Default, Copy)]
    "geometry_msgs/msg/Point" => pub struct Point {
        /// x, m.
        pub x: f64,
        /// y, m.
        pub y: f64,
        /// z, m.
        pub z: f64,
    }
}

ros_message! {
    /// A position in single precision, m.
    #[derive(Default, Copy)]
    "geometry_msgs/msg/Point32" => pub struct Point32 {
        /// x, m.
        pub x: f32,
        /// y, m.
        pub y: f32,
        /// z, m.
        pub z: f32,
    }
}

ros_message! {
    /// An orientation as a unit quaternion `w + xi + yj + zk`. The default is the identity
    /// (`w = 1`), as in the `.msg` file.
    #[derive(Copy)]
    "geometry_msgs/msg/Quaternion" => pub struct Quaternion {
        /// x (i component).
        pub x: f64,
        /// y (j component).
        pub y: f64,
        /// z (k component).
        pub z: f64,
        /// w (real part).
        pub w: f64,
    }
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Quaternion {
    /// No rotation.
    pub const IDENTITY: Self = Self { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };

    /// A rotation of `yaw_rad` radians about +z (counter-clockwise seen from above).
    ///
    /// ```
    /// use ros2_wire::msgs::geometry_msgs::Quaternion;
    /// // A half turn: (0, 0, sin(pi/2), cos(pi/2)) = (0, 0, 1, 0).
    /// let q = Quaternion::from_yaw(std::f64::consts::PI);
    /// assert!((q.z - 1.0).abs() < 1e-12 && q.w.abs() < 1e-12);
    /// ```
    pub fn from_yaw(yaw_rad: f64) -> Self {
        let half = 0.5 * yaw_rad;
        Self { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() }
    }

    /// The rotation about +z, radians in `(-pi, pi]`: the heading of a body on the
    /// ground plane (any roll and pitch are ignored). The quaternion need not be of unit
    /// length (drivers send unnormalised ones); NaN for the zero or a non-finite one.
    ///
    /// ```
    /// use ros2_wire::msgs::geometry_msgs::Quaternion;
    /// assert!((Quaternion::from_yaw(2.0).yaw() - 2.0).abs() < 1e-12);
    /// assert!((Quaternion::from_yaw(-3.0).yaw() + 3.0).abs() < 1e-12);
    /// assert_eq!(Quaternion::IDENTITY.yaw(), 0.0);
    /// // A quarter turn, not normalised.
    /// let q = Quaternion { x: 0.0, y: 0.0, z: 1.0, w: 1.0 };
    /// assert!((q.yaw() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    /// assert!(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 }.yaw().is_nan());
    /// ```
    pub fn yaw(&self) -> f64 {
        let norm2 = self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z;
        if !(norm2.is_finite() && norm2 > 1e-12) {
            return f64::NAN;
        }
        let siny_cosp = 2.0 * (self.w * self.z + self.x * self.y);
        let cosy_cosp = self.w * self.w + self.x * self.x - self.y * self.y - self.z * self.z;
        siny_cosp.atan2(cosy_cosp)
    }

    /// Facing the direction of a planar velocity `(vx, vy)`; no rotation at rest (a
    /// holonomic body has no heading then).
    ///
    /// ```
    /// use ros2_wire::msgs::geometry_msgs::Quaternion;
    /// assert!((Quaternion::facing(0.0, 2.0).yaw() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    /// assert_eq!(Quaternion::facing(0.0, 0.0), Quaternion::IDENTITY);
    /// ```
    pub fn facing(vx: f64, vy: f64) -> Self {
        if vx.hypot(vy) > 1e-9 { Self::from_yaw(vy.atan2(vx)) } else { Self::IDENTITY }
    }
}

ros_message! {
    /// A position and an orientation.
    #[derive(Default, Copy)]
    "geometry_msgs/msg/Pose" => pub struct Pose {
        /// Position, m.
        pub position: Point,
        /// Orientation.
        pub orientation: Quaternion,
    }
}

ros_message! {
    /// A pose with a stamp and frame.
    #[derive(Default)]
    "geometry_msgs/msg/PoseStamped" => pub struct PoseStamped {
        /// Stamp and frame of the pose.
        pub header: Header,
        /// The pose.
        pub pose: Pose,
    }
}

ros_message! {
    /// Several poses in one frame.
    #[derive(Default)]
    "geometry_msgs/msg/PoseArray" => pub struct PoseArray {
        /// Stamp and frame of all the poses.
        pub header: Header,
        /// The poses.
        pub poses: Vec<Pose>,
    }
}

ros_message! {
    /// A point with a stamp and frame.
    #[derive(Default)]
    "geometry_msgs/msg/PointStamped" => pub struct PointStamped {
        /// Stamp and frame of the point.
        pub header: Header,
        /// The point, m.
        pub point: Point,
    }
}

ros_message! {
    /// A closed polygon: consecutive points are joined and the last joins the first.
    #[derive(Default)]
    "geometry_msgs/msg/Polygon" => pub struct Polygon {
        /// The vertices, m.
        pub points: Vec<Point32>,
    }
}

ros_message! {
    /// A polygon with a stamp and frame.
    #[derive(Default)]
    "geometry_msgs/msg/PolygonStamped" => pub struct PolygonStamped {
        /// Stamp and frame of the polygon.
        pub header: Header,
        /// The polygon.
        pub polygon: Polygon,
    }
}

ros_message! {
    /// A free vector; its unit is the field's.
    #[derive(Default, Copy)]
    "geometry_msgs/msg/Vector3" => pub struct Vector3 {
        /// x.
        pub x: f64,
        /// y.
        pub y: f64,
        /// z.
        pub z: f64,
    }
}

ros_message! {
    /// A velocity: linear and angular parts.
    #[derive(Default, Copy)]
    "geometry_msgs/msg/Twist" => pub struct Twist {
        /// Linear velocity, m/s.
        pub linear: Vector3,
        /// Angular velocity about x, y, z, rad/s.
        pub angular: Vector3,
    }
}

ros_message! {
    /// A pose with its uncertainty.
    "geometry_msgs/msg/PoseWithCovariance" => pub struct PoseWithCovariance {
        /// The pose.
        pub pose: Pose,
        /// Row-major 6×6 covariance of (x, y, z, rotation about x, y, z); m², m·rad, rad².
        #[serde(with = "fixed_array_serde")]
        pub covariance: [f64; 36],
    }
}

ros_message! {
    /// A velocity with its uncertainty.
    "geometry_msgs/msg/TwistWithCovariance" => pub struct TwistWithCovariance {
        /// The velocity.
        pub twist: Twist,
        /// Row-major 6×6 covariance of (vx, vy, vz, wx, wy, wz); (m/s)², m·rad/s², (rad/s)².
        #[serde(with = "fixed_array_serde")]
        pub covariance: [f64; 36],
    }
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self { pose: Pose::default(), covariance: [0.0; 36] }
    }
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self { twist: Twist::default(), covariance: [0.0; 36] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::{self, CdrDecodeError};
    use crate::msgs::builtin_interfaces::Time;

    fn map_pose() -> PoseStamped {
        PoseStamped {
            header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "map".into() },
            pose: Pose { position: Point { x: 1.0, y: 2.0, z: 0.0 }, orientation: Quaternion::IDENTITY },
        }
    }

    #[test]
    fn pose_stamped_golden_bytes() {
        // header 00 01 00 00 | sec 1 | nanosec 2 | len 4 "map\0" (body offset 16 next, already
        // 8-aligned) | x 1.0 | y 2.0 | z 0 | qx qy qz 0 | qw 1.0: 4 + 16 + 56 = 76 bytes.
        let mut expected = vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0, b'm', b'a', b'p', 0];
        expected.extend_from_slice(&1.0f64.to_le_bytes());
        expected.extend_from_slice(&2.0f64.to_le_bytes());
        expected.extend_from_slice(&[0; 32]);
        expected.extend_from_slice(&1.0f64.to_le_bytes());
        let bytes = cdr::encode(&map_pose()).unwrap();
        assert_eq!(bytes.len(), 76);
        assert_eq!(bytes, expected);
        assert_eq!(cdr::decode::<PoseStamped>(&bytes).unwrap(), map_pose());
    }

    #[test]
    fn doubles_after_an_odd_string_are_padded_to_eight() {
        // frame_id "ab": len 3 at 8, bytes 12..15, pad 15..16, x at 16.
        let mut point =
            PointStamped { header: Header { frame_id: "ab".into(), ..Header::default() }, ..Default::default() };
        point.point.x = -1.5;
        let bytes = cdr::encode(&point).unwrap();
        assert_eq!(bytes.len(), 4 + 16 + 24);
        assert_eq!(bytes[4 + 15], 0);
        assert_eq!(bytes[20..28], (-1.5f64).to_le_bytes());
    }

    #[test]
    fn truncated_pose_stamped_names_the_missing_double() {
        let bytes = cdr::encode(&map_pose()).unwrap();
        // Cut inside orientation.w (body offset 64..72).
        assert_eq!(
            cdr::decode::<PoseStamped>(&bytes[..70]),
            Err(CdrDecodeError::Truncated { offset: 64, needed: 8, available: 2 })
        );
    }

    #[test]
    fn polygon_golden_bytes() {
        // count 2, then two Point32 of 3 f32 each: 4 + 24 body bytes.
        let polygon = Polygon { points: vec![Point32 { x: 1.0, y: 0.0, z: 0.0 }, Point32 { x: 0.0, y: 1.0, z: 0.0 }] };
        let mut expected = vec![0, 1, 0, 0, 2, 0, 0, 0];
        for value in [1.0f32, 0.0, 0.0, 0.0, 1.0, 0.0] {
            expected.extend_from_slice(&value.to_le_bytes());
        }
        assert_eq!(cdr::encode(&polygon).unwrap(), expected);
    }

    #[test]
    fn quaternion_default_is_the_identity() {
        assert_eq!(Quaternion::default(), Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 });
    }
}

//! `nav_msgs`: odometry.

use super::geometry_msgs::{PoseWithCovariance, TwistWithCovariance};
use super::std_msgs::Header;

ros_message! {
    /// An estimate of a body's pose and velocity.
    #[derive(Default)]
    "nav_msgs/msg/Odometry" => pub struct Odometry {
        /// Stamp, and the frame of the pose (`odom`).
        pub header: Header,
        /// The frame of the velocity (the body frame, `base_link`).
        pub child_frame_id: String,
        /// Pose in `header.frame_id`.
        pub pose: PoseWithCovariance,
        /// Velocity in `child_frame_id`.
        pub twist: TwistWithCovariance,
    }
}

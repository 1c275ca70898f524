//! `std_msgs`: headers, colours and plain values.

use super::builtin_interfaces::Time;

ros_message! {
    /// Stamp and coordinate frame of a message's data.
    #[derive(Default)]
    "std_msgs/msg/Header" => pub struct Header {
        /// When the data was measured or made.
        pub stamp: Time,
        /// The coordinate frame the data is in (`map`, `base_link`).
        pub frame_id: String,
    }
}

impl Header {
    /// A header stamped `unix_ns` nanoseconds after the epoch (saturating past 2262) in
    /// `frame_id`.
    ///
    /// ```
    /// use ros2_wire::msgs::std_msgs::Header;
    /// let h = Header::at(1_500_000_000, "world");
    /// assert_eq!((h.stamp.sec, h.stamp.nanosec, h.frame_id.as_str()), (1, 500_000_000, "world"));
    /// ```
    pub fn at(unix_ns: u64, frame_id: &str) -> Self {
        Self { stamp: Time::from_nanos(i64::try_from(unix_ns).unwrap_or(i64::MAX)), frame_id: frame_id.to_owned() }
    }
}

ros_message! {
    /// A colour with opacity, each component in `0.0..=1.0`.
    #[derive(Default, Copy)]
    "std_msgs/msg/ColorRGBA" => pub struct ColorRGBA {
        /// Red.
        pub r: f32,
        /// Green.
        pub g: f32,
        /// Blue.
        pub b: f32,
        /// Opacity (0 transparent, 1 opaque).
        pub a: f32,
    }
}

ros_message! {
    /// One `float64`.
    #[derive(Default, Copy)]
    "std_msgs/msg/Float64" => pub struct Float64 {
        /// The value; its unit is the topic's.
        pub data: f64,
    }
}

ros_message! {
    /// `std_msgs/msg/String`: one UTF-8 string (named `RosString` so as not to shadow
    /// Rust's `String`).
    #[derive(Default)]
    "std_msgs/msg/String" => pub struct RosString {
        /// The text.
        pub data: String,
    }
}

//! `sensor_msgs`: light readings and compressed images.

use super::std_msgs::Header;

ros_message! {
    /// One illuminance reading.
    #[derive(Default)]
    "sensor_msgs/msg/Illuminance" => pub struct Illuminance {
        /// Stamp and the sensor's frame.
        pub header: Header,
        /// Illuminance, lx.
        pub illuminance: f64,
        /// Variance of the reading, lx²; 0 means unknown.
        pub variance: f64,
    }
}

ros_message! {
    /// An image in a compressed format (a `Marker` texture).
    #[derive(Default)]
    "sensor_msgs/msg/CompressedImage" => pub struct CompressedImage {
        /// Stamp and the camera's frame.
        pub header: Header,
        /// Format: `jpeg`, `png`, ...
        pub format: String,
        /// The compressed bytes.
        pub data: Vec<u8>,
    }
}

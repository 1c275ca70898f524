//! Shared by the integration tests: one or more sample values of every message type, and
//! running the Python checkers under `tests/python/`.

// Each test binary uses a different part of this module.
#![allow(dead_code)]

use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::process::Command;

use ros2_wire::RosMessage;
use ros2_wire::msgs::builtin_interfaces::{Duration, Time};
use ros2_wire::msgs::geometry_msgs::{
    Point, Point32, PointStamped, Polygon, PolygonStamped, Pose, PoseArray, PoseStamped, PoseWithCovariance,
    Quaternion, Twist, TwistWithCovariance, Vector3,
};
use ros2_wire::msgs::nav_msgs::Odometry;
use ros2_wire::msgs::sensor_msgs::{CompressedImage, Illuminance};
use ros2_wire::msgs::std_msgs::{ColorRGBA, Float64, Header, RosString};
use ros2_wire::msgs::visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// What the tests need of a message type.
pub trait Sample: RosMessage + Serialize + DeserializeOwned + PartialEq + Debug {}

impl<T: RosMessage + Serialize + DeserializeOwned + PartialEq + Debug> Sample for T {}

/// Receives each sample value in turn.
pub trait SampleVisitor {
    /// One sample of type `T`.
    fn visit<T: Sample>(&mut self, message: &T);
}

fn header(sec: i32, nanosec: u32, frame_id: &str) -> Header {
    Header { stamp: Time { sec, nanosec }, frame_id: frame_id.to_owned() }
}

fn pose(x: f64, y: f64, yaw_rad: f64) -> Pose {
    Pose { position: Point { x, y, z: -0.125 }, orientation: Quaternion::from_yaw(yaw_rad) }
}

/// A covariance with a distinct value in each cell.
fn covariance(scale: f64) -> [f64; 36] {
    core::array::from_fn(|i| scale * (i as f64 - 17.5))
}

fn full_marker() -> Marker {
    Marker {
        header: header(1_700_000_000, 999_999_999, "odom"),
        ns: "cells".into(),
        id: -7,
        r#type: Marker::TRIANGLE_LIST,
        action: Marker::ADD,
        pose: pose(0.5, -0.25, 1.0),
        scale: Vector3 { x: 1.0, y: 2.0, z: 0.1 },
        color: ColorRGBA { r: 0.1, g: 0.5, b: 1.0, a: 0.75 },
        lifetime: Duration { sec: 2, nanosec: 500_000_000 },
        frame_locked: true,
        points: vec![
            Point { x: 0.0, y: 0.0, z: 0.0 },
            Point { x: 1.0, y: 0.0, z: 0.0 },
            Point { x: 0.0, y: 1.0, z: 0.0 },
        ],
        colors: vec![ColorRGBA { r: 1.0, g: 0.0, b: 0.0, a: 1.0 }, ColorRGBA { r: 0.3, g: 0.6, b: 0.9, a: 0.2 }],
        texture_resource: "package://swarm/texture.png".into(),
        texture: CompressedImage { header: header(3, 4, "cam"), format: "png".into(), data: vec![0x89, b'P', b'N'] },
        uv_coordinates: vec![UVCoordinate { u: 0.0, v: 1.0 }, UVCoordinate { u: 0.3, v: 0.7 }],
        text: "robot 1 ロボット".into(),
        mesh_resource: String::new(),
        mesh_file: MeshFile { filename: "cell.stl".into(), data: vec![1, 2, 3, 4, 5] },
        mesh_use_embedded_materials: true,
    }
}

/// Calls `visitor` with samples of every message type of the crate: odd-length and
/// non-ASCII strings (padding before doubles), empty and non-empty sequences, negative
/// and extreme integers, single precision values that are not exact in decimal.
pub fn visit_samples(visitor: &mut impl SampleVisitor) {
    visitor.visit(&Time { sec: 1, nanosec: 2 });
    visitor.visit(&Time { sec: i32::MIN, nanosec: 999_999_999 });
    visitor.visit(&Duration { sec: -3, nanosec: 7 });
    visitor.visit(&header(1, 2, "map"));
    visitor.visit(&header(0, 0, ""));
    visitor.visit(&ColorRGBA { r: 0.1, g: 0.2, b: 0.3, a: 1.0 });
    visitor.visit(&Float64 { data: -1.0e-300 });
    visitor.visit(&RosString { data: "héllo wörld".into() });
    visitor.visit(&Point { x: 1.0, y: 2.0, z: 0.0 });
    visitor.visit(&Point32 { x: 0.1, y: -2.5, z: 3.0e-5 });
    visitor.visit(&Quaternion::from_yaw(0.3));
    visitor.visit(&pose(3.25, -1.0e6, -2.0));
    visitor.visit(&PoseStamped {
        header: header(1, 2, "map"),
        pose: Pose { position: Point { x: 1.0, y: 2.0, z: 0.0 }, orientation: Quaternion::IDENTITY },
    });
    visitor.visit(&PoseStamped { header: header(-5, 123, "ab"), pose: pose(0.1, 0.2, 3.0) });
    visitor
        .visit(&PoseArray { header: header(9, 9, "world"), poses: vec![pose(1.0, 2.0, 0.5), pose(-1.0, 0.0, -0.5)] });
    visitor.visit(&PoseArray { header: header(0, 1, "w"), poses: Vec::new() });
    visitor.visit(&PointStamped { header: header(2, 3, "base_link"), point: Point { x: 0.3, y: 0.6, z: 0.9 } });
    visitor.visit(&Polygon {
        points: vec![
            Point32 { x: 0.0, y: 0.0, z: 0.0 },
            Point32 { x: 1.0, y: 0.1, z: 0.0 },
            Point32 { x: 0.0, y: 1.0, z: 0.2 },
        ],
    });
    visitor.visit(&PolygonStamped {
        header: header(4, 5, "cell_3"),
        polygon: Polygon { points: vec![Point32 { x: -0.5, y: 0.25, z: 0.0 }, Point32 { x: 0.7, y: 0.7, z: 0.0 }] },
    });
    visitor.visit(&PolygonStamped { header: header(4, 5, "empty"), polygon: Polygon::default() });
    visitor.visit(&Vector3 { x: -0.0, y: 1.0e-9, z: 42.0 });
    visitor.visit(&Twist { linear: Vector3 { x: 0.2, y: 0.0, z: 0.0 }, angular: Vector3 { x: 0.0, y: 0.0, z: -0.7 } });
    visitor.visit(&PoseWithCovariance { pose: pose(1.0, 1.0, 1.0), covariance: covariance(0.01) });
    visitor.visit(&TwistWithCovariance {
        twist: Twist { linear: Vector3 { x: 1.0, y: 2.0, z: 3.0 }, angular: Vector3 { x: 4.0, y: 5.0, z: 6.0 } },
        covariance: covariance(-3.0),
    });
    visitor.visit(&Odometry {
        header: header(10, 20, "odom"),
        child_frame_id: "robot_1/base_link".into(),
        pose: PoseWithCovariance { pose: pose(0.4, 0.5, 0.6), covariance: covariance(1.0e-3) },
        twist: TwistWithCovariance {
            twist: Twist { linear: Vector3 { x: 0.1, y: 0.0, z: 0.0 }, angular: Vector3 { x: 0.0, y: 0.0, z: 0.2 } },
            covariance: covariance(2.0),
        },
    });
    visitor.visit(&Illuminance { header: header(7, 8, "sensor_4"), illuminance: 312.5, variance: 0.04 });
    visitor.visit(&CompressedImage { header: header(1, 1, "c"), format: "jpeg".into(), data: (0..=255).collect() });
    visitor.visit(&UVCoordinate { u: 0.1, v: 0.9 });
    visitor.visit(&MeshFile { filename: "m.dae".into(), data: Vec::new() });
    visitor.visit(&full_marker());
    visitor.visit(&Marker::default());
    visitor.visit(&MarkerArray { markers: vec![full_marker(), Marker::default(), full_marker()] });
    visitor.visit(&MarkerArray::default());
}

/// The `tests/python/` folder.
pub fn python_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("python")
}

/// What to run once to get the Python packages these tests use.
pub const PYTHON_INSTALL_HINT: &str = "python3 -m pip install rosbags mcap mcap-ros2-support";

/// Runs `python3 tests/python/<script> <args>` and fails the test, with the script's
/// output, unless it exits 0. A missing `python3` or package fails too (CI installs them).
pub fn run_python_checker(script: &str, args: &[&Path]) -> String {
    let imports = Command::new("python3").args(["-c", "import numpy, rosbags, mcap, mcap_ros2"]).output();
    match imports {
        Err(error) => panic!("python3 could not be run ({error}): install Python 3, then `{PYTHON_INSTALL_HINT}`"),
        Ok(output) if !output.status.success() => panic!(
            "a Python package is missing: run `{PYTHON_INSTALL_HINT}`\n{}",
            String::from_utf8_lossy(&output.stderr)
        ),
        Ok(_) => {}
    }
    let output = Command::new("python3")
        .arg(python_dir().join(script))
        .args(args)
        .output()
        .unwrap_or_else(|error| panic!("python3 {script} could not be run: {error}"));
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "python3 {script} failed ({}):\n{stdout}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

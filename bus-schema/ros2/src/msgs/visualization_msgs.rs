//! `visualization_msgs`: markers for viewers (RViz, Foxglove, Rerun), Jazzy's layout.

use super::builtin_interfaces::Duration;
use super::geometry_msgs::{Point, Pose, Vector3};
use super::sensor_msgs::CompressedImage;
use super::std_msgs::{ColorRGBA, Header};

ros_message! {
    /// A texture coordinate of a `TRIANGLE_LIST` vertex, each in `0.0..=1.0`.
    #[derive(Default, Copy)]
    "visualization_msgs/msg/UVCoordinate" => pub struct UVCoordinate {
        /// Horizontal texture coordinate.
        pub u: f32,
        /// Vertical texture coordinate.
        pub v: f32,
    }
}

ros_message! {
    /// A mesh file sent inline.
    #[derive(Default)]
    "visualization_msgs/msg/MeshFile" => pub struct MeshFile {
        /// File name; its extension tells the format.
        pub filename: String,
        /// The file's bytes.
        pub data: Vec<u8>,
    }
}

ros_message! {
    /// One shape to draw (Jazzy layout, with texture, UV and mesh file fields).
    #[derive(Default)]
    "visualization_msgs/msg/Marker" => pub struct Marker {
        /// Stamp and frame of `pose`.
        pub header: Header,
        /// Namespace; with `id` it names the marker.
        pub ns: String,
        /// Id within `ns`.
        pub id: i32,
        /// Shape: one of the shape constants (`Marker::SPHERE`).
        pub r#type: i32,
        /// `Marker::ADD` (also modifies), `Marker::DELETE` or `Marker::DELETEALL`.
        pub action: i32,
        /// Pose of the shape, m.
        pub pose: Pose,
        /// Size along x, y, z, m (1 = 1 m).
        pub scale: Vector3,
        /// Colour, components in `0.0..=1.0`.
        pub color: ColorRGBA,
        /// How long the marker stays; zero means forever.
        pub lifetime: Duration,
        /// Whether the marker moves with its frame.
        pub frame_locked: bool,
        /// Points of `LINE_STRIP`, `LINE_LIST`, `POINTS`, `CUBE_LIST`, `SPHERE_LIST`,
        /// `TRIANGLE_LIST`, m.
        pub points: Vec<Point>,
        /// Per-point colours (empty: use `color`).
        pub colors: Vec<ColorRGBA>,
        /// Texture resource URI (`TRIANGLE_LIST`).
        pub texture_resource: String,
        /// Inline texture.
        pub texture: CompressedImage,
        /// Texture coordinates, one per point.
        pub uv_coordinates: Vec<UVCoordinate>,
        /// Text of `TEXT_VIEW_FACING`.
        pub text: String,
        /// Mesh resource URI of `MESH_RESOURCE`.
        pub mesh_resource: String,
        /// Inline mesh.
        pub mesh_file: MeshFile,
        /// Whether to use the mesh's own materials.
        pub mesh_use_embedded_materials: bool,
    }
    constants {
        /// Shape: arrow.
        ARROW: i32 = 0;
        /// Shape: box.
        CUBE: i32 = 1;
        /// Shape: sphere (an ellipsoid with `scale`).
        SPHERE: i32 = 2;
        /// Shape: cylinder.
        CYLINDER: i32 = 3;
        /// Shape: line through `points`.
        LINE_STRIP: i32 = 4;
        /// Shape: a segment per pair of `points`.
        LINE_LIST: i32 = 5;
        /// Shape: a box at each point.
        CUBE_LIST: i32 = 6;
        /// Shape: a sphere at each point.
        SPHERE_LIST: i32 = 7;
        /// Shape: a dot at each point.
        POINTS: i32 = 8;
        /// Shape: `text`, facing the viewer.
        TEXT_VIEW_FACING: i32 = 9;
        /// Shape: the mesh at `mesh_resource`.
        MESH_RESOURCE: i32 = 10;
        /// Shape: a triangle per three `points`.
        TRIANGLE_LIST: i32 = 11;
        /// Shape: arrows along `points`.
        ARROW_STRIP: i32 = 12;
        /// Action: add or replace.
        ADD: i32 = 0;
        /// Action: same as `ADD`.
        MODIFY: i32 = 0;
        /// Action: remove this marker.
        DELETE: i32 = 2;
        /// Action: remove every marker.
        DELETEALL: i32 = 3;
    }
}

ros_message! {
    /// Several markers in one message.
    #[derive(Default)]
    "visualization_msgs/msg/MarkerArray" => pub struct MarkerArray {
        /// The markers.
        pub markers: Vec<Marker>,
    }
}

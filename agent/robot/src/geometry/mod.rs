//! Plane geometry for coverage control: convex polygons, half-plane clipping and the
//! Voronoi cell of one generator (eq. 1 of the paper).
//!
//! Conventions: positions are metres in the region's frame, polygons are
//! counter-clockwise vertex lists without the first vertex repeated, and a point on a
//! polygon's boundary counts as inside.

mod clip_half_plane;
mod polygon;
mod voronoi_cell;

pub use clip_half_plane::{HalfPlane, clip_half_plane};
pub use polygon::{ConvexPolygon, PolygonBuildError};
pub use voronoi_cell::{
    RANGE_DISK_SIDES, Site, buffered_voronoi_cell, is_full_voronoi_cell, range_limited_cell, robot_cell, voronoi_cell,
    voronoi_cell_from_nearest, within_range_disk,
};

/// A position in the plane, metres.
pub type Point = nalgebra::Point2<f64>;
/// A displacement or velocity in the plane (metres, or metres per second).
pub type Vector = nalgebra::Vector2<f64>;

/// The z component of the cross product `a x b` (twice the signed area of the triangle
/// spanned by `a` and `b`; positive when `b` is counter-clockwise from `a`).
#[inline]
pub fn cross(a: Vector, b: Vector) -> f64 {
    a.x * b.y - a.y * b.x
}

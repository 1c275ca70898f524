//! Clipping a convex polygon by a half-plane (one Sutherland-Hodgman stage).

use super::{ConvexPolygon, Point, Vector};

/// The closed half-plane `{ q : normal . q <= offset }`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlane {
    /// Outward normal (need not be unit length).
    pub normal: Vector,
    /// Offset in the units of `normal . q`.
    pub offset: f64,
}

impl HalfPlane {
    /// The half-plane of points at least as close to `p` as to `other`: the side of their
    /// perpendicular bisector that holds `p`.
    ///
    /// ```
    /// use robot::geometry::{HalfPlane, Point};
    /// let h = HalfPlane::closer_to(Point::new(0.0, 0.0), Point::new(1.0, 0.0));
    /// assert!(h.signed_excess(Point::new(0.5, 7.0)).abs() < 1e-15); // on the bisector x = 0.5
    /// ```
    pub fn closer_to(p: Point, other: Point) -> Self {
        let normal = other - p;
        let offset = 0.5 * (other.coords.norm_squared() - p.coords.norm_squared());
        Self { normal, offset }
    }

    /// `normal . q - offset`: negative inside, zero on the line, positive outside.
    #[inline]
    pub fn signed_excess(&self, q: Point) -> f64 {
        self.normal.dot(&q.coords) - self.offset
    }
}

/// Intersects a convex polygon with a half-plane.
///
/// The result is convex and counter-clockwise; it is degenerate (fewer than 3 vertices)
/// when the half-plane misses the polygon or touches it only on an edge or vertex.
/// Vertices on the line are kept once.
///
/// ```
/// use robot::geometry::{ConvexPolygon, HalfPlane, Vector, clip_half_plane};
/// let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
/// // Keep x <= 0.25: a 0.25 x 1 strip.
/// let strip = clip_half_plane(&unit, &HalfPlane { normal: Vector::new(1.0, 0.0), offset: 0.25 });
/// assert!((strip.area() - 0.25).abs() < 1e-15);
/// ```
pub fn clip_half_plane(polygon: &ConvexPolygon, half_plane: &HalfPlane) -> ConvexPolygon {
    let mut out = Vec::with_capacity(polygon.vertices().len() + 1);
    clip_into(polygon.vertices(), half_plane, &mut out);
    ConvexPolygon::from_clipped(out)
}

/// Clips `polygon` in place, with `scratch` as the buffer the clipped vertices are built
/// in (it ends with the old ones): no allocation once the buffers are large enough.
pub(crate) fn clip_half_plane_in_place(polygon: &mut ConvexPolygon, half_plane: &HalfPlane, scratch: &mut Vec<Point>) {
    clip_into(polygon.vertices(), half_plane, scratch);
    polygon.swap_vertices(scratch);
}

/// The clipped vertices of `vertices` (convex, counter-clockwise) into `out` (cleared).
fn clip_into(vertices: &[Point], half_plane: &HalfPlane, out: &mut Vec<Point>) {
    out.clear();
    let n = vertices.len();
    if n == 0 {
        return;
    }
    let mut prev = vertices[n - 1];
    let mut prev_excess = half_plane.signed_excess(prev);
    for &curr in vertices {
        let curr_excess = half_plane.signed_excess(curr);
        let prev_in = prev_excess <= 0.0;
        let curr_in = curr_excess <= 0.0;
        // Vertices are kept once: a crossing can round onto a vertex.
        let mut keep = |q: Point| {
            if out.last() != Some(&q) {
                out.push(q);
            }
        };
        if prev_in != curr_in {
            // The edge crosses the line strictly between its ends.
            let t = prev_excess / (prev_excess - curr_excess);
            keep(prev + (curr - prev) * t);
        }
        if curr_in {
            keep(curr);
        }
        prev = curr;
        prev_excess = curr_excess;
    }
    if out.len() > 1 && out.first() == out.last() {
        out.pop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_plane_missing_the_polygon_leaves_nothing() {
        let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let out = clip_half_plane(&unit, &HalfPlane { normal: Vector::new(1.0, 0.0), offset: -1.0 });
        assert!(out.is_degenerate());
        assert_eq!(out.area(), 0.0);
    }

    #[test]
    fn half_plane_containing_the_polygon_leaves_it_unchanged() {
        let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let out = clip_half_plane(&unit, &HalfPlane { normal: Vector::new(1.0, 1.0), offset: 2.0 });
        assert_eq!(out.vertices(), unit.vertices());
    }

    #[test]
    fn diagonal_cut_of_unit_square_leaves_a_triangle_of_half_area() {
        // x + y <= 1 keeps the triangle (0,0), (1,0), (0,1).
        let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let out = clip_half_plane(&unit, &HalfPlane { normal: Vector::new(1.0, 1.0), offset: 1.0 });
        assert_eq!(out.vertices().len(), 3);
        assert!((out.area() - 0.5).abs() < 1e-15);
    }

    #[test]
    fn line_through_an_edge_keeps_the_polygon() {
        // x <= 1 touches the right edge: the whole square stays.
        let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let out = clip_half_plane(&unit, &HalfPlane { normal: Vector::new(1.0, 0.0), offset: 1.0 });
        assert_eq!(out.area(), 1.0);
    }
}

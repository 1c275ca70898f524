//! Convex polygons: construction with validation, area, centroid, containment.

use super::{Point, Vector, cross};

/// Why a vertex list is not a usable convex polygon.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonBuildError {
    /// Fewer than three vertices.
    #[error("a polygon needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    /// A coordinate is NaN or infinite.
    #[error("vertex {0} is not finite")]
    NonFiniteVertex(usize),
    /// The vertices are not in counter-clockwise convex order (or the polygon has no area).
    #[error("vertices are not a counter-clockwise convex polygon with positive area")]
    NotConvexCounterClockwise,
    /// A rectangle with `x1 <= x0` or `y1 <= y0`, a non-finite corner, or a width, height
    /// or area that is not a normal `f64` (overflowing, or so thin that areas underflow).
    #[error("rectangle [{x0}, {x1}] x [{y0}, {y1}] is empty, not finite, or too thin or too large for f64")]
    EmptyRectangle { x0: f64, y0: f64, x1: f64, y1: f64 },
}

/// A convex polygon: counter-clockwise vertices, first vertex not repeated.
///
/// A polygon produced by clipping may be *degenerate* (fewer than 3 vertices, zero
/// area), for example the cell of a robot that shares its position with a lower id; such
/// polygons have area 0 and no centroid. Polygons built with [`ConvexPolygon::new`] or
/// [`ConvexPolygon::rectangle`] always have positive area.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolygon {
    vertices: Vec<Point>,
}

impl ConvexPolygon {
    /// Builds a validated convex polygon from counter-clockwise vertices.
    ///
    /// Collinear consecutive vertices are allowed.
    ///
    /// # Errors
    /// [`PolygonBuildError`] when there are fewer than 3 vertices, a vertex is not finite,
    /// or the vertices are not convex and counter-clockwise with positive area.
    ///
    /// ```
    /// use robot::geometry::{ConvexPolygon, Point};
    /// let tri = ConvexPolygon::new(vec![Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(0.0, 1.0)]).unwrap();
    /// assert!((tri.area() - 0.5).abs() < 1e-15);
    /// assert!(ConvexPolygon::new(vec![Point::new(0.0, 0.0), Point::new(0.0, 1.0), Point::new(1.0, 0.0)]).is_err());
    /// ```
    pub fn new(vertices: Vec<Point>) -> Result<Self, PolygonBuildError> {
        let n = vertices.len();
        if n < 3 {
            return Err(PolygonBuildError::TooFewVertices(n));
        }
        if let Some(i) = vertices.iter().position(|v| !(v.x.is_finite() && v.y.is_finite())) {
            return Err(PolygonBuildError::NonFiniteVertex(i));
        }
        let scale = vertices.iter().map(|v| v.coords.norm()).fold(1.0_f64, f64::max);
        let tol = 1e-12 * scale * scale;
        for i in 0..n {
            let a = vertices[i];
            let b = vertices[(i + 1) % n];
            let c = vertices[(i + 2) % n];
            if cross(b - a, c - b) < -tol {
                return Err(PolygonBuildError::NotConvexCounterClockwise);
            }
        }
        let polygon = Self { vertices };
        if polygon.area() <= tol {
            return Err(PolygonBuildError::NotConvexCounterClockwise);
        }
        Ok(polygon)
    }

    /// The axis-aligned rectangle `[x0, x1] x [y0, y1]`.
    ///
    /// # Errors
    /// [`PolygonBuildError::EmptyRectangle`] unless `x0 < x1`, `y0 < y1`, all finite, and
    /// width, height and area are normal floating-point numbers (areas and cross products
    /// of the geometry code must neither overflow nor underflow).
    ///
    /// ```
    /// use robot::geometry::ConvexPolygon;
    /// let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
    /// assert_eq!(unit.area(), 1.0);
    /// let c = unit.centroid().unwrap();
    /// assert_eq!((c.x, c.y), (0.5, 0.5));
    /// ```
    pub fn rectangle(x0: f64, y0: f64, x1: f64, y1: f64) -> Result<Self, PolygonBuildError> {
        let finite = [x0, y0, x1, y1].iter().all(|v| v.is_finite());
        let (w, h) = (x1 - x0, y1 - y0);
        if !(finite && x0 < x1 && y0 < y1 && w.is_normal() && h.is_normal() && (w * h).is_normal()) {
            return Err(PolygonBuildError::EmptyRectangle { x0, y0, x1, y1 });
        }
        Ok(Self { vertices: vec![Point::new(x0, y0), Point::new(x1, y0), Point::new(x1, y1), Point::new(x0, y1)] })
    }

    /// Exchanges the vertices with `vertices`, which must be convex and counter-clockwise
    /// (clipping's output), possibly degenerate.
    pub(crate) fn swap_vertices(&mut self, vertices: &mut Vec<Point>) {
        std::mem::swap(&mut self.vertices, vertices);
    }

    /// Wraps vertices known to be convex and counter-clockwise (the output of clipping a
    /// valid polygon), possibly degenerate.
    pub(crate) fn from_clipped(vertices: Vec<Point>) -> Self {
        Self { vertices }
    }

    /// The vertices, counter-clockwise, first not repeated.
    pub fn vertices(&self) -> &[Point] {
        &self.vertices
    }

    /// Iterates over the edges `(a, b)` in counter-clockwise order.
    pub fn edges(&self) -> impl Iterator<Item = (Point, Point)> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |i| (self.vertices[i], self.vertices[(i + 1) % n]))
    }

    /// True when the polygon has fewer than 3 vertices or no area.
    pub fn is_degenerate(&self) -> bool {
        self.vertices.len() < 3 || self.area() <= 0.0
    }

    /// Area in square metres (shoelace formula); 0 for a degenerate polygon.
    pub fn area(&self) -> f64 {
        if self.vertices.len() < 3 {
            return 0.0;
        }
        let o = self.vertices[0];
        let mut twice = 0.0;
        for w in self.vertices[1..].windows(2) {
            twice += cross(w[0] - o, w[1] - o);
        }
        (0.5 * twice).max(0.0)
    }

    /// Area centroid (uniform density); `None` for a degenerate polygon.
    pub fn centroid(&self) -> Option<Point> {
        if self.vertices.len() < 3 {
            return None;
        }
        let o = self.vertices[0];
        let mut twice_area = 0.0;
        let mut first = Vector::zeros();
        for w in self.vertices[1..].windows(2) {
            let (a, b) = (w[0] - o, w[1] - o);
            let t = cross(a, b);
            twice_area += t;
            first += (a + b) * t;
        }
        (twice_area > 0.0).then(|| o + first / (3.0 * twice_area))
    }

    /// Whether `q` lies inside or on the boundary (within a relative tolerance of 1e-12).
    pub fn contains(&self, q: Point) -> bool {
        if self.vertices.len() < 3 {
            return false;
        }
        // The tolerance only for a point outside an edge's line (its square roots are
        // most of the cost, and a point on the inner side needs none).
        let mut scale = None;
        self.edges().all(|(a, b)| {
            let side = cross(b - a, q - a);
            side >= 0.0
                || side >= -1e-12 * *scale.get_or_insert_with(|| self.diameter_bound().max(1e-300)) * (b - a).norm()
        })
    }

    /// Whether `q` is on the inner side of every edge's line (or on it), with no
    /// tolerance: [`ConvexPolygon::contains`] without its allowance for rounding.
    pub(crate) fn holds_strictly(&self, q: Point) -> bool {
        self.vertices.len() >= 3 && self.edges().all(|(a, b)| cross(b - a, q - a) >= 0.0)
    }

    /// The point of the polygon (inside or boundary) nearest to `q`.
    pub fn closest_point(&self, q: Point) -> Point {
        match self.vertices.len() {
            0 => q,
            1 => self.vertices[0],
            _ if self.contains(q) => q,
            _ => self.closest_boundary_point(q),
        }
    }

    /// The point of the boundary nearest to `q` ([`ConvexPolygon::closest_point`] for a
    /// `q` outside; at least one vertex).
    pub(crate) fn closest_boundary_point(&self, q: Point) -> Point {
        let mut best = self.vertices[0];
        let mut best_d2 = f64::INFINITY;
        for (a, b) in self.edges() {
            let ab = b - a;
            let len2 = ab.norm_squared();
            let t = if len2 > 0.0 { ((q - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let p = a + ab * t;
            let d2 = (q - p).norm_squared();
            if d2 < best_d2 {
                best_d2 = d2;
                best = p;
            }
        }
        best
    }

    /// An upper bound on the polygon's diameter (the bounding-box diagonal), metres.
    pub fn diameter_bound(&self) -> f64 {
        let (lo, hi) = self.bounding_box();
        (hi - lo).norm()
    }

    /// The axis-aligned bounding box `(min, max)`.
    pub fn bounding_box(&self) -> (Point, Point) {
        let mut lo = Point::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Point::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for v in &self.vertices {
            lo = Point::new(lo.x.min(v.x), lo.y.min(v.y));
            hi = Point::new(hi.x.max(v.x), hi.y.max(v.y));
        }
        (lo, hi)
    }

    /// The largest distance from `q` to a vertex (the polygon lies in that disc).
    pub fn max_vertex_distance(&self, q: Point) -> f64 {
        self.vertices.iter().map(|v| (v - q).norm_squared()).fold(0.0, f64::max).sqrt()
    }

    /// [`ConvexPolygon::is_degenerate`] and [`ConvexPolygon::max_vertex_distance`] from
    /// `q`, in one pass over the vertices (what a cell being cut asks after every cut).
    pub(crate) fn degeneracy_and_reach(&self, q: Point) -> (bool, f64) {
        let Some(&o) = self.vertices.first() else { return (true, 0.0) };
        let (mut twice_area, mut reach_squared) = (0.0, 0.0_f64.max((o - q).norm_squared()));
        // The area's terms as `area` sums them.
        for w in self.vertices[1..].windows(2) {
            twice_area += cross(w[0] - o, w[1] - o);
            reach_squared = reach_squared.max((w[0] - q).norm_squared());
        }
        if let [_, .., last] = self.vertices[..] {
            reach_squared = reach_squared.max((last - q).norm_squared());
        }
        // As `area` does: a NaN area is no area.
        (self.vertices.len() < 3 || (0.5 * twice_area).max(0.0) <= 0.0, reach_squared.sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degeneracy_and_reach_are_is_degenerate_and_max_vertex_distance() {
        let q = Point::new(0.3, -0.2);
        let shapes = [
            vec![],
            vec![Point::new(1.0, 1.0)],
            vec![Point::new(0.0, 0.0), Point::new(2.0, 1.0)],
            vec![Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(2.0, 0.0)],
            vec![Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(1.0, 1.0), Point::new(0.0, 1.0)],
            vec![Point::new(0.0, 0.0), Point::new(f64::NAN, 0.0), Point::new(0.0, 1.0)],
            vec![Point::new(0.0, 0.0), Point::new(1e308, 0.0), Point::new(1e308, 1e308), Point::new(-1e308, 1e308)],
        ];
        for vertices in shapes {
            let p = ConvexPolygon::from_clipped(vertices);
            let (degenerate, reach) = p.degeneracy_and_reach(q);
            assert_eq!(degenerate, p.is_degenerate(), "{p:?}");
            assert_eq!(reach.to_bits(), p.max_vertex_distance(q).to_bits(), "{p:?}");
        }
    }

    #[test]
    fn clockwise_square_is_rejected() {
        let cw = vec![Point::new(0.0, 0.0), Point::new(0.0, 1.0), Point::new(1.0, 1.0), Point::new(1.0, 0.0)];
        assert_eq!(ConvexPolygon::new(cw), Err(PolygonBuildError::NotConvexCounterClockwise));
    }

    #[test]
    fn non_convex_quadrilateral_is_rejected() {
        // A dart: (0.5, 0.2) is a reflex vertex.
        let dart = vec![Point::new(0.0, 0.0), Point::new(0.5, 0.2), Point::new(1.0, 0.0), Point::new(0.5, 1.0)];
        assert!(ConvexPolygon::new(dart).is_err());
    }

    #[test]
    fn triangle_centroid_is_mean_of_vertices() {
        // Centroid of (0,0), (3,0), (0,3) is (1, 1); area 4.5.
        let t = ConvexPolygon::new(vec![Point::new(0.0, 0.0), Point::new(3.0, 0.0), Point::new(0.0, 3.0)]).unwrap();
        let c = t.centroid().unwrap();
        assert!((c.x - 1.0).abs() < 1e-15 && (c.y - 1.0).abs() < 1e-15);
        assert!((t.area() - 4.5).abs() < 1e-15);
    }

    #[test]
    fn boundary_points_are_contained() {
        let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        assert!(unit.contains(Point::new(0.0, 0.5)));
        assert!(unit.contains(Point::new(1.0, 1.0)));
        assert!(!unit.contains(Point::new(1.0 + 1e-9, 0.5)));
        // Outside an edge's line by less than the tolerance (1e-12 of the diameter) is in.
        assert!(unit.contains(Point::new(1.0 + 1e-13, 0.5)));
        assert!(unit.contains(Point::new(0.5, -1e-13)));
        assert!(!unit.contains(Point::new(0.5, f64::NAN)));
    }

    #[test]
    fn closest_point_projects_onto_nearest_edge() {
        let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let p = unit.closest_point(Point::new(2.0, 0.5));
        assert_eq!((p.x, p.y), (1.0, 0.5));
        let corner = unit.closest_point(Point::new(-1.0, -2.0));
        assert_eq!((corner.x, corner.y), (0.0, 0.0));
    }

    #[test]
    fn empty_rectangle_is_rejected() {
        assert!(ConvexPolygon::rectangle(0.0, 0.0, 0.0, 1.0).is_err());
        assert!(ConvexPolygon::rectangle(0.0, f64::NAN, 1.0, 1.0).is_err());
        // Found by the estimate_light fuzzer: a 4.6e-10 x 1.7e-316 rectangle, whose area
        // underflows, let `contains` accept points outside it.
        assert!(ConvexPolygon::rectangle(3.2e-319, 0.0, 4.6e-10, 1.7e-316).is_err());
        assert!(ConvexPolygon::rectangle(-1e308, 0.0, 1e308, 1.0).is_err(), "width overflows");
        assert!(ConvexPolygon::rectangle(0.0, 0.0, 1e200, 1e200).is_err(), "area overflows");
        assert!(ConvexPolygon::rectangle(-1e3, -1e3, 1e3, 1e3).is_ok());
    }
}

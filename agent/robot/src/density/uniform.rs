//! The uniform density rho = 1: exact polygon moments.

use super::{CellMoments, Density};
use crate::geometry::{ConvexPolygon, Point, Vector, cross};

/// The uniform density `rho(q) = 1` (plain area coverage).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Uniform;

/// Area, first and second moments of a polygon about `origin`, exact (triangle fan).
pub(crate) fn polygon_moments(cell: &ConvexPolygon, origin: Point) -> CellMoments {
    let v = cell.vertices();
    if v.len() < 3 {
        return CellMoments::zero(origin);
    }
    let (mut area2, mut first, mut second) = (0.0, Vector::zeros(), 0.0);
    for i in 0..v.len() {
        let a = v[i] - origin;
        let b = v[(i + 1) % v.len()] - origin;
        let t = cross(a, b);
        area2 += t;
        first += (a + b) * t;
        second += t * (a.norm_squared() + a.dot(&b) + b.norm_squared());
    }
    CellMoments {
        log_scale: 0.0,
        scaled_mass: (0.5 * area2).max(0.0),
        scaled_first: first / 6.0,
        scaled_second: second / 12.0,
        origin,
    }
}

impl Density for Uniform {
    fn value(&self, _q: Point) -> f64 {
        1.0
    }

    /// ```
    /// use robot::density::{Density, Uniform};
    /// use robot::geometry::ConvexPolygon;
    /// // Unit square: mass 1, centroid (0.5, 0.5), cost about the centre 1/6.
    /// let m = Uniform.cell_moments(&ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap());
    /// assert!((m.mass() - 1.0).abs() < 1e-15);
    /// let c = m.centroid().unwrap();
    /// assert!((c.x - 0.5).abs() < 1e-15 && (c.y - 0.5).abs() < 1e-15);
    /// assert!((m.cost_about(c) - 1.0 / 6.0).abs() < 1e-15);
    /// ```
    fn cell_moments(&self, cell: &ConvexPolygon) -> CellMoments {
        let origin = cell.vertices().first().copied().unwrap_or(Point::origin());
        polygon_moments(cell, origin)
    }

    fn peak_in(&self, cell: &ConvexPolygon) -> Point {
        cell.centroid().unwrap_or_else(|| cell.vertices().first().copied().unwrap_or(Point::origin()))
    }
}

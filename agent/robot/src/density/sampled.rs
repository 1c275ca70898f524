//! The paper's discrete method (Section IV.A): the density known at sample points only.

use super::{CellMoments, Density};
use crate::geometry::{ConvexPolygon, Point, Vector};

/// A regular grid of sample points `q_j` over a region, each standing for an equal
/// share of the region's area.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleGrid {
    points: Vec<Point>,
    area_per_point: f64,
}

impl SampleGrid {
    /// `points_per_side` x `points_per_side` cell-centred points on the region's bounding
    /// box, keeping those inside the region. `points_per_side` is clamped to at least 1.
    ///
    /// ```
    /// use robot::density::SampleGrid;
    /// use robot::geometry::ConvexPolygon;
    /// let grid = SampleGrid::new(&ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap(), 10);
    /// assert_eq!(grid.points().len(), 100);
    /// assert!((grid.points()[0].x - 0.05).abs() < 1e-15);
    /// ```
    pub fn new(region: &ConvexPolygon, points_per_side: u32) -> Self {
        let n = points_per_side.max(1);
        let (lo, hi) = region.bounding_box();
        let (dx, dy) = ((hi.x - lo.x) / f64::from(n), (hi.y - lo.y) / f64::from(n));
        let mut points = Vec::with_capacity((n * n) as usize);
        for i in 0..n {
            for j in 0..n {
                let q = Point::new(lo.x + (f64::from(j) + 0.5) * dx, lo.y + (f64::from(i) + 0.5) * dy);
                if region.contains(q) {
                    points.push(q);
                }
            }
        }
        Self { points, area_per_point: dx * dy }
    }

    /// The sample points.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// Moments from the samples inside `cell` (the discrete Voronoi cell of eq. 1:
    /// the samples closer to this robot than to any other), about the cell's first vertex.
    pub fn cell_moments<D: Density + ?Sized>(&self, density: &D, cell: &ConvexPolygon) -> CellMoments {
        let origin = cell.vertices().first().copied().unwrap_or(Point::origin());
        let (mut mass, mut first, mut second) = (0.0, Vector::zeros(), 0.0);
        for &q in self.points.iter().filter(|&&q| cell.contains(q)) {
            let w = density.value(q) * self.area_per_point;
            let d = q - origin;
            mass += w;
            first += d * w;
            second += w * d.norm_squared();
        }
        CellMoments { log_scale: 0.0, scaled_mass: mass, scaled_first: first, scaled_second: second, origin }
    }
}

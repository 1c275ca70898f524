//! Densities over the region and the moments of a Voronoi cell under them: mass and
//! mass centroid (eq. 2), coverage cost (eq. 3).
//!
//! Two ways to integrate, selected by [`CentroidMethod`]:
//! - [`CentroidMethod::Exact`]: the integrals themselves, to better than 1e-9 relative
//!   for the Gaussian at any drop-off rate and any region size (see [`Gaussian`]), and in
//!   closed form for the uniform density.
//! - [`CentroidMethod::Sampled`]: the paper's discrete method (Section IV.A): the density
//!   is known only at sample points `q_j` (a regular grid here); a cell's moments are sums
//!   over the samples it contains.
//!
//! # Underflow
//! Far from the light a Gaussian cell's mass is below the smallest `f64` (exp(-100 r^2)
//! at r = 3 is 1e-391). [`CellMoments`] therefore keeps every moment divided by a common
//! scale `exp(log_scale)` chosen at the cell's point nearest the density's peak: the
//! centroid is a ratio of moments and stays exact at any distance. Only when the scaled
//! mass itself is zero (a degenerate cell, or a sampled cell holding no sample) is there no
//! centroid; [`cell_target`] then falls back on purpose, as documented there.

mod gaussian;
mod quadrature;
mod sampled;
mod special;
mod uniform;

pub use gaussian::Gaussian;
pub use sampled::SampleGrid;
pub use uniform::Uniform;

use crate::geometry::{ConvexPolygon, Point, Vector};

/// Moments of a density over a cell, all divided by the common factor `exp(log_scale)`.
///
/// `first` and `second` are taken about `origin`: `first = integral (q - origin) rho`,
/// `second = integral |q - origin|^2 rho` (units: mass times metres, and times square metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellMoments {
    /// Natural log of the factor the stored moments are divided by.
    pub log_scale: f64,
    /// Scaled mass `integral rho / exp(log_scale)`.
    pub scaled_mass: f64,
    /// Scaled first moment about `origin`.
    pub scaled_first: Vector,
    /// Scaled second moment about `origin`.
    pub scaled_second: f64,
    /// The point the first and second moments are taken about.
    pub origin: Point,
}

impl CellMoments {
    /// Moments of nothing (a degenerate cell).
    pub fn zero(origin: Point) -> Self {
        Self { log_scale: 0.0, scaled_mass: 0.0, scaled_first: Vector::zeros(), scaled_second: 0.0, origin }
    }

    /// The mass `integral_V rho(q) dq` (eq. 2's denominator); may underflow to 0.
    pub fn mass(&self) -> f64 {
        self.scaled_mass * self.log_scale.exp()
    }

    /// The natural log of the mass, finite even where [`CellMoments::mass`] underflows;
    /// `-inf` for a massless cell.
    pub fn log_mass(&self) -> f64 {
        self.scaled_mass.ln() + self.log_scale
    }

    /// The mass centroid (eq. 2), or `None` when the cell has no (scaled) mass.
    pub fn centroid(&self) -> Option<Point> {
        let c = self.origin + self.scaled_first / self.scaled_mass;
        (self.scaled_mass > 0.0 && c.x.is_finite() && c.y.is_finite()).then_some(c)
    }

    /// The cell's term of the coverage cost (eq. 3), `integral_V |q - p|^2 rho(q) dq`.
    pub fn cost_about(&self, p: Point) -> f64 {
        let d = self.origin - p;
        let scaled = self.scaled_second + 2.0 * d.dot(&self.scaled_first) + d.norm_squared() * self.scaled_mass;
        (scaled.max(0.0) * self.log_scale.exp()).max(0.0)
    }
}

/// A density `rho(q) >= 0` over the plane that can integrate itself over a convex cell.
pub trait Density {
    /// The density at `q`.
    fn value(&self, q: Point) -> f64;

    /// Mass, first and second moments over `cell` (zero for a degenerate cell).
    fn cell_moments(&self, cell: &ConvexPolygon) -> CellMoments;

    /// The point of `cell` the moments' scale refers to: where the density peaks in the cell.
    fn peak_in(&self, cell: &ConvexPolygon) -> Point;
}

/// How a cell's moments are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", rename_all_fields = "kebab-case", tag = "kind")]
pub enum CentroidMethod {
    /// The integrals over the exact cell polygon.
    #[default]
    Exact,
    /// The paper's discrete method over a `points_per_side` x `points_per_side` grid of
    /// sample points covering the region's bounding box (points outside the region dropped).
    Sampled {
        /// Grid points along each side; at least 1.
        points_per_side: u32,
    },
}

/// The finest sampled centroid grid, per side (a cell's centroid sums its square).
pub const MAX_POINTS_PER_SIDE: u32 = 2048;

impl CentroidMethod {
    /// Checks the settings: a sampled grid of 1 to [`MAX_POINTS_PER_SIDE`] points a side.
    ///
    /// # Errors
    /// What is wrong.
    pub fn validate(&self) -> Result<(), crate::InvalidValue> {
        match *self {
            Self::Exact => Ok(()),
            Self::Sampled { points_per_side } if (1..=MAX_POINTS_PER_SIDE).contains(&points_per_side) => Ok(()),
            Self::Sampled { points_per_side } => Err(crate::InvalidValue::new(
                "points-per-side",
                format!("must be 1 to {MAX_POINTS_PER_SIDE}, got {points_per_side}"),
            )),
        }
    }
}

/// Where a robot heads: the centroid of its cell, or a documented fallback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CellTarget {
    /// The mass centroid of the cell (eq. 2).
    Centroid(Point),
    /// The cell has area but no mass (a sampled cell with no sample in it, or every
    /// sample's density underflows): head for the point of the cell nearest the density's
    /// peak. That is the limit of the centroid as the Gaussian sharpens, it moves the robot
    /// toward the light, and it stays inside the robot's own cell (so it cannot cause a
    /// collision).
    NearestToPeak(Point),
    /// The cell has no area (the robot is the middle of three coincident robots, or lies
    /// outside the region): hold position.
    Hold(Point),
}

impl CellTarget {
    /// The target point, whichever case applies.
    pub fn point(&self) -> Point {
        match *self {
            Self::Centroid(p) | Self::NearestToPeak(p) | Self::Hold(p) => p,
        }
    }
}

/// The target of a robot at `position` with cell `cell`, and the cell's moments.
pub fn cell_target<D: Density + ?Sized>(
    density: &D,
    cell: &ConvexPolygon,
    position: Point,
    method: CentroidMethod,
    samples: Option<&SampleGrid>,
) -> (CellTarget, CellMoments) {
    if cell.is_degenerate() {
        return (CellTarget::Hold(position), CellMoments::zero(position));
    }
    let moments = match (method, samples) {
        (CentroidMethod::Sampled { .. }, Some(grid)) => grid.cell_moments(density, cell),
        _ => density.cell_moments(cell),
    };
    match moments.centroid() {
        Some(c) => (CellTarget::Centroid(c), moments),
        None => (CellTarget::NearestToPeak(density.peak_in(cell)), moments),
    }
}

/// The largest distance from a generator to the mass centroid (exact) of its Voronoi cell
/// among `sites` under `density`: zero at a centroidal Voronoi tessellation. For checking
/// where a swarm ended.
///
/// ```
/// use robot::density::{Uniform, max_centroid_residual};
/// use robot::geometry::{ConvexPolygon, Point, Site};
/// let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
/// let at = |id, x, y| Site { id, position: Point::new(x, y) };
/// // Two robots at the centroids of the halves of the square: a CVT.
/// let r = max_centroid_residual(&[at(0, 0.25, 0.5), at(1, 0.75, 0.5)], &unit, &Uniform);
/// assert!(r < 1e-12);
/// ```
pub fn max_centroid_residual<D: Density + ?Sized>(
    sites: &[crate::geometry::Site],
    region: &ConvexPolygon,
    density: &D,
) -> f64 {
    sites
        .iter()
        .map(|me| {
            let others: Vec<crate::geometry::Site> = sites.iter().filter(|s| s.id != me.id).copied().collect();
            let cell = crate::geometry::voronoi_cell(me, &others, region);
            let (target, _) = cell_target(density, &cell, me.position, CentroidMethod::Exact, None);
            (target.point() - me.position).norm()
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampled_centroid_approaches_the_exact_one_as_the_grid_refines() {
        // The paper's corner cell [0, 0.5]^2 with the light at (0, 0), sigma = 100: the
        // discrete method's error shrinks with the sample spacing.
        let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let cell = ConvexPolygon::rectangle(0.0, 0.0, 0.5, 0.5).unwrap();
        let g = Gaussian::new(Point::new(0.0, 0.0), 100.0);
        let exact = g.cell_moments(&cell).centroid().unwrap();
        let error = |n: u32| {
            let grid = SampleGrid::new(&region, n);
            let (target, _) = cell_target(
                &g,
                &cell,
                Point::new(0.25, 0.25),
                CentroidMethod::Sampled { points_per_side: n },
                Some(&grid),
            );
            (target.point() - exact).norm()
        };
        let (coarse, fine) = (error(20), error(200));
        assert!(fine < coarse, "{fine} >= {coarse}");
        assert!(fine < 1e-3, "{fine}");
    }

    #[test]
    fn a_sampled_cell_without_samples_heads_for_the_point_nearest_the_light() {
        // A 2 x 2 grid has samples at 0.25 and 0.75 only; the cell [0.3, 0.4]^2 holds none.
        let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let cell = ConvexPolygon::rectangle(0.3, 0.3, 0.4, 0.4).unwrap();
        let grid = SampleGrid::new(&region, 2);
        let g = Gaussian::new(Point::new(0.0, 0.0), 100.0);
        let (target, _) =
            cell_target(&g, &cell, Point::new(0.35, 0.35), CentroidMethod::Sampled { points_per_side: 2 }, Some(&grid));
        assert_eq!(target, CellTarget::NearestToPeak(Point::new(0.3, 0.3)));
    }

    #[test]
    fn a_cell_of_zero_area_holds_position() {
        let flat = ConvexPolygon::from_clipped(vec![Point::new(0.0, 0.0), Point::new(1.0, 0.0)]);
        let here = Point::new(0.5, 0.0);
        let (target, moments) = cell_target(&Uniform, &flat, here, CentroidMethod::Exact, None);
        assert_eq!(target, CellTarget::Hold(here));
        assert_eq!(moments.mass(), 0.0);
    }
}

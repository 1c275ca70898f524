//! The Gaussian density of eq. 4 and its exact cell moments.
//!
//! # Method
//! The first and second moments follow from the mass by the divergence theorem as sums
//! of closed-form line integrals along the edges (see `with_boundary_moments`). The mass
//! is computed in polar coordinates about the centre `c`, where a convex cell is a signed
//! fan of one triangle per edge. Along a ray at angle theta an edge at distance `h` from
//! `c` sits at `R(theta) = h / cos(theta - phi)`, and the radial integral of
//! `exp(-sigma r^2) r dr` has a closed form. What remains is a smooth integral over theta
//! per edge, done by adaptive Gauss-Kronrod to 1e-11 relative. Two forms avoid
//! cancellation:
//! - `c` in the cell (or on its boundary): radial integrals from 0 to `R` ("head" form),
//!   all positive, with series where the closed forms cancel;
//! - `c` outside: the fan's angles sum to zero, so the cell integral is minus the signed
//!   sum of radial integrals from `R` to infinity ("tail" form), which are tiny for far
//!   edges instead of nearly equal, and carry the common factor `exp(-sigma d0^2)` (`d0` the
//!   distance from `c` to the cell) out of every term: no underflow at any distance.
//!
//! Where the density varies little over the cell (`sigma (R_max^2 - d0^2) <= 2`, which
//! covers `sigma -> 0`), a Gauss-Legendre product rule on a fan of triangles is more
//! accurate than either form and is used instead: 8 x 8 points, down to a symmetric
//! 12-point rule for the small cells of a dense swarm, whose exponent spans little
//! (`TriangleRule::for_exponent_span`).

use super::quadrature::{COMPONENTS, TriangleRule, Values, integrate_adaptive, integrate_triangle_with};
use super::special::{EXP_NEAR_ZERO_REACH, SQRT_PI, erfcx, exp_near_zero};
use super::uniform::polygon_moments;
use super::{CellMoments, Density};
use crate::geometry::{ConvexPolygon, Point, Vector, cross};

/// The Gaussian density `rho(q) = exp(-sigma |q - center|^2)` (eq. 4 with unit intensity).
///
/// `sigma` is the paper's drop-off rate in 1/m^2, not a standard deviation. The
/// intensity factor of eq. 4 cancels in the centroid and only scales the cost, so it is
/// left out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian {
    /// The peak, metres (the estimated light position).
    pub center: Point,
    /// Drop-off rate, 1/m^2, finite and `>= 0` (0 is the uniform density).
    pub sigma: f64,
}

/// Relative accuracy the angular quadrature aims at.
const ANGULAR_REL_TOL: f64 = 1e-11;
/// Below this variation of the exponent over the cell the product rule is used.
const SMOOTH_EXPONENT_SPAN: f64 = 2.0;

impl Gaussian {
    /// A Gaussian at `center` with drop-off rate `sigma` (1/m^2).
    pub fn new(center: Point, sigma: f64) -> Self {
        Self { center, sigma }
    }
}

impl Density for Gaussian {
    fn value(&self, q: Point) -> f64 {
        (-self.sigma * (q - self.center).norm_squared()).exp()
    }

    /// Exact moments (see the module docs), about `origin = center`.
    ///
    /// ```
    /// use robot::density::{Density, Gaussian};
    /// use robot::geometry::{ConvexPolygon, Point};
    /// // A wide square centred on the peak holds almost all of the mass pi / sigma and
    /// // has its centroid at the peak.
    /// let g = Gaussian::new(Point::new(0.0, 0.0), 100.0);
    /// let m = g.cell_moments(&ConvexPolygon::rectangle(-1.0, -1.0, 1.0, 1.0).unwrap());
    /// assert!((m.mass() / (std::f64::consts::PI / 100.0) - 1.0).abs() < 1e-12);
    /// assert!(m.centroid().unwrap().coords.norm() < 1e-12);
    /// ```
    fn cell_moments(&self, cell: &ConvexPolygon) -> CellMoments {
        let c = self.center;
        let (degenerate, rmax) = cell.degeneracy_and_reach(c);
        if degenerate {
            return CellMoments::zero(c);
        }
        if self.sigma <= 0.0 {
            return polygon_moments(cell, c);
        }
        let inside = cell.contains(c);
        let d0_sq = if inside { 0.0 } else { (cell.closest_boundary_point(c) - c).norm_squared() };
        let span = self.sigma * (rmax * rmax - d0_sq);
        if span <= SMOOTH_EXPONENT_SPAN {
            return self.smooth_moments(cell, d0_sq, span);
        }
        if inside { self.head_moments(cell) } else { self.tail_moments(cell, d0_sq) }
    }

    fn peak_in(&self, cell: &ConvexPolygon) -> Point {
        cell.closest_point(self.center)
    }
}

/// One edge of the fan seen from the centre: the ray parametrisation of its line.
struct FanEdge {
    theta_start: f64,
    sweep: f64,
    foot_distance: f64,
    foot_angle: f64,
    /// Distance from the centre to the nearest point of the edge segment.
    min_distance: f64,
}

impl FanEdge {
    /// `None` when the centre lies on the edge's line (the edge's fan triangle is flat).
    fn new(a: Vector, b: Vector) -> Option<Self> {
        let e = b - a;
        let len2 = e.norm_squared();
        let twice_area = cross(a, b);
        if len2 == 0.0 || twice_area.abs() <= 1e-14 * a.norm() * b.norm() {
            return None;
        }
        let t = -a.dot(&e) / len2;
        let foot = a + e * t;
        let min_distance = if (0.0..=1.0).contains(&t) { foot.norm() } else { a.norm().min(b.norm()) };
        Some(Self {
            min_distance,
            theta_start: a.y.atan2(a.x),
            sweep: twice_area.atan2(a.dot(&b)),
            foot_distance: foot.norm(),
            foot_angle: foot.y.atan2(foot.x),
        })
    }

    /// The angle at parameter `s in [0, 1]`, and the distance to the edge along that ray.
    fn ray(&self, s: f64) -> (f64, f64) {
        let theta = self.theta_start + s * self.sweep;
        let r = self.foot_distance / (theta - self.foot_angle).cos();
        (theta, r)
    }
}

impl Gaussian {
    /// Head form: `c` in the cell (or on its boundary); scale 1.
    fn head_moments(&self, cell: &ConvexPolygon) -> CellMoments {
        let c = self.center;
        let root = self.sigma.sqrt();
        // integral_0^R e^{-s r^2} r dr = -expm1(-x^2) / (2 s), x = sqrt(s) R; the 1/s is applied below.
        let radial = |r: f64| {
            let x = root * r;
            -(-x * x).exp_m1() * 0.5
        };
        let mut mass = 0.0;
        for (a, b) in cell.edges() {
            let Some(edge) = FanEdge::new(a - c, b - c) else { continue };
            // The radial term grows with r: its value at the far end bounds the edge's.
            let far = edge.ray(0.0).1.max(edge.ray(1.0).1);
            let [part] = integrate_adaptive(
                |t| [radial(edge.ray(t).1)],
                0.0,
                1.0,
                ANGULAR_REL_TOL,
                [radial(far).max(f64::MIN_POSITIVE)],
            );
            mass += edge.sweep * part;
        }
        self.with_boundary_moments(cell, mass / self.sigma, 0.0)
    }

    /// Tail form: `c` outside the cell; scaled by `exp(-s d0^2)`.
    fn tail_moments(&self, cell: &ConvexPolygon, d0_sq: f64) -> CellMoments {
        let c = self.center;
        let root = self.sigma.sqrt();
        let x0_sq = self.sigma * d0_sq;
        // integral_R^inf e^{-s r^2} r dr / e^{-s d0^2} = e^{-(x^2 - x0^2)} / (2 s); 1/s below.
        let radial = |r: f64| {
            let x = root * r;
            0.5 * (-(x * x - x0_sq)).exp()
        };
        let edges: Vec<FanEdge> = cell.edges().filter_map(|(a, b)| FanEdge::new(a - c, b - c)).collect();
        // The tail falls with r: its value at an edge's nearest point bounds the edge's
        // term. The cell integral is a signed sum over edges, so every edge is held to the
        // largest of them.
        let scale = edges.iter().map(|e| e.sweep.abs() * radial(e.min_distance)).fold(f64::MIN_POSITIVE, f64::max);
        let mut mass = 0.0;
        for edge in &edges {
            // An edge whose whole term is below the tolerance changes nothing: skip it.
            if edge.sweep.abs() * radial(edge.min_distance) < ANGULAR_REL_TOL * scale * 1e-3 {
                continue;
            }
            let sweep = edge.sweep.abs().max(f64::MIN_POSITIVE);
            let [part] = integrate_adaptive(|t| [radial(edge.ray(t).1)], 0.0, 1.0, ANGULAR_REL_TOL, [scale / sweep]);
            mass -= edge.sweep * part;
        }
        self.with_boundary_moments(cell, mass.max(0.0) / self.sigma, d0_sq)
    }

    /// Completes the moments from the (scaled) mass with two boundary identities, each a
    /// sum of closed-form line integrals of `rho` along the edges:
    /// - `integral (q - c) rho = -(1 / 2 sigma) oint rho n ds` (divergence of `rho`),
    /// - `integral |q - c|^2 rho = (mass - (1/2) oint rho (q - c).n ds) / sigma`
    ///   (divergence of `(q - c) rho`), where `(q - c).n` is constant on an edge.
    fn with_boundary_moments(&self, cell: &ConvexPolygon, scaled_mass: f64, d0_sq: f64) -> CellMoments {
        let c = self.center;
        let s = self.sigma;
        let mut normal_flux = Vector::zeros();
        let mut radial_flux = 0.0;
        for (a, b) in cell.edges() {
            let (a, b) = (a - c, b - c);
            let e = b - a;
            let len = e.norm();
            if len == 0.0 {
                continue;
            }
            let tangent = e / len;
            let normal = Vector::new(tangent.y, -tangent.x); // outward for a CCW polygon
            let h = a.dot(&normal);
            let line = gaussian_line_integral(s, h, a.dot(&tangent), b.dot(&tangent), d0_sq);
            normal_flux += normal * line;
            radial_flux += h * line;
        }
        CellMoments {
            log_scale: -s * d0_sq,
            scaled_mass,
            scaled_first: normal_flux * (-0.5 / s),
            scaled_second: ((scaled_mass - 0.5 * radial_flux) / s).max(0.0),
            origin: c,
        }
    }

    /// Product rule on a fan from vertex 0, for a density that varies little over the cell.
    fn smooth_moments(&self, cell: &ConvexPolygon, d0_sq: f64, span: f64) -> CellMoments {
        let c = self.center;
        let s = self.sigma;
        let rule = TriangleRule::for_exponent_span(span);
        // The exponent -s (r^2 - d0^2) lies in [-span, 0] over the cell (to rounding).
        let total = if span <= EXP_NEAR_ZERO_REACH {
            let exp = |x: f64| exp_near_zero(x.clamp(-EXP_NEAR_ZERO_REACH, 0.0));
            fan_integral(rule, cell, smooth_integrand(c, s, d0_sq, exp))
        } else {
            fan_integral(rule, cell, smooth_integrand(c, s, d0_sq, f64::exp))
        };
        CellMoments {
            log_scale: -s * d0_sq,
            scaled_mass: total[0].max(0.0),
            scaled_first: Vector::new(total[1], total[2]),
            scaled_second: total[3].max(0.0),
            origin: c,
        }
    }
}

/// The Gaussian about `c` of rate `s` at `q`, scaled by `exp(s d0_sq)`, and its moments'
/// weights `(1, q - c, |q - c|^2)` times it, with `exp` for the exponential.
fn smooth_integrand(c: Point, s: f64, d0_sq: f64, exp: impl Fn(f64) -> f64) -> impl FnMut(Point) -> Values {
    move |q: Point| {
        let d = q - c;
        let r2 = d.norm_squared();
        let w = exp(-s * (r2 - d0_sq));
        [w, w * d.x, w * d.y, w * r2]
    }
}

/// The integral of `f` over a convex `cell` (not degenerate) with `rule` on the fan of
/// triangles from its first vertex.
fn fan_integral(rule: &TriangleRule, cell: &ConvexPolygon, mut f: impl FnMut(Point) -> Values) -> Values {
    let v = cell.vertices();
    let mut total = [0.0; COMPONENTS];
    for i in 1..v.len() - 1 {
        let part = integrate_triangle_with(rule, &mut f, v[0], v[i], v[i + 1]);
        for k in 0..COMPONENTS {
            total[k] += part[k];
        }
    }
    total
}

/// `integral_{t0}^{t1} exp(-s (h^2 + t^2)) dt / exp(-s d0^2)`: the Gaussian along a line
/// at distance `|h|` from its centre, in closed form with `erf`, or with `erfcx` where
/// both ends lie on one side of the foot (no cancellation, no underflow). Requires
/// `h^2 + t^2 >= d0^2` on the segment.
fn gaussian_line_integral(s: f64, h: f64, t0: f64, t1: f64, d0_sq: f64) -> f64 {
    let (lo, hi, sign) = if t0 <= t1 { (t0, t1, 1.0) } else { (t1, t0, -1.0) };
    let root = s.sqrt();
    let factor = 0.5 * SQRT_PI / root;
    let one_sided = |near: f64, far: f64| {
        // 0 <= near <= far (distances along the line from the foot).
        let (a, b) = (root * near, root * far);
        let base = s * (h * h - d0_sq);
        (-(base + a * a)).exp() * erfcx(a) - (-(base + b * b)).exp() * erfcx(b)
    };
    let value = if lo >= 0.0 {
        one_sided(lo, hi)
    } else if hi <= 0.0 {
        one_sided(-hi, -lo)
    } else {
        (-s * (h * h - d0_sq)).exp() * (libm::erf(root * hi) + libm::erf(-root * lo))
    };
    sign * factor * value
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density::quadrature::{Values, integrate_triangle};

    /// High-accuracy reference: adaptive subdivision of triangles with the 8 x 8 rule
    /// (each triangle split in four until the four halves agree with the parent to 1e-14
    /// of the running scale), moments about `center`, divided by `exp(-sigma d0^2)`.
    fn reference(g: &Gaussian, cell: &ConvexPolygon) -> [f64; 4] {
        let c = g.center;
        let d0_sq = (cell.closest_point(c) - c).norm_squared();
        let s = g.sigma;
        let mut f = |q: Point| {
            let d = q - c;
            let w = (-s * (d.norm_squared() - d0_sq)).exp();
            [w, w * d.x, w * d.y, w * d.norm_squared()]
        };
        fn split(
            f: &mut dyn FnMut(Point) -> Values,
            a: Point,
            b: Point,
            c: Point,
            whole: Values,
            depth: u32,
            tol: f64,
        ) -> Values {
            let (ab, bc, ca) = (nalgebra::center(&a, &b), nalgebra::center(&b, &c), nalgebra::center(&c, &a));
            let parts = [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)];
            let vals: Vec<Values> = parts.iter().map(|&(p, q, r)| integrate_triangle(&mut *f, p, q, r)).collect();
            let mut sum = [0.0; 4];
            for v in &vals {
                for k in 0..4 {
                    sum[k] += v[k];
                }
            }
            let err = (0..4).map(|k| (sum[k] - whole[k]).abs()).fold(0.0, f64::max);
            if err <= tol || depth >= 14 {
                return sum;
            }
            let mut out = [0.0; 4];
            for (&(p, q, r), v) in parts.iter().zip(vals) {
                let sub = split(f, p, q, r, v, depth + 1, tol);
                for k in 0..4 {
                    out[k] += sub[k];
                }
            }
            out
        }
        let v = cell.vertices();
        let mut total = [0.0; 4];
        for i in 1..v.len() - 1 {
            let whole = integrate_triangle(&mut f, v[0], v[i], v[i + 1]);
            let part = split(&mut f, v[0], v[i], v[i + 1], whole, 0, 1e-15 * whole[0].abs().max(1e-300));
            for k in 0..4 {
                total[k] += part[k];
            }
        }
        total
    }

    /// Exact moments of an axis-aligned rectangle, from the separable 1D integrals:
    /// `[mass, first x, first y, second]` about the centre, divided by `exp(-sigma d0^2)`.
    fn rectangle_reference(g: &Gaussian, x0: f64, y0: f64, x1: f64, y1: f64) -> [f64; 4] {
        // 1D moments of exp(-s u^2) over [lo, hi] (u relative to the centre), each divided
        // by exp(-s d^2) with d the distance from 0 to [lo, hi]: (m0, m1, m2).
        fn axis(s: f64, lo: f64, hi: f64) -> (f64, f64, f64) {
            let r = s.sqrt();
            // integral_a^b t^k e^{-t^2} dt for 0 <= a <= b, scaled by e^{a^2}.
            let one_sided = |a: f64, b: f64| {
                let shrink = (a * a - b * b).exp();
                let m0 = 0.5 * SQRT_PI * (erfcx(a) - erfcx(b) * shrink);
                let m1 = 0.5 * (1.0 - shrink);
                let m2 = 0.5 * (a + 0.5 * SQRT_PI * erfcx(a)) - 0.5 * (b + 0.5 * SQRT_PI * erfcx(b)) * shrink;
                (m0, m1, m2)
            };
            let (m0, m1, m2) = if lo >= 0.0 {
                one_sided(r * lo, r * hi)
            } else if hi <= 0.0 {
                let (a, b, c) = one_sided(-r * hi, -r * lo);
                (a, -b, c)
            } else {
                let (a0, a1, a2) = one_sided(0.0, -r * lo);
                let (b0, b1, b2) = one_sided(0.0, r * hi);
                (a0 + b0, b1 - a1, a2 + b2)
            };
            (m0 / r, m1 / s, m2 / (s * r))
        }
        let c = g.center;
        let (ax0, ax1, ax2) = axis(g.sigma, x0 - c.x, x1 - c.x);
        let (ay0, ay1, ay2) = axis(g.sigma, y0 - c.y, y1 - c.y);
        [ax0 * ay0, ax1 * ay0, ax0 * ay1, ax2 * ay0 + ax0 * ay2]
    }

    fn check(g: Gaussian, cell: ConvexPolygon, rel: f64) {
        let m = g.cell_moments(&cell);
        let v = cell.vertices();
        let is_rectangle = v.len() == 4 && v[0].y == v[1].y && v[1].x == v[2].x && v[2].y == v[3].y && v[3].x == v[0].x;
        // The separable formulas cancel for a nearly flat density; the subdivision reference is exact there.
        let r = if is_rectangle && g.sigma * cell.diameter_bound().powi(2) > 1e-2 {
            rectangle_reference(&g, v[0].x, v[0].y, v[2].x, v[2].y)
        } else {
            reference(&g, &cell)
        };
        let d0_sq = (cell.closest_point(g.center) - g.center).norm_squared();
        // Bring our moments to the reference's scale exp(-sigma d0^2) about the centre.
        let shift = (m.log_scale + g.sigma * d0_sq).exp();
        let mass = m.scaled_mass * shift;
        let first = (m.scaled_first + (m.origin - g.center) * m.scaled_mass) * shift;
        assert!((mass / r[0] - 1.0).abs() < rel, "mass {mass} vs {} for {g:?} {cell:?}", r[0]);
        let cent = first / mass;
        let cent_ref = Vector::new(r[1], r[2]) / r[0];
        let size = cell.diameter_bound();
        assert!((cent - cent_ref).norm() < rel * size, "centroid {cent:?} vs {cent_ref:?} for {g:?}");
        let d = m.origin - g.center;
        let second = (m.scaled_second + 2.0 * d.dot(&m.scaled_first) + d.norm_squared() * m.scaled_mass) * shift;
        assert!((second / r[3] - 1.0).abs() < rel, "second {second} vs {} for {g:?} {cell:?}", r[3]);
    }

    fn square(x0: f64, y0: f64, w: f64) -> ConvexPolygon {
        ConvexPolygon::rectangle(x0, y0, x0 + w, y0 + w).unwrap()
    }

    #[test]
    fn peak_inside_matches_reference_across_drop_off_rates() {
        for sigma in [0.0, 1e-6, 0.1, 1.0, 10.0, 100.0, 1000.0] {
            check(Gaussian::new(Point::new(0.3, 0.4), sigma), square(0.0, 0.0, 1.0), 1e-9);
        }
    }

    #[test]
    fn peak_on_a_corner_matches_reference() {
        // The paper's case: light at (0, 0), cell [0, 0.5]^2.
        for sigma in [1.0, 100.0, 1000.0] {
            check(Gaussian::new(Point::new(0.0, 0.0), sigma), square(0.0, 0.0, 0.5), 1e-9);
        }
    }

    #[test]
    fn peak_outside_matches_reference() {
        for sigma in [0.5, 10.0, 100.0, 1000.0] {
            check(Gaussian::new(Point::new(-0.05, 0.2), sigma), square(0.0, 0.0, 0.5), 1e-9);
            check(Gaussian::new(Point::new(0.0, 0.0), sigma), square(0.5, 0.5, 0.5), 1e-9);
        }
    }

    #[test]
    fn large_regions_match_reference() {
        // A 100 m square with the peak inside and outside.
        for sigma in [1e-4, 0.01, 1.0] {
            check(Gaussian::new(Point::new(30.0, 70.0), sigma), square(0.0, 0.0, 100.0), 1e-9);
            check(Gaussian::new(Point::new(-20.0, 50.0), sigma), square(0.0, 0.0, 100.0), 1e-9);
        }
    }

    #[test]
    fn far_cell_centroid_survives_underflow() {
        // exp(-1000 * 0.5^2 * 2) ~ 1e-217 at the near corner, the mass still underflows
        // for sigma = 1e4: the centroid must stay finite, inside the cell, and hug the
        // corner nearest the peak.
        let g = Gaussian::new(Point::new(0.0, 0.0), 1e4);
        let cell = square(0.5, 0.5, 0.5);
        let m = g.cell_moments(&cell);
        assert_eq!(m.mass(), 0.0, "the absolute mass underflows");
        assert!(m.log_mass().is_finite());
        let c = m.centroid().unwrap();
        assert!(cell.contains(c));
        // Exponential decay rate 2 sigma d per unit length along each axis: centroid at
        // about 1/(2 * 1e4 * 0.5) = 1e-4 from the corner in each coordinate.
        assert!((c.x - 0.5 - 1e-4).abs() < 1e-6 && (c.y - 0.5 - 1e-4).abs() < 1e-6, "{c:?}");
    }

    #[test]
    fn triangle_and_thin_cells_match_reference() {
        let tri = ConvexPolygon::new(vec![Point::new(0.1, 0.1), Point::new(0.9, 0.2), Point::new(0.4, 0.8)]).unwrap();
        let thin = ConvexPolygon::rectangle(0.2, 0.0, 0.201, 1.0).unwrap();
        for sigma in [3.0, 100.0, 1000.0] {
            check(Gaussian::new(Point::new(0.45, 0.35), sigma), tri.clone(), 1e-9);
            check(Gaussian::new(Point::new(0.0, 0.0), sigma), tri.clone(), 1e-9);
            check(Gaussian::new(Point::new(0.0, 0.5), sigma), thin.clone(), 1e-8);
        }
    }

    /// The 8 x 8 rule on every triangle of the fan cut in 16: for exponents that span at
    /// most 2 over the cell, exact to rounding. `[mass, first x, first y]` about the
    /// centre, divided by `exp(-sigma d0^2)`.
    fn two_level_reference(g: &Gaussian, cell: &ConvexPolygon) -> [f64; 3] {
        let c = g.center;
        let d0_sq = (cell.closest_point(c) - c).norm_squared();
        let mut f = |q: Point| {
            let d = q - c;
            let w = (-g.sigma * (d.norm_squared() - d0_sq)).exp();
            [w, w * d.x, w * d.y, 0.0]
        };
        let mut triangles: Vec<[Point; 3]> =
            cell.vertices().windows(2).skip(1).map(|w| [cell.vertices()[0], w[0], w[1]]).collect();
        for _ in 0..2 {
            triangles = triangles
                .iter()
                .flat_map(|&[a, b, c]| {
                    let (ab, bc, ca) = (nalgebra::center(&a, &b), nalgebra::center(&b, &c), nalgebra::center(&c, &a));
                    [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
                })
                .collect();
        }
        let mut total = [0.0; 3];
        for [a, b, c] in triangles {
            let part = integrate_triangle(&mut f, a, b, c);
            for k in 0..3 {
                total[k] += part[k];
            }
        }
        total
    }

    /// Small cells far from the peak (a dense swarm's) take the smallest triangle rule
    /// their exponent's span allows (`TriangleRule::for_exponent_span`): at and just
    /// below each rule's bound they still match the subdivision reference to 2e-12.
    #[test]
    fn small_cells_match_reference_at_each_rules_span_bound() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let centre = Point::new(0.45, 0.55);
        for bound in [0.01, 0.05, 0.3, 2.0] {
            let mut checked = 0;
            for _ in 0..60 {
                // A random convex cell of 4 to 7 vertices about a site 0.05 to 1 m away.
                let (distance, angle): (f64, f64) = (rng.random_range(0.05..1.0), rng.random_range(0.0..6.3));
                let site = centre + distance * Vector::new(angle.cos(), angle.sin());
                let size = distance * rng.random_range(0.01..0.3);
                let n = rng.random_range(4..8);
                let mut angles: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..std::f64::consts::TAU)).collect();
                angles.sort_by(f64::total_cmp);
                let vertices =
                    angles.iter().map(|a| site + size * rng.random_range(0.9..1.0) * Vector::new(a.cos(), a.sin()));
                let Ok(cell) = ConvexPolygon::new(vertices.collect()) else { continue };
                let d0_sq = (cell.closest_point(centre) - centre).norm_squared();
                let rmax = cell.max_vertex_distance(centre);
                let sigma = bound * rng.random_range(0.9..1.0) / (rmax * rmax - d0_sq);
                let g = Gaussian::new(centre, sigma);
                let m = g.cell_moments(&cell);
                let r = two_level_reference(&g, &cell);
                // Our moments at the reference's scale exp(-sigma d0^2), about the centre.
                assert_eq!(m.log_scale, -sigma * d0_sq);
                let first = m.scaled_first + (m.origin - centre) * m.scaled_mass;
                let size = cell.diameter_bound();
                assert!((m.scaled_mass / r[0] - 1.0).abs() < 2e-12, "mass {} vs {} at {bound}", m.scaled_mass, r[0]);
                let (centroid, reference) = (first / m.scaled_mass, Vector::new(r[1], r[2]) / r[0]);
                assert!((centroid - reference).norm() < 2e-12 * size, "{centroid:?} vs {reference:?} at {bound}");
                checked += 1;
            }
            assert!(checked >= 20, "only {checked} convex cells at {bound}");
        }
    }
}

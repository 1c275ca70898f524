//! Numerical quadrature: adaptive Gauss-Kronrod (7/15) on an interval for a vector
//! integrand, and a collapsed Gauss-Legendre product rule on a triangle.

// Component loops index several arrays at once; indices read better than zips here.
#![allow(clippy::needless_range_loop)]

use crate::geometry::Point;

/// Number of integrand components the triangle rule carries.
pub(crate) const COMPONENTS: usize = 4;
pub(crate) type Values = [f64; COMPONENTS];

// Gauss-Kronrod 15-point nodes on [-1, 1] (positive half, descending) and weights;
// the 7-point Gauss rule uses the odd-indexed nodes. Values from QUADPACK (qk15).
const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_8,
];
const WG: [f64; 4] =
    [0.129_484_966_168_869_7, 0.279_705_391_489_276_7, 0.381_830_050_505_118_9, 0.417_959_183_673_469_4];

/// Gauss-Kronrod 15 estimate on `[a, b]` and the difference to the embedded Gauss 7 rule.
fn gk15<const N: usize, F: FnMut(f64) -> [f64; N]>(f: &mut F, a: f64, b: f64) -> ([f64; N], [f64; N]) {
    let mid = 0.5 * (a + b);
    let half = 0.5 * (b - a);
    let centre = f(mid);
    let mut kronrod = centre.map(|v| v * WGK[7]);
    let mut gauss = centre.map(|v| v * WG[3]);
    for (j, (&x, &wk)) in XGK.iter().zip(WGK.iter()).take(7).enumerate() {
        let lo = f(mid - half * x);
        let hi = f(mid + half * x);
        for k in 0..N {
            kronrod[k] += wk * (lo[k] + hi[k]);
            if j % 2 == 1 {
                gauss[k] += WG[j / 2] * (lo[k] + hi[k]);
            }
        }
    }
    let estimate = kronrod.map(|v| v * half);
    let mut error = [0.0; N];
    for k in 0..N {
        error[k] = (kronrod[k] - gauss[k]) * half;
    }
    (estimate, error)
}

/// Most pieces the adaptive rule splits an interval into.
const MAX_PIECES: usize = 256;

/// Globally adaptive Gauss-Kronrod integral of a vector function on `[a, b]`.
///
/// Keeps bisecting the piece with the largest error estimate until, for every
/// component, the summed error estimate is below `rel_tol * scale[k]` (the magnitude the
/// caller measures errors against), or [`MAX_PIECES`] pieces exist.
pub(crate) fn integrate_adaptive<const N: usize, F: FnMut(f64) -> [f64; N]>(
    mut f: F,
    a: f64,
    b: f64,
    rel_tol: f64,
    scale: [f64; N],
) -> [f64; N] {
    // Each piece: (lo, hi, estimate, error estimate).
    let (est, err) = gk15(&mut f, a, b);
    let mut pieces: Vec<(f64, f64, [f64; N], [f64; N])> = vec![(a, b, est, err)];
    // An error measure comparable across components: error over its allowed share.
    let badness = |err: &[f64; N]| (0..N).map(|k| err[k].abs() / (rel_tol * scale[k])).fold(0.0, f64::max);
    loop {
        let mut total_err = [0.0; N];
        for p in &pieces {
            for k in 0..N {
                total_err[k] += p.3[k].abs();
            }
        }
        let converged = (0..N).all(|k| total_err[k] <= rel_tol * scale[k] || !total_err[k].is_finite());
        if converged || pieces.len() >= MAX_PIECES {
            break;
        }
        let worst =
            (0..pieces.len()).max_by(|&i, &j| badness(&pieces[i].3).total_cmp(&badness(&pieces[j].3))).unwrap_or(0);
        let (lo, hi, _, _) = pieces.swap_remove(worst);
        let mid = 0.5 * (lo + hi);
        let (e1, r1) = gk15(&mut f, lo, mid);
        let (e2, r2) = gk15(&mut f, mid, hi);
        pieces.push((lo, mid, e1, r1));
        pieces.push((mid, hi, e2, r2));
    }
    let mut sum = [0.0; N];
    for p in &pieces {
        for k in 0..N {
            sum[k] += p.2[k];
        }
    }
    sum
}

/// A quadrature rule on a triangle.
#[derive(Debug)]
pub(crate) enum TriangleRule {
    /// A Gauss-Legendre rule on `[0, 1]`, used in both directions of the triangle's
    /// collapsed square: with `n` points it integrates polynomials of degree `2n - 2` over
    /// a triangle exactly.
    Collapsed { nodes: &'static [f64], weights: &'static [f64] },
    /// Points `[x, y, weight]` on the triangle `(0, 0), (1, 0), (0, 1)`, in the affine
    /// coordinates along its two edges from the first vertex; the weights sum to 1.
    Points(&'static [[f64; 3]]),
}

/// The symmetric 12-point rule of degree 6 (Dunavant, 1985): two orbits of three points
/// and one of six, every weight positive, every point inside. Solved afresh from the
/// moment equations of the 28 monomials of degree <= 6 by Gauss-Newton in 50 digits
/// from Dunavant's 15-digit values (largest residual 1e-51), then rounded.
const SYMMETRIC12: [[f64; 3]; 12] = [
    [0.249_286_745_170_910_43, 0.501_426_509_658_179_1, 0.116_786_275_726_379_37],
    [0.501_426_509_658_179_1, 0.249_286_745_170_910_43, 0.116_786_275_726_379_37],
    [0.249_286_745_170_910_43, 0.249_286_745_170_910_43, 0.116_786_275_726_379_37],
    [0.063_089_014_491_502_23, 0.873_821_971_016_995_5, 0.050_844_906_370_206_82],
    [0.873_821_971_016_995_5, 0.063_089_014_491_502_23, 0.050_844_906_370_206_82],
    [0.063_089_014_491_502_23, 0.063_089_014_491_502_23, 0.050_844_906_370_206_82],
    [0.310_352_451_033_784_4, 0.636_502_499_121_398_7, 0.082_851_075_618_373_57],
    [0.636_502_499_121_398_7, 0.310_352_451_033_784_4, 0.082_851_075_618_373_57],
    [0.053_145_049_844_816_945, 0.636_502_499_121_398_7, 0.082_851_075_618_373_57],
    [0.636_502_499_121_398_7, 0.053_145_049_844_816_945, 0.082_851_075_618_373_57],
    [0.053_145_049_844_816_945, 0.310_352_451_033_784_4, 0.082_851_075_618_373_57],
    [0.310_352_451_033_784_4, 0.053_145_049_844_816_945, 0.082_851_075_618_373_57],
];

#[cfg(test)]
const GL4_X: [f64; 4] =
    [0.069_431_844_202_973_71, 0.330_009_478_207_571_87, 0.669_990_521_792_428_1, 0.930_568_155_797_026_3];
#[cfg(test)]
const GL4_W: [f64; 4] =
    [0.173_927_422_568_726_92, 0.326_072_577_431_273_05, 0.326_072_577_431_273_05, 0.173_927_422_568_726_92];
const GL5_X: [f64; 5] =
    [0.046_910_077_030_668_004, 0.230_765_344_947_158_45, 0.5, 0.769_234_655_052_841_5, 0.953_089_922_969_332];
const GL5_W: [f64; 5] = [
    0.118_463_442_528_094_54,
    0.239_314_335_249_683_24,
    0.284_444_444_444_444_44,
    0.239_314_335_249_683_24,
    0.118_463_442_528_094_54,
];
const GL6_X: [f64; 6] = [
    0.033_765_242_898_423_99,
    0.169_395_306_766_867_73,
    0.380_690_406_958_401_56,
    0.619_309_593_041_598_5,
    0.830_604_693_233_132_2,
    0.966_234_757_101_576,
];
const GL6_W: [f64; 6] = [
    0.085_662_246_189_585_18,
    0.180_380_786_524_069_3,
    0.233_956_967_286_345_52,
    0.233_956_967_286_345_52,
    0.180_380_786_524_069_3,
    0.085_662_246_189_585_18,
];
const GL8_X: [f64; 8] = [
    0.019_855_071_751_231_88,
    0.101_666_761_293_186_6,
    0.237_233_795_041_835_5,
    0.408_282_678_752_175_1,
    0.591_717_321_247_825,
    0.762_766_204_958_164_5,
    0.898_333_238_706_813_4,
    0.980_144_928_248_768_1,
];
const GL8_W: [f64; 8] = [
    0.050_614_268_145_188_13,
    0.111_190_517_226_687_2,
    0.156_853_322_938_943_6,
    0.181_341_891_689_180_9,
    0.181_341_891_689_180_9,
    0.156_853_322_938_943_6,
    0.111_190_517_226_687_2,
    0.050_614_268_145_188_13,
];

impl TriangleRule {
    /// 12 points: exact to degree 6.
    pub(crate) const S12: Self = Self::Points(&SYMMETRIC12);
    /// 4 x 4 points: exact to degree 6.
    #[cfg(test)]
    pub(crate) const GL4: Self = Self::Collapsed { nodes: &GL4_X, weights: &GL4_W };
    /// 5 x 5 points: exact to degree 8.
    pub(crate) const GL5: Self = Self::Collapsed { nodes: &GL5_X, weights: &GL5_W };
    /// 6 x 6 points: exact to degree 10.
    pub(crate) const GL6: Self = Self::Collapsed { nodes: &GL6_X, weights: &GL6_W };
    /// 8 x 8 points: exact to degree 14.
    pub(crate) const GL8: Self = Self::Collapsed { nodes: &GL8_X, weights: &GL8_W };

    /// The smallest rule that integrates `exp(x(q))` times a polynomial of degree 2 over
    /// a triangle to about 1e-12 relative, where the exponent `x` is a quadratic in `q`
    /// whose values over the triangle span `span` (at most 2). The bounds were found by
    /// comparing each rule with the 8 x 8 rule on subdivided triangles over random cells
    /// (the 4 x 4 rule's worst error at a span of 0.01 was 6e-13, the 5 x 5's at 0.05
    /// 2e-14, the 6 x 6's at 0.3 6e-14); the 12-point rule, of the 4 x 4's degree with
    /// three quarters of its points, takes the 4 x 4's bound; the test
    /// `small_cells_match_reference_at_each_rules_span_bound` holds every rule to 2e-12
    /// just below its bound.
    pub(crate) fn for_exponent_span(span: f64) -> &'static Self {
        if span <= 0.01 {
            &Self::S12
        } else if span <= 0.05 {
            &Self::GL5
        } else if span <= 0.3 {
            &Self::GL6
        } else {
            &Self::GL8
        }
    }
}

/// Integral of `f` over the triangle `(a, b, c)` (any orientation; the result carries the
/// sign of its orientation) with the 8 x 8 collapsed Gauss-Legendre rule: exact for
/// polynomials of degree 14, for smooth integrands very accurate (the tests' reference).
#[cfg(test)]
pub(crate) fn integrate_triangle<F: FnMut(Point) -> Values + ?Sized>(
    f: &mut F,
    a: Point,
    b: Point,
    c: Point,
) -> Values {
    integrate_triangle_with(&TriangleRule::GL8, f, a, b, c)
}

/// Integral of `f` over the triangle `(a, b, c)` with `rule` (any orientation; the result
/// carries the sign of its orientation).
pub(crate) fn integrate_triangle_with<F: FnMut(Point) -> Values + ?Sized>(
    rule: &TriangleRule,
    f: &mut F,
    a: Point,
    b: Point,
    c: Point,
) -> Values {
    let twice_area = crate::geometry::cross(b - a, c - a);
    let mut sum = [0.0; COMPONENTS];
    match rule {
        TriangleRule::Collapsed { nodes, weights } => {
            for (&u, &wu) in nodes.iter().zip(*weights) {
                for (&v, &wv) in nodes.iter().zip(*weights) {
                    // (u, v) in the unit square -> a + u (b - a) + u v (c - b); Jacobian 2|T| u.
                    let q = a + (b - a) * u + (c - b) * (u * v);
                    let w = wu * wv * u * twice_area;
                    let val = f(q);
                    for k in 0..COMPONENTS {
                        sum[k] += w * val[k];
                    }
                }
            }
        }
        TriangleRule::Points(points) => {
            let (e, g) = (b - a, c - a);
            for &[x, y, weight] in *points {
                let val = f(a + e * x + g * y);
                let w = 0.5 * weight * twice_area;
                for k in 0..COMPONENTS {
                    sum[k] += w * val[k];
                }
            }
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adaptive_rule_integrates_a_sharp_peak() {
        // integral_{-1}^{1} exp(-1e4 x^2) dx = sqrt(pi)/100 * erf(100) = sqrt(pi)/100.
        let exact = 1.772_453_850_905_516 / 100.0;
        let got = integrate_adaptive(|x| [(-1e4 * x * x).exp()], -1.0, 1.0, 1e-12, [exact]);
        assert!((got[0] / exact - 1.0).abs() < 1e-12, "{}", got[0]);
    }

    /// The 12-point rule integrates every monomial of degree <= 6 over a triangle to
    /// rounding, and the 4 x 4 rule it stands in for agrees with it there.
    #[test]
    fn the_symmetric_rule_is_exact_to_degree_six() {
        let factorial = |n: u32| (1..=n).map(f64::from).product::<f64>();
        let (a, b, c) = (Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(0.0, 1.0));
        for i in 0..=6_u32 {
            for j in 0..=6 - i {
                let exact = factorial(i) * factorial(j) / factorial(i + j + 2);
                let mut f = |q: Point| [q.x.powi(i as i32) * q.y.powi(j as i32), 0.0, 0.0, 0.0];
                let s12 = integrate_triangle_with(&TriangleRule::S12, &mut f, a, b, c)[0];
                let gl4 = integrate_triangle_with(&TriangleRule::GL4, &mut f, a, b, c)[0];
                assert!((s12 / exact - 1.0).abs() < 1e-14, "x^{i} y^{j}: {s12} vs {exact}");
                assert!((gl4 / exact - 1.0).abs() < 1e-14, "x^{i} y^{j}: {gl4} vs {exact}");
            }
        }
        let weights: f64 = SYMMETRIC12.iter().map(|p| p[2]).sum();
        assert!((weights - 1.0).abs() < 1e-15);
        // Degree 7 is beyond it.
        let mut f = |q: Point| [q.x.powi(7), 0.0, 0.0, 0.0];
        let s12 = integrate_triangle_with(&TriangleRule::S12, &mut f, a, b, c)[0];
        assert!((s12 / (factorial(7) / factorial(9)) - 1.0).abs() > 1e-6);
    }

    #[test]
    fn triangle_rule_is_exact_for_a_quadratic() {
        // integral over (0,0),(1,0),(0,1) of x^2 = 1/12, of 1 = 1/2.
        let mut f = |q: Point| [q.x * q.x, 1.0, 0.0, 0.0];
        let got = integrate_triangle(&mut f, Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(0.0, 1.0));
        assert!((got[0] - 1.0 / 12.0).abs() < 1e-15);
        assert!((got[1] - 0.5).abs() < 1e-15);
    }
}

//! Special functions for the radial Gaussian integrals, accurate where the textbook
//! closed forms cancel.

/// `sqrt(pi)`.
pub(crate) const SQRT_PI: f64 = 1.772_453_850_905_516;

/// The scaled complementary error function `erfcx(x) = exp(x^2) erfc(x)` for `x >= 0`.
///
/// Direct product below 26 (where `erfc` is still a normal number), the asymptotic
/// series above it.
pub(crate) fn erfcx(x: f64) -> f64 {
    if x < 26.0 {
        (x * x).exp() * libm::erfc(x)
    } else {
        // sum_n (-1)^n (2n - 1)!! r^n with r = 1 / (2 x^2); at x >= 26 the ninth term
        // is below 1e-20 relative.
        let r = 1.0 / (2.0 * x * x);
        let (mut term, mut series) = (1.0, 1.0);
        for n in 1..9 {
            term *= -r * f64::from(2 * n - 1);
            series += term;
        }
        series / (x * SQRT_PI)
    }
}

/// Largest `|x|` [`exp_near_zero`] takes.
pub(crate) const EXP_NEAR_ZERO_REACH: f64 = 0.02;

/// `exp(x)` for `|x| <= EXP_NEAR_ZERO_REACH`, by its Taylor polynomial of degree 7 in
/// Estrin's scheme (pairs of terms, then pairs of pairs: a short chain of dependent
/// operations), the 1 added last: the first term left out is below `0.02^8 / 8! =
/// 6.3e-19`, far under half an ulp of a value near 1, so it agrees with `exp` to within
/// an ulp (test `exp_near_zero_agrees_with_exp_to_rounding_over_its_reach`), at a
/// fraction of the cost. A small cell's quadrature evaluates the density at every point this way.
pub(crate) fn exp_near_zero(x: f64) -> f64 {
    debug_assert!(x.abs() <= EXP_NEAR_ZERO_REACH, "{x}");
    let (x2, x4) = (x * x, x * x * (x * x));
    let low = x + x2 * (0.5 + x * (1.0 / 6.0));
    let high = (1.0 / 24.0 + x * (1.0 / 120.0)) + x2 * (1.0 / 720.0 + x * (1.0 / 5040.0));
    // The 1 last: the small terms are summed before they meet it, and round once.
    1.0 + (low + x4 * high)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_near_zero_agrees_with_exp_to_rounding_over_its_reach() {
        // In units in the last place of exp's value; libm's exp is itself within an ulp.
        let mut worst_ulps = 0.0_f64;
        for i in -200_000..=200_000 {
            let x = EXP_NEAR_ZERO_REACH * f64::from(i) / 200_000.0;
            let (got, want) = (exp_near_zero(x), x.exp());
            worst_ulps = worst_ulps.max((got - want).abs() / (want.next_up() - want));
        }
        assert!(worst_ulps <= 1.0, "{worst_ulps} ulps");
        assert_eq!(exp_near_zero(0.0), 1.0);
    }

    #[test]
    fn erfcx_matches_high_precision_values_on_both_sides_of_the_switch() {
        // mpmath, 30 digits: exp(x^2) erfc(x) at 25.999999999 and at 26.
        let below = erfcx(25.999_999_999);
        let above = erfcx(26.0);
        assert!((below / 0.021_683_584_851_395_66 - 1.0).abs() < 1e-13, "{below}");
        assert!((above / 0.021_683_584_850_562_91 - 1.0).abs() < 1e-13, "{above}");
        // And at 3: exp(9) erfc(3) = 0.17900115118138995 (mpmath).
        assert!((erfcx(3.0) / 0.179_001_151_181_389_95 - 1.0).abs() < 1e-13);
    }

    #[test]
    fn erfcx_at_zero_is_one() {
        assert_eq!(erfcx(0.0), 1.0);
    }
}

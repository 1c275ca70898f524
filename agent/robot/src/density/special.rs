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

#[cfg(test)]
mod tests {
    use super::*;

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

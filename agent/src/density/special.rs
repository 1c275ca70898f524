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

/// `integral_0^x t^2 exp(-t^2) dt`, without the cancellation of the closed form near 0.
pub(crate) fn head_moment_2(x: f64) -> f64 {
    if x < 0.6 {
        // sum_n (-1)^n x^(2n+3) / (n! (2n+3)); terms fall by x^2/n, 14 terms reach 1e-17.
        let x2 = x * x;
        let mut term = x2 * x; // x^(2n+3) / n! with n = 0
        let mut sum = 0.0;
        for n in 0..16 {
            sum += term / (2 * n + 3) as f64;
            term *= -x2 / (n + 1) as f64;
        }
        sum
    } else {
        0.25 * SQRT_PI * libm::erf(x) - 0.5 * x * (-x * x).exp()
    }
}

/// `integral_0^x t^3 exp(-t^2) dt = (1 - exp(-x^2)(1 + x^2)) / 2`, stable near 0.
pub(crate) fn head_moment_3(x: f64) -> f64 {
    let x2 = x * x;
    if x2 < 0.5 {
        // (1/2) sum_n (-1)^n x^(2n+4) / (n! (n+2)).
        let mut term = x2 * x2;
        let mut sum = 0.0;
        for n in 0..20 {
            sum += term / (n + 2) as f64;
            term *= -x2 / (n + 1) as f64;
        }
        0.5 * sum
    } else {
        0.5 * (-(-x2).exp_m1() - x2 * (-x2).exp())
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

    #[test]
    fn head_moments_are_continuous_at_their_switches() {
        for (f, x) in [(head_moment_2 as fn(f64) -> f64, 0.6), (head_moment_3, 0.5_f64.sqrt())] {
            let (a, b) = (f(x - 1e-12), f(x + 1e-12));
            assert!(((a - b) / b).abs() < 1e-11, "{a} vs {b}");
        }
    }

    #[test]
    fn head_moments_reach_their_limits() {
        // integral_0^inf t^2 e^{-t^2} = sqrt(pi)/4 and integral_0^inf t^3 e^{-t^2} = 1/2.
        assert!((head_moment_2(40.0) - 0.25 * SQRT_PI).abs() < 1e-15);
        assert!((head_moment_3(40.0) - 0.5).abs() < 1e-15);
        // Small x: t^2 -> x^3/3, t^3 -> x^4/4.
        assert!((head_moment_2(1e-3) / (1e-9 / 3.0) - 1.0).abs() < 1e-6);
        assert!((head_moment_3(1e-3) / (1e-12 / 4.0) - 1.0).abs() < 1e-6);
    }
}

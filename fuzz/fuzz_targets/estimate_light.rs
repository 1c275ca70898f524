//! Any readings (raw f64 bit patterns: NaN, infinities, huge, negative, zero, duplicates,
//! all at one point, collinear) in any rectangle, through either estimator: a typed error
//! or an estimate that is finite and inside the region, never a panic.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use robot::estimation::{Estimator, Reading, estimate_light};
use robot::geometry::{ConvexPolygon, Point};

#[derive(Debug, Arbitrary)]
struct Input {
    /// Region corner and size; a bad rectangle is refused before the estimator runs.
    region: [f64; 4],
    global: bool,
    /// Sensor positions and intensities as given.
    readings: Vec<(f64, f64, f64)>,
    /// Readings placed on a 5 x 5 lattice of the region instead, to reach duplicates and
    /// collinear layouts with plausible values: (column, row, intensity).
    lattice: Vec<(u8, u8, f64)>,
}

fuzz_target!(|input: Input| {
    let [x0, y0, w, h] = input.region;
    let Ok(region) = ConvexPolygon::rectangle(x0, y0, x0 + w, y0 + h) else {
        return;
    };
    let (lo, hi) = region.bounding_box();
    let mut readings: Vec<Reading> =
        input.readings.iter().map(|&(x, y, i)| Reading { position: Point::new(x, y), intensity: i }).collect();
    readings.extend(input.lattice.iter().map(|&(c, r, i)| Reading {
        position: Point::new(
            lo.x + (hi.x - lo.x) * f64::from(c % 5) / 4.0,
            lo.y + (hi.y - lo.y) * f64::from(r % 5) / 4.0,
        ),
        intensity: i,
    }));
    readings.truncate(64);
    let estimator = if input.global { Estimator::global() } else { Estimator::zooming_grid() };
    if let Ok(est) = estimate_light(&readings, &region, &estimator) {
        assert!(est.position.x.is_finite() && est.position.y.is_finite(), "{est:?}");
        assert!(est.c.is_finite() && est.sigma.is_finite() && est.residual.is_finite(), "{est:?}");
        let slack = 1e-9 * (hi - lo).norm();
        assert!(
            (lo.x - slack..=hi.x + slack).contains(&est.position.x)
                && (lo.y - slack..=hi.y + slack).contains(&est.position.y),
            "estimate {est:?} outside the region {lo:?}..{hi:?}"
        );
    }
});

//! The paper's zooming grid search (Section IV.C, steps 1-4).

use super::{LightEstimate, LightEstimateError, PreparedReadings};
use crate::geometry::{ConvexPolygon, Point};

/// Grid search over the region with step `initial * side`, then repeatedly
/// `step <- step / 10` over `best +- 5 step`, until the step falls below `min * side`.
pub(super) fn search(
    readings: &PreparedReadings,
    region: &ConvexPolygon,
    initial_step_fraction: f64,
    min_step_fraction: f64,
) -> Result<LightEstimate, LightEstimateError> {
    let (lo, hi) = region.bounding_box();
    let side = (hi.x - lo.x).max(hi.y - lo.y);
    let mut step = (initial_step_fraction.clamp(1e-6, 1.0)) * side;
    let min_step = min_step_fraction.clamp(1e-12, 1.0) * side;
    let (mut area_lo, mut area_hi) = (lo, hi);
    let mut best: Option<(Point, f64)> = None;
    let mut evaluations = 0_u32;
    loop {
        let nx = ((area_hi.x - area_lo.x) / step).floor() as u32;
        let ny = ((area_hi.y - area_lo.y) / step).floor() as u32;
        for i in 0..=ny {
            for j in 0..=nx {
                let q = Point::new(area_lo.x + f64::from(j) * step, area_lo.y + f64::from(i) * step);
                if !region.contains(q) {
                    continue;
                }
                evaluations += 1;
                if let Some(fit) = readings.fit_at(q)
                    && best.is_none_or(|(_, e)| fit.residual < e)
                {
                    best = Some((q, fit.residual));
                }
            }
        }
        let Some((q, _)) = best else { return Err(LightEstimateError::NoFiniteResidual) };
        if step <= min_step {
            break;
        }
        step /= 10.0;
        area_lo = Point::new((q.x - 5.0 * step).max(lo.x), (q.y - 5.0 * step).max(lo.y));
        area_hi = Point::new((q.x + 5.0 * step).min(hi.x), (q.y + 5.0 * step).min(hi.y));
    }
    let (q, _) = best.ok_or(LightEstimateError::NoFiniteResidual)?;
    readings.estimate_at(q, evaluations)
}

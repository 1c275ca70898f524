//! Multi-start search for the global minimum of `E` over the region.

use super::{LightEstimate, LightEstimateError, PreparedReadings};
use crate::geometry::{ConvexPolygon, Point, Vector};

/// Dense grid plus probes around each sensor; the best `starts` local minima of the grid
/// are refined by a compass (pattern) search; the smallest residual wins.
pub(super) fn search(
    readings: &PreparedReadings,
    region: &ConvexPolygon,
    grid_per_side: u32,
    starts: u32,
    min_step_fraction: f64,
) -> Result<LightEstimate, LightEstimateError> {
    let (lo, hi) = region.bounding_box();
    let side = (hi.x - lo.x).max(hi.y - lo.y);
    let n = grid_per_side.max(3) as usize;
    let (dx, dy) = ((hi.x - lo.x) / (n - 1) as f64, (hi.y - lo.y) / (n - 1) as f64);
    let mut evaluations = 0_u32;
    let eval = |q: Point, evaluations: &mut u32| -> f64 {
        if !region.contains(q) {
            return f64::INFINITY;
        }
        *evaluations += 1;
        readings.fit_at(q).map_or(f64::INFINITY, |f| f.residual)
    };
    // Coarse grid, row-major.
    let mut grid = vec![f64::INFINITY; n * n];
    for i in 0..n {
        for j in 0..n {
            grid[i * n + j] = eval(Point::new(lo.x + j as f64 * dx, lo.y + i as f64 * dy), &mut evaluations);
        }
    }
    let mut candidates: Vec<(f64, Point, f64)> = Vec::new(); // (E, point, initial step)
    for i in 0..n {
        for j in 0..n {
            let e = grid[i * n + j];
            if !e.is_finite() {
                continue;
            }
            let is_local_min = (i.saturating_sub(1)..=(i + 1).min(n - 1))
                .flat_map(|a| (j.saturating_sub(1)..=(j + 1).min(n - 1)).map(move |b| (a, b)))
                .all(|(a, b)| grid[a * n + b] >= e);
            if is_local_min {
                candidates.push((e, Point::new(lo.x + j as f64 * dx, lo.y + i as f64 * dy), dx.max(dy)));
            }
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    candidates.truncate(starts.max(1) as usize);
    // A narrow valley of E can pass between grid points without making any of them a
    // local minimum: the lowest grid points start descents too.
    let mut lowest: Vec<(f64, usize)> =
        grid.iter().copied().enumerate().filter(|(_, e)| e.is_finite()).map(|(k, e)| (e, k)).collect();
    lowest.sort_by(|a, b| a.0.total_cmp(&b.0));
    for &(e, k) in lowest.iter().take((starts as usize).div_ceil(4)) {
        let q = Point::new(lo.x + (k % n) as f64 * dx, lo.y + (k / n) as f64 * dy);
        if candidates.iter().all(|c| c.1 != q) {
            candidates.push((e, q, dx.max(dy)));
        }
    }
    // E changes fastest next to a sensor: probe a small ring around each, and refine the
    // best probes too (in their own pool, so they cannot crowd out the grid's minima).
    let mut probes: Vec<(f64, Point, f64)> = Vec::new();
    let probe = 0.25 * dx.min(dy);
    for &s in readings.positions() {
        for radius in [probe, 2.0 * probe] {
            for k in 0..8 {
                let angle = k as f64 * std::f64::consts::FRAC_PI_4;
                let q = s + Vector::new(angle.cos(), angle.sin()) * radius;
                let e = eval(q, &mut evaluations);
                if e.is_finite() {
                    probes.push((e, q, radius));
                }
            }
        }
    }
    probes.sort_by(|a, b| a.0.total_cmp(&b.0));
    probes.truncate((starts as usize).div_ceil(2));
    candidates.extend(probes);
    let min_step = min_step_fraction.clamp(1e-12, 1.0) * side;
    // Every candidate descends into its basin with Levenberg-Marquardt (a Gauss-Newton
    // method follows the narrow curved valleys of E that defeat pattern searches), then a
    // compass search frees descents that stalled, on the region's boundary or where the
    // model's steps stopped lowering E; the deepest basin wins. A descent that converged
    // inside the region is a minimum already, and its compass search (some 160
    // evaluations of E, halving the step down to `min_step`) would find nothing.
    // Many starts fall into one basin: a descent that comes within `merge` of a minimum
    // already found ends there (distinct minima of E a thousandth of the region apart do
    // not occur in this model's basins, which are the size of the sensor spacing).
    let merge = 1e-3 * side;
    let mut minima: Vec<Point> = Vec::new();
    let mut best: Option<(Point, f64)> = None;
    for (e, q, step) in candidates {
        let (q, e, descent) = levenberg_marquardt(readings, region, q, e, min_step, &minima, merge, &mut evaluations);
        let compass_step = (step / 16.0).max(min_step);
        let (q, e) = match descent {
            Descent::Known => continue,
            Descent::Converged if !near_boundary(region, q, compass_step) => (q, e),
            _ => compass_search(q, e, compass_step, min_step, |p| eval(p, &mut evaluations)),
        };
        minima.push(q);
        if best.is_none_or(|(_, b)| e < b) {
            best = Some((q, e));
        }
    }
    let (q, _) = best.ok_or(LightEstimateError::NoFiniteResidual)?;
    readings.estimate_at(q, evaluations)
}

/// How a Levenberg-Marquardt descent ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Descent {
    /// The last accepted step moved or gained next to nothing.
    Converged,
    /// A refused step, a singular model or the iteration cap.
    Stalled,
    /// It came within the merge radius of a minimum already found.
    Known,
}

/// Whether `q` lies within `distance` of the region's boundary.
fn near_boundary(region: &ConvexPolygon, q: Point, distance: f64) -> bool {
    region.edges().any(|(a, b)| {
        let ab = b - a;
        let t = ((q - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        (a + ab * t - q).norm() < distance
    })
}

/// Compass search: try the four axis moves of the current step (and the four diagonal
/// ones), take the best improvement, halve the step when none improves.
fn compass_search(
    mut q: Point,
    mut e: f64,
    mut step: f64,
    min_step: f64,
    mut eval: impl FnMut(Point) -> f64,
) -> (Point, f64) {
    const DIRS: [(f64, f64); 8] =
        [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)];
    let mut budget = 2000;
    while step >= min_step && budget > 0 {
        let mut improved = false;
        for &(ux, uy) in &DIRS {
            budget -= 1;
            let p = q + Vector::new(ux, uy) * step;
            let ep = eval(p);
            if ep < e {
                (q, e, improved) = (p, ep, true);
                break;
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    (q, e)
}

/// Levenberg-Marquardt polish of the variable-projection problem `min |r(q)|^2`, with the
/// exact Jacobian ([`PreparedReadings::residual_and_jacobian`]). Converges fast where the compass search crawls along a
/// narrow valley of `E`. Steps are projected onto the region; those that do not lower
/// `E` are refused. It stops early as [`Descent::Known`] within `merge` of one of
/// `minima`.
#[allow(clippy::too_many_arguments)]
fn levenberg_marquardt(
    readings: &PreparedReadings,
    region: &ConvexPolygon,
    mut q: Point,
    mut e: f64,
    min_step: f64,
    minima: &[Point],
    merge: f64,
    evaluations: &mut u32,
) -> (Point, f64, Descent) {
    let h = (min_step * 1e-2).max(1e-10);
    let (mut r, mut jx, mut jy) = (Vec::new(), Vec::new(), Vec::new());
    let mut mu = 1e-3;
    for _ in 0..25 {
        *evaluations += 1;
        if !readings.residual_and_jacobian(q, &mut r, &mut jx, &mut jy) {
            break;
        }
        // J^T J and J^T r.
        let (mut a, mut b, mut c, mut gx, mut gy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..r.len() {
            a += jx[i] * jx[i];
            b += jx[i] * jy[i];
            c += jy[i] * jy[i];
            gx += jx[i] * r[i];
            gy += jy[i] * r[i];
        }
        let mut improved = false;
        for _ in 0..8 {
            let (da, dc) = (a * (1.0 + mu), c * (1.0 + mu));
            let det = da * dc - b * b;
            if !(det.is_finite() && det > 0.0) {
                mu *= 10.0;
                continue;
            }
            let step = Vector::new(-(dc * gx - b * gy) / det, -(da * gy - b * gx) / det);
            // A step out of the region is projected back onto it (the light may sit on
            // the boundary).
            let candidate = region.closest_point(q + step);
            *evaluations += 1;
            let ec = readings.fit_at(candidate).map_or(f64::INFINITY, |f| f.residual);
            if ec < e {
                // Converged when the move (after projection) or the gain is negligible.
                let tiny = (candidate - q).norm() < 1e-3 * h || e - ec <= 1e-12 * e;
                (q, e, improved) = (candidate, ec, true);
                mu = (mu * 0.3).max(1e-12);
                if tiny {
                    return (q, e, Descent::Converged);
                }
                if minima.iter().any(|m| (m - q).norm() < merge) {
                    return (q, e, Descent::Known);
                }
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (q, e, Descent::Stalled)
}

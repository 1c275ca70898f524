//! Validated readings and the reduced residual `E(q)` of eq. 6.

use super::{LightEstimate, LightEstimateError};
use crate::geometry::{Point, cross};

/// One light reading: where it was taken and the intensity measured there.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Reading {
    /// Sensor position, metres.
    pub position: Point,
    /// Measured intensity, positive, in the sensor's units.
    pub intensity: f64,
}

/// Readings checked once and reduced to `(q_j, lambda_j = log i_j)`.
#[derive(Debug, Clone)]
pub struct PreparedReadings {
    positions: Vec<Point>,
    log_intensity: Vec<f64>,
    centred_log_intensity: Vec<f64>,
    total_square: f64,
}

/// The least-squares fit of eq. 7 at one candidate position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightFit {
    /// `E(q)`: squared residual of the best `(log c, sigma)` at `q`.
    pub residual: f64,
    /// `log c`.
    pub log_c: f64,
    /// `sigma`.
    pub sigma: f64,
}

impl PreparedReadings {
    /// Validates readings (see [`super::estimate_light`] for the rules).
    ///
    /// # Errors
    /// [`LightEstimateError`] naming the first offending reading or the degenerate layout.
    pub fn new(readings: &[Reading]) -> Result<Self, LightEstimateError> {
        if readings.len() < 3 {
            return Err(LightEstimateError::TooFewReadings { got: readings.len() });
        }
        for (index, r) in readings.iter().enumerate() {
            if !(r.position.x.is_finite() && r.position.y.is_finite()) {
                return Err(LightEstimateError::NonFinitePosition { index });
            }
            if !r.intensity.is_finite() {
                return Err(LightEstimateError::NonFiniteIntensity { index, intensity: r.intensity });
            }
            if r.intensity <= 0.0 {
                return Err(LightEstimateError::NonPositiveIntensity { index, intensity: r.intensity });
            }
        }
        let positions: Vec<Point> = readings.iter().map(|r| r.position).collect();
        check_layout(&positions)?;
        let log_intensity: Vec<f64> = readings.iter().map(|r| r.intensity.ln()).collect();
        let mean = log_intensity.iter().sum::<f64>() / log_intensity.len() as f64;
        let centred_log_intensity: Vec<f64> = log_intensity.iter().map(|l| l - mean).collect();
        let total_square = centred_log_intensity.iter().map(|l| l * l).sum();
        Ok(Self { positions, log_intensity, centred_log_intensity, total_square })
    }

    /// Sensor positions.
    pub fn positions(&self) -> &[Point] {
        &self.positions
    }

    /// The fit at candidate light position `q`, or `None` where `q` is a sensor position
    /// (the model is singular there).
    ///
    /// With `u_j = -log|q_j - q|^2 / 2`, `lambda = log c + sigma u` is a line fit; its
    /// squared residual is `S_ll - S_ul^2 / S_uu` (centred sums), which equals
    /// `lambda^T P lambda` of eq. 6. If every `u_j` is equal, `sigma` is not
    /// identifiable; the pseudo-inverse solution `sigma = 0` is returned.
    pub fn fit_at(&self, q: Point) -> Option<LightFit> {
        let n = self.positions.len() as f64;
        let mut u_sum = 0.0;
        let mut u = [0.0_f64; 64];
        let mut heap: Vec<f64>;
        let us: &mut [f64] = if self.positions.len() <= 64 {
            &mut u[..self.positions.len()]
        } else {
            heap = vec![0.0; self.positions.len()];
            &mut heap
        };
        for (slot, p) in us.iter_mut().zip(&self.positions) {
            let d2 = (p - q).norm_squared();
            if d2 <= 0.0 {
                return None;
            }
            *slot = -0.5 * d2.ln();
            u_sum += *slot;
        }
        let u_mean = u_sum / n;
        let (mut suu, mut sul) = (0.0, 0.0);
        for (&uj, &lj) in us.iter().zip(&self.centred_log_intensity) {
            let du = uj - u_mean;
            suu += du * du;
            sul += du * lj;
        }
        let l_mean = self.log_intensity.iter().sum::<f64>() / n;
        let (sigma, residual) = if suu > 1e-300 {
            (sul / suu, (self.total_square - sul * sul / suu).max(0.0))
        } else {
            (0.0, self.total_square)
        };
        Some(LightFit { residual, log_c: l_mean - sigma * u_mean, sigma })
    }

    /// The residual vector `r(q) = lambda - A(q) b(q)` of the fit at `q` (its squared
    /// norm is `E(q)`) and its exact Jacobian columns `dr/dq_x`, `dr/dq_y`, written into
    /// `r`, `jx`, `jy`; `false` where `q` is a sensor position or `sigma` is not
    /// identifiable (every `u_j` equal).
    ///
    /// In centred terms `r_j = l_j - sigma du_j` with `du_j = u_j - mean(u)` and
    /// `sigma = (du . l) / (du . du)`. With `g_j = du_j/dq = (q_j - q) / |q_j - q|^2`
    /// centred to `dg`, `dsigma = (dg . l - 2 sigma du . dg) / (du . du)` and
    /// `dr_j = -dsigma du_j - sigma dg_j`: one logarithm per reading, where forward
    /// differences would take three.
    pub fn residual_and_jacobian(&self, q: Point, r: &mut Vec<f64>, jx: &mut Vec<f64>, jy: &mut Vec<f64>) -> bool {
        let n = self.positions.len();
        r.clear();
        jx.clear();
        jy.clear();
        // r holds u, jx and jy hold g until the sums are known.
        for p in &self.positions {
            let d = p - q;
            let d2 = d.norm_squared();
            if d2 <= 0.0 {
                return false;
            }
            r.push(-0.5 * d2.ln());
            jx.push(d.x / d2);
            jy.push(d.y / d2);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / n as f64;
        let (u_mean, gx_mean, gy_mean) = (mean(r), mean(jx), mean(jy));
        let (mut suu, mut sul, mut sgxl, mut sgyl, mut sugx, mut sugy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for j in 0..n {
            let (du, dgx, dgy, l) = (r[j] - u_mean, jx[j] - gx_mean, jy[j] - gy_mean, self.centred_log_intensity[j]);
            suu += du * du;
            sul += du * l;
            sgxl += dgx * l;
            sgyl += dgy * l;
            sugx += du * dgx;
            sugy += du * dgy;
        }
        if suu <= 1e-300 {
            return false;
        }
        let sigma = sul / suu;
        let (dsx, dsy) = ((sgxl - 2.0 * sigma * sugx) / suu, (sgyl - 2.0 * sigma * sugy) / suu);
        for j in 0..n {
            let (du, dgx, dgy) = (r[j] - u_mean, jx[j] - gx_mean, jy[j] - gy_mean);
            r[j] = self.centred_log_intensity[j] - sigma * du;
            jx[j] = -dsx * du - sigma * dgx;
            jy[j] = -dsy * du - sigma * dgy;
        }
        true
    }

    /// A [`LightEstimate`] from the fit at `q`.
    ///
    /// # Errors
    /// [`LightEstimateError::NoFiniteResidual`] where `q` has no fit, and
    /// [`LightEstimateError::Unrepresentable`] when the fit's intensity `exp(log c)` is not a
    /// positive finite number or its drop-off is not finite (readings spanning hundreds of
    /// orders of magnitude).
    pub(crate) fn estimate_at(&self, q: Point, evaluations: u32) -> Result<LightEstimate, LightEstimateError> {
        let f = self.fit_at(q).ok_or(LightEstimateError::NoFiniteResidual)?;
        let c = f.log_c.exp();
        if !(c.is_finite() && c > 0.0 && f.sigma.is_finite() && f.residual.is_finite()) {
            return Err(LightEstimateError::Unrepresentable { log_c: f.log_c, sigma: f.sigma });
        }
        Ok(LightEstimate { position: q, c, sigma: f.sigma, residual: f.residual, evaluations })
    }
}

/// At least three distinct, non-collinear positions.
fn check_layout(positions: &[Point]) -> Result<(), LightEstimateError> {
    let scale = positions.iter().map(|p| p.coords.norm()).fold(1e-300_f64, f64::max);
    let mut distinct: Vec<Point> = Vec::new();
    for p in positions {
        if distinct.iter().all(|d| (d - p).norm() > 1e-12 * scale) {
            distinct.push(*p);
        }
    }
    if distinct.len() < 3 {
        return Err(LightEstimateError::CoincidentSensors { distinct: distinct.len() });
    }
    // Collinear iff every point is on the line through the two farthest-apart ones.
    let (mut a, mut b, mut best) = (distinct[0], distinct[1], 0.0);
    for (i, p) in distinct.iter().enumerate() {
        for q in &distinct[i + 1..] {
            let d = (p - q).norm();
            if d > best {
                (a, b, best) = (*p, *q, d);
            }
        }
    }
    let off_line = distinct.iter().map(|p| cross(b - a, p - a).abs() / best).fold(0.0, f64::max);
    if off_line <= 1e-9 * best {
        return Err(LightEstimateError::CollinearSensors);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(x: f64, y: f64, intensity: f64) -> Reading {
        Reading { position: Point::new(x, y), intensity }
    }

    #[test]
    fn two_readings_are_too_few() {
        let r = [reading(0.0, 0.0, 1.0), reading(1.0, 0.0, 1.0)];
        assert_eq!(PreparedReadings::new(&r).err(), Some(LightEstimateError::TooFewReadings { got: 2 }));
    }

    #[test]
    fn a_reading_of_zero_is_rejected() {
        let r = [reading(0.0, 0.0, 1.0), reading(1.0, 0.0, 0.0), reading(0.0, 1.0, 1.0)];
        assert_eq!(
            PreparedReadings::new(&r).err(),
            Some(LightEstimateError::NonPositiveIntensity { index: 1, intensity: 0.0 })
        );
    }

    #[test]
    fn negative_and_nan_readings_are_rejected() {
        let r = [reading(0.0, 0.0, -2.0), reading(1.0, 0.0, 1.0), reading(0.0, 1.0, 1.0)];
        assert!(matches!(PreparedReadings::new(&r), Err(LightEstimateError::NonPositiveIntensity { index: 0, .. })));
        let r = [reading(0.0, 0.0, 1.0), reading(1.0, 0.0, f64::NAN), reading(0.0, 1.0, 1.0)];
        assert!(matches!(PreparedReadings::new(&r), Err(LightEstimateError::NonFiniteIntensity { index: 1, .. })));
        let r = [reading(0.0, f64::INFINITY, 1.0), reading(1.0, 0.0, 1.0), reading(0.0, 1.0, 1.0)];
        assert_eq!(PreparedReadings::new(&r).err(), Some(LightEstimateError::NonFinitePosition { index: 0 }));
    }

    #[test]
    fn collinear_sensors_are_rejected() {
        let r = [reading(0.0, 0.0, 1.0), reading(0.5, 0.5, 2.0), reading(1.0, 1.0, 3.0), reading(0.25, 0.25, 1.0)];
        assert_eq!(PreparedReadings::new(&r).err(), Some(LightEstimateError::CollinearSensors));
    }

    #[test]
    fn readings_all_at_one_point_are_rejected() {
        let r = [reading(0.2, 0.2, 1.0), reading(0.2, 0.2, 2.0), reading(0.2, 0.2, 3.0)];
        assert_eq!(PreparedReadings::new(&r).err(), Some(LightEstimateError::CoincidentSensors { distinct: 1 }));
    }

    #[test]
    fn residual_vanishes_at_the_true_light() {
        // Noise-free readings i = 5 / r^2 fit exactly at the light: E = 0, sigma = 2, c = 5.
        let light = Point::new(0.4, 0.7);
        let r: Vec<Reading> = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
            .iter()
            .map(|&(x, y)| reading(x, y, 5.0 / (Point::new(x, y) - light).norm_squared()))
            .collect();
        let fit = PreparedReadings::new(&r).unwrap().fit_at(light).unwrap();
        assert!(fit.residual < 1e-24);
        assert!((fit.sigma - 2.0).abs() < 1e-12 && (fit.log_c.exp() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn the_jacobian_matches_finite_differences_and_the_residual_is_e() {
        let r: Vec<Reading> = [(0.1, 0.2, 3.0), (0.9, 0.1, 1.2), (0.2, 0.8, 0.7), (0.7, 0.9, 2.2), (0.5, 0.5, 1.9)]
            .iter()
            .map(|&(x, y, i)| reading(x, y, i))
            .collect();
        let prepared = PreparedReadings::new(&r).unwrap();
        let (mut res, mut jx, mut jy) = (Vec::new(), Vec::new(), Vec::new());
        let (mut rx, mut ry, mut scratch) = (Vec::new(), Vec::new(), (Vec::new(), Vec::new()));
        for q in [Point::new(0.3, 0.4), Point::new(0.05, 0.95), Point::new(0.6, 0.2)] {
            assert!(prepared.residual_and_jacobian(q, &mut res, &mut jx, &mut jy));
            let e: f64 = res.iter().map(|v| v * v).sum();
            let fit = prepared.fit_at(q).unwrap();
            assert!((e - fit.residual).abs() < 1e-12 * fit.residual.max(1.0), "{e} vs {}", fit.residual);
            let h = 1e-6;
            assert!(prepared.residual_and_jacobian(
                q + crate::geometry::Vector::new(h, 0.0),
                &mut rx,
                &mut scratch.0,
                &mut scratch.1
            ));
            assert!(prepared.residual_and_jacobian(
                q + crate::geometry::Vector::new(0.0, h),
                &mut ry,
                &mut scratch.0,
                &mut scratch.1
            ));
            for j in 0..res.len() {
                let (fx, fy) = ((rx[j] - res[j]) / h, (ry[j] - res[j]) / h);
                assert!((fx - jx[j]).abs() < 1e-4 * (1.0 + fx.abs()), "dx {j} at {q:?}: {fx} vs {}", jx[j]);
                assert!((fy - jy[j]).abs() < 1e-4 * (1.0 + fy.abs()), "dy {j} at {q:?}: {fy} vs {}", jy[j]);
            }
        }
    }

    #[test]
    fn the_residual_is_undefined_on_a_sensor() {
        let r = [reading(0.0, 0.0, 1.0), reading(1.0, 0.0, 2.0), reading(0.0, 1.0, 3.0)];
        assert!(PreparedReadings::new(&r).unwrap().fit_at(Point::new(1.0, 0.0)).is_none());
    }
}

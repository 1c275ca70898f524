//! Estimator study: on random sensor layouts and lights, how often does the paper's
//! zooming grid settle in a local minimum of `E`, and how far off is it?

use rand::{Rng, SeedableRng};
use robot::estimation::{Estimator, Reading, estimate_light};
use robot::geometry::{ConvexPolygon, Point};
use serde::Serialize;

/// Outcome of the study.
#[derive(Debug, Clone, Serialize)]
pub struct EstimatorStudy {
    /// Layouts tried.
    pub trials: u32,
    /// Sensors per layout.
    pub sensors: u32,
    /// Trials where the zooming grid stopped in a worse basin: its residual exceeds the
    /// global search's and its estimate is more than 1e-3 (100 final grid steps) off.
    pub zooming_grid_local_minima: u32,
    /// Trials where the zooming grid's estimate is more than 0.01 from the light.
    pub zooming_grid_misses: u32,
    /// Trials where the global search's estimate is more than 0.01 from the light.
    pub global_misses: u32,
    /// Median position error of each, metres.
    pub zooming_grid_median_error: f64,
    /// Median position error of the global search, metres.
    pub global_median_error: f64,
}

/// Runs the study on the unit square with noise-free readings `c / r^sigma`, sensors
/// uniformly random, lights uniformly random at least 0.02 from every sensor.
pub fn run(trials: u32, sensors: u32, seed: u64) -> EstimatorStudy {
    let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0)
        .unwrap_or_else(|_| unreachable!("the unit square is a valid rectangle"));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut local, mut zmiss, mut gmiss) = (0, 0, 0);
    let (mut zerr, mut gerr) = (Vec::new(), Vec::new());
    let mut done = 0;
    while done < trials {
        let pts: Vec<Point> = (0..sensors).map(|_| Point::new(rng.random(), rng.random())).collect();
        let light = Point::new(rng.random(), rng.random());
        if pts.iter().any(|p| (p - light).norm() < 0.02) {
            continue;
        }
        let c: f64 = rng.random_range(0.5..5.0);
        let drop: f64 = rng.random_range(0.2..3.0);
        let source = sensor::light::LightSource { position: light, c, sigma: drop };
        let readings: Vec<Reading> =
            pts.iter().map(|&q| Reading { position: q, intensity: source.intensity_at(q) }).collect();
        let (Ok(z), Ok(g)) = (
            estimate_light(&readings, &region, &Estimator::zooming_grid()),
            estimate_light(&readings, &region, &Estimator::global()),
        ) else {
            continue;
        };
        done += 1;
        let (ez, eg) = ((z.position - light).norm(), (g.position - light).norm());
        if z.residual > g.residual + 1e-12 && ez > 1e-3 {
            local += 1;
        }
        zmiss += u32::from(ez > 0.01);
        gmiss += u32::from(eg > 0.01);
        zerr.push(ez);
        gerr.push(eg);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    EstimatorStudy {
        trials,
        sensors,
        zooming_grid_local_minima: local,
        zooming_grid_misses: zmiss,
        global_misses: gmiss,
        zooming_grid_median_error: median(&mut zerr),
        global_median_error: median(&mut gerr),
    }
}

//! Light estimation from static sensor readings (Section IV.C, eq. 5-7).
//!
//! The light model is `i(q) = c / |q - q_c|^sigma` (eq. 5). Taking logs,
//! `lambda_j = log c - (sigma / 2) log |q_j - q_c|^2` is linear in `(log c, sigma)` for a
//! fixed `q_c`, so for every candidate position the best `(c, sigma)` is a two-parameter
//! least-squares fit and its squared residual is the reduced residual `E(q_c)` of eq. 6.
//! The estimate is the `q_c` that minimises `E`; eq. 7 then gives `c` and `sigma`.
//!
//! Two searches for that minimum:
//! - [`Estimator::ZoomingGrid`]: the paper's recursive grid, exactly as Section IV.C
//!   describes it. It can settle in a local minimum of `E` for some sensor layouts.
//! - [`Estimator::Global`]: a dense grid over the whole region (plus probes around every
//!   sensor, where `E` has its sharpest features), then a local pattern search from each
//!   of the best local minima; the smallest result wins.
//!
//! # Layout
//! - `residual`: validated readings and the reduced residual `E(q)`.
//! - `zooming_grid`: the paper's search.
//! - `global`: the multi-start search.

mod global;
mod residual;
mod zooming_grid;

pub use residual::{LightFit, PreparedReadings, Reading};

use crate::geometry::{ConvexPolygon, Point};

/// Why readings do not determine a light position.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LightEstimateError {
    /// Fewer than three readings: three unknowns (`q_c` has two, plus `c` and `sigma`).
    #[error("need at least 3 readings, got {got}")]
    TooFewReadings { got: usize },
    /// A reading's intensity is zero or negative (its log is undefined).
    #[error("reading {index} has non-positive intensity {intensity}")]
    NonPositiveIntensity { index: usize, intensity: f64 },
    /// A reading's intensity is NaN or infinite.
    #[error("reading {index} has non-finite intensity {intensity}")]
    NonFiniteIntensity { index: usize, intensity: f64 },
    /// A reading's position is NaN or infinite.
    #[error("reading {index} has a non-finite position")]
    NonFinitePosition { index: usize },
    /// Fewer than three distinct sensor positions.
    #[error("readings come from only {distinct} distinct positions; need 3")]
    CoincidentSensors { distinct: usize },
    /// All sensors on one line: a light and its mirror image fit equally well.
    #[error("all sensors are collinear; the light's side of their line is undetermined")]
    CollinearSensors,
    /// No candidate position gave a finite residual.
    #[error("no position in the region gives a finite residual")]
    NoFiniteResidual,
    /// The best fit's intensity `exp(log_c)` overflows or underflows, or its drop-off is
    /// not finite: the readings span more orders of magnitude than an `f64` light holds.
    #[error("the best fit (log c = {log_c}, sigma = {sigma}) is not a representable light")]
    Unrepresentable { log_c: f64, sigma: f64 },
}

/// The estimated light: position, intensity and drop-off (eq. 7), and the residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightEstimate {
    /// Estimated light position `q_c`, metres.
    pub position: Point,
    /// Estimated intensity `c` (units of the readings at 1 m).
    pub c: f64,
    /// Estimated drop-off exponent `sigma` of eq. 5 (dimensionless).
    pub sigma: f64,
    /// The reduced residual `E(q_c)` (sum of squared log-intensity errors).
    pub residual: f64,
    /// Number of residual evaluations the search made.
    pub evaluations: u32,
}

/// Which search finds the minimum of `E`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", rename_all_fields = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum Estimator {
    /// The paper's zooming grid: start with step `initial_step_fraction` of the region's
    /// larger side over the whole region, keep the best grid point, divide the step by 10
    /// and search `q +- 5 step`, until the step is below `min_step_fraction` of that side.
    ZoomingGrid {
        /// First grid step as a fraction of the region's larger side (paper: "large").
        #[serde(default = "default_initial_step")]
        initial_step_fraction: f64,
        /// Smallest step as a fraction of the region's larger side.
        #[serde(default = "default_min_step")]
        min_step_fraction: f64,
    },
    /// Dense grid over the region plus sensor probes, then local refinement of the best
    /// `starts` local minima down to `min_step_fraction`.
    Global {
        /// Grid points per side of the coarse search.
        #[serde(default = "default_grid")]
        grid_per_side: u32,
        /// How many local minima to refine.
        #[serde(default = "default_starts")]
        starts: u32,
        /// Final pattern-search step as a fraction of the region's larger side.
        #[serde(default = "default_min_step")]
        min_step_fraction: f64,
    },
}

fn default_initial_step() -> f64 {
    0.1
}
fn default_min_step() -> f64 {
    1e-5
}
fn default_grid() -> u32 {
    16
}
fn default_starts() -> u32 {
    16
}

/// The largest coarse grid of the global search, per side (the search costs its square
/// in model evaluations per estimate).
pub const MAX_GRID_PER_SIDE: u32 = 1024;
/// The most local minima the global search refines.
pub const MAX_STARTS: u32 = 1024;

impl Estimator {
    /// Checks the settings: step fractions in (0, 1] with the smallest no larger than the
    /// first, a grid of 3 to [`MAX_GRID_PER_SIDE`] points a side, 1 to [`MAX_STARTS`]
    /// starts.
    ///
    /// # Errors
    /// What is wrong, naming the setting.
    pub fn validate(&self) -> Result<(), crate::InvalidValue> {
        let fraction = |name: &'static str, v: f64| {
            if v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                Err(crate::InvalidValue::new(name, format!("must be in (0, 1], got {v}")))
            }
        };
        match *self {
            Self::ZoomingGrid { initial_step_fraction, min_step_fraction } => {
                fraction("initial-step-fraction", initial_step_fraction)?;
                fraction("min-step-fraction", min_step_fraction)?;
                if min_step_fraction > initial_step_fraction {
                    return Err(crate::InvalidValue::new(
                        "min-step-fraction",
                        format!("{min_step_fraction} exceeds initial-step-fraction {initial_step_fraction}"),
                    ));
                }
            }
            Self::Global { grid_per_side, starts, min_step_fraction } => {
                fraction("min-step-fraction", min_step_fraction)?;
                if !(3..=MAX_GRID_PER_SIDE).contains(&grid_per_side) {
                    return Err(crate::InvalidValue::new(
                        "grid-per-side",
                        format!("must be 3 to {MAX_GRID_PER_SIDE}, got {grid_per_side}"),
                    ));
                }
                if !(1..=MAX_STARTS).contains(&starts) {
                    return Err(crate::InvalidValue::new("starts", format!("must be 1 to {MAX_STARTS}, got {starts}")));
                }
            }
        }
        Ok(())
    }

    /// The paper's zooming grid with default steps (0.1 down to 1e-5 of the region side).
    pub fn zooming_grid() -> Self {
        Self::ZoomingGrid { initial_step_fraction: default_initial_step(), min_step_fraction: default_min_step() }
    }

    /// The global search with default settings (16 x 16 grid, 16 starts, 1e-5 of the side).
    pub fn global() -> Self {
        Self::Global { grid_per_side: default_grid(), starts: default_starts(), min_step_fraction: default_min_step() }
    }
}

impl Default for Estimator {
    fn default() -> Self {
        Self::global()
    }
}

/// Estimates the light from readings within `region` (eq. 5-7).
///
/// # Errors
/// [`LightEstimateError`] for fewer than 3 readings, non-positive or non-finite
/// intensities, non-finite positions, coincident or collinear sensors, or when no
/// position gives a finite residual.
///
/// ```
/// use robot::estimation::{Estimator, Reading, estimate_light};
/// use robot::geometry::{ConvexPolygon, Point};
/// // Light i = 2 / r^1.5 at (0.3, 0.6), sensors on a 3 x 3 grid.
/// let light = Point::new(0.3, 0.6);
/// let readings: Vec<Reading> = [1.0 / 6.0, 0.5, 5.0 / 6.0]
///     .iter()
///     .flat_map(|&x| [1.0 / 6.0, 0.5, 5.0 / 6.0].map(move |y| Point::new(x, y)))
///     .map(|q| Reading { position: q, intensity: 2.0 / (q - light).norm().powf(1.5) })
///     .collect();
/// let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
/// let est = estimate_light(&readings, &region, &Estimator::global()).unwrap();
/// assert!((est.position - light).norm() < 1e-4);
/// assert!((est.sigma - 1.5).abs() < 1e-2 && (est.c - 2.0).abs() < 1e-2);
/// ```
pub fn estimate_light(
    readings: &[Reading],
    region: &ConvexPolygon,
    estimator: &Estimator,
) -> Result<LightEstimate, LightEstimateError> {
    let prepared = PreparedReadings::new(readings)?;
    match *estimator {
        Estimator::ZoomingGrid { initial_step_fraction, min_step_fraction } => {
            zooming_grid::search(&prepared, region, initial_step_fraction, min_step_fraction)
        }
        Estimator::Global { grid_per_side, starts, min_step_fraction } => {
            global::search(&prepared, region, grid_per_side, starts, min_step_fraction)
        }
    }
}

//! The JSON tools of the command line: `cells` and `estimate`, as pure functions from
//! the input text to the output text.

use robot::density::{CellTarget, CentroidMethod, Density, Gaussian, Uniform, cell_target};
use robot::estimation::{Estimator, Reading, estimate_light};
use robot::geometry::{ConvexPolygon, Point, Site, voronoi_cell};
use serde::{Deserialize, Serialize};

/// Why a tool's input is unusable.
#[derive(Debug, thiserror::Error)]
pub enum ToolInputError {
    /// Not the expected JSON.
    #[error("input JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// The region is not a proper rectangle.
    #[error("region: {0}")]
    Region(#[from] robot::geometry::PolygonBuildError),
    /// A point is not finite.
    #[error("points[{0}] is not finite")]
    NonFinitePoint(usize),
    /// A point lies outside the region (a robot is always inside it).
    #[error("points[{0}] = ({1}, {2}) is outside the region")]
    PointOutsideRegion(usize, f64, f64),
    /// A density parameter is out of range.
    #[error("density: sigma must be finite and >= 0, got {0}")]
    Sigma(f64),
    /// The readings do not determine a light.
    #[error("estimate: {0}")]
    Estimate(#[from] robot::estimation::LightEstimateError),
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum DensityInput {
    Uniform,
    Gaussian { center: [f64; 2], sigma: f64 },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CellsInput {
    region: [f64; 4],
    points: Vec<[f64; 2]>,
    density: DensityInput,
}

#[derive(Debug, Serialize)]
struct CellOutput {
    polygon: Vec<[f64; 2]>,
    mass: f64,
    /// Natural log of the mass: finite where `mass` underflows to 0.
    log_mass: f64,
    /// Null for a cell of zero area.
    centroid: Option<[f64; 2]>,
}

/// `sim-harness cells`: the Voronoi cell, mass and centroid of every point.
///
/// # Errors
/// [`ToolInputError`] for bad JSON, region, points or density.
///
/// ```
/// let out = harness::tools::cells_json(r#"{"region":[0,0,1,1],"points":[[0.25,0.5],[0.75,0.5]],"density":"uniform"}"#).unwrap();
/// let v: serde_json::Value = serde_json::from_str(&out).unwrap();
/// assert_eq!(v["cells"][0]["mass"], 0.5);
/// assert_eq!(v["cells"][0]["centroid"][0], 0.25);
/// ```
pub fn cells_json(input: &str) -> Result<String, ToolInputError> {
    let input: CellsInput = serde_json::from_str(input)?;
    let [x0, y0, x1, y1] = input.region;
    let region = ConvexPolygon::rectangle(x0, y0, x1, y1)?;
    let sites: Vec<Site> = input
        .points
        .iter()
        .enumerate()
        .map(|(i, &[x, y])| {
            if !(x.is_finite() && y.is_finite()) {
                Err(ToolInputError::NonFinitePoint(i))
            } else if !region.contains(Point::new(x, y)) {
                Err(ToolInputError::PointOutsideRegion(i, x, y))
            } else {
                Ok(Site { id: i as u32, position: Point::new(x, y) })
            }
        })
        .collect::<Result<_, _>>()?;
    let density: Box<dyn Density> = match input.density {
        DensityInput::Uniform => Box::new(Uniform),
        DensityInput::Gaussian { center: [cx, cy], sigma } => {
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(ToolInputError::Sigma(sigma));
            }
            Box::new(Gaussian::new(Point::new(cx, cy), sigma))
        }
    };
    let cells: Vec<CellOutput> = sites
        .iter()
        .map(|me| {
            let others: Vec<Site> = sites.iter().filter(|s| s.id != me.id).copied().collect();
            let cell = voronoi_cell(me, &others, &region);
            let (target, moments) = cell_target(density.as_ref(), &cell, me.position, CentroidMethod::Exact, None);
            CellOutput {
                polygon: cell.vertices().iter().map(|v| [v.x, v.y]).collect(),
                mass: moments.mass(),
                log_mass: moments.log_mass(),
                centroid: match target {
                    CellTarget::Centroid(c) => Some([c.x, c.y]),
                    _ => None,
                },
            }
        })
        .collect();
    Ok(serde_json::to_string(&serde_json::json!({ "cells": cells }))?)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReadingInput {
    position: [f64; 2],
    intensity: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EstimateInput {
    readings: Vec<ReadingInput>,
    region: [f64; 4],
    #[serde(default)]
    estimator: Option<Estimator>,
}

/// `sim-harness estimate`: the light position, `c`, `sigma` and residual (eq. 5-7).
///
/// # Errors
/// [`ToolInputError`] for bad JSON or region, or when the readings do not determine a light.
///
/// ```
/// // Light 1 / r at (0.5, 0.5) seen by four sensors.
/// let input = r#"{"region":[0,0,1,1],"readings":[
///   {"position":[0,0],"intensity":1.4142135623730951},{"position":[1,0],"intensity":1.4142135623730951},
///   {"position":[0,1],"intensity":1.4142135623730951},{"position":[1,0.5],"intensity":2.0},
///   {"position":[0.5,1],"intensity":2.0},{"position":[0.25,0.5],"intensity":4.0}]}"#;
/// let v: serde_json::Value = serde_json::from_str(&harness::tools::estimate_json(input).unwrap()).unwrap();
/// assert!((v["position"][0].as_f64().unwrap() - 0.5).abs() < 1e-4);
/// assert!((v["sigma"].as_f64().unwrap() - 1.0).abs() < 1e-3);
/// ```
pub fn estimate_json(input: &str) -> Result<String, ToolInputError> {
    let input: EstimateInput = serde_json::from_str(input)?;
    let [x0, y0, x1, y1] = input.region;
    let region = ConvexPolygon::rectangle(x0, y0, x1, y1)?;
    let readings: Vec<Reading> = input
        .readings
        .iter()
        .map(|r| Reading { position: Point::new(r.position[0], r.position[1]), intensity: r.intensity })
        .collect();
    let est = estimate_light(&readings, &region, &input.estimator.unwrap_or_default())?;
    Ok(serde_json::to_string(&serde_json::json!({
        "position": [est.position.x, est.position.y],
        "c": est.c,
        "sigma": est.sigma,
        "residual": est.residual,
        "evaluations": est.evaluations,
    }))?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_far_gaussian_cell_reports_log_mass_and_centroid() {
        let out = cells_json(r#"{"region":[0,0,1,1],"points":[[0.1,0.1],[0.9,0.9]],"density":{"gaussian":{"center":[0,0],"sigma":2000}}}"#).unwrap();
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let far = &v["cells"][1];
        assert_eq!(far["mass"], 0.0, "exp(-2000 * 0.5) underflows");
        assert!(far["log_mass"].as_f64().unwrap() < -700.0);
        assert!(far["centroid"][0].as_f64().unwrap() > 0.0);
    }

    #[test]
    fn non_positive_readings_are_an_error() {
        let err = estimate_json(r#"{"region":[0,0,1,1],"readings":[{"position":[0,0],"intensity":0},{"position":[1,0],"intensity":1},{"position":[0,1],"intensity":1}]}"#).unwrap_err();
        assert!(err.to_string().contains("non-positive"), "{err}");
    }

    #[test]
    fn unknown_fields_are_an_error() {
        assert!(cells_json(r#"{"region":[0,0,1,1],"points":[],"density":"uniform","extra":1}"#).is_err());
    }

    /// Issue 12, item 15: a point at (1e308, 0) was accepted and its cell computed.
    #[test]
    fn points_outside_the_region_are_an_error_naming_the_point() {
        let err = cells_json(r#"{"region":[0,0,1,1],"points":[[0.5,0.5],[1e308,0]],"density":"uniform"}"#).unwrap_err();
        assert!(matches!(err, ToolInputError::PointOutsideRegion(1, _, _)), "{err}");
        assert!(err.to_string().contains("points[1]"), "{err}");
    }
}

//! The robot parameters a swarm shares: one section, one spelling and one set of
//! defaults for the agent config, the scenario file and the swarm file's `[agent]` table.
//!
//! ```toml
//! region = [0.0, 0.0, 1.0, 1.0]   # rectangle [x0, y0, x1, y1], metres
//! coverage-sigma = 100.0          # drop-off of the coverage Gaussian (eq. 4), 1/m^2
//! dt-s = 0.05                     # body integration step, seconds (> 0)
//! retarget-period-s = 0.2         # body time per round / update, a multiple of dt-s
//! estimator = { kind = "global" } # or { kind = "zooming-grid" }, see robot::estimation
//! centroid-method = { kind = "exact" }  # or { kind = "sampled", points-per-side = 100 }
//! tracking = { kind = "lloyd" }   # or { kind = "feed-forward" }, see robot::tracking
//! # communication-range-m = 0.5   # neighbours farther away are not heard (default unlimited)
//! # robot-radius-m = 0.03         # the robots' radius (default: point robots)
//! buffered-cells = false          # retarget in cells buffered by the radius (robot::safety)
//!
//! [gains]                         # see robot::control::ControlGains
//! kp = 3.0
//! kd = 3.0
//!
//! [pose-limits]                   # see robot::core::PoseLimits
//! max-speed-m-per-s = 10.0
//! source-hold-s = 2.0
//! max-sequence-step = 64
//! ```
//!
//! Files that hold the section flatten it ([`Parameters`] with `#[serde(flatten)]`) and
//! refuse every other key they do not know themselves ([`refuse_unknown`]).

use super::{ConfigValidateError, invalid, non_negative, positive};
use crate::control::ControlGains;
use crate::density::CentroidMethod;
use crate::estimation::Estimator;
use crate::geometry::ConvexPolygon;
use crate::safety::CellBuffer;

/// The shared robot parameters, as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub struct Parameters {
    /// `[x0, y0, x1, y1]`, metres. Default the unit square.
    #[serde(default = "default_region")]
    pub region: [f64; 4],
    /// 1/m². Default 100.
    #[serde(default = "default_coverage_sigma")]
    pub coverage_sigma: f64,
    /// Seconds. Default 0.05.
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Seconds, a whole multiple of `dt-s`. Default 0.2.
    #[serde(default = "default_retarget_period")]
    pub retarget_period_s: f64,
    /// Default kp = kd = 3.
    #[serde(default)]
    pub gains: ControlGains,
    /// Default [`Estimator::global`].
    #[serde(default)]
    pub estimator: Estimator,
    /// Default exact.
    #[serde(default)]
    pub centroid_method: CentroidMethod,
    /// Default `{ kind = "lloyd" }` (the paper's law).
    #[serde(default)]
    pub tracking: crate::tracking::Tracking,
    /// Metres. Default none (unlimited): the range-limited cell otherwise
    /// (`robot::geometry::range_limited_cell`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub communication_range_m: Option<f64>,
    /// The robots' radius, metres. Default none (point robots).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_radius_m: Option<f64>,
    /// Retarget in cells buffered by the radius and the distance a neighbour may have
    /// moved since its pose was sent (`robot::safety`); needs `robot-radius-m`. Default
    /// false.
    #[serde(default)]
    pub buffered_cells: bool,
    /// Default `{ max-speed-m-per-s = 10, source-hold-s = 2, max-sequence-step = 64 }`.
    #[serde(default)]
    pub pose_limits: crate::core::PoseLimits,
}

fn default_region() -> [f64; 4] {
    [0.0, 0.0, 1.0, 1.0]
}
fn default_coverage_sigma() -> f64 {
    100.0
}
fn default_dt() -> f64 {
    0.05
}
fn default_retarget_period() -> f64 {
    0.2
}

impl Default for Parameters {
    /// Every default.
    fn default() -> Self {
        toml::from_str("").unwrap_or_else(|e| unreachable!("the empty section parses: {e}"))
    }
}

/// What validation makes of the section.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidParameters {
    /// The region.
    pub region: ConvexPolygon,
    /// Body integration step, seconds.
    pub dt_s: f64,
    /// Body time per round, seconds.
    pub retarget_period_s: f64,
    /// `retarget_period_s / dt_s`, a whole number.
    pub steps_per_retarget: u32,
}

impl Parameters {
    /// Checks every value, once, for every file that holds the section.
    ///
    /// # Errors
    /// [`ConfigValidateError`] naming the first offending key.
    pub fn validate(&self) -> Result<ValidParameters, ConfigValidateError> {
        let [x0, y0, x1, y1] = self.region;
        let region = ConvexPolygon::rectangle(x0, y0, x1, y1).map_err(|e| invalid("region", e.to_string()))?;
        non_negative("coverage-sigma", self.coverage_sigma)?;
        self.gains.validate().map_err(|e| {
            let field = match &e {
                crate::control::GainsValidateError::NonPositiveGain { name: "kp", .. } => "gains.kp",
                crate::control::GainsValidateError::NonPositiveGain { .. } => "gains.kd",
                crate::control::GainsValidateError::NonPositiveLimit { name: "max-speed-m-per-s", .. } => {
                    "gains.max-speed-m-per-s"
                }
                crate::control::GainsValidateError::NonPositiveLimit { .. } => "gains.max-accel-m-per-s2",
            };
            invalid(field, e.to_string())
        })?;
        self.tracking.validate().map_err(|e| invalid("tracking", e.to_string()))?;
        if let Some(r) = self.communication_range_m {
            positive("communication-range-m", r)?;
        }
        if self.buffered_cells && self.robot_radius_m.is_none() {
            return Err(invalid("buffered-cells", "needs robot-radius-m (the robots' radius)"));
        }
        if let Some(r) = self.robot_radius_m {
            CellBuffer { robot_radius_m: r }.validate().map_err(|e| invalid("robot-radius-m", e.problem))?;
            let (lo, hi) = region.bounding_box();
            let side = (hi.x - lo.x).min(hi.y - lo.y);
            if 2.0 * r >= side {
                return Err(invalid(
                    "robot-radius-m",
                    format!("a robot of radius {r} m does not fit the region (side {side} m)"),
                ));
            }
        }
        self.estimator.validate().map_err(|e| invalid("estimator", e.to_string()))?;
        self.centroid_method.validate().map_err(|e| invalid("centroid-method", e.to_string()))?;
        self.pose_limits.validate().map_err(|e| invalid("pose-limits", e.to_string()))?;
        let dt_s = positive("dt-s", self.dt_s)?;
        let retarget_period_s = positive("retarget-period-s", self.retarget_period_s)?;
        let ratio = retarget_period_s / dt_s;
        let steps = ratio.round();
        if (ratio - steps).abs() > 1e-9 * ratio.max(1.0) || steps < 1.0 || steps > f64::from(u32::MAX) {
            return Err(invalid(
                "retarget-period-s",
                format!("must be a whole multiple of dt-s = {dt_s}, got {retarget_period_s}"),
            ));
        }
        Ok(ValidParameters { region, dt_s, retarget_period_s, steps_per_retarget: steps as u32 })
    }

    /// The cell buffer the robots retarget with, when `buffered-cells` is on (the radius
    /// is checked by validation).
    #[must_use]
    pub fn cell_buffer(&self) -> Option<CellBuffer> {
        match (self.buffered_cells, self.robot_radius_m) {
            (true, Some(r)) => Some(CellBuffer { robot_radius_m: r }),
            _ => None,
        }
    }
}

/// The keys a file left over after its own fields and the shared section took theirs
/// (serde's flattened leftovers), refused: the first one is named, as serde's own
/// `deny_unknown_fields` would.
///
/// # Errors
/// [`UnknownKey`] for the first key in `rest`.
pub fn refuse_unknown(rest: &toml::Table) -> Result<(), UnknownKey> {
    match rest.keys().next() {
        Some(key) => Err(UnknownKey(key.clone())),
        None => Ok(()),
    }
}

/// A key no table of the file knows.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown key `{0}`")]
pub struct UnknownKey(pub String);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_section_is_the_defaults() {
        let block = crate::config::documented_toml(include_str!("parameters.rs"));
        let documented: Parameters = toml::from_str(&block).unwrap_or_else(|e| panic!("{e}\n{block}"));
        assert_eq!(documented, Parameters::default());
    }

    #[test]
    fn the_buffer_needs_both_keys() {
        let p = |t: &str| toml::from_str::<Parameters>(t).unwrap().cell_buffer();
        assert_eq!(p("robot-radius-m = 0.05"), None);
        assert_eq!(p("buffered-cells = true"), None);
        assert_eq!(p("robot-radius-m = 0.05\nbuffered-cells = true"), Some(CellBuffer { robot_radius_m: 0.05 }));
    }
}

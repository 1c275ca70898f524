//! The light model of eq. 5: `i(q) = c / |q - q_c|^sigma`.

/// A position in the plane, metres.
pub type Point = nalgebra::Point2<f64>;

/// A point light source as eq. 5 models it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct LightSource {
    /// Position `q_c`, metres.
    pub position: Point,
    /// Intensity `c` (the reading at 1 m).
    pub c: f64,
    /// Drop-off exponent `sigma` (dimensionless; the paper's simulation uses 0.3).
    pub sigma: f64,
}

impl LightSource {
    /// The noise-free intensity at `q` (eq. 5); `+inf` on the light itself.
    ///
    /// ```
    /// use sensor::light::{LightSource, Point};
    /// // The paper's light 1 / r^0.3 at (0, 0), read at distance 1: intensity 1.
    /// let light = LightSource { position: Point::new(0.0, 0.0), c: 1.0, sigma: 0.3 };
    /// assert_eq!(light.intensity_at(Point::new(0.6, 0.8)), 1.0);
    /// ```
    pub fn intensity_at(&self, q: Point) -> f64 {
        let r2 = (q - self.position).norm_squared();
        self.c / r2.powf(0.5 * self.sigma)
    }
}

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

/// What a simulated light sensor reads: eq. 5 at the sensor, times log-normal noise
/// `exp(noise_std * z)` with `z ~ N(0, 1)`, plus a constant `ambient` light. The one home
/// of that model: the `sensor-node` process, the static sensors of the simulator and the
/// robots' onboard sensors all read through it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadingModel {
    /// Standard deviation of `log(intensity)`, >= 0.
    pub noise_std: f64,
    /// Constant interference added to every reading, >= 0.
    pub ambient: f64,
}

impl ReadingModel {
    /// One reading of `light` at `q`; draws one normal variate from `rng`.
    ///
    /// ```
    /// use rand::SeedableRng;
    /// use sensor::light::{LightSource, Point, ReadingModel};
    /// // Light 2 / r^1 at (0, 0), sensor at (3, 4): r = 5, i = 0.4, plus ambient 0.1.
    /// let light = LightSource { position: Point::new(0.0, 0.0), c: 2.0, sigma: 1.0 };
    /// let model = ReadingModel { noise_std: 0.0, ambient: 0.1 };
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    /// assert!((model.read(&light, Point::new(3.0, 4.0), &mut rng) - 0.5).abs() < 1e-12);
    /// ```
    pub fn read(&self, light: &LightSource, q: Point, rng: &mut impl rand::Rng) -> f64 {
        let z: f64 = rng.sample(rand_distr::StandardNormal);
        light.intensity_at(q) * (self.noise_std * z).exp() + self.ambient
    }
}

//! Tracking a moving light beyond plain Lloyd: estimate the light's velocity from
//! successive estimates and feed the density's motion forward, in the spirit of
//! time-varying-density coverage (Lee, Diaz-Mercado and Egerstedt 2015).
//!
//! Plain Lloyd with the paper's law `u = kp (c - p) - kd v` chases a centroid that has
//! already moved on: for a light moving at speed `s` the robots trail it by about
//! `kd s / kp` plus half a retarget period of staleness. With [`Tracking::FeedForward`]:
//!
//! 1. an alpha-beta filter ([`AlphaBeta`]) turns the estimates `z_k` at times `t_k` into a
//!    position `x` and a velocity `v` of the light;
//! 2. the Gaussian of eq. 4 is centred on `x + v * tau`, where the light will be `tau`
//!    (one retarget period) from now, so the target is the centroid the cell will have;
//! 3. the control law follows the target's own motion: `u = kp (c - p) + kd (c' - p')`,
//!    with `c'` the change of the target over the last retarget period (the `dc/dt` term
//!    of time-varying coverage), which removes the `kd s / kp` lag of a ramp.
//!
//! For a static light `v` tends to zero and both laws agree.

use crate::geometry::{Point, Vector};

/// How a robot follows a moving light.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", rename_all_fields = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum Tracking {
    /// The paper's law: the density sits on the latest estimate, the target is static
    /// between retargets.
    #[default]
    Lloyd,
    /// Velocity filter, prediction of the density and feed-forward of the target's motion.
    FeedForward {
        /// Position gain of the alpha-beta filter, in (0, 1].
        #[serde(default = "default_alpha")]
        alpha: f64,
        /// Velocity gain of the alpha-beta filter, in (0, 2).
        #[serde(default = "default_beta")]
        beta: f64,
    },
}

fn default_alpha() -> f64 {
    0.5
}
fn default_beta() -> f64 {
    0.2
}

impl Tracking {
    /// Feed-forward with the default filter gains (alpha 0.5, beta 0.2).
    #[must_use]
    pub fn feed_forward() -> Self {
        Self::FeedForward { alpha: default_alpha(), beta: default_beta() }
    }

    /// Checks the filter gains.
    ///
    /// # Errors
    /// A message naming the gain when `alpha` is not in (0, 1] or `beta` not in (0, 2).
    pub fn validate(&self) -> Result<(), crate::InvalidValue> {
        match *self {
            Self::Lloyd => Ok(()),
            Self::FeedForward { alpha, .. } if !(alpha > 0.0 && alpha <= 1.0) => {
                Err(crate::InvalidValue::new("alpha", format!("must be in (0, 1], got {alpha}")))
            }
            Self::FeedForward { beta, .. } if !(beta > 0.0 && beta < 2.0) => {
                Err(crate::InvalidValue::new("beta", format!("must be in (0, 2), got {beta}")))
            }
            Self::FeedForward { .. } => Ok(()),
        }
    }
}

/// An alpha-beta filter of a point moving at a constant velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaBeta {
    alpha: f64,
    beta: f64,
    /// Filtered position, metres.
    pub position: Point,
    /// Filtered velocity, m/s.
    pub velocity: Vector,
    /// Time of the last update, seconds.
    pub t_s: f64,
}

impl AlphaBeta {
    /// A filter at `z` at rest, at time `t_s`.
    #[must_use]
    pub fn new(alpha: f64, beta: f64, z: Point, t_s: f64) -> Self {
        Self { alpha, beta, position: z, velocity: Vector::zeros(), t_s }
    }

    /// Takes measurement `z` at `t_s`: predict, then correct by the residual. A
    /// measurement not later than the last one only corrects the position.
    ///
    /// ```
    /// use robot::geometry::Point;
    /// use robot::tracking::AlphaBeta;
    /// // A point moving at 0.1 m/s along x, measured every 0.1 s.
    /// let mut f = AlphaBeta::new(0.5, 0.2, Point::new(0.0, 0.0), 0.0);
    /// for k in 1..=100 {
    ///     let t = 0.1 * f64::from(k);
    ///     f.update(Point::new(0.1 * t, 0.0), t);
    /// }
    /// assert!((f.velocity.x - 0.1).abs() < 1e-6 && f.velocity.y.abs() < 1e-12);
    /// ```
    pub fn update(&mut self, z: Point, t_s: f64) {
        let dt = t_s - self.t_s;
        if !(dt > 0.0 && dt.is_finite()) {
            self.position += (z - self.position) * self.alpha;
            return;
        }
        let predicted = self.position + self.velocity * dt;
        let r = z - predicted;
        self.position = predicted + r * self.alpha;
        self.velocity += r * (self.beta / dt);
        self.t_s = t_s;
    }

    /// Where the point will be `ahead_s` after the last update.
    #[must_use]
    pub fn predict(&self, ahead_s: f64) -> Point {
        self.position + self.velocity * ahead_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_static_point_keeps_zero_velocity_and_a_jump_is_followed() {
        let mut f = AlphaBeta::new(0.5, 0.2, Point::new(0.3, 0.3), 0.0);
        for k in 1..=10 {
            f.update(Point::new(0.3, 0.3), f64::from(k));
        }
        assert_eq!(f.velocity, Vector::zeros());
        for k in 11..=60 {
            f.update(Point::new(0.6, 0.3), f64::from(k));
        }
        assert!((f.position.x - 0.6).abs() < 1e-3 && f.velocity.norm() < 1e-3, "{f:?}");
    }

    #[test]
    fn a_repeated_time_only_corrects_the_position() {
        let mut f = AlphaBeta::new(0.5, 0.2, Point::new(0.0, 0.0), 1.0);
        f.update(Point::new(1.0, 0.0), 1.0);
        assert_eq!(f.position, Point::new(0.5, 0.0));
        assert_eq!(f.velocity, Vector::zeros());
    }

    #[test]
    fn gains_out_of_range_are_named() {
        assert_eq!(Tracking::FeedForward { alpha: 0.0, beta: 0.2 }.validate().unwrap_err().key, "alpha");
        assert_eq!(Tracking::FeedForward { alpha: 0.5, beta: 2.0 }.validate().unwrap_err().key, "beta");
        assert!(Tracking::feed_forward().validate().is_ok() && Tracking::Lloyd.validate().is_ok());
    }
}

//! The simulated light's motion.

use agent::geometry::{Point, Vector};
use serde::Deserialize;

/// How the light moves over time.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(rename_all = "kebab-case", rename_all_fields = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum LightMotion {
    /// It stays where it starts.
    #[default]
    Static,
    /// Counter-clockwise on a circle, starting at the light's position's angle.
    Circle {
        /// Circle centre, metres.
        center: [f64; 2],
        /// Radius, metres.
        radius: f64,
        /// Time for one lap, seconds.
        period_s: f64,
    },
    /// Back and forth between the start position and `to`.
    Line {
        /// The far end, metres.
        to: [f64; 2],
        /// Time for one way, seconds.
        period_s: f64,
    },
}

impl LightMotion {
    /// Checks the parameters.
    ///
    /// # Errors
    /// A description of the bad parameter.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            Self::Static => Ok(()),
            Self::Circle { radius, period_s, .. } if !(radius > 0.0 && period_s > 0.0) => {
                Err("radius and period-s must be positive".into())
            }
            Self::Line { period_s, .. } if period_s <= 0.0 => Err("period-s must be positive".into()),
            _ => Ok(()),
        }
    }

    /// Position and velocity at time `t_s` for a light that starts at `start`.
    ///
    /// ```
    /// use sim_harness::light::LightMotion;
    /// use agent::geometry::Point;
    /// let m = LightMotion::Line { to: [1.0, 0.0], period_s: 2.0 };
    /// let (p, v) = m.state_at(Point::new(0.0, 0.0), 1.0);
    /// assert!((p.x - 0.5).abs() < 1e-15 && (v.x - 0.5).abs() < 1e-15);
    /// ```
    pub fn state_at(&self, start: Point, t_s: f64) -> (Point, Vector) {
        match *self {
            Self::Static => (start, Vector::zeros()),
            Self::Circle { center, radius, period_s } => {
                let c = Point::new(center[0], center[1]);
                let d = start - c;
                let phase = d.y.atan2(d.x);
                let omega = std::f64::consts::TAU / period_s;
                let a = phase + omega * t_s;
                let p = c + Vector::new(a.cos(), a.sin()) * radius;
                (p, Vector::new(-a.sin(), a.cos()) * radius * omega)
            }
            Self::Line { to, period_s } => {
                let end = Point::new(to[0], to[1]);
                let cycle = (t_s / period_s).rem_euclid(2.0);
                let (s, dir) = if cycle <= 1.0 { (cycle, 1.0) } else { (2.0 - cycle, -1.0) };
                (start + (end - start) * s, (end - start) * (dir / period_s))
            }
        }
    }
}

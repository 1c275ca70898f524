//! The simulated light's motion: [`LightMotion`] as written in a scenario, and the
//! [`LightPath`] it traces, a pure function of time.

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use robot::geometry::{Point, Vector};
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
    /// A correlated random walk at constant speed: every `step-s` the heading turns by a
    /// normal angle of standard deviation `turn-std-rad`; the walk reflects off the
    /// region's bounding box. Drawn from the scenario's seed.
    RandomWalk {
        /// Speed, m/s.
        speed_m_per_s: f64,
        /// Standard deviation of the heading change per step, radians.
        turn_std_rad: f64,
        /// Time between heading changes, seconds.
        step_s: f64,
    },
}

impl LightMotion {
    /// Checks the parameters.
    ///
    /// # Errors
    /// A description of the bad parameter.
    pub fn validate(&self) -> Result<(), robot::InvalidValue> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        match *self {
            Self::Static => Ok(()),
            Self::Circle { center, radius, period_s } => {
                if !(positive(radius) && positive(period_s) && center.iter().all(|c| c.is_finite())) {
                    return Err(robot::InvalidValue::new(
                        "circle",
                        "radius and period-s must be positive, center finite",
                    ));
                }
                Ok(())
            }
            Self::Line { to, period_s } => {
                if !(positive(period_s) && to.iter().all(|c| c.is_finite())) {
                    return Err(robot::InvalidValue::new("line", "period-s must be positive, to finite"));
                }
                Ok(())
            }
            Self::RandomWalk { speed_m_per_s, turn_std_rad, step_s } => {
                if !(positive(speed_m_per_s) && positive(step_s) && turn_std_rad.is_finite() && turn_std_rad >= 0.0) {
                    return Err(robot::InvalidValue::new(
                        "random-walk",
                        "speed-m-per-s and step-s must be positive, turn-std-rad finite and >= 0",
                    ));
                }
                Ok(())
            }
        }
    }
}

/// The light's trajectory: position and velocity at any time, a pure function of time.
///
/// ```
/// use harness::light::{LightMotion, LightPath};
/// use robot::geometry::Point;
/// let m = LightMotion::Line { to: [1.0, 0.0], period_s: 2.0 };
/// let path = LightPath::new(m, Point::new(0.0, 0.0), (Point::new(0.0, 0.0), Point::new(1.0, 1.0)), 10.0, 0);
/// let (p, v) = path.state_at(1.0);
/// assert!((p.x - 0.5).abs() < 1e-15 && (v.x - 0.5).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LightPath {
    motion: LightMotion,
    start: Point,
    /// Bounding box the random walk reflects off.
    bounds: (Point, Point),
    /// Random walk: the unfolded velocity of each `step-s` segment.
    headings: Vec<Vector>,
}

impl LightPath {
    /// The path of `motion` from `start` for `duration_s` seconds (a random walk is drawn
    /// from `seed` and reflects inside `bounds`; beyond `duration_s` it goes straight on).
    pub fn new(motion: LightMotion, start: Point, bounds: (Point, Point), duration_s: f64, seed: u64) -> Self {
        let headings = match motion {
            LightMotion::RandomWalk { speed_m_per_s, turn_std_rad, step_s } => {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                // Its own stream: the walk does not shift the sensors' noise.
                rng.set_stream(1);
                let segments = (duration_s / step_s).ceil().max(0.0) as usize + 1;
                let mut heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                (0..segments)
                    .map(|_| {
                        let v = Vector::new(heading.cos(), heading.sin()) * speed_m_per_s;
                        let turn: f64 = StandardNormal.sample(&mut rng);
                        heading += turn_std_rad * turn;
                        v
                    })
                    .collect()
            }
            _ => Vec::new(),
        };
        Self { motion, start, bounds, headings }
    }

    /// Position and velocity at time `t_s`.
    pub fn state_at(&self, t_s: f64) -> (Point, Vector) {
        match self.motion {
            LightMotion::Static => (self.start, Vector::zeros()),
            LightMotion::Circle { center, radius, period_s } => {
                let c = Point::new(center[0], center[1]);
                let d = self.start - c;
                let phase = d.y.atan2(d.x);
                let omega = std::f64::consts::TAU / period_s;
                let a = phase + omega * t_s;
                let p = c + Vector::new(a.cos(), a.sin()) * radius;
                (p, Vector::new(-a.sin(), a.cos()) * radius * omega)
            }
            LightMotion::Line { to, period_s } => {
                let end = Point::new(to[0], to[1]);
                let cycle = (t_s / period_s).rem_euclid(2.0);
                let (s, dir) = if cycle <= 1.0 { (cycle, 1.0) } else { (2.0 - cycle, -1.0) };
                (self.start + (end - self.start) * s, (end - self.start) * (dir / period_s))
            }
            LightMotion::RandomWalk { step_s, .. } => {
                let t = t_s.max(0.0);
                let mut unfolded = self.start;
                let mut velocity = Vector::zeros();
                let mut left = t;
                for (k, v) in self.headings.iter().enumerate() {
                    let last = k + 1 == self.headings.len();
                    let span = if last { left } else { left.min(step_s) };
                    unfolded += v * span;
                    velocity = *v;
                    left -= span;
                    if left <= 0.0 {
                        break;
                    }
                }
                let (lo, hi) = self.bounds;
                let (x, sx) = reflect(unfolded.x, lo.x, hi.x);
                let (y, sy) = reflect(unfolded.y, lo.y, hi.y);
                (Point::new(x, y), Vector::new(velocity.x * sx, velocity.y * sy))
            }
        }
    }
}

/// Folds `x` into `[lo, hi]` by mirror reflection; returns it and the sign the velocity
/// takes there.
fn reflect(x: f64, lo: f64, hi: f64) -> (f64, f64) {
    let width = hi - lo;
    if width <= 0.0 {
        return (lo, 0.0);
    }
    let u = (x - lo).rem_euclid(2.0 * width);
    if u <= width { (lo + u, 1.0) } else { (lo + 2.0 * width - u, -1.0) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> (Point, Point) {
        (Point::new(0.0, 0.0), Point::new(1.0, 1.0))
    }

    #[test]
    fn a_random_walk_stays_in_the_box_moves_at_its_speed_and_is_seeded() {
        let m = LightMotion::RandomWalk { speed_m_per_s: 0.05, turn_std_rad: 0.6, step_s: 0.5 };
        let a = LightPath::new(m, Point::new(0.5, 0.5), unit(), 200.0, 7);
        let b = LightPath::new(m, Point::new(0.5, 0.5), unit(), 200.0, 7);
        let c = LightPath::new(m, Point::new(0.5, 0.5), unit(), 200.0, 8);
        let mut distance = 0.0;
        let mut previous = a.state_at(0.0).0;
        for k in 1..=4000 {
            let t = f64::from(k) * 0.05;
            let (p, v) = a.state_at(t);
            assert!((0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y), "{p:?} at {t}");
            assert!((v.norm() - 0.05).abs() < 1e-12);
            assert_eq!(b.state_at(t), (p, v));
            distance += (p - previous).norm();
            previous = p;
        }
        // 200 s at 0.05 m/s: 10 m of path (reflections keep the length).
        assert!((distance - 10.0).abs() < 0.05, "{distance}");
        assert_ne!(a.state_at(100.0).0, c.state_at(100.0).0);
    }

    #[test]
    fn reflection_folds_back_and_flips_the_velocity() {
        assert_eq!(reflect(1.25, 0.0, 1.0), (0.75, -1.0));
        assert_eq!(reflect(-0.25, 0.0, 1.0), (0.25, -1.0));
        assert_eq!(reflect(2.5, 0.0, 1.0), (0.5, 1.0));
    }

    #[test]
    fn bad_parameters_are_refused() {
        let bad = LightMotion::RandomWalk { speed_m_per_s: 0.0, turn_std_rad: 0.5, step_s: 1.0 };
        assert!(bad.validate().is_err());
        let bad = LightMotion::Circle { center: [f64::NAN, 0.5], radius: 0.3, period_s: 20.0 };
        assert!(bad.validate().is_err());
    }
}

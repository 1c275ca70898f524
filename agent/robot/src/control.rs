//! The damped second-order control law (eq. 9) and the double-integrator body (eq. 8).
//!
//! The paper prints eq. 9 as `u = kp (p - p*) - kd v`, which drives a robot *away* from
//! its centroid; the law here is `u = kp (p* - p) - kd v`, the sign that converges.

use crate::geometry::{ConvexPolygon, Point, Vector};

/// Gains and limits of the control law.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct ControlGains {
    /// Proportional gain, 1/s^2 (paper and default: 3).
    pub kp: f64,
    /// Damping gain, 1/s (paper and default: 3).
    pub kd: f64,
    /// Optional speed limit, m/s.
    #[serde(default)]
    pub max_speed_m_per_s: Option<f64>,
    /// Optional acceleration limit, m/s^2.
    #[serde(default)]
    pub max_accel_m_per_s2: Option<f64>,
}

impl Default for ControlGains {
    /// The paper's gains, kp = kd = 3, no limits.
    fn default() -> Self {
        Self { kp: 3.0, kd: 3.0, max_speed_m_per_s: None, max_accel_m_per_s2: None }
    }
}

/// The largest gain accepted: `kp` or `kd` of `1e6` (per s² or s) is far past the
/// stability of any integration step a run uses; `1e300` overflows the body's state.
pub const MAX_GAIN: f64 = 1e6;

/// Why control gains are unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GainsValidateError {
    /// `kp` or `kd` is not a positive finite number up to [`MAX_GAIN`].
    #[error("gain {name} must be positive and at most {MAX_GAIN:e}, got {value}")]
    NonPositiveGain { name: &'static str, value: f64 },
    /// A limit is not a positive finite number.
    #[error("limit {name} must be positive and finite, got {value}")]
    NonPositiveLimit { name: &'static str, value: f64 },
}

impl ControlGains {
    /// Checks that gains and limits are positive and finite.
    ///
    /// # Errors
    /// [`GainsValidateError`] naming the offending field.
    pub fn validate(&self) -> Result<(), GainsValidateError> {
        for (name, value) in [("kp", self.kp), ("kd", self.kd)] {
            if !(value > 0.0 && value <= MAX_GAIN) {
                return Err(GainsValidateError::NonPositiveGain { name, value });
            }
        }
        for (name, value) in
            [("max-speed-m-per-s", self.max_speed_m_per_s), ("max-accel-m-per-s2", self.max_accel_m_per_s2)]
        {
            if let Some(value) = value
                && !(value.is_finite() && value > 0.0)
            {
                return Err(GainsValidateError::NonPositiveLimit { name, value });
            }
        }
        Ok(())
    }
}

/// Position and velocity of a point robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position, metres.
    pub position: Point,
    /// Velocity, m/s.
    pub velocity: Vector,
}

impl BodyState {
    /// A robot at rest at `position`.
    pub fn at_rest(position: Point) -> Self {
        Self { position, velocity: Vector::zeros() }
    }
}

/// The control input `u = kp (target - p) - kd v` (eq. 9, sign corrected), m/s^2,
/// saturated to the acceleration limit if one is set.
///
/// ```
/// use robot::control::{BodyState, ControlGains, control_input};
/// use robot::geometry::Point;
/// // At rest 1 m short of the target: u = 3 * 1 = 3 m/s^2 toward it.
/// let u = control_input(&BodyState::at_rest(Point::new(0.0, 0.0)), Point::new(1.0, 0.0), &ControlGains::default());
/// assert_eq!((u.x, u.y), (3.0, 0.0));
/// ```
pub fn control_input(state: &BodyState, target: Point, gains: &ControlGains) -> Vector {
    control_input_following(state, target, Vector::zeros(), gains)
}

/// The law for a moving target: `u = kp (c - p) + kd (c' - v)`, which follows a target
/// moving at a constant velocity `c'` without the `kd c' / kp` lag of [`control_input`]
/// (its special case `c' = 0`). Same acceleration limit.
///
/// ```
/// use robot::control::{BodyState, ControlGains, control_input_following};
/// use robot::geometry::{Point, Vector};
/// // On the target and moving with it: no correction needed.
/// let s = BodyState { position: Point::new(0.5, 0.5), velocity: Vector::new(0.1, 0.0) };
/// let u = control_input_following(&s, s.position, Vector::new(0.1, 0.0), &ControlGains::default());
/// assert_eq!((u.x, u.y), (0.0, 0.0));
/// ```
pub fn control_input_following(
    state: &BodyState,
    target: Point,
    target_velocity: Vector,
    gains: &ControlGains,
) -> Vector {
    let u = (target - state.position) * gains.kp + (target_velocity - state.velocity) * gains.kd;
    match gains.max_accel_m_per_s2 {
        Some(limit) if u.norm() > limit => u * (limit / u.norm()),
        _ => u,
    }
}

/// Advances the double integrator `p'' = u` (eq. 8) by `dt_s` seconds with semi-implicit
/// Euler (velocity first, then position with the new velocity), applying the speed limit
/// and keeping the robot in `region`: a step that would leave it is projected back onto
/// the region and the velocity is set to the projected displacement over `dt_s`.
///
/// ```
/// use robot::control::{BodyState, integrate_double_integrator};
/// use robot::geometry::{ConvexPolygon, Point, Vector};
/// let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
/// // u = (2, 0) for 0.1 s from rest: v = 0.2, p = 0.5 + 0.02.
/// let s = integrate_double_integrator(&BodyState::at_rest(Point::new(0.5, 0.5)), Vector::new(2.0, 0.0), 0.1, None, &region);
/// assert!((s.velocity.x - 0.2).abs() < 1e-15 && (s.position.x - 0.52).abs() < 1e-15);
/// ```
pub fn integrate_double_integrator(
    state: &BodyState,
    u: Vector,
    dt_s: f64,
    max_speed_m_per_s: Option<f64>,
    region: &ConvexPolygon,
) -> BodyState {
    let mut velocity = state.velocity + u * dt_s;
    if let Some(limit) = max_speed_m_per_s
        && velocity.norm() > limit
    {
        velocity *= limit / velocity.norm();
    }
    let proposed = state.position + velocity * dt_s;
    if region.contains(proposed) {
        return BodyState { position: proposed, velocity };
    }
    let position = region.closest_point(proposed);
    BodyState { position, velocity: (position - state.position) / dt_s }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> ConvexPolygon {
        ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap()
    }

    #[test]
    fn the_law_converges_to_a_fixed_target() {
        // kp = kd = 3 is overdamped-ish (zeta = 3 / (2 sqrt 3) ~ 0.87): 10 s reach 1e-6.
        let gains = ControlGains::default();
        let target = Point::new(0.8, 0.3);
        let mut s = BodyState::at_rest(Point::new(0.1, 0.9));
        for _ in 0..200 {
            s = integrate_double_integrator(&s, control_input(&s, target, &gains), 0.05, None, &unit());
        }
        assert!((s.position - target).norm() < 1e-6, "{:?}", s.position);
    }

    #[test]
    fn speed_limit_caps_velocity() {
        let s = integrate_double_integrator(
            &BodyState::at_rest(Point::new(0.5, 0.5)),
            Vector::new(100.0, 0.0),
            0.05,
            Some(0.1),
            &unit(),
        );
        assert!((s.velocity.norm() - 0.1).abs() < 1e-15);
    }

    #[test]
    fn acceleration_limit_caps_input() {
        let gains = ControlGains { max_accel_m_per_s2: Some(0.5), ..ControlGains::default() };
        let u = control_input(&BodyState::at_rest(Point::new(0.0, 0.0)), Point::new(1.0, 1.0), &gains);
        assert!((u.norm() - 0.5).abs() < 1e-15);
    }

    #[test]
    fn robot_never_leaves_the_region() {
        let s = BodyState { position: Point::new(0.99, 0.5), velocity: Vector::new(1.0, 0.0) };
        let next = integrate_double_integrator(&s, Vector::zeros(), 0.05, None, &unit());
        assert_eq!(next.position, Point::new(1.0, 0.5));
        assert!((next.velocity.x - 0.2).abs() < 1e-12);
    }

    #[test]
    fn negative_gain_is_rejected_by_name() {
        let gains = ControlGains { kd: -1.0, ..ControlGains::default() };
        assert_eq!(gains.validate(), Err(GainsValidateError::NonPositiveGain { name: "kd", value: -1.0 }));
        let zero_speed = ControlGains { max_speed_m_per_s: Some(0.0), ..ControlGains::default() };
        assert!(zero_speed.validate().is_err());
    }
}

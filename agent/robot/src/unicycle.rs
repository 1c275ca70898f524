//! Driving a differential-drive (unicycle) robot with the paper's law.
//!
//! The paper's robots are holonomic double integrators (eq. 8-9). A real ground robot
//! steers: it can drive forward or back at speed `v` and turn at rate `omega`, and
//! `x' = v cos(theta), y' = v sin(theta), theta' = omega`. The node still plans each
//! round's motion with the paper's law ([`crate::control`]) from the robot's measured
//! state; the plan is a [`Plan`] of body states `dt` apart. Between retargets the robot
//! follows the plan with [`UnicycleTracker::command`]:
//!
//! - the wanted velocity is the plan's velocity at this instant plus a pull toward the
//!   plan's position: `u = v_ref + k_track (p_ref - p)`;
//! - the robot turns toward `u` (or toward `-u` when `u` points behind it: it backs up
//!   rather than turn around) at `omega = k_turn * heading error`, and drives at the part
//!   of `u` along its heading, `v = |u| cos(heading error)`;
//! - both are clamped to the robot's limits.
//!
//! When the plan ends (the next retarget is late) the reference holds the plan's last
//! position with zero velocity, so the robot settles there. A stopped tracker (no pose
//! or the agent ending) commands zero: see the agent's watchdog.

use crate::control::BodyState;
use crate::geometry::{Point, Vector};

/// A ground robot's pose: where it is and where it faces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnicyclePose {
    /// Position, metres.
    pub position: Point,
    /// Heading, radians counter-clockwise from +x.
    pub heading_rad: f64,
}

/// A velocity command: forward speed and turn rate (a `geometry_msgs/Twist`'s `linear.x`
/// and `angular.z`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UnicycleCommand {
    /// Forward speed, m/s (negative: backwards).
    pub forward_m_per_s: f64,
    /// Turn rate, rad/s (counter-clockwise).
    pub turn_rad_per_s: f64,
}

impl UnicycleCommand {
    /// Standing still.
    pub const STOP: Self = Self { forward_m_per_s: 0.0, turn_rad_per_s: 0.0 };
}

/// Gains and limits of the tracker.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct UnicycleTracker {
    /// Largest forward speed, m/s. Default 0.5.
    pub max_speed_m_per_s: f64,
    /// Largest turn rate, rad/s. Default 3.
    pub max_turn_rad_per_s: f64,
    /// Pull toward the plan's position, 1/s. Default 3.
    pub tracking_gain_per_s: f64,
    /// Turn rate per radian of heading error, 1/s. Default 6.
    pub turn_gain_per_s: f64,
}

impl Default for UnicycleTracker {
    fn default() -> Self {
        Self { max_speed_m_per_s: 0.5, max_turn_rad_per_s: 3.0, tracking_gain_per_s: 3.0, turn_gain_per_s: 6.0 }
    }
}

/// Wanted speeds below this are standing still, m/s (no turning on the spot for noise).
const STILL_M_PER_S: f64 = 1e-4;

/// `angle` wrapped into `(-pi, pi]`.
fn wrap(angle: f64) -> f64 {
    let a = angle.rem_euclid(std::f64::consts::TAU);
    if a > std::f64::consts::PI { a - std::f64::consts::TAU } else { a }
}

impl UnicycleTracker {
    /// Checks every gain and limit.
    ///
    /// # Errors
    /// The name of the first value that is not a positive finite number.
    pub fn validate(&self) -> Result<(), crate::InvalidValue> {
        for (name, v) in [
            ("max-speed-m-per-s", self.max_speed_m_per_s),
            ("max-turn-rad-per-s", self.max_turn_rad_per_s),
            ("tracking-gain-per-s", self.tracking_gain_per_s),
            ("turn-gain-per-s", self.turn_gain_per_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::InvalidValue::new(name, format!("must be a positive number, got {v}")));
            }
        }
        Ok(())
    }

    /// The command that brings a robot at `pose` onto `reference`.
    ///
    /// ```
    /// use robot::control::BodyState;
    /// use robot::geometry::{Point, Vector};
    /// use robot::unicycle::{UnicyclePose, UnicycleTracker};
    ///
    /// let tracker = UnicycleTracker::default();
    /// let facing_x = UnicyclePose { position: Point::new(0.0, 0.0), heading_rad: 0.0 };
    /// // The reference is ahead: drive forward, no turn.
    /// let ahead = BodyState { position: Point::new(0.1, 0.0), velocity: Vector::zeros() };
    /// let c = tracker.command(ahead, facing_x);
    /// assert!((c.forward_m_per_s - 0.3).abs() < 1e-12 && c.turn_rad_per_s == 0.0);
    /// // Behind: back up.
    /// let behind = BodyState { position: Point::new(-0.1, 0.0), velocity: Vector::zeros() };
    /// assert!(tracker.command(behind, facing_x).forward_m_per_s < 0.0);
    /// // To the left: turn left, barely moving.
    /// let left = BodyState { position: Point::new(0.0, 0.1), velocity: Vector::zeros() };
    /// let c = tracker.command(left, facing_x);
    /// assert!(c.turn_rad_per_s > 0.0 && c.forward_m_per_s.abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn command(&self, reference: BodyState, pose: UnicyclePose) -> UnicycleCommand {
        let wanted: Vector = reference.velocity + self.tracking_gain_per_s * (reference.position - pose.position);
        let speed = wanted.norm();
        if !(speed.is_finite() && pose.heading_rad.is_finite()) || speed < STILL_M_PER_S {
            return UnicycleCommand::STOP;
        }
        let error = wrap(wanted.y.atan2(wanted.x) - pose.heading_rad);
        // Backing up is the shorter turn when the wanted direction is behind.
        let steer = if error.abs() > std::f64::consts::FRAC_PI_2 { wrap(error - std::f64::consts::PI) } else { error };
        let forward = speed * error.cos();
        let max_v = self.max_speed_m_per_s;
        let max_w = self.max_turn_rad_per_s;
        UnicycleCommand {
            forward_m_per_s: forward.clamp(-max_v, max_v),
            turn_rad_per_s: (self.turn_gain_per_s * steer).clamp(-max_w, max_w),
        }
    }
}

/// One round's planned motion: body states `dt_s` apart from `start_s` (a clock of the
/// driver's choosing, seconds).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// When the plan starts.
    pub start_s: f64,
    /// Time between states.
    pub dt_s: f64,
    /// The state at the start.
    pub from: BodyState,
    /// The states at `start_s + (k + 1) dt_s`.
    pub path: Vec<BodyState>,
}

impl Plan {
    /// Where the plan is at `t_s`: between two states, the straight line between them
    /// (positions and velocities); before the start, the start; after the end, the last
    /// position at rest.
    #[must_use]
    pub fn reference_at(&self, t_s: f64) -> BodyState {
        let elapsed = (t_s - self.start_s) / self.dt_s;
        if !elapsed.is_finite() || elapsed <= 0.0 {
            return self.from;
        }
        let k = elapsed.floor() as usize;
        if k >= self.path.len() {
            let last = self.path.last().copied().unwrap_or(self.from);
            return BodyState { position: last.position, velocity: Vector::zeros() };
        }
        let a = if k == 0 { self.from } else { self.path[k - 1] };
        let b = self.path[k];
        let f = elapsed - k as f64;
        BodyState {
            position: a.position + f * (b.position - a.position),
            velocity: a.velocity + f * (b.velocity - a.velocity),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(x: f64, y: f64, vx: f64, vy: f64) -> BodyState {
        BodyState { position: Point::new(x, y), velocity: Vector::new(vx, vy) }
    }

    /// Integrates a unicycle under the tracker following `plan` for `seconds`.
    fn follow(plan: &Plan, mut pose: UnicyclePose, seconds: f64) -> UnicyclePose {
        let tracker = UnicycleTracker::default();
        let dt = 0.01;
        let steps = (seconds / dt).round() as usize;
        for k in 0..steps {
            let t = plan.start_s + k as f64 * dt;
            let c = tracker.command(plan.reference_at(t), pose);
            pose.position += dt * c.forward_m_per_s * Vector::new(pose.heading_rad.cos(), pose.heading_rad.sin());
            pose.heading_rad += dt * c.turn_rad_per_s;
        }
        pose
    }

    #[test]
    fn the_reference_runs_along_the_plan_and_rests_at_its_end() {
        let plan = Plan {
            start_s: 10.0,
            dt_s: 0.1,
            from: state(0.0, 0.0, 1.0, 0.0),
            path: vec![state(0.1, 0.0, 1.0, 0.0), state(0.2, 0.0, 0.0, 0.0)],
        };
        assert_eq!(plan.reference_at(9.0), plan.from);
        let mid = plan.reference_at(10.05);
        assert!((mid.position.x - 0.05).abs() < 1e-12 && (mid.velocity.x - 1.0).abs() < 1e-12);
        let late = plan.reference_at(10.15);
        assert!((late.position.x - 0.15).abs() < 1e-12 && (late.velocity.x - 0.5).abs() < 1e-12);
        assert_eq!(plan.reference_at(11.0), state(0.2, 0.0, 0.0, 0.0));
        assert_eq!(plan.reference_at(f64::NAN), plan.from);
    }

    #[test]
    fn a_robot_facing_away_reaches_a_point_and_stops_on_it() {
        // A point 0.3 m up and to the side, the robot facing the other way.
        let target = state(0.6, 0.7, 0.0, 0.0);
        let plan = Plan { start_s: 0.0, dt_s: 0.05, from: target, path: vec![target] };
        let start = UnicyclePose { position: Point::new(0.4, 0.4), heading_rad: -2.5 };
        let end = follow(&plan, start, 8.0);
        assert!((end.position - target.position).norm() < 1e-3, "{end:?}");
        let still = UnicycleTracker::default().command(plan.reference_at(8.0), end);
        assert!(still.forward_m_per_s.abs() < 1e-2, "{still:?}");
    }

    #[test]
    fn commands_stay_within_the_limits_and_bad_input_stands_still() {
        let tracker = UnicycleTracker::default();
        let pose = UnicyclePose { position: Point::new(0.0, 0.0), heading_rad: 0.3 };
        for reference in [state(5.0, 3.0, 9.0, -9.0), state(-5.0, 0.1, 0.0, 0.0), state(0.0, -4.0, 0.0, 0.0)] {
            let c = tracker.command(reference, pose);
            assert!(c.forward_m_per_s.abs() <= tracker.max_speed_m_per_s, "{c:?}");
            assert!(c.turn_rad_per_s.abs() <= tracker.max_turn_rad_per_s, "{c:?}");
        }
        let nan = UnicyclePose { position: Point::new(f64::NAN, 0.0), heading_rad: 0.0 };
        assert_eq!(tracker.command(state(1.0, 1.0, 0.0, 0.0), nan), UnicycleCommand::STOP);
        let no_heading = UnicyclePose { position: Point::new(0.0, 0.0), heading_rad: f64::INFINITY };
        assert_eq!(tracker.command(state(1.0, 1.0, 0.0, 0.0), no_heading), UnicycleCommand::STOP);
    }

    #[test]
    fn validation_names_the_bad_value() {
        let bad = UnicycleTracker { turn_gain_per_s: 0.0, ..UnicycleTracker::default() };
        assert!(bad.validate().is_err_and(|e| e.key == "turn-gain-per-s"));
        assert!(UnicycleTracker::default().validate().is_ok());
    }
}

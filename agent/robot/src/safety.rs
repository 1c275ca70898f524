//! Collision safety for robots of a size: the buffered Voronoi cell.
//!
//! A point robot of the paper may come arbitrarily close to another. A robot of radius
//! `r` that retargets inside its cell shrunk by `r` (every bisector moved toward it by
//! `r`, [`crate::geometry::buffered_voronoi_cell`]) keeps clear of every neighbour that
//! does the same with the same poses: the two shrunk cells are `2 r` apart. Under async
//! the poses are stale, and a neighbour may have moved since it sent one; the buffer then
//! adds that distance, the neighbour's speed bound times the pose's age.

/// The buffer of a robot's cell: `robot-radius-m = 0.05` with `buffered-cells = true` in
/// the parameters (`robot::config::Parameters`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct CellBuffer {
    /// The robots' radius, metres (every robot of the swarm the same).
    pub robot_radius_m: f64,
}

impl CellBuffer {
    /// Checks the radius.
    ///
    /// # Errors
    /// A description when the radius is not positive and finite.
    pub fn validate(&self) -> Result<(), crate::InvalidValue> {
        if self.robot_radius_m.is_finite() && self.robot_radius_m > 0.0 {
            Ok(())
        } else {
            Err(crate::InvalidValue::new(
                "robot-radius-m",
                format!("must be positive and finite, got {}", self.robot_radius_m),
            ))
        }
    }

    /// The margin against a neighbour whose pose is `age_s` old and who moves at most
    /// `speed_m_per_s`: the robot radius plus the distance it may have covered since.
    ///
    /// ```
    /// use robot::safety::CellBuffer;
    /// let b = CellBuffer { robot_radius_m: 0.05 };
    /// assert!((b.margin(0.2, 0.5) - 0.15).abs() < 1e-15);
    /// assert_eq!(b.margin(-1.0, 0.5), 0.05); // a pose from the future is fresh
    /// ```
    pub fn margin(&self, age_s: f64, speed_m_per_s: f64) -> f64 {
        let moved = age_s.max(0.0) * speed_m_per_s.max(0.0);
        self.robot_radius_m + if moved.is_finite() { moved } else { 0.0 }
    }
}

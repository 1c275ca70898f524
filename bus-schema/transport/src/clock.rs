//! The process clocks every runtime shares: a monotonic clock for deadlines and pacing,
//! and the wall clock that stamps `timestamp_ns` on the wire (nanoseconds since the Unix
//! epoch). The one place outside tests that reads them (root `clippy.toml` forbids it
//! elsewhere); pure code takes time as an argument.
#![allow(clippy::disallowed_methods)]

use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// Monotonic seconds since the clock was started.
#[derive(Debug, Clone, Copy)]
pub struct Monotonic(Instant);

impl Monotonic {
    /// A clock that reads 0 now.
    pub fn start() -> Self {
        Self(Instant::now())
    }

    /// Seconds since [`Monotonic::start`].
    pub fn now_s(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// Wall clock as the wire's `timestamp_ns`: nanoseconds since the Unix epoch (0 if the
/// clock is before it, `u64::MAX` past the year 2554).
pub fn unix_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

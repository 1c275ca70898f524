//! `builtin_interfaces`: time stamps and durations.

ros_message! {
    /// A point in time: `sec` seconds plus `nanosec` nanoseconds since the clock's epoch
    /// (the Unix epoch for the system clock).
    #[derive(Default, Copy, Eq, Hash)]
    "builtin_interfaces/msg/Time" => pub struct Time {
        /// Whole seconds, s.
        pub sec: i32,
        /// Nanoseconds past `sec`, ns, in `0..1_000_000_000`.
        pub nanosec: u32,
    }
}

ros_message! {
    /// A span of time: `sec` seconds plus `nanosec` nanoseconds.
    #[derive(Default, Copy, Eq, Hash)]
    "builtin_interfaces/msg/Duration" => pub struct Duration {
        /// Whole seconds, s.
        pub sec: i32,
        /// Nanoseconds past `sec`, ns, in `0..1_000_000_000`.
        pub nanosec: u32,
    }
}

impl Time {
    /// The time `ns` nanoseconds after the epoch (negative: before it).
    ///
    /// ```
    /// use ros2_wire::msgs::builtin_interfaces::Time;
    /// assert_eq!(Time::from_nanos(1_500_000_002), Time { sec: 1, nanosec: 500_000_002 });
    /// assert_eq!(Time::from_nanos(-1), Time { sec: -1, nanosec: 999_999_999 });
    /// ```
    ///
    /// Seconds outside the `i32` range saturate to `i32::MIN` or `i32::MAX`.
    pub fn from_nanos(ns: i64) -> Self {
        let (sec, nanosec) = split_nanos(ns);
        Self { sec, nanosec }
    }

    /// Nanoseconds since the epoch.
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

impl Duration {
    /// A duration of `ns` nanoseconds; seconds saturate to the `i32` range.
    pub fn from_nanos(ns: i64) -> Self {
        let (sec, nanosec) = split_nanos(ns);
        Self { sec, nanosec }
    }

    /// The duration in nanoseconds.
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// Floor-divides `ns` into whole seconds (saturated to `i32`) and the non-negative rest.
fn split_nanos(ns: i64) -> (i32, u32) {
    let sec = ns.div_euclid(1_000_000_000);
    // rem_euclid of a positive divisor is in 0..1e9, which fits a u32.
    let nanosec = ns.rem_euclid(1_000_000_000) as u32;
    match i32::try_from(sec) {
        Ok(sec) => (sec, nanosec),
        Err(_) if sec < 0 => (i32::MIN, 0),
        Err(_) => (i32::MAX, 999_999_999),
    }
}

//! What the process tests of this crate share beyond `test-support` (the binaries,
//! children that die with a failing test, waiting for a router): the several-host setup.
// Deadlines read the clock; the waits are on conditions (a child's exit, a port).
#![allow(clippy::disallowed_methods, dead_code, unused_imports)]

pub mod netns;

pub use test_support::{Proc, bin, wait_for_listener};

//! `sim-harness scenarios`: the shipped presets.

use anyhow::Context;
use harness::scenario::{PRESETS, Scenario};

/// Lists the presets with their one-line descriptions.
pub fn run() -> anyhow::Result<()> {
    for (name, text) in PRESETS {
        let s = Scenario::from_str(text).with_context(|| format!("preset {name}"))?;
        println!("{name:<20} {}", s.file.description);
    }
    Ok(())
}

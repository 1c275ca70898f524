//! `sim-harness estimate`: a light estimate, JSON on stdin, JSON on stdout.

/// Reads the readings from stdin and prints the estimate.
pub fn run() -> anyhow::Result<()> {
    println!("{}", harness::tools::estimate_json(&super::stdin()?)?);
    Ok(())
}

//! `sim-harness cells`: cells, masses and centroids, JSON on stdin, JSON on stdout.

/// Reads the sites from stdin and prints their cells.
pub fn run() -> anyhow::Result<()> {
    println!("{}", harness::tools::cells_json(&super::stdin()?)?);
    Ok(())
}

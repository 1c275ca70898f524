//! Sync against async: the same scenario and seeds in both modes, side by side.

use serde::Serialize;

use crate::report::Summary;
use crate::scenario::{Scenario, ScenarioFile};
use crate::sim::{Mode, Simulation, simulate};

/// One mode's figures, averaged over the seeds.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct ModeFigures {
    /// `sync` or `async`.
    pub mode: Mode,
    /// Runs that converged (every robot within tolerance of its centroid at a retarget).
    pub converged_runs: usize,
    /// Mean convergence time over the runs that converged, seconds.
    pub mean_converged_at_s: Option<f64>,
    /// Mean final coverage cost H.
    pub mean_final_cost_h: f64,
    /// Smallest and largest max-centroid-residual over the last quarter, over all runs, m.
    pub residual_band_m: [f64; 2],
    /// Mean tracking error, metres.
    pub mean_tracking_error: f64,
    /// Smallest pair distance over all runs, metres.
    pub min_pair_distance: f64,
    /// Contacts summed over the runs (robots of a radius only).
    pub contacts: Option<u64>,
    /// Mean messages per run.
    pub mean_messages: f64,
    /// Mean bytes per run.
    pub mean_bytes: f64,
}

/// `compare.json`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Comparison {
    /// Scenario name.
    pub scenario: String,
    /// Seeds run.
    pub seeds: Vec<u64>,
    /// Sync figures.
    pub sync: ModeFigures,
    /// Async figures.
    pub r#async: ModeFigures,
    /// Every run's summary.
    pub runs: Vec<Summary>,
}

/// Runs `file` with each seed in both modes, in-process. Returns the comparison and, for
/// plotting, the first seed's simulations (sync, async).
///
/// # Errors
/// Scenario validation or simulation errors.
pub fn compare(file: &ScenarioFile, seeds: &[u64]) -> anyhow::Result<(Comparison, Simulation, Simulation)> {
    compare_with(file, seeds, |scenario, mode| {
        let sim = simulate(scenario, mode)?;
        Ok((Summary::of(scenario, mode, &sim, 0.0), sim))
    })
}

/// [`compare`] with each run made by `run` (a multi-process run, say), which returns its
/// summary and its records.
///
/// # Errors
/// Scenario validation errors and whatever `run` returns.
pub fn compare_with(
    file: &ScenarioFile,
    seeds: &[u64],
    mut run: impl FnMut(&Scenario, Mode) -> anyhow::Result<(Summary, Simulation)>,
) -> anyhow::Result<(Comparison, Simulation, Simulation)> {
    let mut runs = Vec::new();
    let mut first: Option<(Simulation, Simulation)> = None;
    for &seed in seeds {
        let scenario = Scenario::from_file(ScenarioFile { seed, ..file.clone() })?;
        let (sync_summary, sync) = run(&scenario, Mode::Sync)?;
        let (async_summary, asynchronous) = run(&scenario, Mode::Async)?;
        runs.push(sync_summary);
        runs.push(async_summary);
        first.get_or_insert((sync, asynchronous));
    }
    let (sync, asynchronous) = first.ok_or_else(|| anyhow::anyhow!("no seeds"))?;
    let figures = |mode: Mode| {
        let of_mode: Vec<&Summary> = runs.iter().filter(|r| r.mode == mode).collect();
        let n = of_mode.len().max(1) as f64;
        let converged: Vec<f64> = of_mode.iter().filter_map(|r| r.converged_at_s).collect();
        ModeFigures {
            mode,
            converged_runs: converged.len(),
            mean_converged_at_s: (!converged.is_empty())
                .then(|| converged.iter().sum::<f64>() / converged.len() as f64),
            mean_final_cost_h: of_mode.iter().map(|r| r.final_cost_h).sum::<f64>() / n,
            residual_band_m: [
                of_mode.iter().map(|r| r.residual_band_m[0]).fold(f64::INFINITY, f64::min),
                of_mode.iter().map(|r| r.residual_band_m[1]).fold(f64::NEG_INFINITY, f64::max),
            ],
            mean_tracking_error: of_mode.iter().map(|r| r.mean_tracking_error).sum::<f64>() / n,
            min_pair_distance: of_mode.iter().map(|r| r.min_pair_distance).fold(f64::INFINITY, f64::min),
            contacts: of_mode.iter().map(|r| r.contacts).sum(),
            mean_messages: of_mode.iter().map(|r| r.messages_sent as f64).sum::<f64>() / n,
            mean_bytes: of_mode.iter().map(|r| r.bytes_sent as f64).sum::<f64>() / n,
        }
    };
    let comparison = Comparison {
        scenario: file.name.clone(),
        seeds: seeds.to_vec(),
        sync: figures(Mode::Sync),
        r#async: figures(Mode::Async),
        runs,
    };
    Ok((comparison, sync, asynchronous))
}

impl Comparison {
    /// The side-by-side table.
    pub fn table(&self) -> String {
        let opt = |v: Option<f64>| v.map_or("never".to_string(), |t| format!("{t:.2} s"));
        let contacts = |c: Option<u64>| c.map_or("-".to_string(), |c| c.to_string());
        let rows: [(&str, String, String); 9] = [
            (
                "converged runs",
                format!("{}/{}", self.sync.converged_runs, self.seeds.len()),
                format!("{}/{}", self.r#async.converged_runs, self.seeds.len()),
            ),
            ("mean convergence time", opt(self.sync.mean_converged_at_s), opt(self.r#async.mean_converged_at_s)),
            (
                "mean final cost H",
                format!("{:.4e}", self.sync.mean_final_cost_h),
                format!("{:.4e}", self.r#async.mean_final_cost_h),
            ),
            (
                "centroid residual band (last 1/4)",
                format!("{:.2e}..{:.2e} m", self.sync.residual_band_m[0], self.sync.residual_band_m[1]),
                format!("{:.2e}..{:.2e} m", self.r#async.residual_band_m[0], self.r#async.residual_band_m[1]),
            ),
            (
                "mean tracking error",
                format!("{:.4} m", self.sync.mean_tracking_error),
                format!("{:.4} m", self.r#async.mean_tracking_error),
            ),
            (
                "min pair distance",
                format!("{:.4} m", self.sync.min_pair_distance),
                format!("{:.4} m", self.r#async.min_pair_distance),
            ),
            ("contacts (all runs)", contacts(self.sync.contacts), contacts(self.r#async.contacts)),
            (
                "messages per run",
                format!("{:.0}", self.sync.mean_messages),
                format!("{:.0}", self.r#async.mean_messages),
            ),
            ("bytes per run", format!("{:.0}", self.sync.mean_bytes), format!("{:.0}", self.r#async.mean_bytes)),
        ];
        let mut s = format!("{} (seeds {:?})\n", self.scenario, self.seeds);
        s += &format!("| {:<34} | {:>22} | {:>22} |\n|{:-<36}|{:-<24}|{:-<24}|\n", "", "sync", "async", "", "", "");
        for (name, a, b) in rows {
            s += &format!("| {name:<34} | {a:>22} | {b:>22} |\n");
        }
        s
    }
}

//! Run records: `summary.json`, the per-step trace and per-round metrics as CSV, all
//! written atomically (a temporary file in the same folder, then a rename).

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use serde::Serialize;

use crate::scenario::Scenario;
use crate::sim::{Mode, Simulation};

/// `summary.json`: the fields other tools rely on, plus a few more.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// `sync` or `async`.
    pub mode: Mode,
    /// `mem` for in-process runs, `ipc` or `zenoh` for multi-process ones.
    pub transport: String,
    /// Number of robots.
    pub robots: usize,
    /// Number of static sensors.
    pub sensors: usize,
    /// The scenario's seed.
    pub seed: u64,
    /// Simulated duration, seconds.
    pub duration_s: f64,
    /// The time from which every robot stayed within tolerance of its centroid to the end
    /// of the run (its last entry into tolerance); null if it ended out of tolerance.
    pub converged_at_s: Option<f64>,
    /// The tolerance used for `converged_at_s`, metres: a robot is within it when this
    /// close to its centroid and within a fifth of its cell's size
    /// ([`crate::scenario::Scenario::tolerance_in`]).
    pub convergence_tolerance: f64,
    /// Final positions by robot id.
    pub final_positions: Vec<[f64; 2]>,
    /// Robots never heard (a joiner that never started before the run ended): their
    /// `final_positions` entry is their scenario start, not a position reached.
    pub never_started: Vec<u32>,
    /// The true light at the end.
    pub light_true_final: [f64; 2],
    /// Robot 0's estimate at the end (null if none).
    pub light_estimate_final: Option<[f64; 2]>,
    /// Coverage cost H (eq. 3) at the last retarget.
    #[serde(deserialize_with = "nan_if_null")]
    pub final_cost_h: f64,
    /// Largest robot-to-centroid distance at the last retarget, metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub final_max_centroid_residual: f64,
    /// Largest robot-to-centroid distance over the robot's own tolerance at the last
    /// retarget (below 1: every robot within tolerance).
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub final_max_residual_over_tolerance: f64,
    /// Smallest and largest max-centroid-residual over the last quarter of the run,
    /// metres: async coverage settles in a band around a CVT, not exactly on one.
    #[serde(deserialize_with = "nan_if_null_pair")]
    pub residual_band_m: [f64; 2],
    /// Retargets at which H rose by more than 1e-9 relative (0 expected for a static light).
    pub cost_h_increases: u32,
    /// Smallest distance between two robots over the run, metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub min_pair_distance: f64,
    /// The robots' radius (`robot-radius-m`), metres, if they have one.
    pub robot_radius_m: Option<f64>,
    /// Whether they retargeted in buffered cells.
    pub buffered_cells: bool,
    /// Times two robots came closer than twice the radius (null for point robots).
    pub contacts: Option<u64>,
    /// Time mean of |mean robot position - true light|, metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub mean_tracking_error: f64,
    /// Messages broadcast.
    pub messages_sent: u64,
    /// Bytes broadcast (encoded frames).
    pub bytes_sent: u64,
    /// Input refused by the agent cores, summed.
    pub rejections: robot::core::Rejections,
    /// Messages refused by the robots' trust screens (and, in multi-process runs, the
    /// observer's), summed by kind.
    pub refusals: robot::node::screen::Refusals,
    /// Frames the agents' buses dropped undecoded (multi-process runs).
    pub malformed_frames: u64,
    /// Frames the agents' buses dropped for carrying another topic's message, such as a
    /// pose claiming another robot's id (multi-process runs).
    pub misrouted_frames: u64,
    /// Which rows `trace.csv` and `run.mcap` hold ([`crate::sim::TracePlan`]; summaries
    /// written before it read as every step of every robot).
    #[serde(default)]
    pub trace: crate::sim::TracePlan,
    /// Wall-clock time of the run, seconds.
    pub wall_time_s: f64,
    /// True when the run was interrupted and the records stop early.
    pub partial: bool,
}

/// JSON has no NaN or infinity: serde_json writes them as `null` (a run without a
/// retarget has no final cost), and this reads `null` back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// NaN, for figures an older summary lacks.
fn nan() -> f64 {
    f64::NAN
}

/// [`nan_if_null`] for a pair.
fn nan_if_null_pair<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let pair = <[Option<f64>; 2] as serde::Deserialize>::deserialize(d)?;
    Ok(pair.map(|v| v.unwrap_or(f64::NAN)))
}

impl Summary {
    /// The summary of an in-process simulation.
    pub fn of(scenario: &Scenario, mode: Mode, sim: &Simulation, wall_time_s: f64) -> Self {
        let last = sim.rounds.last();
        let cost_h_increases =
            sim.rounds.windows(2).filter(|w| w[1].cost_h > w[0].cost_h * (1.0 + 1e-9)).count() as u32;
        let tail = &sim.rounds[sim.rounds.len() - sim.rounds.len().div_ceil(4)..];
        let residual_band_m = [
            tail.iter().map(|r| r.max_centroid_residual).fold(f64::INFINITY, f64::min),
            tail.iter().map(|r| r.max_centroid_residual).fold(f64::NEG_INFINITY, f64::max),
        ];
        Self {
            scenario: scenario.file.name.clone(),
            mode,
            transport: "mem".into(),
            robots: scenario.robots.len(),
            sensors: scenario.sensors.len(),
            seed: scenario.file.seed,
            duration_s: scenario.file.duration_s,
            converged_at_s: sim.converged_at_s,
            convergence_tolerance: scenario.file.convergence_tolerance,
            final_positions: sim.final_positions.iter().map(|p| [p.x, p.y]).collect(),
            never_started: sim.never_started.clone(),
            light_true_final: [sim.light_true_final.x, sim.light_true_final.y],
            light_estimate_final: sim.light_estimate_final.map(|p| [p.x, p.y]),
            final_cost_h: last.map_or(f64::NAN, |r| r.cost_h),
            final_max_centroid_residual: last.map_or(f64::NAN, |r| r.max_centroid_residual),
            final_max_residual_over_tolerance: last.map_or(f64::NAN, |r| r.max_residual_over_tolerance),
            residual_band_m,
            cost_h_increases,
            min_pair_distance: sim.min_pair_distance,
            robot_radius_m: scenario.file.parameters.robot_radius_m,
            buffered_cells: scenario.file.parameters.buffered_cells,
            contacts: sim.contacts,
            mean_tracking_error: sim.mean_tracking_error,
            messages_sent: sim.messages_sent,
            bytes_sent: sim.bytes_sent,
            rejections: sim.rejections,
            refusals: sim.refusals,
            malformed_frames: 0,
            misrouted_frames: 0,
            trace: sim.trace,
            wall_time_s,
            partial: false,
        }
    }

    /// A few lines for a person.
    pub fn human(&self) -> String {
        let fmt_pt = |p: &[f64; 2]| format!("({:.4}, {:.4})", p[0], p[1]);
        let mut s = format!(
            "scenario {} | mode {:?} | transport {} | {} robots, {} sensors, seed {}\n",
            self.scenario, self.mode, self.transport, self.robots, self.sensors, self.seed
        );
        s += &format!(
            "light {} estimated {}\n",
            fmt_pt(&self.light_true_final),
            self.light_estimate_final.as_ref().map_or("none".into(), fmt_pt)
        );
        s += &match self.converged_at_s {
            Some(t) => {
                format!(
                    "converged (every robot within {} m and a fifth of its cell's size of its centroid) at {t:.2} s\n",
                    self.convergence_tolerance
                )
            }
            None => {
                format!(
                    "not converged within {} s (tolerance {} m and a fifth of a cell; the last round's worst robot at {:.2} times its tolerance)\n",
                    self.duration_s, self.convergence_tolerance, self.final_max_residual_over_tolerance
                )
            }
        };
        s += &format!(
            "final H {:.6e} ({} increases) | final max centroid residual {:.2e} m (last quarter {:.2e} to {:.2e} m)\nmin pair distance {:.4} m | mean tracking error {:.4} m\n",
            self.final_cost_h,
            self.cost_h_increases,
            self.final_max_centroid_residual,
            self.residual_band_m[0],
            self.residual_band_m[1],
            self.min_pair_distance,
            self.mean_tracking_error
        );
        if let (Some(r), Some(c)) = (self.robot_radius_m, self.contacts) {
            let cells = if self.buffered_cells { "buffered cells" } else { "plain cells" };
            s += &format!("contacts (robots of radius {r} m, {cells}) {c}\n");
        }
        if self.robots <= 16 {
            s +=
                &format!("final positions {}\n", self.final_positions.iter().map(fmt_pt).collect::<Vec<_>>().join(" "));
        }
        if !self.never_started.is_empty() {
            s += &format!("never started (final positions are their starts): robots {:?}\n", self.never_started);
        }
        s += &format!(
            "{} messages, {} bytes | wall time {:.3} s",
            self.messages_sent, self.bytes_sent, self.wall_time_s
        );
        s
    }
}

/// Writes `bytes` to `path` atomically: a temporary sibling, flushed, then renamed.
///
/// # Errors
/// I/O errors with the path in their context.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
    tmp.write_all(bytes).with_context(|| format!("writing {}", path.display()))?;
    tmp.as_file().sync_all().with_context(|| format!("syncing {}", path.display()))?;
    // Records are for reading and sharing: rw-r--r-- rather than the temporary's rw-------.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .with_context(|| format!("setting the mode of {}", path.display()))?;
    }
    tmp.persist(path).with_context(|| format!("renaming into {}", path.display()))?;
    Ok(())
}

/// Serialises rows as CSV with a header.
///
/// # Errors
/// Serialisation errors.
pub fn csv_bytes<T: Serialize>(rows: &[T]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    w.into_inner().context("finishing CSV")
}

/// Writes `summary.json`, `trace.csv` (the rows the run's [`crate::sim::TracePlan`]
/// kept) and `rounds.csv` into `dir` (created if needed).
///
/// # Errors
/// I/O and serialisation errors, with the path.
pub fn write_run(dir: &Path, summary: &Summary, sim: &Simulation) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    write_atomically(&dir.join("summary.json"), &serde_json::to_vec_pretty(summary)?)?;
    write_atomically(&dir.join("trace.csv"), &csv_bytes(&sim.steps)?)?;
    write_atomically(&dir.join("rounds.csv"), &csv_bytes(&sim.rounds)?)?;
    Ok(())
}

/// Writes a run's records ([`write_run`]), its plots ([`crate::plot::write_plots`]) and
/// an `index.html` that shows them together.
///
/// # Errors
/// I/O, serialisation and drawing errors, with the path.
pub fn write_report(dir: &Path, scenario: &Scenario, summary: &Summary, sim: &Simulation) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    // The files are independent: written side by side (a large run's recording takes as
    // long as the rest together).
    let (recorded, (written, figures)) = rayon::join(
        || crate::recording::write_run_mcap(dir, scenario, summary, sim),
        || rayon::join(|| write_run(dir, summary, sim), || crate::plot::write_plots(dir, scenario, sim)),
    );
    recorded?;
    written?;
    let figures = figures?;
    let mode = summary.mode.as_str();
    let title = format!("{} ({mode}, {})", summary.scenario, summary.transport);
    let run = crate::page::player_run(mode, scenario, sim);
    let files = ["summary.json", "trace.csv", "rounds.csv", crate::recording::FILE];
    crate::page::write_player_index(dir, &title, &[run], &summary.human(), &files, &figures)
}

/// Writes `index.html` into `dir`: a title, a text block (a summary or a table), each
/// figure as its PNG linking to its SVG, and links to the record files.
///
/// # Errors
/// I/O errors.
pub fn write_index(dir: &Path, title: &str, text: &str, figures: &[&str], files: &[&str]) -> anyhow::Result<()> {
    let mut html = String::from("<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    html += &format!("<title>{}</title>\n", escape_html(title));
    html += "<style>body{font-family:sans-serif;margin:2em;max-width:1300px}pre{background:#f4f4f4;padding:1em;overflow-x:auto}img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}</style>\n";
    html += "</head>\n<body>\n";
    html += &format!("<h1>{}</h1>\n<pre>{}</pre>\n", escape_html(title), escape_html(text));
    for name in figures {
        let name = escape_html(name);
        html += &format!("<h2>{name}</h2>\n<a href=\"{name}.svg\"><img src=\"{name}.png\" alt=\"{name}\"></a>\n");
    }
    if !files.is_empty() {
        html += "<h2>records</h2>\n<ul>\n";
        for f in files {
            let f = escape_html(f);
            html += &format!("<li><a href=\"{f}\">{f}</a></li>\n");
        }
        html += "</ul>\n";
    }
    html += "</body>\n</html>\n";
    write_atomically(&dir.join("index.html"), html.as_bytes())
}

fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run stopped before its first retarget has no final cost or residual: NaN, which
    /// JSON writes as null and which must read back.
    #[test]
    fn the_summary_of_a_run_without_a_retarget_reads_back() {
        let scenario = Scenario::load("paper").unwrap();
        let sim = Simulation { min_pair_distance: f64::INFINITY, ..Simulation::default() };
        let summary = Summary::of(&scenario, Mode::Sync, &sim, 0.0);
        let text = serde_json::to_string(&summary).unwrap();
        assert!(text.contains("\"final_cost_h\":null"), "{text}");
        let back: Summary = serde_json::from_str(&text).unwrap();
        assert!(back.final_cost_h.is_nan() && back.residual_band_m.iter().all(|v| v.is_nan()));
        assert!(back.min_pair_distance.is_nan(), "no pair: null, read as NaN");
        assert_eq!((back.robots, back.scenario), (summary.robots, summary.scenario));
    }
}

//! A run's `index.html`: the run player ([`run_player`]) fed from the run's records, with
//! the summary and links to the records and plots below it. `compare` puts both modes
//! on one page and one clock.
//!
//! One frame per retarget: the robots where the trace has them at that instant, their
//! targets, and their Voronoi cells when the run recorded them (runs of up to
//! [`crate::sim::CELLS_RECORDED_UP_TO`] robots; a multi-process run's cells are rebuilt
//! from the poses the observer recorded).

use std::collections::BTreeMap;
use std::path::Path;

use run_player::{Frame, Notes, PlayerRun, RobotFrame, Scale, Series};

use crate::report::write_atomically;
use crate::scenario::Scenario;
use crate::sim::Simulation;

use crate::sim::instant_ns as key;

/// The player's view of one run.
#[must_use]
pub fn player_run(label: &str, scenario: &Scenario, sim: &Simulation) -> PlayerRun {
    let mut cells: BTreeMap<(u64, u32), &crate::sim::CellRecord> = BTreeMap::new();
    for c in &sim.cells {
        cells.insert((key(c.t_s), c.robot), c);
    }
    let mut robots_at: BTreeMap<u64, Vec<RobotFrame>> = sim
        .steps_at_retargets()
        .into_iter()
        .map(|(k, steps)| {
            let robots = steps
                .into_iter()
                .map(|s| {
                    let cell = cells.get(&(k, s.robot));
                    // A rebuilt async record knows no target (NaN): the page shows the position.
                    let target = if s.target_x.is_finite() && s.target_y.is_finite() {
                        [s.target_x, s.target_y]
                    } else {
                        [s.x, s.y]
                    };
                    RobotFrame {
                        id: s.robot,
                        position_m: [s.x, s.y],
                        target_m: cell.map_or(target, |c| [c.target.x, c.target.y]),
                        cell_m: cell.map_or_else(Vec::new, |c| c.cell.iter().map(|p| [p.x, p.y]).collect()),
                    }
                })
                .collect();
            (k, robots)
        })
        .collect();
    let frames = sim
        .rounds
        .iter()
        .map(|r| {
            let robots = robots_at.remove(&key(r.t_s)).unwrap_or_default();
            let estimate =
                (r.estimate_x.is_finite() && r.estimate_y.is_finite()).then_some([r.estimate_x, r.estimate_y]);
            Frame { t_s: r.t_s, robots, light_m: [r.light_x, r.light_y], estimate_m: estimate }
        })
        .collect();
    let series = |name: &str, unit: &str, scale, value: fn(&crate::sim::RoundRecord) -> f64| Series {
        name: name.into(),
        unit: unit.into(),
        points: sim.rounds.iter().map(|r| [r.t_s, value(r)]).collect(),
        scale,
    };
    PlayerRun {
        label: label.into(),
        region_m: scenario.file.parameters.region,
        sensors_m: scenario.sensors.iter().map(|q| [q.x, q.y]).collect(),
        frames,
        metrics: vec![
            series("coverage cost H", "", Scale::Log, |r| r.cost_h),
            series("largest centroid residual", "m", Scale::Log, |r| r.max_centroid_residual),
            series("tracking error", "m", Scale::Linear, |r| r.tracking_error),
        ],
    }
}

/// Writes `dir/index.html`: the player for `runs`, then `text` and links to `files`
/// (records) and to each of `figures` (plots, as `<name>.svg` and `<name>.png`).
///
/// # Errors
/// A run the player refuses (non-finite coordinates, time going back) and I/O errors.
pub fn write_player_index(
    dir: &Path,
    title: &str,
    runs: &[PlayerRun],
    text: &str,
    files: &[&str],
    figures: &[&str],
) -> anyhow::Result<()> {
    let links = files
        .iter()
        .map(|f| ((*f).to_owned(), (*f).to_owned()))
        .chain(figures.iter().flat_map(|f| {
            ["svg", "png"].map(|ext| (format!("plot {f} ({})", ext.to_uppercase()), format!("{f}.{ext}")))
        }))
        .collect();
    let html = run_player::render_page(title, runs, &Notes { text: text.to_owned(), links })?;
    write_atomically(&dir.join("index.html"), html.as_bytes())
}

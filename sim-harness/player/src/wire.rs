//! The compact JSON the page reads, and the checks that make it drawable.
//!
//! Coordinates become integers on a grid of [`QUANTUM_OF_SIDE`] times the region's longer
//! side (10 µm in a 1 m region), counted from the region's `(x_min, y_min)` corner: `x =
//! x_min + ix * q`. A robot's target and cell vertices are stored as offsets from its own
//! quantised position, which keeps their integers short; the decoded vertices land on the
//! same grid as absolute ones, so neighbouring cells that share a vertex still share it
//! exactly. Frames are column arrays, not objects per robot:
//!
//! ```text
//! { "version": 1, "runs": [ {
//!     "label": "sync", "region": [x_min, y_min, x_max, y_max], "q": 1e-5,
//!     "sensors": [ix, iy, ...],
//!     "t": [t_s, ...],                       one per frame
//!     "light": [ix, iy, ...],                one pair per frame
//!     "estimate": [ix, iy | null, null, ...], one pair per frame
//!     "frames": [ { "id": [id, ...], "p": [ix, iy, ...],
//!                   "g": [dx, dy, ...],      target minus position
//!                   "c": [n, dx, dy, ..., n, ...] } ],  n vertices each, minus position
//!     "metrics": [ { "name": "H", "unit": "", "scale": "log", "p": [t, v, ...] } ]
//! } ] }
//! ```
//!
//! Times keep nanosecond resolution and metric values six significant digits; a
//! non-finite metric value becomes `null` (a gap).

use std::collections::HashSet;

use serde::Serialize;

use crate::run::{PlayerRun, Scale};

/// The coordinate grid as a fraction of the region's longer side.
pub const QUANTUM_OF_SIDE: f64 = 1e-5;

/// Integers stay within what a JavaScript number holds exactly (2^53) with room to spare.
const GRID_LIMIT: f64 = 1e15;

/// Why runs cannot become a page.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PageRenderError {
    /// The region is not finite or has no area.
    #[error(
        "run {run} ({label}): region {region_m:?} must be finite [x_min, y_min, x_max, y_max] with x_min < x_max and y_min < y_max"
    )]
    RegionInvalid {
        /// Index of the run in the slice given.
        run: usize,
        /// The run's label.
        label: String,
        /// The region as given, metres.
        region_m: [f64; 4],
    },
    /// A frame's time is not finite or is earlier than the frame before it.
    #[error("run {run}: frame {frame}: t_s = {t_s} is not finite or is earlier than the frame before")]
    FrameTimeInvalid {
        /// Index of the run.
        run: usize,
        /// Index of the frame in the run.
        frame: usize,
        /// The time as given, seconds.
        t_s: f64,
    },
    /// A position (robot, target, cell vertex, light, estimate or sensor) is not finite.
    #[error("run {run}: {place}: a coordinate is not finite")]
    CoordinateNotFinite {
        /// Index of the run.
        run: usize,
        /// Which coordinate, e.g. "frame 3, robot 7, cell".
        place: String,
    },
    /// The same robot id appears twice in one frame.
    #[error("run {run}: frame {frame}: robot id {id} appears more than once")]
    RobotDuplicated {
        /// Index of the run.
        run: usize,
        /// Index of the frame.
        frame: usize,
        /// The repeated id.
        id: u32,
    },
}

/// Everything the page reads.
#[derive(Debug, Serialize)]
pub(crate) struct WirePage {
    version: u32,
    runs: Vec<WireRun>,
}

#[derive(Debug, Serialize)]
struct WireRun {
    label: String,
    region: [f64; 4],
    q: f64,
    sensors: Vec<i64>,
    t: Vec<f64>,
    light: Vec<i64>,
    estimate: Vec<Option<i64>>,
    frames: Vec<WireFrame>,
    metrics: Vec<WireSeries>,
}

#[derive(Debug, Serialize)]
struct WireFrame {
    id: Vec<u32>,
    p: Vec<i64>,
    g: Vec<i64>,
    c: Vec<i64>,
}

#[derive(Debug, Serialize)]
struct WireSeries {
    name: String,
    unit: String,
    scale: Scale,
    /// `t, v` pairs; a gap is `null` in either.
    p: Vec<Option<f64>>,
}

/// The grid of one run: origin and step, metres.
#[derive(Debug, Clone, Copy)]
struct Grid {
    x_min: f64,
    y_min: f64,
    q: f64,
}

impl Grid {
    fn cell(self, v: f64, origin: f64) -> i64 {
        // `v` is finite (checked by the caller); the clamp keeps absurd positions exact in
        // JavaScript instead of saturating, and `as` on a finite, clamped value is exact
        // after `round`.
        ((v - origin) / self.q).round().clamp(-GRID_LIMIT, GRID_LIMIT) as i64
    }

    fn point(self, p: [f64; 2]) -> [i64; 2] {
        [self.cell(p[0], self.x_min), self.cell(p[1], self.y_min)]
    }
}

/// Checks `runs` and turns them into the page's compact form.
///
/// # Errors
/// [`PageRenderError`] for a region without area, frames out of time order, a non-finite
/// coordinate or a robot id repeated within a frame.
pub(crate) fn encode_page(runs: &[PlayerRun]) -> Result<WirePage, PageRenderError> {
    let runs = runs.iter().enumerate().map(|(index, run)| encode_run(index, run)).collect::<Result<_, _>>()?;
    Ok(WirePage { version: 1, runs })
}

fn finite(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

fn encode_run(run_index: usize, run: &PlayerRun) -> Result<WireRun, PageRenderError> {
    let [x_min, y_min, x_max, y_max] = run.region_m;
    let region_ok = run.region_m.iter().all(|v| v.is_finite()) && x_min < x_max && y_min < y_max;
    if !region_ok {
        return Err(PageRenderError::RegionInvalid {
            run: run_index,
            label: run.label.clone(),
            region_m: run.region_m,
        });
    }
    let grid = Grid { x_min, y_min, q: (x_max - x_min).max(y_max - y_min) * QUANTUM_OF_SIDE };
    let not_finite = |place: String| PageRenderError::CoordinateNotFinite { run: run_index, place };

    let mut sensors = Vec::with_capacity(2 * run.sensors_m.len());
    for (i, s) in run.sensors_m.iter().enumerate() {
        if !finite(*s) {
            return Err(not_finite(format!("sensor {i}")));
        }
        sensors.extend(grid.point(*s));
    }

    let n = run.frames.len();
    let mut t = Vec::with_capacity(n);
    let mut light = Vec::with_capacity(2 * n);
    let mut estimate = Vec::with_capacity(2 * n);
    let mut frames = Vec::with_capacity(n);
    let mut previous_t_s = f64::NEG_INFINITY;
    let mut seen = HashSet::new();
    for (k, frame) in run.frames.iter().enumerate() {
        if !frame.t_s.is_finite() || frame.t_s < previous_t_s {
            return Err(PageRenderError::FrameTimeInvalid { run: run_index, frame: k, t_s: frame.t_s });
        }
        previous_t_s = frame.t_s;
        t.push(round_time_s(frame.t_s));
        if !finite(frame.light_m) {
            return Err(not_finite(format!("frame {k}, light")));
        }
        light.extend(grid.point(frame.light_m));
        match frame.estimate_m {
            Some(e) if !finite(e) => return Err(not_finite(format!("frame {k}, estimate"))),
            Some(e) => estimate.extend(grid.point(e).map(Some)),
            None => estimate.extend([None, None]),
        }

        let m = frame.robots.len();
        let mut wire = WireFrame {
            id: Vec::with_capacity(m),
            p: Vec::with_capacity(2 * m),
            g: Vec::with_capacity(2 * m),
            c: Vec::new(),
        };
        seen.clear();
        for robot in &frame.robots {
            if !seen.insert(robot.id) {
                return Err(PageRenderError::RobotDuplicated { run: run_index, frame: k, id: robot.id });
            }
            let place = |what: &str| format!("frame {k}, robot {}, {what}", robot.id);
            if !finite(robot.position_m) {
                return Err(not_finite(place("position")));
            }
            if !finite(robot.target_m) {
                return Err(not_finite(place("target")));
            }
            if !robot.cell_m.iter().all(|v| finite(*v)) {
                return Err(not_finite(place("cell")));
            }
            let p = grid.point(robot.position_m);
            let g = grid.point(robot.target_m);
            wire.id.push(robot.id);
            wire.p.extend(p);
            wire.g.extend([g[0] - p[0], g[1] - p[1]]);
            // A cell has far fewer than 2^53 vertices.
            wire.c.push(robot.cell_m.len() as i64);
            for v in &robot.cell_m {
                let v = grid.point(*v);
                wire.c.extend([v[0] - p[0], v[1] - p[1]]);
            }
        }
        frames.push(wire);
    }

    let metrics = run
        .metrics
        .iter()
        .map(|s| WireSeries {
            name: s.name.clone(),
            unit: s.unit.clone(),
            scale: s.scale,
            p: s.points
                .iter()
                .flat_map(|&[t_s, v]| {
                    if t_s.is_finite() && v.is_finite() {
                        [Some(round_time_s(t_s)), Some(round_significant(v))]
                    } else {
                        [None, None]
                    }
                })
                .collect(),
        })
        .collect();

    Ok(WireRun {
        label: run.label.clone(),
        region: run.region_m,
        q: grid.q,
        sensors,
        t,
        light,
        estimate,
        frames,
        metrics,
    })
}

/// `t_s` to the nearest nanosecond, so that `0.1 + 0.2` prints as `0.3`.
fn round_time_s(t_s: f64) -> f64 {
    let r = (t_s * 1e9).round() / 1e9;
    if r.is_finite() { r } else { t_s }
}

/// `v` to six significant digits (the shortest decimal that reads back as the rounded value
/// is what JSON then prints).
fn round_significant(v: f64) -> f64 {
    format!("{v:.5e}").parse().unwrap_or(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::{Frame, RobotFrame, Series};

    fn unit_square_run() -> PlayerRun {
        PlayerRun {
            label: "sync".into(),
            region_m: [0.0, 0.0, 1.0, 1.0],
            sensors_m: vec![[0.5, 0.5]],
            frames: vec![Frame {
                t_s: 0.1 + 0.2,
                robots: vec![RobotFrame {
                    id: 7,
                    position_m: [0.25, 0.75],
                    target_m: [0.5, 0.5],
                    cell_m: vec![[0.0, 0.5], [0.5, 0.5], [0.5, 1.0], [0.0, 1.0]],
                }],
                light_m: [1.0, 0.0],
                estimate_m: None,
            }],
            metrics: vec![Series {
                name: "H".into(),
                unit: String::new(),
                points: vec![[0.0, 1.0 / 3.0], [1.0, f64::NAN]],
                scale: Scale::Log,
            }],
        }
    }

    #[test]
    fn coordinates_become_grid_integers_with_offsets_from_the_robot() {
        let page = encode_page(&[unit_square_run()]).expect("valid run");
        let run = &page.runs[0];
        // A 1 m side: q = 1e-5 m, so 0.25 m is 25 000 steps.
        assert_eq!(run.q, 1e-5);
        assert_eq!(run.sensors, vec![50_000, 50_000]);
        let f = &run.frames[0];
        assert_eq!(f.p, vec![25_000, 75_000]);
        // Target (0.5, 0.5) minus position (0.25, 0.75).
        assert_eq!(f.g, vec![25_000, -25_000]);
        // Four vertices, each minus the position: (0, 0.5) - (0.25, 0.75) = (-0.25, -0.25).
        assert_eq!(f.c[..3], [4, -25_000, -25_000]);
        assert_eq!(f.c.len(), 1 + 2 * 4);
        assert_eq!(run.light, vec![100_000, 0]);
        assert_eq!(run.estimate, vec![None, None]);
    }

    #[test]
    fn times_and_values_are_rounded_and_gaps_are_null() {
        let page = encode_page(&[unit_square_run()]).expect("valid run");
        let run = &page.runs[0];
        assert_eq!(run.t, vec![0.3]);
        // 1/3 to six significant digits, then the NaN point as a (null, null) gap.
        assert_eq!(run.metrics[0].p, vec![Some(0.0), Some(0.333333), None, None]);
        let json = serde_json::to_string(&page).expect("plain data");
        assert!(json.contains(r#""p":[0.0,0.333333,null,null]"#), "{json}");
        assert!(json.contains(r#""scale":"log""#), "{json}");
    }

    #[test]
    fn a_region_without_area_is_rejected() {
        let mut run = unit_square_run();
        run.region_m = [0.0, 0.0, 0.0, 1.0];
        assert!(matches!(encode_page(&[run]), Err(PageRenderError::RegionInvalid { run: 0, .. })));
    }

    #[test]
    fn frames_out_of_time_order_are_rejected() {
        let mut run = unit_square_run();
        let mut earlier = run.frames[0].clone();
        earlier.t_s = 0.1;
        run.frames.push(earlier);
        assert!(matches!(encode_page(&[run]), Err(PageRenderError::FrameTimeInvalid { run: 0, frame: 1, .. })));
    }

    #[test]
    fn a_repeated_robot_id_is_rejected() {
        let mut run = unit_square_run();
        let twin = run.frames[0].robots[0].clone();
        run.frames[0].robots.push(twin);
        assert_eq!(encode_page(&[run]).err(), Some(PageRenderError::RobotDuplicated { run: 0, frame: 0, id: 7 }));
    }

    #[test]
    fn a_nan_cell_vertex_is_rejected() {
        let mut run = unit_square_run();
        run.frames[0].robots[0].cell_m[2] = [f64::NAN, 0.0];
        assert!(matches!(encode_page(&[run]), Err(PageRenderError::CoordinateNotFinite { run: 0, .. })));
    }

    #[test]
    fn zero_runs_zero_frames_and_empty_cells_encode() {
        assert!(encode_page(&[]).expect("no runs").runs.is_empty());
        let mut run = unit_square_run();
        run.frames[0].robots[0].cell_m.clear();
        let page = encode_page(&[run.clone()]).expect("empty cell");
        assert_eq!(page.runs[0].frames[0].c, vec![0]);
        run.frames.clear();
        let page = encode_page(&[run]).expect("no frames");
        assert!(page.runs[0].t.is_empty());
    }
}

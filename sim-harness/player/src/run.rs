//! The records a page replays: one [`PlayerRun`] per run, a [`Frame`] per recorded instant,
//! a [`RobotFrame`] per robot in it, and [`Series`] for the metric plots.
//!
//! World coordinates are metres in the region's frame, x to the right and y up; times are
//! seconds of simulated (or observed) time.

use serde::{Deserialize, Serialize};

/// One run to replay: its region, its static sensors, what the robots did and its metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct PlayerRun {
    /// Shown above the run's canvas and in the plots' legends ("sync", "async", ...).
    pub label: String,
    /// The region as `[x_min, y_min, x_max, y_max]`, metres; `x_min < x_max`, `y_min < y_max`.
    pub region_m: [f64; 4],
    /// Static sensor positions `[x, y]`, metres.
    pub sensors_m: Vec<[f64; 2]>,
    /// The recorded instants, in non-decreasing `t_s` (typically one per retarget).
    pub frames: Vec<Frame>,
    /// Time series drawn as small line charts; series of the same `name` in several runs
    /// share one chart, one line per run.
    pub metrics: Vec<Series>,
}

/// The swarm at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Frame {
    /// Time of the frame, seconds.
    pub t_s: f64,
    /// The robots alive at `t_s`, in any order. Robots are keyed by `id` across frames, so
    /// a robot may join or leave (die) between frames; an id appears at most once per frame.
    pub robots: Vec<RobotFrame>,
    /// The true light position `[x, y]`, metres.
    pub light_m: [f64; 2],
    /// The swarm's light estimate `[x, y]`, metres; `None` before the first estimate.
    pub estimate_m: Option<[f64; 2]>,
}

/// One robot at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct RobotFrame {
    /// The robot's id, stable over the run (trails follow it).
    pub id: u32,
    /// Position `[x, y]`, metres.
    pub position_m: [f64; 2],
    /// The target it steers to (its cell's centroid, or a fallback) `[x, y]`, metres.
    pub target_m: [f64; 2],
    /// Its Voronoi cell: vertices `[x, y]` in metres, counter-clockwise, the first vertex not
    /// repeated at the end. Empty when unknown; the page then draws no cell for it.
    pub cell_m: Vec<[f64; 2]>,
}

/// One metric over time, e.g. the coverage cost H or the largest centroid residual.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Series {
    /// The chart's title, e.g. "coverage cost H".
    pub name: String,
    /// The values' unit, e.g. "m"; empty for a pure number.
    pub unit: String,
    /// `[t_s, value]` pairs in non-decreasing `t_s`. A point whose time or value is not
    /// finite (NaN before the first estimate, say) is a gap in the line.
    pub points: Vec<[f64; 2]>,
    /// How the value axis is drawn.
    pub scale: Scale,
}

/// A chart's value axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scale {
    /// Linear in the value.
    Linear,
    /// Logarithmic; values `<= 0` are gaps.
    Log,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_round_trips_through_json_with_kebab_case_names() {
        let run = PlayerRun {
            label: "sync".into(),
            region_m: [0.0, 0.0, 1.0, 1.0],
            sensors_m: vec![[0.5, 0.5]],
            frames: vec![Frame {
                t_s: 0.5,
                robots: vec![RobotFrame { id: 3, position_m: [0.25, 0.25], target_m: [0.5, 0.5], cell_m: vec![] }],
                light_m: [1.0, 1.0],
                estimate_m: Some([0.9, 0.9]),
            }],
            metrics: vec![Series {
                name: "H".into(),
                unit: String::new(),
                points: vec![[0.5, 1e-3]],
                scale: Scale::Log,
            }],
        };
        let json = serde_json::to_string(&run).expect("plain data");
        for name in [r#""region-m""#, r#""t-s":0.5"#, r#""estimate-m""#, r#""scale":"log""#] {
            assert!(json.contains(name), "{name} missing from {json}");
        }
        let back: PlayerRun = serde_json::from_str(&json).expect("its own JSON");
        assert_eq!(back, run);
    }
}

//! Synthetic runs whose paths are known in closed form, and headless Chromium
//! (`test_support::chromium`) for the browser tests.

#![allow(dead_code)]

pub use test_support::chromium::*;

use run_player::{Frame, PlayerRun, RobotFrame, Scale, Series};

// ----- synthetic runs ----------------------------------------------------------------------

/// The small scenario's region: 2 m by 1 m, so that the aspect ratio and the y axis matter.
pub const SMALL_REGION_M: [f64; 4] = [0.0, 0.0, 2.0, 1.0];
/// Half the side of each robot's square cell, metres.
pub const SMALL_CELL_HALF_M: f64 = 0.12;
/// The small scenario's light, far from robot 0.
pub const SMALL_LIGHT_M: [f64; 2] = [1.8, 0.85];

/// Robot `id` of the small scenario at `t_s`: robots 0 to 3 move diagonally at 0.05 m/s
/// from (0.3 + 0.35 id, 0.2); robot 4 moves down from (0.2, 0.85) at 0.02 m/s.
pub fn small_path_m(id: u32, t_s: f64) -> [f64; 2] {
    match id {
        4 => [0.2, 0.85 - 0.02 * t_s],
        i => [0.3 + 0.35 * f64::from(i) + 0.05 * t_s, 0.2 + 0.05 * t_s],
    }
}

/// Who is alive in frame `k` of the small scenario: robots 0 to 3 from the start, robot 4
/// joins at frame 6, robot 2 dies after frame 12.
pub fn small_alive(k: usize) -> Vec<u32> {
    let mut ids = vec![0, 1];
    if k <= 12 {
        ids.push(2);
    }
    ids.push(3);
    if k >= 6 {
        ids.push(4);
    }
    ids
}

/// The small scenario's frames at `times_s`: square cells (CCW from the lower-right corner)
/// around each robot, the target 0.05 m ahead, the estimate from frame 4 on.
pub fn small_run(label: &str, times_s: &[f64], metric_offset: f64) -> PlayerRun {
    let h = SMALL_CELL_HALF_M;
    let frames = times_s
        .iter()
        .enumerate()
        .map(|(k, &t_s)| Frame {
            t_s,
            robots: small_alive(k)
                .into_iter()
                .map(|id| {
                    let [x, y] = small_path_m(id, t_s);
                    RobotFrame {
                        id,
                        position_m: [x, y],
                        target_m: [x + 0.05, y + 0.05],
                        cell_m: vec![[x + h, y - h], [x + h, y + h], [x - h, y + h], [x - h, y - h]],
                    }
                })
                .collect(),
            light_m: SMALL_LIGHT_M,
            estimate_m: (k >= 4).then_some([1.75, 0.8]),
        })
        .collect();
    let metric = |name: &str, unit: &str, scale, f: &dyn Fn(f64) -> f64| Series {
        name: name.into(),
        unit: unit.into(),
        points: times_s.iter().map(|&t| [t, f(t)]).collect(),
        scale,
    };
    PlayerRun {
        label: label.into(),
        region_m: SMALL_REGION_M,
        sensors_m: vec![[0.5, 0.5], [1.0, 0.5], [1.5, 0.5], [1.0, 0.9]],
        frames,
        metrics: vec![
            metric("coverage cost H", "", Scale::Log, &|t| 0.5 * (-0.4 * t).exp() + 1e-4 * (1.0 + metric_offset)),
            metric("largest centroid residual", "m", Scale::Linear, &|t| {
                0.07 * (-0.3 * t).exp() + 0.002 * metric_offset
            }),
            metric("tracking error", "m", Scale::Linear, &|t| {
                if t < 2.0 { f64::NAN } else { 1.0 / (1.0 + t) + 0.01 * metric_offset }
            }),
        ],
    }
}

/// Sync: a frame every 0.5 s from 0 to 10 s.
pub fn small_sync_times_s() -> Vec<f64> {
    (0..=20).map(|k| 0.5 * f64::from(k)).collect()
}

/// Async: irregular frames, 0.1 s and then every 0.37 s up to 10 s.
pub fn small_async_times_s() -> Vec<f64> {
    (0..).map(|k| 0.1 + 0.37 * f64::from(k)).take_while(|&t| t <= 10.0).collect()
}

/// The large scenario: `columns * rows` robots settling from scattered starts onto a grid
/// in the unit square, hexagonal cells around the grid points, `frames` frames 0.2 s apart.
pub fn grid_run(label: &str, columns: u32, rows: u32, frames: usize) -> PlayerRun {
    let dx = 1.0 / f64::from(columns);
    let dy = 1.0 / f64::from(rows);
    let frames = (0..frames)
        .map(|k| {
            let t_s = 0.2 * k as f64;
            let robots = (0..columns * rows)
                .map(|id| {
                    let g = grid_point_m(id, columns, rows);
                    let p = grid_path_m(id, columns, rows, t_s);
                    let cell = (0..6)
                        .map(|i| {
                            let a = std::f64::consts::PI / 3.0 * f64::from(i);
                            [g[0] + 0.5 * dx * a.cos(), g[1] + 0.5 * dy * a.sin()]
                        })
                        .collect();
                    RobotFrame { id, position_m: p, target_m: g, cell_m: cell }
                })
                .collect();
            Frame { t_s, robots, light_m: [0.7, 0.6], estimate_m: Some([0.69, 0.61]) }
        })
        .collect::<Vec<_>>();
    let times: Vec<f64> = frames.iter().map(|f| f.t_s).collect();
    PlayerRun {
        label: label.into(),
        region_m: [0.0, 0.0, 1.0, 1.0],
        sensors_m: (0..9).map(|i| [0.25 * f64::from(i % 3 + 1), 0.25 * f64::from(i / 3 + 1)]).collect(),
        metrics: vec![
            Series {
                name: "coverage cost H".into(),
                unit: String::new(),
                points: times.iter().map(|&t| [t, 1e-2 * (-t).exp() + 1e-6]).collect(),
                scale: Scale::Log,
            },
            Series {
                name: "largest centroid residual".into(),
                unit: "m".into(),
                points: times.iter().map(|&t| [t, 0.5 * dx * (-t / 2.0).exp()]).collect(),
                scale: Scale::Linear,
            },
        ],
        frames,
    }
}

/// Grid point of robot `id`, metres: column `id % columns`, row `id / columns`.
pub fn grid_point_m(id: u32, columns: u32, rows: u32) -> [f64; 2] {
    let dx = 1.0 / f64::from(columns);
    let dy = 1.0 / f64::from(rows);
    [dx * (f64::from(id % columns) + 0.5), dy * (f64::from(id / columns) + 0.5)]
}

/// Robot `id` of the large scenario at `t_s`: from its grid point plus a scattered start
/// offset (up to 0.3 of a spacing, so discs never overlap), the offset decaying as exp(-t / 2 s).
pub fn grid_path_m(id: u32, columns: u32, rows: u32, t_s: f64) -> [f64; 2] {
    let g = grid_point_m(id, columns, rows);
    let dx = 1.0 / f64::from(columns);
    let dy = 1.0 / f64::from(rows);
    // A fixed scramble of the id into two numbers in [-1, 1).
    let h = u64::from(id).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let u = ((h >> 11) & 0xFFFF) as f64 / 32768.0 - 1.0;
    let v = ((h >> 31) & 0xFFFF) as f64 / 32768.0 - 1.0;
    let decay = (-t_s / 2.0).exp();
    [g[0] + 0.3 * dx * u * decay, g[1] + 0.3 * dy * v * decay]
}

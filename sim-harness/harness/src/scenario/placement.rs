//! Where robots and sensors stand at the start: a grid, a list or random points.

use rand::Rng;
use robot::geometry::{ConvexPolygon, Point};
use serde::Deserialize;

use super::{ScenarioLoadError, invalid};

/// Placement of robots or sensors.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Placement {
    /// `[nx, ny]`: cell-centred grid over the region's bounding box ((i + 1/2) / n).
    #[serde(default)]
    pub grid: Option<[u32; 2]>,
    /// Explicit positions.
    #[serde(default)]
    pub positions: Option<Vec<[f64; 2]>>,
    /// That many uniformly random positions in the region (drawn from the scenario seed).
    #[serde(default)]
    pub random: Option<u32>,
    /// Sensors only: standard deviation of log-intensity noise (multiplicative,
    /// log-normal), default 0.
    #[serde(default)]
    pub noise_std: f64,
    /// Sensors only: constant ambient light added to every reading, default 0.
    #[serde(default)]
    pub ambient: f64,
}

/// The most robots or sensors a scenario places (a million robots take about 1 GB of
/// records a second of run; ten thousand million took 15 GB before failing).
pub const MAX_PLACED: usize = 1_000_000;

pub(super) fn place(
    field: &'static str,
    p: &Placement,
    region: &ConvexPolygon,
    rng: &mut impl Rng,
) -> Result<Vec<Point>, ScenarioLoadError> {
    let given = [p.grid.is_some(), p.positions.is_some(), p.random.is_some()].iter().filter(|&&b| b).count();
    if given != 1 {
        return Err(invalid(field, "give exactly one of `grid`, `positions`, `random`"));
    }
    let (lo, hi) = region.bounding_box();
    let count = match (p.grid, &p.positions, p.random) {
        (Some([nx, ny]), _, _) => u64::from(nx) * u64::from(ny),
        (_, Some(list), _) => list.len() as u64,
        (_, _, n) => u64::from(n.unwrap_or(0)),
    };
    if count > MAX_PLACED as u64 {
        return Err(invalid(field, format!("{count} is more than {MAX_PLACED}")));
    }
    let points: Vec<Point> = if let Some([nx, ny]) = p.grid {
        if nx == 0 || ny == 0 {
            return Err(invalid(field, "grid sizes must be >= 1"));
        }
        (0..ny)
            .flat_map(|j| {
                (0..nx).map(move |i| {
                    Point::new(
                        lo.x + (hi.x - lo.x) * (f64::from(i) + 0.5) / f64::from(nx),
                        lo.y + (hi.y - lo.y) * (f64::from(j) + 0.5) / f64::from(ny),
                    )
                })
            })
            .collect()
    } else if let Some(list) = &p.positions {
        list.iter().map(|&[x, y]| Point::new(x, y)).collect()
    } else {
        let n = p.random.unwrap_or(0);
        (0..n).map(|_| Point::new(rng.random_range(lo.x..=hi.x), rng.random_range(lo.y..=hi.y))).collect()
    };
    if let Some(i) = points.iter().position(|q| !(q.x.is_finite() && q.y.is_finite() && region.contains(*q))) {
        return Err(invalid(field, format!("position {i} ({}, {}) is not in the region", points[i].x, points[i].y)));
    }
    Ok(points)
}

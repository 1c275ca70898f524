//! Hostile input never panics and never yields a NaN: readings and poses with zeros,
//! negatives, NaN, infinities, huge and subnormal values, duplicates, everything at one
//! point, or collinear, fed to the estimator, the cell code and the core. Where the core
//! refuses input it says why and counts it. (The cargo-fuzz targets in `fuzz/` search the
//! same spaces without a budget; these run in CI.)

use proptest::prelude::*;
use robot::control::ControlGains;
use robot::core::{AgentConfig, AgentCore, NeighbourPose, SensorReading};
use robot::density::{CellTarget, CentroidMethod};
use robot::estimation::{Estimator, Reading, estimate_light};
use robot::geometry::{ConvexPolygon, Point, Site, Vector, voronoi_cell};

/// Values that break naive numerics.
fn hostile_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(-1.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(1e300),
        Just(-1e300),
        -2.0..2.0f64,
        any::<f64>(),
    ]
}

/// Point sets of the kinds that break estimators and cell code.
fn layout() -> impl Strategy<Value = Vec<(f64, f64)>> {
    prop_oneof![
        // Anything, including non-finite and far outside the region.
        prop::collection::vec((hostile_f64(), hostile_f64()), 0..12),
        // All at one point.
        ((hostile_f64(), hostile_f64()), 1..10usize).prop_map(|(p, n)| vec![p; n]),
        // Collinear, inside the unit square.
        (0.0..1.0f64, 0.0..1.0f64, -1.0..1.0f64, prop::collection::vec(0.0..1.0f64, 3..10)).prop_map(
            |(x, y, slope, ts)| ts.into_iter().map(|t| (x + (1.0 - x) * t, (y + slope * t).clamp(0.0, 1.0))).collect()
        ),
        // Every point twice.
        prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 1..6).prop_map(|v| v.iter().flat_map(|&p| [p, p]).collect()),
        // Plausible layouts, to reach the estimator's search.
        prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 3..10),
    ]
}

fn intensities(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(prop_oneof![3 => 1e-3..1e3f64, 1 => hostile_f64()], n)
}

fn readings() -> impl Strategy<Value = Vec<Reading>> {
    layout().prop_flat_map(|pts| {
        let n = pts.len();
        intensities(n).prop_map(move |is| {
            pts.iter().zip(is).map(|(&(x, y), i)| Reading { position: Point::new(x, y), intensity: i }).collect()
        })
    })
}

fn unit() -> ConvexPolygon {
    ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).expect("unit square")
}

fn finite(p: Point) -> bool {
    p.x.is_finite() && p.y.is_finite()
}

fn core(estimator: Estimator) -> AgentCore {
    let config = AgentConfig {
        id: 0,
        region: unit(),
        gains: ControlGains::default(),
        coverage_sigma: 100.0,
        estimator,
        centroid_method: CentroidMethod::Exact,
        tracking: robot::tracking::Tracking::feed_forward(),
        range_m: None,
        cell_buffer: None,
        pose_limits: robot::core::PoseLimits::default(),
    };
    AgentCore::new(config, Point::new(0.5, 0.5)).expect("valid agent")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn the_estimator_gives_a_typed_error_or_a_finite_estimate_in_the_region(rs in readings(), global in any::<bool>()) {
        let estimator = if global { Estimator::global() } else { Estimator::zooming_grid() };
        if let Ok(e) = estimate_light(&rs, &unit(), &estimator) {
            prop_assert!(finite(e.position) && unit().contains(e.position), "{e:?}");
            prop_assert!(e.c.is_finite() && e.c > 0.0 && e.sigma.is_finite() && e.residual.is_finite(), "{e:?}");
        }
    }

    #[test]
    fn cells_stay_in_the_region_whatever_the_neighbours(me in (0.0..1.0f64, 0.0..1.0f64), others in layout()) {
        let me = Site { id: 0, position: Point::new(me.0, me.1) };
        let others: Vec<Site> = others
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| Site { id: i as u32 + 1, position: Point::new(x, y) })
            .collect();
        let cell = voronoi_cell(&me, &others, &unit());
        for v in cell.vertices() {
            prop_assert!(finite(*v) && unit().contains(*v), "vertex {v:?} of {cell:?}");
        }
        prop_assert!(cell.area().is_finite() && cell.area() <= 1.0 + 1e-12);
    }

    #[test]
    fn the_core_counts_what_it_refuses_and_never_heads_for_a_nan(
        rs in readings(),
        poses in prop::collection::vec((0u32..6, (hostile_f64(), hostile_f64()), (hostile_f64(), hostile_f64()), 0u64..4), 0..12),
        global in any::<bool>(),
    ) {
        let mut a = core(if global { Estimator::global() } else { Estimator::zooming_grid() });
        let mut refused_readings = 0;
        for (i, r) in rs.iter().enumerate() {
            let reading = SensorReading { sensor_id: (i % 5) as u32, position: r.position, intensity: r.intensity, sequence: i as u64 };
            if a.on_reading(reading).is_err() {
                refused_readings += 1;
            }
        }
        let mut refused_poses = 0;
        for &(id, (x, y), (vx, vy), stamp) in &poses {
            let pose = NeighbourPose { id, position: Point::new(x, y), velocity: Vector::new(vx, vy), stamp, sent_at_s: 0.0 };
            if a.on_neighbour_pose(pose).is_err() {
                refused_poses += 1;
            }
        }
        let r = a.rejections();
        prop_assert_eq!(r.reading_non_finite + r.reading_non_positive + r.reading_stale, refused_readings);
        prop_assert_eq!(
            r.pose_own_id + r.pose_non_finite + r.pose_outside_region + r.pose_stale + r.pose_absurd_velocity,
            refused_poses
        );
        let out = a.retarget();
        let target = match out.target {
            CellTarget::Centroid(p) | CellTarget::NearestToPeak(p) | CellTarget::Hold(p) => p,
        };
        prop_assert!(finite(target) && unit().contains(target), "target {target:?}");
        prop_assert!(out.cost.is_finite(), "cost {}", out.cost);
        for _ in 0..4 {
            let body = a.step(0.05);
            prop_assert!(finite(body.position) && unit().contains(body.position), "{body:?}");
            prop_assert!(body.velocity.x.is_finite() && body.velocity.y.is_finite(), "{body:?}");
        }
    }
}

//! The core's unit tests.

use super::*;

fn config(id: u32) -> AgentConfig {
    AgentConfig {
        id,
        region: ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap(),
        gains: ControlGains::default(),
        coverage_sigma: 100.0,
        estimator: Estimator::global(),
        centroid_method: CentroidMethod::Exact,
        tracking: Tracking::Lloyd,
        range_m: None,
        cell_buffer: None,
        pose_limits: PoseLimits::default(),
    }
}

fn pose(id: u32, x: f64, y: f64, stamp: u64) -> NeighbourPose {
    NeighbourPose { id, position: Point::new(x, y), velocity: Vector::zeros(), stamp, sent_at_s: 0.0 }
}

#[test]
fn a_limited_range_ignores_far_neighbours_and_cuts_the_cell_to_half_the_range() {
    let mut near = config(0);
    near.range_m = Some(0.5);
    let mut a = AgentCore::new(near, Point::new(0.3, 0.5)).unwrap();
    a.on_neighbour_pose(pose(1, 0.9, 0.5, 1)).unwrap();
    // 0.6 m away: not heard; the cell is the 32-gon inscribed in the disk of 0.25 m.
    let alone = a.retarget().cell;
    let disk = std::f64::consts::PI * 0.25 * 0.25;
    assert!(alone.area() < disk && alone.area() > 0.99 * disk, "{}", alone.area());
    let mut far = config(0);
    far.range_m = Some(1.0);
    let mut b = AgentCore::new(far, Point::new(0.3, 0.5)).unwrap();
    b.on_neighbour_pose(pose(1, 0.9, 0.5, 1)).unwrap();
    // Heard: the bisector x = 0.6 cuts the disk of 0.5 m, and the region its left edge.
    let cut = b.retarget().cell;
    assert!(cut.vertices().iter().all(|v| v.x <= 0.6 + 1e-12 && v.x >= -1e-12), "{cut:?}");
    assert!(cut.vertices().iter().any(|v| (v.x - 0.6).abs() < 1e-12), "the bisector is an edge: {cut:?}");
    assert!(AgentCore::new(AgentConfig { range_m: Some(0.0), ..config(0) }, Point::new(0.5, 0.5)).is_err());
}

#[test]
fn a_buffered_cell_shrinks_by_the_radius_plus_what_a_stale_neighbour_may_have_moved() {
    let mut cfg = config(0);
    cfg.cell_buffer = Some(CellBuffer { robot_radius_m: 0.05 });
    cfg.gains.max_speed_m_per_s = Some(0.5);
    let mut a = AgentCore::new(cfg, Point::new(0.25, 0.5)).unwrap();
    // The neighbour at x = 0.75 sent its pose at t = 1.0 s: the bisector x = 0.5.
    a.on_neighbour_pose(NeighbourPose { sent_at_s: 1.0, ..pose(1, 0.75, 0.5, 1) }).unwrap();
    let right_edge = |cell: &ConvexPolygon| cell.vertices().iter().map(|v| v.x).fold(f64::NEG_INFINITY, f64::max);
    // Fresh: moved back by the radius.
    assert!((right_edge(&a.retarget_at(1.0).cell) - 0.45).abs() < 1e-12);
    // 0.2 s old at 0.5 m/s: 0.1 m more.
    assert!((right_edge(&a.retarget_at(1.2).cell) - 0.35).abs() < 1e-12);
    // Without a speed limit, the speed the neighbour reported (0.25 m/s).
    let mut cfg = config(0);
    cfg.cell_buffer = Some(CellBuffer { robot_radius_m: 0.05 });
    let mut b = AgentCore::new(cfg, Point::new(0.25, 0.5)).unwrap();
    let moving = NeighbourPose { sent_at_s: 1.0, velocity: Vector::new(0.0, 0.25), ..pose(1, 0.75, 0.5, 1) };
    b.on_neighbour_pose(moving).unwrap();
    assert!((right_edge(&b.retarget_at(1.2).cell) - 0.40).abs() < 1e-12);
    let bad = AgentConfig { cell_buffer: Some(CellBuffer { robot_radius_m: f64::NAN }), ..config(0) };
    assert!(matches!(AgentCore::new(bad, Point::new(0.5, 0.5)), Err(AgentBuildError::BadCellBuffer(_))));
}

#[test]
fn absurd_speeds_are_refused_and_counted() {
    let mut a = AgentCore::new(config(0), Point::new(0.25, 0.25)).unwrap();
    let fast = NeighbourPose { velocity: Vector::new(30.0, 0.0), ..pose(1, 0.5, 0.5, 1) };
    assert!(matches!(a.on_neighbour_pose(fast), Err(PoseRejectError::AbsurdVelocity { id: 1, .. })));
    assert_eq!(a.rejections().pose_absurd_velocity, 1);
    assert!(a.neighbours().is_empty());
    let bad = AgentConfig { pose_limits: PoseLimits { max_speed_m_per_s: 0.0, ..PoseLimits::default() }, ..config(0) };
    assert!(matches!(AgentCore::new(bad, Point::new(0.5, 0.5)), Err(AgentBuildError::BadPoseLimits(_))));
}

#[test]
fn bad_poses_are_rejected_and_counted() {
    let mut a = AgentCore::new(config(0), Point::new(0.25, 0.25)).unwrap();
    assert_eq!(a.on_neighbour_pose(pose(0, 0.5, 0.5, 1)), Err(PoseRejectError::OwnId(0)));
    assert_eq!(a.on_neighbour_pose(pose(1, f64::NAN, 0.5, 1)), Err(PoseRejectError::NonFinite(1)));
    assert!(matches!(a.on_neighbour_pose(pose(1, 1.5, 0.5, 1)), Err(PoseRejectError::OutsideRegion { .. })));
    a.on_neighbour_pose(pose(1, 0.75, 0.75, 5)).unwrap();
    assert!(matches!(a.on_neighbour_pose(pose(1, 0.7, 0.7, 4)), Err(PoseRejectError::Stale { .. })));
    let r = a.rejections();
    assert_eq!((r.pose_own_id, r.pose_non_finite, r.pose_outside_region, r.pose_stale), (1, 1, 1, 1));
    assert_eq!(a.neighbours().len(), 1);
}

#[test]
fn bad_readings_are_rejected_and_counted() {
    let mut a = AgentCore::new(config(0), Point::new(0.25, 0.25)).unwrap();
    let r = |i: f64| SensorReading { sensor_id: 3, position: Point::new(0.5, 0.5), intensity: i, sequence: 1 };
    assert!(a.on_reading(r(0.0)).is_err());
    assert!(a.on_reading(r(-1.0)).is_err());
    assert!(a.on_reading(r(f64::INFINITY)).is_err());
    assert_eq!(a.rejections().reading_non_positive, 2);
    assert_eq!(a.rejections().reading_non_finite, 1);
}

#[test]
fn start_outside_the_region_is_refused() {
    assert!(matches!(AgentCore::new(config(0), Point::new(2.0, 0.0)), Err(AgentBuildError::StartOutsideRegion { .. })));
}

#[test]
fn without_readings_a_robot_spreads_out_uniformly() {
    // Alone with no readings: uniform density, the target is the region's centre.
    let mut a = AgentCore::new(config(0), Point::new(0.1, 0.1)).unwrap();
    let r = a.retarget();
    assert!(matches!(r.light, LightKnowledge::Unknown(LightEstimateError::TooFewReadings { got: 0 })));
    assert!((r.target.point() - Point::new(0.5, 0.5)).norm() < 1e-12);
    assert_eq!(a.rejections().estimate_failed, 1);
}

#[test]
fn with_readings_a_lone_robot_heads_for_the_light() {
    // Light at (0.8, 0.2), i = 1 / r^0.3; sigma = 100 Gaussian well inside the square:
    // the centroid of the whole square is within ~1e-3 of the light.
    let mut a = AgentCore::new(config(0), Point::new(0.1, 0.9)).unwrap();
    let light = Point::new(0.8, 0.2);
    for (k, &(x, y)) in [(0.2, 0.2), (0.5, 0.5), (0.8, 0.8), (0.2, 0.8), (0.5, 0.1)].iter().enumerate() {
        let q = Point::new(x, y);
        a.on_reading(SensorReading {
            sensor_id: k as u32,
            position: q,
            intensity: (q - light).norm().powf(-0.3),
            sequence: 0,
        })
        .unwrap();
    }
    let r = a.retarget();
    assert!((r.light.estimate().unwrap().position - light).norm() < 1e-4);
    assert!((r.target.point() - light).norm() < 1e-3);
    // Then the body moves toward it.
    let before = (a.body().position - light).norm();
    for _ in 0..4 {
        a.step(0.05);
    }
    assert!((a.body().position - light).norm() < before);
}

#[test]
fn a_robot_with_the_same_readings_adopts_an_estimate_as_if_it_had_searched() {
    let light = Point::new(0.8, 0.2);
    let read = |a: &mut AgentCore, bias: f64| {
        for (k, &(x, y)) in [(0.2, 0.2), (0.5, 0.5), (0.8, 0.8), (0.2, 0.8), (0.5, 0.1)].iter().enumerate() {
            let q = Point::new(x, y);
            let intensity = (q - light).norm().powf(-0.3) * if k == 0 { bias } else { 1.0 };
            a.on_reading(SensorReading { sensor_id: k as u32, position: q, intensity, sequence: 0 }).unwrap();
        }
    };
    let mut leader = AgentCore::new(config(0), Point::new(0.1, 0.9)).unwrap();
    assert!(leader.shared_estimate().is_none(), "no estimate yet");
    read(&mut leader, 1.0);
    assert!(leader.shared_estimate().is_none(), "the readings are newer than any estimate");
    leader.retarget();
    let shared = leader.shared_estimate().unwrap();
    let (mut same, mut searched) = (
        AgentCore::new(config(1), Point::new(0.4, 0.6)).unwrap(),
        AgentCore::new(config(1), Point::new(0.4, 0.6)).unwrap(),
    );
    read(&mut same, 1.0);
    read(&mut searched, 1.0);
    for a in [&mut same, &mut searched] {
        // A refused reading changes nothing held: the counters still agree below.
        assert!(a.on_reading(SensorReading { sensor_id: 9, position: light, intensity: -1.0, sequence: 0 }).is_err());
    }
    assert!(same.adopt_estimate(&shared));
    let (a, b) = (same.retarget(), searched.retarget());
    assert_eq!(a.light.estimate(), b.light.estimate());
    assert_eq!(a.target, b.target);
    assert_eq!(same.rejections(), searched.rejections());
    assert_eq!(same.rejections().reading_non_positive, 1);
    let mut other = AgentCore::new(config(2), Point::new(0.4, 0.6)).unwrap();
    read(&mut other, 1.5);
    assert!(!other.adopt_estimate(&shared), "another reading: its own search");
    let mut wider =
        AgentCore::new(AgentConfig { estimator: Estimator::zooming_grid(), ..config(3) }, Point::new(0.4, 0.6))
            .unwrap();
    read(&mut wider, 1.0);
    assert!(!wider.adopt_estimate(&shared), "another estimator: its own search");
}

//! Property tests of the laws the core must obey.

use proptest::prelude::*;
use robot::density::{Density, Gaussian};
use robot::estimation::{Estimator, Reading, estimate_light};
use robot::geometry::{ConvexPolygon, HalfPlane, Point, Site, buffered_voronoi_cell, clip_half_plane, voronoi_cell};

fn sites_in(region: (f64, f64, f64, f64), n: std::ops::RangeInclusive<usize>) -> impl Strategy<Value = Vec<Site>> {
    let (x0, y0, x1, y1) = region;
    prop::collection::vec((x0..=x1, y0..=y1), n).prop_map(|pts| {
        pts.into_iter().enumerate().map(|(i, (x, y))| Site { id: i as u32, position: Point::new(x, y) }).collect()
    })
}

fn cells(sites: &[Site], region: &ConvexPolygon) -> Vec<ConvexPolygon> {
    sites
        .iter()
        .map(|me| {
            let others: Vec<Site> = sites.iter().filter(|o| o.id != me.id).copied().collect();
            voronoi_cell(me, &others, region)
        })
        .collect()
}

/// Area of the intersection of two convex polygons: clip one by every edge of the other.
fn overlap_area(a: &ConvexPolygon, b: &ConvexPolygon) -> f64 {
    let mut out = a.clone();
    for (p, q) in b.edges() {
        // Inside of a CCW edge p -> q is to its left: cross(q - p, x - p) >= 0.
        let e = q - p;
        let normal = robot::geometry::Vector::new(e.y, -e.x);
        out = clip_half_plane(&out, &HalfPlane { normal, offset: normal.dot(&p.coords) });
        if out.is_degenerate() {
            return 0.0;
        }
    }
    out.area()
}

fn coverage_cost(sites: &[Site], region: &ConvexPolygon, density: &Gaussian) -> (f64, Vec<Point>) {
    let cs = cells(sites, region);
    let mut h = 0.0;
    let mut next = Vec::with_capacity(sites.len());
    for (s, c) in sites.iter().zip(&cs) {
        let m = density.cell_moments(c);
        h += m.cost_about(s.position);
        next.push(m.centroid().unwrap_or(s.position));
    }
    (h, next)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn cells_tile_the_region(sites in sites_in((0.0, 0.0, 2.0, 1.0), 1..=14)) {
        let region = ConvexPolygon::rectangle(0.0, 0.0, 2.0, 1.0).unwrap();
        let cs = cells(&sites, &region);
        let total: f64 = cs.iter().map(ConvexPolygon::area).sum();
        prop_assert!((total - 2.0).abs() < 1e-9, "areas sum to {total}");
        for i in 0..cs.len() {
            prop_assert!(cs[i].is_degenerate() || cs[i].contains(sites[i].position), "cell {i} misses its generator");
            for j in i + 1..cs.len() {
                let o = overlap_area(&cs[i], &cs[j]);
                prop_assert!(o < 1e-9, "cells {i} and {j} overlap by {o}");
            }
        }
    }

    #[test]
    fn buffered_cells_keep_robots_two_radii_apart_and_lie_in_their_cells(
        sites in sites_in((0.0, 0.0, 1.0, 1.0), 2..=10),
        radius in 0.0f64..0.1,
    ) {
        let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let plain = cells(&sites, &region);
        let buffered: Vec<ConvexPolygon> = sites
            .iter()
            .map(|me| {
                let mut others: Vec<Site> = sites.iter().filter(|o| o.id != me.id).copied().collect();
                others.sort_by(|a, b| {
                    (a.position - me.position).norm().total_cmp(&(b.position - me.position).norm())
                });
                buffered_voronoi_cell(me, others.into_iter().map(|o| (o, radius)), &region, radius)
            })
            .collect();
        for i in 0..sites.len() {
            let b = &buffered[i];
            if b.is_degenerate() {
                continue;
            }
            prop_assert!(overlap_area(b, &plain[i]) >= b.area() * (1.0 - 1e-9) - 1e-12, "cell {i} leaves its cell");
            for j in i + 1..sites.len() {
                if buffered[j].is_degenerate() {
                    continue;
                }
                // Separated along the line between the two sites by at least 2 radii.
                let d = sites[j].position - sites[i].position;
                if d.norm() < 1e-9 {
                    continue;
                }
                let n = d / d.norm();
                let reach_i = b.vertices().iter().map(|v| n.dot(&v.coords)).fold(f64::NEG_INFINITY, f64::max);
                let reach_j = buffered[j].vertices().iter().map(|v| n.dot(&v.coords)).fold(f64::INFINITY, f64::min);
                prop_assert!(reach_j - reach_i >= 2.0 * radius - 1e-9, "cells {i}, {j}: gap {}", reach_j - reach_i);
            }
        }
    }

    #[test]
    fn cells_tile_a_triangle_with_coincident_robots(
        sites in sites_in((0.0, 0.0, 1.0, 1.0), 1..=8),
        duplicate in 0usize..8,
    ) {
        let region = ConvexPolygon::new(vec![Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(0.0, 1.0)]).unwrap();
        // Keep sites in the triangle (mirror those outside), then add a coincident copy.
        let mut sites: Vec<Site> = sites
            .into_iter()
            .map(|s| {
                let p = s.position;
                let p = if p.x + p.y > 1.0 { Point::new(1.0 - p.y, 1.0 - p.x) } else { p };
                Site { id: s.id, position: p }
            })
            .collect();
        let copy = sites[duplicate % sites.len()];
        sites.push(Site { id: 100, position: copy.position });
        let total: f64 = cells(&sites, &region).iter().map(ConvexPolygon::area).sum();
        prop_assert!((total - 0.5).abs() < 1e-9, "areas sum to {total}");
    }

    #[test]
    fn coverage_cost_never_increases_under_sync_lloyd(
        sites in sites_in((0.0, 0.0, 1.0, 1.0), 1..=10),
        cx in 0.0f64..1.0, cy in 0.0f64..1.0, sigma in prop_oneof![Just(0.0), 0.0f64..300.0],
    ) {
        let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let density = Gaussian::new(Point::new(cx, cy), sigma);
        let mut sites = sites;
        let (mut h, mut next) = coverage_cost(&sites, &region, &density);
        for _ in 0..15 {
            for (s, p) in sites.iter_mut().zip(&next) {
                s.position = *p;
            }
            let (h_next, n) = coverage_cost(&sites, &region, &density);
            prop_assert!(h_next <= h * (1.0 + 1e-9) + 1e-300, "H rose from {h} to {h_next}");
            h = h_next;
            next = n;
        }
    }

    #[test]
    fn global_estimator_recovers_the_light_from_a_jittered_grid(
        jitter in prop::collection::vec((-0.08f64..0.08, -0.08f64..0.08), 9),
        lx in 0.0f64..1.0, ly in 0.0f64..1.0,
        c in 0.5f64..5.0, drop in 0.3f64..3.0,
    ) {
        let light = Point::new(lx, ly);
        let grid = [1.0 / 6.0, 0.5, 5.0 / 6.0];
        let pts: Vec<Point> = grid
            .iter()
            .flat_map(|&x| grid.map(move |y| (x, y)))
            .zip(&jitter)
            .map(|((x, y), (dx, dy))| Point::new(x + dx, y + dy))
            .collect();
        prop_assume!(pts.iter().all(|q| (q - light).norm() > 0.02));
        let readings: Vec<Reading> =
            pts.iter().map(|&q| Reading { position: q, intensity: c / (q - light).norm().powf(drop) }).collect();
        let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let est = estimate_light(&readings, &region, &Estimator::global()).unwrap();
        // Nine sensors in general position identify the light: recovered to grid precision.
        prop_assert!((est.position - light).norm() < 1e-4, "estimate {:?} vs light {light:?} (E = {})", est.position, est.residual);
        prop_assert!((est.sigma - drop).abs() < 1e-3 * drop.max(1.0));
    }
}

#[test]
fn density_value_is_eq_4() {
    // exp(-100 * 0.1^2) = exp(-1).
    let g = Gaussian::new(Point::new(0.0, 0.0), 100.0);
    assert!((g.value(Point::new(0.1, 0.0)) - (-1.0_f64).exp()).abs() < 1e-15);
}

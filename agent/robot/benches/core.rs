//! Core costs: one cell with its Gaussian centroid, one light estimate.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use robot::density::{Density, Gaussian};
use robot::estimation::{Estimator, Reading, estimate_light};
use robot::geometry::{ConvexPolygon, Point, Site, voronoi_cell};
use std::hint::black_box;

fn cell_and_centroid(c: &mut Criterion) {
    let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let me = Site { id: 0, position: Point::new(0.5, 0.5) };
    let neighbours: Vec<Site> = (1..=10)
        .map(|id| Site { id, position: Point::new(rng.random_range(0.2..0.8), rng.random_range(0.2..0.8)) })
        .collect();
    let cell = voronoi_cell(&me, &neighbours, &region);
    let mut group = c.benchmark_group("cell");
    group.bench_function("voronoi_cell/10-neighbours", |b| {
        b.iter(|| voronoi_cell(black_box(&me), black_box(&neighbours), &region))
    });
    for (name, light) in [("light-inside", me.position), ("light-outside", Point::new(0.0, 0.0))] {
        let density = Gaussian::new(light, 100.0);
        group.bench_function(format!("gaussian_centroid/{name}"), |b| {
            b.iter(|| density.cell_moments(black_box(&cell)).centroid())
        });
        group.bench_function(format!("cell_and_gaussian_centroid/10-neighbours/{name}"), |b| {
            b.iter(|| {
                let cell = voronoi_cell(black_box(&me), black_box(&neighbours), &region);
                density.cell_moments(&cell).centroid()
            })
        });
    }
    group.finish();
}

fn light_estimate(c: &mut Criterion) {
    let region = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
    let light = Point::new(0.0, 0.0);
    let grid = [1.0 / 6.0, 0.5, 5.0 / 6.0];
    let readings: Vec<Reading> = grid
        .iter()
        .flat_map(|&x| grid.map(move |y| Point::new(x, y)))
        .map(|q| Reading { position: q, intensity: 1.0 / (q - light).norm().powf(0.3) })
        .collect();
    let mut group = c.benchmark_group("estimate_light/9-sensors");
    for (name, est) in [("zooming-grid", Estimator::zooming_grid()), ("global", Estimator::global())] {
        group.bench_function(name, |b| b.iter(|| estimate_light(black_box(&readings), &region, &est).unwrap()));
    }
    group.finish();
}

criterion_group!(benches, cell_and_centroid, light_estimate);
criterion_main!(benches);

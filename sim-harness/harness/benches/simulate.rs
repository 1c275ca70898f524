//! Simulator costs: one sync round of 1000 robots (retarget + 4 integration steps).

use criterion::{Criterion, criterion_group, criterion_main};
use harness::scenario::Scenario;
use harness::sim::{Mode, simulate};

fn scenario(robots: u32, retargets: u32) -> Scenario {
    let text = format!(
        "name = \"bench\"\nregion = [0.0, 0.0, 1.0, 1.0]\nduration-s = {}\nseed = 3\nestimator = {{ kind = \"global\" }}\n\
         [light]\nposition = [0.2, 0.3]\n[robots]\nrandom = {robots}\n[sensors]\ngrid = [3, 3]\nnoise-std = 0.01\n",
        0.2 * f64::from(retargets)
    );
    Scenario::from_str(&text).unwrap()
}

fn rounds(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate");
    group.sample_size(10);
    let one = scenario(1000, 1);
    // Noisy readings: every robot re-estimates the light each round, the worst case.
    group.bench_function("sync-round/1000-robots/noisy-readings", |b| b.iter(|| simulate(&one, Mode::Sync).unwrap()));
    group.finish();
}

criterion_group!(benches, rounds);
criterion_main!(benches);

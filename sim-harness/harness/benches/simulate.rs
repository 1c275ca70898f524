//! Simulator costs: one sync round of 1000 robots (retarget + 4 integration steps), and
//! the two engines side by side: robot nodes over the simulated bus against the
//! lockstep fast path, 10 sync rounds of 4 and 100 robots.

use criterion::{Criterion, criterion_group, criterion_main};
use harness::scenario::Scenario;
use harness::sim::{Engine, Mode, simulate, simulate_with_progress};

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

fn engines(c: &mut Criterion) {
    let mut group = c.benchmark_group("engine");
    group.sample_size(10);
    for robots in [4, 100] {
        // Noise-free: the light is estimated once, the rounds are cells and messages.
        let text = format!(
            "name = \"bench\"\nregion = [0.0, 0.0, 1.0, 1.0]\nduration-s = 2.0\nseed = 3\n\
             [light]\nposition = [0.2, 0.3]\n[robots]\nrandom = {robots}\n[sensors]\ngrid = [3, 3]\n"
        );
        let s = Scenario::from_str(&text).unwrap();
        for (name, engine) in [("nodes", Engine::Nodes), ("lockstep", Engine::Lockstep)] {
            group.bench_function(format!("10-sync-rounds/{robots}-robots/{name}"), |b| {
                b.iter(|| simulate_with_progress(&s, Mode::Sync, engine, |_, _| {}).unwrap())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, rounds, engines);
criterion_main!(benches);

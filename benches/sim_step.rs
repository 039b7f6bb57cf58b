//! Env steps per second for n = 3 and n = 6 with each pursuit strategy, reward breakdown included.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use evasion::scenario::{Scenario, StrategyKind};
use evasion::sim::{Action, Env};
use std::hint::black_box;

const STEPS: u64 = 1000;

fn sim_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim_step");
    group.throughput(Throughput::Elements(STEPS));
    for n in [3usize, 6] {
        for strategy in [
            StrategyKind::Pure,
            StrategyKind::Intercept,
            StrategyKind::Encircle,
            StrategyKind::Voronoi,
        ] {
            let mut s = Scenario::load("slow-3")
                .unwrap()
                .with_pursuers(n)
                .unwrap()
                .to_spec();
            s.strategy = strategy;
            let s = s.check("sim_step").unwrap();
            let mut env = Env::new(&s);
            let mut seed = 0u64;
            let mut obs = vec![0.0f32; env.observation_size()];
            group.bench_with_input(BenchmarkId::new(strategy.as_str(), n), &n, |b, _| {
                b.iter(|| {
                    let mut total = 0.0;
                    for i in 0..STEPS {
                        if env.is_done() {
                            seed += 1;
                            env.reset(seed);
                        }
                        let r = env.step(Action::from_index((i % 5) as usize));
                        env.observe(&mut obs);
                        total += r.reward.total;
                    }
                    black_box((total, obs[0]))
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, sim_step);
criterion_main!(benches);

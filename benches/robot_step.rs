//! Robot-world env steps per second (one decision = every physics substep of dt) for n = 3 and
//! n = 6 at the default substep, next to the point-mass game of the same scenario, with episode
//! resets (a fresh rapier world each) included as they come.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use evasion::scenario::Scenario;
use evasion::sim::{Action, Env};
use std::hint::black_box;

const STEPS: u64 = 200;

fn run(env: &mut Env, seed: &mut u64, obs: &mut [f32]) -> f64 {
    let mut total = 0.0;
    for i in 0..STEPS {
        if env.is_done() {
            *seed += 1;
            env.reset(*seed);
        }
        let r = env.step(Action::from_index((i / 20 % 5) as usize));
        env.observe(obs);
        total += r.reward.total;
    }
    total
}

fn robot_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("robot_step");
    group.throughput(Throughput::Elements(STEPS));
    for n in [3usize, 6] {
        let robots = Scenario::load("robot-slow-3")
            .unwrap()
            .with_pursuers(n)
            .unwrap();
        for (label, s) in [
            ("robots", robots.clone()),
            ("point-mass", robots.point_mass()),
        ] {
            let mut env = Env::new(&s);
            let mut seed = 0u64;
            let mut obs = vec![0.0f32; env.observation_size()];
            group.bench_with_input(BenchmarkId::new(label, n), &n, |b, _| {
                b.iter(|| black_box(run(&mut env, &mut seed, &mut obs)))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, robot_step);
criterion_main!(benches);

//! The batched core (`sim::batch::BatchEnv`): env steps per second over 1024 games of slow-3
//! (voronoi pursuers, n = 3) with next-step autoresets, on one thread and on two; on one thread
//! with each vector extension this CPU has (`extension/<name>`); and the lone `Env` step with the
//! same action pattern, for the per-core ratio. benches/python_steps.sh reads these beside the
//! Python figures.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use evasion::scenario::Scenario;
use evasion::sim::batch::{BatchEnv, BatchOutput, VectorExtension};
use evasion::sim::{Action, Env};
use std::hint::black_box;

const NUM_ENVS: usize = 1024;
const STEPS: usize = 20;

fn batch_step(c: &mut Criterion) {
    let s = Scenario::load("slow-3").unwrap();
    let mut group = c.benchmark_group("batch_step");
    group.throughput(Throughput::Elements((NUM_ENVS * STEPS) as u64));
    let extensions = [
        VectorExtension::Avx512,
        VectorExtension::Avx2,
        VectorExtension::Portable,
    ]
    .into_iter()
    .filter(|e| e.is_available());
    let runs = [(1usize, None), (2, None)]
        .into_iter()
        .chain(extensions.map(|e| (1, Some(e))));
    for (threads, extension) in runs {
        let mut batch = BatchEnv::new(&s, NUM_ENVS, threads);
        if let Some(e) = extension {
            batch.set_vector_extension(e).unwrap();
        }
        let id = match extension {
            None => BenchmarkId::new("threads", threads),
            Some(e) => BenchmarkId::new("extension", e.name()),
        };
        let size = batch.observation_size();
        let mut obs = vec![0.0f32; NUM_ENVS * size];
        let (mut rew, mut term, mut trunc, mut outc) = (
            vec![0.0; NUM_ENVS],
            vec![false; NUM_ENVS],
            vec![false; NUM_ENVS],
            vec![0u8; NUM_ENVS],
        );
        let seeds: Vec<u64> = (0..NUM_ENVS as u64).collect();
        batch.reset(&seeds, &mut obs);
        let actions: Vec<Vec<Action>> = (0..STEPS)
            .map(|t| {
                (0..NUM_ENVS)
                    .map(|i| Action::from_index((t + i) % 5))
                    .collect()
            })
            .collect();
        group.bench_function(id, |b| {
            b.iter(|| {
                for a in &actions {
                    batch.step(
                        a,
                        BatchOutput {
                            observations: &mut obs,
                            rewards: &mut rew,
                            terminated: &mut term,
                            truncated: &mut trunc,
                            outcomes: &mut outc,
                        },
                    );
                }
                black_box((obs[0], rew[0]))
            })
        });
    }
    // One Env stepped NUM_ENVS * STEPS times, as sim_step does it.
    let mut env = Env::new(&s);
    let mut obs = vec![0.0f32; env.observation_size()];
    let mut seed = 0;
    group.bench_function("single_env", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for i in 0..NUM_ENVS * STEPS {
                if env.is_done() {
                    seed += 1;
                    env.reset(seed);
                }
                total += env.step(Action::from_index(i % 5)).reward.total;
                env.observe(&mut obs);
            }
            black_box((total, obs[0]))
        })
    });
    group.finish();
}

criterion_group!(benches, batch_step);
criterion_main!(benches);

//! DQN numeric hot paths: one full update step (the plain head, and the quantile head of
//! `[dqn.quantile]`), greedy action latency and replay sampling.
//!
//! Run: `cargo bench --bench dqn_update -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use evasion::learn::dqn::loss::{td_loss, td_targets, TdLoss};
use evasion::learn::dqn::quantile::{means_into, quantile_loss, quantile_targets};
use evasion::learn::dqn::replay::{Batch, ReplayBuffer};
use evasion::learn::nn::adam::{Adam, AdamConfig};
use evasion::learn::nn::mlp::{argmax, Gradients, Mlp, SingleWorkspace, Workspace};
use faer::Mat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BATCH: usize = 64;

fn random_mat(rows: usize, cols: usize, rng: &mut impl Rng) -> Mat<f32> {
    Mat::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
}

/// A network of `sizes`, its target copy, a fixed minibatch and the buffers one update uses.
struct Fixture {
    online: Mlp,
    target: Mlp,
    obs: Mat<f32>,
    next_obs: Mat<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    ws: Workspace,
    target_ws: Workspace,
    grads: Gradients,
    adam: Adam,
}

fn fixture(sizes: &[usize]) -> Fixture {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let online = Mlp::new(sizes, &mut rng).unwrap();
    let target = online.clone();
    Fixture {
        obs: random_mat(20, BATCH, &mut rng),
        next_obs: random_mat(20, BATCH, &mut rng),
        actions: (0..BATCH).map(|_| rng.random_range(0..5)).collect(),
        rewards: (0..BATCH).map(|_| rng.random_range(-1.0..1.0)).collect(),
        terminated: (0..BATCH).map(|_| rng.random_bool(0.05)).collect(),
        ws: Workspace::new(&online, BATCH),
        target_ws: Workspace::new(&target, BATCH),
        grads: Gradients::new(&online),
        adam: Adam::new(
            &online,
            AdamConfig {
                // Small steps keep the network in a realistic regime over
                // millions of benchmark iterations.
                learning_rate: 1e-6,
                ..AdamConfig::default()
            },
        ),
        online,
        target,
    }
}

/// One update on a fixed minibatch: target-network forward on the next
/// observations, TD targets (eq. 14), online forward, Huber loss, backward,
/// global-norm clip and an Adam step; then the same with the quantile head
/// (`[dqn.quantile]`, QR-DQN): 32 quantiles of each of the 5 actions out of the
/// same hidden layers, the targets' choice by the quantiles' means, the
/// quantile Huber loss (N^2 terms a sample) and its gradient on 160 outputs.
fn bench_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("update_batch64");
    for sizes in [[20, 64, 64, 5], [20, 256, 256, 5]] {
        let mut f = fixture(&sizes);
        let mut d_q = Mat::zeros(5, BATCH);
        let mut targets = vec![0.0f32; BATCH];
        let label = sizes.map(|s| s.to_string()).join("-");
        group.bench_function(BenchmarkId::from_parameter(label), |b| {
            b.iter(|| {
                f.target.forward(f.next_obs.as_ref(), &mut f.target_ws);
                td_targets(
                    f.target_ws.output(),
                    None,
                    &f.rewards,
                    &f.terminated,
                    0.9,
                    &mut targets,
                );
                f.online.forward(f.obs.as_ref(), &mut f.ws);
                let loss = td_loss(
                    TdLoss::Huber,
                    f.ws.output(),
                    &f.actions,
                    &targets,
                    d_q.as_mut(),
                );
                f.online.backward(&mut f.ws, d_q.as_ref(), &mut f.grads);
                f.grads.clip_global_norm(10.0);
                f.adam.step(&mut f.online, &f.grads);
                black_box(loss)
            })
        });
    }
    let n = 32;
    let mut f = fixture(&[20, 256, 256, 5 * n]);
    let (mut means, mut samples, mut d_raw) = (
        Mat::zeros(5, BATCH),
        Mat::zeros(n, BATCH),
        Mat::zeros(5 * n, BATCH),
    );
    group.bench_function(
        BenchmarkId::from_parameter("20-256-256-5x32-quantile"),
        |b| {
            b.iter(|| {
                f.target.forward(f.next_obs.as_ref(), &mut f.target_ws);
                means_into(f.target_ws.output(), n, &mut means);
                quantile_targets(
                    f.target_ws.output(),
                    means.as_ref(),
                    &f.rewards,
                    &f.terminated,
                    0.9,
                    samples.as_mut(),
                );
                f.online.forward(f.obs.as_ref(), &mut f.ws);
                let loss = quantile_loss(
                    1.0,
                    f.ws.output(),
                    &f.actions,
                    samples.as_ref(),
                    d_raw.as_mut(),
                );
                f.online.backward(&mut f.ws, d_raw.as_ref(), &mut f.grads);
                f.grads.clip_global_norm(10.0);
                f.adam.step(&mut f.online, &f.grads);
                black_box(loss)
            })
        },
    );
    group.finish();
}

/// Greedy action for one observation: the hand-written single path against
/// the batched (faer matvec) path at batch 1.
fn bench_greedy(c: &mut Criterion) {
    let mut group = c.benchmark_group("greedy_action");
    let sizes = [20, 64, 64, 5];
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mlp = Mlp::new(&sizes, &mut rng).unwrap();
    let observations: Vec<[f32; 20]> = (0..64)
        .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
        .collect();

    let mut single = SingleWorkspace::new(&mlp);
    let mut k = 0;
    group.bench_function("20-64-64-5/hand_loop", |b| {
        b.iter(|| {
            k = (k + 1) % observations.len();
            black_box(mlp.argmax(black_box(&observations[k]), &mut single))
        })
    });

    let mut ws1 = Workspace::new(&mlp, 1);
    let mut k = 0;
    group.bench_function("20-64-64-5/faer_batch1", |b| {
        b.iter(|| {
            k = (k + 1) % observations.len();
            let obs = faer::MatRef::from_column_major_slice(black_box(&observations[k][..]), 20, 1);
            mlp.forward(obs, &mut ws1);
            let out = ws1.output();
            let q: [f32; 5] = std::array::from_fn(|a| out[(a, 0)]);
            black_box(argmax(&q))
        })
    });
    group.finish();
}

/// Drawing a batch of 64 from a full 100k-transition buffer.
fn bench_replay(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut replay = ReplayBuffer::new(100_000, 20);
    let obs: [f32; 20] = std::array::from_fn(|i| i as f32);
    for k in 0..100_000u32 {
        replay.push(&obs, k % 5, 0.0, &obs, false);
    }
    let mut batch = Batch::new(20, BATCH);
    c.bench_function("replay_sample_64", |b| {
        b.iter(|| {
            replay.sample_into(&mut rng, BATCH, &mut batch);
            black_box(batch.rewards()[0])
        })
    });
}

criterion_group!(benches, bench_update, bench_greedy, bench_replay);
criterion_main!(benches);

//! PQN's update: one minibatch step of the LayerNorm network (forward, the loss on the taken
//! actions' Q against fixed targets, backward through LayerNorm, global-norm clip, Adam on the
//! linear layers and on the gains and shifts), for the default minibatch (a rollout's
//! 128 x 32 decisions in 32 minibatches: 128 decisions, or 32 with decisions held 4 steps) and
//! larger ones. One rollout's update is `epochs x
//! minibatches` of these. The whole training loop is `train_loop/pqn`.
//!
//! Run: `cargo bench --bench pqn_update -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use evasion::learn::nn::adam::{Adam, AdamConfig};
use evasion::learn::nn::norm_mlp::{NormGradients, NormMlp, NormWorkspace};
use faer::Mat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn minibatch_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("pqn_update");
    for (sizes, batch) in [
        ([24, 64, 64, 5], 32),
        ([24, 64, 64, 5], 128),
        ([24, 64, 64, 5], 512),
        ([24, 64, 64, 5], 2048),
        ([24, 256, 256, 5], 128),
    ] {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut net = NormMlp::new(&sizes, &mut rng).unwrap();
        let input = Mat::from_fn(sizes[0], batch, |_, _| rng.random_range(-1.0f32..1.0));
        let actions: Vec<usize> = (0..batch).map(|_| rng.random_range(0..5)).collect();
        let targets: Vec<f32> = (0..batch).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut ws = NormWorkspace::new(&net, batch);
        let mut grads = NormGradients::new(&net);
        // Small steps keep the network in a realistic regime over millions of iterations.
        let config = AdamConfig {
            learning_rate: 1e-6,
            ..AdamConfig::default()
        };
        let mut adam = Adam::new(net.linear(), config);
        let mut adam_norm = Adam::for_tensors(&net.norm_lengths(), config);
        let mut d_q = Mat::<f32>::zeros(5, batch);
        group.throughput(Throughput::Elements(batch as u64));
        let label = format!("{}/batch{batch}", sizes.map(|s| s.to_string()).join("-"));
        group.bench_function(BenchmarkId::from_parameter(label), |b| {
            b.iter(|| {
                net.forward(input.as_ref(), &mut ws);
                let q = ws.output();
                for (j, (&a, &g)) in actions.iter().zip(&targets).enumerate() {
                    for r in 0..5 {
                        d_q[(r, j)] = if r == a {
                            (q[(a, j)] - g) / batch as f32
                        } else {
                            0.0
                        };
                    }
                }
                net.backward(&mut ws, d_q.as_ref(), &mut grads);
                grads.clip_global_norm(10.0);
                net.step(&mut adam, &mut adam_norm, &grads);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, minibatch_update);
criterion_main!(benches);

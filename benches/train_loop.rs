//! The whole training loop of each learner on slow-3 with the tuned preset: env steps, actions,
//! learning and updates, env steps per second. `dqn`: one environment, a replay update every 4
//! env steps; `pqn`: 128 games on the batched core, one batched forward pass a step and an update
//! per rollout, on a 64-64 network (`pqn-256`: the slow preset's 256-256); `qtable` on one game,
//! `qtable-envs128` on 128 batched games (`-envs1024` on 1024); `*-threads2`: the batched
//! simulator on two threads. `*-paper`: the learners' first defaults (the DQN's `dqn-envs8`
//! collects from eight environments).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use evasion::learn::presets::{LearnerConfig, LearnerKind, Preset};
use evasion::learn::registry::build_learner;
use evasion::learn::train::Trainer;
use evasion::scenario::{Regime, Scenario};

const STEPS: u64 = 8192;

fn train_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("train_loop");
    group.throughput(Throughput::Elements(STEPS));
    group.sample_size(20);
    let tuned = LearnerConfig::preset(Preset::Tuned, Regime::Slow);
    let mut batched_table = tuned.clone();
    batched_table.qtable.envs = 128;
    let mut batched_table_2 = batched_table.clone();
    batched_table_2.qtable.threads = 2;
    let mut wide_table_2 = batched_table_2.clone();
    wide_table_2.qtable.envs = 1024;
    // PQN at the reference's 64-64 (the fast regime's preset), the network docs/performance.md's
    // figures were measured with; the slow preset's 256-256 one is `pqn-256`.
    let mut pqn = tuned.clone();
    pqn.pqn.hidden = vec![64, 64];
    let mut pqn_2 = pqn.clone();
    pqn_2.pqn.threads = 2;
    let mut paper = LearnerConfig::default();
    paper.dqn.learning_starts = 1000;
    let mut paper_envs8 = paper.clone();
    paper_envs8.dqn.envs = 8;
    for (label, kind, config) in [
        ("dqn", LearnerKind::Dqn, &tuned),
        ("pqn", LearnerKind::Pqn, &pqn),
        ("pqn-256", LearnerKind::Pqn, &tuned),
        ("qtable", LearnerKind::Qtable, &tuned),
        ("qtable-envs128", LearnerKind::Qtable, &batched_table),
        (
            "qtable-envs128-threads2",
            LearnerKind::Qtable,
            &batched_table_2,
        ),
        (
            "qtable-envs1024-threads2",
            LearnerKind::Qtable,
            &wide_table_2,
        ),
        ("pqn-threads2", LearnerKind::Pqn, &pqn_2),
        ("dqn-paper", LearnerKind::Dqn, &paper),
        ("dqn-envs8-paper", LearnerKind::Dqn, &paper_envs8),
    ] {
        let s = Scenario::load("slow-3").unwrap();
        let learner = build_learner(kind, config, &s, 0).unwrap();
        let mut trainer = Trainer::new(&s, learner, 0);
        // Past the DQN's learning-starts and PQN's first rollouts, so every measured step is in
        // the steady state.
        for _ in 0..20_000 {
            trainer.step();
        }
        group.bench_function(label, |b| {
            b.iter(|| {
                for _ in 0..STEPS {
                    trainer.step();
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, train_loop);
criterion_main!(benches);

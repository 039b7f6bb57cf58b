//! What a planner decision costs: one search of the default settings (until its budget is spent or
//! a plan settles the episode) from a mid-episode world, and whole episodes with the default
//! re-plan interval.

use criterion::{criterion_group, criterion_main, Criterion};
use evasion::agents::episode::play_episode;
use evasion::agents::planner::{Planner, PlannerConfig};
use evasion::agents::{ActMode, Agent, Percept};
use evasion::scenario::Scenario;
use evasion::sim::seeds::train_episode_seed;
use evasion::sim::{Action, Env};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn planner(c: &mut Criterion) {
    let mut group = c.benchmark_group("planner");
    group.sample_size(10);
    for name in ["slow-3", "fast-4"] {
        let s = Scenario::load(name).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        // A world 50 steps into a flee-like episode, so pursuers are close and moving.
        let mut env = Env::new(&s);
        env.reset(train_episode_seed(3, 0));
        for i in 0..50 {
            env.step(Action::from_index(1 + i % 4));
        }
        let world = *env.world();
        let mut p = Planner::new(
            &s,
            PlannerConfig {
                replan_interval: 1,
                ..PlannerConfig::default()
            },
        )
        .unwrap();
        // The same world every call reads as a new episode, so each call is one search, with the
        // heavy budget of an episode's first decisions.
        group.bench_function(format!("search/{name}"), |b| {
            b.iter(|| {
                let percept = Percept {
                    observation: &[],
                    world: &world,
                };
                black_box(p.act(&percept, ActMode::Greedy, &mut rng))
            })
        });
        let mut p = Planner::with_defaults(&s);
        let mut episode = 0;
        group.bench_function(format!("episode/{name}"), |b| {
            b.iter(|| {
                episode += 1;
                let seed = train_episode_seed(3, episode);
                black_box(play_episode(
                    &mut env,
                    &mut p,
                    seed,
                    ActMode::Greedy,
                    &mut rng,
                    |_, _| {},
                ))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, planner);
criterion_main!(benches);

//! The DQN learner acts and learns (replay push, sampling, forward, backward, Adam, target sync)
//! without a heap allocation, counted by a global allocator over thousands of steps, with the
//! plain, the dueling and the quantile head, uniform and prioritized replay, the plain and the LayerNorm
//! network; and the trainer's collection from several environments (one batched forward pass a
//! round, each environment's step, n-step window and episode ends) allocates nothing either.

use crate::support::counting_alloc;

use counting_alloc::count_allocations;
use evasion::agents::{ActMode, Agent, Percept, Transition};
use evasion::learn::dqn::agent::{Dqn, DqnConfig};
use evasion::learn::dqn::munchausen::MunchausenConfig;
use evasion::learn::dqn::prioritized::PrioritizedConfig;
use evasion::learn::dqn::quantile::QuantileConfig;
use evasion::learn::train::Trainer;
use evasion::scenario::Scenario;
use evasion::sim::Env;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn acting_and_learning_allocate_nothing() {
    // Uniform replay with the plain head; then Double DQN with Polyak targets, a dueling head,
    // prioritized replay, 3-step returns and the LayerNorm network with an averaged policy; then
    // those extras with Munchausen targets in place of Double DQN's; then quantile targets with
    // Double DQN's choice.
    for (double_dqn, polyak_tau, extras, munchausen, quantile) in [
        (false, None, false, false, false),
        (true, Some(0.01), true, false, false),
        (false, None, true, true, false),
        (true, None, false, false, true),
    ] {
        let s = Scenario::load("slow-3").unwrap();
        let config = DqnConfig {
            learning_starts: 100,
            train_every: 1,
            double_dqn,
            polyak_tau,
            target_update_every: 50,
            dueling: extras,
            prioritized: extras.then(PrioritizedConfig::default),
            n_step: if extras { 3 } else { 1 },
            layer_norm: extras,
            policy_average: extras.then_some(0.01),
            munchausen: munchausen.then(MunchausenConfig::default),
            quantile: quantile.then(QuantileConfig::default),
            ..DqnConfig::default()
        };
        let mut dqn = Dqn::new(config, s.observation_size(), 1).unwrap();
        let mut env = Env::new(&s);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut obs = vec![0.0f32; env.observation_size()];
        let mut next = obs.clone();
        let mut seed = 0;
        let mut updates = 0;
        env.observe(&mut obs);
        let mut step = || {
            let a = dqn.act(
                &Percept {
                    observation: &obs,
                    world: env.world(),
                },
                ActMode::Explore,
                &mut rng,
            );
            let r = env.step(a);
            env.observe(&mut next);
            let t = Transition {
                observation: &obs,
                action: a,
                reward: r.reward.total,
                next_observation: &next,
                terminated: r.terminated,
                truncated: false,
            };
            updates += u64::from(dqn.learn(&t, &mut rng).td_loss.is_some());
            std::mem::swap(&mut obs, &mut next);
            if r.terminated {
                seed += 1;
                env.reset(seed);
                env.observe(&mut obs);
            }
        };
        // faer's x86 GEMM takes a per-thread scratch buffer on its first call; the first updates
        // start at step 100, so warm up past them, then count.
        for _ in 0..200 {
            step();
        }
        let count = count_allocations(|| {
            for _ in 0..3000 {
                step();
            }
        });
        assert!(updates > 3000);
        assert_eq!(
            count, 0,
            "double={double_dqn} polyak={polyak_tau:?} extras={extras}"
        );
    }
}

#[test]
fn collecting_from_several_envs_allocates_nothing() {
    let s = Scenario::load("fast-3").unwrap();
    for (envs, dueling) in [(4, false), (8, true)] {
        let config = DqnConfig {
            learning_starts: 100,
            n_step: 3,
            dueling,
            envs,
            ..DqnConfig::default()
        };
        let dqn = Dqn::new(config, s.observation_size(), 1).unwrap();
        let mut trainer = Trainer::new(&s, Box::new(dqn), 2);
        for _ in 0..500 {
            trainer.step();
        }
        let episodes = trainer.state.episodes;
        let count = count_allocations(|| {
            for _ in 0..6000 {
                trainer.step();
            }
        });
        assert!(
            trainer.state.episodes > episodes + 2,
            "episodes ended while counted"
        );
        assert_eq!(count, 0, "envs={envs} dueling={dueling}");
    }
}

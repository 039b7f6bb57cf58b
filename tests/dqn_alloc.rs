//! The DQN learner acts and learns (replay push, sampling, forward, backward, Adam, target sync)
//! without a heap allocation, counted by a global allocator over thousands of steps.

use evasion::agent::{ActMode, Agent, Percept, Transition};
use evasion::dqn::agent::{Dqn, DqnConfig};
use evasion::scenario::Scenario;
use evasion::sim::Env;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            COUNT.with(|n| n.set(n.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn acting_and_learning_allocate_nothing() {
    for (double_dqn, polyak_tau) in [(false, None), (true, Some(0.01))] {
        let s = Scenario::load("slow-3").unwrap();
        let config = DqnConfig {
            learning_starts: 100,
            train_every: 1,
            double_dqn,
            polyak_tau,
            target_update_every: 50,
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
        for i in 0..3200 {
            // faer's x86 GEMM takes a per-thread scratch buffer on its first call; warm it up (the
            // first updates start at step 100), then count.
            if i == 200 {
                COUNT.with(|c| c.set(0));
                COUNTING.with(|c| c.set(true));
            }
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
            let report = dqn.learn(
                &Transition {
                    observation: &obs,
                    action: a,
                    reward: r.reward.total,
                    next_observation: &next,
                    terminated: r.terminated,
                    truncated: false,
                },
                &mut rng,
            );
            updates += u64::from(report.td_loss.is_some());
            std::mem::swap(&mut obs, &mut next);
            if r.terminated {
                seed += 1;
                env.reset(seed);
                env.observe(&mut obs);
            }
        }
        COUNTING.with(|c| c.set(false));
        assert!(updates > 3000);
        assert_eq!(
            COUNT.with(|c| c.get()),
            0,
            "double={double_dqn} polyak={polyak_tau:?}"
        );
    }
}

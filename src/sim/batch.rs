//! Many games stepped in one call: the batched core behind the Python vector env, usable from Rust
//! training loops too.
//!
//! Every output lives in buffers the caller owns (structure of arrays over environments: one
//! observation matrix, one reward vector, ...), so a step allocates nothing. Environments reset
//! themselves in Gymnasium's *next-step* mode: the step that ends an episode reports it
//! (`terminated`, the outcome, the last observation); the following step ignores that env's
//! action, starts its next episode and reports the first observation with reward 0.
//!
//! Env `i` reset with seed `s_i` plays the episodes `seeds::stream_episode_seed(s_i, 0, 1, ...)`,
//! the same as one [`Env`] reset with those seeds in turn. With `threads > 1` the envs are split
//! into that many contiguous chunks stepped on a private rayon pool; the results do not depend on
//! the thread count, since each env only touches its own state and rows.

use super::env::{Action, GameState, Rules};
use super::pursuit::Builtin;
use super::robot::RobotWorld;
use super::world::{Outcome, World};
use crate::scenario::Scenario;
use crate::seeds::stream_episode_seed;
use rayon::prelude::*;

/// An outcome as one byte, for the batched `outcome` buffer: 0 while the episode runs.
pub fn outcome_code(outcome: Option<Outcome>) -> u8 {
    match outcome {
        None => 0,
        Some(Outcome::Captured) => 1,
        Some(Outcome::Escaped) => 2,
        Some(Outcome::Timeout) => 3,
    }
}

/// One env of the batch: its game state and its seed stream. Everything the games share (the
/// scenario, bodies, constants, strategy) lives once in the [`BatchEnv`].
struct Slot {
    state: GameState,
    seed: u64,
    episode: u64,
    /// The last step ended the episode: the next step resets instead (next-step autoreset).
    needs_reset: bool,
    /// Robot scenarios: this game's rigid-body world.
    robots: Option<Box<RobotWorld>>,
}

impl Slot {
    fn start(&mut self, rules: &Rules, seed: u64) {
        self.seed = seed;
        self.episode = 0;
        rules.reset(&mut self.state, self.robots.as_deref_mut(), seed);
        self.needs_reset = false;
    }
}

/// The caller's output buffers for one batched call, one row or entry per env.
pub struct BatchOutput<'a> {
    /// `num_envs x observation_size`, row-major.
    pub observations: &'a mut [f32],
    pub rewards: &'a mut [f64],
    pub terminated: &'a mut [bool],
    /// Always false: the game never truncates (README, The game); kept for Gymnasium's API.
    pub truncated: &'a mut [bool],
    /// [`outcome_code`] of the episode's end on the step that ended it, else 0.
    pub outcomes: &'a mut [u8],
}

impl BatchOutput<'_> {
    fn check(&self, n: usize, obs: usize) {
        assert_eq!(
            self.observations.len(),
            n * obs,
            "observations: num_envs x size"
        );
        assert_eq!(self.rewards.len(), n, "rewards: one per env");
        assert_eq!(self.terminated.len(), n, "terminated: one per env");
        assert_eq!(self.truncated.len(), n, "truncated: one per env");
        assert_eq!(self.outcomes.len(), n, "outcomes: one per env");
    }
}

/// `num_envs` games of one scenario.
pub struct BatchEnv {
    rules: Rules,
    strategy: Builtin,
    slots: Vec<Slot>,
    observation_size: usize,
    pool: Option<rayon::ThreadPool>,
    threads: usize,
}

impl BatchEnv {
    /// `num_envs` games of `scenario`, stepped on `threads` threads (1: the calling thread only).
    /// Each env starts as if reset with seed `i`; call [`BatchEnv::reset`] before stepping.
    pub fn new(scenario: &Scenario, num_envs: usize, threads: usize) -> BatchEnv {
        assert!(num_envs >= 1, "at least one env");
        assert!(threads >= 1, "at least one thread");
        let rules = Rules::point_mass(scenario);
        let slots: Vec<Slot> = (0..num_envs)
            .map(|i| {
                let mut slot = Slot {
                    state: rules.placeholder_state(),
                    seed: 0,
                    episode: 0,
                    needs_reset: false,
                    robots: rules.robot_world().map(Box::new),
                };
                slot.start(&rules, i as u64);
                slot
            })
            .collect();
        let observation_size = rules.observation_size();
        let threads = threads.min(num_envs);
        let pool = (threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a rayon pool for the batch")
        });
        BatchEnv {
            strategy: Builtin::new(scenario.strategy),
            rules,
            slots,
            observation_size,
            pool,
            threads,
        }
    }

    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }

    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    pub fn scenario(&self) -> &Scenario {
        self.rules.scenario()
    }

    /// Env `i`'s game state as it is now.
    pub fn world(&self, i: usize) -> &World {
        self.slots[i].state.world()
    }

    /// Env `i`'s outcome, once its episode has ended (until the step that resets it).
    pub fn outcome(&self, i: usize) -> Option<Outcome> {
        self.slots[i].state.outcome()
    }

    /// Env `i`'s smallest evader-pursuer distance so far this episode.
    pub fn closest_approach(&self, i: usize) -> f64 {
        self.slots[i].state.closest_approach()
    }

    /// Starts env `i`'s seed stream at `seeds[i]` and writes every first observation.
    pub fn reset(&mut self, seeds: &[u64], observations: &mut [f32]) {
        let (n, size) = (self.num_envs(), self.observation_size);
        assert_eq!(seeds.len(), n, "one seed per env");
        assert_eq!(
            observations.len(),
            n * size,
            "observations: num_envs x size"
        );
        for ((slot, &seed), row) in self
            .slots
            .iter_mut()
            .zip(seeds)
            .zip(observations.chunks_exact_mut(size))
        {
            slot.start(&self.rules, seed);
            self.rules.observe(&slot.state, row);
        }
    }

    /// Steps every env with its action (ignored by an env that resets on this step) and writes the
    /// results into `out`. Allocation-free.
    pub fn step(&mut self, actions: &[Action], out: BatchOutput<'_>) {
        let (n, size) = (self.num_envs(), self.observation_size);
        assert_eq!(actions.len(), n, "one action per env");
        out.check(n, size);
        let rules = &self.rules;
        let strategy = self.strategy;
        match &self.pool {
            None => step_chunk(rules, strategy, &mut self.slots, actions, size, out),
            Some(pool) => {
                let chunk = n.div_ceil(self.threads);
                let slots = &mut self.slots;
                pool.install(|| {
                    slots
                        .par_chunks_mut(chunk)
                        .zip(actions.par_chunks(chunk))
                        .zip(out.observations.par_chunks_mut(chunk * size))
                        .zip(out.rewards.par_chunks_mut(chunk))
                        .zip(out.terminated.par_chunks_mut(chunk))
                        .zip(out.truncated.par_chunks_mut(chunk))
                        .zip(out.outcomes.par_chunks_mut(chunk))
                        .for_each(
                            |(
                                (
                                    ((((slots, actions), observations), rewards), terminated),
                                    truncated,
                                ),
                                outcomes,
                            )| {
                                let out = BatchOutput {
                                    observations,
                                    rewards,
                                    terminated,
                                    truncated,
                                    outcomes,
                                };
                                step_chunk(rules, strategy, slots, actions, size, out)
                            },
                        )
                });
            }
        }
    }
}

/// Steps one contiguous run of envs; each thread has its own copy of the (stateless) strategy.
fn step_chunk(
    rules: &Rules,
    mut strategy: Builtin,
    slots: &mut [Slot],
    actions: &[Action],
    size: usize,
    out: BatchOutput<'_>,
) {
    let rows = out.observations.chunks_exact_mut(size);
    for (i, ((slot, &action), row)) in slots.iter_mut().zip(actions).zip(rows).enumerate() {
        if slot.needs_reset {
            slot.episode += 1;
            let seed = stream_episode_seed(slot.seed, slot.episode);
            rules.reset(&mut slot.state, slot.robots.as_deref_mut(), seed);
            slot.needs_reset = false;
            out.rewards[i] = 0.0;
            out.terminated[i] = false;
            out.outcomes[i] = 0;
        } else {
            let r = rules.step(
                &mut slot.state,
                &mut strategy,
                slot.robots.as_deref_mut(),
                action,
                None,
            );
            slot.needs_reset = r.terminated;
            out.rewards[i] = r.reward.total;
            out.terminated[i] = r.terminated;
            out.outcomes[i] = outcome_code(r.outcome);
        }
        out.truncated[i] = false;
        rules.observe(&slot.state, row);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Env;

    struct Buffers {
        obs: Vec<f32>,
        rew: Vec<f64>,
        term: Vec<bool>,
        trunc: Vec<bool>,
        outcome: Vec<u8>,
    }

    impl Buffers {
        fn new(n: usize, size: usize) -> Self {
            Buffers {
                obs: vec![0.0; n * size],
                rew: vec![0.0; n],
                term: vec![false; n],
                trunc: vec![false; n],
                outcome: vec![0; n],
            }
        }
        fn out(&mut self) -> BatchOutput<'_> {
            BatchOutput {
                observations: &mut self.obs,
                rewards: &mut self.rew,
                terminated: &mut self.term,
                truncated: &mut self.trunc,
                outcomes: &mut self.outcome,
            }
        }
    }

    fn action(t: usize, i: usize) -> Action {
        Action::from_index((t * 7 + i * 3 + t / 11) % 5)
    }

    /// Env i of the batch equals a lone Env fed the stream's seeds, across autoresets.
    #[test]
    fn each_env_is_a_lone_env_on_its_seed_stream() {
        let s = Scenario::load("slow-3").unwrap();
        let n = 5;
        let mut batch = BatchEnv::new(&s, n, 1);
        let size = batch.observation_size();
        let mut b = Buffers::new(n, size);
        let seeds: Vec<u64> = (0..n as u64).map(|i| 40 + i).collect();
        batch.reset(&seeds, &mut b.obs);
        let mut lone: Vec<Env> = (0..n).map(|_| Env::new(&s)).collect();
        let mut episodes = vec![0u64; n];
        let mut pending_reset = vec![false; n];
        for (i, e) in lone.iter_mut().enumerate() {
            e.reset(seeds[i]);
        }
        let mut expect = vec![0.0f32; size];
        let mut ends = 0;
        for t in 0..1500 {
            let actions: Vec<Action> = (0..n).map(|i| action(t, i)).collect();
            batch.step(&actions, b.out());
            for i in 0..n {
                if pending_reset[i] {
                    episodes[i] += 1;
                    lone[i].reset(stream_episode_seed(seeds[i], episodes[i]));
                    pending_reset[i] = false;
                    assert_eq!(b.rew[i], 0.0);
                    assert!(!b.term[i]);
                } else {
                    let r = lone[i].step(actions[i]);
                    assert_eq!(b.rew[i], r.reward.total, "env {i} step {t}");
                    assert_eq!(b.term[i], r.terminated);
                    assert_eq!(b.outcome[i], outcome_code(r.outcome));
                    pending_reset[i] = r.terminated;
                    ends += usize::from(r.terminated);
                }
                lone[i].observe(&mut expect);
                assert_eq!(
                    &b.obs[i * size..(i + 1) * size],
                    &expect[..],
                    "env {i} step {t}"
                );
                assert!(!b.trunc[i]);
            }
        }
        assert!(
            ends >= 2 * n,
            "several autoresets were exercised, got {ends}"
        );
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let s = Scenario::load("fast-4").unwrap();
        let n = 37;
        let run = |threads| {
            let mut batch = BatchEnv::new(&s, n, threads);
            let mut b = Buffers::new(n, batch.observation_size());
            let seeds: Vec<u64> = (0..n as u64).collect();
            batch.reset(&seeds, &mut b.obs);
            let mut trace = Vec::new();
            for t in 0..600 {
                let actions: Vec<Action> = (0..n).map(|i| action(t, i)).collect();
                batch.step(&actions, b.out());
                trace.extend(b.obs.iter().map(|v| v.to_bits() as u64));
                trace.extend(b.rew.iter().map(|v| v.to_bits()));
                trace.extend(b.outcome.iter().map(|&v| v as u64));
            }
            trace
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }

    #[test]
    fn the_step_after_an_end_resets_and_ignores_the_action() {
        let s = Scenario::load("slow-3").unwrap();
        let mut batch = BatchEnv::new(&s, 1, 1);
        let size = batch.observation_size();
        let mut b = Buffers::new(1, size);
        batch.reset(&[3], &mut b.obs);
        let mut t = 0;
        while !b.term[0] {
            batch.step(&[Action::Idle], b.out());
            t += 1;
            assert!(t <= 400, "an episode ends by the horizon");
        }
        assert_ne!(b.outcome[0], 0);
        batch.step(&[Action::Right], b.out());
        let mut fresh = Env::new(&s);
        fresh.reset(stream_episode_seed(3, 1));
        let mut expect = vec![0.0f32; size];
        fresh.observe(&mut expect);
        assert_eq!(
            b.obs, expect,
            "the first observation of episode 1, the action ignored"
        );
        assert_eq!((b.rew[0], b.term[0], b.outcome[0]), (0.0, false, 0));
        assert_eq!(batch.world(0).step, 0);
    }
}

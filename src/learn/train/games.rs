//! What a trainer steps: one lone game, or several as one batched simulator.

use crate::scenario::Scenario;
use crate::sim::batch::{BatchEnv, BatchOutput};
use crate::sim::{Action, Env, Outcome, World};

/// The games a trainer steps: one [`Env`], or with several environments one [`BatchEnv`] that
/// steps a whole round in one call (its games are bit for bit lone `Env`s, `sim::batch`).
// A trainer holds one, so the batched variant's size costs nothing.
#[allow(clippy::large_enum_variant)]
pub(super) enum Games {
    One(Box<Env>),
    Batch {
        batch: BatchEnv,
        /// The round's results, one entry or row per environment, written by one batched step.
        observations: Vec<f32>,
        rewards: Vec<f64>,
        terminated: Vec<bool>,
        truncated: Vec<bool>,
        outcomes: Vec<u8>,
    },
}

impl Games {
    pub(super) fn new(scenario: &Scenario, envs: usize, threads: usize) -> Games {
        if envs == 1 {
            return Games::One(Box::new(Env::new(scenario)));
        }
        let batch = BatchEnv::new(scenario, envs, threads.max(1));
        let size = batch.observation_size();
        Games::Batch {
            batch,
            observations: vec![0.0; envs * size],
            rewards: vec![0.0; envs],
            terminated: vec![false; envs],
            truncated: vec![false; envs],
            outcomes: vec![0; envs],
        }
    }

    pub(super) fn scenario(&self) -> &Scenario {
        match self {
            Games::One(env) => env.scenario(),
            Games::Batch { batch, .. } => batch.scenario(),
        }
    }

    pub(super) fn world(&self, i: usize) -> World {
        match self {
            Games::One(env) => *env.world(),
            Games::Batch { batch, .. } => batch.world(i),
        }
    }

    /// [`Games::world`] written over `world` (a world of the scenario's pursuers) in place.
    pub(super) fn world_into(&self, i: usize, world: &mut World) {
        match self {
            Games::One(env) => *world = *env.world(),
            Games::Batch { batch, .. } => batch.world_into(i, world),
        }
    }

    pub(super) fn set_weights(&mut self, weights: crate::scenario::PhaseWeights) {
        match self {
            Games::One(env) => env.set_weights(weights),
            Games::Batch { batch, .. } => batch.set_weights(weights),
        }
    }

    /// Steps every game of the batch with its action of `actions`, the round's results into the
    /// batch's buffers (a lone game is stepped by the trainer itself).
    pub(super) fn step_round(&mut self, actions: &[Action]) {
        if let Games::Batch {
            batch,
            observations,
            rewards,
            terminated,
            truncated,
            outcomes,
        } = self
        {
            batch.step(
                actions,
                BatchOutput {
                    observations,
                    rewards,
                    terminated,
                    truncated,
                    outcomes,
                },
            );
        }
    }

    /// Starts environment `i`'s next episode from `seed` mid-round, its first observation into
    /// the batch's buffer, where the environments that have had their turn keep theirs.
    pub(super) fn restart_in_round(&mut self, i: usize, seed: u64) {
        if let Games::Batch {
            batch,
            observations,
            ..
        } = self
        {
            let n = batch.observation_size();
            batch.reset_env(i, seed, &mut observations[i * n..(i + 1) * n]);
        }
    }

    /// At a round's end, when the batch's buffer holds every environment's current observation:
    /// makes it `obs`, and `obs`'s old rows the buffer the next round's step writes over.
    pub(super) fn swap_observations(&mut self, obs: &mut Vec<f32>) {
        if let Games::Batch { observations, .. } = self {
            std::mem::swap(observations, obs);
        }
    }

    /// Game `i`'s reward and outcome in the round [`Games::step_round`] stepped.
    pub(super) fn round_result(&self, i: usize) -> (f64, Option<Outcome>) {
        match self {
            Games::Batch {
                rewards, outcomes, ..
            } => (rewards[i], outcome_of_code(outcomes[i])),
            Games::One(_) => unreachable!("a lone game's step returns its result"),
        }
    }

    /// Starts environment `i`'s episode from `seed` (resumed at `world` if given) and writes its
    /// observation into `row`.
    pub(super) fn start(&mut self, i: usize, seed: u64, world: Option<World>, row: &mut [f32]) {
        match self {
            Games::One(env) => {
                env.reset(seed);
                // The fast-regime rule compares with the distances at the episode's start, which
                // `reset` recomputed; the mid-episode state itself is then put back as saved.
                if let Some(world) = world {
                    env.restore_mid_episode(world);
                }
                env.observe(row);
            }
            Games::Batch { batch, .. } => match world {
                Some(world) => batch.restore_env(i, seed, world, row),
                None => batch.reset_env(i, seed, row),
            },
        }
    }
}

/// The outcome a [`crate::sim::batch::outcome_code`] stands for.
fn outcome_of_code(code: u8) -> Option<Outcome> {
    match code {
        1 => Some(Outcome::Captured),
        2 => Some(Outcome::Escaped),
        3 => Some(Outcome::Timeout),
        _ => None,
    }
}

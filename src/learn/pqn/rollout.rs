//! One rollout's decisions, game by game: each game's finished decisions in the order they were
//! taken, in a segment of its own (a decision finishes on an env step, so a game of T steps has
//! at most T), with what the targets need.

use super::returns::{lambda_returns, Decision, End};
use serde::{Deserialize, Serialize};

/// The decisions of a rollout of `steps` env steps over `envs` games.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    envs: usize,
    /// T: a segment's capacity, plus the slot of a decision still open.
    steps: usize,
    obs_dim: usize,
    /// Game `i`'s finished decisions in this rollout.
    counts: Vec<usize>,
    /// Slot `i * (steps + 1) + j`: the observation decision `j` of game `i` was taken on.
    observations: Vec<f32>,
    actions: Vec<u8>,
    decisions: Vec<Decision>,
    /// Game `i`'s last finished decision still waits for the value of the state after it.
    awaiting: Vec<bool>,
}

impl Rollout {
    pub fn new(envs: usize, steps: usize, obs_dim: usize) -> Rollout {
        let slots = envs * (steps + 1);
        Rollout {
            envs,
            steps,
            obs_dim,
            counts: vec![0; envs],
            observations: vec![0.0; slots * obs_dim],
            actions: vec![0; slots],
            decisions: vec![
                Decision {
                    reward: 0.0,
                    discount: 0.0,
                    end: End::Continues,
                    next_value: 0.0,
                };
                slots
            ],
            awaiting: vec![false; envs],
        }
    }

    fn slot(&self, env: usize, j: usize) -> usize {
        env * (self.steps + 1) + j
    }

    /// Whether these buffers fit the settings (a checkpoint's, say) and hold what a game gives:
    /// finite observations, returns and bootstrap values, each discount a power of omega (in
    /// [0, 1]).
    pub fn fits(&self, envs: usize, steps: usize, obs_dim: usize) -> bool {
        let slots = envs * (steps + 1);
        (self.envs, self.steps, self.obs_dim) == (envs, steps, obs_dim)
            && self.counts.len() == envs
            && self.counts.iter().all(|&c| c <= steps)
            && self.observations.len() == slots * obs_dim
            && self.actions.len() == slots
            && self.decisions.len() == slots
            && self.awaiting.len() == envs
            && self
                .actions
                .iter()
                .all(|&a| usize::from(a) < crate::sim::Action::COUNT)
            && self.observations.iter().all(|x| x.is_finite())
            && self.decisions.iter().all(|d| {
                d.reward.is_finite()
                    && (0.0..=1.0).contains(&d.discount)
                    && d.next_value.is_finite()
            })
    }

    /// Game `env` opens a decision: `action` on `observation`, in the slot after its finished
    /// ones.
    pub fn open(&mut self, env: usize, observation: &[f32], action: usize) {
        let slot = self.slot(env, self.counts[env]);
        let n = self.obs_dim;
        self.observations[slot * n..(slot + 1) * n].copy_from_slice(observation);
        self.actions[slot] = action as u8;
    }

    /// Game `env`'s open decision finished with `reward` over steps discounted `discount` after,
    /// its episode ending on it as `end` says.
    pub fn finish(&mut self, env: usize, reward: f32, discount: f32, end: End) {
        let slot = self.slot(env, self.counts[env]);
        self.decisions[slot] = Decision {
            reward,
            discount,
            end,
            next_value: 0.0,
        };
        self.counts[env] += 1;
        self.awaiting[env] = end != End::Terminal;
    }

    /// Game `env`'s episode was cut short under a decision that is dropped (`learn::held`): the
    /// last finished decision, if this rollout holds one, is the episode's last, so the next
    /// one in its segment belongs to another episode and lends it no return.
    pub fn cut_episode(&mut self, env: usize) {
        if let Some(j) = self.counts[env].checked_sub(1) {
            let slot = self.slot(env, j);
            let d = &mut self.decisions[slot];
            if d.end == End::Continues {
                d.end = End::Truncated;
            }
        }
    }

    /// The value of the state game `env` decides on now, which follows its last finished
    /// decision, if that one waits for it.
    pub fn bootstrap(&mut self, env: usize, value: f32) {
        if std::mem::take(&mut self.awaiting[env]) {
            let slot = self.slot(env, self.counts[env] - 1);
            self.decisions[slot].next_value = value;
        }
    }

    /// Whether game `env`'s last finished decision waits for a value.
    pub fn is_awaiting(&self, env: usize) -> bool {
        self.awaiting[env]
    }

    /// The finished decisions' slots, game by game.
    pub fn slots(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.envs).flat_map(move |i| (0..self.counts[i]).map(move |j| self.slot(i, j)))
    }

    pub fn observation(&self, slot: usize) -> &[f32] {
        &self.observations[slot * self.obs_dim..(slot + 1) * self.obs_dim]
    }

    /// A finished decision, as the targets read it.
    #[cfg(test)]
    pub fn decision(&self, slot: usize) -> Decision {
        self.decisions[slot]
    }

    pub fn action(&self, slot: usize) -> usize {
        usize::from(self.actions[slot])
    }

    /// Every finished decision's lambda-return into `targets` (indexed by slot).
    pub fn targets(&self, lambda: f32, targets: &mut [f32]) {
        for i in 0..self.envs {
            let start = self.slot(i, 0);
            let end = start + self.counts[i];
            lambda_returns(
                &self.decisions[start..end],
                lambda,
                &mut targets[start..end],
            );
        }
    }

    /// Starts the next rollout: the finished decisions are gone; a decision still open moves to
    /// its game's first slot (`open[i]`).
    pub fn clear(&mut self, open: impl Fn(usize) -> bool) {
        let n = self.obs_dim;
        for i in 0..self.envs {
            let (from, to) = (self.slot(i, self.counts[i]), self.slot(i, 0));
            if open(i) && from != to {
                self.observations
                    .copy_within(from * n..(from + 1) * n, to * n);
                self.actions[to] = self.actions[from];
            }
            self.counts[i] = 0;
            self.awaiting[i] = false;
        }
    }

    /// Slots in all (the length a `targets` buffer needs).
    pub fn capacity(&self) -> usize {
        self.actions.len()
    }
}

/// A rollout as a version-1 checkpoint section holds it: each decision with a terminal flag
/// where version 2 has its [`End`]. Version 1 did not tell a cut-short episode from one that
/// goes on; the trainer never cuts one short, so every non-terminal decision it wrote is one
/// that continues, and the rollout reads back exactly.
#[derive(Deserialize)]
pub(super) struct RolloutV1 {
    envs: usize,
    steps: usize,
    obs_dim: usize,
    counts: Vec<usize>,
    observations: Vec<f32>,
    actions: Vec<u8>,
    decisions: Vec<DecisionV1>,
    awaiting: Vec<bool>,
}

#[derive(Deserialize)]
struct DecisionV1 {
    reward: f32,
    discount: f32,
    terminal: bool,
    next_value: f32,
}

impl From<RolloutV1> for Rollout {
    fn from(v1: RolloutV1) -> Rollout {
        let decisions = v1
            .decisions
            .into_iter()
            .map(|d| Decision {
                reward: d.reward,
                discount: d.discount,
                end: if d.terminal {
                    End::Terminal
                } else {
                    End::Continues
                },
                next_value: d.next_value,
            })
            .collect();
        Rollout {
            envs: v1.envs,
            steps: v1.steps,
            obs_dim: v1.obs_dim,
            counts: v1.counts,
            observations: v1.observations,
            actions: v1.actions,
            decisions,
            awaiting: v1.awaiting,
        }
    }
}

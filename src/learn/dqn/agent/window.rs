//! An environment's n-step window: the last up-to-n entries not yet stored (steps, or held
//! decisions with `decision_interval` > 1), each stored with the discounted return over the
//! window once it holds n (eq. 14 over n-step returns).

use super::super::replay::ReplayBuffer;
use crate::agents::RestoreError;
use crate::sim::Action;
use serde::{Deserialize, Serialize};

/// The last up-to-n entries not yet stored: their observations, actions and rewards, oldest
/// first, in buffers sized once. Checkpointed as it is (`docs/formats.md`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct NStepWindow {
    obs_dim: usize,
    capacity: usize,
    /// Ring storage: `capacity` observations, actions and rewards.
    obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f64>,
    /// Slot of the oldest pending entry, and how many are pending.
    head: usize,
    len: usize,
}

impl NStepWindow {
    pub(super) fn new(n: usize, obs_dim: usize) -> Self {
        NStepWindow {
            obs_dim,
            capacity: n,
            obs: vec![0.0; n * obs_dim],
            actions: vec![0; n],
            rewards: vec![0.0; n],
            head: 0,
            len: 0,
        }
    }

    /// How many entries are pending.
    pub(super) fn len(&self) -> usize {
        self.len
    }

    /// Drops every pending entry (the ring's position stays where it is).
    pub(super) fn clear(&mut self) {
        self.len = 0;
    }

    pub(super) fn push(&mut self, obs: &[f32], action: u32, reward: f64) {
        debug_assert!(self.len < self.capacity);
        let slot = (self.head + self.len) % self.capacity;
        self.obs[slot * self.obs_dim..(slot + 1) * self.obs_dim].copy_from_slice(obs);
        self.actions[slot] = action;
        self.rewards[slot] = reward;
        self.len += 1;
    }

    /// sum_k omega^k r_k over the pending entries, oldest first.
    fn discounted_return(&self, discount: f64) -> f64 {
        let mut total = 0.0;
        let mut weight = 1.0;
        for k in 0..self.len {
            total += weight * self.rewards[(self.head + k) % self.capacity];
            weight *= discount;
        }
        total
    }

    /// Stores the oldest pending entry as `(s_t, a_t, R, s', terminated)` and drops it; returns
    /// the replay slot it went into.
    pub(super) fn emit_oldest(
        &mut self,
        replay: &mut ReplayBuffer,
        discount: f64,
        next_obs: &[f32],
        terminated: bool,
    ) -> usize {
        let r = self.discounted_return(discount) as f32;
        let slot = self.head;
        let stored = replay.push(
            &self.obs[slot * self.obs_dim..(slot + 1) * self.obs_dim],
            self.actions[slot],
            r,
            next_obs,
            terminated,
        );
        self.head = (self.head + 1) % self.capacity;
        self.len -= 1;
        stored
    }

    /// Whether a restored window fits settings of `n_step` over observations of `obs_dim`, and
    /// is whole: between steps it holds fewer than n entries (a full one is stored at once), its
    /// ring buffers are sized once, and every action is one of the game's drives.
    pub(super) fn check(&self, n_step: usize, obs_dim: usize) -> Result<(), RestoreError> {
        if self.capacity != n_step || self.obs_dim != obs_dim {
            return Err(RestoreError(
                "dqn checkpoint n-step window does not match the settings".into(),
            ));
        }
        let n = self.capacity;
        let sized = self.obs.len() == n * self.obs_dim
            && self.actions.len() == n
            && self.rewards.len() == n;
        if !sized || self.head >= n || self.len >= n {
            return Err(RestoreError(
                "dqn checkpoint n-step window is damaged (its sizes or position)".into(),
            ));
        }
        if self.actions.iter().any(|&a| a as usize >= Action::COUNT) {
            return Err(RestoreError(
                "dqn checkpoint n-step window holds an action outside the game's five".into(),
            ));
        }
        Ok(())
    }
}

//! What a DQN checkpoint's state must satisfy before the learner takes it: every part sized
//! for these settings and whole, so a damaged or foreign checkpoint is refused by name
//! (`docs/reliability.md`) instead of playing on with state it cannot use.

use super::learner::{DqnCheckpoint, NormSection};
use super::*;
use crate::learn::dqn::net::{QAdam, QNetParams};
use crate::learn::nn::norm_mlp::NormMlpParams;

impl Dqn {
    /// The averaged policy network of a checkpoint (`policy_average`), if it holds one: it must
    /// decode and be this run's network.
    pub(super) fn restored_average(
        &self,
        params: Option<QNetParams>,
    ) -> Result<Option<QNet>, RestoreError> {
        let Some(params) = params else {
            return Ok(None);
        };
        let avg =
            QNet::from_params(&params).map_err(|e| RestoreError(format!("dqn checkpoint: {e}")))?;
        if avg.sizes() != self.online.sizes() {
            return Err(RestoreError(format!(
                "dqn checkpoint averaged network is {:?}, this run's is {:?}",
                avg.sizes(),
                self.online.sizes()
            )));
        }
        Ok(Some(avg))
    }

    /// Whether a checkpoint's held decisions (`decision_interval` > 1) are one per environment,
    /// each on an observation of this size, fewer than k steps in, on one of the game's drives,
    /// with a finite return so far.
    pub(super) fn check_held(&self, held: &[HeldDecision]) -> Result<(), RestoreError> {
        let obs_dim = self.replay.obs_dim();
        let fits = held.len() == self.config.envs
            && held.iter().all(|h| {
                h.state.len() == obs_dim
                    && h.resumable(self.config.decision_interval)
                    && (h.action as usize) < Action::COUNT
            });
        if !fits {
            return Err(RestoreError(
                "dqn checkpoint held decisions are damaged or do not match the settings".into(),
            ));
        }
        Ok(())
    }

    /// Takes a decoded checkpoint's state, with the n-step windows of environments 1.. and the
    /// priorities the settings call for, after checking that all of it fits these settings.
    pub(super) fn install(
        &mut self,
        cp: DqnCheckpoint,
        norm: Option<NormSection>,
        others: Vec<NStepWindow>,
        priorities: Option<Priorities>,
    ) -> Result<(), RestoreError> {
        let (n_step, obs_dim) = (self.config.n_step, self.replay.obs_dim());
        cp.pending.check(n_step, obs_dim)?;
        if others.len() + 1 != self.config.envs {
            return Err(RestoreError(format!(
                "dqn checkpoint holds the n-step windows of {} environments, the settings collect from {} (dqn.envs)",
                others.len() + 1,
                self.config.envs
            )));
        }
        for window in &others {
            window.check(n_step, obs_dim)?;
        }
        if let Some(p) = &priorities {
            if p.capacity() != self.replay.capacity() {
                return Err(RestoreError(format!(
                    "dqn checkpoint priorities cover {} slots, the replay buffer has {}",
                    p.capacity(),
                    self.replay.capacity()
                )));
            }
        }
        // The linear layers of `cp`, with the LayerNorm section's gains and shifts when the
        // settings have them (`restore` read that section only then).
        let (online, target, adam) = match norm {
            None => (
                QNetParams::Plain(cp.online),
                QNetParams::Plain(cp.target),
                QAdam {
                    linear: cp.adam,
                    norm: None,
                },
            ),
            Some(n) => (
                QNetParams::Norm(NormMlpParams {
                    mlp: cp.online,
                    norm: n.online,
                }),
                QNetParams::Norm(NormMlpParams {
                    mlp: cp.target,
                    norm: n.target,
                }),
                QAdam {
                    linear: cp.adam,
                    norm: Some(n.adam),
                },
            ),
        };
        let online =
            QNet::from_params(&online).map_err(|e| RestoreError(format!("dqn checkpoint: {e}")))?;
        if online.sizes() != self.online.sizes() {
            return Err(RestoreError(format!(
                "dqn checkpoint network is {:?}, this run's is {:?}",
                online.sizes(),
                self.online.sizes()
            )));
        }
        let target =
            QNet::from_params(&target).map_err(|e| RestoreError(format!("dqn checkpoint: {e}")))?;
        // The target network is read wherever the online one is (eq. 14's bootstrap): a
        // target of other sizes would panic at the first update instead of being refused here.
        if target.sizes() != self.online.sizes() {
            return Err(RestoreError(format!(
                "dqn checkpoint target network is {:?}, this run's is {:?}",
                target.sizes(),
                self.online.sizes()
            )));
        }
        adam.check(&online, &self.adam)
            .map_err(|e| RestoreError(format!("dqn checkpoint: {e}")))?;
        if cp.replay.obs_dim() != self.replay.obs_dim()
            || cp.replay.capacity() != self.replay.capacity()
        {
            return Err(RestoreError(
                "dqn checkpoint replay buffer does not match the settings".into(),
            ));
        }
        self.online = online;
        self.target = target;
        self.adam = adam;
        self.replay = cp.replay;
        self.env_steps = cp.env_steps;
        self.updates = cp.updates;
        self.pending.clear();
        self.pending.push(cp.pending);
        self.pending.extend(others);
        if let (Some(per), Some(p)) = (&mut self.prioritized, priorities) {
            per.priorities = p;
        }
        Ok(())
    }
}

//! PQN's checkpoint: the learner section of a run's checkpoint (`docs/formats.md`), everything
//! a run's future depends on, and its restore, which refuses a section that does not fit the
//! run's settings.

use super::rollout::{Rollout, RolloutV1};
use super::{Held, Pqn};
use crate::agents::{LearnReport, RestoreError};
use crate::learn::nn::adam::Adam;
use crate::learn::nn::norm_mlp::{NormMlp, NormMlpParams};
use crate::persist::formats::{PQN_CHECKPOINT_SECTION_V1, PQN_CHECKPOINT_SECTION_V2};
use crate::sim::Action;
use serde::{Deserialize, Serialize};

/// Everything a run's future depends on: the learner section of a run's checkpoint
/// ([`PQN_CHECKPOINT_SECTION_V2`], `docs/formats.md`); version 1 differs in its rollout's
/// layout alone (`R = RolloutV1`).
#[derive(Serialize, Deserialize)]
struct PqnCheckpoint<R = Rollout> {
    /// [`PQN_CHECKPOINT_SECTION_V2`], or 1.
    version: u32,
    net: NormMlpParams,
    adam: Adam,
    adam_norm: Adam,
    rollout: R,
    held: Vec<Held>,
    env_steps: u64,
    updates: u64,
    rollout_steps: usize,
    report: Option<(Option<f64>, Option<f64>)>,
}

impl Pqn {
    /// The learner section of a run's checkpoint.
    pub(super) fn checkpoint_section(&self) -> Vec<u8> {
        bincode::serialize(&PqnCheckpoint {
            version: PQN_CHECKPOINT_SECTION_V2,
            net: self.net.to_params(),
            adam: self.adam.clone(),
            adam_norm: self.adam_norm.clone(),
            rollout: self.rollout.clone(),
            held: self.held.clone(),
            env_steps: self.env_steps,
            updates: self.updates,
            rollout_steps: self.rollout_steps,
            report: self.report.map(|r| (r.td_loss, r.q_mean)),
        })
        .expect("checkpoint serializes")
    }

    /// Takes up a run from its checkpoint's learner section, refusing one that does not fit
    /// this run's settings.
    pub(super) fn restore_section(&mut self, bytes: &[u8]) -> Result<(), RestoreError> {
        let bad = |m: String| RestoreError(format!("pqn checkpoint: {m}"));
        let version = bytes
            .get(..4)
            .map(|v| u32::from_le_bytes(v.try_into().expect("4 bytes")));
        let decode_error = |e: bincode::Error| bad(format!("does not decode: {e}"));
        let cp: PqnCheckpoint = match version {
            Some(PQN_CHECKPOINT_SECTION_V2) => bincode::deserialize(bytes).map_err(decode_error)?,
            Some(PQN_CHECKPOINT_SECTION_V1) => {
                bincode::deserialize::<PqnCheckpoint<RolloutV1>>(bytes)
                    .map_err(decode_error)?
                    .into_current()
            }
            _ => {
                return Err(bad(format!(
                    "section version {}, this build reads {PQN_CHECKPOINT_SECTION_V1} and \
                     {PQN_CHECKPOINT_SECTION_V2}",
                    version.map_or("missing".into(), |v| v.to_string())
                )))
            }
        };
        let net = NormMlp::from_params(&cp.net).map_err(bad)?;
        if net.sizes() != self.net.sizes() {
            return Err(bad(format!(
                "network is {:?}, this run's is {:?}",
                net.sizes(),
                self.net.sizes()
            )));
        }
        cp.adam
            .check_fits(&net.mlp)
            .and_then(|()| cp.adam.check_state(&self.adam.config))
            .map_err(|e| bad(e.to_string()))?;
        if !cp.adam_norm.fits_tensors(&net.norm_lengths()) {
            return Err(bad(
                "the normalisation's optimiser state does not fit".into()
            ));
        }
        cp.adam_norm
            .check_state(&self.adam_norm.config)
            .map_err(|e| bad(format!("normalisation: {e}")))?;
        let s = &self.settings;
        if !cp.rollout.fits(s.envs, s.rollout_steps, net.n_inputs())
            || cp.held.len() != s.envs
            || cp.rollout_steps > s.rollout_steps
            || cp.held.iter().any(|h| {
                !h.resumable(s.decision_interval) || usize::from(h.action) >= Action::COUNT
            })
        {
            return Err(bad(
                "the rollout in progress does not fit the settings".into()
            ));
        }
        self.net = net;
        self.adam = cp.adam;
        self.adam_norm = cp.adam_norm;
        self.rollout = cp.rollout;
        self.held = cp.held;
        self.env_steps = cp.env_steps;
        self.updates = cp.updates;
        self.rollout_steps = cp.rollout_steps;
        self.report = cp
            .report
            .map(|(td_loss, q_mean)| LearnReport { td_loss, q_mean });
        Ok(())
    }
}

impl PqnCheckpoint<RolloutV1> {
    fn into_current(self) -> PqnCheckpoint {
        PqnCheckpoint {
            version: PQN_CHECKPOINT_SECTION_V2,
            net: self.net,
            adam: self.adam,
            adam_norm: self.adam_norm,
            rollout: self.rollout.into(),
            held: self.held,
            env_steps: self.env_steps,
            updates: self.updates,
            rollout_steps: self.rollout_steps,
            report: self.report,
        }
    }
}

//! The DQN as a [`Learner`]: its policy file, live statistics, several environments at once, and
//! the checkpoint that restores it bit for bit.

use super::*;
use crate::learn::dqn::net::QNetParams;
use crate::learn::nn::norm_mlp::NormMlpParams;

/// Everything a checkpoint holds.
#[derive(Serialize, Deserialize)]
pub(super) struct DqnCheckpoint {
    pub(super) online: MlpParams,
    pub(super) target: MlpParams,
    pub(super) adam: Adam,
    pub(super) replay: ReplayBuffer,
    pub(super) env_steps: u64,
    pub(super) updates: u64,
    /// The n-step window in progress (empty, and absent from the checkpoint, with one-step
    /// targets).
    pub(super) pending: NStepWindow,
}

/// The LayerNorm networks' gains and shifts and their optimiser (`layer_norm`): the last
/// section of a checkpoint, after the linear layers [`DqnCheckpoint`] holds as it always did.
#[derive(Serialize, Deserialize)]
pub(super) struct NormSection {
    pub(super) online: Vec<Vec<f32>>,
    pub(super) target: Vec<Vec<f32>>,
    pub(super) averaged: Option<Vec<Vec<f32>>>,
    pub(super) adam: Adam,
}

/// The learner checkpoint's first layout, without the n-step window: [`DqnCheckpoint`] without
/// its last field (read, never written; `docs/formats.md`).
#[derive(Deserialize)]
struct DqnCheckpointV1 {
    pub(super) online: MlpParams,
    pub(super) target: MlpParams,
    pub(super) adam: Adam,
    pub(super) replay: ReplayBuffer,
    pub(super) env_steps: u64,
    pub(super) updates: u64,
}

impl Learner for Dqn {
    fn policy(&self, facts: ScenarioFacts, provenance: Provenance) -> PolicyFile {
        PolicyFile {
            learner: LearnerKind::Dqn,
            settings: toml::to_string(self.config.config()).expect("settings serialize"),
            facts,
            provenance,
            payload: self
                .averaged
                .as_ref()
                .unwrap_or(&self.online)
                .to_params()
                .encode(),
        }
    }

    fn checkpoint(&self) -> Vec<u8> {
        let cp = DqnCheckpoint {
            online: self.online.linear().to_params(),
            target: self.target.linear().to_params(),
            adam: self.adam.linear.clone(),
            replay: self.replay.clone(),
            env_steps: self.env_steps,
            updates: self.updates,
            pending: self.pending[0].clone(),
        };
        let mut bytes = bincode::serialize(&cp).expect("checkpoint serializes");
        // Prioritized replay's tree, then the other environments' n-step windows, follow the
        // checkpoint, so uniform runs of one environment write what they did.
        if let Some(per) = &self.prioritized {
            bincode::serialize_into(&mut bytes, &per.priorities).expect("priorities serialize");
        }
        if self.pending.len() > 1 {
            bincode::serialize_into(&mut bytes, &self.pending[1..]).expect("windows serialize");
        }
        if self.config.decision_interval > 1 {
            bincode::serialize_into(&mut bytes, &self.held).expect("decisions serialize");
        }
        if let Some(avg) = &self.averaged {
            bincode::serialize_into(&mut bytes, &avg.linear().to_params())
                .expect("average serializes");
        }
        if let Some(adam) = &self.adam.norm {
            let section = NormSection {
                online: self.online.norm().to_vec(),
                target: self.target.norm().to_vec(),
                averaged: self.averaged.as_ref().map(|a| a.norm().to_vec()),
                adam: adam.clone(),
            };
            bincode::serialize_into(&mut bytes, &section).expect("normalisation serializes");
        }
        bytes
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), RestoreError> {
        let mut rest = bytes;
        let cp: DqnCheckpoint = match bincode::deserialize_from(&mut rest) {
            Ok(cp) => cp,
            Err(e) => match bincode::deserialize::<DqnCheckpointV1>(bytes) {
                // Builds without n-step returns had neither prioritized replay nor several
                // environments.
                Ok(v1) if self.prioritized.is_none() && self.config.envs == 1 => {
                    rest = &[];
                    DqnCheckpoint {
                        online: v1.online,
                        target: v1.target,
                        adam: v1.adam,
                        replay: v1.replay,
                        env_steps: v1.env_steps,
                        updates: v1.updates,
                        pending: NStepWindow::new(self.config.n_step, self.replay.obs_dim()),
                    }
                }
                _ => return Err(RestoreError(format!("dqn checkpoint does not decode: {e}"))),
            },
        };
        let priorities = optional_section(
            &mut rest,
            self.prioritized.is_some(),
            "dqn",
            "prioritized-replay state that decodes",
        )?;
        let others: Vec<NStepWindow> = optional_section(
            &mut rest,
            self.config.envs > 1,
            "dqn",
            &format!(
                "n-step windows of other environments that decode (dqn.envs = {})",
                self.config.envs
            ),
        )?
        .unwrap_or_default();
        let held: Vec<HeldDecision> = optional_section(
            &mut rest,
            self.config.decision_interval > 1,
            "dqn",
            &format!(
                "held decisions that decode (dqn.decision_interval = {})",
                self.config.decision_interval
            ),
        )?
        .unwrap_or_default();
        let averaged: Option<MlpParams> = optional_section(
            &mut rest,
            self.averaged.is_some(),
            "dqn",
            "averaged policy network that decodes (dqn.policy_average)",
        )?;
        let norm: Option<NormSection> = optional_section(
            &mut rest,
            self.config.layer_norm,
            "dqn",
            "LayerNorm parameters that decode (dqn.layer_norm)",
        )?;
        let averaged = averaged
            .map(|mlp| match &norm {
                None => Ok(QNetParams::Plain(mlp)),
                Some(n) => n
                    .averaged
                    .clone()
                    .map(|norm| QNetParams::Norm(NormMlpParams { mlp, norm }))
                    .ok_or_else(|| {
                        RestoreError(
                            "dqn checkpoint has no LayerNorm parameters of the averaged network"
                                .into(),
                        )
                    }),
            })
            .transpose()?;
        let averaged = self.restored_average(averaged)?;
        if !rest.is_empty() {
            // A prioritized run, one of several environments, of held decisions, of an
            // averaged policy or of a LayerNorm network, restored into settings without.
            return Err(RestoreError(
                "dqn checkpoint holds state these settings do not use (prioritized replay, dqn.envs > 1, dqn.decision_interval > 1, dqn.policy_average or dqn.layer_norm)".into(),
            ));
        }
        if self.config.decision_interval > 1 {
            self.check_held(&held)?;
        }
        self.install(cp, norm, others, priorities)?;
        if self.config.decision_interval > 1 {
            self.held = held;
        }
        if averaged.is_some() {
            self.averaged = averaged;
        }
        Ok(())
    }

    fn stats(&self) -> LearnerStats {
        LearnerStats {
            epsilon: self.current_epsilon(),
            updates: self.updates,
            coverage: None,
        }
    }

    fn envs(&self) -> usize {
        self.config.envs
    }

    fn act_envs(&mut self, observations: &[f32], actions: &mut [Action], rng: &mut dyn RngCore) {
        // Each environment's epsilon-greedy draw in turn, the same draws `act` makes for one;
        // then one forward pass over the observations of those that play greedily, gathered one
        // per column as the training batches are. Environments replaying a held decision or
        // exploring need no Q-values, and a column's outputs are the same bits in any batch
        // (`net.rs`, `a_column_forwards_alike_in_any_batch`), so the actions are those of a
        // pass over every environment.
        let inputs = self.online.n_inputs();
        let epsilon = self.current_epsilon();
        self.deciding.clear();
        for (j, action) in actions.iter_mut().enumerate() {
            if let Some(a) = self.held[j].replay() {
                *action = Action::from_index(a as usize);
            } else if rng.random::<f64>() < epsilon {
                *action = Action::from_index(rng.random_range(0..Action::COUNT));
            } else {
                let observation = &observations[j * inputs..(j + 1) * inputs];
                let column = self.deciding.len();
                self.envs_obs
                    .col_mut(column)
                    .try_as_col_major_mut()
                    .expect("unit row stride")
                    .as_slice_mut()
                    .copy_from_slice(observation);
                self.deciding.push(j);
            }
        }
        if self.deciding.is_empty() {
            return;
        }
        let input = self.envs_obs.as_ref().subcols(0, self.deciding.len());
        self.online.forward(input, &mut self.envs_ws);
        let raw = self.envs_ws.output();
        for (column, &j) in self.deciding.iter().enumerate() {
            let q = raw.col(column).try_as_col_major().expect("unit row stride");
            actions[j] = Action::from_index(self.head.greedy(q.as_slice()));
        }
    }

    fn learn_env(
        &mut self,
        env: usize,
        transition: &Transition<'_>,
        rng: &mut dyn RngCore,
    ) -> LearnReport {
        self.learn_in(env, transition, rng)
    }
}

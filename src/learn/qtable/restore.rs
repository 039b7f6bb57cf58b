//! The Q-table checkpoint: what it holds, how it is written, and what it must satisfy before
//! the learner takes it (settings, exploration, table and held decisions all fit), so a damaged
//! or foreign checkpoint is refused by name (`docs/reliability.md`).

use super::*;

/// Everything a checkpoint holds.
#[derive(Serialize, Deserialize)]
struct CheckpointData {
    /// The settings as TOML (bincode cannot read the internally tagged discretizer choice).
    settings: String,
    discretizer: FittedDiscretizer,
    values: Vec<f32>,
    visits: Vec<u32>,
    epsilon: f64,
    episodes: u64,
    updates: u64,
    updates_this_episode: u64,
}

impl QTable {
    /// The checkpoint's bytes ([`Learner::checkpoint`]).
    pub(super) fn checkpoint_bytes(&self) -> Vec<u8> {
        let mut bytes = bincode::serialize(&CheckpointData {
            settings: self.config.to_toml(),
            discretizer: self.discretizer.clone(),
            values: self.table.values().to_vec(),
            visits: self.table.visits().to_vec(),
            epsilon: self.epsilon,
            episodes: self.episodes,
            updates: self.updates,
            updates_this_episode: self.updates_this_episode,
        })
        .expect("a checkpoint always encodes");
        // The decision in progress follows, so runs that hold none write what they did; with
        // several games, the other games' decisions after it.
        if self.config.decision_interval > 1 {
            bincode::serialize_into(&mut bytes, &self.held[0]).expect("a decision encodes");
            if self.config.envs > 1 {
                bincode::serialize_into(&mut bytes, &self.held[1..]).expect("decisions encode");
            }
        }
        bytes
    }

    /// Takes a checkpoint written by [`QTable::checkpoint_bytes`] after checking it
    /// ([`Learner::restore`]).
    pub(super) fn restore_checkpoint(&mut self, bytes: &[u8]) -> Result<(), RestoreError> {
        let mut rest = bytes;
        let data: CheckpointData = bincode::deserialize_from(&mut rest)
            .map_err(|e| RestoreError(format!("qtable checkpoint does not decode: {e}")))?;
        let config = QTableSettings::from_toml(&data.settings)
            .map_err(|e| RestoreError(format!("qtable checkpoint has bad settings: {e}")))?;
        if config != self.config {
            return Err(RestoreError(
                "qtable checkpoint was taken with different settings than this learner's".into(),
            ));
        }
        // Exploration only ever decays from epsilon_start to the floor, so any other value
        // (NaN among them) is a damaged or hand-made checkpoint.
        if !(config.epsilon_end..=config.epsilon_start).contains(&data.epsilon) {
            return Err(RestoreError(format!(
                "qtable checkpoint epsilon must be in [epsilon_end, epsilon_start] = [{}, {}], got {}",
                config.epsilon_end, config.epsilon_start, data.epsilon
            )));
        }
        if data.discretizer.observation_size() != self.discretizer.observation_size() {
            return Err(RestoreError(format!(
                "qtable checkpoint reads observations of length {}, this learner {}",
                data.discretizer.observation_size(),
                self.discretizer.observation_size()
            )));
        }
        let states = data.discretizer.state_count();
        let (n_values, n_visits) = (data.values.len(), data.visits.len());
        let table = QValues::from_parts(states, data.values, data.visits).ok_or_else(|| {
            RestoreError(format!(
                "qtable checkpoint holds {n_values} values and {n_visits} visit counts for {states} states"
            ))
        })?;
        table
            .check_finite()
            .map_err(|e| RestoreError(format!("qtable checkpoint {e}")))?;
        let holds = config.decision_interval > 1;
        let first: HeldDecision =
            optional_section(&mut rest, holds, "qtable", "held decision that decodes")?
                .unwrap_or_default();
        let others: Vec<HeldDecision> = optional_section(
            &mut rest,
            holds && config.envs > 1,
            "qtable",
            "held decisions of its other games that decode",
        )?
        .unwrap_or_else(|| vec![HeldDecision::default(); config.envs - 1]);
        let held: Vec<HeldDecision> = std::iter::once(first).chain(others).collect();
        let damaged = |h: &HeldDecision| {
            !h.resumable(config.decision_interval)
                || h.action >= table::ACTIONS
                || h.state >= states
        };
        if held.len() != config.envs || (holds && held.iter().any(damaged)) {
            return Err(RestoreError(
                "qtable checkpoint held decision is damaged".into(),
            ));
        }
        *self = QTable {
            held,
            epsilon: data.epsilon,
            episodes: data.episodes,
            updates: data.updates,
            updates_this_episode: data.updates_this_episode,
            ..QTable::from_table(config, data.discretizer, table)
        };
        Ok(())
    }
}

//! [`TrainerState`]'s serialized layout: checkpoint format v1's one-environment layout, and the
//! other environments a checkpoint of several writes after it.

use super::schedule::RewardSchedule;
use super::{EnvEpisode, TrainerState};
use crate::sim::Action;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How [`TrainerState`] serializes: the one-environment layout of checkpoint format v1.
#[derive(Serialize, Deserialize)]
pub(super) struct OneEnvState {
    run_seed: u64,
    env_steps: u64,
    episodes: u64,
    schedule: RewardSchedule,
    rng: ChaCha8Rng,
    /// Laid out as the flat fields it replaced (bincode writes a nested struct's fields in place).
    episode: EnvEpisode,
}

impl From<TrainerState> for OneEnvState {
    fn from(s: TrainerState) -> Self {
        OneEnvState {
            run_seed: s.run_seed,
            env_steps: s.env_steps,
            episodes: s.episodes,
            schedule: s.schedule,
            rng: s.rng,
            episode: s
                .in_progress
                .into_iter()
                .next()
                .expect("at least one environment"),
        }
    }
}

impl From<OneEnvState> for TrainerState {
    fn from(s: OneEnvState) -> Self {
        TrainerState {
            run_seed: s.run_seed,
            env_steps: s.env_steps,
            // With one environment the episode in progress is the one after those finished.
            episodes_started: s.episodes + 1,
            episodes: s.episodes,
            schedule: s.schedule,
            rng: s.rng,
            in_progress: vec![s.episode],
            next_env: 0,
            round_actions: Vec::new(),
        }
    }
}

/// The part of a [`TrainerState`] of several environments that its serialized form leaves out.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OtherEnvs {
    /// Environments 1.. (environment 0's is in the state's own layout).
    in_progress: Vec<EnvEpisode>,
    next_env: u64,
    round_actions: Vec<u8>,
    episodes_started: u64,
}

impl TrainerState {
    /// What a checkpoint writes after the serialized state: `None` for one environment.
    pub fn other_envs(&self) -> Option<OtherEnvs> {
        (self.envs() > 1).then(|| OtherEnvs {
            in_progress: self.in_progress[1..].to_vec(),
            next_env: self.next_env as u64,
            round_actions: self.round_actions.iter().map(|a| a.index() as u8).collect(),
            episodes_started: self.episodes_started,
        })
    }

    /// A deserialized state (environment 0 only) with the other environments put back.
    pub fn with_other_envs(mut self, others: OtherEnvs) -> Result<TrainerState, String> {
        if let Some(&bad) = others
            .round_actions
            .iter()
            .find(|&&a| usize::from(a) >= Action::COUNT)
        {
            return Err(format!("the round in progress has action index {bad}"));
        }
        self.in_progress.extend(others.in_progress);
        self.next_env = usize::try_from(others.next_env).unwrap_or(usize::MAX);
        self.round_actions = others
            .round_actions
            .iter()
            .map(|&a| Action::from_index(a.into()))
            .collect();
        self.episodes_started = others.episodes_started;
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::presets::{LearnerConfig, LearnerKind};
    use crate::learn::registry::build_learner;
    use crate::learn::train::Trainer;
    use crate::scenario::Scenario;
    use crate::sim::World;

    fn trained(envs: usize, steps: u64) -> Trainer {
        let scenario = Scenario::load("slow-3").unwrap();
        let mut config = LearnerConfig::default();
        config.dqn.learning_starts = 100;
        config.dqn.envs = envs;
        let learner = build_learner(LearnerKind::Dqn, &config, &scenario, 1).unwrap();
        let mut trainer = Trainer::new(&scenario, learner, 1);
        for _ in 0..steps {
            trainer.step();
        }
        trainer
    }

    /// The state of one environment serializes in checkpoint format v1's layout: the
    /// counters, schedule and RNG, then the episode in progress as flat fields.
    #[test]
    fn one_env_state_keeps_the_checkpoint_layout() {
        #[derive(Serialize)]
        struct Flat<'a> {
            run_seed: u64,
            env_steps: u64,
            episodes: u64,
            schedule: &'a RewardSchedule,
            rng: &'a ChaCha8Rng,
            episode_steps: u32,
            episode_return: f64,
            loss_sum: f64,
            q_sum: f64,
            updates_in_episode: u64,
            world: World,
            episode_seed: u64,
        }
        let trainer = trained(1, 1234);
        let s = &trainer.state;
        let e = &s.in_progress[0];
        assert!(s.episodes > 0 && e.episode_steps > 0 && e.updates_in_episode > 0);
        let flat = Flat {
            run_seed: s.run_seed,
            env_steps: s.env_steps,
            episodes: s.episodes,
            schedule: &s.schedule,
            rng: &s.rng,
            episode_steps: e.episode_steps,
            episode_return: e.episode_return,
            loss_sum: e.loss_sum,
            q_sum: e.q_sum,
            updates_in_episode: e.updates_in_episode,
            world: e.world,
            episode_seed: e.episode_seed,
        };
        let bytes = bincode::serialize(s).unwrap();
        assert_eq!(bytes, bincode::serialize(&flat).unwrap());
        let back: TrainerState = bincode::deserialize(&bytes).unwrap();
        assert_eq!(&back, s);
        assert!(s.other_envs().is_none());
    }

    /// Several environments: the serialized state holds environment 0, and the rest put back
    /// gives the whole state, mid-round; a bad action index is refused.
    #[test]
    fn other_envs_complete_the_serialized_state() {
        let trainer = trained(3, 1001);
        let s = &trainer.state;
        assert_eq!((s.envs(), s.next_env), (3, 2));
        let back: TrainerState = bincode::deserialize(&bincode::serialize(s).unwrap()).unwrap();
        assert_eq!(back.envs(), 1);
        let others = s.other_envs().unwrap();
        let mut broken = others.clone();
        broken.round_actions[1] = Action::COUNT as u8;
        assert!(back.clone().with_other_envs(broken).is_err());
        assert_eq!(&back.with_other_envs(others).unwrap(), s);
    }
}

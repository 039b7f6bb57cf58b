//! The Q-table as a [`Learner`]: its policy file, live statistics, several games at once, and
//! the checkpoint (`restore`) that restores it bit for bit.

use super::*;

impl Learner for QTable {
    fn policy(&self, facts: ScenarioFacts, provenance: Provenance) -> PolicyFile {
        let payload =
            bincode::serialize(&(&self.discretizer, self.table.values(), self.table.visits()))
                .expect("the table always encodes");
        PolicyFile {
            learner: LearnerKind::Qtable,
            settings: self.config.to_toml(),
            facts,
            provenance,
            payload,
        }
    }

    fn checkpoint(&self) -> Vec<u8> {
        self.checkpoint_bytes()
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), RestoreError> {
        self.restore_checkpoint(bytes)
    }

    fn stats(&self) -> LearnerStats {
        LearnerStats {
            epsilon: self.epsilon,
            updates: self.updates,
            coverage: Some(self.table.coverage()),
        }
    }

    fn envs(&self) -> usize {
        self.config.envs
    }

    fn threads(&self) -> usize {
        self.config.threads
    }

    fn act_envs(&mut self, observations: &[f32], actions: &mut [Action], rng: &mut dyn RngCore) {
        // Each game's epsilon-greedy draw in turn, the draws `act` makes for one.
        let n = self.discretizer.observation_size();
        for (i, action) in actions.iter_mut().enumerate() {
            if let Some(a) = self.held[i].replay() {
                *action = Action::from_index(a);
                continue;
            }
            let state =
                self.caches[i].state_of(&self.discretizer, &observations[i * n..(i + 1) * n]);
            *action = Action::from_index(self.table.epsilon_greedy(state, self.epsilon, rng));
        }
    }

    fn learn_env(&mut self, env: usize, t: &Transition<'_>, _rng: &mut dyn RngCore) -> LearnReport {
        self.learn_in(env, t)
    }
}

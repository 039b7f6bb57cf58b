//! The one trait every evader implements, from the hand-written baselines to the learners.

use crate::sim::{Action, World};
use rand::RngCore;

/// What an evader perceives at a decision: the observation vector its learner is trained on, and
/// the world it encodes (hand-written evaders read positions directly; the paper's observation holds
/// the same information, normalised).
#[derive(Debug, Clone, Copy)]
pub struct Percept<'a> {
    pub observation: &'a [f32],
    pub world: &'a World,
}

/// Whether an action may explore.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActMode {
    /// The learner's best action (evaluation, replay of a saved policy).
    Greedy,
    /// The learner's behaviour policy (epsilon-greedy during training).
    Explore,
}

/// One step of experience, as a learner stores it.
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    pub observation: &'a [f32],
    pub action: Action,
    pub reward: f64,
    pub next_observation: &'a [f32],
    /// The task ended (captured, escaped, timeout): the target does not bootstrap.
    pub terminated: bool,
    /// Cut off from outside the task (a step budget): the target still bootstraps.
    pub truncated: bool,
}

/// What one learning call reports, for metrics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LearnReport {
    /// TD loss of the update (or |TD error| for the table), if an update happened.
    pub td_loss: Option<f64>,
    /// Mean Q of the updated entries / batch, if an update happened.
    pub q_mean: Option<f64>,
}

/// An evader.
pub trait Agent: Send {
    /// A short name (`flee`, `qtable`, `dqn`).
    fn name(&self) -> &str;

    /// Chooses an action. Exploration draws from `rng`, which the caller owns and seeds.
    fn act(&mut self, percept: &Percept<'_>, mode: ActMode, rng: &mut dyn RngCore) -> Action;

    /// Learns from one transition; hand-written evaders ignore it.
    fn learn(&mut self, _transition: &Transition<'_>, _rng: &mut dyn RngCore) -> LearnReport {
        LearnReport::default()
    }

    /// Marks the end of an episode (exploration schedules step here).
    fn end_episode(&mut self) {}

    /// The exploration rate now (0 for agents that do not explore).
    fn epsilon(&self) -> f64 {
        0.0
    }

    /// Env steps each decision holds its action for (action repeat); decisions are taken at
    /// steps 0, k, 2k, .. of an episode.
    fn decision_interval(&self) -> usize {
        1
    }
}

/// Live numbers a learner reports to metrics and the dashboard.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LearnerStats {
    /// Current exploration rate.
    pub epsilon: f64,
    /// Parameter updates so far.
    pub updates: u64,
    /// Share of table states visited at least once (tabular learners only).
    pub coverage: Option<f64>,
}

/// Why a checkpoint or policy could not be restored.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RestoreError(pub String);

/// The next of a checkpoint's optional trailing sections, which a learner writes only when its
/// settings use it: decoded from `rest` when `present`, else `None`. One that does not decode is
/// the one-line error "`<learner>` checkpoint has no `<what>`: why".
pub(crate) fn optional_section<T: serde::de::DeserializeOwned>(
    rest: &mut &[u8],
    present: bool,
    learner: &str,
    what: &str,
) -> Result<Option<T>, RestoreError> {
    if !present {
        return Ok(None);
    }
    bincode::deserialize_from(rest)
        .map(Some)
        .map_err(|e| RestoreError(format!("{learner} checkpoint has no {what}: {e}")))
}

/// An evader that learns, and can be saved as a policy and checkpointed whole.
pub trait Learner: Agent {
    /// The greedy policy as a file (settings, scenario facts, parameters).
    fn policy(
        &self,
        facts: crate::agents::policy::ScenarioFacts,
        provenance: crate::agents::policy::Provenance,
    ) -> crate::agents::policy::PolicyFile;

    /// Everything this learner's future depends on (weights, target network, optimiser moments,
    /// replay buffer, table and visit counts, exploration and update counters), as bytes.
    fn checkpoint(&self) -> Vec<u8>;

    /// Restores a [`Learner::checkpoint`] taken from a learner built with the same settings.
    fn restore(&mut self, bytes: &[u8]) -> Result<(), RestoreError>;

    /// Live statistics.
    fn stats(&self) -> LearnerStats;

    /// How many environments the trainer steps together for this learner (the DQN's `envs`,
    /// `docs/learners.md`); 1 for a learner that collects from one. With more than one, the trainer
    /// asks for every environment's action at once ([`Learner::act_envs`]) and says which
    /// environment each transition comes from ([`Learner::learn_env`]).
    fn envs(&self) -> usize {
        1
    }

    /// Threads the batched simulator of [`Learner::envs`] environments steps them on (their
    /// results do not depend on it).
    fn threads(&self) -> usize {
        1
    }

    /// Exploring actions for `actions.len()` environments at once, from their observations laid
    /// end to end (environment `i`'s at `observations[i * n..(i + 1) * n]`), drawing from `rng`
    /// environment by environment. The trainer calls it only when [`Learner::envs`] is above 1;
    /// a learner of one environment is asked through [`Agent::act`] instead.
    fn act_envs(&mut self, _observations: &[f32], _actions: &mut [Action], _rng: &mut dyn RngCore) {
        unreachable!("{} collects from one environment", self.name())
    }

    /// [`Agent::learn`] for a transition of environment `env` (below [`Learner::envs`]), whose
    /// multi-step state (an n-step window) is its own.
    fn learn_env(
        &mut self,
        env: usize,
        transition: &Transition<'_>,
        rng: &mut dyn RngCore,
    ) -> LearnReport {
        debug_assert_eq!(env, 0, "{} collects from one environment", self.name());
        self.learn(transition, rng)
    }
}

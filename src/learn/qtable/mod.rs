//! The tabular Q-learner of paper eq. 13: observations are discretized into table states (a
//! hand-made feature grid or a k-means codebook), actions are chosen epsilon-greedily, and each
//! transition updates one entry.
//!
//! Reading order: [`QTableConfig`] (settings, paper defaults, and [`QTableSettings`], their
//! checked form, in `config`), [`build`] (the constructor the experiment layer calls), [`QTable`]
//! (the agent: construction, acting and learning here; its policy file, statistics and several
//! games at once in `learner`; its checkpoint, written and checked before it is taken, in
//! `restore`). The tabular core, free of the game, is [`table::QValues`]; the discretizers are in
//! [`grid`] and [`kmeans`], held as a [`FittedDiscretizer`] (`discretizer`), each game's last
//! observation and its state in a one-slot cache (`cache`).
//!
//! Exploration: epsilon starts at the paper's exploration factor 0.5 and after every training
//! episode (an episode in which the learner updated at least once, so evaluation episodes do not
//! count) becomes `max(epsilon_end, epsilon * epsilon_decay)`.

mod cache;
mod config;
mod discretizer;
pub mod grid;
pub mod kmeans;
mod learner;
mod restore;
pub mod table;

use cache::StateCache;
pub use config::*;
pub use discretizer::FittedDiscretizer;

use crate::agents::policy::{LearnerKind, PolicyError, PolicyFile, Provenance, ScenarioFacts};
use crate::agents::{
    optional_section, ActMode, Agent, LearnReport, Learner, LearnerStats, Percept, RestoreError,
    Transition,
};
use crate::learn::held::{discount_after, GreedyHold, HeldStep};
use crate::scenario::Scenario;
use crate::sim::Action;
use grid::GridDiscretizer;
use rand::RngCore;
use serde::{Deserialize, Serialize};
use table::{QValues, UpdateRule};

/// Name of this learner in policy files and metrics.
pub const LEARNER_NAME: &str = "qtable";

/// Maps an observation vector to a table state. Implementations must not allocate in `state`.
pub trait Discretizer {
    /// Number of states; every [`Discretizer::state`] is below it.
    fn state_count(&self) -> usize;
    /// The state of observation `obs`.
    fn state(&self, obs: &[f32]) -> usize;
}

/// Why a Q-table learner could not be built or loaded. One line each, naming the problem.
#[derive(Debug, thiserror::Error)]
pub enum QTableError {
    /// A setting is out of range: `qtable.learning_rate must be in (0, 1], got 1.5`.
    #[error("{key} {message}")]
    Invalid { key: String, message: String },
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The policy file decodes but its settings or payload do not hold together.
    #[error("policy {origin}: {message}")]
    BadPayload { origin: String, message: String },
    #[error(transparent)]
    Fit(#[from] kmeans::FitError),
}

/// The tabular Q-learner (eq. 13) as an evader.
#[derive(Debug, Clone)]
pub struct QTable {
    config: QTableSettings,
    rule: UpdateRule,
    discretizer: FittedDiscretizer,
    table: QValues,
    /// Current exploration rate epsilon.
    epsilon: f64,
    /// Training episodes finished (ones with at least one update).
    episodes: u64,
    /// Updates so far.
    updates: u64,
    updates_this_episode: u64,
    /// Each game's last observation and its state.
    caches: Vec<StateCache>,
    /// Each game's decision being held while training (`decision_interval` > 1).
    held: Vec<HeldDecision>,
    /// The greedy decision held between decision steps when playing.
    greedy_held: GreedyHold,
    /// omega^len for a held decision of len steps, len in 0..=k, as eq. 13 over held decisions
    /// bootstraps (computed once: the update runs every decision).
    held_discounts: Vec<f32>,
}

/// A training decision in progress: its table state and action.
type HeldDecision = crate::learn::held::HeldDecision<usize, usize>;

/// The learner for `config` on `scenario`: validates the settings, builds the grid or fits the
/// k-means codebook (seeded from `seed`, deterministic), and starts from a table of zeros.
pub fn build(config: &QTableConfig, scenario: &Scenario, seed: u64) -> Result<QTable, QTableError> {
    let settings = config.check()?;
    let discretizer = match &settings.discretizer {
        DiscretizerConfig::Grid(g) => FittedDiscretizer::Grid(GridDiscretizer::new(g, scenario)),
        DiscretizerConfig::KMeans(k) => FittedDiscretizer::KMeans(kmeans::fit(k, scenario, seed)?),
    };
    Ok(QTable::new(settings, discretizer))
}

impl QTable {
    /// A fresh learner (all Q = 0) of checked settings ([`QTableConfig::check`]) over an
    /// already fitted discretizer.
    pub fn new(settings: QTableSettings, discretizer: FittedDiscretizer) -> Self {
        let table = QValues::new(discretizer.state_count());
        Self::from_table(settings, discretizer, table)
    }

    fn from_table(config: QTableSettings, discretizer: FittedDiscretizer, table: QValues) -> Self {
        let caches = vec![StateCache::new(discretizer.observation_size()); config.envs];
        let decision_interval = config.decision_interval;
        let held = vec![HeldDecision::default(); config.envs];
        let held_discounts = (0..=decision_interval)
            .map(|len| discount_after(config.discount, len) as f32)
            .collect();
        QTable {
            rule: UpdateRule {
                learning_rate: config.learning_rate as f32,
                discount: config.discount as f32,
            },
            epsilon: config.epsilon_start,
            config,
            discretizer,
            table,
            episodes: 0,
            updates: 0,
            updates_this_episode: 0,
            caches,
            held,
            greedy_held: GreedyHold::new(decision_interval),
            held_discounts,
        }
    }

    /// Loads a saved policy for use on `scenario`; `origin` names the source in errors. Checks the
    /// learner name, the scenario facts, the settings, and that the table fits the discretizer. The
    /// loaded learner explores at `epsilon_end` if trained further.
    pub fn from_policy(
        policy: &PolicyFile,
        scenario: &Scenario,
        origin: &str,
    ) -> Result<QTable, QTableError> {
        policy.expect_learner(LearnerKind::Qtable, origin)?;
        policy.facts.check(scenario, origin)?;
        let bad = |message: String| QTableError::BadPayload {
            origin: origin.to_string(),
            message,
        };
        let config = QTableSettings::from_toml(&policy.settings)
            .map_err(|e| bad(format!("bad settings: {e}")))?;
        let (discretizer, values, visits): (FittedDiscretizer, Vec<f32>, Vec<u32>) =
            bincode::deserialize(&policy.payload)
                .map_err(|e| bad(format!("payload does not decode: {e}")))?;
        discretizer.check(scenario).map_err(bad)?;
        let states = discretizer.state_count();
        let (n_values, n_visits) = (values.len(), visits.len());
        let table = QValues::from_parts(states, values, visits).ok_or_else(|| {
            bad(format!(
                "table holds {n_values} values and {n_visits} visit counts, the discretizer needs {states} states x {} actions = {}",
                table::ACTIONS,
                states * table::ACTIONS
            ))
        })?;
        table.check_finite().map_err(bad)?;
        let mut learner = QTable::from_table(config, discretizer, table);
        learner.epsilon = learner.config.epsilon_end;
        Ok(learner)
    }

    pub fn config(&self) -> &QTableConfig {
        self.config.config()
    }

    pub fn discretizer(&self) -> &FittedDiscretizer {
        &self.discretizer
    }

    /// The table Q(s, a) with its visit counts.
    pub fn table(&self) -> &QValues {
        &self.table
    }

    /// The state an observation falls in.
    pub fn state_of(&self, obs: &[f32]) -> usize {
        self.discretizer.state(obs)
    }

    /// Training episodes finished so far.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }
}

impl QTable {
    /// Learns from a step of game `env` (eq. 13; over held decisions when k > 1).
    fn learn_in(&mut self, env: usize, t: &Transition<'_>) -> LearnReport {
        let k = self.config.decision_interval;
        // The decision's steps add up until k are played or the episode ends (with k = 1 every
        // step is one); then one update, discounting the bootstrap by omega^len.
        let held = &mut self.held[env];
        if !held.is_open() {
            held.state = self.caches[env].state_of(&self.discretizer, t.observation);
            held.action = t.action.index();
        }
        let Some(done) = held.play(HeldStep {
            interval: k,
            discount: self.config.discount,
            reward: t.reward,
            terminated: t.terminated,
            truncated: t.truncated,
        }) else {
            return LearnReport::default();
        };
        let rule = UpdateRule {
            discount: self.held_discounts[done.len],
            ..self.rule
        };
        let (state, action, reward) = (held.state, held.action, done.reward);
        // eq. 13 bootstraps from s' unless the task ended; a truncated step (cut off from outside
        // the task) still bootstraps, because the game would have gone on.
        let next = (!t.terminated)
            .then(|| self.caches[env].state_of(&self.discretizer, t.next_observation));
        let update = self.table.update(state, action, reward as f32, next, rule);
        self.updates += 1;
        self.updates_this_episode += 1;
        LearnReport {
            td_loss: Some(f64::from(update.td_error.abs())),
            q_mean: Some(f64::from(update.value)),
        }
    }
}

impl Agent for QTable {
    fn name(&self) -> &str {
        LEARNER_NAME
    }

    fn decision_interval(&self) -> usize {
        self.config.decision_interval
    }

    fn act(&mut self, percept: &Percept<'_>, mode: ActMode, rng: &mut dyn RngCore) -> Action {
        let k = self.config.decision_interval;
        if k > 1 {
            match mode {
                ActMode::Explore => {
                    if let Some(a) = self.held[0].replay() {
                        return Action::from_index(a);
                    }
                }
                ActMode::Greedy => {
                    if let Some(a) = self.greedy_held.at(percept.world.step) {
                        return a;
                    }
                }
            }
        }
        let state = self.caches[0].state_of(&self.discretizer, percept.observation);
        let action = match mode {
            ActMode::Greedy => self.table.greedy(state),
            ActMode::Explore => self.table.epsilon_greedy(state, self.epsilon, rng),
        };
        let action = Action::from_index(action);
        if mode == ActMode::Greedy {
            self.greedy_held.hold(action);
        }
        action
    }

    fn learn(&mut self, t: &Transition<'_>, _rng: &mut dyn RngCore) -> LearnReport {
        self.learn_in(0, t)
    }

    fn end_episode(&mut self) {
        // Only episodes that trained move the schedule: a greedy evaluation episode played with
        // this learner must not use up exploration.
        if self.updates_this_episode > 0 {
            self.episodes += 1;
            self.epsilon = (self.epsilon * self.config.epsilon_decay).max(self.config.epsilon_end);
        }
        self.updates_this_episode = 0;
    }

    fn epsilon(&self) -> f64 {
        self.epsilon
    }
}

//! The tabular Q-learner of paper eq. 13: observations are discretized into table states (a
//! hand-made feature grid or a k-means codebook), actions are chosen epsilon-greedily, and each
//! transition updates one entry.
//!
//! Reading order: [`QTableConfig`] (settings, paper defaults, validation), [`build`] (the
//! constructor the experiment layer calls), [`QTable`] (the agent: act, learn, save, restore). The
//! tabular core, free of the game, is [`table::QValues`]; the discretizers are in [`grid`] and
//! [`kmeans`].
//!
//! Exploration: epsilon starts at the paper's exploration factor 0.5 and after every training
//! episode (an episode in which the learner updated at least once, so evaluation episodes do not
//! count) becomes `max(epsilon_end, epsilon * epsilon_decay)`.

pub mod grid;
pub mod kmeans;
pub mod table;

use crate::agents::policy::{LearnerKind, PolicyError, PolicyFile, Provenance, ScenarioFacts};
use crate::agents::{
    optional_section, ActMode, Agent, LearnReport, Learner, LearnerStats, Percept, RestoreError,
    Transition,
};
use crate::learn::held::{GreedyHold, HeldStep};
use crate::scenario::Scenario;
use crate::sim::Action;
use grid::{GridConfig, GridDiscretizer};
use kmeans::{KMeansCodebook, KMeansConfig};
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

/// Which discretizer turns observations into table states, with its settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum DiscretizerConfig {
    /// The hand-made feature grid (see [`grid`]).
    Grid(GridConfig),
    /// A k-means codebook fitted on baseline evaders' observations (see [`kmeans`]).
    #[serde(rename = "kmeans")]
    KMeans(KMeansConfig),
}

impl Default for DiscretizerConfig {
    fn default() -> Self {
        DiscretizerConfig::Grid(GridConfig::default())
    }
}

/// Settings of the tabular learner. Defaults are the paper's values where it gives them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QTableConfig {
    /// Learning rate of eq. 13 (the paper's "update rate" epsilon): 0.1 in the paper.
    pub learning_rate: f64,
    /// omega: discount factor, 0.9 in the paper.
    pub discount: f64,
    /// Exploration rate of the first episode: the paper's exploration factor, 0.5.
    pub epsilon_start: f64,
    /// Floor the exploration rate decays to (not given in the paper).
    pub epsilon_end: f64,
    /// Multiplicative decay per training episode: `epsilon <- max(epsilon_end, epsilon * decay)`.
    /// The default 0.999 reaches the floor after about 3,200 episodes (some 350k env steps on
    /// slow-3); 1 keeps epsilon at `epsilon_start` (the paper's fixed exploration factor).
    pub epsilon_decay: f64,
    /// How observations become states: `{ kind = "grid", ... }` or `{ kind = "kmeans", k = 256, ... }`.
    pub discretizer: DiscretizerConfig,
    /// Env steps each decision holds its action for (as the DQN's `decision_interval`): the
    /// table decides at steps 0, k, 2k, .. and updates once per decision, with the return
    /// `sum_j omega^j r_j` over its steps and the bootstrap discounted by `omega^k` (eq. 13 over
    /// a held decision).
    #[serde(skip_serializing_if = "is_one")]
    pub decision_interval: usize,
    /// Games the trainer steps together as one batched simulator (`learn::train`): every game's
    /// action at a round's start, then each game's steps update the one table in the order they
    /// were taken, game 0 first. Each game holds its own decision.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub envs: usize,
    /// Threads the batched simulator steps those games on (the results do not depend on it).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub threads: usize,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

/// Longest a Q-table decision may hold its action, in env steps.
pub const MAX_DECISION_INTERVAL: usize = 1000;
/// Most games a table may learn from at once (`envs`).
pub const MAX_ENVS: usize = 4096;
/// Most threads a batched simulator may take (`threads`).
pub const MAX_THREADS: usize = 256;

impl Default for QTableConfig {
    fn default() -> Self {
        QTableConfig {
            learning_rate: 0.1,
            discount: 0.9,
            epsilon_start: 0.5,
            epsilon_end: 0.02,
            epsilon_decay: 0.999,
            discretizer: DiscretizerConfig::default(),
            decision_interval: 1,
            envs: 1,
            threads: 1,
        }
    }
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

impl QTableConfig {
    /// Checks every value once, at the edge; the error names the key and the value.
    pub fn validate(&self) -> Result<(), QTableError> {
        let bad = |key: &str, message: String| QTableError::Invalid {
            key: format!("qtable.{key}"),
            message,
        };
        let in_unit = |key: &str, v: f64, low_open: bool| {
            let ok = if low_open {
                v > 0.0 && v <= 1.0
            } else {
                (0.0..=1.0).contains(&v)
            };
            if ok {
                Ok(())
            } else {
                let low = if low_open { "(0" } else { "[0" };
                Err(bad(key, format!("must be in {low}, 1], got {v}")))
            }
        };
        in_unit("learning_rate", self.learning_rate, true)?;
        in_unit("discount", self.discount, false)?;
        in_unit("epsilon_start", self.epsilon_start, false)?;
        in_unit("epsilon_end", self.epsilon_end, false)?;
        in_unit("epsilon_decay", self.epsilon_decay, true)?;
        if self.epsilon_end > self.epsilon_start {
            return Err(bad(
                "epsilon_end",
                format!(
                    "must not exceed epsilon_start = {}, got {}",
                    self.epsilon_start, self.epsilon_end
                ),
            ));
        }
        if !(1..=MAX_DECISION_INTERVAL).contains(&self.decision_interval) {
            return Err(bad(
                "decision_interval",
                format!(
                    "must be in 1..={MAX_DECISION_INTERVAL}, got {}",
                    self.decision_interval
                ),
            ));
        }
        if !(1..=MAX_ENVS).contains(&self.envs) {
            return Err(bad(
                "envs",
                format!("must be in 1..={MAX_ENVS}, got {}", self.envs),
            ));
        }
        if !(1..=MAX_THREADS).contains(&self.threads) {
            return Err(bad(
                "threads",
                format!("must be in 1..={MAX_THREADS}, got {}", self.threads),
            ));
        }
        let checked = match &self.discretizer {
            DiscretizerConfig::Grid(g) => g.validate("qtable.discretizer"),
            DiscretizerConfig::KMeans(k) => k.validate("qtable.discretizer"),
        };
        checked.map_err(|(key, message)| QTableError::Invalid { key, message })
    }

    /// The settings as TOML text (what a policy file and a run folder store).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("the config always serializes")
    }

    /// Parses and validates TOML text.
    pub fn from_toml(text: &str) -> Result<QTableConfig, QTableError> {
        let config: QTableConfig = toml::from_str(text).map_err(|e| QTableError::Invalid {
            key: "qtable".into(),
            message: format!("settings do not parse: {}", e.message().replace('\n', " ")),
        })?;
        config.validate()?;
        Ok(config)
    }
}

/// A discretizer as fitted for one scenario: what a policy stores to reproduce the table's states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FittedDiscretizer {
    /// The feature grid, with the scales it reads the scenario's observation with.
    Grid(GridDiscretizer),
    /// The fitted centroids.
    KMeans(KMeansCodebook),
}

impl FittedDiscretizer {
    /// Length of the observation vectors it reads.
    pub fn observation_size(&self) -> usize {
        match self {
            FittedDiscretizer::Grid(g) => g.observation_size(),
            FittedDiscretizer::KMeans(k) => k.dim(),
        }
    }

    /// Whether it reads `scenario`'s observation vector; the error says what differs.
    pub fn check(&self, scenario: &Scenario) -> Result<(), String> {
        let size = scenario.observation_size();
        if self.observation_size() != size {
            return Err(format!(
                "discretizer reads observations of length {}, scenario `{}` has {size}",
                self.observation_size(),
                scenario.name
            ));
        }
        if let FittedDiscretizer::Grid(g) = self {
            let o = &scenario.observation;
            if g.layout() != o.layout
                || g.pursuers() != scenario.pursuers
                || g.time_aware() != o.time_aware
            {
                return Err(format!(
                    "grid was built for layout {} with {} pursuers (time-aware {}), scenario `{}` has {} with {} (time-aware {})",
                    g.layout().as_str(),
                    g.pursuers(),
                    g.time_aware(),
                    scenario.name,
                    o.layout.as_str(),
                    scenario.pursuers,
                    o.time_aware
                ));
            }
        }
        Ok(())
    }
}

impl Discretizer for FittedDiscretizer {
    fn state_count(&self) -> usize {
        match self {
            FittedDiscretizer::Grid(g) => g.state_count(),
            FittedDiscretizer::KMeans(k) => k.state_count(),
        }
    }

    #[inline]
    fn state(&self, obs: &[f32]) -> usize {
        match self {
            FittedDiscretizer::Grid(g) => g.state(obs),
            FittedDiscretizer::KMeans(k) => k.state(obs),
        }
    }
}

/// The state of the last observation discretized. A step's `act` and `learn` see the same
/// observation (and the next step's `act` sees this step's s'), so with this one slot each env step
/// discretizes once. The key is the observation's exact bits, so a hit can never be wrong.
#[derive(Debug, Clone)]
struct StateCache {
    observation: Vec<f32>,
    state: usize,
    valid: bool,
}

impl StateCache {
    fn new(observation_size: usize) -> Self {
        StateCache {
            observation: vec![0.0; observation_size],
            state: 0,
            valid: false,
        }
    }

    #[inline]
    fn state_of(&mut self, discretizer: &FittedDiscretizer, obs: &[f32]) -> usize {
        let same = self.valid
            && self.observation.len() == obs.len()
            && self
                .observation
                .iter()
                .zip(obs)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        if same {
            return self.state;
        }
        let state = discretizer.state(obs);
        self.valid = self.observation.len() == obs.len();
        if self.valid {
            self.observation.copy_from_slice(obs);
            self.state = state;
        }
        state
    }
}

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

/// The tabular Q-learner (eq. 13) as an evader.
#[derive(Debug, Clone)]
pub struct QTable {
    config: QTableConfig,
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
    config.validate()?;
    let discretizer = match &config.discretizer {
        DiscretizerConfig::Grid(g) => FittedDiscretizer::Grid(GridDiscretizer::new(g, scenario)),
        DiscretizerConfig::KMeans(k) => FittedDiscretizer::KMeans(kmeans::fit(k, scenario, seed)?),
    };
    Ok(QTable::new(config.clone(), discretizer))
}

impl QTable {
    /// A fresh learner (all Q = 0) over an already fitted discretizer; `config` must be valid.
    pub fn new(config: QTableConfig, discretizer: FittedDiscretizer) -> Self {
        let table = QValues::new(discretizer.state_count());
        Self::from_table(config, discretizer, table)
    }

    fn from_table(config: QTableConfig, discretizer: FittedDiscretizer, table: QValues) -> Self {
        let caches = vec![StateCache::new(discretizer.observation_size()); config.envs];
        let decision_interval = config.decision_interval;
        let held = vec![HeldDecision::default(); config.envs];
        let held_discounts = (0..=decision_interval)
            .map(|len| config.discount.powi(len as i32) as f32)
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
        let config = QTableConfig::from_toml(&policy.settings)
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
        let mut learner = QTable::from_table(config, discretizer, table);
        learner.epsilon = learner.config.epsilon_end;
        Ok(learner)
    }

    pub fn config(&self) -> &QTableConfig {
        &self.config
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
        let (state, action, reward, rule) = if k == 1 {
            let state = self.caches[env].state_of(&self.discretizer, t.observation);
            (state, t.action.index(), t.reward, self.rule)
        } else {
            // The decision's steps add up until k are played or the episode ends; then one
            // update, discounting the bootstrap by omega^k.
            if !self.held[env].is_open() {
                self.held[env].state = self.caches[env].state_of(&self.discretizer, t.observation);
                self.held[env].action = t.action.index();
            }
            let Some(done) = self.held[env].play(HeldStep {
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
            (
                self.held[env].state,
                self.held[env].action,
                done.reward,
                rule,
            )
        };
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
                ActMode::Explore if self.held[0].is_open() => {
                    return Action::from_index(self.held[0].action)
                }
                ActMode::Greedy => {
                    if let Some(a) = self.greedy_held.at(percept.world.step) {
                        return a;
                    }
                }
                ActMode::Explore => {}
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

    fn restore(&mut self, bytes: &[u8]) -> Result<(), RestoreError> {
        let mut rest = bytes;
        let data: CheckpointData = bincode::deserialize_from(&mut rest)
            .map_err(|e| RestoreError(format!("qtable checkpoint does not decode: {e}")))?;
        let config = QTableConfig::from_toml(&data.settings)
            .map_err(|e| RestoreError(format!("qtable checkpoint has bad settings: {e}")))?;
        if config != self.config {
            return Err(RestoreError(
                "qtable checkpoint was taken with different settings than this learner's".into(),
            ));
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
            h.len >= config.decision_interval
                || h.action >= table::ACTIONS
                || h.state >= states
                || !h.reward.is_finite()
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
            if self.config.decision_interval > 1 && self.held[i].is_open() {
                *action = Action::from_index(self.held[i].action);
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

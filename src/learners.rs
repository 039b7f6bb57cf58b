//! Learner factory (placeholder until the tabular and DQN learners land): builds learners by kind
//! from a `[qtable]` / `[dqn]` config, and greedy agents from policy files.
//!
//! The learner here is a small hashed-grid Q-learner standing in for both kinds, so that the run,
//! eval and compare machinery can be exercised end to end.

use crate::agent::{
    ActMode, Agent, LearnReport, Learner, LearnerStats, Percept, RestoreError, Transition,
};
use crate::policy::{PolicyError, PolicyFile, Provenance, ScenarioFacts};
use crate::scenario::Scenario;
use crate::sim::Action;
use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

/// Which learner to train.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LearnerKind {
    Qtable,
    Dqn,
}

impl LearnerKind {
    pub fn as_str(self) -> &'static str {
        match self {
            LearnerKind::Qtable => "qtable",
            LearnerKind::Dqn => "dqn",
        }
    }
}

/// Why a learner could not be built.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    #[error("learner config {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("learner config: {key} {message}")]
    Invalid { key: &'static str, message: String },
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error("{0}")]
    Restore(String),
}

/// State discretizer family.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum DiscretizerKind {
    Grid,
    Kmeans,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiscretizerConfig {
    pub kind: DiscretizerKind,
    pub bins: u32,
}

impl Default for DiscretizerConfig {
    fn default() -> Self {
        DiscretizerConfig {
            kind: DiscretizerKind::Grid,
            bins: 4,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QTableConfig {
    pub learning_rate: f64,
    pub discount: f64,
    pub epsilon: f64,
    pub discretizer: DiscretizerConfig,
}

impl Default for QTableConfig {
    fn default() -> Self {
        QTableConfig {
            learning_rate: 0.1,
            discount: 0.9,
            epsilon: 0.5,
            discretizer: DiscretizerConfig::default(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    pub learning_rate: f64,
    pub discount: f64,
    pub epsilon: f64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            learning_rate: 0.05,
            discount: 0.9,
            epsilon: 0.5,
        }
    }
}

/// `[qtable]` and `[dqn]` tables of a --config TOML file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    pub qtable: QTableConfig,
    pub dqn: DqnConfig,
}

impl LearnerConfig {
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, LearnerError> {
        let c: LearnerConfig = toml::from_str(text).map_err(|e| LearnerError::Parse {
            origin: origin.to_string(),
            message: e.message().to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("config serializes")
    }

    pub fn validate(&self) -> Result<(), LearnerError> {
        let unit = |key, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(LearnerError::Invalid {
                    key,
                    message: format!("must be in [0, 1], got {v}"),
                })
            }
        };
        unit("qtable.learning_rate", self.qtable.learning_rate)?;
        unit("qtable.discount", self.qtable.discount)?;
        unit("qtable.epsilon", self.qtable.epsilon)?;
        unit("dqn.learning_rate", self.dqn.learning_rate)?;
        unit("dqn.discount", self.dqn.discount)?;
        unit("dqn.epsilon", self.dqn.epsilon)?;
        if !(2..=16).contains(&self.qtable.discretizer.bins) {
            return Err(LearnerError::Invalid {
                key: "qtable.discretizer.bins",
                message: format!("must be in 2..=16, got {}", self.qtable.discretizer.bins),
            });
        }
        Ok(())
    }
}

const TABLE: usize = 1 << 14;

#[derive(Clone, Debug, Serialize, Deserialize)]
struct Table {
    name: String,
    learning_rate: f64,
    discount: f64,
    epsilon: f64,
    bins: u32,
    q: Vec<f64>,
    updates: u64,
}

impl Table {
    fn state(&self, obs: &[f32]) -> usize {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for &x in obs {
            let b = (((f64::from(x) + 1.0) * 0.5).clamp(0.0, 0.999) * f64::from(self.bins)) as u64;
            h ^= b;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        (h as usize) % TABLE
    }

    fn best(&self, s: usize) -> usize {
        let row = &self.q[s * Action::COUNT..(s + 1) * Action::COUNT];
        (0..Action::COUNT)
            .max_by(|&a, &b| row[a].total_cmp(&row[b]).then(b.cmp(&a)))
            .unwrap()
    }
}

impl Agent for Table {
    fn name(&self) -> &str {
        &self.name
    }
    fn act(&mut self, p: &Percept<'_>, mode: ActMode, rng: &mut dyn RngCore) -> Action {
        if mode == ActMode::Explore && rng.random::<f64>() < self.epsilon {
            return Action::from_index(rng.random_range(0..Action::COUNT));
        }
        Action::from_index(self.best(self.state(p.observation)))
    }
    fn learn(&mut self, t: &Transition<'_>, _rng: &mut dyn RngCore) -> LearnReport {
        let s = self.state(t.observation);
        let s2 = self.state(t.next_observation);
        let next = if t.terminated {
            0.0
        } else {
            self.q[s2 * Action::COUNT + self.best(s2)]
        };
        let i = s * Action::COUNT + t.action.index();
        let td = t.reward + self.discount * next - self.q[i];
        self.q[i] += self.learning_rate * td;
        self.updates += 1;
        LearnReport {
            td_loss: Some(td.abs()),
            q_mean: Some(self.q[i]),
        }
    }
    fn end_episode(&mut self) {
        self.epsilon = (self.epsilon * 0.99).max(0.05);
    }
    fn epsilon(&self) -> f64 {
        self.epsilon
    }
}

impl Learner for Table {
    fn policy(&self, facts: ScenarioFacts, provenance: Provenance) -> PolicyFile {
        PolicyFile {
            learner: self.name.clone(),
            settings: String::new(),
            facts,
            provenance,
            payload: bincode::serialize(self).unwrap(),
        }
    }
    fn checkpoint(&self) -> Vec<u8> {
        bincode::serialize(self).unwrap()
    }
    fn restore(&mut self, bytes: &[u8]) -> Result<(), RestoreError> {
        *self = bincode::deserialize(bytes).map_err(|e| RestoreError(e.to_string()))?;
        Ok(())
    }
    fn stats(&self) -> LearnerStats {
        LearnerStats {
            epsilon: self.epsilon,
            updates: self.updates,
            coverage: None,
        }
    }
}

/// A learner of `kind` for `scenario`, initialised from `seed`.
pub fn build_learner(
    kind: LearnerKind,
    config: &LearnerConfig,
    _scenario: &Scenario,
    _seed: u64,
) -> Result<Box<dyn Learner>, LearnerError> {
    config.validate()?;
    let (lr, discount, epsilon) = match kind {
        LearnerKind::Qtable => (
            config.qtable.learning_rate,
            config.qtable.discount,
            config.qtable.epsilon,
        ),
        LearnerKind::Dqn => (
            config.dqn.learning_rate,
            config.dqn.discount,
            config.dqn.epsilon,
        ),
    };
    Ok(Box::new(Table {
        name: kind.as_str().into(),
        learning_rate: lr,
        discount,
        epsilon,
        bins: config.qtable.discretizer.bins,
        q: vec![0.0; TABLE * Action::COUNT],
        updates: 0,
    }))
}

/// A greedy agent from a policy file (checks learner kind and scenario facts).
pub fn agent_from_policy(
    file: &PolicyFile,
    scenario: &Scenario,
    origin: &str,
) -> Result<Box<dyn Agent>, LearnerError> {
    file.facts.check(scenario, origin)?;
    let t: Table = bincode::deserialize(&file.payload)
        .map_err(|e| LearnerError::Restore(format!("{origin}: {e}")))?;
    Ok(Box::new(t))
}

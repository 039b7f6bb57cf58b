//! Which learner to build, with which settings: the one place the CLI, the experiment engine and
//! the dashboard get a learner or a trained policy from.

use crate::agent::{Agent, Learner};
use crate::dqn::agent::{Dqn, DqnConfig, DqnConfigError, GreedyDqn};
use crate::evaders::BaselineKind;
use crate::policy::{PolicyError, PolicyFile};
use crate::qtable::{self, DiscretizerConfig, QTable, QTableConfig, QTableError};
use crate::scenario::{Regime, Scenario};
use crate::train::selection::SelectionConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use crate::policy::LearnerKind;

/// The Q-table's state discretizer family, as `--discretizer` names it (its settings come from
/// the learner config).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum DiscretizerKind {
    /// The hand-made feature grid.
    Grid,
    /// The k-means codebook.
    Kmeans,
}

impl DiscretizerKind {
    /// The CLI and label spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            DiscretizerKind::Grid => "grid",
            DiscretizerKind::Kmeans => "kmeans",
        }
    }

    /// The kind of a discretizer config.
    pub fn of(config: &DiscretizerConfig) -> DiscretizerKind {
        match config {
            DiscretizerConfig::Grid(_) => DiscretizerKind::Grid,
            DiscretizerConfig::KMeans(_) => DiscretizerKind::Kmeans,
        }
    }
}

/// The agent's name in folder names and reports: `dqn`, or `qtable-<discretizer>`.
pub fn agent_label(kind: LearnerKind, learner: &LearnerConfig) -> String {
    match kind {
        LearnerKind::Qtable => format!(
            "qtable-{}",
            DiscretizerKind::of(&learner.qtable.discretizer).as_str()
        ),
        LearnerKind::Dqn => "dqn".into(),
    }
}

/// A named set of learner settings, the base a `--config` file's keys override.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The paper's settings where it gives them (discount 0.9, epsilon from 0.5, one-step
    /// targets, the last snapshot as the policy), and this project's first defaults elsewhere.
    Paper,
    /// The defaults chosen by the sweep in the README ("The evader that wins"): a longer
    /// horizon (discount, n-step returns), stable targets and step sizes, and the best validated
    /// snapshot as the policy.
    #[default]
    Tuned,
}

impl Preset {
    pub fn as_str(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Tuned => "tuned",
        }
    }
}

/// Learner settings: the `[qtable]` and `[dqn]` tables of a `--config` file. Every field has a
/// default; unknown keys are refused.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerConfig {
    pub qtable: QTableConfig,
    pub dqn: DqnConfig,
    /// Snapshot selection on validation episodes (off in configs written before it existed).
    #[serde(
        default = "SelectionConfig::off",
        skip_serializing_if = "SelectionConfig::is_off"
    )]
    pub selection: SelectionConfig,
}

/// Why a learner could not be built or loaded. One line each.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    #[error("config {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("config: {0}")]
    QTable(#[from] QTableError),
    #[error("config: {0}")]
    Dqn(#[from] DqnConfigError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
}

impl LearnerError {
    /// The same error naming the file it came from, so a refused `--config` file is named.
    pub fn in_file(self, origin: &str) -> LearnerError {
        let message = match &self {
            LearnerError::QTable(e) => e.to_string(),
            LearnerError::Dqn(e) => e.to_string(),
            LearnerError::Parse { origin: o, message } if o == "config" => message.clone(),
            _ => return self,
        };
        LearnerError::Parse {
            origin: origin.to_string(),
            message,
        }
    }
}

impl LearnerConfig {
    /// The settings of `preset` for a game of `regime`.
    pub fn preset(preset: Preset, regime: Regime) -> Self {
        let mut c = LearnerConfig::default();
        if preset == Preset::Paper {
            return c;
        }
        // Measured in the README's sweep ("The evader that wins"): the best of the snapshots
        // validated every 250k env steps helps in both regimes. In the slow one a 100-step
        // horizon (discount 0.99) with 5-step returns helps too; in the fast one, where success
        // comes within the first minute or not at all, it hurts, and the paper's discount stays.
        // Polyak targets, larger batches, a decaying step size, Double DQN and slower exploration
        // were measured on top and did not help. Holding each decision for 4 steps (a drive
        // turns the evader over seconds) lifts the slow regime and lets longer budgets keep
        // paying; in the fast one it hurts. In both, playing a moving average of the online
        // network (over about 10k updates) instead of the network of the moment steadies the
        // greedy policy. The Q-table holds its slow-regime decisions 4 steps too (at 30M steps
        // 0.31 against 0.19, sweep cells q4_30M and q1_30M); a longer discount did not help it.
        c.selection = SelectionConfig {
            every: 250_000,
            episodes: 100,
        };
        c.dqn.policy_average = Some(1e-4);
        if regime == Regime::Slow {
            c.dqn.discount = 0.99;
            c.dqn.n_step = 5;
            c.dqn.decision_interval = 4;
            c.qtable.decision_interval = 4;
        }
        c
    }

    /// `base` with the keys of the TOML config `text` overriding its own; `origin` names the
    /// source in errors.
    pub fn from_toml_over(
        base: &LearnerConfig,
        text: &str,
        origin: &str,
    ) -> Result<Self, LearnerError> {
        // Checked alone first, so an unknown key or a bad value is reported at its line.
        LearnerConfig::from_toml(text, origin)?;
        let user: toml::Table = toml::from_str(text).expect("parsed above");
        let mut merged = toml::Table::try_from(base).expect("learner settings serialize");
        merge(&mut merged, user);
        let config: LearnerConfig =
            toml::Value::Table(merged)
                .try_into()
                .map_err(|e: toml::de::Error| LearnerError::Parse {
                    origin: origin.to_string(),
                    message: e.message().replace('\n', " "),
                })?;
        config.validate().map_err(|e| e.in_file(origin))?;
        Ok(config)
    }

    /// Parses and validates a TOML config over the paper preset; `origin` names the source in
    /// errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, LearnerError> {
        let config: LearnerConfig = toml::from_str(text).map_err(|e| LearnerError::Parse {
            origin: origin.to_string(),
            message: crate::toml_error::one_line(text, &e),
        })?;
        config.validate().map_err(|e| e.in_file(origin))?;
        Ok(config)
    }

    /// Reads a config file.
    pub fn load(path: &Path) -> Result<Self, LearnerError> {
        let text = std::fs::read_to_string(path).map_err(|e| LearnerError::Parse {
            origin: path.display().to_string(),
            message: e.to_string(),
        })?;
        LearnerConfig::from_toml(&text, &path.display().to_string())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("learner settings serialize")
    }

    pub fn validate(&self) -> Result<(), LearnerError> {
        self.qtable.validate()?;
        self.dqn.validate()?;
        self.selection
            .validate()
            .map_err(|message| LearnerError::Parse {
                origin: "config".into(),
                message,
            })?;
        Ok(())
    }

    /// The same settings with the Q-table's discretizer switched to `kind`, keeping its settings
    /// if it already is of that kind.
    pub fn with_discretizer(mut self, kind: DiscretizerKind) -> Self {
        if DiscretizerKind::of(&self.qtable.discretizer) != kind {
            self.qtable.discretizer = match kind {
                DiscretizerKind::Grid => DiscretizerConfig::Grid(Default::default()),
                DiscretizerKind::Kmeans => DiscretizerConfig::KMeans(Default::default()),
            };
        }
        self
    }
}

/// Writes `over` into `base`, table by table, so a config file can set one key of a table. A
/// table that names another `kind` (the Q-table's discretizer) replaces the base's whole.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o))
                if o.get("kind").is_none_or(|k| Some(k) == b.get("kind")) =>
            {
                merge(b, o)
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// A fresh learner of `kind` for `scenario`, its initial randomness drawn from `seed`.
pub fn build_learner(
    kind: LearnerKind,
    config: &LearnerConfig,
    scenario: &Scenario,
    seed: u64,
) -> Result<Box<dyn Learner>, LearnerError> {
    Ok(match kind {
        LearnerKind::Qtable => Box::new(qtable::build(&config.qtable, scenario, seed)?),
        LearnerKind::Dqn => Box::new(Dqn::new(
            config.dqn.clone(),
            scenario.observation_size(),
            seed,
        )?),
    })
}

/// A greedy player of a policy file, checked against `scenario`.
pub fn agent_from_policy(
    file: &PolicyFile,
    scenario: &Scenario,
    origin: &str,
) -> Result<Box<dyn Agent>, LearnerError> {
    Ok(match file.learner {
        LearnerKind::Dqn => Box::new(GreedyDqn::from_policy(file, scenario, origin)?),
        // The table itself is what a greedy player needs; there is nothing lighter to load.
        LearnerKind::Qtable => Box::new(QTable::from_policy(file, scenario, origin)?),
    })
}

/// A baseline by name (`random`, `straight`, `flee`) or a policy file by path.
pub fn agent_by_name_or_path(
    name: &str,
    scenario: &Scenario,
) -> Result<Box<dyn Agent>, LearnerError> {
    if let Some(kind) = BaselineKind::from_name(name) {
        return Ok(kind.build(scenario));
    }
    let file = PolicyFile::load(Path::new(name))?;
    agent_from_policy(&file, scenario, name)
}

/// A saved policy played from observations alone (both learners' greedy choice depends on the
/// observation only), as the Python package's `Policy.act` uses it. Every call is a decision: a
/// policy whose decisions hold for k steps ([`ObservationPolicy::decision_interval`]) is asked at
/// steps 0, k, 2k, .. of an episode, and its answer played until the next.
pub struct ObservationPolicy {
    agent: Box<dyn Agent>,
    observation_size: usize,
    decision_interval: usize,
    /// Stands in for the percept's world, which neither learner reads.
    world: crate::sim::World,
    /// Greedy play draws nothing from it; the trait asks for one.
    rng: rand_chacha::ChaCha8Rng,
}

impl ObservationPolicy {
    /// The policy in `file`, checked against `scenario`; `origin` names it in errors.
    pub fn new(
        file: &PolicyFile,
        scenario: &Scenario,
        origin: &str,
    ) -> Result<ObservationPolicy, LearnerError> {
        let agent = agent_from_policy(file, scenario, origin)?;
        // At step 0 a held decision is always taken afresh.
        let world = crate::sim::Env::new(scenario).world().to_owned();
        let decision_interval = match file.learner {
            LearnerKind::Dqn => toml::from_str::<crate::dqn::agent::DqnConfig>(&file.settings)
                .map(|c| c.decision_interval)
                .unwrap_or(1),
            LearnerKind::Qtable => crate::qtable::QTableConfig::from_toml(&file.settings)
                .map(|c| c.decision_interval)
                .unwrap_or(1),
        };
        Ok(ObservationPolicy {
            decision_interval,
            agent,
            observation_size: scenario.observation_size(),
            world,
            rng: rand::SeedableRng::seed_from_u64(0),
        })
    }

    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    /// Env steps each decision holds its action for (the learner's `decision_interval`).
    pub fn decision_interval(&self) -> usize {
        self.decision_interval
    }

    /// The greedy action for one observation.
    pub fn act(&mut self, observation: &[f32]) -> crate::sim::Action {
        assert_eq!(observation.len(), self.observation_size, "observation size");
        let percept = crate::agent::Percept {
            observation,
            world: &self.world,
        };
        self.agent
            .act(&percept, crate::agent::ActMode::Greedy, &mut self.rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_file_overrides_only_the_keys_it_names() {
        let tuned = LearnerConfig::preset(Preset::Tuned, Regime::Slow);
        assert_eq!(tuned.dqn.n_step, 5);
        assert_eq!(tuned.dqn.decision_interval, 4);
        assert_eq!(tuned.qtable.decision_interval, 4);
        let fast_table = LearnerConfig::preset(Preset::Tuned, Regime::Fast).qtable;
        assert_eq!(fast_table, LearnerConfig::default().qtable);
        let fast = LearnerConfig::preset(Preset::Tuned, Regime::Fast).dqn;
        assert_eq!(fast.policy_average, Some(1e-4));
        assert_eq!(
            DqnConfig {
                policy_average: None,
                ..fast
            },
            LearnerConfig::default().dqn
        );
        let c =
            LearnerConfig::from_toml_over(&tuned, "[dqn]\ndiscount = 0.95\n", "c.toml").unwrap();
        assert_eq!(c.dqn.discount, 0.95);
        assert_eq!(c.dqn.n_step, tuned.dqn.n_step);
        assert_eq!(c.selection, tuned.selection);
        let paper = LearnerConfig::preset(Preset::Paper, Regime::Fast);
        let c =
            LearnerConfig::from_toml_over(&paper, "[selection]\nevery = 10\n", "c.toml").unwrap();
        assert_eq!(c.selection.every, 10);
        assert_eq!(c.dqn, paper.dqn);
        // A discretizer of another kind replaces the preset's whole.
        let c = LearnerConfig::from_toml_over(
            &paper,
            "[qtable.discretizer]\nkind = \"kmeans\"\nk = 16\n",
            "c.toml",
        )
        .unwrap();
        assert_eq!(
            DiscretizerKind::of(&c.qtable.discretizer),
            DiscretizerKind::Kmeans
        );
        let err = LearnerConfig::from_toml_over(&paper, "[dqn]\ndiscoutn = 0.9\n", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("c.toml") && err.contains("line 2"), "{err}");
    }
}

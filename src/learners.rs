//! Which learner to build, with which settings: the one place the CLI, the experiment engine and
//! the dashboard get a learner or a trained policy from.

use crate::agent::{Agent, Learner};
use crate::dqn::agent::{Dqn, DqnConfig, DqnConfigError};
use crate::evaders::baseline;
use crate::policy::{PolicyError, PolicyFile};
use crate::qtable::{self, DiscretizerConfig, QTable, QTableConfig, QTableError};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The two learners the project compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LearnerKind {
    /// Tabular Q-learning on a discretized state (eq. 13).
    Qtable,
    /// Deep Q-network with a target network (eq. 14).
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

/// Learner settings: the `[qtable]` and `[dqn]` tables of a `--config` file. Every field has a
/// default; unknown keys are refused.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerConfig {
    pub qtable: QTableConfig,
    pub dqn: DqnConfig,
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

impl LearnerConfig {
    /// Parses and validates a TOML config; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, LearnerError> {
        let config: LearnerConfig = toml::from_str(text).map_err(|e| LearnerError::Parse {
            origin: origin.to_string(),
            message: {
                let line = e
                    .span()
                    .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
                let msg = e.message().trim().replace('\n', " ");
                match line {
                    Some(l) => format!("line {l}: {msg}"),
                    None => msg,
                }
            },
        })?;
        config.validate()?;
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
        Ok(())
    }

    /// The same settings with the Q-table's discretizer switched to `kind` (`grid` or `kmeans`),
    /// keeping its settings if it already is of that kind.
    pub fn with_discretizer(mut self, kind: &str) -> Result<Self, LearnerError> {
        let current = &self.qtable.discretizer;
        self.qtable.discretizer = match (kind, current) {
            ("grid", DiscretizerConfig::Grid(_)) | ("kmeans", DiscretizerConfig::KMeans(_)) => {
                current.clone()
            }
            ("grid", _) => DiscretizerConfig::Grid(Default::default()),
            ("kmeans", _) => DiscretizerConfig::KMeans(Default::default()),
            (other, _) => {
                return Err(LearnerError::Parse {
                    origin: "--discretizer".into(),
                    message: format!("unknown discretizer `{other}` (expected grid or kmeans)"),
                })
            }
        };
        Ok(self)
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

/// A greedy agent from a policy file, checked against `scenario`.
pub fn agent_from_policy(
    file: &PolicyFile,
    scenario: &Scenario,
    origin: &str,
) -> Result<Box<dyn Agent>, LearnerError> {
    Ok(match file.learner.as_str() {
        "dqn" => Box::new(Dqn::from_policy(file, scenario, origin)?),
        _ => Box::new(QTable::from_policy(file, scenario, origin)?),
    })
}

/// A baseline by name (`random`, `straight`, `flee`) or a policy file by path.
pub fn agent_by_name_or_path(
    name: &str,
    scenario: &Scenario,
) -> Result<Box<dyn Agent>, LearnerError> {
    if let Some(agent) = baseline(name, scenario) {
        return Ok(agent);
    }
    let file = PolicyFile::load(Path::new(name))?;
    agent_from_policy(&file, scenario, name)
}

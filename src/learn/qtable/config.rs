//! The Q-table's settings (the `[qtable]` table of a config file, a policy file's and a
//! checkpoint's settings), their defaults, and their checked form: a learner is only ever built
//! from [`QTableSettings`], which [`QTableConfig::check`] alone makes.

use super::grid::GridConfig;
use super::kmeans::KMeansConfig;
use super::QTableError;
use serde::{Deserialize, Serialize};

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

impl QTableConfig {
    /// Checks every value once, at the edge, and yields the settings a learner is built from;
    /// the error names the key and the value.
    pub fn check(&self) -> Result<QTableSettings, QTableError> {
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
        match &self.discretizer {
            DiscretizerConfig::Grid(g) => g.check("qtable.discretizer")?,
            DiscretizerConfig::KMeans(k) => k.check("qtable.discretizer")?,
        }
        Ok(QTableSettings(self.clone()))
    }

    /// The settings as TOML text (what a policy file and a run folder store).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("the config always serializes")
    }

    /// Parses and validates TOML text.
    pub fn from_toml(text: &str) -> Result<QTableConfig, QTableError> {
        QTableSettings::from_toml(text).map(|s| s.0)
    }
}

/// [`QTableConfig`] checked: every value in range. Read through `Deref`.
#[derive(Debug, Clone, PartialEq)]
pub struct QTableSettings(QTableConfig);

impl std::ops::Deref for QTableSettings {
    type Target = QTableConfig;
    fn deref(&self) -> &QTableConfig {
        &self.0
    }
}

impl QTableSettings {
    /// Parses and checks the TOML text of a config table, a policy file's or a checkpoint's
    /// settings: the one way stored settings become a learner's.
    pub fn from_toml(text: &str) -> Result<QTableSettings, QTableError> {
        let config: QTableConfig = toml::from_str(text).map_err(|e| QTableError::Invalid {
            key: "qtable".into(),
            message: format!("settings do not parse: {}", e.message().replace('\n', " ")),
        })?;
        config.check()
    }

    /// The settings as given.
    pub fn config(&self) -> &QTableConfig {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impossible_values_are_refused_by_name() {
        assert!(QTableConfig::default().check().is_ok());
        for (edit, key) in [
            (
                QTableConfig {
                    learning_rate: -0.1,
                    ..Default::default()
                },
                "qtable.learning_rate",
            ),
            (
                QTableConfig {
                    discount: f64::NAN,
                    ..Default::default()
                },
                "qtable.discount",
            ),
            (
                QTableConfig {
                    epsilon_decay: 0.0,
                    ..Default::default()
                },
                "qtable.epsilon_decay",
            ),
            (
                QTableConfig {
                    decision_interval: 0,
                    ..Default::default()
                },
                "qtable.decision_interval",
            ),
            (
                QTableConfig {
                    envs: 0,
                    ..Default::default()
                },
                "qtable.envs",
            ),
            (
                QTableConfig {
                    threads: 0,
                    ..Default::default()
                },
                "qtable.threads",
            ),
        ] {
            let err = edit.check().unwrap_err().to_string();
            assert!(err.starts_with(key) && !err.contains('\n'), "{err}");
        }
        // Stored settings are parsed and checked in one step.
        let err = QTableSettings::from_toml("decision_interval = 0")
            .unwrap_err()
            .to_string();
        assert_eq!(err, "qtable.decision_interval must be in 1..=1000, got 0");
        let settings = QTableSettings::from_toml("learning_rate = 0.2").unwrap();
        assert_eq!(settings.learning_rate, 0.2);
    }
}

//! Learner settings: the `[qtable]`, `[dqn]` and `[selection]` tables of a `--config` file, and
//! the named presets (`paper`, `tuned`) its keys override.

use crate::agents::policy::PolicyError;
use crate::learn::demonstrations::DemonstrationConfig;
use crate::learn::dqn::agent::{DqnConfig, DqnConfigError};
use crate::learn::pqn::{PqnConfig, PqnConfigError};
use crate::learn::qtable::{DiscretizerConfig, QTableConfig, QTableError};
use crate::learn::train::selection::{SelectionConfig, SelectionError};
use crate::persist::names::Named;
use crate::scenario::Regime;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use crate::agents::policy::LearnerKind;

/// The Q-table's state discretizer family, as `--discretizer` names it (its settings come from
/// the learner config).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DiscretizerKind {
    /// The hand-made feature grid.
    Grid,
    /// The k-means codebook.
    Kmeans,
}

impl Named for DiscretizerKind {
    const ALL: &'static [Self] = &[DiscretizerKind::Grid, DiscretizerKind::Kmeans];
    fn as_str(self) -> &'static str {
        DiscretizerKind::as_str(self)
    }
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
        LearnerKind::Pqn => "pqn".into(),
    }
}

/// A named set of learner settings, the base a `--config` file's keys override.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The paper's settings where it gives them (discount 0.9, epsilon from 0.5, one-step
    /// targets, the last snapshot as the policy), and this project's first defaults elsewhere.
    Paper,
    /// The defaults chosen by the sweep (`docs/study.md`, "The sweep"): a longer
    /// horizon (discount, n-step returns), stable targets and step sizes, and the best validated
    /// snapshot as the policy.
    #[default]
    Tuned,
}

impl Named for Preset {
    const ALL: &'static [Self] = &[Preset::Paper, Preset::Tuned];
    fn as_str(self) -> &'static str {
        Preset::as_str(self)
    }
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
    /// Written only when it differs from the defaults, so the configs of the other learners'
    /// runs read and write as before.
    #[serde(skip_serializing_if = "PqnConfig::is_default")]
    pub pqn: PqnConfig,
    /// Snapshot selection on validation episodes (off in configs written before it existed).
    #[serde(
        default = "SelectionConfig::off",
        skip_serializing_if = "SelectionConfig::is_off"
    )]
    pub selection: SelectionConfig,
    /// The first training episodes played by the planner's teacher (off unless set).
    #[serde(skip_serializing_if = "DemonstrationConfig::is_off")]
    pub demonstrations: DemonstrationConfig,
}

/// [`LearnerConfig`] checked: every table in range. Read through `Deref`; deserializing one (a run
/// folder's `[learner]` table) checks it, as a [`crate::scenario::Scenario`] is checked.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LearnerConfig", into = "LearnerConfig")]
pub struct LearnerSettings(LearnerConfig);

impl std::ops::Deref for LearnerSettings {
    type Target = LearnerConfig;
    fn deref(&self) -> &LearnerConfig {
        &self.0
    }
}

impl From<LearnerSettings> for LearnerConfig {
    fn from(s: LearnerSettings) -> Self {
        s.0
    }
}

impl TryFrom<LearnerConfig> for LearnerSettings {
    type Error = LearnerError;
    fn try_from(config: LearnerConfig) -> Result<Self, LearnerError> {
        config.check()
    }
}

/// Why a learner could not be built or loaded. One line each.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    #[error("config {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("{}", qtable_line(.0))]
    QTable(#[from] QTableError),
    #[error("config: {0}")]
    Dqn(#[from] DqnConfigError),
    #[error("config: {0}")]
    Pqn(#[from] PqnConfigError),
    #[error("config: {0}")]
    Selection(#[from] SelectionError),
    /// A `[demonstrations]` setting out of range.
    #[error("config: {key} {message}")]
    Demonstrations { key: &'static str, message: String },
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error("cannot start from policy {path}: {message}")]
    WarmStart { path: String, message: String },
}

/// A Q-table error's line: a setting out of range or a fit that failed is the config's; a policy
/// file's own errors name the file already.
fn qtable_line(e: &QTableError) -> String {
    match e {
        QTableError::Invalid { .. } | QTableError::Fit(_) => format!("config: {e}"),
        QTableError::Policy(_) | QTableError::BadPayload { .. } => e.to_string(),
    }
}

impl LearnerError {
    /// The same error naming the file it came from, so a refused `--config` file is named.
    pub fn in_file(self, origin: &str) -> LearnerError {
        let message = match &self {
            LearnerError::QTable(e) => e.to_string(),
            LearnerError::Dqn(e) => e.to_string(),
            LearnerError::Pqn(e) => e.to_string(),
            LearnerError::Selection(e) => e.to_string(),
            LearnerError::Demonstrations { key, message } => format!("{key} {message}"),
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
        // Measured in the sweep (`docs/study.md`, "The sweep"): the best of the snapshots
        // validated every 250k env steps helps in both regimes. In the slow one a long horizon
        // helps too: with the bootstrap over held decisions discounted by omega^(n k) (eq. 14),
        // discount 0.999 with 3-step returns over 4-step decisions (`docs/study.md`, "The
        // learners retuned": 0.712 against 0.615 at 0.99 with 5-step returns, 3 seeds); in the
        // fast one, where success comes within the first minute or not at all, it hurts, and the
        // paper's discount stays.
        // Polyak targets, larger batches, a decaying step size, Double DQN and slower exploration
        // were measured on top and did not help. Holding each decision for 4 steps (a drive
        // turns the evader over seconds) lifts the slow regime and lets longer budgets keep
        // paying; in the fast one it hurts. In both, playing a moving average of the online
        // network (over about 10k updates) instead of the network of the moment steadies the
        // greedy policy. The Q-table holds its slow-regime decisions 4 steps too (at 30M steps
        // 0.31 against 0.19); a longer discount did not help it.
        c.selection = SelectionConfig {
            every: 250_000,
            episodes: 100,
        };
        c.dqn.policy_average = Some(1e-4);
        // PQN (`docs/study.md`, "PQN"): exploration over the first 2M env steps and the step size
        // decaying to 0 over 30M, the budget it trains in under a minute; in the slow regime the
        // reference's discount 0.99 with decisions held 4 steps (validation success at 5M env
        // steps 0.65 against 0.52 unheld), in the fast one the paper's 0.9 (0.38 at 20M against
        // 0.17 at 0.99). In the slow regime a 256-256 network (`docs/study.md`, "The learners
        // retuned": best validation 0.901 against 0.818 on slow-3, 0.866 against 0.787 on slow-4,
        // 3 seeds each, for 5.5x the training time); in the fast one width did not pay (0.384
        // against 0.370) and the reference's 64-64 stays.
        c.pqn.epsilon_decay_steps = 2_000_000;
        c.pqn.learning_rate_decay_steps = 30_000_000;
        // In the slow regime the DQN takes PQN's LayerNorm network at 256-256 with an update
        // every 32 env steps instead of 4, which costs about the 64-64 network's time per env step
        // (`docs/study.md`, "Width and the replay ratio in the DQN": best validation at 5M env
        // steps 0.839 against 0.706, slow-3, 3 seeds; without LayerNorm 0.737).
        if regime == Regime::Slow {
            c.dqn.discount = 0.999;
            c.dqn.n_step = 3;
            c.dqn.decision_interval = 4;
            c.dqn.hidden = vec![256, 256];
            c.dqn.layer_norm = true;
            c.dqn.train_every = 32;
            c.qtable.decision_interval = 4;
            c.pqn.discount = 0.99;
            c.pqn.decision_interval = 4;
            c.pqn.hidden = vec![256, 256];
        }
        c
    }

    /// `base` with the keys of the TOML config `text` overriding its own; `origin` names the
    /// source in errors.
    pub fn from_toml_over(
        base: &LearnerConfig,
        text: &str,
        origin: &str,
    ) -> Result<LearnerSettings, LearnerError> {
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
        config.check().map_err(|e| e.in_file(origin))
    }

    /// Parses and checks a TOML config over the paper preset; `origin` names the source in
    /// errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<LearnerSettings, LearnerError> {
        let config: LearnerConfig = toml::from_str(text).map_err(|e| LearnerError::Parse {
            origin: origin.to_string(),
            message: crate::persist::toml_error::one_line(text, &e),
        })?;
        config.check().map_err(|e| e.in_file(origin))
    }

    /// Reads and checks a config file.
    pub fn load(path: &Path) -> Result<LearnerSettings, LearnerError> {
        let text = std::fs::read_to_string(path).map_err(|e| LearnerError::Parse {
            origin: path.display().to_string(),
            message: e.to_string(),
        })?;
        LearnerConfig::from_toml(&text, &path.display().to_string())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("learner settings serialize")
    }

    /// Checks every learner's settings and the selection, and yields them as the one type a run
    /// holds; the error names the key and the value.
    pub fn check(&self) -> Result<LearnerSettings, LearnerError> {
        self.qtable.check()?;
        self.dqn.check()?;
        self.pqn.check()?;
        self.selection.check()?;
        if let Some((key, message)) = self.demonstrations.problem() {
            return Err(LearnerError::Demonstrations { key, message });
        }
        Ok(LearnerSettings(self.clone()))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A well-formed config file holding an impossible value in any table is refused in one line
    /// naming the file, the key and the value, alone or over a preset.
    #[test]
    fn impossible_values_are_refused_naming_the_file_and_key() {
        let base = LearnerConfig::preset(Preset::Tuned, Regime::Slow);
        for (text, expected) in [
            (
                "[qtable]\ndecision_interval = 0\n",
                "qtable.decision_interval must be in 1..=1000, got 0",
            ),
            (
                "[dqn]\nlearning_rate = -0.001\n",
                "dqn.learning_rate must be > 0, got -0.001",
            ),
            (
                "[pqn]\nlambda = nan\n",
                "pqn.lambda must be in [0, 1], got NaN",
            ),
            (
                "[selection]\nevery = 1000\nepisodes = 0\n",
                "selection.episodes must be >= 1 when selection.every > 0, got 0",
            ),
        ] {
            for err in [
                LearnerConfig::from_toml(text, "c.toml").unwrap_err(),
                LearnerConfig::from_toml_over(&base, text, "c.toml").unwrap_err(),
            ] {
                let err = err.to_string();
                assert_eq!(err, format!("config c.toml: {expected}"));
            }
        }
        assert!(base.check().is_ok());
    }

    #[test]
    fn a_config_file_overrides_only_the_keys_it_names() {
        let tuned = LearnerConfig::preset(Preset::Tuned, Regime::Slow);
        assert_eq!(tuned.dqn.n_step, 3);
        assert_eq!(tuned.dqn.discount, 0.999);
        assert_eq!(tuned.dqn.decision_interval, 4);
        assert_eq!(tuned.qtable.decision_interval, 4);
        assert_eq!(tuned.pqn.hidden, [256, 256]);
        assert_eq!(tuned.dqn.hidden, [256, 256]);
        assert!(tuned.dqn.layer_norm);
        assert_eq!(tuned.dqn.train_every, 32);
        let fast_pqn = LearnerConfig::preset(Preset::Tuned, Regime::Fast).pqn;
        assert_eq!(fast_pqn.hidden, LearnerConfig::default().pqn.hidden);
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

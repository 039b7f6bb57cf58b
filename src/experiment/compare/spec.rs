//! What a comparison is: the agents, the grid's settings, and the key that identifies a grid.

use super::super::eval::EvalSettings;
use super::super::ExperimentError;
use super::shard::Shard;
use crate::agents::BaselineKind;
use crate::learn::presets::{DiscretizerKind, LearnerKind, Preset};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One entry of `--agents`.
///
/// Spellings: `qtable` (the Q-table with the discretizer of the learner config, grid by default),
/// `qtable-grid` and `qtable-kmeans` (the Q-table with that discretizer), `dqn`, and the
/// baselines `random`, `straight`, `flee`, which are not trained, only evaluated.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum AgentSpec {
    Learner {
        kind: LearnerKind,
        discretizer: Option<DiscretizerKind>,
    },
    Baseline(BaselineKind),
}

impl AgentSpec {
    /// Parses one `--agents` entry.
    pub fn parse(arg: &str) -> Result<AgentSpec, ExperimentError> {
        use crate::persist::names::Named;
        if let Some(kind) = BaselineKind::from_name(arg) {
            return Ok(AgentSpec::Baseline(kind));
        }
        if let Ok(kind) = LearnerKind::from_name(arg).ok_or(()) {
            return Ok(AgentSpec::Learner {
                kind,
                discretizer: None,
            });
        }
        if let Some(d) = arg.strip_prefix("qtable-") {
            if let Ok(d) = DiscretizerKind::from_name(d).ok_or(()) {
                return Ok(AgentSpec::Learner {
                    kind: LearnerKind::Qtable,
                    discretizer: Some(d),
                });
            }
        }
        Err(ExperimentError::UnknownAgent(arg.to_string()))
    }
}

/// A comparison to run.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareSpec {
    /// Scenario names or paths.
    pub scenarios: Vec<String>,
    /// Pursuer counts applied to every scenario (empty: each scenario's own).
    pub pursuers: Vec<usize>,
    pub agents: Vec<AgentSpec>,
    /// Seeds 0..seeds of every learner.
    pub seeds: u64,
    /// Env-step budget of every learner run.
    pub steps: u64,
    /// Worker threads; each runs one run at a time.
    pub jobs: usize,
    pub out: PathBuf,
    /// Held-out episodes per final policy.
    pub eval_episodes: u64,
    pub eval_seed_base: u64,
    /// Rolling training success rate that counts as reaching the goal.
    pub threshold: f64,
    /// The learner settings the config file overrides.
    pub preset: Preset,
    /// Learner settings file (`[qtable]`, `[dqn]`, `[selection]`).
    pub config: Option<PathBuf>,
    pub checkpoint_every: u64,
    /// Only this part of the grid (`--shard I/K`); `None`: all of it, and the report.
    pub shard: Option<Shard>,
}

/// The settings that fix a grid's numbers (not `jobs`), as saved in `compare.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct GridKey {
    scenarios: Vec<String>,
    pursuers: Vec<usize>,
    agents: Vec<AgentSpec>,
    seeds: u64,
    steps: u64,
    eval_episodes: u64,
    eval_seed_base: u64,
    threshold: f64,
    config: Option<PathBuf>,
    /// Absent from a grid key means the paper preset, so a key written without it reads and
    /// hashes the same.
    #[serde(default = "paper", skip_serializing_if = "is_paper")]
    preset: Preset,
}

fn paper() -> Preset {
    Preset::Paper
}
fn is_paper(p: &Preset) -> bool {
    *p == Preset::Paper
}

impl AgentSpec {
    /// The `--agents` spelling that parses back to this agent.
    pub fn spelling(&self) -> String {
        match self {
            AgentSpec::Baseline(kind) => kind.as_str().to_string(),
            AgentSpec::Learner {
                kind,
                discretizer: None,
            } => kind.as_str().to_string(),
            AgentSpec::Learner {
                kind,
                discretizer: Some(d),
            } => format!("{}-{}", kind.as_str(), d.as_str()),
        }
    }
}

pub(super) use crate::persist::shell::shell_word;

impl GridKey {
    /// Reads `compare.json` and checks its settings as `compare` checks its flags, so a merge of
    /// a hand-edited grid is refused naming the setting.
    pub(super) fn load(path: &Path) -> Result<GridKey, ExperimentError> {
        let bad = |message: String| ExperimentError::BadRunFile {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
        let key: GridKey = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        key.check().map_err(|e| bad(e.to_string()))?;
        Ok(key)
    }

    /// Checks every setting of the grid; the error names the flag and the value.
    fn check(&self) -> Result<(), ExperimentError> {
        let invalid = |key, message: String| Err(ExperimentError::Invalid { key, message });
        if self.scenarios.is_empty() {
            return invalid("scenarios", "needs at least one scenario".into());
        }
        if self.agents.is_empty() {
            return invalid("agents", "needs at least one agent".into());
        }
        if self.seeds == 0 {
            return invalid("seeds", "must be >= 1, got 0".into());
        }
        if self.steps == 0 {
            return invalid("steps", "must be >= 1, got 0".into());
        }
        if self.eval_episodes == 0 {
            return invalid("eval_episodes", "must be >= 1, got 0".into());
        }
        if !(self.threshold > 0.0 && self.threshold <= 1.0) {
            return invalid(
                "--threshold",
                format!("must be in (0, 1], got {}", self.threshold),
            );
        }
        Ok(())
    }
}

impl CompareSpec {
    /// The grid whose settings `key` holds, writing into `out` (a merge or a status reads it so).
    pub(super) fn from_key(key: GridKey, out: &Path) -> CompareSpec {
        CompareSpec {
            scenarios: key.scenarios,
            pursuers: key.pursuers,
            agents: key.agents,
            seeds: key.seeds,
            steps: key.steps,
            jobs: 1,
            out: out.to_path_buf(),
            eval_episodes: key.eval_episodes,
            eval_seed_base: key.eval_seed_base,
            threshold: key.threshold,
            preset: key.preset,
            config: key.config,
            checkpoint_every: super::super::run::DEFAULT_CHECKPOINT_EVERY,
            shard: None,
        }
    }

    /// The flags that fix the grid (those of [`GridKey`]), as `compare` takes them.
    pub(super) fn grid_args(&self) -> Vec<String> {
        let mut a: Vec<String> = vec!["--scenarios".into()];
        a.extend(self.scenarios.iter().cloned());
        a.push("--agents".into());
        a.extend(self.agents.iter().map(AgentSpec::spelling));
        if !self.pursuers.is_empty() {
            a.push("--pursuers".into());
            a.extend(self.pursuers.iter().map(|n| n.to_string()));
        }
        for (flag, value) in [
            ("--seeds", self.seeds.to_string()),
            ("--steps", self.steps.to_string()),
            ("--eval-episodes", self.eval_episodes.to_string()),
            ("--seed-base", self.eval_seed_base.to_string()),
            ("--threshold", self.threshold.to_string()),
            ("--preset", self.preset.as_str().to_string()),
        ] {
            a.push(flag.into());
            a.push(value);
        }
        if let Some(c) = &self.config {
            a.push("--config".into());
            a.push(c.display().to_string());
        }
        a
    }

    /// The command that computes this grid, without the flags that only say where and how fast
    /// (`--out`, `--jobs`, `--shard`): the same for a single-machine compare and a merge of shards.
    pub fn grid_command(&self) -> String {
        std::iter::once("evasion compare".to_string())
            .chain(self.grid_args().iter().map(|a| shell_word(a)))
            .collect::<Vec<_>>()
            .join(" ")
    }

    pub(super) fn key(&self) -> GridKey {
        GridKey {
            scenarios: self.scenarios.clone(),
            pursuers: self.pursuers.clone(),
            agents: self.agents.clone(),
            seeds: self.seeds,
            steps: self.steps,
            eval_episodes: self.eval_episodes,
            eval_seed_base: self.eval_seed_base,
            threshold: self.threshold,
            config: self.config.clone(),
            preset: self.preset,
        }
    }

    /// Checks the grid's settings (those of [`GridKey`], as `compare.json` is checked) and the
    /// worker count.
    pub(super) fn validate(&self) -> Result<(), ExperimentError> {
        self.key().check()?;
        if self.jobs == 0 {
            return Err(ExperimentError::Invalid {
                key: "jobs",
                message: "must be >= 1, got 0".into(),
            });
        }
        Ok(())
    }

    pub(super) fn eval_settings(&self) -> EvalSettings {
        EvalSettings::new(self.eval_episodes, self.eval_seed_base)
    }
}

/// The default output folder under `root`: `compare__<hash of the grid settings>`, so rerunning
/// the same command finds the interrupted grid again, and a different grid gets its own folder.
pub fn default_out(root: &Path, spec: &CompareSpec) -> PathBuf {
    let key = serde_json::to_string(&spec.key()).expect("grid settings serialize");
    let hash = crate::persist::codec::fnv1a64(key.as_bytes());
    root.join(format!("compare__{:08x}", hash as u32))
}

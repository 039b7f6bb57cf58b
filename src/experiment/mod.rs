//! Batch experiments: training runs in self-contained run folders, held-out evaluation, and the
//! scenario x agent x seed comparison with its report (`docs/experiments.md`).
//!
//! Everything here is library code so that tests reach it; the `cli` module only parses
//! arguments, installs the Ctrl-C handler and picks how progress is shown.

pub mod calibrate;
pub mod compare;
#[cfg(feature = "plots")]
pub mod draw;
pub mod eval;
pub mod info;
pub mod lock;
pub mod planner_budget;
pub mod player;
pub mod progress;
pub mod rollout;
pub mod run;
pub mod selection;
pub mod two_sided;
mod utc;

pub use compare::{compare, AgentSpec, CompareOutcome, CompareSpec};
pub use eval::{evaluate_baseline, evaluate_policy_file, EvalAgent, EvalSettings, EvalSummary};
pub use progress::{Progress, RunObserver};
pub use run::{RunConfig, RunOutcome, RunRequest, RunSettings, RunSummary};
pub use utc::utc_stamp;

use crate::agents::policy::PolicyError;
use crate::learn::presets::LearnerError;
use crate::scenario::ScenarioError;

/// Why an experiment could not go on. Each message is one line naming the problem and, where there
/// is one, what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Learner(#[from] LearnerError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[cfg(feature = "plots")]
    #[error(transparent)]
    Plot(#[from] crate::analysis::report::PlotError),
    #[cfg(feature = "record")]
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    #[error("{0}: this build has no MCAP recorder (the `record` feature)")]
    NoRecorder(String),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// A file of a run folder exists but cannot be used.
    #[error("{path}: {message}")]
    BadRunFile { path: String, message: String },
    /// A policy file the run reads (its warm start, its guide) is not the one it was created
    /// with ([`run::RunSettings::init_digest`]); `role` names which.
    #[error("{role} {path} changed since the run was created (its digest is {found}, the run recorded {recorded}); put the original back or start a new run")]
    InitChanged {
        role: &'static str,
        path: String,
        recorded: String,
        found: String,
    },
    #[error("{role} {path} is missing since the run was created; put it back or start a new run")]
    InitMissing { role: &'static str, path: String },
    #[error("{0} is not a run folder (it has no config.toml)")]
    NotARun(String),
    #[error("run folder {0} does not exist")]
    NoSuchRun(String),
    #[error("{dir} is being trained by another process ({holder}); wait for it to end or stop it")]
    Busy { dir: String, holder: String },
    /// `--resume --steps` below the run's budget.
    #[error("--steps {asked} is below the budget of run {dir} ({budget} env steps); a run can be extended, not shortened")]
    Shorter {
        dir: String,
        asked: u64,
        budget: u64,
    },
    #[error("{0} already holds this run; continue it with `evasion train --resume {0}`")]
    SameRunExists(String),
    #[error("{dir} already holds a different run ({difference}); choose another --out")]
    OtherRunExists { dir: String, difference: String },
    #[error("{0} exists, is not empty and holds no run; choose another --out")]
    NotEmpty(String),
    /// A setting out of its range, named as on the command line.
    #[error("{key} {message}")]
    Invalid { key: &'static str, message: String },
    #[error("unknown agent `{0}` (expected one of qtable, qtable-grid, qtable-kmeans, dqn, pqn, random, straight, flee, planner)")]
    UnknownAgent(String),
    #[error("{count} run(s) failed; first: {first}")]
    RunsFailed { count: usize, first: String },
    #[error("slurm: {0}")]
    Slurm(String),
    #[error("{0} holds no comparison (it has no compare.json)")]
    NotACompare(String),
    /// A merge before every run of the grid is trained and evaluated.
    #[error("cannot merge: {missing} of {total} runs are missing: {list}; {rerun}")]
    MissingRuns {
        missing: usize,
        total: usize,
        list: String,
        rerun: String,
    },
}

/// A value read back from a run's file (`eval.json`, `validation.csv`) that no run writes: the
/// field or column, and what it must be and was.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} {message}")]
pub struct ImpossibleValue {
    pub key: &'static str,
    pub message: String,
}

impl ExperimentError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ExperimentError::Io {
            path: path.display().to_string(),
            source,
        }
    }
}

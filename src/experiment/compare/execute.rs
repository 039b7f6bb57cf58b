//! One task carried out: trained (or resumed) in its run folder, then evaluated on held-out
//! episodes, with the evaluation cached in the run folder's `eval.json`.

use super::super::eval::{evaluate_baseline, evaluate_policy, EvalSettings, EvalSummary};
use super::super::progress::GridProgress;
use super::super::run::{self, load_policy, read_metrics, RunOutcome};
use super::super::ExperimentError;
use super::plan::Task;
use crate::learn::train::EpisodeRecord;
use crate::persist::atomic::write_atomic;
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

/// What one finished run contributes to the report.
#[derive(Debug, Clone)]
pub(super) struct RunResult {
    pub(super) task: Task,
    pub(super) eval: EvalSummary,
    pub(super) metrics: Vec<EpisodeRecord>,
}

/// A task's result: `Ok(None)` if it was stopped before finishing.
pub(super) type TaskResult = Result<Option<RunResult>, ExperimentError>;

/// `eval.json` of a run folder: an evaluation and the settings it was made with.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct EvalRecord {
    episodes: u64,
    seed_base: u64,
    summary: EvalSummary,
}

/// Trains (or finishes) one run and evaluates it; `Ok(None)` if stopped first.
pub(super) fn execute(
    task: &Task,
    settings: &EvalSettings,
    progress: &GridProgress,
    stop: &AtomicBool,
) -> TaskResult {
    let name = task
        .dir
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let metrics = match &task.config {
        Some(_) => {
            let mut observer = progress.observer(&name);
            match run::train(&task.dir, &mut observer, stop)? {
                RunOutcome::Interrupted { env_steps } => {
                    progress.println(&format!("{name}: interrupted at env step {env_steps}"));
                    return Ok(None);
                }
                RunOutcome::Finished(_) => {}
            }
            read_metrics(&task.dir.join(run::METRICS_FILE))?
        }
        None => Vec::new(),
    };
    let eval = cached_eval(task, settings)?;
    let wall = metrics.last().map(|r| r.wall_s);
    progress.run_done(&format!(
        "{name}: held-out success {:.3} over {} episodes{}",
        eval.success_rate,
        eval.episodes,
        wall.map_or_else(String::new, |w| format!(", {w:.1} s of training"))
    ));
    Ok(Some(RunResult {
        task: task.clone(),
        eval,
        metrics,
    }))
}

/// The evaluation file of a run folder.
const EVAL_FILE: &str = "eval.json";

/// The run's `eval.json`, if it was made with these settings. A file that does not read is a
/// cache miss (evaluated again); one that reads but holds what no evaluation gives is refused,
/// naming the field, rather than reported.
fn stored_eval(
    task: &Task,
    settings: &EvalSettings,
) -> Result<Option<EvalSummary>, ExperimentError> {
    let path = task.dir.join(EVAL_FILE);
    let Some(r) = std::fs::read_to_string(&path)
        .ok()
        .and_then(|text| serde_json::from_str::<EvalRecord>(&text).ok())
    else {
        return Ok(None);
    };
    r.summary.check().map_err(|e| ExperimentError::BadRunFile {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok((r.episodes == settings.episodes && r.seed_base == settings.seed_base).then_some(r.summary))
}

/// Why a run of the grid cannot be merged yet.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Missing {
    /// No training has started (no checkpoint, no metrics).
    NotStarted,
    /// Training started and stopped (or goes on) before the budget; env steps and training
    /// wall seconds of the last episode written so far.
    Unfinished { env_steps: u64, wall_s: f64 },
    /// Trained without its held-out evaluation.
    NotEvaluated,
}

/// What a finished task left on disk, read without training or evaluating anything.
pub(super) fn stored_result(
    task: &Task,
    settings: &EvalSettings,
) -> Result<Result<RunResult, Missing>, ExperimentError> {
    let metrics = match &task.config {
        Some(_) => {
            let path = task.dir.join(run::METRICS_FILE);
            if !run::is_finished(&task.dir) {
                // A run being trained may be mid-row: what reads is enough for a progress figure.
                let last = if path.is_file() {
                    read_metrics(&path).ok().and_then(|m| m.last().cloned())
                } else {
                    None
                };
                let (env_steps, wall_s) = last.map_or((0, 0.0), |r| (r.env_steps, r.wall_s));
                let started = env_steps > 0 || task.dir.join(run::CHECKPOINT_FILE).is_file();
                return Ok(Err(if started {
                    Missing::Unfinished { env_steps, wall_s }
                } else {
                    Missing::NotStarted
                }));
            }
            read_metrics(&path)?
        }
        None => Vec::new(),
    };
    Ok(match stored_eval(task, settings)? {
        Some(eval) => Ok(RunResult {
            task: task.clone(),
            eval,
            metrics,
        }),
        // A baseline is only evaluated: without its evaluation nothing has started.
        None if task.config.is_none() => Err(Missing::NotStarted),
        None => Err(Missing::NotEvaluated),
    })
}

/// The run's `eval.json` if it was made with these settings, else a fresh evaluation saved there.
/// The summary returned is the one read back from the file, so a report written right after the
/// evaluation and one merged later from the file hold the same numbers to the last bit.
fn cached_eval(task: &Task, settings: &EvalSettings) -> Result<EvalSummary, ExperimentError> {
    if let Some(summary) = stored_eval(task, settings)? {
        return Ok(summary);
    }
    let path = task.dir.join(EVAL_FILE);
    let summary = match &task.config {
        Some(_) => {
            let policy = load_policy(&task.dir)?;
            let origin = task.dir.join(run::POLICY_FILE).display().to_string();
            evaluate_policy(&policy, &origin, &task.scenario, settings)?
        }
        None => {
            let kind = task
                .baseline
                .expect("a task without a config is a baseline");
            evaluate_baseline(kind, &task.scenario, settings)?
        }
    };
    std::fs::create_dir_all(&task.dir).map_err(|e| ExperimentError::io(&task.dir, e))?;
    let record = EvalRecord {
        episodes: settings.episodes,
        seed_base: settings.seed_base,
        summary: summary.clone(),
    };
    let json = serde_json::to_string_pretty(&record).expect("eval record serializes");
    write_atomic(&path, json.as_bytes()).map_err(|e| ExperimentError::io(&path, e))?;
    let back: EvalRecord = serde_json::from_str(&json).expect("eval record reads back");
    Ok(back.summary)
}

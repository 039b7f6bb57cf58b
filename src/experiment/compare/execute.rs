//! One task carried out: trained (or resumed) in its run folder, then evaluated on held-out
//! episodes, with the evaluation cached in the run folder's `eval.json`.

use super::super::eval::{evaluate_baseline, evaluate_policy, EvalSettings, EvalSummary};
use super::super::progress::GridProgress;
use super::super::run::{self, load_policy, read_metrics, RunOutcome};
use super::super::ExperimentError;
use super::plan::Task;
use crate::fsutil::write_atomic;
use crate::train::EpisodeRecord;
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

/// The run's `eval.json` if it was made with these settings, else a fresh evaluation saved there.
fn cached_eval(task: &Task, settings: &EvalSettings) -> Result<EvalSummary, ExperimentError> {
    let path = task.dir.join("eval.json");
    if let Ok(text) = std::fs::read_to_string(&path) {
        if let Ok(r) = serde_json::from_str::<EvalRecord>(&text) {
            if r.episodes == settings.episodes && r.seed_base == settings.seed_base {
                return Ok(r.summary);
            }
        }
    }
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
    Ok(summary)
}

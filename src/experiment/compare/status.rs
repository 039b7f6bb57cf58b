//! `compare --status OUT`: how far each shard of a grid has got, read from its run folders alone
//! (no lock is taken, so a running shard is never disturbed).

use super::super::ExperimentError;
use super::execute::{stored_result, Missing};
use super::load_grid;
use super::plan::{plan, shard_tasks};
use super::shard::{recorded_count, Shard};
use std::path::Path;

/// One shard's progress (`shard` is `None` for a folder that was never split).
#[derive(Debug, Clone, PartialEq)]
pub struct ShardStatus {
    pub shard: Option<Shard>,
    /// Trained and evaluated.
    pub done: usize,
    /// Started but not finished, or trained and not yet evaluated.
    pub started: usize,
    /// Not started.
    pub missing: usize,
    /// Env steps trained so far and in all, over the shard's learner runs.
    pub env_steps: u64,
    pub total_steps: u64,
    /// Seconds until the shard's training is done at its pace so far (training wall time per env
    /// step over its runs, shared by the runs in progress); `None` before any step.
    pub eta_s: Option<f64>,
}

/// The progress of every shard of the grid in `out`.
pub fn status(out: &Path) -> Result<Vec<ShardStatus>, ExperimentError> {
    let spec = load_grid(out)?;
    let tasks = plan(&spec)?;
    let settings = spec.eval_settings();
    let parts: Vec<(Option<Shard>, Vec<usize>)> = match recorded_count(out)? {
        None => vec![(None, (0..tasks.len()).collect())],
        Some(count) => (0..count)
            .map(|index| {
                (
                    Some(Shard { index, count }),
                    shard_tasks(&tasks, spec.eval_episodes, index, count),
                )
            })
            .collect(),
    };
    let mut rows = Vec::new();
    for (shard, mine) in parts {
        let mut row = ShardStatus {
            shard,
            done: 0,
            started: 0,
            missing: 0,
            env_steps: 0,
            total_steps: 0,
            eta_s: None,
        };
        let mut wall = 0.0;
        let mut running = 0usize;
        for &i in &mine {
            let task = &tasks[i];
            let learner = task.config.is_some();
            if learner {
                row.total_steps += spec.steps;
            }
            match stored_result(task, &settings)? {
                Ok(r) => {
                    row.done += 1;
                    if let Some(last) = r.metrics.last() {
                        row.env_steps += last.env_steps;
                        wall += last.wall_s;
                    }
                }
                Err(Missing::Unfinished { env_steps, wall_s }) => {
                    row.started += 1;
                    running += 1;
                    row.env_steps += env_steps;
                    wall += wall_s;
                }
                Err(Missing::NotEvaluated) => {
                    row.started += 1;
                    if learner {
                        row.env_steps += spec.steps;
                    }
                }
                Err(Missing::NotStarted) => row.missing += 1,
            }
        }
        if row.env_steps > 0 {
            let per_step = wall / row.env_steps as f64;
            let left = row.total_steps.saturating_sub(row.env_steps) as f64;
            row.eta_s = Some(left * per_step / running.max(1) as f64);
        }
        rows.push(row);
    }
    Ok(rows)
}

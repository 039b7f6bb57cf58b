//! `evasion compare`: the grid scenarios x agents x seeds, every learner on the same env-step
//! budget, runs spread over a fixed number of worker threads, each run an ordinary run folder, then
//! held-out evaluation of every final policy and a report (markdown table, CSV, plots).
//!
//! Layout of the output folder `OUT`:
//! - `runs/<scenario>__<agent>__<seed>/`: one run folder per learner run (see [`super::run`]),
//!   plus `eval.json`; `runs/<scenario>__<baseline>/eval.json` for each baseline;
//! - `results.csv`: one row per run; `report.md`: the table per cell; `plots/`: SVG + PNG figures;
//! - `compare.json`: the grid's settings, so a rerun with other settings is refused instead of
//!   mixing two grids in one report.
//! - `shards.json`: the number of shards, once the grid is split (`--shard I/K`, `--slurm K`);
//!   `slurm/`: the job scripts and `logs/` of `--slurm`.
//!
//! A shard trains and evaluates only its own runs (`plan::shard_tasks`) and writes no report;
//! [`merge`] (or a plain compare once every run is done) writes it from the run folders.
//!
//! Run folders are named from scenario, agent and seed alone, so rerunning an interrupted compare
//! with the same arguments skips finished runs and resumes the others from their checkpoints.

mod analysis;
mod execute;
mod plan;
#[cfg(feature = "plots")]
mod plots;
mod report;
mod results_csv;
mod shard;
mod slurm;
mod spec;
mod status;

pub use analysis::{success_at, time_to_threshold, CellSummary};
pub use report::cells_table;
pub use shard::Shard;
pub use slurm::{submit, write_slurm, SlurmFiles, SlurmRequest, Submitted};
pub use spec::{default_out, AgentSpec, CompareSpec};
pub use status::{status, ShardStatus};

use super::progress::GridProgress;
use super::run;
use super::ExperimentError;
use crate::persist::atomic::write_atomic;
use execute::{execute, stored_result, Missing, RunResult, TaskResult};
use plan::{cost_rank, plan, prepare, shard_tasks, Task, KEY_FILE};
use spec::GridKey;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Bootstrap replicates of each cell's confidence interval (rliable uses 50 000; with a handful of
/// seeds per cell 10 000 already fixes the percentiles to about ±0.005).
pub const BOOTSTRAP_REPS: usize = 10_000;

/// Points per learning curve (aligned env-step bins, the same for every seed).
pub const CURVE_POINTS: u64 = 20;

/// How [`compare`] ended.
#[derive(Debug, Clone, PartialEq)]
pub enum CompareOutcome {
    /// Every run finished; the report is at `report`.
    Finished {
        report: PathBuf,
        cells: Vec<CellSummary>,
        wall_s: f64,
    },
    /// A shard's runs are all trained and evaluated; the report waits for the merge.
    ShardDone {
        shard: Shard,
        runs: usize,
        wall_s: f64,
    },
    /// Stopped on request; unfinished runs hold checkpoints. Rerun the same command to go on.
    Interrupted,
}

/// Runs (or continues) the comparison `spec`. Progress goes to stderr, as a bar if `bar`.
pub fn compare(
    spec: &CompareSpec,
    bar: bool,
    stop: &AtomicBool,
) -> Result<CompareOutcome, ExperimentError> {
    let started = Instant::now();
    spec.validate()?;
    let all = plan(spec)?;
    let mine: Vec<usize> = match spec.shard {
        None => (0..all.len()).collect(),
        Some(s) => shard_tasks(&all, spec.eval_episodes, s.index, s.count),
    };
    prepare(spec, &all, &mine)?;
    if let Some(s) = spec.shard {
        shard::record_count(&spec.out, s.count, "shard")?;
    }
    let tasks: Vec<Task> = mine.iter().map(|&i| all[i].clone()).collect();

    let remaining: Vec<&Task> = tasks
        .iter()
        .filter(|t| t.config.is_some() && !run::is_finished(&t.dir))
        .collect();
    let total_steps = remaining.len() as u64 * spec.steps;
    let progress = GridProgress::new(tasks.len(), total_steps, bar);
    progress.println(&format!(
        "compare{}: {} runs ({} to train, {} env steps each) on {} worker thread(s)",
        spec.shard
            .map_or_else(String::new, |s| format!(" shard {s}")),
        tasks.len(),
        remaining.len(),
        spec.steps,
        spec.jobs
    ));

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(spec.jobs)
        .build()
        .map_err(|e| ExperimentError::Invalid {
            key: "jobs",
            message: format!("cannot start {} threads: {e}", spec.jobs),
        })?;
    // Longest runs first (the DQN), so the last worker to finish is not the one that started a
    // long run last. A shared index hands out runs one at a time.
    let mut order: Vec<usize> = (0..tasks.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(cost_rank(&tasks[i])));
    let next = AtomicUsize::new(0);
    // A run another process is training (another compare on the same folder): no new runs are
    // started here, and the compare ends with that process named.
    let busy = AtomicBool::new(false);
    let results: Mutex<Vec<Option<TaskResult>>> =
        Mutex::new((0..tasks.len()).map(|_| None).collect());
    let eval_settings = spec.eval_settings();
    pool.scope(|scope| {
        for _ in 0..spec.jobs {
            scope.spawn(|_| loop {
                if stop.load(Ordering::Relaxed) || busy.load(Ordering::Relaxed) {
                    break;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&i) = order.get(k) else { break };
                let result = execute(&tasks[i], &eval_settings, &progress, stop);
                if matches!(result, Err(ExperimentError::Busy { .. })) {
                    busy.store(true, Ordering::Relaxed);
                }
                results.lock().expect("results lock")[i] = Some(result);
            });
        }
    });
    progress.finish();

    let mut finished = Vec::with_capacity(tasks.len());
    let mut failures = Vec::new();
    for (task, r) in tasks
        .iter()
        .zip(results.into_inner().expect("results lock"))
    {
        match r {
            Some(Ok(Some(result))) => finished.push(result),
            Some(Ok(None)) | None => {}
            Some(Err(e @ ExperimentError::Busy { .. })) => return Err(e),
            Some(Err(e)) => failures.push(format!("{}: {e}", task.dir.display())),
        }
    }
    if let Some(first) = failures.first() {
        return Err(ExperimentError::RunsFailed {
            count: failures.len(),
            first: first.clone(),
        });
    }
    if finished.len() < tasks.len() {
        return Ok(CompareOutcome::Interrupted);
    }
    if let Some(shard) = spec.shard {
        return Ok(CompareOutcome::ShardDone {
            shard,
            runs: tasks.len(),
            wall_s: started.elapsed().as_secs_f64(),
        });
    }
    write_outputs(spec, &finished, started)
}

/// `results.csv`, `plots/` and `report.md` from every run of the grid, in grid order.
fn write_outputs(
    spec: &CompareSpec,
    finished: &[RunResult],
    started: Instant,
) -> Result<CompareOutcome, ExperimentError> {
    let cells = analysis::summarize(spec, finished);
    results_csv::write_results(spec, finished)?;
    // A build without the `plots` feature writes the report without figures.
    #[cfg(feature = "plots")]
    let plots = plots::write_plots(spec, finished)?;
    #[cfg(not(feature = "plots"))]
    let plots = Vec::new();
    let wall_s = started.elapsed().as_secs_f64();
    let report = spec.out.join("report.md");
    let text = report::report_markdown(spec, &cells, &plots, wall_s);
    write_atomic(&report, text.as_bytes()).map_err(|e| ExperimentError::io(&report, e))?;
    Ok(CompareOutcome::Finished {
        report,
        cells,
        wall_s,
    })
}

/// The grid an output folder holds, from its `compare.json`.
fn load_grid(out: &Path) -> Result<CompareSpec, ExperimentError> {
    let key_path = out.join(KEY_FILE);
    if !key_path.is_file() {
        return Err(ExperimentError::NotACompare(out.display().to_string()));
    }
    Ok(CompareSpec::from_key(GridKey::load(&key_path)?, out))
}

/// `compare --merge OUT`: the report of the grid in `out` from what its shards left, without
/// training or evaluating anything. The same files as a single-machine `compare` of the grid
/// (wall times aside). Runs not finished or not evaluated are an error naming each of them and
/// the shard that owes it.
pub fn merge(out: &Path) -> Result<CompareOutcome, ExperimentError> {
    let started = Instant::now();
    let spec = load_grid(out)?;
    let tasks = plan(&spec)?;
    let owners = owners(&spec, &tasks)?;
    let settings = spec.eval_settings();
    let mut finished = Vec::with_capacity(tasks.len());
    let mut missing: Vec<(String, String)> = Vec::new();
    let mut owing = std::collections::BTreeSet::new();
    for (i, task) in tasks.iter().enumerate() {
        match stored_result(task, &settings)? {
            Ok(r) => finished.push(r),
            Err(why) => {
                let name = task
                    .dir
                    .strip_prefix(out)
                    .unwrap_or(&task.dir)
                    .display()
                    .to_string();
                let why = match why {
                    Missing::NotStarted => "not started".to_string(),
                    Missing::Unfinished { env_steps, .. } => {
                        format!("unfinished at env step {env_steps} of {}", spec.steps)
                    }
                    Missing::NotEvaluated => "not evaluated".to_string(),
                };
                let owner = match &owners {
                    Some(o) => {
                        owing.insert(o[i].index);
                        format!("shard {}, ", o[i])
                    }
                    None => String::new(),
                };
                missing.push((name, format!("{owner}{why}")));
            }
        }
    }
    if !missing.is_empty() {
        let list: Vec<String> = missing
            .iter()
            .map(|(name, why)| format!("{name} ({why})"))
            .collect();
        let rerun = match &owners {
            Some(o) => format!(
                "rerun shard(s) {} of {} (`--shard I/{}`), then merge again",
                owing
                    .iter()
                    .map(|i| i.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                o[0].count,
                o[0].count
            ),
            None => "rerun the compare, then merge again".to_string(),
        };
        return Err(ExperimentError::MissingRuns {
            missing: missing.len(),
            total: tasks.len(),
            list: list.join(", "),
            rerun,
        });
    }
    write_outputs(&spec, &finished, started)
}

/// The shard (as `I/K`) that owns each task, if the folder was split into shards.
fn owners(spec: &CompareSpec, tasks: &[Task]) -> Result<Option<Vec<Shard>>, ExperimentError> {
    let Some(count) = shard::recorded_count(&spec.out)? else {
        return Ok(None);
    };
    let mut owner = vec![Shard { index: 0, count }; tasks.len()];
    for index in 0..count {
        for i in shard_tasks(tasks, spec.eval_episodes, index, count) {
            owner[i] = Shard { index, count };
        }
    }
    Ok(Some(owner))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::presets::{DiscretizerKind, LearnerKind};
    use crate::learn::train::EpisodeRecord;

    fn row(env_steps: u64, outcome: &str) -> EpisodeRecord {
        EpisodeRecord {
            episode: 0,
            env_steps,
            episode_return: 0.0,
            length: 1,
            outcome: serde_json::from_str(&format!("\"{outcome}\"")).unwrap(),
            epsilon: 0.0,
            td_loss: None,
            q_mean: None,
            phase: crate::scenario::Phase::Dense,
            wall_s: env_steps as f64 / 1000.0,
        }
    }

    #[test]
    fn agent_spellings() {
        assert_eq!(
            AgentSpec::parse("qtable-kmeans").unwrap(),
            AgentSpec::Learner {
                kind: LearnerKind::Qtable,
                discretizer: Some(DiscretizerKind::Kmeans)
            }
        );
        assert_eq!(
            AgentSpec::parse("dqn").unwrap(),
            AgentSpec::Learner {
                kind: LearnerKind::Dqn,
                discretizer: None
            }
        );
        assert_eq!(
            AgentSpec::parse("flee").unwrap(),
            AgentSpec::Baseline(crate::agents::BaselineKind::Flee)
        );
        assert!(AgentSpec::parse("qtable-hex").is_err());
    }

    #[test]
    fn threshold_needs_a_full_window() {
        // 19 successes: the window is not full yet; the 20th episode (a success) reaches 1.0.
        let mut rows: Vec<EpisodeRecord> = (1..=19).map(|i| row(i * 10, "escaped")).collect();
        assert_eq!(time_to_threshold(&rows, 0.5), None);
        rows.push(row(200, "truncated"));
        assert_eq!(time_to_threshold(&rows, 0.5), None);
        rows.push(row(210, "captured"));
        // 19 of 20 = 0.95.
        assert_eq!(time_to_threshold(&rows, 0.95), Some((210, 0.21)));
        assert_eq!(time_to_threshold(&rows, 0.96), None);
    }

    #[test]
    fn success_at_uses_episodes_ended_by_then() {
        let rows = vec![
            row(100, "captured"),
            row(200, "escaped"),
            row(300, "escaped"),
        ];
        assert_eq!(success_at(&rows, 50), None);
        assert_eq!(success_at(&rows, 100), Some(0.0));
        assert_eq!(success_at(&rows, 250), Some(0.5));
        assert!((success_at(&rows, 300).unwrap() - 2.0 / 3.0).abs() < 1e-12);
    }

    /// The table's "curve reaches" is read off the figure's curve. Seed a escapes its first 20
    /// episodes (one every 50 env steps) and is captured after; seed b is always captured. By
    /// the per-run first crossing, a "reached" 0.6 at step 1000; the figure's mean never exceeds
    /// 0.5, and the table says so.
    #[test]
    fn the_curve_reaches_the_threshold_where_the_figure_draws_it() {
        // Budget 2000: the figure's points are 100, 200, ..., 2000.
        assert_eq!(analysis::curve_points(2000)[..3], [100, 200, 300]);
        let a: Vec<EpisodeRecord> = (1..=40)
            .map(|i| row(i * 50, if i <= 20 { "escaped" } else { "captured" }))
            .collect();
        let b: Vec<EpisodeRecord> = (1..=40).map(|i| row(i * 50, "captured")).collect();
        assert_eq!(time_to_threshold(&a, 0.6), Some((1000, 1.0)));
        assert_eq!(analysis::mean_curve_reaches(&[&a, &b], 2000, 0.6), None);
        // At the first point, 100: a 2 of 2 escaped, b 0 of 2; the mean 0.5 reaches 0.5 there,
        // a alone at it, both at 0.1 training seconds.
        assert_eq!(
            analysis::mean_curve_reaches(&[&a, &b], 2000, 0.5),
            Some((100, 1, 0.1))
        );
    }
}

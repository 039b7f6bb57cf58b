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
//!
//! Run folders are named from scenario, agent and seed alone, so rerunning an interrupted compare
//! with the same arguments skips finished runs and resumes the others from their checkpoints.

use super::eval::{evaluate_baseline, evaluate_policy, EvalSettings, EvalSummary};
use super::progress::GridProgress;
use super::run::DiscretizerKind;
use super::run::{
    self, agent_label, check_dir, load_policy, read_metrics, write_config, Existing, MetricsRow,
    RunConfig, RunOutcome, RunRequest, ROLLING_WINDOW,
};
use super::ExperimentError;
use crate::evaders::BASELINES;
use crate::fsutil::write_atomic;
use crate::learners::LearnerKind;
use crate::report::{learning_curves, success_vs_pursuers, CurveSeries, PointSeries};
use crate::scenario::Scenario;
use crate::stats::{iqm, mean, mean_ci95, stratified_bootstrap_ci, wilson_interval, Z_95};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Bootstrap replicates of each cell's confidence interval (rliable uses 50 000; with a handful of
/// seeds per cell 10 000 already fixes the percentiles to about ±0.005).
pub const BOOTSTRAP_REPS: usize = 10_000;

/// Points per learning curve (aligned env-step bins, the same for every seed).
pub const CURVE_POINTS: u64 = 20;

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
    Baseline(String),
}

impl AgentSpec {
    /// Parses one `--agents` entry.
    pub fn parse(arg: &str) -> Result<AgentSpec, ExperimentError> {
        use clap::ValueEnum;
        if BASELINES.contains(&arg) {
            return Ok(AgentSpec::Baseline(arg.to_string()));
        }
        if let Ok(kind) = LearnerKind::from_str(arg, false) {
            return Ok(AgentSpec::Learner {
                kind,
                discretizer: None,
            });
        }
        if let Some(d) = arg.strip_prefix("qtable-") {
            if let Ok(d) = DiscretizerKind::from_str(d, false) {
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
    /// Learner settings file (`[qtable]`, `[dqn]`).
    pub config: Option<PathBuf>,
    pub checkpoint_every: u64,
    /// The command line, for the report.
    pub command: String,
}

/// The settings that fix a grid's numbers (not `jobs`), as saved in `compare.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct GridKey {
    scenarios: Vec<String>,
    pursuers: Vec<usize>,
    agents: Vec<AgentSpec>,
    seeds: u64,
    steps: u64,
    eval_episodes: u64,
    eval_seed_base: u64,
    threshold: f64,
    config: Option<PathBuf>,
}

impl CompareSpec {
    fn key(&self) -> GridKey {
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
        }
    }

    fn validate(&self) -> Result<(), ExperimentError> {
        let invalid = |key, message: String| Err(ExperimentError::Invalid { key, message });
        if self.scenarios.is_empty() {
            return invalid("--scenarios", "needs at least one scenario".into());
        }
        if self.agents.is_empty() {
            return invalid("--agents", "needs at least one agent".into());
        }
        if self.seeds == 0 {
            return invalid("--seeds", "must be >= 1, got 0".into());
        }
        if self.steps == 0 {
            return invalid("--steps", "must be >= 1, got 0".into());
        }
        if self.jobs == 0 {
            return invalid("--jobs", "must be >= 1, got 0".into());
        }
        if self.eval_episodes == 0 {
            return invalid("--eval-episodes", "must be >= 1, got 0".into());
        }
        if !(self.threshold > 0.0 && self.threshold <= 1.0) {
            return invalid(
                "--threshold",
                format!("must be in (0, 1], got {}", self.threshold),
            );
        }
        Ok(())
    }

    fn eval_settings(&self) -> EvalSettings {
        EvalSettings {
            episodes: self.eval_episodes,
            seed_base: self.eval_seed_base,
            record: None,
        }
    }
}

/// The default output folder under `root`: `compare__<hash of the grid settings>`, so rerunning
/// the same command finds the interrupted grid again, and a different grid gets its own folder.
pub fn default_out(root: &Path, spec: &CompareSpec) -> PathBuf {
    let key = serde_json::to_string(&spec.key()).expect("grid settings serialize");
    let hash = crate::policy::fnv1a64(key.as_bytes());
    root.join(format!("compare__{:08x}", hash as u32))
}

/// One run of the grid.
#[derive(Debug, Clone)]
struct Task {
    scenario: Scenario,
    agent: String,
    /// `None` for baselines (not trained).
    seed: Option<u64>,
    dir: PathBuf,
    /// The run's resolved config (learners only).
    config: Option<RunConfig>,
}

/// What one finished run contributes to the report.
#[derive(Debug, Clone)]
struct RunResult {
    task: Task,
    eval: EvalSummary,
    metrics: Vec<MetricsRow>,
}

/// A task's result: `Ok(None)` if it was stopped before finishing.
type TaskResult = Result<Option<RunResult>, ExperimentError>;

/// A cell of the report: one scenario and one agent, over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellSummary {
    pub scenario: String,
    pub regime: String,
    pub pursuers: usize,
    pub agent: String,
    /// Runs in the cell (seeds; 1 for a baseline).
    pub runs: usize,
    /// IQM across seeds of the held-out success rate (a baseline: its success rate).
    pub success: f64,
    /// 95% CI: stratified bootstrap of the IQM (learners), Wilson over episodes (baselines).
    pub ci_low: f64,
    pub ci_high: f64,
    pub mean_survival_s: f64,
    /// Runs whose rolling training success reached the threshold.
    pub reached: usize,
    /// Median over those runs of the env steps and wall seconds at which it first did.
    pub median_steps_to_threshold: Option<f64>,
    pub median_wall_s_to_threshold: Option<f64>,
    /// Median training wall time of the cell's runs.
    pub median_train_wall_s: Option<f64>,
}

/// How [`compare`] ended.
#[derive(Debug, Clone, PartialEq)]
pub enum CompareOutcome {
    /// Every run finished; the report is at `report`.
    Finished {
        report: PathBuf,
        cells: Vec<CellSummary>,
        wall_s: f64,
    },
    /// Stopped on request; unfinished runs hold checkpoints. Rerun the same command to go on.
    Interrupted,
}

/// One row of `results.csv`.
#[derive(Debug, Clone, Serialize)]
struct ResultRow<'a> {
    scenario: &'a str,
    regime: &'a str,
    pursuers: usize,
    agent: &'a str,
    seed: Option<u64>,
    steps: u64,
    episodes: u64,
    train_wall_s: Option<f64>,
    final_rolling_success: Option<f64>,
    eval_episodes: u64,
    success_rate: f64,
    wilson_low: f64,
    wilson_high: f64,
    mean_survival_s: f64,
    mean_closest_m: f64,
    steps_to_threshold: Option<u64>,
    wall_s_to_threshold: Option<f64>,
    run: String,
}

/// `eval.json` of a run folder: an evaluation and the settings it was made with.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct EvalRecord {
    episodes: u64,
    seed_base: u64,
    summary: EvalSummary,
}

/// Runs (or continues) the comparison `spec`. Progress goes to stderr, as a bar if `bar`.
pub fn compare(
    spec: &CompareSpec,
    bar: bool,
    stop: &AtomicBool,
) -> Result<CompareOutcome, ExperimentError> {
    let started = Instant::now();
    spec.validate()?;
    let tasks = plan(spec)?;
    prepare(spec, &tasks)?;

    let remaining: Vec<&Task> = tasks
        .iter()
        .filter(|t| t.config.is_some() && !run::is_finished(&t.dir))
        .collect();
    let total_steps = remaining.len() as u64 * spec.steps;
    let progress = GridProgress::new(tasks.len(), total_steps, bar);
    progress.println(&format!(
        "compare: {} runs ({} to train, {} env steps each) on {} worker thread(s)",
        tasks.len(),
        remaining.len(),
        spec.steps,
        spec.jobs
    ));

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(spec.jobs)
        .build()
        .map_err(|e| ExperimentError::Invalid {
            key: "--jobs",
            message: format!("cannot start {} threads: {e}", spec.jobs),
        })?;
    // Longest runs first (the DQN), so the last worker to finish is not the one that started a
    // long run last. A shared index hands out runs one at a time.
    let mut order: Vec<usize> = (0..tasks.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(cost_rank(&tasks[i])));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<TaskResult>>> =
        Mutex::new((0..tasks.len()).map(|_| None).collect());
    let eval_settings = spec.eval_settings();
    pool.scope(|scope| {
        for _ in 0..spec.jobs {
            scope.spawn(|_| loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&i) = order.get(k) else { break };
                let result = execute(&tasks[i], &eval_settings, &progress, stop);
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

    let cells = summarize(spec, &finished);
    write_results(spec, &finished)?;
    let plots = write_plots(spec, &finished)?;
    let wall_s = started.elapsed().as_secs_f64();
    let report = spec.out.join("report.md");
    let text = report_markdown(spec, &cells, &plots, wall_s);
    write_atomic(&report, text.as_bytes()).map_err(|e| ExperimentError::io(&report, e))?;
    Ok(CompareOutcome::Finished {
        report,
        cells,
        wall_s,
    })
}

fn cost_rank(task: &Task) -> u8 {
    match task.config.as_ref().map(|c| c.run.agent) {
        Some(LearnerKind::Dqn) => 2,
        Some(LearnerKind::Qtable) => 1,
        None => 0,
    }
}

/// Resolves every scenario, agent and seed of the grid, in report order.
fn plan(spec: &CompareSpec) -> Result<Vec<Task>, ExperimentError> {
    let counts: Vec<Option<usize>> = if spec.pursuers.is_empty() {
        vec![None]
    } else {
        spec.pursuers.iter().map(|&n| Some(n)).collect()
    };
    let mut tasks = Vec::new();
    let mut names = BTreeSet::new();
    for arg in &spec.scenarios {
        for &n in &counts {
            let scenario = run::load_scenario(arg, n)?;
            if !names.insert(scenario.name.clone()) {
                return Err(ExperimentError::Invalid {
                    key: "--scenarios",
                    message: format!("scenario `{}` appears twice in the grid", scenario.name),
                });
            }
            let mut labels = BTreeSet::new();
            for agent in &spec.agents {
                match agent {
                    AgentSpec::Baseline(name) => {
                        labels.insert(name.clone());
                        tasks.push(Task {
                            dir: spec
                                .out
                                .join("runs")
                                .join(format!("{}__{name}", scenario.name)),
                            scenario: scenario.clone(),
                            agent: name.clone(),
                            seed: None,
                            config: None,
                        });
                    }
                    AgentSpec::Learner { kind, discretizer } => {
                        for seed in 0..spec.seeds {
                            let config = RunRequest {
                                scenario: arg.clone(),
                                pursuers: n,
                                agent: *kind,
                                discretizer: *discretizer,
                                config: spec.config.clone(),
                                seed,
                                steps: spec.steps,
                                checkpoint_every: spec.checkpoint_every,
                            }
                            .resolve()?;
                            let l = agent_label(*kind, &config.learner);
                            if seed == 0 && !labels.insert(l.clone()) {
                                return Err(ExperimentError::Invalid {
                                    key: "--agents",
                                    message: format!("agent `{l}` appears twice"),
                                });
                            }
                            tasks.push(Task {
                                dir: spec
                                    .out
                                    .join("runs")
                                    .join(format!("{}__{l}__{seed}", scenario.name)),
                                scenario: scenario.clone(),
                                agent: l,
                                seed: Some(seed),
                                config: Some(config),
                            });
                        }
                    }
                }
            }
        }
    }
    Ok(tasks)
}

/// Checks the output folder and every run folder before any work starts, then writes the
/// missing `config.toml`s: a different grid or run in the way is an error with nothing touched.
fn prepare(spec: &CompareSpec, tasks: &[Task]) -> Result<(), ExperimentError> {
    let key_path = spec.out.join("compare.json");
    let key = spec.key();
    if key_path.exists() {
        let text =
            std::fs::read_to_string(&key_path).map_err(|e| ExperimentError::io(&key_path, e))?;
        let there: GridKey =
            serde_json::from_str(&text).map_err(|e| ExperimentError::BadRunFile {
                path: key_path.display().to_string(),
                message: e.to_string(),
            })?;
        if there != key {
            return Err(ExperimentError::OtherRunExists {
                dir: spec.out.display().to_string(),
                difference: "a comparison with other settings".into(),
            });
        }
    } else if spec.out.exists()
        && std::fs::read_dir(&spec.out)
            .map_err(|e| ExperimentError::io(&spec.out, e))?
            .next()
            .is_some()
    {
        return Err(ExperimentError::NotEmpty(spec.out.display().to_string()));
    }
    let mut fresh = Vec::new();
    for t in tasks {
        if let Some(config) = &t.config {
            if check_dir(&t.dir, config)? == Existing::Nothing {
                fresh.push((t, config));
            }
        }
    }
    std::fs::create_dir_all(&spec.out).map_err(|e| ExperimentError::io(&spec.out, e))?;
    let json = serde_json::to_string_pretty(&key).expect("grid settings serialize");
    write_atomic(&key_path, json.as_bytes()).map_err(|e| ExperimentError::io(&key_path, e))?;
    for (t, config) in fresh {
        write_config(&t.dir, config)?;
    }
    Ok(())
}

/// Trains (or finishes) one run and evaluates it; `Ok(None)` if stopped first.
fn execute(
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
        None => evaluate_baseline(&task.agent, &task.scenario, settings)?,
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

/// The first episode at which the rolling success rate over the last [`ROLLING_WINDOW`] completed
/// training episodes (a full window) reaches `threshold`: its env steps and wall seconds.
pub fn time_to_threshold(rows: &[MetricsRow], threshold: f64) -> Option<(u64, f64)> {
    let mut window = std::collections::VecDeque::with_capacity(ROLLING_WINDOW);
    let mut successes = 0usize;
    for r in rows.iter().filter(|r| r.is_complete()) {
        if window.len() == ROLLING_WINDOW && window.pop_front() == Some(true) {
            successes -= 1;
        }
        window.push_back(r.is_success());
        successes += usize::from(r.is_success());
        if window.len() == ROLLING_WINDOW
            && successes as f64 >= threshold * ROLLING_WINDOW as f64 - 1e-9
        {
            return Some((r.env_steps, r.wall_s));
        }
    }
    None
}

/// The rolling training success rate at env step `x`: over the last [`ROLLING_WINDOW`] completed
/// episodes that ended by then (fewer early on), `None` before the first.
pub fn success_at(rows: &[MetricsRow], x: u64) -> Option<f64> {
    let done: Vec<&MetricsRow> = rows
        .iter()
        .filter(|r| r.is_complete() && r.env_steps <= x)
        .collect();
    let last = &done[done.len().saturating_sub(ROLLING_WINDOW)..];
    (!last.is_empty())
        .then(|| last.iter().filter(|r| r.is_success()).count() as f64 / last.len() as f64)
}

fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    })
}

/// The report's cells, in grid order.
fn summarize(spec: &CompareSpec, results: &[RunResult]) -> Vec<CellSummary> {
    let mut cells: Vec<CellSummary> = Vec::new();
    let mut seen = BTreeSet::new();
    for r in results {
        let key = (r.task.scenario.name.clone(), r.task.agent.clone());
        if !seen.insert(key.clone()) {
            continue;
        }
        let runs: Vec<&RunResult> = results
            .iter()
            .filter(|o| o.task.scenario.name == key.0 && o.task.agent == key.1)
            .collect();
        let rates: Vec<f64> = runs.iter().map(|o| o.eval.success_rate).collect();
        let (success, ci_low, ci_high) = if r.task.config.is_some() {
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            stratified_bootstrap_ci(
                std::slice::from_ref(&rates),
                iqm,
                BOOTSTRAP_REPS,
                0.95,
                &mut rng,
            )
        } else {
            let e = &r.eval;
            (e.success_rate, e.wilson_low, e.wilson_high)
        };
        let reached: Vec<(u64, f64)> = runs
            .iter()
            .filter_map(|o| time_to_threshold(&o.metrics, spec.threshold))
            .collect();
        let mut steps: Vec<f64> = reached.iter().map(|x| x.0 as f64).collect();
        let mut walls: Vec<f64> = reached.iter().map(|x| x.1).collect();
        let mut train_walls: Vec<f64> = runs
            .iter()
            .filter_map(|o| o.metrics.last().map(|m| m.wall_s))
            .collect();
        cells.push(CellSummary {
            scenario: key.0.clone(),
            regime: r.task.scenario.regime.as_str().to_string(),
            pursuers: r.task.scenario.pursuers,
            agent: key.1.clone(),
            runs: runs.len(),
            success,
            ci_low,
            ci_high,
            mean_survival_s: mean(
                &runs
                    .iter()
                    .map(|o| o.eval.mean_survival_s)
                    .collect::<Vec<_>>(),
            ),
            reached: reached.len(),
            median_steps_to_threshold: if r.task.config.is_some() {
                median(&mut steps)
            } else {
                None
            },
            median_wall_s_to_threshold: median(&mut walls),
            median_train_wall_s: median(&mut train_walls),
        });
    }
    cells
}

fn write_results(spec: &CompareSpec, results: &[RunResult]) -> Result<(), ExperimentError> {
    let path = spec.out.join("results.csv");
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in results {
        let t = &r.task;
        let reached = time_to_threshold(&r.metrics, spec.threshold);
        let row = ResultRow {
            scenario: &t.scenario.name,
            regime: t.scenario.regime.as_str(),
            pursuers: t.scenario.pursuers,
            agent: &t.agent,
            seed: t.seed,
            steps: if t.config.is_some() { spec.steps } else { 0 },
            episodes: r.metrics.len() as u64,
            train_wall_s: r.metrics.last().map(|m| m.wall_s),
            final_rolling_success: success_at(&r.metrics, u64::MAX),
            eval_episodes: r.eval.episodes,
            success_rate: r.eval.success_rate,
            wilson_low: r.eval.wilson_low,
            wilson_high: r.eval.wilson_high,
            mean_survival_s: r.eval.mean_survival_s,
            mean_closest_m: r.eval.mean_closest_m,
            steps_to_threshold: reached.map(|x| x.0),
            wall_s_to_threshold: reached.map(|x| x.1),
            run: t
                .dir
                .strip_prefix(&spec.out)
                .unwrap_or(&t.dir)
                .display()
                .to_string(),
        };
        w.serialize(&row)
            .map_err(|e| ExperimentError::io(&path, std::io::Error::other(e)))?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| ExperimentError::io(&path, std::io::Error::other(e.to_string())))?;
    write_atomic(&path, &bytes).map_err(|e| ExperimentError::io(&path, e))
}

/// File-name-safe form of a scenario name (`slow-3@n5` -> `slow-3_n5`).
fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes the figures; returns (caption, relative path of the PNG) per figure.
fn write_plots(
    spec: &CompareSpec,
    results: &[RunResult],
) -> Result<Vec<(String, String)>, ExperimentError> {
    let dir = spec.out.join("plots");
    let mut figures = Vec::new();
    let mut scenarios: Vec<&Scenario> = Vec::new();
    for r in results {
        if !scenarios.iter().any(|s| s.name == r.task.scenario.name) {
            scenarios.push(&r.task.scenario);
        }
    }
    let mut agents: Vec<&str> = Vec::new();
    for r in results {
        if !agents.contains(&r.task.agent.as_str()) {
            agents.push(&r.task.agent);
        }
    }
    let edges: Vec<u64> = (1..=CURVE_POINTS)
        .map(|k| spec.steps * k / CURVE_POINTS)
        .collect();

    // Learning curves: per scenario, one series per learner, mean and 95% t-interval over seeds
    // of the rolling training success rate at each aligned env-step bin edge.
    for s in &scenarios {
        let mut series = Vec::new();
        for agent in &agents {
            let runs: Vec<&RunResult> = results
                .iter()
                .filter(|r| {
                    r.task.config.is_some()
                        && r.task.scenario.name == s.name
                        && r.task.agent == *agent
                })
                .collect();
            if runs.is_empty() {
                continue;
            }
            let mut c = CurveSeries {
                label: format!("{agent} ({} seeds)", runs.len()),
                x: vec![],
                mean: vec![],
                low: vec![],
                high: vec![],
            };
            for &x in &edges {
                let values: Option<Vec<f64>> =
                    runs.iter().map(|r| success_at(&r.metrics, x)).collect();
                if let Some(values) = values {
                    let (m, lo, hi) = mean_ci95(&values);
                    c.x.push(x as f64);
                    c.mean.push(m);
                    // A rate lies in [0, 1]; the t-interval can reach past it with few seeds.
                    // (`clamp` keeps the NaN bounds of a single seed: no band there.)
                    c.low.push(lo.clamp(0.0, 1.0));
                    c.high.push(hi.clamp(0.0, 1.0));
                }
            }
            if !c.x.is_empty() {
                series.push(c);
            }
        }
        if series.is_empty() {
            continue;
        }
        let stem = dir.join(format!("learning_{}", file_stem(&s.name)));
        learning_curves(
            &stem,
            &format!(
                "{}: rolling training success ({ROLLING_WINDOW} episodes), mean and 95% CI over seeds",
                s.name
            ),
            &series,
        )?;
        figures.push((
            format!("Learning curves, {}", s.name),
            format!("plots/learning_{}.png", file_stem(&s.name)),
        ));
    }

    // Success vs number of pursuers, per regime with at least two pursuer counts.
    let regimes: BTreeSet<&str> = scenarios.iter().map(|s| s.regime.as_str()).collect();
    for regime in regimes {
        let counts: BTreeSet<usize> = scenarios
            .iter()
            .filter(|s| s.regime.as_str() == regime)
            .map(|s| s.pursuers)
            .collect();
        if counts.len() < 2 {
            continue;
        }
        let mut series = Vec::new();
        for agent in &agents {
            let mut p = PointSeries {
                label: agent.to_string(),
                n: vec![],
                value: vec![],
                low: vec![],
                high: vec![],
            };
            for &n in &counts {
                let runs: Vec<&RunResult> = results
                    .iter()
                    .filter(|r| {
                        r.task.agent == *agent
                            && r.task.scenario.pursuers == n
                            && r.task.scenario.regime.as_str() == regime
                    })
                    .collect();
                if runs.is_empty() {
                    continue;
                }
                let (v, lo, hi) = if runs[0].task.config.is_some() {
                    // Scenarios sharing (regime, n) are the strata of the bootstrap.
                    let mut strata: Vec<Vec<f64>> = Vec::new();
                    let mut names: Vec<&str> = Vec::new();
                    for r in &runs {
                        match names.iter().position(|n| *n == r.task.scenario.name) {
                            Some(i) => strata[i].push(r.eval.success_rate),
                            None => {
                                names.push(&r.task.scenario.name);
                                strata.push(vec![r.eval.success_rate]);
                            }
                        }
                    }
                    let mut rng = ChaCha8Rng::seed_from_u64(0);
                    stratified_bootstrap_ci(&strata, iqm, BOOTSTRAP_REPS, 0.95, &mut rng)
                } else {
                    let escaped: u64 = runs.iter().map(|r| r.eval.escaped).sum();
                    let total: u64 = runs.iter().map(|r| r.eval.episodes).sum();
                    let (lo, hi) = wilson_interval(escaped, total, Z_95);
                    (escaped as f64 / total as f64, lo, hi)
                };
                p.n.push(n as u32);
                p.value.push(v);
                p.low.push(lo);
                p.high.push(hi);
            }
            if !p.n.is_empty() {
                series.push(p);
            }
        }
        if series.is_empty() {
            continue;
        }
        let stem = dir.join(format!("success_vs_pursuers_{regime}"));
        success_vs_pursuers(
            &stem,
            &format!(
                "{regime} regime: held-out success vs pursuers (95% CI: bootstrap of the IQM; baselines Wilson)"
            ),
            &series,
        )?;
        figures.push((
            format!("Held-out success vs number of pursuers, {regime} regime"),
            format!("plots/success_vs_pursuers_{regime}.png"),
        ));
    }
    Ok(figures)
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.digits$}"))
}

/// The report's markdown table of cells.
pub fn cells_table(cells: &[CellSummary], threshold: f64) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| scenario | n | agent | runs | held-out success (IQM) | 95% CI | mean survival (s) | reached {threshold} | env steps to {threshold} | wall s to {threshold} | train wall s |"
    );
    t.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in cells {
        let baseline = c.median_train_wall_s.is_none();
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {:.3} | [{:.3}, {:.3}]{} | {:.1} | {} | {} | {} | {} |",
            c.scenario,
            c.pursuers,
            c.agent,
            c.runs,
            c.success,
            c.ci_low,
            c.ci_high,
            if baseline { " †" } else { "" },
            c.mean_survival_s,
            if baseline {
                "-".to_string()
            } else {
                format!("{}/{}", c.reached, c.runs)
            },
            fmt_opt(c.median_steps_to_threshold, 0),
            fmt_opt(c.median_wall_s_to_threshold, 1),
            fmt_opt(c.median_train_wall_s, 1),
        );
    }
    t
}

fn report_markdown(
    spec: &CompareSpec,
    cells: &[CellSummary],
    figures: &[(String, String)],
    wall_s: f64,
) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# evasion compare\n");
    let _ = writeln!(r, "Command: `{}`\n", spec.command);
    let _ = writeln!(
        r,
        "evasion {}, written {}; this invocation took {wall_s:.1} s on {} worker thread(s).\n",
        env!("CARGO_PKG_VERSION"),
        super::utc_stamp(std::time::SystemTime::now()),
        spec.jobs
    );
    let _ = writeln!(
        r,
        "Every learner run trains for {} env steps, seeds 0..{}. Each final (greedy) policy is \
         evaluated on the same {} held-out episodes (episode seeds `eval_episode_seed({}, i)`, \
         disjoint from every training seed). Baselines are not trained and are evaluated once on \
         the same episodes.\n",
        spec.steps,
        spec.seeds - 1,
        spec.eval_episodes,
        spec.eval_seed_base
    );
    let _ = writeln!(r, "## Results\n");
    r.push_str(&cells_table(cells, spec.threshold));
    let _ = writeln!(
        r,
        "\n- held-out success: interquartile mean (IQM) across seeds of each run's held-out \
         success rate; 95% CI: stratified-bootstrap percentile interval of the IQM with {BOOTSTRAP_REPS} \
         replicates (rliable's method). † baselines: one evaluation, 95% Wilson interval over episodes.\n\
         - mean survival: mean across runs of the mean held-out episode length.\n\
         - reached / env steps / wall s to {t}: runs whose rolling training success rate over the \
         last {ROLLING_WINDOW} completed episodes first reached {t}, and the median over those runs \
         of the env steps and training wall seconds at that episode.\n\
         - train wall s: median training wall time per run (runs shared {} worker threads).\n",
        spec.jobs,
        t = spec.threshold
    );
    if !figures.is_empty() {
        let _ = writeln!(r, "## Figures\n");
        for (caption, png) in figures {
            let svg = png.trim_end_matches(".png").to_string() + ".svg";
            let _ = writeln!(
                r,
                "### {caption}\n\n![{caption}]({png})\n\n([SVG]({svg}))\n"
            );
        }
        let _ = writeln!(
            r,
            "Learning curves: mean over seeds of the rolling training success rate (last \
             {ROLLING_WINDOW} completed episodes) at {CURVE_POINTS} aligned env-step points, band: \
             95% Student-t interval over seeds, clipped to [0, 1]. Success vs pursuers: IQM across seeds with \
             stratified-bootstrap 95% CI (scenarios with the same regime and n are the strata).\n"
        );
    }
    let _ = writeln!(
        r,
        "## Files\n\n- `results.csv`: one row per run.\n- `runs/`: the run folders (config, \
         metrics, checkpoints, policy, log, eval.json).\n- `plots/`: the figures as SVG and PNG."
    );
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(env_steps: u64, outcome: &str) -> MetricsRow {
        MetricsRow {
            episode: 0,
            env_steps,
            episode_return: 0.0,
            length: 1,
            outcome: outcome.into(),
            epsilon: 0.0,
            td_loss: None,
            q_mean: None,
            phase: "dense".into(),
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
            AgentSpec::Baseline("flee".into())
        );
        assert!(AgentSpec::parse("qtable-hex").is_err());
    }

    #[test]
    fn threshold_needs_a_full_window() {
        // 19 successes: the window is not full yet; the 20th episode (a success) reaches 1.0.
        let mut rows: Vec<MetricsRow> = (1..=19).map(|i| row(i * 10, "escaped")).collect();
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
}

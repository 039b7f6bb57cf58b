//! The grid resolved into tasks (one per run folder), and the output folder checked and prepared
//! before any work starts.

use super::super::run::{agent_label, check_dir, write_config, Existing, RunConfig, RunRequest};
use super::super::ExperimentError;
use super::spec::{AgentSpec, CompareSpec, GridKey};
use crate::evaders::BaselineKind;
use crate::fsutil::write_atomic;
use crate::learners::LearnerKind;
use crate::scenario::Scenario;
use std::collections::BTreeSet;
use std::path::PathBuf;

/// One run of the grid.
#[derive(Debug, Clone)]
pub(super) struct Task {
    pub(super) scenario: Scenario,
    pub(super) agent: String,
    /// `None` for baselines (not trained).
    pub(super) seed: Option<u64>,
    pub(super) dir: PathBuf,
    /// The run's resolved config (learners only).
    pub(super) config: Option<RunConfig>,
    /// The evader evaluated (baselines only).
    pub(super) baseline: Option<BaselineKind>,
}

pub(super) fn cost_rank(task: &Task) -> u8 {
    match task.config.as_ref().map(|c| c.run.agent) {
        Some(LearnerKind::Dqn) => 2,
        Some(LearnerKind::Qtable) => 1,
        None => 0,
    }
}

/// Resolves every scenario, agent and seed of the grid, in report order.
pub(super) fn plan(spec: &CompareSpec) -> Result<Vec<Task>, ExperimentError> {
    let counts: Vec<Option<usize>> = if spec.pursuers.is_empty() {
        vec![None]
    } else {
        spec.pursuers.iter().map(|&n| Some(n)).collect()
    };
    let mut tasks = Vec::new();
    let mut names = BTreeSet::new();
    for arg in &spec.scenarios {
        for &n in &counts {
            let scenario = Scenario::load_with_pursuers(arg, n)?;
            if !names.insert(scenario.name.clone()) {
                return Err(ExperimentError::Invalid {
                    key: "scenarios",
                    message: format!("scenario `{}` appears twice in the grid", scenario.name),
                });
            }
            let mut labels = BTreeSet::new();
            for agent in &spec.agents {
                match agent {
                    AgentSpec::Baseline(kind) => {
                        let name = kind.as_str();
                        labels.insert(name.to_string());
                        tasks.push(Task {
                            dir: spec
                                .out
                                .join("runs")
                                .join(format!("{}__{name}", scenario.name)),
                            scenario: scenario.clone(),
                            agent: name.to_string(),
                            seed: None,
                            config: None,
                            baseline: Some(*kind),
                        });
                    }
                    AgentSpec::Learner { kind, discretizer } => {
                        for seed in 0..spec.seeds {
                            let config = RunRequest {
                                scenario: arg.clone(),
                                pursuers: n,
                                agent: *kind,
                                discretizer: *discretizer,
                                preset: spec.preset,
                                config: spec.config.clone(),
                                seed,
                                steps: spec.steps,
                                checkpoint_every: spec.checkpoint_every,
                            }
                            .resolve()?;
                            let l = agent_label(*kind, &config.learner);
                            if seed == 0 && !labels.insert(l.clone()) {
                                return Err(ExperimentError::Invalid {
                                    key: "agents",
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
                                baseline: None,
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
pub(super) fn prepare(spec: &CompareSpec, tasks: &[Task]) -> Result<(), ExperimentError> {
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

//! The grid resolved into tasks (one per run folder), and the output folder checked and prepared
//! before any work starts.

use super::super::run::{agent_label, check_dir, write_config, Existing, RunConfig, RunRequest};
use super::super::ExperimentError;
use super::spec::{AgentSpec, CompareSpec, GridKey};
use crate::agents::BaselineKind;
use crate::learn::presets::{DiscretizerKind, LearnerKind};
use crate::persist::atomic::write_new;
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
    match task.config.as_ref().map(|c| c.run().agent) {
        Some(LearnerKind::Dqn) => 2,
        Some(LearnerKind::Pqn) => 2,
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
                                init: None,
                                guide: None,
                                checkpoint_every: spec.checkpoint_every,
                            }
                            .resolve()?;
                            let l = agent_label(*kind, config.learner());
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

/// Checks the output folder and the run folders of `mine` (indices into `tasks`) before any work
/// starts, then writes their missing `config.toml`s: a different grid or run in the way is an
/// error with nothing touched. `compare.json` is created once, by whichever process comes first;
/// the others check theirs against it, so shards started together never write the same file.
pub(super) fn prepare(
    spec: &CompareSpec,
    tasks: &[Task],
    mine: &[usize],
) -> Result<(), ExperimentError> {
    let key_path = spec.out.join(KEY_FILE);
    let key = spec.key();
    if !key_path.exists() && spec.out.exists() {
        // Another shard may be creating compare.json right now: its temporary does not count.
        let temporary = format!(".{KEY_FILE}.new");
        for entry in std::fs::read_dir(&spec.out).map_err(|e| ExperimentError::io(&spec.out, e))? {
            let entry = entry.map_err(|e| ExperimentError::io(&spec.out, e))?;
            if !entry.file_name().to_string_lossy().starts_with(&temporary) {
                if key_path.exists() {
                    break;
                }
                return Err(ExperimentError::NotEmpty(spec.out.display().to_string()));
            }
        }
    }
    let mut fresh = Vec::new();
    if key_path.exists() {
        check_key(&key_path, &key, &spec.out)?;
    }
    for &i in mine {
        let t = &tasks[i];
        if let Some(config) = &t.config {
            if check_dir(&t.dir, config)? == Existing::Nothing {
                fresh.push((t, config));
            }
        }
    }
    std::fs::create_dir_all(&spec.out).map_err(|e| ExperimentError::io(&spec.out, e))?;
    let json = serde_json::to_string_pretty(&key).expect("grid settings serialize");
    if !write_new(&key_path, json.as_bytes()).map_err(|e| ExperimentError::io(&key_path, e))? {
        check_key(&key_path, &key, &spec.out)?;
    }
    for (t, config) in fresh {
        write_config(&t.dir, config)?;
    }
    Ok(())
}

/// The grid settings file of an output folder.
pub(super) const KEY_FILE: &str = "compare.json";

fn check_key(
    path: &std::path::Path,
    key: &GridKey,
    out: &std::path::Path,
) -> Result<(), ExperimentError> {
    if GridKey::load(path)? != *key {
        return Err(ExperimentError::OtherRunExists {
            dir: out.display().to_string(),
            difference: "a comparison with other settings".into(),
        });
    }
    Ok(())
}

/// Expected cost of a task in microseconds of one core, to balance shards. Rough figures from the
/// `docs/study.md` ("Training cost"): a DQN env step with its updates about 25 us, a Q-table step about
/// 1.5 us, a k-means codebook fit about 5 s; a held-out episode about 250 decisions, a decision
/// about 1 us, a planner decision about 4 ms (the default's searches averaged over its decisions,
/// `docs/study.md`, "The planner's budget curves"). Only the ratios matter.
pub(super) fn expected_cost(task: &Task, eval_episodes: u64) -> u64 {
    const DECISIONS_PER_EPISODE: u64 = 250;
    let per_decision = match task.baseline {
        Some(BaselineKind::Planner) => 4_000,
        _ => 1,
    };
    let eval = eval_episodes * DECISIONS_PER_EPISODE * per_decision;
    let train = match &task.config {
        None => 0,
        Some(c) => match c.run().agent {
            LearnerKind::Dqn => c.run().steps * 25,
            // About one tenth of the DQN's cost per env step (`docs/performance.md`).
            LearnerKind::Pqn => c.run().steps * 5 / 2,
            LearnerKind::Qtable => {
                let fit = match DiscretizerKind::of(&c.learner().qtable.discretizer) {
                    DiscretizerKind::Kmeans => 5_000_000,
                    DiscretizerKind::Grid => 0,
                };
                c.run().steps * 3 / 2 + fit
            }
        },
    };
    (train + eval).max(1)
}

/// The shard (0..count) of every task, balanced by expected cost: longest tasks first, each to the
/// least loaded shard so far (ties: the lower index, and equal costs in grid order). A function of
/// the costs alone, so every process that plans the same grid computes the same split, whatever
/// has already run. The most loaded shard exceeds the least by at most one task's cost.
pub(super) fn assign_shards(costs: &[u64], count: usize) -> Vec<usize> {
    assert!(count >= 1, "at least one shard");
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(costs[i]), i));
    let mut load = vec![0u64; count];
    let mut shard = vec![0; costs.len()];
    for i in order {
        let s = (0..count)
            .min_by_key(|&s| (load[s], s))
            .expect("count >= 1");
        load[s] += costs[i];
        shard[i] = s;
    }
    shard
}

/// The indices (into `tasks`) of the tasks shard `index` of `count` owns, in grid order.
pub(super) fn shard_tasks(
    tasks: &[Task],
    eval_episodes: u64,
    index: usize,
    count: usize,
) -> Vec<usize> {
    let costs: Vec<u64> = tasks
        .iter()
        .map(|t| expected_cost(t, eval_episodes))
        .collect();
    assign_shards(&costs, count)
        .into_iter()
        .enumerate()
        .filter(|&(_, s)| s == index)
        .map(|(i, _)| i)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::presets::Preset;
    use proptest::prelude::*;

    fn spec(scenarios: &[&str], pursuers: &[usize], agents: &[&str], seeds: u64) -> CompareSpec {
        CompareSpec {
            scenarios: scenarios.iter().map(|s| s.to_string()).collect(),
            pursuers: pursuers.to_vec(),
            agents: agents
                .iter()
                .map(|a| AgentSpec::parse(a).unwrap())
                .collect(),
            seeds,
            steps: 10_000,
            jobs: 1,
            out: PathBuf::from("unused"),
            eval_episodes: 20,
            eval_seed_base: 0,
            threshold: 0.5,
            preset: Preset::Tuned,
            config: None,
            checkpoint_every: 1000,
            shard: None,
        }
    }

    /// Each shard's tasks computed on their own, as separate processes do.
    fn split(tasks: &[Task], count: usize) -> Vec<Vec<usize>> {
        (0..count)
            .map(|i| shard_tasks(tasks, 20, i, count))
            .collect()
    }

    #[test]
    fn shards_partition_every_grid() {
        let grids = [
            spec(&["slow-3"], &[], &["dqn"], 1),
            spec(&["slow-3", "fast-3"], &[], &["qtable", "dqn"], 2),
            spec(
                &["slow-3"],
                &[3, 4, 5],
                &["qtable-grid", "qtable-kmeans", "flee", "dqn"],
                3,
            ),
            spec(
                &["fast-4", "slow-4"],
                &[],
                &["random", "straight", "planner", "dqn"],
                5,
            ),
        ];
        for g in &grids {
            let tasks = plan(g).unwrap();
            for count in [1, 2, 3, 4, 5, 8, 13, tasks.len(), tasks.len() + 3] {
                let parts = split(&tasks, count);
                let mut seen = vec![0; tasks.len()];
                for part in &parts {
                    for &i in part {
                        seen[i] += 1;
                    }
                }
                assert!(seen.iter().all(|&n| n == 1), "{count} shards: {seen:?}");
                // Stable: planning the grid again gives every shard the same run folders.
                let again = plan(g).unwrap();
                for (i, part) in split(&again, count).iter().enumerate() {
                    let a: Vec<_> = part.iter().map(|&k| &again[k].dir).collect();
                    let b: Vec<_> = parts[i].iter().map(|&k| &tasks[k].dir).collect();
                    assert_eq!(a, b);
                }
                // Balanced: the loads differ by at most one task's cost, and with at least as
                // many of the costliest tasks (DQN runs, k-means fits, planner evaluations) as
                // shards, each shard gets one.
                let costs: Vec<u64> = tasks.iter().map(|t| expected_cost(t, 20)).collect();
                let load: Vec<u64> = parts
                    .iter()
                    .map(|p| p.iter().map(|&i| costs[i]).sum())
                    .collect();
                let top = *costs.iter().max().unwrap();
                let spread = load.iter().max().unwrap() - load.iter().min().unwrap();
                assert!(spread <= top, "{load:?}");
                if costs.iter().filter(|&&c| c == top).count() >= count {
                    for part in &parts {
                        assert!(part.iter().any(|&i| costs[i] == top), "{count}: {load:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_planner_costs_more_than_a_cheap_baseline_and_dqn_more_than_qtable() {
        let tasks = plan(&spec(
            &["slow-3"],
            &[],
            &["qtable", "dqn", "flee", "planner"],
            1,
        ))
        .unwrap();
        let cost =
            |agent: &str| expected_cost(tasks.iter().find(|t| t.agent == agent).unwrap(), 20);
        // Hand-computed from the figures in `expected_cost`.
        assert_eq!(cost("dqn"), 10_000 * 25 + 20 * 250);
        assert_eq!(cost("qtable-grid"), 15_000 + 20 * 250);
        assert_eq!(cost("flee"), 20 * 250);
        assert_eq!(cost("planner"), 20 * 250 * 4000);
    }

    proptest! {
        #[test]
        fn any_costs_split_into_a_balanced_partition(
            costs in proptest::collection::vec(1u64..1_000_000_000, 0..60),
            count in 1usize..12,
        ) {
            let shard = assign_shards(&costs, count);
            prop_assert_eq!(shard.len(), costs.len());
            let mut load = vec![0u64; count];
            for (i, &s) in shard.iter().enumerate() {
                prop_assert!(s < count);
                load[s] += costs[i];
            }
            prop_assert_eq!(load.iter().sum::<u64>(), costs.iter().sum::<u64>());
            // Greedy least-loaded assignment: the spread is at most one task's cost.
            let max_cost = costs.iter().copied().max().unwrap_or(0);
            let (lo, hi) = (load.iter().min().unwrap(), load.iter().max().unwrap());
            prop_assert!(hi - lo <= max_cost, "loads {:?}", load);
            // The same costs, the same split.
            prop_assert_eq!(assign_shards(&costs, count), shard);
        }
    }
}

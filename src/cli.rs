//! The command line: a thin layer of argument parsing over the library.

use crate::agent::ActMode;
use crate::calibrate;
use crate::evaders::{baseline, BASELINES};
use crate::learners::{agent_from_policy, build_learner, LearnerConfig, LearnerKind};
use crate::policy::PolicyFile;
use crate::rollout::record_episode;
use crate::scenario::{builtin_names, Scenario, DEFAULT_SCENARIO};
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

#[derive(Debug, Parser)]
#[command(
    name = "evasion",
    version,
    about = "Pursuit-evasion reinforcement learning: simulate, train, evaluate, compare"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Open the live dashboard (the default command): the Q-table learner and the DQN train side
    /// by side; or, with --policy, replay a saved policy or a baseline greedily.
    Watch(WatchArgs),
    /// Record one episode of a baseline evader as a trajectory CSV (+ FILE.meta.json).
    Rollout {
        /// Built-in scenario name or path to a .toml file.
        #[arg(long, default_value = crate::scenario::DEFAULT_SCENARIO)]
        scenario: String,
        /// Override the number of pursuers (3..=8).
        #[arg(long)]
        pursuers: Option<usize>,
        /// Evader: random, straight or flee.
        #[arg(long, default_value = "flee")]
        evader: String,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output CSV path.
        #[arg(long)]
        out: PathBuf,
    },
    /// Play every baseline evader on every shipped scenario and print capture rates.
    Calibrate {
        /// Episodes per scenario and evader.
        #[arg(long, default_value_t = 1000)]
        episodes: u64,
        /// Only these scenarios (default: all built-in).
        #[arg(long, num_args = 1..)]
        scenarios: Vec<String>,
        /// Override the number of pursuers.
        #[arg(long)]
        pursuers: Option<usize>,
    },
    /// List the built-in scenarios.
    Scenarios,
}

/// Arguments of `evasion watch` (and of `evasion` with no subcommand, which uses the defaults).
#[derive(Debug, Default, clap::Args)]
pub struct WatchArgs {
    /// Built-in scenario name or path to a .toml file [default: slow-3; a replayed policy file
    /// defaults to the scenario it was trained on].
    #[arg(long)]
    pub scenario: Option<String>,
    /// Override the number of pursuers (3..=8).
    #[arg(long)]
    pub pursuers: Option<usize>,
    /// Run seed of both learners; with --policy, the base of the held-out episode seeds.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Replay this policy file, or a baseline evader (random, straight, flee), instead of training.
    #[arg(long)]
    pub policy: Option<String>,
}

/// Loads a scenario and applies an optional pursuer-count override.
pub fn load_scenario(name: &str, pursuers: Option<usize>) -> Result<Scenario> {
    let s = Scenario::load(name)?;
    Ok(match pursuers {
        Some(n) => {
            if !(3..=8).contains(&n) {
                bail!("--pursuers must be in 3..=8, got {n}");
            }
            s.with_pursuers(n)?
        }
        None => s,
    })
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        None => watch(WatchArgs::default()),
        Some(Command::Watch(args)) => watch(args),
        Some(Command::Scenarios) => {
            for name in builtin_names() {
                let s = Scenario::load(name)?;
                println!("{name:<12} {}", s.description);
            }
            Ok(())
        }
        Some(Command::Rollout {
            scenario,
            pursuers,
            evader,
            seed,
            out,
        }) => {
            let s = load_scenario(&scenario, pursuers)?;
            let mut agent = baseline(&evader, &s).with_context(|| {
                format!(
                    "unknown evader `{evader}` (expected one of {})",
                    BASELINES.join(", ")
                )
            })?;
            let mut env = crate::sim::Env::new(&s);
            let mut rng = ChaCha8Rng::seed_from_u64(crate::seeds::agent_seed(seed));
            let summary = record_episode(
                &mut env,
                agent.as_mut(),
                seed,
                ActMode::Greedy,
                &mut rng,
                &out,
            )
            .with_context(|| format!("cannot write {}", out.display()))?;
            println!(
                "{}: {} after {:.0} s (closest approach {:.1} m); wrote {} and {}",
                s.name,
                summary.outcome.as_str(),
                summary.survival_s,
                summary.closest_m,
                out.display(),
                crate::rollout::meta_path(&out).display()
            );
            Ok(())
        }
        Some(Command::Calibrate {
            episodes,
            scenarios,
            pursuers,
        }) => {
            if episodes == 0 {
                bail!("--episodes must be >= 1");
            }
            let names: Vec<String> = if scenarios.is_empty() {
                builtin_names().into_iter().map(String::from).collect()
            } else {
                scenarios
            };
            let list = names
                .iter()
                .map(|n| load_scenario(n, pursuers))
                .collect::<Result<Vec<_>>>()?;
            let rows = calibrate::calibrate(&list, episodes, 0);
            print!("{}", calibrate::markdown(&rows));
            println!();
            for s in &list {
                if let Some(ok) = calibrate::meets_rule(&rows, &s.name) {
                    println!(
                        "{}: calibration rule {}",
                        s.name,
                        if ok { "met" } else { "NOT met" }
                    );
                }
            }
            Ok(())
        }
    }
}

/// `evasion watch`: the live training dashboard, or a replay with `--policy`.
///
/// Inputs (scenario, policy file) are checked first, so a bad one is reported as such even
/// without a terminal; the dashboard itself then refuses to start without one.
fn watch(args: WatchArgs) -> Result<()> {
    let Some(policy) = args.policy else {
        let name = args.scenario.as_deref().unwrap_or(DEFAULT_SCENARIO);
        let scenario = load_scenario(name, args.pursuers)?;
        // The Q-table on the hand-made feature grid: no fitting pass before training can start.
        let config = LearnerConfig::default().with_discretizer("grid")?;
        let learners = [LearnerKind::Qtable, LearnerKind::Dqn]
            .into_iter()
            .map(|kind| {
                let learner = build_learner(kind, &config, &scenario, args.seed)
                    .with_context(|| format!("cannot build the {} learner", kind.as_str()))?;
                Ok((kind.as_str().to_string(), learner))
            })
            .collect::<Result<Vec<_>>>()?;
        let command = format!(
            "evasion watch --scenario {name} --seed {}{}",
            args.seed,
            args.pursuers
                .map_or(String::new(), |n| format!(" --pursuers {n}"))
        );
        let options = crate::dashboard::TrainingOptions {
            scenario,
            seed: args.seed,
            save_dir: PathBuf::from("policies"),
            command,
            worker: crate::dashboard::worker::WorkerSettings::default(),
        };
        return crate::dashboard::run_training(options, learners);
    };
    if BASELINES.contains(&policy.as_str()) {
        let name = args.scenario.as_deref().unwrap_or(DEFAULT_SCENARIO);
        let scenario = load_scenario(name, args.pursuers)?;
        let agent = baseline(&policy, &scenario).expect("a listed baseline");
        return crate::dashboard::run_replay(&scenario, &policy, agent, args.seed);
    }
    let file = PolicyFile::load(Path::new(&policy)).with_context(|| {
        format!(
            "--policy is neither a policy file nor a baseline ({})",
            BASELINES.join(", ")
        )
    })?;
    let name = args.scenario.unwrap_or_else(|| file.facts.scenario.clone());
    let scenario = load_scenario(&name, args.pursuers)?;
    let agent = agent_from_policy(&file, &scenario, &policy)?;
    let label = Path::new(&policy)
        .file_name()
        .map_or(policy.clone(), |f| f.to_string_lossy().into_owned());
    crate::dashboard::run_replay(&scenario, &label, agent, args.seed)
}

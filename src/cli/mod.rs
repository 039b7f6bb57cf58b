//! The command line: it parses arguments, calls one library function per command and prints what
//! it returns. Every behaviour lives in the library, where tests (and bindings) reach it.

mod distilling;
#[cfg(feature = "plots")]
mod drawing;
mod names;
mod planning;

use crate::dashboard::WatchRequest;
use crate::experiment::calibrate;
use crate::experiment::{
    self, compare::AgentSpec, progress, run, CompareOutcome, CompareSpec, EvalSettings, RunOutcome,
    RunRequest,
};
use crate::learn::presets::{DiscretizerKind, LearnerKind, Preset};
use crate::scenario::{builtin_names, Scenario};
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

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
    /// Open the live dashboard (the default command): the Q-table, the DQN and PQN train side by
    /// side; or, with --policy, replay a saved policy or a baseline greedily.
    Watch(WatchArgs),
    /// Record one episode of an evader (a baseline or a trained policy) as a trajectory CSV (+
    /// FILE.meta.json) and/or a ROS 2 bag.
    Rollout {
        /// Built-in scenario name or path to a .toml file [default: the scenario a policy
        /// learned; slow-3 for a baseline].
        #[arg(long)]
        scenario: Option<String>,
        /// Override the number of pursuers (1..=8).
        #[arg(long)]
        pursuers: Option<usize>,
        /// The evader: a baseline (random, straight, flee, planner), a policy file, a run folder
        /// or a shipped policy by name (slow-3-dqn).
        #[arg(long, value_name = "NAME|FILE|DIR", default_value = "flee")]
        evader: String,
        /// Play a policy on a scenario other than the one it learned (refused otherwise).
        #[arg(long)]
        any_scenario: bool,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output CSV path (+ FILE.meta.json).
        #[arg(long, required_unless_present = "mcap")]
        out: Option<PathBuf>,
        /// Also (or only) write the episode as a ROS 2 bag (MCAP) that Rviz 2 and Foxglove open.
        #[arg(long, value_name = "FILE")]
        mcap: Option<PathBuf>,
    },
    /// Play one planner setting on training episodes: success and cost per decision.
    PlannerBudget(planning::PlannerBudgetArgs),
    /// Play every baseline evader on every shipped scenario and print capture rates.
    Calibrate {
        /// Episodes per scenario and evader.
        #[arg(long, default_value_t = 1000)]
        episodes: u64,
        /// Only these scenarios (default: all built-in).
        #[arg(long, num_args = 1..)]
        scenarios: Vec<String>,
        /// Only these evaders (default: all four; the planner costs seconds an episode).
        #[arg(long, num_args = 1.., value_enum)]
        evaders: Vec<crate::agents::BaselineKind>,
        /// Override the number of pursuers.
        #[arg(long)]
        pursuers: Option<usize>,
    },
    /// List the built-in scenarios.
    Scenarios,
    /// What a policy file (or shipped policy by name), checkpoint or run folder holds: learner,
    /// scenario, network, settings, provenance, recorded evaluations.
    Info {
        /// A policy file, a shipped policy's name (slow-3-dqn), a checkpoint.bin or a run folder.
        #[arg(value_name = "FILE|NAME|DIR")]
        target: String,
    },
    /// Draw one run's learning curves (validation with its 95% interval and the training
    /// episodes' rolling success) against env steps and wall time, as SVG and PNG.
    #[cfg(feature = "plots")]
    Plot {
        /// The run folder.
        #[arg(value_name = "DIR")]
        run: PathBuf,
        /// Path stem of the figures: STEM-steps.svg/.png and STEM-wall.svg/.png [default:
        /// DIR/curves].
        #[arg(long, value_name = "STEM")]
        out: Option<PathBuf>,
    },
    /// Draw an episode (rollout --out, eval --record) as SVG and PNG, and as an animated GIF.
    #[cfg(feature = "plots")]
    Draw(drawing::DrawArgs),
    /// Train one learner on one scenario from one seed, in a run folder (or continue one).
    Train(TrainArgs),
    /// Play a policy (or a baseline) greedily on held-out episodes and report its success rate.
    Eval(EvalArgs),
    /// Train and evaluate the grid scenarios x agents x seeds and write a report.
    Compare(CompareArgs),
    /// Distill the planner into the DQN's network (DAgger) and write it as a DQN policy file.
    Distill(distilling::DistillArgs),
}

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Continue the run in this folder from its last checkpoint to its --steps; with --steps,
    /// to that budget instead (a finished run is extended).
    #[arg(long, value_name = "DIR", conflicts_with_all = [
        "scenario", "agent", "discretizer", "pursuers", "seed", "preset", "config", "init", "guide",
        "out",
    ])]
    pub resume: Option<PathBuf>,
    /// Built-in scenario name or path to a .toml file.
    #[arg(long, required_unless_present = "resume")]
    pub scenario: Option<String>,
    /// The learner.
    #[arg(long, value_enum, required_unless_present = "resume")]
    pub agent: Option<LearnerKind>,
    /// The Q-table's state discretizer (default: the learner config's).
    #[arg(long, value_enum)]
    pub discretizer: Option<DiscretizerKind>,
    /// Override the number of pursuers.
    #[arg(long)]
    pub pursuers: Option<usize>,
    /// Run seed.
    #[arg(long, required_unless_present = "resume")]
    pub seed: Option<u64>,
    /// Budget in env steps; with --resume, the run's new budget (at least its old one).
    #[arg(long, required_unless_present = "resume")]
    pub steps: Option<u64>,
    /// Learner settings the config file overrides: the tuned defaults, or the paper's.
    #[arg(long, value_enum, default_value_t = Preset::Tuned)]
    pub preset: Preset,
    /// Learner settings: a TOML file with [qtable], [dqn], [pqn] and/or [selection] tables, whose keys
    /// override the preset's.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Start the network from this policy's (dqn, pqn), trained on the same game with as many
    /// or fewer pursuers: a warm start, or a curriculum step to more pursuers (docs/learners.md).
    #[arg(long, value_name = "FILE")]
    pub init: Option<PathBuf>,
    /// Hold the DQN towards this DQN policy's choices (of the same game) by a margin loss whose
    /// weight falls to 0, as the [dqn.guide] settings say (docs/learners.md).
    #[arg(long, value_name = "FILE")]
    pub guide: Option<PathBuf>,
    /// Run folder (default data/runs/<scenario>__<agent>__<seed>__<UTC time>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Env steps between checkpoints, per environment the learner steps (`envs`).
    #[arg(long, value_name = "STEPS", default_value_t = run::DEFAULT_CHECKPOINT_EVERY)]
    pub checkpoint_every: u64,
    /// Plain progress lines instead of a live bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// A policy file, a run folder (its policy.bin), a shipped policy by name (slow-3-dqn), or a
    /// baseline: random, straight, flee, planner.
    #[arg(long, value_name = "FILE|DIR|NAME|random|straight|flee|planner")]
    pub policy: String,
    /// Built-in scenario name or path to a .toml file [default: the scenario a policy learned;
    /// slow-3 for a baseline].
    #[arg(long)]
    pub scenario: Option<String>,
    /// Play a policy on a scenario other than the one it learned (refused otherwise).
    #[arg(long)]
    pub any_scenario: bool,
    /// Override the number of pursuers.
    #[arg(long)]
    pub pursuers: Option<usize>,
    /// Held-out episodes.
    #[arg(long, default_value_t = 100)]
    pub episodes: u64,
    /// Base of the held-out episode seeds.
    #[arg(long, default_value_t = 0)]
    pub seed_base: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write every episode as DIR/episode_<i>.csv (+ .meta.json); DIR must be new or empty.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Write every episode, one after another, into FILE as a ROS 2 bag (MCAP) that Rviz 2 and
    /// Foxglove open.
    #[arg(long, value_name = "FILE")]
    pub record_mcap: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Scenarios (built-in names or .toml paths).
    #[arg(long, num_args = 1.., required_unless_present_any = ["merge", "status"])]
    pub scenarios: Vec<String>,
    /// Agents: qtable, qtable-grid, qtable-kmeans, dqn, pqn (trained); random, straight, flee, planner
    /// (evaluated only).
    #[arg(long, num_args = 1.., default_values_t = ["qtable".to_string(), "dqn".to_string()])]
    pub agents: Vec<String>,
    /// Pursuer counts applied to every scenario (default: each scenario's own).
    #[arg(long, num_args = 1..)]
    pub pursuers: Vec<usize>,
    /// Training seeds per learner (seeds 0..K).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Env-step budget of every learner run.
    #[arg(long, required_unless_present_any = ["merge", "status"])]
    pub steps: Option<u64>,
    /// Worker threads, one run each at a time (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output folder (default data/runs/compare__<hash of the grid settings>/, so that the same
    /// command finds it again).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Held-out evaluation episodes per final policy.
    #[arg(long, default_value_t = 100)]
    pub eval_episodes: u64,
    /// Base of the held-out episode seeds.
    #[arg(long, default_value_t = 0)]
    pub seed_base: u64,
    /// Rolling training success rate that counts as reaching the goal.
    #[arg(long, default_value_t = 0.5)]
    pub threshold: f64,
    /// Learner settings the config file overrides: the tuned defaults, or the paper's.
    #[arg(long, value_enum, default_value_t = Preset::Tuned)]
    pub preset: Preset,
    /// Learner settings: a TOML file with [qtable], [dqn], [pqn] and/or [selection] tables, whose keys
    /// override the preset's.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Env steps between checkpoints of each run, per environment its learner steps.
    #[arg(long, value_name = "STEPS", default_value_t = run::DEFAULT_CHECKPOINT_EVERY)]
    pub checkpoint_every: u64,
    /// Plain progress lines instead of a live bar.
    #[arg(long)]
    pub quiet: bool,
    /// Train and evaluate only part I of K of the grid (0 <= I < K), into the same --out; the
    /// report waits for --merge.
    #[arg(long, value_name = "I/K", conflicts_with_all = ["merge", "status", "slurm"])]
    pub shard: Option<experiment::compare::Shard>,
    /// Write report.md, results.csv and plots/ of the grid in OUT from what its shards left.
    #[arg(long, value_name = "OUT", conflicts_with_all = ["status", "slurm", "out"])]
    pub merge: Option<PathBuf>,
    /// Per shard of the grid in OUT: runs done, started and missing, env steps, ETA.
    #[arg(long, value_name = "OUT", conflicts_with_all = ["slurm", "out"])]
    pub status: Option<PathBuf>,
    /// Write OUT/slurm/sweep.sbatch (an array of K tasks, one shard each) and merge.sbatch.
    #[arg(long, value_name = "K")]
    pub slurm: Option<usize>,
    /// With --slurm: at most P array tasks at once (default K).
    #[arg(long, value_name = "P", requires = "slurm")]
    pub array_parallelism: Option<usize>,
    /// With --slurm: the job script template ({{directives}}, {{cpus}}, {{command}}).
    #[arg(long, value_name = "FILE", requires = "slurm")]
    pub slurm_template: Option<PathBuf>,
    /// With --slurm: submit both scripts with sbatch, the merge after the array.
    #[arg(long, requires = "slurm")]
    pub submit: bool,
}

/// A library error about a setting, with the setting named as the flag that sets it
/// (`steps` -> `--steps`), so the message points at what the user typed.
fn flag_named(e: experiment::ExperimentError) -> anyhow::Error {
    match e {
        experiment::ExperimentError::Invalid { key, message } => {
            anyhow::anyhow!("--{} {message}", key.replace('_', "-"))
        }
        other => other.into(),
    }
}

/// Set by Ctrl-C, SIGTERM or SIGHUP; training loops poll it and stop at the next step with a
/// checkpoint.
static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the handler of SIGINT (Ctrl-C), SIGTERM (what a cluster sends before it kills a job)
/// and SIGHUP (a closed terminal): the first asks the runs to checkpoint and stop, a second one
/// exits at once (the last checkpoint still stands).
fn install_ctrlc() -> Result<&'static AtomicBool> {
    ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    })
    .context("cannot install the Ctrl-C / SIGTERM / SIGHUP handler")?;
    Ok(&STOP)
}

/// The command line as typed, for reports.
fn command_line() -> String {
    crate::persist::shell::shell_line(
        std::iter::once("evasion".to_string()).chain(std::env::args().skip(1)),
    )
}

fn train(args: TrainArgs) -> Result<()> {
    let dir = match &args.resume {
        Some(dir) => {
            // Refuse early, before any file is touched.
            run::RunConfig::load(dir)?;
            if let Some(steps) = args.steps {
                let extension = run::extend(dir, steps)?;
                if extension.to > extension.from {
                    eprintln!(
                        "{} {} to {} env steps",
                        if extension.was_finished {
                            "extending the finished run"
                        } else {
                            "raising the budget"
                        },
                        dir.display(),
                        extension.to
                    );
                }
                if let Some(note) = &extension.note {
                    eprintln!("note: {note}");
                }
            }
            dir.clone()
        }
        None => {
            let request = RunRequest {
                scenario: args.scenario.clone().expect("required by clap"),
                pursuers: args.pursuers,
                agent: args.agent.expect("required by clap"),
                discretizer: args.discretizer,
                preset: args.preset,
                config: args.config.clone(),
                seed: args.seed.expect("required by clap"),
                steps: args.steps.expect("required by clap"),
                init: args.init.clone(),
                guide: args.guide.clone(),
                checkpoint_every: args.checkpoint_every,
            };
            let config = request.resolve().map_err(flag_named)?;
            let dir = match &args.out {
                Some(d) => d.clone(),
                None => run::default_run_dir(Path::new("data/runs"), &config),
            };
            run::create_run(&dir, &config)?;
            dir
        }
    };
    let stop = install_ctrlc()?;
    let label = dir.file_name().map_or_else(
        || dir.display().to_string(),
        |n| n.to_string_lossy().to_string(),
    );
    let mut observer = progress::for_single_run(&label, args.quiet);
    match run::train(&dir, observer.as_mut(), stop)? {
        RunOutcome::Finished(s) if s.already_finished => {
            eprintln!(
                "{} is already finished ({} env steps, {} episodes); its policy is {}",
                dir.display(),
                s.env_steps,
                s.episodes,
                dir.join(run::POLICY_FILE).display()
            );
            Ok(())
        }
        RunOutcome::Finished(s) => {
            eprintln!(
                "finished {} env steps, {} episodes in {:.1} s; wrote {}",
                s.env_steps,
                s.episodes,
                s.wall_s,
                dir.join(run::POLICY_FILE).display()
            );
            Ok(())
        }
        RunOutcome::Interrupted { env_steps } => bail!(
            "interrupted at env step {env_steps}, checkpoint written; continue with `evasion train --resume {}`",
            dir.display()
        ),
    }
}

fn eval(args: EvalArgs) -> Result<()> {
    let (player, scenario) = experiment::player::resolve(&experiment::player::PlayRequest {
        player: args.policy.clone(),
        scenario: args.scenario.clone(),
        pursuers: args.pursuers,
        any_scenario: args.any_scenario,
    })?;
    let settings = EvalSettings {
        episodes: args.episodes,
        seed_base: args.seed_base,
        record: args.record,
        record_mcap: args.record_mcap,
        progress: true,
    };
    let summary =
        experiment::eval::evaluate_player(&player, &scenario, &settings).map_err(flag_named)?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{}", summary.text());
    }
    Ok(())
}

fn compare(args: CompareArgs) -> Result<()> {
    if let Some(out) = &args.merge {
        return compare_finished(experiment::compare::merge(out).map_err(flag_named)?, out);
    }
    if let Some(out) = &args.status {
        print!(
            "{}",
            status_table(&experiment::compare::status(out).map_err(flag_named)?)
        );
        return Ok(());
    }
    let agents = args
        .agents
        .iter()
        .map(|a| AgentSpec::parse(a))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let Some(steps) = args.steps else {
        bail!("--steps is required");
    };
    let jobs = match (args.jobs, args.slurm) {
        (Some(j), _) => j,
        // A cluster task asks for what it uses; the login node's cores say nothing about it.
        (None, Some(_)) => 1,
        (None, None) => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let mut spec = CompareSpec {
        scenarios: args.scenarios,
        pursuers: args.pursuers,
        agents,
        seeds: args.seeds,
        steps,
        jobs,
        out: PathBuf::new(),
        eval_episodes: args.eval_episodes,
        eval_seed_base: args.seed_base,
        threshold: args.threshold,
        preset: args.preset,
        config: args.config,
        checkpoint_every: args.checkpoint_every,
        shard: args.shard,
    };
    spec.out = args
        .out
        .unwrap_or_else(|| experiment::compare::default_out(Path::new("data/runs"), &spec));
    if let Some(shards) = args.slurm {
        return slurm(
            &spec,
            shards,
            args.array_parallelism,
            args.slurm_template,
            args.submit,
        );
    }
    let stop = install_ctrlc()?;
    match experiment::compare(&spec, progress::use_bar(args.quiet), stop).map_err(flag_named)? {
        CompareOutcome::Interrupted => bail!(
            "interrupted; unfinished runs in {} hold checkpoints; rerun the same command to continue",
            spec.out.display()
        ),
        done => compare_finished(done, &spec.out),
    }
}

fn compare_finished(outcome: CompareOutcome, out: &Path) -> Result<()> {
    match outcome {
        CompareOutcome::Finished {
            report,
            cells,
            wall_s,
        } => {
            let threshold = cells_threshold(out);
            print!("{}", experiment::compare::cells_table(&cells, threshold));
            eprintln!(
                "compare finished in {wall_s:.1} s; wrote {}",
                report.display()
            );
        }
        CompareOutcome::ShardDone {
            shard,
            runs,
            wall_s,
        } => eprintln!(
            "shard {shard}: {runs} run(s) trained and evaluated in {wall_s:.1} s; once every \
             shard is done: evasion compare --merge {}",
            out.display()
        ),
        CompareOutcome::Interrupted => bail!("interrupted"),
    }
    Ok(())
}

/// The threshold of the grid in `out`, for the table's header.
fn cells_threshold(out: &Path) -> f64 {
    std::fs::read_to_string(out.join("compare.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("threshold").and_then(|x| x.as_f64()))
        .unwrap_or(0.5)
}

fn status_table(rows: &[experiment::compare::ShardStatus]) -> String {
    let mut t = format!(
        "{:<8} {:>5} {:>8} {:>8} {:>25} {:>10}\n",
        "shard", "done", "started", "missing", "env steps", "ETA"
    );
    for r in rows {
        let eta = match r.eta_s {
            _ if r.started == 0 && r.missing == 0 => "done".to_string(),
            Some(s) => format!("{:.0} s", s),
            None => "-".to_string(),
        };
        t += &format!(
            "{:<8} {:>5} {:>8} {:>8} {:>25} {:>10}\n",
            r.shard.map_or_else(|| "all".to_string(), |s| s.to_string()),
            r.done,
            r.started,
            r.missing,
            format!("{}/{}", r.env_steps, r.total_steps),
            eta
        );
    }
    t
}

/// `compare --slurm K`: writes the job scripts and, with `--submit`, submits them.
fn slurm(
    spec: &CompareSpec,
    shards: usize,
    parallelism: Option<usize>,
    template: Option<PathBuf>,
    submit: bool,
) -> Result<()> {
    let request = experiment::compare::SlurmRequest {
        shards,
        parallelism,
        template,
        exe: std::env::current_exe().context("cannot find this program's path")?,
        workdir: std::env::current_dir().context("cannot read the current folder")?,
    };
    let files = experiment::compare::write_slurm(spec, &request).map_err(flag_named)?;
    println!(
        "wrote {} and {}",
        files.sweep.display(),
        files.merge.display()
    );
    if !submit {
        println!(
            "submit: jobid=$(sbatch --parsable {}) && sbatch --dependency=afterok:$jobid {}",
            files.sweep.display(),
            files.merge.display()
        );
        return Ok(());
    }
    let ids = experiment::compare::submit(&files).map_err(flag_named)?;
    println!(
        "submitted sweep array job {} ({shards} tasks) and merge job {} (after every task succeeds)",
        ids.array, ids.merge
    );
    println!("watch:  squeue -j {},{}", ids.array, ids.merge);
    println!("status: evasion compare --status {}", files.out.display());
    println!("report: {}", files.out.join("report.md").display());
    Ok(())
}

/// Arguments of `evasion watch` (and of `evasion` with no subcommand, which uses the defaults).
#[derive(Debug, Default, clap::Args)]
pub struct WatchArgs {
    /// Built-in scenario name or path to a .toml file [default: slow-3; a replayed policy file
    /// defaults to the scenario it was trained on].
    #[arg(long)]
    pub scenario: Option<String>,
    /// Override the number of pursuers (1..=8).
    #[arg(long)]
    pub pursuers: Option<usize>,
    /// Run seed of both learners; with --policy, the base of the held-out episode seeds.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Replay this policy file, run folder, shipped policy (slow-3-dqn), or a baseline evader
    /// (random, straight, flee, planner), instead of training.
    #[arg(long)]
    pub policy: Option<String>,
    /// Replay a policy on a scenario other than the one it learned (refused otherwise).
    #[arg(long, requires = "policy")]
    pub any_scenario: bool,
    /// Where `s` (policies) and `m` (the episode on screen) save [default: data/runs/dashboard].
    #[arg(long, value_name = "DIR")]
    pub save_dir: Option<PathBuf>,
    /// Draw at wall-clock speed, one simulated second per second (`+`/`-` leave it).
    #[arg(long)]
    pub realtime: bool,
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        None => watch(WatchArgs::default()),
        Some(Command::Watch(args)) => watch(args),
        Some(Command::Train(args)) => train(args),
        Some(Command::Eval(args)) => eval(args),
        Some(Command::Compare(args)) => compare(args),
        Some(Command::PlannerBudget(args)) => planning::planner_budget(args),
        #[cfg(feature = "plots")]
        Some(Command::Plot { run, out }) => {
            let stem = out.unwrap_or_else(|| run.join("curves"));
            for path in experiment::run::plot::plot_run(&run, &stem)? {
                println!("wrote {}", path.display());
            }
            Ok(())
        }
        #[cfg(feature = "plots")]
        Some(Command::Draw(args)) => drawing::run(args),
        Some(Command::Info { target }) => {
            print!("{}", experiment::info::describe(&target)?);
            Ok(())
        }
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
            any_scenario,
            seed,
            out,
            mcap,
        }) => {
            let (player, s) = experiment::player::resolve(&experiment::player::PlayRequest {
                player: evader,
                scenario,
                pursuers,
                any_scenario,
            })?;
            let line = crate::experiment::rollout::rollout(
                &s,
                &player,
                seed,
                out.as_deref(),
                mcap.as_deref(),
            )?;
            println!("{line}");
            Ok(())
        }
        Some(Command::Distill(args)) => distilling::run(args, &command_line()),
        Some(Command::Calibrate {
            episodes,
            scenarios,
            evaders,
            pursuers,
        }) => {
            print!(
                "{}",
                calibrate::report(&scenarios, &evaders, pursuers, episodes, true)
                    .map_err(flag_named)?
            );
            Ok(())
        }
    }
}

/// `evasion watch`, and `evasion` alone with the defaults.
fn watch(args: WatchArgs) -> Result<()> {
    crate::dashboard::watch(&WatchRequest {
        scenario: args.scenario,
        pursuers: args.pursuers,
        seed: args.seed,
        policy: args.policy,
        any_scenario: args.any_scenario,
        save_dir: args.save_dir,
        realtime: args.realtime,
    })
}

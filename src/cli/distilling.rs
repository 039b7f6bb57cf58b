//! `evasion distill`: the planner distilled into the DQN's network.

use super::planning::planner_config;
use crate::agents::planner::{ActionSet, TeacherConfig};
use crate::learn::distill::{distill, Agreement, DistillConfig, Expert, Loss};
use crate::scenario::Scenario;
use anyhow::Result;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct DistillArgs {
    /// Built-in scenario name or path to a .toml file.
    #[arg(long)]
    pub scenario: String,
    /// Override the number of pursuers.
    #[arg(long)]
    pub pursuers: Option<usize>,
    /// Seed of the network's initialisation and of the training episodes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// DAgger iterations (the first plays the planner).
    #[arg(long, default_value_t = DistillConfig::default().iterations)]
    pub iterations: usize,
    /// Episodes per iteration.
    #[arg(long, default_value_t = DistillConfig::default().episodes)]
    pub episodes: u64,
    /// Passes over the data after each iteration.
    #[arg(long, default_value_t = DistillConfig::default().epochs)]
    pub epochs: usize,
    /// Hidden widths of the network, comma-separated (default: the DQN's, 64,64).
    #[arg(long, value_delimiter = ',')]
    pub hidden: Option<Vec<usize>>,
    /// Label each state with the planner's decision made afresh from that state alone.
    #[arg(long)]
    pub stateless: bool,
    /// Label each state with the planner as a teacher: every drive's value from the state alone,
    /// searched with this many simulated steps per drive, no early stop (docs/study.md).
    #[arg(long, value_name = "BUDGET", conflicts_with = "stateless")]
    pub teacher: Option<u32>,
    /// Soft targets at this temperature (needs --stateless, in m, or --teacher, in value units
    /// from 0 to 2); 0: the chosen action alone.
    #[arg(long, default_value_t = 0.0)]
    pub soft_temperature: f64,
    /// The network chooses among `flee` and N world headings, each held by the planner's
    /// tracker, instead of eq. 20's five drives (needs --teacher; N divides the planner's 32
    /// candidate headings).
    #[arg(long, value_name = "N", requires = "teacher")]
    pub headings: Option<u32>,
    /// Env steps each of the network's decisions holds (a learner's `decision_interval`); the
    /// teacher values each drive held as long and labels only the decision steps (needs
    /// --teacher; the policy file plays its decisions held).
    #[arg(long, value_name = "K", requires = "teacher", default_value_t = 1)]
    pub decision_interval: u32,
    /// The teacher's budget per drive in the episode's opening steps (needs --teacher): the
    /// default planner searches its first 40 steps with ten times its budget, which is where a
    /// fast escape is settled.
    #[arg(long, value_name = "BUDGET", requires = "teacher")]
    pub teacher_heavy_budget: Option<u32>,
    /// Steps from the episode's start that --teacher-heavy-budget covers.
    #[arg(
        long,
        value_name = "STEPS",
        requires = "teacher_heavy_budget",
        default_value_t = 40
    )]
    pub teacher_heavy_until: u32,
    /// Regress the network's outputs on the teacher's per-choice values (needs --teacher)
    /// instead of the cross-entropy towards its choice.
    #[arg(long, requires = "teacher")]
    pub value_regression: bool,
    /// DAgger's mixing: iteration i plays the expert's action with probability DECAY^i in each
    /// state, the network's otherwise (0: every round after the first is the network's play).
    #[arg(long, value_name = "DECAY", default_value_t = DistillConfig::default().beta_decay)]
    pub beta_decay: f64,
    /// Agreement within epsilon: the network's action counts as the teacher's where its value is
    /// at most this far below the best (the teacher's scale, 0 to 2).
    #[arg(long, default_value_t = DistillConfig::default().agreement_epsilon)]
    pub epsilon: f64,
    /// The expert's settings: a TOML file of planner keys (default: the shipped planner).
    #[arg(long, value_name = "FILE")]
    pub planner_config: Option<PathBuf>,
    /// Override the expert's search budget (simulated steps per search).
    #[arg(long)]
    pub budget: Option<u32>,
    /// Override the expert's budget of the heavy searches early in the episode.
    #[arg(long)]
    pub heavy_budget: Option<u32>,
    /// Keep the labelled states in FILE, written after each iteration: the iterations it holds
    /// are read instead of labelled again (a stopped run continues; another --hidden learns from
    /// the same states).
    #[arg(long, value_name = "FILE")]
    pub labels: Option<PathBuf>,
    /// Episodes the expert plays after training, to measure the network's agreement with it on
    /// states it did not learn from (0: none).
    #[arg(long, default_value_t = 0)]
    pub test_episodes: u64,
    /// Seed base of the test episodes in the held-out stream (default: the validation stream of
    /// the training half, after the validation episodes).
    #[arg(long)]
    pub test_seed_base: Option<u64>,
    /// Validation episodes (training half) the network plays after training, its success
    /// reported: where a choice between distilled networks may be made (0: none).
    #[arg(long, default_value_t = 0)]
    pub validation_episodes: u64,
    /// Passes over all the data after the last iteration, the step size falling linearly from
    /// the learning rate towards 0 over them (no labelled state depends on it)
    #[arg(long, default_value_t = 0)]
    pub final_epochs: usize,
    /// Print the result as one JSON object (labelled states, test and validation reports).
    #[arg(long)]
    pub json: bool,
    /// Threads that play and label the episodes (default: all cores); the result does not
    /// depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// The policy file to write.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: DistillArgs, command: &str) -> Result<()> {
    let s = Scenario::load_with_pursuers(&args.scenario, args.pursuers)?;
    let config = DistillConfig {
        hidden: args
            .hidden
            .unwrap_or_else(|| DistillConfig::default().hidden),
        iterations: args.iterations,
        episodes: args.episodes,
        epochs: args.epochs,
        final_epochs: args.final_epochs,
        expert: match (args.teacher, args.stateless) {
            (Some(budget), _) => Expert::Teacher(TeacherConfig {
                budget,
                hold: args.decision_interval,
                heavy_budget: args.teacher_heavy_budget.unwrap_or(0),
                heavy_until: args
                    .teacher_heavy_budget
                    .map_or(0, |_| args.teacher_heavy_until),
                ..TeacherConfig::default()
            }),
            (None, true) => Expert::Stateless,
            (None, false) => Expert::Stateful,
        },
        actions: args.headings.map_or(ActionSet::Drives, ActionSet::Headings),
        soft_temperature: args.soft_temperature,
        loss: if args.value_regression {
            Loss::ValueRegression
        } else {
            Loss::CrossEntropy
        },
        beta_decay: args.beta_decay,
        agreement_epsilon: args.epsilon,
        planner: planner_config(
            args.planner_config.as_deref(),
            args.budget,
            args.heavy_budget,
        )?,
        threads: args
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        test_episodes: args.test_episodes,
        test_seed_base: args.test_seed_base,
        validation_episodes: args.validation_episodes,
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let bar = crate::experiment::progress::rounds_bar(
        &format!("distill {}", s.name),
        config.iterations as u64,
    );
    let result = distill(&s, &config, args.seed, command, args.labels.as_deref(), |r| {
        bar.inc(1);
        crate::experiment::progress::round_line(&bar, &format!(
            "iteration {}: {} labelled states{}, episodes played {:.3} success, agreement {}, loss {:.4}{} ({:.0} s)",
            r.iteration,
            r.samples,
            if r.labelled_now { "" } else { " (read from the labels file)" },
            r.play_success,
            agreement_text(&r.agreement),
            r.loss,
            floor_text(r.target_entropy),
            start.elapsed().as_secs_f64()
        ))
    })
    .map_err(anyhow::Error::msg)?;
    bar.finish_and_clear();
    result.policy.save(&args.out)?;
    if args.json {
        let report = serde_json::json!({
            "policy": args.out,
            "samples": result.samples,
            "test": result.test,
            "validation_success": result.validation_success,
            "labelling": result.labelling,
            "final_fit": result.final_fit,
        });
        println!("{report}");
        return Ok(());
    }
    if let Some(f) = result.final_fit {
        println!(
            "final fit: {} epochs, step size falling to 0, agreement {}, loss {:.4}{}",
            f.epochs,
            agreement_text(&f.agreement),
            f.loss,
            floor_text(f.target_entropy)
        );
    }
    if let Some(t) = result.test {
        println!(
            "test: {} episodes ({}), {} expert states: agreement {} (epsilon {}), expert success {:.3}",
            t.episodes,
            match t.seed_base {
                Some(base) => format!("held-out, seed base {base}"),
                None => "validation stream".into(),
            },
            t.states,
            agreement_text(&t.agreement),
            t.epsilon,
            t.expert_success
        );
    }
    if let Some(v) = result.validation_success {
        println!(
            "validation: success {v:.3} on {} episodes",
            args.validation_episodes
        );
    }
    let c = result.labelling;
    if c.labels > 0 {
        println!(
            "labelling: {} states in {:.0} s on {} threads ({:.2} thread-ms per label, {:.0} simulated steps per label)",
            c.labels,
            c.seconds,
            c.threads,
            c.seconds * 1e3 * c.threads as f64 / c.labels as f64,
            c.sim_steps as f64 / c.labels as f64
        );
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

/// "0.712", or with the teacher's values "0.712 (0.850 within epsilon, 0.610 by chance)".
fn agreement_text(a: &Agreement) -> String {
    match (a.within_epsilon, a.chance_within_epsilon) {
        (Some(w), Some(c)) => format!("{:.3} ({w:.3} within epsilon, {c:.3} by chance)", a.argmax),
        _ => format!("{:.3}", a.argmax),
    }
}

/// The loss's floor beside it: the targets' mean entropy, what a network that matched them
/// would reach.
fn floor_text(entropy: Option<f64>) -> String {
    entropy.map_or_else(String::new, |h| format!(" (targets' entropy {h:.4})"))
}

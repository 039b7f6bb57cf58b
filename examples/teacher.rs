//! The teacher beside the planner it comes from, on the same episodes: success, and the cost of
//! a label (simulated steps and thread-milliseconds per decision).
//!
//! `cargo run --release --example teacher -- SCENARIO EPISODES AGENT... [--train SEED | --seed-base N]`
//!
//! AGENT is `planner` (the default planner), `N` (the teacher searching N simulated steps per
//! drive, five searches per decision, segments aligned), `N-unaligned`, or `N-hK` (the teacher
//! choosing among flee and K headings held by the planner's tracker, N per choice: the target of
//! `evasion distill --headings K`). Episodes come from the
//! training stream of run seed SEED (`--train`, where settings may be chosen) or the held-out
//! stream of `--seed-base` (default 0, what `evasion eval` plays). One line per agent as it
//! finishes; docs/study.md "The planner as a teacher" quotes these lines.

use evasion::agents::episode::play_episode;
use evasion::agents::planner::{ActionSet, Planner, PlannerConfig, Teacher, TeacherConfig};
use evasion::agents::{ActMode, Agent};
use evasion::analysis::stats::{wilson_interval, Z_95};
use evasion::sim::seeds::{eval_episode_seed, train_episode_seed};
use evasion::sim::{Env, Outcome};
use evasion::Scenario;
use rand::SeedableRng;
use rayon::prelude::*;
use std::time::Instant;

enum Who {
    Planner,
    Teacher {
        budget: u32,
        aligned: bool,
        actions: ActionSet,
    },
}

impl Who {
    fn parse(s: &str) -> Result<Who, String> {
        if s == "planner" {
            return Ok(Who::Planner);
        }
        let bad =
            || format!("agent `{s}`: `planner`, a budget per drive, BUDGET-unaligned or BUDGET-hK");
        let (n, aligned, actions) = match (s.strip_suffix("-unaligned"), s.split_once("-h")) {
            (Some(n), _) => (n, false, ActionSet::Drives),
            (None, Some((n, k))) => (n, true, ActionSet::Headings(k.parse().map_err(|_| bad())?)),
            (None, None) => (s, true, ActionSet::Drives),
        };
        let budget = n.parse().map_err(|_| bad())?;
        actions
            .check(&PlannerConfig::default())
            .map_err(|e| format!("agent `{s}`: {e}"))?;
        Ok(Who::Teacher {
            budget,
            aligned,
            actions,
        })
    }

    fn label(&self) -> String {
        match self {
            Who::Planner => "planner (default)".into(),
            Who::Teacher {
                budget,
                aligned,
                actions: ActionSet::Drives,
            } => format!(
                "teacher, {budget} per drive{}",
                if *aligned { "" } else { ", unaligned" }
            ),
            Who::Teacher {
                budget, actions, ..
            } => format!("teacher, {budget} per choice, {actions}"),
        }
    }
}

/// Plays one episode and returns (escaped, decisions, simulated steps).
fn episode(who: &Who, scenario: &Scenario, seed: u64) -> (bool, u64, u64) {
    let mut env = Env::new(scenario);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut steps = 0u64;
    let mut agent: Box<dyn Agent + '_> = match who {
        Who::Planner => Box::new(Counting {
            agent: Planner::with_defaults(scenario),
            steps: &mut steps,
            cost: Planner::last_cost,
        }),
        Who::Teacher {
            budget,
            aligned,
            actions,
        } => {
            let config = TeacherConfig {
                budget: *budget,
                aligned: *aligned,
                ..TeacherConfig::default()
            };
            Box::new(Counting {
                agent: Teacher::new(scenario, PlannerConfig::default(), config, *actions)
                    .expect("a budget >= 1 and headings dividing the planner's"),
                steps: &mut steps,
                cost: Teacher::last_cost,
            })
        }
    };
    let summary = play_episode(
        &mut env,
        agent.as_mut(),
        seed,
        ActMode::Greedy,
        &mut rng,
        |_, _| {},
    );
    drop(agent);
    (
        summary.outcome == Outcome::Escaped,
        u64::from(summary.steps),
        steps,
    )
}

/// An agent whose decisions' simulated steps are added up.
struct Counting<'a, A> {
    agent: A,
    steps: &'a mut u64,
    cost: fn(&A) -> u32,
}

impl<A: Agent> Agent for Counting<'_, A> {
    fn name(&self) -> &str {
        self.agent.name()
    }

    fn act(
        &mut self,
        percept: &evasion::agents::Percept<'_>,
        mode: ActMode,
        rng: &mut dyn rand::RngCore,
    ) -> evasion::Action {
        let a = self.agent.act(percept, mode, rng);
        *self.steps += u64::from((self.cost)(&self.agent));
        a
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut seeds: Box<dyn Fn(u64) -> u64 + Sync> = Box::new(|i| eval_episode_seed(0, i));
    let mut stream = "held-out, seed base 0".to_string();
    for flag in ["--train", "--seed-base"] {
        if let Some(i) = args.iter().position(|a| a == flag) {
            let v: u64 = args
                .get(i + 1)
                .ok_or(format!("{flag} needs a value"))?
                .parse()?;
            args.drain(i..i + 2);
            if flag == "--train" {
                seeds = Box::new(move |e| train_episode_seed(v, e));
                stream = format!("training stream of seed {v}");
            } else {
                seeds = Box::new(move |e| eval_episode_seed(v, e));
                stream = format!("held-out, seed base {v}");
            }
        }
    }
    let usage = "usage: teacher SCENARIO EPISODES AGENT... [--train SEED | --seed-base N]";
    let [scenario, episodes, agents @ ..] = args.as_slice() else {
        return Err(usage.into());
    };
    let agents: Vec<Who> = agents
        .iter()
        .map(|a| Who::parse(a))
        .collect::<Result<_, _>>()?;
    if agents.is_empty() {
        return Err(usage.into());
    }
    let scenario = Scenario::load(scenario)?;
    let episodes: u64 = episodes.parse()?;
    println!("{} episodes of {} ({stream})", episodes, scenario.name);
    println!("| agent | success | 95% interval | sim. steps / decision | thread-ms / decision |");
    println!("|---|---|---|---|---|");
    for who in &agents {
        let t = Instant::now();
        let results: Vec<(bool, u64, u64)> = (0..episodes)
            .into_par_iter()
            .map(|i| episode(who, &scenario, seeds(i)))
            .collect();
        let wall = t.elapsed().as_secs_f64();
        let escaped = results.iter().filter(|r| r.0).count() as u64;
        let decisions: u64 = results.iter().map(|r| r.1).sum();
        let steps: u64 = results.iter().map(|r| r.2).sum();
        let (low, high) = wilson_interval(escaped, episodes, Z_95);
        println!(
            "| {} | {:.3} | {low:.3}-{high:.3} | {:.0} | {:.2} |",
            who.label(),
            escaped as f64 / episodes as f64,
            steps as f64 / decisions.max(1) as f64,
            wall * 1e3 * rayon::current_num_threads() as f64 / decisions.max(1) as f64,
        );
    }
    Ok(())
}

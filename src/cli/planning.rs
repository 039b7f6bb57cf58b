//! `evasion planner-budget`: one planner setting on training-stream episodes.

use crate::agents::planner::PlannerConfig;
use crate::experiment::planner_budget::measure;
use crate::scenario::Scenario;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct PlannerBudgetArgs {
    /// Built-in scenario name or path to a .toml file.
    #[arg(long)]
    pub scenario: String,
    /// Planner settings: a TOML file of `PlannerConfig` keys (default: the shipped planner).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override the search budget (simulated steps per search).
    #[arg(long)]
    pub budget: Option<u32>,
    /// Override the budget of the heavy searches early in the episode.
    #[arg(long)]
    pub heavy_budget: Option<u32>,
    /// Training episodes to play (training stream of --seed; never held-out ones).
    #[arg(long, default_value_t = 200)]
    pub episodes: u64,
    /// Run seed of the training episode stream.
    #[arg(long, default_value_t = 99)]
    pub seed: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The planner settings of a `--config FILE` (the shipped planner without one), with the budget
/// flags over them.
pub fn planner_config(
    file: Option<&Path>,
    budget: Option<u32>,
    heavy_budget: Option<u32>,
) -> Result<PlannerConfig> {
    let mut config = match file {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            toml::from_str::<PlannerConfig>(&text)
                .map_err(|e| anyhow::anyhow!("config {}: {}", path.display(), e.message()))?
        }
        None => PlannerConfig::default(),
    };
    if let Some(b) = budget {
        config.budget = b;
    }
    if let Some(b) = heavy_budget {
        config.heavy_budget = b;
    }
    Ok(config)
}

pub fn planner_budget(args: PlannerBudgetArgs) -> Result<()> {
    let scenario = Scenario::load(&args.scenario)?;
    let config = planner_config(args.config.as_deref(), args.budget, args.heavy_budget)?;
    let p = measure(&scenario, &config, args.seed, args.episodes)?;
    if args.json {
        println!("{}", serde_json::to_string(&p)?);
    } else {
        println!(
            "{} planner on {}, budget {} (heavy {}): {} training episodes (seed {})",
            p.family, p.scenario, p.budget, p.heavy_budget, p.episodes, args.seed
        );
        println!(
            "success {:.3}: {} escaped, {} captured; {:.0} simulated steps and {:.2} ms per decision, {:.2} s per episode",
            p.success, p.escaped, p.captured, p.steps_per_decision, p.ms_per_decision, p.s_per_episode
        );
    }
    Ok(())
}

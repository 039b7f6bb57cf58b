//! `evasion planner-budget`: one planner setting played on training-stream episodes, with its
//! success and what its decisions cost, the unit of the planner's budget curves
//! (`data/study/planner-budget.sh`). Training episodes only: the settings are chosen on these, and
//! held-out episodes stay for `evasion eval`.

use crate::agents::planner::{Planner, PlannerConfig, PlannerConfigError};
use crate::agents::{ActMode, Agent, Percept};
use crate::scenario::Scenario;
use crate::sim::seeds::train_episode_seed;
use crate::sim::{Env, Outcome};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::Instant;

/// What one setting did over the episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BudgetPoint {
    pub scenario: String,
    pub family: String,
    pub budget: u32,
    pub heavy_budget: u32,
    pub episodes: u64,
    pub escaped: u64,
    pub captured: u64,
    pub success: f64,
    /// Evader decisions played.
    pub decisions: u64,
    /// Simulated steps the searches spent, per decision.
    pub steps_per_decision: f64,
    /// Wall time per decision, milliseconds (one thread).
    pub ms_per_decision: f64,
    /// Wall time per episode, seconds.
    pub s_per_episode: f64,
}

/// Plays training episodes `0..episodes` of the run seeded `seed` with one planner (episodes in
/// order, one thread, so the wall time is the planner's).
pub fn measure(
    scenario: &Scenario,
    config: &PlannerConfig,
    seed: u64,
    episodes: u64,
) -> Result<BudgetPoint, PlannerConfigError> {
    let settings = config.check()?;
    let heavy_budget = settings.budget_at(0);
    let mut planner = Planner::with_settings(scenario, settings);
    let mut env = Env::new(scenario);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut escaped, mut captured, mut decisions, mut steps) = (0u64, 0u64, 0u64, 0u64);
    let clock = Instant::now();
    let mut obs = vec![0.0f32; env.observation_size()];
    for i in 0..episodes {
        env.reset(train_episode_seed(seed, i));
        let outcome = loop {
            env.observe(&mut obs);
            let percept = Percept {
                observation: &obs,
                world: env.world(),
            };
            let action = planner.act(&percept, ActMode::Greedy, &mut rng);
            decisions += 1;
            steps += u64::from(planner.last_cost());
            if let Some(outcome) = env.step(action).outcome {
                break outcome;
            }
        };
        escaped += u64::from(outcome == Outcome::Escaped);
        captured += u64::from(outcome == Outcome::Captured);
    }
    let seconds = clock.elapsed().as_secs_f64();
    let per_decision = |x: f64| x / decisions.max(1) as f64;
    Ok(BudgetPoint {
        scenario: scenario.name.clone(),
        family: format!("{:?}", config.family).to_lowercase(),
        budget: config.budget,
        heavy_budget,
        episodes,
        escaped,
        captured,
        success: escaped as f64 / episodes.max(1) as f64,
        decisions,
        steps_per_decision: per_decision(steps as f64),
        ms_per_decision: per_decision(seconds * 1e3),
        s_per_episode: seconds / episodes.max(1) as f64,
    })
}

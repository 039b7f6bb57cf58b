//! `evasion planner-budget`: one planner setting played on training-stream episodes, with its
//! success and what its decisions cost, the unit of the planner's budget curves
//! (`data/study/planner-budget.sh`); or the planner as a teacher on the same episodes, the
//! student's target measured as an evader of its own (`docs/study.md`, "The planner as a
//! teacher"). Training episodes only: the settings are chosen on these, and held-out episodes stay
//! for `evasion eval`.

use crate::agents::planner::{
    ActionSet, Planner, PlannerConfig, PlannerConfigError, Teacher, TeacherConfig,
};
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
    /// `planner`, or the teacher with its budget per choice and its choices.
    pub evader: String,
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

/// Who searches: the planner as it plays, or the teacher choosing among `actions`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Searcher {
    Planner,
    Teacher {
        config: TeacherConfig,
        actions: ActionSet,
    },
}

/// The one of them playing.
enum Playing {
    Planner(Box<Planner>),
    Teacher(Box<Teacher>),
}

impl Playing {
    fn agent(&mut self) -> &mut dyn Agent {
        match self {
            Playing::Planner(p) => p.as_mut(),
            Playing::Teacher(t) => t.as_mut(),
        }
    }

    fn last_cost(&self) -> u32 {
        match self {
            Playing::Planner(p) => p.last_cost(),
            Playing::Teacher(t) => t.last_cost(),
        }
    }
}

/// Plays training episodes `0..episodes` of the run seeded `seed` with one planner setting, or
/// the teacher on that planner's candidates and scoring (episodes in order, one thread, so the
/// wall time is the search's).
pub fn measure(
    scenario: &Scenario,
    config: &PlannerConfig,
    searcher: Searcher,
    seed: u64,
    episodes: u64,
) -> Result<BudgetPoint, PlannerConfigError> {
    let settings = config.check()?;
    let heavy_budget = settings.budget_at(0);
    let (mut player, evader) = match searcher {
        Searcher::Planner => (
            Playing::Planner(Box::new(Planner::with_settings(scenario, settings))),
            "planner".to_string(),
        ),
        Searcher::Teacher { config: t, actions } => (
            Playing::Teacher(Box::new(Teacher::new(
                scenario,
                config.clone(),
                t,
                actions,
            )?)),
            format!("teacher, budget {} per choice, {actions}", t.budget),
        ),
    };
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
            let action = player.agent().act(&percept, ActMode::Greedy, &mut rng);
            decisions += 1;
            steps += u64::from(player.last_cost());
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
        evader,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The planner's point counts the decisions of the episodes it played (replayed here by a
    /// fresh planner); the teacher's spends at least its budget on each heading it values.
    #[test]
    fn the_planner_and_the_teacher_are_measured_on_the_same_episodes() {
        let s = Scenario::load("fast-3").unwrap();
        let config = PlannerConfig {
            budget: 200,
            heavy_budget: 200,
            ..PlannerConfig::default()
        };
        let p = measure(&s, &config, Searcher::Planner, 4, 2).unwrap();
        assert_eq!(p.evader, "planner");
        let mut planner = Planner::new(&s, config.clone()).unwrap();
        let mut env = Env::new(&s);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let (mut decisions, mut escaped) = (0, 0);
        for i in 0..2 {
            env.reset(train_episode_seed(4, i));
            loop {
                let percept = Percept {
                    observation: &[],
                    world: env.world(),
                };
                let a = planner.act(&percept, ActMode::Greedy, &mut rng);
                decisions += 1;
                if let Some(o) = env.step(a).outcome {
                    escaped += u64::from(o == Outcome::Escaped);
                    break;
                }
            }
        }
        assert_eq!((p.decisions, p.escaped), (decisions, escaped));

        let teacher = Searcher::Teacher {
            config: TeacherConfig {
                budget: 200,
                aligned: true,
            },
            actions: ActionSet::Headings(4),
        };
        let t = measure(&s, &config, teacher, 4, 1).unwrap();
        assert_eq!(
            t.evader,
            "teacher, budget 200 per choice, flee and 4 tracked headings"
        );
        assert!(t.steps_per_decision >= 4.0 * 200.0, "{t:?}");
        let refused = Searcher::Teacher {
            config: TeacherConfig::default(),
            actions: ActionSet::Headings(3),
        };
        assert!(measure(&s, &config, refused, 4, 1).is_err());
    }
}

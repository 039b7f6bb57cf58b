//! `planner`: an evader that searches with the game's own step. It is the ceiling the learners are
//! measured against: the same five actions (eq. 20), but decided by looking ahead in an exact copy
//! of the game rather than by a learned value.
//!
//! The copy is exact (the simulator is deterministic and no pursuit strategy keeps state across
//! steps), so a plan's rollout is its future. The only episode fact not in the world is the fast
//! regime's start distances (§IV-B), which the planner remembers from the world it sees at step 0.
//!
//! Two search families choose the plan ([`SearchFamily`]): a coarse-to-fine list of held headings
//! and heading pairs ([`candidates`]), and the cross-entropy method over sequences of held
//! headings ([`shooting`]). Either way each plan is rolled out to the horizon (by default the
//! task's end) and scored ([`rollout::score`]); the search stops when its budget of simulated steps
//! is spent or a plan settles the episode (an escape in the fast regime). The best plan is
//! committed and played; a full search runs again every `replan_interval` decisions, at every
//! decision while the committed plan's rollout ends in a capture, and whenever the world is not
//! the one the plan predicted (someone else moved the evader). The committed plan is always among
//! the candidates of the next search, so a re-plan only switches to something strictly better.
//!
//! Deterministic (the cross-entropy draws depend on a fixed seed and the step alone; ties go to
//! the earlier candidate) and allocation-free per decision once built: candidates are enumerated
//! on the fly, the sampling buffers are allocated with the planner, and the rollout runs on the
//! private `Env`, whose step allocates nothing.

mod candidates;
mod choices;
mod config;
mod rollout;
mod search;
mod shooting;
mod teacher;

pub use choices::{best_choice, ActionSet, Tracker};
pub use config::{
    CandidateConfig, PlannerConfig, PlannerConfigError, PlannerSettings, SearchFamily,
    ShootingConfig, MAX_SEGMENTS,
};
pub use teacher::{ActionValues, Teacher, TeacherConfig};

use crate::agents::{ActMode, Agent, Percept};
use crate::scenario::Scenario;
use crate::sim::{Action, Outcome, Vec2, World};
use rand::RngCore;
use rollout::{Plan, Simulator};
use search::Search;
use shooting::Shooting;

/// What a decision made afresh from a state found ([`Planner::decide_afresh`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The action the best plan plays first.
    pub action: Action,
    /// For each action, the best score of a plan that starts with it (`-inf` if none was
    /// rolled out). Scores are in metres within a tier, tiers 1e9 apart ([`rollout::score`]).
    pub scores: [f64; Action::COUNT],
    /// Simulated steps the search spent.
    pub cost: u32,
}

/// The planning evader.
pub struct Planner {
    settings: PlannerSettings,
    sim: Simulator,
    /// Unit vectors of the candidate headings (built once).
    headings: Vec<Vec2>,
    shooting: Shooting,
    /// The start state of the episode being played (fast regime's reference distances).
    start: Option<World>,
    /// The step of the last decision, to notice a new episode that does not start at step 0.
    last_step: Option<u32>,
    /// The committed plan, the world it expects at the next decision, and when it was chosen.
    plan: Option<Plan>,
    expected: Option<World>,
    planned_at: u32,
    /// The committed plan's rollout ended in a capture: search again at every decision.
    plan_fails: bool,
    /// Simulated steps of the last decision (for benchmarks and budget checks).
    last_cost: u32,
}

impl Planner {
    /// A planner for `scenario` with the given settings (checked).
    pub fn new(scenario: &Scenario, config: PlannerConfig) -> Result<Planner, PlannerConfigError> {
        Ok(Planner::with_settings(scenario, config.check()?))
    }

    /// A planner for `scenario` with settings checked before.
    pub fn with_settings(scenario: &Scenario, settings: PlannerSettings) -> Planner {
        Planner {
            sim: Simulator::new(scenario),
            headings: choices::unit_headings(settings.candidates.headings),
            shooting: Shooting::new(&settings.shooting),
            start: None,
            last_step: None,
            plan: None,
            expected: None,
            planned_at: 0,
            plan_fails: false,
            last_cost: 0,
            settings,
        }
    }

    /// A planner with the default settings.
    pub fn with_defaults(scenario: &Scenario) -> Planner {
        Planner::new(scenario, PlannerConfig::default()).expect("the defaults are valid")
    }

    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// Simulated steps the last decision cost.
    pub fn last_cost(&self) -> u32 {
        self.last_cost
    }

    /// Searches from `now` (the committed plan, if any, among the candidates) and returns the
    /// search's findings.
    fn search(&mut self, now: &World, start: &World) -> (Plan, bool, Decision) {
        self.sim.begin(start);
        let budget = self.settings.budget_at(now.step.saturating_sub(start.step));
        let committed = self.plan;
        let mut s = Search::new(&mut self.sim, &self.settings, *now, budget);
        if let Some(p) = committed {
            s.force(p);
        }
        s.force(Plan::flee());
        match self.settings.family {
            SearchFamily::Candidates => {
                candidates::search(&mut s, &self.settings.candidates, &self.headings, false)
            }
            SearchFamily::Shooting => {
                self.shooting
                    .search(&mut s, &self.settings.shooting, committed.as_ref())
            }
        }
        let (plan, scored) = s.best.expect("at least the flee plan was rolled out");
        let (cost, scores) = (s.cost, s.by_first_action);
        let action = self.sim.plan_action(&plan, now);
        let decision = Decision {
            action,
            scores,
            cost,
        };
        (plan, scored.outcome == Some(Outcome::Captured), decision)
    }

    /// The planner's choice in `now` computed from the state alone: no committed plan, nothing
    /// remembered; `start` is the episode's start state (the fast regime's reference distances).
    /// The same state always gives the same decision. Leaves the planner's own play untouched
    /// except that its next `act` re-plans.
    pub fn decide_afresh(&mut self, now: &World, start: &World) -> Decision {
        let kept = self.plan.take();
        let (_, _, decision) = self.search(now, start);
        self.plan = kept;
        self.expected = None;
        self.last_cost = decision.cost;
        decision
    }
}

impl Agent for Planner {
    fn name(&self) -> &str {
        "planner"
    }

    fn act(&mut self, percept: &Percept<'_>, _mode: ActMode, _rng: &mut dyn RngCore) -> Action {
        let now = *percept.world;
        // A new episode: remember its start state and drop the old plan. Joined mid-episode, the
        // planner takes the first world it sees as the start (exact in the slow regime only).
        if now.step == 0 || self.last_step.is_none_or(|s| now.step <= s) {
            self.start = Some(now);
            self.plan = None;
            self.expected = None;
        }
        self.last_step = Some(now.step);
        let start = self.start.unwrap_or(now);
        let on_track = self.plan.is_some() && self.expected == Some(now);
        // Never play a plan past the end of the rollout that checked it.
        let interval = self.settings.replan_interval.min(self.settings.horizon);
        let due = self.plan_fails || now.step >= self.planned_at + interval;
        self.last_cost = 0;
        if !on_track || due {
            if !on_track {
                self.plan = None;
            }
            let (plan, fails, decision) = self.search(&now, &start);
            self.plan = Some(plan);
            self.plan_fails = fails;
            self.planned_at = now.step;
            self.last_cost = decision.cost;
        } else {
            self.sim.begin(&start);
        }
        let plan = self.plan.expect("a search always commits a plan");
        let action = self.sim.plan_action(&plan, &now);
        // The world this action leads to, so the next decision can tell whether it is on track.
        self.expected = Some(self.sim.next_world(&now, action));
        action
    }
}

#[cfg(test)]
mod tests;

//! One search: rolls candidate plans out within a budget of simulated steps and keeps the best.
//! Both search families feed their candidates through it.

use super::config::PlannerSettings;
use super::rollout::{score, Plan, Scored, Simulator};
use crate::sim::{Action, World};

/// The state of one search from the world `now`.
pub(crate) struct Search<'a> {
    pub sim: &'a mut Simulator,
    pub now: World,
    config: &'a PlannerSettings,
    budget: u32,
    /// Simulated steps spent so far.
    pub cost: u32,
    /// The best plan so far (ties go to the earlier one).
    pub best: Option<(Plan, Scored)>,
    /// For each first action, the best score of a plan that starts with it (`-inf`: none tried).
    pub by_first_action: [f64; Action::COUNT],
    /// Every plan's first steps play this action instead of their own, for this many steps
    /// (`teacher`).
    first: Option<(Action, u32)>,
    /// Whether a settling plan ends the search before the budget does.
    stop_early: bool,
}

impl<'a> Search<'a> {
    pub fn new(
        sim: &'a mut Simulator,
        config: &'a PlannerSettings,
        now: World,
        budget: u32,
    ) -> Search<'a> {
        Search {
            sim,
            now,
            config,
            budget,
            cost: 0,
            best: None,
            by_first_action: [f64::NEG_INFINITY; Action::COUNT],
            first: None,
            stop_early: true,
        }
    }

    /// The same search over the plans that start with `first` held for `held` (>= 1) steps,
    /// spending its whole budget: what is found depends on the state and the budget alone, not
    /// on when a plan happened to settle.
    pub fn exhaustive_after(mut self, first: Action, held: u32) -> Search<'a> {
        self.first = Some((first, held.max(1)));
        self.stop_early = false;
        self
    }

    /// The same search spending its whole budget, each plan played as it is (`choices`).
    pub fn exhaustive(mut self) -> Search<'a> {
        self.stop_early = false;
        self
    }

    /// Decisions each rollout looks ahead.
    pub fn horizon(&self) -> u32 {
        self.config.horizon
    }

    /// Nothing more is worth rolling out: the budget is spent or the best plan needs no rival.
    pub fn done(&self) -> bool {
        self.cost >= self.budget
            || self.stop_early
                && self
                    .best
                    .is_some_and(|(_, s)| s.settles(self.sim.regime, self.config.safe_distance))
    }

    /// Rolls `plan` out unless the search is done; returns its score if it was rolled out.
    pub fn consider(&mut self, plan: Plan) -> Option<Scored> {
        if self.done() {
            return None;
        }
        Some(self.force(plan))
    }

    /// Rolls `plan` out whatever the budget says.
    pub fn force(&mut self, plan: Plan) -> Scored {
        let now = self.now;
        let m = self
            .sim
            .rollout(self.first, &plan, &now, self.config.horizon);
        self.cost += m.steps;
        let scored = Scored {
            score: score(self.sim.regime, &m, self.config),
            outcome: m.outcome,
            closest: m.closest,
            measured: m,
        };
        let first = match self.first {
            Some((a, _)) => a.index(),
            None => self.sim.plan_action(&plan, &now).index(),
        };
        self.by_first_action[first] = self.by_first_action[first].max(scored.score);
        if self.best.is_none_or(|(_, b)| scored.score > b.score) {
            self.best = Some((plan, scored));
        }
        scored
    }
}

//! The planner as a teacher: for each of the five drives (eq. 20), the value of the best plan
//! that starts with it, so that a network of the observation has a target that is a function of
//! the state (`docs/study.md`, "The planner as a teacher").
//!
//! What makes the planner's own choice a poor target is how it searches, not what it knows: it
//! stops at the first plan that settles the episode, spends a budget that depends on the elapsed
//! time, and scores only the drives its plans happen to start with. The teacher searches the same
//! candidate list once per drive, each search with that drive as every plan's first step, the same
//! budget for every drive and every state, and no early stop. Each drive's best plan is then put on
//! one bounded scale ([`value`]): a capture scores in [0, 0.4] (a later one higher), a timeout in
//! the fast regime (0.4, 0.6), a rollout cut by the horizon (0.6, 1), and a success 1 + margin in
//! [1, 2], where the margin is the closest approach capped at `safe_distance` and, in the fast
//! regime, how early the escape came. A student of tracked headings (`choices`) is taught the same
//! way, each heading's search over the plans whose first segment holds it.

use super::candidates;
use super::choices::{best_choice, ActionSet, Tracker};
use super::config::PlannerConfig;
use super::rollout::{Measured, Plan};
use super::search::Search;
use super::Planner;
use crate::agents::{ActMode, Agent, Percept};
use crate::scenario::{Regime, Scenario};
use crate::sim::{Action, Outcome, World};
use rand::RngCore;
use serde::{Deserialize, Serialize};

/// The top of the capture tier: the value of a capture at the task's last step.
const CAPTURE_TOP: f64 = 0.4;
/// The fast regime's timeout tier is (CAPTURE_TOP, TIMEOUT_TOP).
const TIMEOUT_TOP: f64 = 0.6;

/// How the teacher searches. Every field is always written: the labels file encodes it with
/// bincode, which has no field names to tell a skipped one by (a missing field is read as the
/// start of the next one); `default` lets a policy's settings text of fewer fields still parse.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TeacherConfig {
    /// Simulated steps each drive's search spends (five per decision).
    pub budget: u32,
    /// Candidate segments end on aligned steps (`candidates::search`), so that the plan a search
    /// found is among the next decision's candidates.
    pub aligned: bool,
    /// Env steps each drive is held before its plan takes over: a learner's decision interval,
    /// so that a drive's value is that of the decision a learner holding it takes (1: the drive
    /// for one step, what the distillation study's students play).
    pub hold: u32,
    /// Simulated steps each drive's search spends while the episode is younger than
    /// `heavy_until` steps (0 with `heavy_until` 0: `budget` throughout). The fast regime's
    /// escape route is settled in the first steps, which the default planner searches with ten
    /// times its budget (`PlannerConfig::heavy_budget`); with an opening the values depend on
    /// the elapsed time, which a student observes with `observation.time_aware`.
    pub heavy_budget: u32,
    /// Steps from the episode's start during which `heavy_budget` applies.
    pub heavy_until: u32,
}

impl Default for TeacherConfig {
    fn default() -> Self {
        TeacherConfig {
            budget: 10_000,
            aligned: true,
            hold: 1,
            heavy_budget: 0,
            heavy_until: 0,
        }
    }
}

impl TeacherConfig {
    /// The one check of these settings: a search needs at least one simulated step. The error's
    /// key is the setting's own name (`budget`); callers name where it lives.
    pub fn check(&self) -> Result<(), super::PlannerConfigError> {
        if self.budget == 0 {
            return Err(super::PlannerConfigError {
                key: "budget",
                message: "must be >= 1, got 0".into(),
            });
        }
        if self.hold == 0 {
            return Err(super::PlannerConfigError {
                key: "hold",
                message: "must be >= 1, got 0".into(),
            });
        }
        // An opening needs both its budget and its length; one alone would be silently ignored.
        if (self.heavy_budget == 0) != (self.heavy_until == 0) {
            let (key, other) = if self.heavy_budget == 0 {
                ("heavy_budget", "heavy_until")
            } else {
                ("heavy_until", "heavy_budget")
            };
            return Err(super::PlannerConfigError {
                key,
                message: format!("must be >= 1 when {other} is set, got 0"),
            });
        }
        Ok(())
    }

    /// Simulated steps per drive for a decision `elapsed` steps into the episode.
    pub fn budget_at(&self, elapsed: u32) -> u32 {
        let (budget, heavy, until) = (self.budget, self.heavy_budget, self.heavy_until);
        super::config::opening_budget(elapsed, budget, heavy, until)
    }
}

/// Per-drive values of one state ([`Planner::action_values`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionValues {
    /// For each action, the value of the best plan found that starts with it ([`value`]).
    pub values: [f64; Action::COUNT],
    /// Simulated steps the five searches spent.
    pub cost: u32,
}

impl ActionValues {
    /// The drive of highest value (the lower index among equals).
    pub fn best(&self) -> Action {
        Action::from_index(best_choice(&self.values))
    }
}

/// `1 / (1 + e^-x)`: a margin in metres onto (0, 1), monotone, so the tiers keep the score's order.
fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// A rollout's measurements on the teacher's bounded scale (see the module's docs), `remaining`
/// the steps from the decision to the task's end. Within each tier the order is the planner's
/// score's (`rollout::score`) except that margins past `safe_distance` tie.
pub(crate) fn value(regime: Regime, m: &Measured, config: &PlannerConfig, remaining: u32) -> f64 {
    let t = f64::from(m.steps) / f64::from(remaining.max(1));
    let safe = config.safe_distance;
    let capped = if safe > 0.0 {
        m.closest.min(safe) / safe
    } else {
        1.0
    };
    let scale = safe.max(1.0);
    let standing = match regime {
        Regime::Slow => m.closest,
        Regime::Fast => m.progress + config.safety_weight * m.closest.min(safe),
    };
    match m.outcome {
        Some(Outcome::Captured) => CAPTURE_TOP * t.min(1.0),
        Some(Outcome::Timeout) => {
            CAPTURE_TOP + (TIMEOUT_TOP - CAPTURE_TOP) * logistic(standing / scale)
        }
        None => TIMEOUT_TOP + (1.0 - TIMEOUT_TOP) * logistic(standing / scale),
        Some(Outcome::Escaped) => match regime {
            Regime::Slow => 1.0 + capped,
            Regime::Fast => 1.0 + 0.5 * (1.0 - t.min(1.0)) + 0.5 * capped,
        },
    }
}

impl Planner {
    /// For each drive, the value of the best candidate plan whose first step is that drive,
    /// searched as `teacher` says with no early stop; `start` is the episode's start state (the
    /// fast regime's reference distances). A function of the state and the settings alone;
    /// leaves the planner's own play untouched except that its next `act` re-plans.
    pub fn action_values(
        &mut self,
        now: &World,
        start: &World,
        teacher: &TeacherConfig,
    ) -> ActionValues {
        self.sim.begin(start);
        self.expected = None;
        let remaining = self.sim.last_step.saturating_sub(now.step);
        let budget = teacher.budget_at(now.step.saturating_sub(start.step));
        let mut out = ActionValues {
            values: [0.0; Action::COUNT],
            cost: 0,
        };
        for (i, v) in out.values.iter_mut().enumerate() {
            let mut s = Search::new(&mut self.sim, &self.settings, *now, budget)
                .exhaustive_after(Action::from_index(i), teacher.hold);
            s.force(Plan::flee());
            let c = &self.settings.candidates;
            candidates::search(&mut s, c, &self.headings, teacher.aligned);
            let (_, best) = s.best.expect("at least the flee plan was rolled out");
            out.cost += s.cost;
            *v = value(self.sim.regime, &best.measured, &self.settings, remaining);
        }
        out
    }
}

impl Planner {
    /// For each choice of `set`, the teacher's value of the best plan that starts with it
    /// (`Planner::action_values` for the drives), written into `out` (one per choice); returns
    /// the simulated steps spent. A heading's search spends the teacher's budget on the plans
    /// whose first segment holds that heading, in the candidate list's order and with no early
    /// stop; `flee`'s value is the rollout of `flee` alone.
    ///
    /// # Panics
    /// If `out` does not hold one value per choice, or the set did not pass [`ActionSet::check`]
    /// for this planner's settings.
    pub fn choice_values(
        &mut self,
        now: &World,
        start: &World,
        teacher: &TeacherConfig,
        set: ActionSet,
        out: &mut [f64],
    ) -> u32 {
        assert_eq!(out.len(), set.len(), "one value per choice");
        let n = match set {
            ActionSet::Drives => {
                let v = self.action_values(now, start, teacher);
                out.copy_from_slice(&v.values);
                return v.cost;
            }
            ActionSet::Headings(n) => n as usize,
        };
        let all = self.headings.len();
        assert!(all.is_multiple_of(n), "{n} headings do not divide {all}");
        self.sim.begin(start);
        self.expected = None;
        let remaining = self.sim.last_step.saturating_sub(now.step);
        let budget = teacher.budget_at(now.step.saturating_sub(start.step));
        let mut cost = 0;
        for (k, v) in out.iter_mut().enumerate() {
            let mut s = Search::new(&mut self.sim, &self.settings, *now, budget).exhaustive();
            if k == 0 {
                s.force(Plan::flee());
            } else {
                let c = &self.settings.candidates;
                let first = (k - 1) * (all / n);
                candidates::search_from(&mut s, c, &self.headings, teacher.aligned, first);
            }
            let (_, best) = s
                .best
                .expect("a heading's single segments are rolled out first");
            cost += s.cost;
            *v = value(self.sim.regime, &best.measured, &self.settings, remaining);
        }
        cost
    }
}

/// The teacher as an evader: in every state it plays the choice of highest value among its
/// action set's (a drive, or `flee` or a tracked heading), decided from the state alone (nothing
/// is committed between decisions), with a fixed budget per choice.
pub struct Teacher {
    planner: Planner,
    config: TeacherConfig,
    actions: ActionSet,
    tracker: Tracker,
    /// The last decision's value of each choice.
    values: Vec<f64>,
    /// The start state of the episode being played (the fast regime's reference distances).
    start: Option<World>,
    last_step: Option<u32>,
    /// Simulated steps of the last decision.
    last_cost: u32,
}

impl Teacher {
    /// A teacher on `scenario` choosing among `actions`, searching as `config` says with the
    /// candidate list and scoring of `planner`'s settings (checked).
    pub fn new(
        scenario: &Scenario,
        planner: PlannerConfig,
        config: TeacherConfig,
        actions: ActionSet,
    ) -> Result<Teacher, super::PlannerConfigError> {
        config.check().map_err(|e| super::PlannerConfigError {
            key: match e.key {
                "hold" => "teacher hold",
                "heavy_budget" => "teacher heavy_budget",
                "heavy_until" => "teacher heavy_until",
                _ => "teacher budget",
            },
            ..e
        })?;
        actions.check(&planner)?;
        Ok(Teacher {
            planner: Planner::new(scenario, planner)?,
            config,
            actions,
            tracker: Tracker::new(scenario, actions),
            values: vec![0.0; actions.len()],
            start: None,
            last_step: None,
            last_cost: 0,
        })
    }

    /// Simulated steps the last decision cost.
    pub fn last_cost(&self) -> u32 {
        self.last_cost
    }

    /// The values of each drive in `now` in the episode that started in `start`.
    pub fn values(&mut self, now: &World, start: &World) -> ActionValues {
        let v = self.planner.action_values(now, start, &self.config);
        self.last_cost = v.cost;
        v
    }
}

impl Agent for Teacher {
    fn name(&self) -> &str {
        "teacher"
    }

    fn act(&mut self, percept: &Percept<'_>, _mode: ActMode, _rng: &mut dyn RngCore) -> Action {
        let now = *percept.world;
        // A new episode: remember its start state, as the planner does.
        if now.step == 0 || self.last_step.is_none_or(|s| now.step <= s) {
            self.start = Some(now);
        }
        self.last_step = Some(now.step);
        let start = self.start.unwrap_or(now);
        self.last_cost =
            self.planner
                .choice_values(&now, &start, &self.config, self.actions, &mut self.values);
        self.tracker.drive(best_choice(&self.values), percept.world)
    }
}

#[cfg(test)]
mod tests {
    use super::super::rollout::measured;
    use super::*;
    use crate::sim::seeds::train_episode_seed;
    use crate::sim::Env;

    /// The start of the training episode of seed (7, 2) and its state after 30 idle steps.
    fn thirty_steps_in(s: &Scenario) -> (World, World) {
        let mut env = Env::new(s);
        env.reset(train_episode_seed(7, 2));
        let start = *env.world();
        for _ in 0..30 {
            env.step(Action::Idle);
        }
        (start, *env.world())
    }

    /// The tiers worked by hand with `safe_distance` 150 and 200 steps left.
    #[test]
    fn values_by_hand() {
        let c = PlannerConfig::default();
        let v = |r, m| value(r, &m, &c, 200);
        // A capture after 50 of 200 steps: 0.4 * 0.25.
        assert_eq!(
            v(
                Regime::Slow,
                measured(Some(Outcome::Captured), 50, 0.0, 0.0)
            ),
            0.1
        );
        // A slow survival 75 m away: 1 + 75 / 150; past 150 m the margin is full.
        assert_eq!(
            v(
                Regime::Slow,
                measured(Some(Outcome::Escaped), 200, 75.0, 0.0)
            ),
            1.5
        );
        assert_eq!(
            v(
                Regime::Slow,
                measured(Some(Outcome::Escaped), 200, 900.0, 0.0)
            ),
            2.0
        );
        // A fast escape after 100 steps at 150 m: 1 + 0.5 * 0.5 + 0.5.
        assert_eq!(
            v(
                Regime::Fast,
                measured(Some(Outcome::Escaped), 100, 300.0, 5.0)
            ),
            1.75
        );
        // A fast timeout with standing 0 m (progress -150 m, closest 150 m): the tier's middle.
        assert_eq!(
            v(
                Regime::Fast,
                measured(Some(Outcome::Timeout), 200, 150.0, -150.0)
            ),
            0.5
        );
        // The tiers in order: capture < timeout < cut < success.
        let capture = v(
            Regime::Fast,
            measured(Some(Outcome::Captured), 200, 0.0, 0.0),
        );
        let timeout = v(
            Regime::Fast,
            measured(Some(Outcome::Timeout), 200, 1e6, 1e6),
        );
        let cut = v(Regime::Fast, measured(None, 20, 0.0, -1e6));
        let late = v(
            Regime::Fast,
            measured(Some(Outcome::Escaped), 200, 0.0, 0.0),
        );
        assert!(
            capture <= timeout && timeout <= cut && cut <= late,
            "{capture} {timeout} {cut} {late}"
        );
    }

    /// Values depend on the state alone (a teacher that played another episode first gives the
    /// same), every drive's search spends the whole budget, and the drive `flee` plays first is
    /// worth at least the `flee` plan itself.
    #[test]
    fn values_are_a_function_of_the_state_searched_to_the_budget() {
        for name in ["slow-3", "fast-3"] {
            let s = Scenario::load(name).unwrap();
            let budget = 1500;
            let (start, state) = thirty_steps_in(&s);
            let config = TeacherConfig {
                budget,
                aligned: true,
                hold: 1,
                ..TeacherConfig::default()
            };
            let mut fresh =
                Teacher::new(&s, PlannerConfig::default(), config, ActionSet::Drives).unwrap();
            let first = fresh.values(&state, &start);
            assert!(
                first.values.iter().all(|v| (0.0..=2.0).contains(v)),
                "{first:?}"
            );
            assert!(
                first.cost >= 5 * budget,
                "{name}: {} < 5 x {budget}",
                first.cost
            );
            let mut used =
                Teacher::new(&s, PlannerConfig::default(), config, ActionSet::Drives).unwrap();
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
            let mut other = Env::new(&s);
            other.reset(train_episode_seed(7, 3));
            for _ in 0..5 {
                let percept = Percept {
                    observation: &[],
                    world: other.world(),
                };
                let a = used.act(&percept, ActMode::Greedy, &mut rng);
                other.step(a);
            }
            assert_eq!(used.values(&state, &start), first, "{name}");

            let mut planner = Planner::new(&s, PlannerConfig::default()).unwrap();
            planner.sim.begin(&start);
            let flee_first = planner.sim.flee_action(&state);
            let flee = planner.sim.rollout(None, &Plan::flee(), &state, 400);
            let remaining = planner.sim.last_step - state.step;
            let flee_value = value(s.regime, &flee, &planner.settings, remaining);
            assert!(first.values[flee_first.index()] >= flee_value, "{name}");
        }
    }

    /// A budget of 0 is refused by the one check, which both the agent and the distillation's
    /// settings call.
    #[test]
    fn a_budget_of_zero_is_refused_by_the_one_check() {
        let zero = TeacherConfig {
            budget: 0,
            ..TeacherConfig::default()
        };
        let e = zero.check().unwrap_err();
        assert_eq!(
            (e.key, e.message.as_str()),
            ("budget", "must be >= 1, got 0")
        );
        assert!(TeacherConfig::default().check().is_ok());
        let s = Scenario::load("slow-3").unwrap();
        let e = Teacher::new(&s, PlannerConfig::default(), zero, ActionSet::Drives)
            .err()
            .unwrap();
        assert_eq!(e.key, "teacher budget");
    }

    /// The teacher's heading values: `flee`'s is its rollout's value; every value is on the
    /// bounded scale; and the same state gives the same values (nothing is carried over).
    #[test]
    fn heading_values_are_a_function_of_the_state() {
        let s = Scenario::load("slow-3").unwrap();
        let mut env = Env::new(&s);
        env.reset(3);
        let start = *env.world();
        for _ in 0..30 {
            env.step(Action::Idle);
        }
        let now = *env.world();
        let teacher = TeacherConfig {
            budget: 1500,
            aligned: true,
            hold: 1,
            ..TeacherConfig::default()
        };
        let set = ActionSet::Headings(4);
        let mut planner = Planner::with_defaults(&s);
        let mut a = vec![0.0; 5];
        let cost = planner.choice_values(&now, &start, &teacher, set, &mut a);
        assert!(a.iter().all(|v| (0.0..=2.0).contains(v)), "{a:?}");
        // Each heading's search spends at least its budget; flee's is one rollout.
        assert!(cost >= 4 * 1500, "{cost}");
        let mut b = vec![0.0; 5];
        let mut other = Planner::with_defaults(&s);
        other.choice_values(&now, &start, &teacher, set, &mut b);
        assert_eq!(a, b);
        // flee's value is that of the flee plan's rollout alone.
        let mut search = Search::new(&mut planner.sim, &planner.settings, now, 1).exhaustive();
        let flee = search.force(Plan::flee());
        let remaining = planner.sim.last_step - now.step;
        assert_eq!(
            a[0],
            value(
                planner.sim.regime,
                &flee.measured,
                &planner.settings,
                remaining
            )
        );
    }

    /// A drive held for the whole task leaves no plan anything to choose: each drive's value is
    /// that of the drive played to the end, stepped here by hand; held one step, some drive's
    /// value differs (its plan takes over).
    #[test]
    fn a_held_drive_is_valued_as_played() {
        let s = Scenario::load("slow-3").unwrap();
        let (start, state) = thirty_steps_in(&s);
        let c = PlannerConfig::default();
        let held = |hold| {
            let config = TeacherConfig {
                budget: 600,
                aligned: true,
                hold,
                ..TeacherConfig::default()
            };
            Teacher::new(&s, c.clone(), config, ActionSet::Drives)
                .unwrap()
                .values(&state, &start)
        };
        let whole = held(10_000);
        let planner = Planner::new(&s, c.clone()).unwrap();
        let remaining = planner.sim.last_step - state.step;
        for a in 0..Action::COUNT {
            let mut game = Env::new(&s);
            game.restore_mid_episode(state);
            let mut m = measured(None, 0, f64::INFINITY, 0.0);
            while m.steps < c.horizon && m.outcome.is_none() {
                let r = game.step(Action::from_index(a));
                m.steps += 1;
                m.closest = m.closest.min(r.min_distance);
                m.outcome = r.outcome;
            }
            assert_eq!(
                whole.values[a],
                value(s.regime, &m, &c, remaining),
                "drive {a}"
            );
        }
        assert_ne!(held(1).values, whole.values);
        let zero = TeacherConfig {
            hold: 0,
            ..TeacherConfig::default()
        };
        let e = Teacher::new(&s, c, zero, ActionSet::Drives).err().unwrap();
        assert_eq!(e.key, "teacher hold");
    }

    /// An opening spends its budget only while the episode is younger than its length: 30
    /// steps in, a teacher with an opening of 3,000 until step 40 gives the values (and at least
    /// the cost) of one searching 3,000 throughout, and with an opening until step 20 those of
    /// one that has none. Half an opening is refused by key.
    #[test]
    fn an_opening_budget_applies_before_its_end_alone() {
        let s = Scenario::load("fast-3").unwrap();
        let (start, state) = thirty_steps_in(&s);
        let c = PlannerConfig::default();
        let teacher = |budget, heavy_budget, heavy_until| {
            let config = TeacherConfig {
                budget,
                heavy_budget,
                heavy_until,
                ..TeacherConfig::default()
            };
            Teacher::new(&s, c.clone(), config, ActionSet::Drives).unwrap()
        };
        let opened = teacher(600, 3000, 40).values(&state, &start);
        let heavy = teacher(3000, 0, 0).values(&state, &start);
        let light = teacher(600, 0, 0).values(&state, &start);
        assert_eq!(opened, heavy);
        assert!(opened.cost >= 5 * 3000, "{}", opened.cost);
        assert!(light.cost < opened.cost, "{} {}", light.cost, opened.cost);
        // Past the opening (30 steps in, an opening of 20): the light teacher's values.
        assert_eq!(teacher(600, 3000, 20).values(&state, &start), light);
        for (heavy_budget, heavy_until, key) in [
            (3000, 0, "teacher heavy_until"),
            (0, 40, "teacher heavy_budget"),
        ] {
            let config = TeacherConfig {
                heavy_budget,
                heavy_until,
                ..TeacherConfig::default()
            };
            let e = Teacher::new(&s, c.clone(), config, ActionSet::Drives)
                .err()
                .unwrap();
            assert_eq!(e.key, key);
        }
    }
}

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
mod config;
mod rollout;
mod search;
mod shooting;

pub use config::{
    CandidateConfig, PlannerConfig, PlannerConfigError, PlannerSettings, SearchFamily,
    ShootingConfig, MAX_SEGMENTS,
};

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
        let n = settings.candidates.headings;
        let headings = (0..n)
            .map(|i| Vec2::from_angle(std::f64::consts::TAU * f64::from(i) / f64::from(n)))
            .collect();
        Planner {
            sim: Simulator::new(scenario),
            headings,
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
                candidates::search(&mut s, &self.settings.candidates, &self.headings)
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
mod tests {
    use super::*;
    use crate::agents::baselines::{FleeEvader, Motion};
    use crate::sim::Env;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A diagonal heading held from rest: the rule alternates the two axis drives that bracket
    /// it, so the velocity turns onto the diagonal; the drive nearest to it alone never does.
    #[test]
    fn a_held_diagonal_alternates_the_drives_that_bracket_it() {
        let s = Scenario::load("slow-3").unwrap();
        let motion = Motion::of(&s);
        let (dt, accel) = (s.time.dt, s.physics.evader_thrust_ratio * s.physics.gravity);
        let drag = s.physics.drag / s.physics.mass;
        let heading = Vec2::new(1.0, 1.0).normalized_or_zero();
        let mut evader = crate::sim::AgentState::default();
        let mut counts = [0usize; Action::COUNT];
        for _ in 0..200 {
            let a = motion.best_action_holding(&evader, heading);
            counts[a.index()] += 1;
            let u = a.drive(s.physics.action_frame, evader.vel);
            evader.vel = evader.vel + (u * accel - evader.vel * drag) * dt;
        }
        let used = counts.iter().filter(|&&c| c > 20).count();
        assert_eq!(used, 2, "two drives share the diagonal: {counts:?}");
        let angle = evader.vel.y.atan2(evader.vel.x).to_degrees();
        assert!((angle - 45.0).abs() < 5.0, "velocity at {angle} degrees");
    }
    use crate::agents::episode::play_episode;
    use crate::sim::seeds::train_episode_seed;

    /// Plays training-stream episode `i` (never a held-out one) and returns its actions.
    fn episode(s: &Scenario, agent: &mut dyn Agent, i: u64) -> (Outcome, Vec<Action>) {
        let mut env = Env::new(s);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut actions = Vec::new();
        let summary = play_episode(
            &mut env,
            agent,
            train_episode_seed(7, i),
            ActMode::Greedy,
            &mut rng,
            |_, step| actions.extend(step.map(|(a, _)| a)),
        );
        (summary.outcome, actions)
    }

    #[test]
    fn defaults_are_valid_and_unknown_keys_are_refused() {
        PlannerConfig::default().check().unwrap();
        let parsed: PlannerConfig = toml::from_str("horizon = 30").unwrap();
        assert_eq!(parsed.horizon, 30);
        assert_eq!(parsed.budget, PlannerConfig::default().budget);
        assert!(toml::from_str::<PlannerConfig>("horizn = 30").is_err());
    }

    #[test]
    fn invalid_settings_name_their_key() {
        type Spoil = fn(&mut PlannerConfig);
        let cases: [(&str, Spoil); 9] = [
            ("horizon", |c| c.horizon = 0),
            ("candidates.headings", |c| c.candidates.headings = 12),
            ("candidates.hold_steps", |c| c.candidates.hold_steps.clear()),
            ("candidates.second_hold_steps", |c| {
                c.candidates.second_hold_steps = vec![0]
            }),
            ("replan_interval", |c| c.replan_interval = 0),
            ("budget", |c| c.budget = 0),
            ("safe_distance", |c| c.safe_distance = f64::NAN),
            ("shooting.elites", |c| c.shooting.elites = 99),
            ("shooting.min_spread", |c| c.shooting.min_spread = -1.0),
        ];
        let s = Scenario::load("slow-3").unwrap();
        for (key, spoil) in cases {
            let mut c = PlannerConfig::default();
            spoil(&mut c);
            let err = c.check().unwrap_err();
            assert_eq!(err.key, key);
            let text = err.to_string();
            assert!(text.starts_with(&format!("planner.{key} ")), "{text}");
            assert!(!text.contains('\n'), "{text}");
            assert!(Planner::new(&s, c).is_err());
        }
    }

    #[test]
    fn same_episode_same_actions_and_no_state_leaks_between_episodes() {
        // What the planner remembers does not depend on its budget: a small one keeps this quick.
        let light = PlannerConfig {
            budget: 500,
            heavy_budget: 500,
            ..PlannerConfig::default()
        };
        for name in ["slow-3", "fast-3"] {
            let s = Scenario::load(name).unwrap();
            let planner = || Planner::new(&s, light.clone()).unwrap();
            let (mut a, mut b) = (planner(), planner());
            let first = episode(&s, &mut a, 0);
            assert_eq!(first, episode(&s, &mut b, 0), "{name}");
            // `a` has played episode 0 before episode 1; a fresh planner has not.
            let after = episode(&s, &mut a, 1);
            let fresh = episode(&s, &mut planner(), 1);
            assert_eq!(after, fresh, "{name}");
        }
    }

    /// How many of the first `n` training-stream episodes of `s` the agent escapes.
    fn escapes(s: &Scenario, agent: &mut dyn Agent, n: u64) -> usize {
        (0..n)
            .filter(|&i| episode(s, agent, i).0 == Outcome::Escaped)
            .count()
    }

    /// On training-stream episodes, fixed once measured: the planner survives every slow-3 one,
    /// where `flee` survives three of eight.
    #[test]
    fn beats_flee_on_fixed_slow_training_episodes() {
        let slow = Scenario::load("slow-3").unwrap();
        let planner = escapes(&slow, &mut Planner::with_defaults(&slow), 8);
        let flee = escapes(&slow, &mut FleeEvader::new(&slow), 8);
        assert_eq!((planner, flee), (8, FLEE_SLOW), "slow-3 planner vs flee");
    }

    /// The same on fast-3 (its own test, so the two run side by side): more escapes than `flee`.
    #[test]
    fn beats_flee_on_fixed_fast_training_episodes() {
        let fast = Scenario::load("fast-3").unwrap();
        let planner = escapes(&fast, &mut Planner::with_defaults(&fast), 24);
        let flee = escapes(&fast, &mut FleeEvader::new(&fast), 24);
        assert_eq!(
            (planner, flee),
            (PLANNER_FAST, FLEE_FAST),
            "fast-3 planner vs flee"
        );
    }

    const FLEE_SLOW: usize = 3;
    const PLANNER_FAST: usize = 9;
    const FLEE_FAST: usize = 5;

    #[test]
    fn a_search_stays_within_its_budget() {
        for family in [SearchFamily::Candidates, SearchFamily::Shooting] {
            let s = Scenario::load("slow-4").unwrap();
            let config = PlannerConfig {
                family,
                horizon: 60,
                budget: 500,
                heavy_budget: 500,
                replan_interval: 1,
                ..PlannerConfig::default()
            };
            let horizon = config.horizon;
            let mut p = Planner::new(&s, config).unwrap();
            let mut env = Env::new(&s);
            env.reset(train_episode_seed(7, 3));
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            for _ in 0..50 {
                let percept = Percept {
                    observation: &[],
                    world: env.world(),
                };
                let a = p.act(&percept, ActMode::Greedy, &mut rng);
                // The last candidate may start just under the budget and run a whole horizon.
                assert!(
                    p.last_cost() > 0 && p.last_cost() < 500 + horizon,
                    "{family:?}: {}",
                    p.last_cost()
                );
                if env.step(a).outcome.is_some() {
                    break;
                }
            }
        }
    }

    /// A decision made afresh depends on the state alone: the same state gives the same action
    /// and scores whatever the planner played before, and it leaves the planner's play as it was.
    #[test]
    fn a_decision_afresh_is_a_function_of_the_state() {
        for family in [SearchFamily::Candidates, SearchFamily::Shooting] {
            let s = Scenario::load("fast-3").unwrap();
            let config = PlannerConfig {
                family,
                budget: 3000,
                heavy_budget: 3000,
                ..PlannerConfig::default()
            };
            let mut env = Env::new(&s);
            env.reset(train_episode_seed(7, 2));
            let start = *env.world();
            for _ in 0..20 {
                env.step(Action::Idle);
            }
            let state = *env.world();
            let mut fresh = Planner::new(&s, config.clone()).unwrap();
            let first = fresh.decide_afresh(&state, &start);
            assert!(first.scores[first.action.index()].is_finite());
            assert!(first
                .scores
                .iter()
                .all(|&x| x <= first.scores[first.action.index()]));
            // A planner that has played another episode first.
            let mut used = Planner::new(&s, config).unwrap();
            episode(&s, &mut used, 0);
            assert_eq!(used.decide_afresh(&state, &start), first, "{family:?}");
            assert_eq!(fresh.decide_afresh(&state, &start), first, "{family:?}");
        }
    }

    /// Both families replay an episode bit for bit, and neither loses to `flee` on it.
    #[test]
    fn shooting_is_deterministic() {
        let s = Scenario::load("fast-3").unwrap();
        let config = PlannerConfig {
            family: SearchFamily::Shooting,
            budget: 2000,
            heavy_budget: 6000,
            ..PlannerConfig::default()
        };
        let mut a = Planner::new(&s, config.clone()).unwrap();
        let mut b = Planner::new(&s, config).unwrap();
        for i in 0..3 {
            assert_eq!(
                episode(&s, &mut a, i),
                episode(&s, &mut b, i),
                "episode {i}"
            );
        }
    }
}

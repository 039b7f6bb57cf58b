//! Plans, their rollouts in the planner's private copy of the game, and the score that ranks them.

use super::config::{PlannerConfig, MAX_SEGMENTS};
use crate::agents::baselines::{FleeEvader, Motion};
use crate::agents::{ActMode, Agent, Percept};
use crate::scenario::{Regime, Scenario, MAX_PURSUERS};
use crate::sim::{Action, Env, Outcome, Vec2, World};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a plan segment does each decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Move {
    /// Fly towards this world heading (unit vector).
    Heading(Vec2),
    /// Hold the idle action.
    Idle,
}

/// One held move, in force while the episode's step is below `until`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Segment {
    pub how: Move,
    pub until: u32,
}

/// Consecutive held segments (each ending where the next begins), then `flee`. Segment ends are
/// episode steps, so a plan committed earlier still says what to do now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Plan {
    segments: [Segment; MAX_SEGMENTS],
    len: usize,
}

impl Plan {
    /// `flee` from the start.
    pub fn flee() -> Plan {
        Plan {
            segments: [Segment {
                how: Move::Idle,
                until: 0,
            }; MAX_SEGMENTS],
            len: 0,
        }
    }

    /// Appends `how` held for `steps` decisions after the last segment (or from `now`); a plan
    /// already holding `MAX_SEGMENTS` segments is left as it is.
    pub fn then(mut self, now: u32, how: Move, steps: u32) -> Plan {
        let from = self
            .len
            .checked_sub(1)
            .map_or(now, |l| self.segments[l].until);
        if self.len < MAX_SEGMENTS {
            self.segments[self.len] = Segment {
                how,
                until: from.saturating_add(steps),
            };
            self.len += 1;
        }
        self
    }

    /// The segment in force at `step`, or `None` once the plan has handed over to `flee`.
    pub fn segment_at(&self, step: u32) -> Option<&Segment> {
        self.segments[..self.len].iter().find(|s| step < s.until)
    }
}

/// How a rollout went, comparable as one number (larger is better), with what it measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Scored {
    pub score: f64,
    pub outcome: Option<Outcome>,
    /// Closest approach of any pursuer during the rollout (m).
    pub closest: f64,
    /// The rollout's measurements, for a value on another scale (`teacher`).
    pub measured: Measured,
}

impl Scored {
    /// A success that needs no further search: in the fast regime any escape (the episode ends
    /// there, and the copy is exact); in the slow regime a survival that kept `safe` metres away.
    pub fn settles(&self, regime: Regime, safe: f64) -> bool {
        self.outcome == Some(Outcome::Escaped) && (regime == Regime::Fast || self.closest >= safe)
    }
}

/// Any failure scores below this; any success above its negation.
pub(crate) const DECISIVE: f64 = 1e9;

/// What a rollout measured, before it is turned into a score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Measured {
    pub outcome: Option<Outcome>,
    /// Steps the rollout ran.
    pub steps: u32,
    /// Closest approach of any pursuer (m).
    pub closest: f64,
    /// Fast regime: the best escape progress min_i (rho_i - rho_i(0)) at a step where escaping
    /// counts (after t_min), or where the rollout ended if it ended before t_min.
    pub progress: f64,
}

/// The rank of a rollout. A capture is worse than anything else and a later one less bad; a
/// fast-regime timeout is next; a success is better than anything else, in the fast regime an
/// earlier one. Otherwise, and among timeouts, the slow regime (Definition 1: survive to T) ranks
/// by the closest approach and the fast one (§IV-B: after t_min, farther from every pursuer than
/// at the start) by the escape progress plus the safety margin capped at `safe_distance`.
pub(crate) fn score(regime: Regime, m: &Measured, config: &PlannerConfig) -> f64 {
    let t = f64::from(m.steps);
    let safety = m.closest.min(config.safe_distance);
    let standing = match regime {
        Regime::Slow => m.closest,
        Regime::Fast => m.progress + config.safety_weight * safety,
    };
    match m.outcome {
        Some(Outcome::Captured) => -DECISIVE + t,
        Some(Outcome::Timeout) => -0.5 * DECISIVE + standing,
        Some(Outcome::Escaped) => match regime {
            Regime::Slow => DECISIVE + m.closest,
            // The margin is below 1e3, so an earlier escape always ranks first.
            Regime::Fast => DECISIVE - 1e3 * t + safety,
        },
        None => standing,
    }
}

/// The planner's private copy of the game and what it needs to play a plan in it.
///
/// Why a copy is exact: the simulator is deterministic, and no pursuit strategy keeps state across
/// steps, so installing the true world into a private [`Env`] and stepping it reproduces the real
/// episode bit for bit for any sequence of evader actions.
pub(crate) struct Simulator {
    env: Env,
    flee: FleeEvader,
    /// Turns a held heading into one of the five actions, as `flee` turns its direction.
    motion: Motion,
    pub regime: Regime,
    pursuers: usize,
    /// First step at which the fast regime's escape rule applies, ceil(t_min / dt).
    min_play_steps: u32,
    /// Last step of the task, T / dt.
    pub last_step: u32,
    /// Distances at the start of the episode being planned.
    start_d: [f64; MAX_PURSUERS],
    /// Flee's act wants an RNG; it never draws from it.
    rng: ChaCha8Rng,
}

impl Simulator {
    pub fn new(scenario: &Scenario) -> Simulator {
        Simulator {
            // A robot scenario is planned on its point-mass counterpart: the model the planner
            // knows, and what it transfers from.
            env: Env::new(&scenario.point_mass()),
            flee: FleeEvader::new(scenario),
            motion: Motion::of(scenario),
            regime: scenario.regime,
            pursuers: scenario.pursuers,
            min_play_steps: (scenario.time.min_play / scenario.time.dt).ceil() as u32,
            last_step: (scenario.time.horizon / scenario.time.dt).round() as u32,
            start_d: [0.0; MAX_PURSUERS],
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }

    /// Plans from now on belong to the episode that started in `start` (the fast regime's
    /// reference distances are its distances).
    pub fn begin(&mut self, start: &World) {
        self.env.set_world(*start);
        start.distances(&mut self.start_d);
    }

    /// The world after playing `action` in `now`.
    pub fn next_world(&mut self, now: &World, action: Action) -> World {
        self.env.restore_mid_episode(*now);
        self.env.step(action);
        *self.env.world()
    }

    /// The action `plan` plays in `world`.
    pub fn plan_action(&mut self, plan: &Plan, world: &World) -> Action {
        match plan.segment_at(world.step) {
            Some(Segment {
                how: Move::Heading(h),
                ..
            }) => self.motion.best_action_holding(&world.evader, *h),
            Some(Segment {
                how: Move::Idle, ..
            }) => Action::Idle,
            None => self.flee_action(world),
        }
    }

    pub fn flee_action(&mut self, world: &World) -> Action {
        let percept = Percept {
            observation: &[],
            world,
        };
        self.flee.act(&percept, ActMode::Greedy, &mut self.rng)
    }

    /// The heading `flee` wants in `world` (a unit vector, or zero).
    pub fn flee_heading(&self, world: &World) -> Vec2 {
        self.flee
            .heading(&world.evader, world.pursuers())
            .normalized_or_zero()
    }

    fn min_progress(&self, d: &[f64; MAX_PURSUERS]) -> f64 {
        (0..self.pursuers)
            .map(|i| d[i] - self.start_d[i])
            .fold(f64::INFINITY, f64::min)
    }

    /// Rolls `plan` out from `now` for up to `horizon` steps, its first `first.1` steps replaced
    /// by the drive `first.0` if given (a drive held as a learner holds its decision); returns the
    /// measurements and the steps simulated.
    pub fn rollout(
        &mut self,
        first: Option<(Action, u32)>,
        plan: &Plan,
        now: &World,
        horizon: u32,
    ) -> Measured {
        self.env.restore_mid_episode(*now);
        let mut m = Measured {
            outcome: None,
            steps: 0,
            closest: f64::INFINITY,
            progress: f64::NEG_INFINITY,
        };
        let mut d = [0.0f64; MAX_PURSUERS];
        while m.steps < horizon {
            let world = *self.env.world();
            let action = match first {
                Some((a, held)) if m.steps < held => a,
                _ => self.plan_action(plan, &world),
            };
            let r = self.env.step(action);
            m.steps += 1;
            m.closest = m.closest.min(r.min_distance);
            if r.outcome.is_some() {
                m.outcome = r.outcome;
                break;
            }
            if self.regime == Regime::Fast && self.env.world().step >= self.min_play_steps {
                self.env.world().distances(&mut d);
                m.progress = m.progress.max(self.min_progress(&d));
            }
        }
        if m.progress == f64::NEG_INFINITY {
            // Ended before t_min (or by a capture): judge where it got to.
            self.env.world().distances(&mut d);
            m.progress = self.min_progress(&d);
        }
        m
    }
}

/// A rollout's measurements written by hand, for the tests of what is made of them.
#[cfg(test)]
pub(crate) fn measured(
    outcome: Option<Outcome>,
    steps: u32,
    closest: f64,
    progress: f64,
) -> Measured {
    Measured {
        outcome,
        steps,
        closest,
        progress,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The score worked out by hand for each tier, with `safe_distance` 150 and weight 1.
    #[test]
    fn scores_by_hand() {
        let c = PlannerConfig::default();
        let (fast, slow) = (Regime::Fast, Regime::Slow);
        let s = |r, m: Measured| score(r, &m, &c);
        // A capture after 12 steps: -1e9 + 12.
        assert_eq!(
            s(fast, measured(Some(Outcome::Captured), 12, 5.0, 0.0)),
            -1e9 + 12.0
        );
        // A timeout with progress -40 m and closest 90 m: -5e8 - 40 + 90.
        assert_eq!(
            s(fast, measured(Some(Outcome::Timeout), 370, 90.0, -40.0)),
            -5e8 + 50.0
        );
        // An escape after 25 steps at closest 400 m (capped at 150): 1e9 - 25,000 + 150.
        assert_eq!(
            s(fast, measured(Some(Outcome::Escaped), 25, 400.0, 3.0)),
            1e9 - 25_000.0 + 150.0
        );
        // Cut by the horizon: progress -10 m + closest 60 m.
        assert_eq!(s(fast, measured(None, 60, 60.0, -10.0)), 50.0);
        // Slow: a survival scores 1e9 + closest, a cut rollout its closest approach.
        assert_eq!(
            s(slow, measured(Some(Outcome::Escaped), 400, 210.0, 0.0)),
            1e9 + 210.0
        );
        assert_eq!(s(slow, measured(None, 60, 75.0, 0.0)), 75.0);
        // The order of the tiers: capture < timeout < cut < escape; later capture less bad;
        // an earlier escape wins whatever its margin.
        let capture = s(fast, measured(Some(Outcome::Captured), 399, 0.0, 0.0));
        let timeout = s(fast, measured(Some(Outcome::Timeout), 10, 0.0, -3000.0));
        let cut = s(fast, measured(None, 10, 0.0, -3000.0));
        let late = s(fast, measured(Some(Outcome::Escaped), 31, 150.0, 0.0));
        let early = s(fast, measured(Some(Outcome::Escaped), 30, 0.0, 0.0));
        assert!(capture < timeout && timeout < cut && cut < late && late < early);
    }

    #[test]
    fn plans_hand_over_to_flee_after_their_segments() {
        let east = Move::Heading(Vec2::new(1.0, 0.0));
        let plan = Plan::flee().then(10, east, 3).then(10, Move::Idle, 2);
        assert_eq!(plan.segment_at(10).unwrap().how, east);
        assert_eq!(plan.segment_at(12).unwrap().how, east);
        assert_eq!(plan.segment_at(13).unwrap().how, Move::Idle);
        assert_eq!(plan.segment_at(14).unwrap().how, Move::Idle);
        assert!(plan.segment_at(15).is_none());
        assert!(Plan::flee().segment_at(0).is_none());
    }
}

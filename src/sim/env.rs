//! The game loop: reset from a seed, step with one evader action, report the reward breakdown.
//! A game is its scenario's [`Rules`] (`sim::rules`) and one [`GameState`]; how a state steps
//! under the rules is written here.
//!
//! Pure and seeded: the environment owns its RNG, does no I/O, and the same seed gives the same
//! episode bit for bit. A step allocates nothing.

use super::capture::nearest_swept_sq;
use super::dynamics::{Dynamics, PointMass};
use super::observation::ObservationSpec;
use super::pursuit::{Builtin, PursuitStrategy};
use super::reward::RewardBreakdown;
use super::robot::RobotWorld;
use super::rules::Rules;
use super::transition::Potentials;
use super::vec2::Vec2;
use super::world::{AgentState, Outcome, World};
use crate::scenario::{ActionFrame, PhaseWeights, Scenario, MAX_PURSUERS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The evader's five manoeuvres (eq. 20).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Action {
    /// E0: no drive.
    Idle = 0,
    /// E1: forward (+y in the world frame).
    Forward = 1,
    /// E2: backward (-y).
    Backward = 2,
    /// E3: left (-x).
    Left = 3,
    /// E4: right (+x).
    Right = 4,
}

impl Action {
    /// Size of the action set.
    pub const COUNT: usize = 5;
    pub const ALL: [Action; 5] = [
        Action::Idle,
        Action::Forward,
        Action::Backward,
        Action::Left,
        Action::Right,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    /// The action with this index; panics past [`Action::COUNT`].
    pub fn from_index(i: usize) -> Action {
        Action::ALL[i]
    }

    /// The unit drive this action commands, in the world frame, for an evader moving with `vel`.
    #[inline]
    pub fn drive(self, frame: ActionFrame, vel: Vec2) -> Vec2 {
        let (forward, left) = match frame {
            ActionFrame::World => (Vec2::new(0.0, 1.0), Vec2::new(-1.0, 0.0)),
            ActionFrame::Body => {
                // Forward is along the velocity; at rest the body faces +y.
                let f = if vel.norm() > 1e-9 {
                    vel.normalized_or_zero()
                } else {
                    Vec2::new(0.0, 1.0)
                };
                (f, f.perp())
            }
        };
        match self {
            Action::Idle => Vec2::ZERO,
            Action::Forward => forward,
            Action::Backward => -forward,
            Action::Left => left,
            Action::Right => -left,
        }
    }
}

/// What one step reports (Gymnasium's `(reward, terminated, info)`; the game itself never
/// truncates: a cut-off comes from outside, from a step budget or a wrapper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    pub reward: RewardBreakdown,
    /// Set on the step that ended the episode.
    pub outcome: Option<Outcome>,
    /// The task ended (captured, escaped, timeout): do not bootstrap.
    pub terminated: bool,
    /// The smallest evader-pursuer distance during this step (swept).
    pub min_distance: f64,
}

/// What one game changes from step to step (a robot game also has its rigid-body world).
#[derive(Debug, Clone, Copy)]
pub(crate) struct GameState {
    pub(super) world: World,
    pub(super) start_distances: [f64; MAX_PURSUERS],
    pub(super) potentials: Potentials,
    pub(super) weights: PhaseWeights,
    pub(super) outcome: Option<Outcome>,
    pub(super) closest: f64,
}

impl GameState {
    pub(crate) fn world(&self) -> &World {
        &self.world
    }

    pub(crate) fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    pub(crate) fn closest_approach(&self) -> f64 {
        self.closest
    }
}

impl<D: Dynamics> Rules<D> {
    /// A state at rest at the origin with the schedule's first-phase weights; reset it before use.
    pub(crate) fn placeholder_state(&self) -> GameState {
        GameState {
            world: World::new(
                AgentState::default(),
                &[AgentState::default(); MAX_PURSUERS][..self.scenario.pursuers],
            ),
            start_distances: [0.0; MAX_PURSUERS],
            potentials: Potentials::default(),
            weights: self.scenario.reward.schedule.first_weights(),
            outcome: None,
            closest: f64::INFINITY,
        }
    }

    /// [`Env::reset`] on `st` (and its robot world).
    pub(crate) fn reset(&self, st: &mut GameState, robots: Option<&mut RobotWorld>, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let l = self.scenario.arena.half_width;
        let min_sep = self.scenario.capture.min_start_separation;
        let uniform =
            |rng: &mut ChaCha8Rng| Vec2::new(rng.random_range(-l..=l), rng.random_range(-l..=l));
        let radius = robots.as_deref().map(RobotWorld::body_radius);
        let inside = |p: Vec2| match radius {
            Some(r) => Vec2::new(p.x.clamp(r - l, l - r), p.y.clamp(r - l, l - r)),
            None => p,
        };
        let mut evader = AgentState::new(inside(uniform(&mut rng)), Vec2::ZERO);
        let mut pursuers = [AgentState::default(); MAX_PURSUERS];
        let n = self.scenario.pursuers;
        for i in 0..n {
            // Rejection sampling; validation keeps min_sep < L, so a valid spot always exists.
            let pos = loop {
                let candidate = inside(uniform(&mut rng));
                let overlaps = radius.is_some_and(|r| {
                    pursuers[..i]
                        .iter()
                        .any(|q| q.pos.distance(candidate) <= 2.0 * r)
                });
                if candidate.distance(evader.pos) >= min_sep && !overlaps {
                    break candidate;
                }
            };
            pursuers[i] = AgentState::new(pos, Vec2::ZERO);
        }
        if radius.is_some() {
            let heading = |rng: &mut ChaCha8Rng| {
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
            };
            evader.heading = heading(&mut rng);
            for p in pursuers[..n].iter_mut() {
                p.heading = heading(&mut rng);
            }
        }
        self.set_world(st, robots, World::new(evader, &pursuers[..n]));
    }

    /// [`Env::set_world`] on `st`.
    pub(crate) fn set_world(
        &self,
        st: &mut GameState,
        robots: Option<&mut RobotWorld>,
        world: World,
    ) {
        self.put_world(st, robots, world);
        st.start_distances = st.potentials.distances;
        st.closest = st.world.nearest_distance();
    }

    /// [`Env::restore_mid_episode`] on `st`.
    pub(crate) fn restore_mid_episode(
        &self,
        st: &mut GameState,
        robots: Option<&mut RobotWorld>,
        world: World,
    ) {
        self.put_world(st, robots, world);
        st.closest = st.closest.min(st.world.nearest_distance());
    }

    /// Installs `world` as the current state with its potentials, the episode not yet ended.
    fn put_world(&self, st: &mut GameState, robots: Option<&mut RobotWorld>, world: World) {
        assert_eq!(
            world.pursuer_count(),
            self.scenario.pursuers,
            "pursuer count must match the scenario"
        );
        st.world = world;
        if let Some(robots) = robots {
            robots.load(&st.world);
        }
        st.potentials = self.potentials(&st.world.evader, st.world.pursuers());
        st.outcome = None;
    }

    /// [`Env::observe`] of `st`.
    pub(crate) fn observe(&self, st: &GameState, out: &mut [f32]) {
        // The distances of the current state are already cached with its potentials.
        self.observation.encode_scaled(
            &st.world,
            &st.potentials.distances,
            &st.start_distances,
            &self.scales,
            out,
        );
    }

    /// One step of `st` (see [`Env::step`] and [`Env::step_with_pursuers`]). The strategy is
    /// consulted only when `pursuers` is `None`.
    pub(crate) fn step<S: PursuitStrategy + ?Sized>(
        &self,
        st: &mut GameState,
        strategy: &mut S,
        robots: Option<&mut RobotWorld>,
        action: Action,
        pursuers: Option<&[Action]>,
    ) -> StepResult {
        match robots {
            Some(robots) => self.step_robots(st, strategy, robots, action, pursuers),
            None => {
                let mut drives = [Vec2::ZERO; MAX_PURSUERS + 1];
                self.decide(st, strategy, action, pursuers, &mut drives);
                self.advance(st, &drives)
            }
        }
    }

    /// The first half of a point-mass step: everyone's drive on the state s, the evader's first,
    /// then each pursuer's (from the strategy when `pursuers` is `None`). Nobody moves yet.
    pub(crate) fn decide<S: PursuitStrategy + ?Sized>(
        &self,
        st: &GameState,
        strategy: &mut S,
        action: Action,
        pursuers: Option<&[Action]>,
        drives: &mut [Vec2; MAX_PURSUERS + 1],
    ) {
        assert!(
            st.outcome.is_none(),
            "step after the episode ended; call reset first"
        );
        let n = st.world.pursuer_count();
        let frame = self.scenario.physics.action_frame;
        drives[0] = action.drive(frame, st.world.evader.vel);
        match pursuers {
            None => strategy.drives(&st.world, &self.ctx, &mut drives[1..=n]),
            Some(actions) => {
                for ((d, a), p) in drives[1..=n]
                    .iter_mut()
                    .zip(actions)
                    .zip(st.world.pursuers())
                {
                    *d = a.drive(frame, p.vel);
                }
            }
        }
    }

    /// The second half of a point-mass step: everyone moves under the `drives` [`Rules::decide`]
    /// chose on s, then the swept capture check, the outcome and the reward.
    pub(crate) fn advance(
        &self,
        st: &mut GameState,
        drives: &[Vec2; MAX_PURSUERS + 1],
    ) -> StepResult {
        let dt = self.scenario.time.dt;
        let l = self.scenario.arena.half_width;
        let n = st.world.pursuer_count();
        // The positions of s, for the swept check.
        let evader_before = st.world.evader.pos;
        let mut before = [Vec2::ZERO; MAX_PURSUERS];
        for (b, p) in before.iter_mut().zip(st.world.pursuers()) {
            *b = p.pos;
        }
        self.evader_body
            .advance(&mut st.world.evader, drives[0], dt, l);
        for (p, drive) in st.world.pursuers_mut().iter_mut().zip(&drives[1..=n]) {
            self.pursuer_body.advance(p, *drive, dt, l);
        }
        // Swept capture check over the step (eqs. 3-4).
        let after = st.world.pursuers().iter().map(|p| p.pos);
        let min_distance_sq = nearest_swept_sq(
            evader_before,
            st.world.evader.pos,
            before[..n].iter().copied().zip(after),
        );
        self.finish(st, min_distance_sq)
    }

    /// A robot step: everyone's desired velocity on s, then the rigid-body world moves them.
    fn step_robots<S: PursuitStrategy + ?Sized>(
        &self,
        st: &mut GameState,
        strategy: &mut S,
        robots: &mut RobotWorld,
        action: Action,
        pursuers: Option<&[Action]>,
    ) -> StepResult {
        assert!(
            st.outcome.is_none(),
            "step after the episode ended; call reset first"
        );
        let dt = self.scenario.time.dt;
        let l = self.scenario.arena.half_width;
        let n = st.world.pursuer_count();
        let frame = self.scenario.physics.action_frame;
        let evader_drive = action.drive(frame, st.world.evader.vel);
        // The evader's desired velocity is the one the point-mass game would reach after this
        // step under the same drive, so a point-mass policy drives a robot unchanged; pursuers
        // driven from outside are treated the same way.
        let mut desired = [Vec2::ZERO; MAX_PURSUERS + 1];
        let mut ghost = st.world.evader;
        self.evader_body.advance(&mut ghost, evader_drive, dt, l);
        desired[0] = ghost.vel;
        match pursuers {
            None => strategy.desired_velocities(&st.world, &self.ctx, &mut desired[1..=n]),
            Some(actions) => {
                for (k, (a, p)) in actions.iter().zip(st.world.pursuers()).enumerate() {
                    let mut ghost = *p;
                    self.pursuer_body
                        .advance(&mut ghost, a.drive(frame, p.vel), dt, l);
                    desired[k + 1] = ghost.vel;
                }
            }
        }
        let min_distance_sq = robots.step(&mut st.world, &desired[..=n]);
        self.finish(st, min_distance_sq)
    }

    /// After everyone moved: the clock, the closest approach, the potentials of s', the outcome
    /// and the reward.
    fn finish(&self, st: &mut GameState, min_distance_sq: f64) -> StepResult {
        let clock = self.tick(&mut st.world.step, &mut st.world.time);
        let world = &st.world;
        let t = self.transition(
            &world.evader,
            world.pursuers(),
            &st.start_distances,
            &st.potentials,
            min_distance_sq,
            &mut st.closest,
            clock,
        );
        let outcome = t.ends.outcome();
        st.potentials = t.after;
        st.outcome = outcome;
        StepResult {
            reward: RewardBreakdown::new(&t.terms, &st.weights), // eq. 31
            outcome,
            terminated: outcome.is_some(),
            min_distance: t.min_distance,
        }
    }
}

/// One game of the scenario, generic over the agents' body (the point mass by default): the
/// scenario's [`Rules`] and one [`GameState`].
pub struct Env<D: Dynamics = PointMass> {
    rules: Rules<D>,
    strategy: Builtin,
    state: GameState,
    /// Robot scenarios: the rigid-body world that moves everyone instead of `D`.
    robots: Option<RobotWorld>,
}

impl Env<PointMass> {
    /// A game of the checked `scenario` with point-mass agents, in the start state of seed 0. The
    /// reward uses the schedule's first-phase weights until [`Env::set_weights`] says otherwise.
    pub fn new(scenario: &Scenario) -> Self {
        Env::from_rules(Rules::point_mass(scenario))
    }
}

impl<D: Dynamics> Env<D> {
    /// A game with the given bodies for the evader and the pursuers.
    pub fn with_bodies(scenario: &Scenario, evader_body: D, pursuer_body: D) -> Self {
        Env::from_rules(Rules::new(scenario, evader_body, pursuer_body))
    }

    fn from_rules(rules: Rules<D>) -> Self {
        let mut env = Env {
            strategy: Builtin::new(rules.scenario.strategy),
            state: rules.placeholder_state(),
            robots: rules.robot_world(),
            rules,
        };
        env.reset(0);
        env
    }

    pub fn scenario(&self) -> &Scenario {
        &self.rules.scenario
    }

    pub fn world(&self) -> &World {
        &self.state.world
    }

    /// Robot scenarios: the rigid-body world (body radius, drive limits).
    pub fn robots(&self) -> Option<&RobotWorld> {
        self.robots.as_ref()
    }

    /// The outcome, once the episode has ended.
    pub fn outcome(&self) -> Option<Outcome> {
        self.state.outcome
    }

    pub fn is_done(&self) -> bool {
        self.state.outcome.is_some()
    }

    /// The smallest evader-pursuer distance so far this episode (swept over steps).
    pub fn closest_approach(&self) -> f64 {
        self.state.closest
    }

    /// Length of the observation vector.
    pub fn observation_size(&self) -> usize {
        self.rules
            .observation
            .size(self.state.world.pursuer_count())
    }

    pub fn observation_spec(&self) -> &ObservationSpec {
        &self.rules.observation
    }

    /// The weights the reward uses from now on (the schedule's current phase).
    pub fn set_weights(&mut self, weights: PhaseWeights) {
        self.state.weights = weights;
    }

    pub fn weights(&self) -> PhaseWeights {
        self.state.weights
    }

    /// Starts a new episode from `seed`: positions uniform in the arena with every pursuer at least
    /// the minimum start separation from the evader, everyone at rest. Robots are then moved
    /// inside the walls by their radius, and get uniform headings drawn after the positions; a
    /// pursuer that would overlap an earlier one is drawn again.
    pub fn reset(&mut self, seed: u64) {
        self.rules
            .reset(&mut self.state, self.robots.as_mut(), seed);
    }

    /// Puts the game in a given state (time included) and clears the episode's bookkeeping; the
    /// start distances of the fast-regime rule are taken from this state.
    pub fn set_world(&mut self, world: World) {
        self.rules
            .set_world(&mut self.state, self.robots.as_mut(), world);
    }

    /// Puts back a mid-episode state saved from this same episode (after [`Env::reset`] with its
    /// seed): the start distances of the fast-regime rule are kept from that reset.
    pub fn restore_mid_episode(&mut self, world: World) {
        self.rules
            .restore_mid_episode(&mut self.state, self.robots.as_mut(), world);
    }

    /// Writes the current observation into `out` (length [`Env::observation_size`]).
    pub fn observe(&self, out: &mut [f32]) {
        self.rules.observe(&self.state, out);
    }

    /// Advances the game one step with the evader's `action`. Panics if the episode has ended.
    pub fn step(&mut self, action: Action) -> StepResult {
        self.rules.step(
            &mut self.state,
            &mut self.strategy,
            self.robots.as_mut(),
            action,
            None,
        )
    }

    /// Advances the game one step with the evader's `action` and each pursuer's drive chosen from
    /// outside (one of the same five, in the scenario's action frame, scaled by the pursuers'
    /// thrust) instead of the scenario's pursuit strategy. `pursuers` has one action per pursuer.
    /// The reward is still the evader's. Panics if the episode has ended.
    pub fn step_with_pursuers(&mut self, action: Action, pursuers: &[Action]) -> StepResult {
        assert_eq!(
            pursuers.len(),
            self.state.world.pursuer_count(),
            "one action per pursuer"
        );
        self.rules.step(
            &mut self.state,
            &mut self.strategy,
            self.robots.as_mut(),
            action,
            Some(pursuers),
        )
    }

    /// Writes pursuer `i`'s observation into `out` (length [`Env::pursuer_observation_size`]):
    /// the relative layout seen from that pursuer (see [`ObservationSpec::encode_pursuer`]).
    pub fn observe_pursuer(&self, i: usize, out: &mut [f32]) {
        self.rules
            .observation
            .encode_pursuer(&self.state.world, i, out);
    }

    /// Length of a pursuer's observation vector.
    pub fn pursuer_observation_size(&self) -> usize {
        self.rules
            .observation
            .pursuer_size(self.state.world.pursuer_count())
    }
}

//! The game loop: reset from a seed, step with one evader action, report the reward breakdown.
//! A game is its scenario's [`Rules`] (`sim::rules`, where a state steps under them) and one
//! [`GameState`].
//!
//! Pure and seeded: the environment owns its RNG, does no I/O, and the same seed gives the same
//! episode bit for bit. A step allocates nothing.

use super::dynamics::{Dynamics, PointMass};
pub(crate) use super::game::GameState;
pub use super::game::{Action, StepResult};
use super::observation::ObservationSpec;
use super::pursuit::Builtin;
use super::robot::RobotWorld;
use super::rules::Rules;
use super::world::{Outcome, World};
use crate::scenario::{PhaseWeights, Scenario};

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

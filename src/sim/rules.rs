//! The rules of one scenario's games: what they share and never change while playing. How a game
//! steps under them is `sim::env` (one game) and `sim::block` (a block of games); what a step
//! computes once everyone has moved, `sim::transition`.

use super::dynamics::{Dynamics, PointMass};
use super::observation::{ObservationScales, ObservationSpec};
use super::pursuit::PursuitContext;
use super::robot::RobotWorld;
use crate::scenario::{DynamicsKind, Scenario};

/// What every game of one scenario shares and never changes while playing: the scenario, the
/// bodies, the strategy's context, the observation spec and the constants derived from them. An
/// [`Env`](super::Env) is one of these and one [`GameState`](super::env::GameState); the batched
/// core (`sim::batch`) keeps one of these for all its games.
pub(crate) struct Rules<D: Dynamics = PointMass> {
    pub(super) scenario: Scenario,
    pub(super) evader_body: D,
    pub(super) pursuer_body: D,
    pub(super) ctx: PursuitContext,
    pub(super) observation: ObservationSpec,
    pub(super) scales: ObservationScales,
    pub(super) horizon_steps: u32,
    pub(super) min_play_steps: u32,
    /// d of eq. 31 ([`Scenario::bias`]).
    pub(super) bias: f64,
    /// n v_e,max dt, the denominator of r_m.
    pub(super) mobility_scale: f64,
}

impl Rules<PointMass> {
    /// The rules of the checked `scenario` with point-mass agents.
    pub(crate) fn point_mass(scenario: &Scenario) -> Self {
        let p = &scenario.physics;
        let drag_per_mass = p.drag / p.mass;
        let evader = PointMass {
            drive_accel: p.evader_thrust_ratio * p.gravity,
            drag_per_mass,
            max_speed: p.evader_max_speed,
        };
        let pursuer = PointMass {
            drive_accel: p.pursuer_thrust_ratio * p.gravity,
            drag_per_mass,
            max_speed: p.pursuer_max_speed,
        };
        Rules::new(scenario, evader, pursuer)
    }
}

impl<D: Dynamics> Rules<D> {
    pub(crate) fn new(scenario: &Scenario, evader_body: D, pursuer_body: D) -> Self {
        let ctx = PursuitContext::new(
            scenario.arena.half_width,
            scenario.time.dt,
            scenario.capture.radius,
            &evader_body,
            &pursuer_body,
        );
        let observation = ObservationSpec {
            layout: scenario.observation.layout,
            time_aware: scenario.observation.time_aware,
            start_margin: scenario.observation.start_margin,
            half_width: scenario.arena.half_width,
            evader_max_speed: evader_body.max_speed(),
            pursuer_max_speed: pursuer_body.max_speed(),
            horizon: scenario.time.horizon,
        };
        Rules {
            horizon_steps: scenario.horizon_steps(),
            min_play_steps: (scenario.time.min_play / scenario.time.dt).ceil() as u32,
            bias: scenario.bias(),
            mobility_scale: scenario.pursuers as f64 * evader_body.max_speed() * scenario.time.dt,
            scenario: scenario.clone(),
            evader_body,
            pursuer_body,
            ctx,
            scales: observation.scales(),
            observation,
        }
    }

    pub(crate) fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    pub(crate) fn observation_size(&self) -> usize {
        self.observation.size(self.scenario.pursuers)
    }

    /// The robot world a game of these rules needs, if any.
    pub(crate) fn robot_world(&self) -> Option<RobotWorld> {
        (self.scenario.physics.dynamics == DynamicsKind::DiffDrive)
            .then(|| RobotWorld::new(&self.scenario))
    }
}

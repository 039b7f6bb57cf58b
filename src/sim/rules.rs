//! The rules of one scenario's games: what they share and never change while playing, and every
//! method of them: how one game's state resets, is observed and steps under them (the state is
//! `sim::game`'s [`GameState`]; a block of games steps in `sim::block`), and what a step computes
//! once everyone has moved, written once for one game and for a block (the types of
//! `sim::transition`).

use super::capture::nearest_swept_sq;
use super::dynamics::{Dynamics, PointMass};
use super::game::{Action, GameState, StepResult};
use super::num::{Cond, Real};
use super::observation::{ObservationScales, ObservationSpec};
use super::pursuit::{PursuitContext, PursuitStrategy};
use super::reward::{
    centre_of, position_potential_inside, sparse_term, surround_term, surrounded,
    velocity_potential_inside, RewardBreakdown, Terms,
};
use super::robot::RobotWorld;
use super::transition::{Clock, Ends, Potentials, Transition};
use super::vec2::Vec2;
use super::world::{AgentState, Kinematics, World};
use crate::scenario::{DynamicsKind, Regime, Scenario, Shaping, MAX_PURSUERS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What every game of one scenario shares and never changes while playing: the scenario, the
/// bodies, the strategy's context, the observation spec and the constants derived from them. An
/// [`Env`](super::Env) is one of these and one [`GameState`](super::game::GameState); the batched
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

impl<D: Dynamics> Rules<D> {
    /// One game's clock: one more step of dt.
    #[inline(always)]
    pub(crate) fn tick(&self, step: &mut u32, time: &mut f64) -> Clock<f64> {
        *step += 1;
        *time = *step as f64 * self.scenario.time.dt;
        Clock {
            reached_horizon: *step >= self.horizon_steps,
            played_enough: *step >= self.min_play_steps,
            steps_left: self.horizon_steps.saturating_sub(*step) as f64,
        }
    }

    /// The step from s, whose potentials are `before`, to s' where `evader` and `pursuers` now
    /// are, their smallest distance during the step being the root of `min_distance_sq`;
    /// `closest` is the episode's closest approach so far.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn transition<A: Kinematics>(
        &self,
        evader: &A,
        pursuers: &[A],
        start_distances: &[A::N; MAX_PURSUERS],
        before: &Potentials<A::N>,
        min_distance_sq: A::N,
        closest: &mut A::N,
        clock: Clock<A::N>,
    ) -> Transition<A::N> {
        let min_distance = min_distance_sq.sqrt();
        *closest = closest.min(min_distance);
        let after = self.potentials(evader, pursuers);
        let ends = self.ends(
            min_distance,
            &after,
            start_distances,
            pursuers.len(),
            &clock,
        );
        let terms = self.terms(before, &after, &ends, clock.steps_left, evader, pursuers);
        Transition {
            min_distance,
            after,
            ends,
            terms,
        }
    }

    /// The potentials of the state where `evader` and `pursuers` are.
    #[inline(always)]
    pub(crate) fn potentials<A: Kinematics>(&self, evader: &A, pursuers: &[A]) -> Potentials<A::N> {
        let r = &self.scenario.reward;
        let capture_radius = self.scenario.capture.radius;
        let zero = A::N::splat(0.0);
        let (e_pos, e_vel) = (evader.pos(), evader.vel());
        let mut pot = Potentials {
            position: zero,
            velocity: zero,
            centre_distance: zero,
            distances: [zero; MAX_PURSUERS],
        };
        for (d, p) in pot.distances.iter_mut().zip(pursuers) {
            let offset = e_pos - p.pos();
            let rho = offset.norm();
            *d = rho;
            // Both potentials vanish outside rho_0 (eqs. 22, 24); far from the evader, the
            // common case, there is nothing to add.
            let inside = rho.le(A::N::splat(r.influence_radius));
            if !inside.any() {
                continue;
            }
            let u_g =
                position_potential_inside(rho, r.influence_radius, r.position_gain, capture_radius);
            pot.position = A::N::select(inside, pot.position + u_g, pot.position);
            let u_v = velocity_potential_inside(offset, rho, p.vel() - e_vel, r.velocity_gain);
            pot.velocity = A::N::select(inside, pot.velocity + u_v, pot.velocity);
        }
        let centre = centre_of(pursuers.iter().map(|p| p.pos()), pursuers.len()); // eq. 27
        pot.centre_distance = e_pos.distance(centre);
        pot
    }

    /// Captured when a pursuer came within the capture radius during the step (eq. 3); else the
    /// regime's end: slow, escaped at T; fast, escaped once past t_min and farther from every
    /// pursuer than at the start, timed out at T.
    #[inline(always)]
    fn ends<N: Real>(
        &self,
        min_distance: N,
        after: &Potentials<N>,
        start_distances: &[N; MAX_PURSUERS],
        n: usize,
        clock: &Clock<N>,
    ) -> Ends<N::Mask> {
        let captured = min_distance.le(N::splat(self.scenario.capture.radius));
        let never = N::Mask::splat(false);
        match self.scenario.regime {
            Regime::Slow => Ends {
                captured,
                escaped: !captured & clock.reached_horizon,
                timeout: never,
            },
            Regime::Fast => {
                let mut farther = N::Mask::splat(true);
                for (now, start) in after.distances[..n].iter().zip(start_distances) {
                    farther = farther & now.gt(*start);
                }
                let escaped = !captured & clock.played_enough & farther;
                Ends {
                    captured,
                    escaped,
                    timeout: !captured & !escaped & clock.reached_horizon,
                }
            }
        }
    }

    /// Every reward term of eqs. 21-30 for the step from potentials `before` (s) to `after` (s'),
    /// where `evader` and `pursuers` now are.
    #[inline(always)]
    fn terms<A: Kinematics>(
        &self,
        before: &Potentials<A::N>,
        after: &Potentials<A::N>,
        ends: &Ends<<A::N as Real>::Mask>,
        steps_left: A::N,
        evader: &A,
        pursuers: &[A],
    ) -> Terms<A::N> {
        let r = &self.scenario.reward;
        let n = pursuers.len();
        let ended = ends.ended();
        let (r_g, r_v) = match r.shaping {
            // eqs. 23, 26: r = -sum_i (U^i(s') - U^i(s))
            Shaping::Difference => (
                -(after.position - before.position),
                -(after.velocity - before.velocity),
            ),
            // gamma Phi(s') - Phi(s) with Phi = -U, and Phi = 0 once the episode has ended.
            Shaping::PotentialBased => {
                let gamma = A::N::select(ended, A::N::splat(0.0), A::N::splat(r.shaping_discount));
                (
                    -(gamma * after.position - before.position),
                    -(gamma * after.velocity - before.velocity),
                )
            }
        };
        let r_c = sparse_term::<A::N>(ends.escaped, ended, r.fail_penalty, r.success_bonus); // eq. 21
        let r_ce = after.centre_distance - before.centre_distance; // eq. 28
        let inside_box = surrounded(evader.pos(), pursuers.iter().map(|p| p.pos())); // eq. 29
        let r_su = surround_term::<A::N>(inside_box, r.surround_weight); // eq. 30
        let r_m = if self.scenario.regime == Regime::Fast {
            // The mean opening speed over v_e,max: sum_i (rho_i(s') - rho_i(s)) / (n v_e,max dt).
            let mut opening = A::N::splat(0.0);
            for (now, then) in after.distances[..n].iter().zip(&before.distances) {
                opening = opening + (*now - *then);
            }
            opening / A::N::splat(self.mobility_scale)
        } else {
            A::N::splat(0.0)
        };
        // d of eq. 31; with `escape_keeps_bias` an escape also pays d for each step it leaves
        // before T: lingering m more steps then escaping earns at most m d of bias, which the
        // earlier escape is paid anyway, so escaping sooner is never worth less (docs/game.md).
        let d = A::N::splat(self.bias);
        let bias = if r.escape_keeps_bias {
            A::N::select(ends.escaped, d + d * steps_left, d)
        } else {
            d
        };
        Terms {
            r_g,
            r_v,
            r_c,
            r_ce,
            r_su,
            r_m,
            bias,
        }
    }
}

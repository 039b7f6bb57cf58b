//! What a step does once everyone has moved, written once for one game (`f64`, [`Rules::step`])
//! and for a block of games (`F64s`, `sim::block`): the potentials of s' (eqs. 22-28), how the
//! episode ends (eq. 3 and the regime's rule) and the reward terms (eqs. 21-30).

use super::dynamics::Dynamics;
use super::num::{Cond, Real};
use super::reward::{
    centre_of, position_potential_inside, sparse_term, surround_term, surrounded,
    velocity_potential_inside, Terms,
};
use super::rules::Rules;
use super::world::{Kinematics, Outcome};
use crate::scenario::{Regime, Shaping, MAX_PURSUERS};

/// Potentials of one state in every game of `N`, cached so each step computes them once (for s').
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Potentials<N = f64> {
    /// sum_i U_g^i (eq. 22).
    pub(crate) position: N,
    /// sum_i U_v^i (eq. 24).
    pub(crate) velocity: N,
    /// rho(g_e, g_ce) (eqs. 27-28).
    pub(crate) centre_distance: N,
    /// rho_i for each pursuer.
    pub(crate) distances: [N; MAX_PURSUERS],
}

/// How a step ended each game's episode, if it did: at most one holds in a game.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ends<M> {
    pub(crate) captured: M,
    pub(crate) escaped: M,
    pub(crate) timeout: M,
}

impl<M: Cond> Ends<M> {
    #[inline(always)]
    pub(crate) fn ended(&self) -> M {
        self.captured | self.escaped | self.timeout
    }
}

impl Ends<bool> {
    /// One game's end as an [`Outcome`].
    #[inline(always)]
    pub(crate) fn outcome(self) -> Option<Outcome> {
        if self.captured {
            Some(Outcome::Captured)
        } else if self.escaped {
            Some(Outcome::Escaped)
        } else if self.timeout {
            Some(Outcome::Timeout)
        } else {
            None
        }
    }
}

/// Where each game's clock stands after a step ([`Rules::tick`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Clock<N: Real> {
    /// The horizon T is reached.
    pub(crate) reached_horizon: N::Mask,
    /// The fast regime's minimum play t_min is reached.
    pub(crate) played_enough: N::Mask,
    /// Steps left before T after this one.
    pub(crate) steps_left: N,
}

/// Everything a step computes after the move, in every game of `N`.
pub(crate) struct Transition<N: Real> {
    /// The smallest evader-pursuer distance during the step (swept).
    pub(crate) min_distance: N,
    /// The potentials of s'.
    pub(crate) after: Potentials<N>,
    pub(crate) ends: Ends<N::Mask>,
    pub(crate) terms: Terms<N>,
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

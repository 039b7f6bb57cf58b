//! What a step computes once everyone has moved, in every game of `N` (`f64` for one game, `F64s`
//! for a block): the potentials of s' (eqs. 22-28), how the episode ends (eq. 3 and the regime's
//! rule) and the reward terms (eqs. 21-30). [`Rules::transition`](super::rules::Rules::transition) computes
//! them, written once for both.

use super::num::{Cond, Real};
use super::reward::Terms;
use super::world::Outcome;
use crate::scenario::MAX_PURSUERS;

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

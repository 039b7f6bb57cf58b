//! The evader's reward (eqs. 21-31): each term as a pure function and the per-step breakdown. The
//! dense-to-sparse schedule that picks the weights (contribution iii) is a training concern and
//! lives with the trainer ([`crate::learn::train::schedule`]).

use super::num::Real;
use super::vec2::{Vec2, V2};
use crate::scenario::PhaseWeights;
use serde::Serialize;

/// One step's reward, every term before weighting, the weights and the total (eq. 31).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RewardBreakdown {
    /// r_g = -sum_i dU_g^i, the position-potential term (eq. 23; eq. 31's r_a).
    pub r_g: f64,
    /// r_v = -sum_i dU_v^i, the velocity-potential term (eq. 26).
    pub r_v: f64,
    /// r_c in {-c_1, +c_2, 0}, the sparse term (eq. 21).
    pub r_c: f64,
    /// r_ce = d rho(g_e, g_ce), the pursuit-centre term (eq. 28).
    pub r_ce: f64,
    /// r_su in {-w, +w}, the surrounded term (eq. 30).
    pub r_su: f64,
    /// r_m: fast-regime mobility, mean opening speed from the pursuers over v_e,max (in [-2, 2]-ish).
    pub r_m: f64,
    /// d, the bias (eq. 31); on an escaping step with `reward.escape_keeps_bias`, d for this step
    /// and each one left before T.
    pub bias: f64,
    /// theta_1..theta_5 used for this step.
    pub theta: [f64; 5],
    /// Weight of r_m used for this step.
    pub mobility_weight: f64,
    /// r = theta . (r_g, r_v, r_c, r_ce, r_su) + mobility_weight * r_m + d.
    pub total: f64,
}

impl RewardBreakdown {
    /// One step's breakdown from its terms and the weights it is totalled with.
    #[inline]
    pub(crate) fn new(terms: &Terms<f64>, weights: &PhaseWeights) -> RewardBreakdown {
        RewardBreakdown {
            r_g: terms.r_g,
            r_v: terms.r_v,
            r_c: terms.r_c,
            r_ce: terms.r_ce,
            r_su: terms.r_su,
            r_m: terms.r_m,
            bias: terms.bias,
            theta: weights.theta,
            mobility_weight: weights.mobility,
            total: terms.total(weights),
        }
    }

    /// Weighted sum of the terms (eq. 31, plus the mobility term).
    pub fn weighted_total(&self) -> f64 {
        let terms = Terms {
            r_g: self.r_g,
            r_v: self.r_v,
            r_c: self.r_c,
            r_ce: self.r_ce,
            r_su: self.r_su,
            r_m: self.r_m,
            bias: self.bias,
        };
        let weights = PhaseWeights {
            theta: self.theta,
            mobility: self.mobility_weight,
        };
        terms.total(&weights)
    }
}

/// One step's reward terms before weighting and its bias (see [`RewardBreakdown`]), in every
/// game of `N`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Terms<N> {
    pub r_g: N,
    pub r_v: N,
    pub r_c: N,
    pub r_ce: N,
    pub r_su: N,
    pub r_m: N,
    pub bias: N,
}

impl<N: Real> Terms<N> {
    /// eq. 31 plus the mobility term: d + w_m r_m + theta . (r_g, r_v, r_c, r_ce, r_su).
    #[inline(always)]
    pub(crate) fn total(&self, weights: &PhaseWeights) -> N {
        let terms = [self.r_g, self.r_v, self.r_c, self.r_ce, self.r_su];
        let mut total = self.bias + N::splat(weights.mobility) * self.r_m;
        for (t, w) in terms.iter().zip(weights.theta) {
            total = total + *t * N::splat(w);
        }
        total
    }
}

/// U_g for one pursuer inside rho_0 (eq. 22), in every game of `N`: `delta (1/rho - 1/rho_0)`, rho
/// clamped below at the capture radius so the potential stays finite.
#[inline(always)]
pub(crate) fn position_potential_inside<N: Real>(
    rho: N,
    influence_radius: f64,
    gain: f64,
    capture_radius: f64,
) -> N {
    let rho = rho.max(N::splat(capture_radius));
    N::splat(gain) * (N::splat(1.0) / rho - N::splat(1.0 / influence_radius))
}

/// U_v inside rho_0 from the offset `g_e - g_p`, its length `rho` and `v_re = v_p - v_e`, in
/// every game of `N`: `|v_re| cos(theta_re) = (g_e - g_p).(v_p - v_e) / |g_e - g_p|` (eqs.
/// 24-25), which is 0 when |v_re| = 0 without a division by it.
#[inline(always)]
pub(crate) fn velocity_potential_inside<N: Real>(
    offset: V2<N>,
    rho: N,
    v_re: V2<N>,
    gain: f64,
) -> N {
    let zero = N::splat(0.0);
    N::select(rho.eq(zero), zero, N::splat(gain) * offset.dot(v_re) / rho)
}

/// The mean of `n` positions (eq. 27's g_ce, the pursuit centre), in every game of `N`.
#[inline(always)]
pub(crate) fn centre_of<N: Real>(positions: impl Iterator<Item = V2<N>>, n: usize) -> V2<N> {
    let mut sum = V2::splat(Vec2::ZERO);
    for p in positions {
        sum += p;
    }
    sum / N::splat(n as f64)
}

/// Whether the evader lies inside the axis-aligned box of the pursuers' `positions` (eq. 29), in
/// every game of `N`.
#[inline(always)]
pub(crate) fn surrounded<N: Real>(
    evader: V2<N>,
    positions: impl Iterator<Item = V2<N>>,
) -> N::Mask {
    let mut lo = V2::<N>::splat(Vec2::new(f64::MAX, f64::MAX));
    let mut hi = V2::<N>::splat(Vec2::new(f64::MIN, f64::MIN));
    for p in positions {
        lo.x = lo.x.min(p.x);
        lo.y = lo.y.min(p.y);
        hi.x = hi.x.max(p.x);
        hi.y = hi.y.max(p.y);
    }
    lo.x.le(evader.x) & evader.x.le(hi.x) & lo.y.le(evader.y) & evader.y.le(hi.y)
}

/// r_su (eq. 30) in every game of `N`: -w when surrounded, +w otherwise.
#[inline(always)]
pub(crate) fn surround_term<N: Real>(surrounded: N::Mask, weight: f64) -> N {
    N::select(surrounded, N::splat(-weight), N::splat(weight))
}

/// r_c (eq. 21) in every game of `N`: -c_1 on failure, +c_2 on success, 0 while the episode goes
/// on, from whether the episode `ended` and whether that end was a success (`escaped`): captured
/// and timed out are failures.
#[inline(always)]
pub(crate) fn sparse_term<N: Real>(
    escaped: N::Mask,
    ended: N::Mask,
    fail_penalty: f64,
    success_bonus: f64,
) -> N {
    let zero = N::splat(0.0);
    N::select(
        escaped,
        N::splat(success_bonus),
        N::select(ended, N::splat(-fail_penalty), zero),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::world::{AgentState, Outcome};

    // The scalar forms of the terms for one pursuer or one game, through the functions the game
    // uses, to check those against values computed by hand.

    /// U_g for one pursuer (eq. 22): `delta (1/rho - 1/rho_0)` inside rho_0, else 0; rho clamped
    /// below at the capture radius so the potential stays finite.
    fn position_potential(rho: f64, influence_radius: f64, gain: f64, capture_radius: f64) -> f64 {
        if rho <= influence_radius {
            position_potential_inside(rho, influence_radius, gain, capture_radius)
        } else {
            0.0
        }
    }

    /// U_v for one pursuer (eqs. 24-25): `beta |v_re| cos(theta_re)` inside rho_0, with
    /// `v_re = v_p - v_e` and
    /// `cos(theta_re) = (g_e - g_p).(v_p - v_e) / (|g_e - g_p| |v_p - v_e|)`, taken as 0 where
    /// either length is 0. Positive when the pursuer closes in.
    fn velocity_potential(
        evader: &AgentState,
        pursuer: &AgentState,
        influence_radius: f64,
        gain: f64,
    ) -> f64 {
        let offset = evader.pos - pursuer.pos;
        let rho = offset.norm();
        if rho > influence_radius {
            return 0.0;
        }
        velocity_potential_inside(offset, rho, pursuer.vel - evader.vel, gain)
    }

    /// g_ce, the mean pursuer position (eq. 27).
    fn pursuit_centre(pursuers: &[AgentState]) -> Vec2 {
        centre_of(pursuers.iter().map(|p| p.pos), pursuers.len())
    }

    /// Whether the evader lies inside the axis-aligned box of the pursuers' positions (eq. 29).
    fn is_surrounded(evader: Vec2, pursuers: &[AgentState]) -> bool {
        surrounded(evader, pursuers.iter().map(|p| p.pos))
    }

    /// r_c (eq. 21): -c_1 on failure, +c_2 on success, 0 while the episode goes on.
    fn sparse_reward(outcome: Option<Outcome>, fail_penalty: f64, success_bonus: f64) -> f64 {
        let escaped = outcome == Some(Outcome::Escaped);
        sparse_term(escaped, outcome.is_some(), fail_penalty, success_bonus)
    }

    fn agent(x: f64, y: f64, vx: f64, vy: f64) -> AgentState {
        AgentState::new(Vec2::new(x, y), Vec2::new(vx, vy))
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    #[test]
    fn position_potential_inside_outside_and_clamped() {
        // eq. 22 with delta = 20, rho_0 = 200: at rho = 100, 20 (1/100 - 1/200) = 0.1.
        close(position_potential(100.0, 200.0, 20.0, 20.0), 0.1);
        // On the boundary it is exactly 0, and outside it is 0.
        close(position_potential(200.0, 200.0, 20.0, 20.0), 0.0);
        close(position_potential(250.0, 200.0, 20.0, 20.0), 0.0);
        // Below the capture radius the distance is clamped at c = 20: 20 (1/20 - 1/200) = 0.9.
        close(position_potential(5.0, 200.0, 20.0, 20.0), 0.9);
    }

    #[test]
    fn velocity_potential_closing_opening_and_zero_relative_speed() {
        // Pursuer 100 m west of the evader flying east at 10 m/s, evader at rest: the pursuer
        // closes head-on, cos = 1, |v_re| = 10, U_v = beta * 10 = 0.2 with beta = 0.02.
        let e = agent(0.0, 0.0, 0.0, 0.0);
        let p = agent(-100.0, 0.0, 10.0, 0.0);
        close(velocity_potential(&e, &p, 200.0, 0.02), 0.2);
        // Flying away: cos = -1.
        let away = agent(-100.0, 0.0, -10.0, 0.0);
        close(velocity_potential(&e, &away, 200.0, 0.02), -0.2);
        // Perpendicular 3-4-5 case: offset (100, 0) from p to e, v_re = (6, 8): cos = 0.6,
        // |v_re| = 10.
        let slant = agent(-100.0, 0.0, 6.0, 8.0);
        close(
            velocity_potential(&e, &slant, 200.0, 0.02),
            0.02 * 10.0 * 0.6,
        );
        // |v_re| = 0: same velocity, the potential is 0 rather than NaN.
        let same = agent(-100.0, 0.0, 3.0, 4.0);
        let moving_e = agent(0.0, 0.0, 3.0, 4.0);
        close(velocity_potential(&moving_e, &same, 200.0, 0.02), 0.0);
        // Outside rho_0: 0.
        let far = agent(-300.0, 0.0, 10.0, 0.0);
        close(velocity_potential(&e, &far, 200.0, 0.02), 0.0);
    }

    #[test]
    fn centre_surrounded_and_sparse_terms() {
        let ps = [
            agent(-10.0, -10.0, 0.0, 0.0),
            agent(10.0, -10.0, 0.0, 0.0),
            agent(0.0, 20.0, 0.0, 0.0),
        ];
        let c = pursuit_centre(&ps);
        close(c.x, 0.0);
        close(c.y, 0.0);
        // eq. 29: inside the pursuers' box [-10, 10] x [-10, 20].
        assert!(is_surrounded(Vec2::new(0.0, 0.0), &ps));
        assert!(
            is_surrounded(Vec2::new(10.0, 20.0), &ps),
            "the box is closed"
        );
        assert!(!is_surrounded(Vec2::new(11.0, 0.0), &ps));
        assert!(!is_surrounded(Vec2::new(0.0, -10.5), &ps));
        // eq. 21
        close(sparse_reward(Some(Outcome::Captured), 10.0, 7.0), -10.0);
        close(sparse_reward(Some(Outcome::Timeout), 10.0, 7.0), -10.0);
        close(sparse_reward(Some(Outcome::Escaped), 10.0, 7.0), 7.0);
        close(sparse_reward(None, 10.0, 7.0), 0.0);
    }

    /// eq. 30: -w when surrounded, +w otherwise.
    #[test]
    fn surround_term_is_minus_w_when_surrounded() {
        assert_eq!(surround_term::<f64>(true, 0.1), -0.1);
        assert_eq!(surround_term::<f64>(false, 0.1), 0.1);
    }
}

//! The swept capture check (eqs. 3-4 over a whole step).
//!
//! Both agents move along straight segments during a step, so their offset moves along a segment too;
//! its closest approach to zero is the step's minimum distance. A fast pursuer therefore cannot jump
//! through the evader between two samples.

use super::num::Real;
use super::vec2::{Vec2, V2};

/// The smallest distance between two agents over a step, from their offsets (pursuer minus evader)
/// before (`r0`) and after (`r1`) the step, with linear motion in between.
pub fn swept_min_distance(r0: Vec2, r1: Vec2) -> f64 {
    swept_sq(r0, r1).sqrt()
}

/// The square of [`swept_min_distance`] in every game of `N`: the offset `r0 + tau (r1 - r0)`
/// nearest to zero, tau clamped to the step; `r0` itself when the offset did not move. The game
/// takes the minimum over pursuers first, so it needs one square root per step instead of one per
/// pursuer.
#[inline(always)]
pub(crate) fn swept_sq<N: Real>(r0: V2<N>, r1: V2<N>) -> N {
    let d = r1 - r0;
    let len_sq = d.norm_sq();
    let tau = (-r0.dot(d) / len_sq).clamp(0.0, 1.0);
    N::select(
        len_sq.eq(N::splat(0.0)),
        r0.norm_sq(),
        (r0 + d * tau).norm_sq(),
    )
}

/// The squared smallest evader-pursuer distance over a step (eqs. 3-4) from the evader's
/// positions before and after it and each pursuer's `(before, after)`.
#[inline(always)]
pub(crate) fn nearest_swept_sq<N: Real>(
    evader_before: V2<N>,
    evader_after: V2<N>,
    pursuers: impl Iterator<Item = (V2<N>, V2<N>)>,
) -> N {
    let mut nearest = N::splat(f64::INFINITY);
    for (before, after) in pursuers {
        nearest = nearest.min(swept_sq(before - evader_before, after - evader_after));
    }
    nearest
}

//! The swept capture check (eqs. 3-4 over a whole step).
//!
//! Both agents move along straight segments during a step, so their offset moves along a segment too;
//! its closest approach to zero is the step's minimum distance. A fast pursuer therefore cannot jump
//! through the evader between two samples.

use super::vec2::Vec2;

/// The smallest distance between two agents over a step, from their offsets (pursuer minus evader)
/// before (`r0`) and after (`r1`) the step, with linear motion in between.
pub fn swept_min_distance(r0: Vec2, r1: Vec2) -> f64 {
    swept_min_distance_sq(r0, r1).sqrt()
}

/// The square of [`swept_min_distance`]: the game takes the minimum over pursuers first, so it
/// needs one square root per step instead of one per pursuer.
pub fn swept_min_distance_sq(r0: Vec2, r1: Vec2) -> f64 {
    let d = r1 - r0;
    let len_sq = d.norm_sq();
    if len_sq == 0.0 {
        return r0.norm_sq();
    }
    let tau = (-r0.dot(d) / len_sq).clamp(0.0, 1.0);
    (r0 + d * tau).norm_sq()
}

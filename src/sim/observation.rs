//! The observation vector a learner sees (eqs. 17-19), in one of two layouts, optionally time-aware.

use super::vec2::Vec2;
use super::world::World;
use crate::scenario::{ObservationLayout, MAX_PURSUERS};

/// What the encoder needs besides the world: scales for normalisation.
#[derive(Debug, Clone, Copy)]
pub struct ObservationSpec {
    pub layout: ObservationLayout,
    pub time_aware: bool,
    /// Append each pursuer's distance margin over its start distance.
    pub start_margin: bool,
    /// L: positions are divided by it.
    pub half_width: f64,
    pub evader_max_speed: f64,
    pub pursuer_max_speed: f64,
    /// T: the time feature is 1 - t/T.
    pub horizon: f64,
}

impl ObservationSpec {
    /// Length of the vector for `n` pursuers.
    pub fn size(&self, n: usize) -> usize {
        let base = match self.layout {
            ObservationLayout::Paper => 4 * (n + 1),
            ObservationLayout::Relative => 6 + 4 * n,
        };
        base + usize::from(self.time_aware) + if self.start_margin { n } else { 0 }
    }

    /// Writes the observation of `world` into `out` (exactly [`ObservationSpec::size`] long).
    /// Every value lies in [-1, 1]. With `start_margin`, the world is taken as its own start.
    pub fn encode(&self, world: &World, out: &mut [f32]) {
        let mut distances = [0.0f64; MAX_PURSUERS];
        world.distances(&mut distances);
        self.encode_with_distances(world, &distances, &distances, out);
    }

    /// [`ObservationSpec::encode`] with the evader-pursuer distances, now and at the episode's
    /// start, already known.
    pub fn encode_with_distances(
        &self,
        world: &World,
        distances: &[f64; MAX_PURSUERS],
        start_distances: &[f64; MAX_PURSUERS],
        out: &mut [f32],
    ) {
        // Multiplying by reciprocals: a step encodes about twenty numbers, and divisions would
        // dominate the cost. The rounding difference vanishes in the conversion to f32.
        let l = self.half_width;
        let inv_l = 1.0 / l;
        let inv_width = 0.5 * inv_l;
        let inv_ve = 1.0 / self.evader_max_speed;
        let e = &world.evader;
        let mut k = 0;
        let mut put = |v: f64| {
            out[k] = v as f32;
            k += 1;
        };
        // The pursuers in the layout's order: by index (eq. 19), or nearest first (relative).
        let n = world.pursuer_count();
        let mut order = [0usize; MAX_PURSUERS];
        for (i, o) in order[..n].iter_mut().enumerate() {
            *o = i;
        }
        if self.layout == ObservationLayout::Relative {
            // Nearest first, ties by index, so the layout does not depend on pursuer numbering:
            // an insertion sort, the fastest for at most eight entries.
            for i in 0..n {
                let mut j = i;
                while j > 0 && distances[order[j - 1]] > distances[i] {
                    order[j] = order[j - 1];
                    j -= 1;
                }
                order[j] = i;
            }
        }
        match self.layout {
            ObservationLayout::Paper => {
                // eqs. 17-19: [x_e, y_e, v_ex, v_ey, then each pursuer's], normalised.
                let inv_vp = 1.0 / self.pursuer_max_speed;
                put(e.pos.x * inv_l);
                put(e.pos.y * inv_l);
                put(e.vel.x * inv_ve);
                put(e.vel.y * inv_ve);
                for p in world.pursuers() {
                    put(p.pos.x * inv_l);
                    put(p.pos.y * inv_l);
                    put(p.vel.x * inv_vp);
                    put(p.vel.y * inv_vp);
                }
            }
            ObservationLayout::Relative => {
                put(e.vel.x * inv_ve);
                put(e.vel.y * inv_ve);
                // Distances to the east, west, north and south walls, over the arena width.
                put((l - e.pos.x) * inv_width);
                put((e.pos.x + l) * inv_width);
                put((l - e.pos.y) * inv_width);
                put((e.pos.y + l) * inv_width);
                let pursuers = world.pursuers();
                let inv_rel_speed = 1.0 / (self.evader_max_speed + self.pursuer_max_speed);
                for &i in &order[..n] {
                    let p = &pursuers[i];
                    let dp: Vec2 = p.pos - e.pos;
                    let dv: Vec2 = p.vel - e.vel;
                    put(dp.x * inv_width);
                    put(dp.y * inv_width);
                    put(dv.x * inv_rel_speed);
                    put(dv.y * inv_rel_speed);
                }
            }
        }
        if self.start_margin {
            for &i in &order[..n] {
                put(((distances[i] - start_distances[i]) * inv_width).clamp(-1.0, 1.0));
            }
        }
        // Time stays last, where the Q-table's grid reads it.
        if self.time_aware {
            put((1.0 - world.time / self.horizon).clamp(0.0, 1.0));
        }
    }
}

//! The observation vector a learner sees (eqs. 17-19), in one of two layouts, optionally time-aware.

use super::vec2::Vec2;
use super::world::World;
use crate::scenario::{ObservationLayout, MAX_PURSUERS};

/// What the encoder needs besides the world: scales for normalisation.
#[derive(Debug, Clone, Copy)]
pub struct ObservationSpec {
    pub layout: ObservationLayout,
    pub time_aware: bool,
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
        base + usize::from(self.time_aware)
    }

    /// Writes the observation of `world` into `out` (exactly [`ObservationSpec::size`] long).
    /// Every value lies in [-1, 1].
    pub fn encode(&self, world: &World, out: &mut [f32]) {
        let l = self.half_width;
        let e = &world.evader;
        let mut k = 0;
        let mut put = |v: f64| {
            out[k] = v as f32;
            k += 1;
        };
        match self.layout {
            ObservationLayout::Paper => {
                // eq. 17-19: [x_e, y_e, v_ex, v_ey, then each pursuer's], normalised.
                put(e.pos.x / l);
                put(e.pos.y / l);
                put(e.vel.x / self.evader_max_speed);
                put(e.vel.y / self.evader_max_speed);
                for p in world.pursuers() {
                    put(p.pos.x / l);
                    put(p.pos.y / l);
                    put(p.vel.x / self.pursuer_max_speed);
                    put(p.vel.y / self.pursuer_max_speed);
                }
            }
            ObservationLayout::Relative => {
                put(e.vel.x / self.evader_max_speed);
                put(e.vel.y / self.evader_max_speed);
                // Distances to the east, west, north and south walls, over the arena width.
                put((l - e.pos.x) / (2.0 * l));
                put((e.pos.x + l) / (2.0 * l));
                put((l - e.pos.y) / (2.0 * l));
                put((e.pos.y + l) / (2.0 * l));
                let pursuers = world.pursuers();
                let mut order = [0usize; MAX_PURSUERS];
                let mut dist = [0.0f64; MAX_PURSUERS];
                for (i, p) in pursuers.iter().enumerate() {
                    order[i] = i;
                    dist[i] = p.pos.distance(e.pos);
                }
                // Nearest first, ties by index, so the layout does not depend on pursuer numbering.
                order[..pursuers.len()]
                    .sort_unstable_by(|&a, &b| dist[a].total_cmp(&dist[b]).then(a.cmp(&b)));
                let rel_speed = self.evader_max_speed + self.pursuer_max_speed;
                for &i in &order[..pursuers.len()] {
                    let p = &pursuers[i];
                    let dp: Vec2 = p.pos - e.pos;
                    let dv: Vec2 = p.vel - e.vel;
                    put(dp.x / (2.0 * l));
                    put(dp.y / (2.0 * l));
                    put(dv.x / rel_speed);
                    put(dv.y / rel_speed);
                }
            }
        }
        if self.time_aware {
            put((1.0 - world.time / self.horizon).clamp(0.0, 1.0));
        }
    }
}

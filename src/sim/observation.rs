//! The observation vector a learner sees (eqs. 17-19), in one of two layouts, optionally time-aware.

use super::num::Real;
use super::vec2::{Vec2, V2};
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

/// An [`ObservationSpec`]'s normalising reciprocals: 1/L, 1/(2L), 1/v_e,max, 1/v_p,max and
/// 1/(v_e,max + v_p,max).
#[derive(Debug, Clone, Copy)]
pub struct ObservationScales {
    pub inv_l: f64,
    pub inv_width: f64,
    pub inv_ve: f64,
    pub inv_vp: f64,
    pub inv_rel_speed: f64,
}

impl ObservationSpec {
    /// Length of the vector for `n` pursuers.
    pub fn size(&self, n: usize) -> usize {
        crate::scenario::observation_length(self.layout, self.time_aware, self.start_margin, n)
    }

    /// Writes the observation of `world` into `out` (exactly [`ObservationSpec::size`] long).
    /// Every value lies in [-1, 1]. With `start_margin`, the world is taken as its own start.
    pub fn encode(&self, world: &World, out: &mut [f32]) {
        let mut distances = [0.0f64; MAX_PURSUERS];
        world.distances(&mut distances);
        self.encode_with_distances(world, &distances, &distances, out);
    }

    /// The reciprocals the encoder multiplies by, for [`ObservationSpec::encode_scaled`].
    pub fn scales(&self) -> ObservationScales {
        // Multiplying by reciprocals: a step encodes about twenty numbers, and divisions would
        // dominate the cost. The rounding difference vanishes in the conversion to f32.
        let inv_l = 1.0 / self.half_width;
        ObservationScales {
            inv_l,
            inv_width: 0.5 * inv_l,
            inv_ve: 1.0 / self.evader_max_speed,
            inv_vp: 1.0 / self.pursuer_max_speed,
            inv_rel_speed: 1.0 / (self.evader_max_speed + self.pursuer_max_speed),
        }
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
        self.encode_scaled(world, distances, start_distances, &self.scales(), out);
    }

    /// [`ObservationSpec::encode_with_distances`] with this spec's [`ObservationSpec::scales`]
    /// computed once beforehand (the same numbers, so the same observation).
    pub fn encode_scaled(
        &self,
        world: &World,
        distances: &[f64; MAX_PURSUERS],
        start_distances: &[f64; MAX_PURSUERS],
        scales: &ObservationScales,
        out: &mut [f32],
    ) {
        let e = &world.evader;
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
        // Written a section at a time, so each section's length is checked once rather than
        // every entry's index: the encoder runs on every step of a lone game.
        let (head, head_len) = self.evader_entries(scales, e.pos, e.vel);
        let (head_out, rest) = out.split_at_mut(head_len);
        put_all(head_out, &head[..head_len]);
        let (pursuers_out, rest) = rest.split_at_mut(4 * n);
        let pursuers = world.pursuers();
        for (slots, &i) in pursuers_out.chunks_exact_mut(4).zip(&order[..n]) {
            let p = &pursuers[i];
            put_all(
                slots,
                &self.pursuer_entries(scales, p.pos, p.vel, e.pos, e.vel),
            );
        }
        let rest = if self.start_margin {
            let (margins, rest) = rest.split_at_mut(n);
            for (slot, &i) in margins.iter_mut().zip(&order[..n]) {
                *slot = margin_entry(scales, distances[i], start_distances[i]) as f32;
            }
            rest
        } else {
            rest
        };
        // Time stays last, where the Q-table's grid reads it.
        if self.time_aware {
            rest[0] = self.time_entry(world.time) as f32;
        }
    }

    /// The evader's entries, in every game of `N`, and how many of the six the layout has:
    /// its position / L and velocity / v_e,max (eqs. 17-18), or, relative, its velocity and its
    /// distances to the east, west, north and south walls over the arena width.
    #[inline(always)]
    pub(crate) fn evader_entries<N: Real>(
        &self,
        scales: &ObservationScales,
        pos: V2<N>,
        vel: V2<N>,
    ) -> ([N; 6], usize) {
        let l = N::splat(self.half_width);
        let (inv_l, inv_ve) = (N::splat(scales.inv_l), N::splat(scales.inv_ve));
        let inv_width = N::splat(scales.inv_width);
        match self.layout {
            ObservationLayout::Paper => {
                let z = N::splat(0.0);
                let head = [
                    pos.x * inv_l,
                    pos.y * inv_l,
                    vel.x * inv_ve,
                    vel.y * inv_ve,
                    z,
                    z,
                ];
                (head, 4)
            }
            ObservationLayout::Relative => {
                let head = [
                    vel.x * inv_ve,
                    vel.y * inv_ve,
                    (l - pos.x) * inv_width,
                    (pos.x + l) * inv_width,
                    (l - pos.y) * inv_width,
                    (pos.y + l) * inv_width,
                ];
                (head, 6)
            }
        }
    }

    /// One pursuer's four entries, in every game of `N`: its position / L and velocity /
    /// v_p,max (eq. 19), or, relative, its offset from the evader / 2L and relative velocity /
    /// (v_e,max + v_p,max).
    #[inline(always)]
    pub(crate) fn pursuer_entries<N: Real>(
        &self,
        scales: &ObservationScales,
        pos: V2<N>,
        vel: V2<N>,
        evader_pos: V2<N>,
        evader_vel: V2<N>,
    ) -> [N; 4] {
        match self.layout {
            ObservationLayout::Paper => {
                let (inv_l, inv_vp) = (N::splat(scales.inv_l), N::splat(scales.inv_vp));
                [pos.x * inv_l, pos.y * inv_l, vel.x * inv_vp, vel.y * inv_vp]
            }
            ObservationLayout::Relative => {
                let inv_width = N::splat(scales.inv_width);
                let inv_rel = N::splat(scales.inv_rel_speed);
                let dp = pos - evader_pos;
                let dv = vel - evader_vel;
                [
                    dp.x * inv_width,
                    dp.y * inv_width,
                    dv.x * inv_rel,
                    dv.y * inv_rel,
                ]
            }
        }
    }

    /// The time feature 1 - t/T at time `time`, in every game of `N`.
    #[inline(always)]
    pub(crate) fn time_entry<N: Real>(&self, time: N) -> N {
        (N::splat(1.0) - time / N::splat(self.horizon)).clamp(0.0, 1.0)
    }

    /// Length of a pursuer's observation for `n` pursuers: 6 + 4n, plus one when time-aware.
    pub fn pursuer_size(&self, n: usize) -> usize {
        6 + 4 * n + usize::from(self.time_aware)
    }

    /// Pursuer `me`'s observation, the relative layout from its side: its own velocity / v_p,max,
    /// its four wall distances / 2L, the evader's relative position / 2L and velocity /
    /// (v_e,max + v_p,max), then each other pursuer's relative position / 2L and velocity /
    /// 2 v_p,max, nearest first; the remaining horizon fraction last when time-aware. Every entry
    /// lies in [-1, 1]. (The start-margin entries are the evader's alone.)
    pub fn encode_pursuer(&self, world: &World, me: usize, out: &mut [f32]) {
        let l = self.half_width;
        let inv_width = 0.5 / l;
        let inv_vp = 1.0 / self.pursuer_max_speed;
        let pursuers = world.pursuers();
        let n = pursuers.len();
        let p = &pursuers[me];
        let mut k = 0;
        let mut put = |v: f64| {
            out[k] = v as f32;
            k += 1;
        };
        put(p.vel.x * inv_vp);
        put(p.vel.y * inv_vp);
        put((l - p.pos.x) * inv_width);
        put((p.pos.x + l) * inv_width);
        put((l - p.pos.y) * inv_width);
        put((p.pos.y + l) * inv_width);
        let e = &world.evader;
        let de: Vec2 = e.pos - p.pos;
        let dve: Vec2 = e.vel - p.vel;
        let inv_rel = 1.0 / (self.evader_max_speed + self.pursuer_max_speed);
        put(de.x * inv_width);
        put(de.y * inv_width);
        put(dve.x * inv_rel);
        put(dve.y * inv_rel);
        // The others by distance from `me`, nearest first (insertion sort, no allocation; ties
        // keep index order).
        let mut order = [0usize; MAX_PURSUERS];
        let mut dist = [0.0f64; MAX_PURSUERS];
        let mut m = 0;
        for (i, q) in pursuers.iter().enumerate() {
            if i == me {
                continue;
            }
            let d = q.pos.distance(p.pos);
            let mut j = m;
            while j > 0 && dist[j - 1] > d {
                order[j] = order[j - 1];
                dist[j] = dist[j - 1];
                j -= 1;
            }
            order[j] = i;
            dist[j] = d;
            m += 1;
        }
        let inv_pp = 0.5 * inv_vp;
        for &i in &order[..m] {
            let q = &pursuers[i];
            let dp: Vec2 = q.pos - p.pos;
            let dv: Vec2 = q.vel - p.vel;
            put(dp.x * inv_width);
            put(dp.y * inv_width);
            put(dv.x * inv_pp);
            put(dv.y * inv_pp);
        }
        debug_assert_eq!(m, n - 1);
        if self.time_aware {
            put((1.0 - world.time / self.horizon).clamp(0.0, 1.0));
        }
    }
}

/// `values` into `slots`, as f32 (the two have one length).
#[inline(always)]
fn put_all(slots: &mut [f32], values: &[f64]) {
    for (slot, &v) in slots.iter_mut().zip(values) {
        *slot = v as f32;
    }
}

/// A pursuer's start-margin entry, in every game of `N`: how much farther it is than at the
/// episode's start (`distance` against `start`), over the arena width, within [-1, 1].
#[inline(always)]
pub(crate) fn margin_entry<N: Real>(scales: &ObservationScales, distance: N, start: N) -> N {
    ((distance - start) * N::splat(scales.inv_width)).clamp(-1.0, 1.0)
}

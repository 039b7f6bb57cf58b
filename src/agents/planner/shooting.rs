//! The cross-entropy search over open-loop plans ([`ShootingConfig`]): one held heading per block
//! of `segment_steps` decisions, blocks aligned to the episode's steps, to the horizon.

use super::config::{ShootingConfig, MAX_SEGMENTS};
use super::rollout::{Move, Plan};
use super::search::Search;
use crate::sim::seeds::mix64;
use crate::sim::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// Angles of one sampled plan, one per block.
type Angles = [f64; MAX_SEGMENTS];

/// The sampling distribution and the buffers of one round, allocated once.
pub(crate) struct Shooting {
    mean: Angles,
    spread: Angles,
    samples: Vec<Angles>,
    /// (score, sample index) of the round, sorted best first.
    ranked: Vec<(f64, usize)>,
}

/// `a` wrapped into (-pi, pi].
fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

/// A standard normal draw (Box-Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

impl Shooting {
    pub fn new(c: &ShootingConfig) -> Shooting {
        Shooting {
            mean: [0.0; MAX_SEGMENTS],
            spread: [0.0; MAX_SEGMENTS],
            samples: vec![[0.0; MAX_SEGMENTS]; c.population as usize],
            ranked: vec![(0.0, 0); c.population as usize],
        }
    }

    /// Searches until `s` is done. The mean starts on `warm` (the committed plan, so the search
    /// refines it) where it holds a heading, and on `flee`'s heading now elsewhere; the draws
    /// depend only on the config's seed and the decision's step.
    pub fn search(&mut self, s: &mut Search<'_>, c: &ShootingConfig, warm: Option<&Plan>) {
        let now = s.now.step;
        let len = c.segment_steps;
        let end = now
            .saturating_add(s.horizon())
            .min(s.sim.last_step)
            .max(now + 1);
        let first_block = now / len;
        let blocks = ((end - 1) / len + 1 - first_block).min(MAX_SEGMENTS as u32) as usize;
        let flee = s.sim.flee_heading(&s.now).angle();
        for b in 0..blocks {
            let at = (first_block + b as u32) * len;
            self.mean[b] = match warm.and_then(|p| p.segment_at(at.max(now))) {
                Some(seg) => match seg.how {
                    Move::Heading(h) => h.angle(),
                    Move::Idle => flee,
                },
                None => flee,
            };
            self.spread[b] = c.initial_spread;
        }
        let plan_of = |angles: &Angles| {
            let mut plan = Plan::flee();
            for (b, &a) in angles[..blocks].iter().enumerate() {
                // The first block runs from now to its aligned end.
                let steps = if b == 0 {
                    (first_block + 1) * len - now
                } else {
                    len
                };
                plan = plan.then(now, Move::Heading(Vec2::from_angle(a)), steps);
            }
            plan
        };
        let mut rng = ChaCha8Rng::seed_from_u64(mix64(c.seed ^ mix64(u64::from(now))));
        let elites = c.elites as usize;
        while !s.done() {
            if s.consider(plan_of(&self.mean)).is_none() {
                return;
            }
            let mut drawn = 0;
            for (p, sample) in self.samples.iter_mut().enumerate() {
                let fit = self.mean.iter().zip(&self.spread);
                for (angle, (mean, spread)) in sample[..blocks].iter_mut().zip(fit) {
                    *angle = mean + spread * normal(&mut rng);
                }
                match s.consider(plan_of(sample)) {
                    Some(scored) => self.ranked[p] = (scored.score, p),
                    None => break,
                }
                drawn += 1;
            }
            if drawn < elites.max(1) {
                return;
            }
            let ranked = &mut self.ranked[..drawn];
            // Ties keep the earlier draw, so the refit is a function of the draws alone.
            ranked.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            for b in 0..blocks {
                // Circular mean and spread of the elites' headings in this block.
                let (mut sin, mut cos) = (0.0, 0.0);
                for &(_, p) in &ranked[..elites] {
                    sin += self.samples[p][b].sin();
                    cos += self.samples[p][b].cos();
                }
                let mean = sin.atan2(cos);
                let var = ranked[..elites]
                    .iter()
                    .map(|&(_, p)| wrap(self.samples[p][b] - mean).powi(2))
                    .sum::<f64>()
                    / elites as f64;
                self.mean[b] = mean;
                self.spread[b] = var.sqrt().max(c.min_spread);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_angles_in_the_half_open_circle() {
        assert_eq!(wrap(0.5), 0.5);
        assert!((wrap(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert_eq!(wrap(PI), PI);
    }

    #[test]
    fn normal_draws_have_unit_spread() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 20_000;
        let draws: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let mean = draws.iter().sum::<f64>() / n as f64;
        let var = draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}

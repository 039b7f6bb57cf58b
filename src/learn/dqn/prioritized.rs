//! Prioritized experience replay (Schaul et al. 2016, proportional variant).
//!
//! Transition `i` is replayed with probability `P(i) = p_i / sum_k p_k`, where `p_i =
//! (|delta_i| + epsilon)^alpha` from its last TD error `delta_i`, and a new transition enters at
//! the largest priority seen so far, so it is replayed at least once soon. The bias this puts on
//! eq. 14's expectation is undone by importance weights `w_i = (N P(i))^-beta`, divided by the
//! batch's largest so they only ever shrink a step; `beta` rises linearly from `beta_start` to 1.
//!
//! In this game almost every transition is an uneventful step, and the few that carry a capture
//! are what the value has to learn from; uniform replay draws them as rarely as they happen.
//!
//! The priorities live in a sum tree: setting one and drawing one are `O(log capacity)`, and
//! neither allocates.

use crate::learn::linear::LinearSchedule;
use rand::Rng;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Settings of prioritized replay (`[dqn.prioritized]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PrioritizedConfig {
    /// alpha: how strongly priorities skew sampling (0: uniform).
    pub alpha: f32,
    /// beta at the start of training; it rises linearly to 1.
    pub beta_start: f32,
    /// Env steps over which beta reaches 1.
    pub beta_steps: u64,
    /// epsilon added to |delta| so no transition is never replayed.
    pub epsilon: f32,
}

impl Default for PrioritizedConfig {
    fn default() -> Self {
        // Schaul et al.'s proportional-variant values.
        PrioritizedConfig {
            alpha: 0.6,
            beta_start: 0.4,
            beta_steps: 1_000_000,
            epsilon: 1e-3,
        }
    }
}

impl PrioritizedConfig {
    /// The first setting that cannot work, as `(key, message)`; the key is the one under `dqn`.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if !(self.alpha.is_finite() && (0.0..=1.0).contains(&self.alpha)) {
            return Some((
                "prioritized.alpha",
                format!("must be in [0, 1], got {}", self.alpha),
            ));
        }
        if !(self.beta_start.is_finite() && (0.0..=1.0).contains(&self.beta_start)) {
            return Some((
                "prioritized.beta_start",
                format!("must be in [0, 1], got {}", self.beta_start),
            ));
        }
        if self.beta_steps == 0 {
            return Some(("prioritized.beta_steps", "must be >= 1, got 0".into()));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return Some((
                "prioritized.epsilon",
                format!("must be > 0, got {}", self.epsilon),
            ));
        }
        None
    }

    /// beta after `env_steps` steps.
    pub fn beta(&self, env_steps: u64) -> f64 {
        LinearSchedule::new(f64::from(self.beta_start), 1.0, self.beta_steps)
            .interpolated(env_steps)
    }

    /// The priority of a transition whose TD error is `delta`.
    pub fn priority(&self, delta: f32) -> f64 {
        (f64::from(delta.abs()) + f64::from(self.epsilon)).powf(f64::from(self.alpha))
    }
}

/// A complete binary tree over `capacity` leaves whose inner nodes hold the sums of their
/// children: node 1 is the root, node `k`'s children are `2k` and `2k + 1`, leaf `i` is node
/// `leaves + i`.
#[derive(Debug, Clone, PartialEq)]
pub struct SumTree {
    capacity: usize,
    /// Leaf count: `capacity` rounded up to a power of two.
    leaves: usize,
    nodes: Vec<f64>,
}

impl SumTree {
    /// A tree of `capacity` zero priorities. All storage is allocated here.
    ///
    /// # Panics
    /// If `capacity` is zero.
    pub fn new(capacity: usize) -> SumTree {
        assert!(capacity > 0, "a sum tree needs at least one leaf");
        let leaves = capacity.next_power_of_two();
        SumTree {
            capacity,
            leaves,
            nodes: vec![0.0; 2 * leaves],
        }
    }

    /// Number of leaves in use.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Sum of every priority.
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    /// Priority of leaf `i`.
    pub fn get(&self, i: usize) -> f64 {
        self.nodes[self.leaves + i]
    }

    /// Sets leaf `i` to `priority` and recomputes its ancestors from their children (sums are
    /// recomputed, never adjusted by differences, so rounding cannot drift).
    ///
    /// # Panics
    /// If `i` is out of range or `priority` is negative or not finite.
    pub fn set(&mut self, i: usize, priority: f64) {
        assert!(i < self.capacity, "leaf {i} of {}", self.capacity);
        assert!(
            priority.is_finite() && priority >= 0.0,
            "priority {priority}"
        );
        let mut k = self.leaves + i;
        self.nodes[k] = priority;
        while k > 1 {
            k /= 2;
            self.nodes[k] = self.nodes[2 * k] + self.nodes[2 * k + 1];
        }
    }

    /// The leaf where the running sum of priorities, left to right, passes `mass` (in
    /// `[0, total)`): leaf `i` is found for a `mass` uniform in `[0, total)` with probability
    /// `p_i / total`. A leaf of priority zero is never returned while the total is positive.
    pub fn find(&self, mut mass: f64) -> usize {
        let mut k = 1;
        while k < self.leaves {
            let left = self.nodes[2 * k];
            if mass < left || self.nodes[2 * k + 1] <= 0.0 {
                k *= 2;
            } else {
                mass -= left;
                k = 2 * k + 1;
            }
        }
        (k - self.leaves).min(self.capacity - 1)
    }
}

impl Serialize for SumTree {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.nodes[self.leaves..self.leaves + self.capacity].serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for SumTree {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let priorities = Vec::<f64>::deserialize(deserializer)?;
        if priorities.is_empty() {
            return Err(serde::de::Error::custom("sum tree with no leaves"));
        }
        if let Some(bad) = priorities.iter().find(|p| !(p.is_finite() && **p >= 0.0)) {
            return Err(serde::de::Error::custom(format!(
                "sum tree priority {bad} is not a finite non-negative number"
            )));
        }
        let mut tree = SumTree::new(priorities.len());
        for (i, p) in priorities.into_iter().enumerate() {
            tree.set(i, p);
        }
        Ok(tree)
    }
}

/// The learner's prioritized-replay state: the tree over the replay ring's slots and the largest
/// priority given so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Priorities {
    tree: SumTree,
    max_priority: f64,
}

impl Priorities {
    /// Priorities for a replay ring of `capacity` slots, all empty.
    pub fn new(capacity: usize) -> Priorities {
        Priorities {
            tree: SumTree::new(capacity),
            max_priority: 1.0,
        }
    }

    /// Number of slots.
    pub fn capacity(&self) -> usize {
        self.tree.capacity()
    }

    /// The priority of `slot`.
    pub fn get(&self, slot: usize) -> f64 {
        self.tree.get(slot)
    }

    /// A transition just written into `slot` gets the largest priority so far.
    pub fn on_push(&mut self, slot: usize) {
        self.tree.set(slot, self.max_priority);
    }

    /// A replayed transition's new priority from its TD error.
    pub fn update(&mut self, slot: usize, priority: f64) {
        self.max_priority = self.max_priority.max(priority);
        self.tree.set(slot, priority);
    }

    /// Draws `slots.len()` slots, one from each of as many equal slices of the total priority
    /// (stratified, as Schaul et al. sample), and writes each one's importance weight
    /// `(N P(i))^-beta / max_j w_j`, where `N` is `filled`, the number of filled slots.
    ///
    /// # Panics
    /// If the lengths differ or nothing has a priority.
    pub fn sample(
        &self,
        rng: &mut impl Rng,
        filled: usize,
        beta: f64,
        slots: &mut [usize],
        weights: &mut [f32],
    ) {
        assert_eq!(slots.len(), weights.len(), "one weight per slot");
        let total = self.tree.total();
        assert!(total > 0.0, "no priorities to sample from");
        let segment = total / slots.len() as f64;
        let mut largest = 0.0f64;
        for (j, slot) in slots.iter_mut().enumerate() {
            let mass = segment * (j as f64 + rng.random::<f64>());
            *slot = self.tree.find(mass.min(total * (1.0 - f64::EPSILON)));
            let probability = self.tree.get(*slot) / total;
            let w = (filled as f64 * probability).powf(-beta);
            weights[j] = w as f32;
            largest = largest.max(w);
        }
        for w in weights.iter_mut() {
            *w = (f64::from(*w) / largest) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn sums_and_lookups_by_hand() {
        // Five leaves in an eight-leaf tree: [1, 2, 3, 0, 4], total 10.
        let mut tree = SumTree::new(5);
        for (i, p) in [1.0, 2.0, 3.0, 0.0, 4.0].into_iter().enumerate() {
            tree.set(i, p);
        }
        assert_eq!(tree.total(), 10.0);
        // Running sums 1, 3, 6, 6, 10: mass 0.5 -> 0, 1 -> 1, 2.99 -> 1, 3 -> 2, 6 -> 4 (the zero
        // leaf 3 is skipped), 9.99 -> 4.
        for (mass, leaf) in [(0.5, 0), (1.0, 1), (2.99, 1), (3.0, 2), (6.0, 4), (9.99, 4)] {
            assert_eq!(tree.find(mass), leaf, "mass {mass}");
        }
        tree.set(4, 0.5);
        assert_eq!(tree.total(), 6.5);
        assert_eq!(tree.find(6.4), 4);
    }

    #[test]
    fn sampling_frequencies_follow_priorities() {
        let mut pr = Priorities::new(4);
        for (slot, p) in [1.0, 3.0, 0.0, 6.0].into_iter().enumerate() {
            pr.update(slot, p);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut slots, mut weights) = ([0usize; 10], [0f32; 10]);
        let mut counts = [0usize; 4];
        for _ in 0..10_000 {
            pr.sample(&mut rng, 4, 1.0, &mut slots, &mut weights);
            for &s in &slots {
                counts[s] += 1;
            }
            // With beta = 1, w_i is proportional to 1 / p_i: the rarest drawn slot has weight 1.
            assert!(weights.iter().all(|w| *w > 0.0 && *w <= 1.0));
        }
        assert_eq!(counts[2], 0, "a zero priority is never drawn");
        let total = counts.iter().sum::<usize>() as f64;
        for (slot, want) in [(0, 0.1), (1, 0.3), (3, 0.6)] {
            let got = counts[slot] as f64 / total;
            assert!((got - want).abs() < 0.01, "slot {slot}: {got} vs {want}");
        }
    }

    #[test]
    fn importance_weights_by_hand() {
        // p = [1, 3], N = 2, beta = 1: w = 1 / (2 P) = [1, 1/3], normalised by the batch's max.
        let mut pr = Priorities::new(2);
        pr.update(0, 1.0);
        pr.update(1, 3.0);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // Two strata of mass 2 each: the first always lands on slot 0 or 1 by its draw, the
        // second (mass 2..4) always on slot 1.
        let (mut slots, mut weights) = ([0usize; 2], [0f32; 2]);
        for _ in 0..50 {
            pr.sample(&mut rng, 2, 1.0, &mut slots, &mut weights);
            assert_eq!(slots[1], 1);
            let expected = if slots[0] == 0 {
                [1.0, 1.0 / 3.0]
            } else {
                [1.0, 1.0]
            };
            for j in 0..2 {
                assert!((weights[j] - expected[j]).abs() < 1e-6, "{weights:?}");
            }
        }
    }

    #[test]
    fn the_tree_round_trips_and_refuses_bad_priorities() {
        let mut pr = Priorities::new(3);
        pr.on_push(0);
        pr.update(1, 2.5);
        let bytes = bincode::serialize(&pr).unwrap();
        let back: Priorities = bincode::deserialize(&bytes).unwrap();
        assert_eq!(back, pr);
        assert_eq!(back.tree.total(), 3.5);
        let bad = bincode::serialize(&vec![1.0f64, f64::NAN]).unwrap();
        assert!(bincode::deserialize::<SumTree>(&bad).is_err());
    }

    #[test]
    fn config_checks_name_the_key() {
        let c = PrioritizedConfig {
            alpha: 1.5,
            ..PrioritizedConfig::default()
        };
        assert_eq!(c.problem().unwrap().0, "prioritized.alpha");
        let c = PrioritizedConfig {
            beta_steps: 0,
            ..PrioritizedConfig::default()
        };
        assert_eq!(c.problem().unwrap().0, "prioritized.beta_steps");
        assert!(PrioritizedConfig::default().problem().is_none());
        // beta_start 0.4 rises by 0.6 over 1M steps: 0.7 halfway.
        assert!((PrioritizedConfig::default().beta(500_000) - 0.7).abs() < 1e-7);
    }
}

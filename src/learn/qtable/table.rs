//! The tabular core: Q(s, a) for discrete states and the five actions, and the eq. 13 update.
//!
//! Nothing here knows about the pursuit game: states are plain indices, so the rule can be checked
//! on any small task whose answer is known (the tests use a gridworld with a trap).

use crate::sim::Action;
use rand::{Rng, RngCore};

/// Actions per state: the evader's five manoeuvres (eq. 20).
pub const ACTIONS: usize = Action::COUNT;

/// Q(s, a) for `states` states, stored densely row by row (`state * ACTIONS + action`), with a
/// count of updates per entry.
#[derive(Debug, Clone, PartialEq)]
pub struct QValues {
    states: usize,
    values: Vec<f32>,
    visits: Vec<u32>,
    /// States with at least one updated entry, kept current so coverage costs nothing to read.
    visited_states: usize,
}

/// The two numbers of eq. 13 besides the transition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateRule {
    /// The paper's update rate epsilon (we say learning rate, keeping epsilon for exploration).
    pub learning_rate: f32,
    /// omega: the discount factor.
    pub discount: f32,
}

/// What one eq. 13 update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// delta = target - Q(s, a), before the update.
    pub td_error: f32,
    /// Q(s, a) after the update.
    pub value: f32,
}

impl QValues {
    /// A table of zeros for `states` states.
    pub fn new(states: usize) -> Self {
        QValues {
            states,
            values: vec![0.0; states * ACTIONS],
            visits: vec![0; states * ACTIONS],
            visited_states: 0,
        }
    }

    /// A table from saved parts; `None` unless both hold `ACTIONS` entries per state.
    pub fn from_parts(states: usize, values: Vec<f32>, visits: Vec<u32>) -> Option<Self> {
        if values.len() != states * ACTIONS || visits.len() != states * ACTIONS {
            return None;
        }
        let visited_states = visits
            .chunks_exact(ACTIONS)
            .filter(|row| row.iter().any(|&v| v > 0))
            .count();
        Some(QValues {
            states,
            values,
            visits,
            visited_states,
        })
    }

    /// Whether every value is finite, as eq. 13 keeps them (a step of at most 1 towards a finite
    /// target); the error names the first entry that is not.
    pub fn check_finite(&self) -> Result<(), String> {
        match self.values.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(i) => Err(format!(
                "table value of state {}, action {} must be finite, got {}",
                i / ACTIONS,
                i % ACTIONS,
                self.values[i]
            )),
        }
    }

    pub fn state_count(&self) -> usize {
        self.states
    }

    /// All values, row-major: `values()[state * ACTIONS + action]`.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// Updates per entry, same indexing as [`QValues::values`].
    pub fn visits(&self) -> &[u32] {
        &self.visits
    }

    /// Q(s, .) for one state.
    pub fn row(&self, state: usize) -> &[f32] {
        &self.values[state * ACTIONS..(state + 1) * ACTIONS]
    }

    /// Q(s, a).
    pub fn get(&self, state: usize, action: usize) -> f32 {
        self.values[state * ACTIONS + action]
    }

    /// Sets Q(s, a) (for tests and hand-built tables); visit counts are unchanged.
    pub fn set(&mut self, state: usize, action: usize, value: f32) {
        self.values[state * ACTIONS + action] = value;
    }

    /// argmax_a Q(s, a) (eq. 12); ties go to the lowest action index, so the greedy policy is a
    /// pure function of the table.
    pub fn greedy(&self, state: usize) -> usize {
        let row = self.row(state);
        let mut best = 0;
        for a in 1..ACTIONS {
            if row[a] > row[best] {
                best = a;
            }
        }
        best
    }

    /// max_a Q(s, a).
    pub fn max(&self, state: usize) -> f32 {
        self.row(state)
            .iter()
            .copied()
            .fold(f32::NEG_INFINITY, f32::max)
    }

    /// Epsilon-greedy: with probability `epsilon` a uniformly random action, else the greedy one.
    /// Always draws the coin from `rng`, so the stream position does not depend on the table.
    pub fn epsilon_greedy(&self, state: usize, epsilon: f64, rng: &mut dyn RngCore) -> usize {
        if rng.random::<f64>() < epsilon {
            rng.random_range(0..ACTIONS)
        } else {
            self.greedy(state)
        }
    }

    /// The eq. 13 update of Q(s, a) after reward r. `next_state` is s', or `None` when the step
    /// terminated the task: then nothing is bootstrapped. A truncated step (cut off from outside
    /// the task) still has an s' and passes `Some`.
    #[inline]
    pub fn update(
        &mut self,
        state: usize,
        action: usize,
        reward: f32,
        next_state: Option<usize>,
        rule: UpdateRule,
    ) -> Update {
        // eq. 13: Q(s,a) <- Q(s,a) + lr [r + omega max_a' Q(s',a') - Q(s,a)], with no bootstrap
        // past a terminal state (its value is 0 by definition, whatever the row of s' holds).
        let bootstrap = next_state.map_or(0.0, |next| self.max(next));
        let target = reward + rule.discount * bootstrap;
        let i = state * ACTIONS + action;
        let td_error = target - self.values[i];
        self.values[i] += rule.learning_rate * td_error;
        self.record_visit(state, i);
        Update {
            td_error,
            value: self.values[i],
        }
    }

    fn record_visit(&mut self, state: usize, i: usize) {
        if self.visits[i] == 0 {
            let row = &self.visits[state * ACTIONS..(state + 1) * ACTIONS];
            if row.iter().all(|&v| v == 0) {
                self.visited_states += 1;
            }
        }
        self.visits[i] = self.visits[i].saturating_add(1);
    }

    /// Share of states with at least one updated entry.
    pub fn coverage(&self) -> f64 {
        if self.states == 0 {
            0.0
        } else {
            self.visited_states as f64 / self.states as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const PAPER: UpdateRule = UpdateRule {
        learning_rate: 0.1,
        discount: 0.9,
    };
    const HALVES: UpdateRule = UpdateRule {
        learning_rate: 0.5,
        discount: 0.5,
    };

    #[test]
    fn eq13_by_hand_on_two_states() {
        // Two states; Q(1, .) = [0, 2, -1, 0.5, 0]. lr = 0.1, omega = 0.9, r = 1.
        let mut q = QValues::new(2);
        for (a, v) in [0.0, 2.0, -1.0, 0.5, 0.0].into_iter().enumerate() {
            q.set(1, a, v);
        }
        q.set(0, 3, 0.4);
        // Not terminal: target = 1 + 0.9 * 2 = 2.8; Q = 0.4 + 0.1 * (2.8 - 0.4) = 0.64.
        let u = q.update(0, 3, 1.0, Some(1), PAPER);
        assert!((u.td_error - 2.4).abs() < 1e-6, "{u:?}");
        assert!((q.get(0, 3) - 0.64).abs() < 1e-6, "{}", q.get(0, 3));
        assert_eq!(u.value, q.get(0, 3));
        // Terminal: target = 1; Q = 0.64 + 0.1 * (1 - 0.64) = 0.676.
        let u = q.update(0, 3, 1.0, None, PAPER);
        assert!((u.td_error - 0.36).abs() < 1e-6, "{u:?}");
        assert!((q.get(0, 3) - 0.676).abs() < 1e-6, "{}", q.get(0, 3));
        // Only the updated entry moved, and it was counted twice.
        assert_eq!(q.row(1), &[0.0, 2.0, -1.0, 0.5, 0.0]);
        assert_eq!(q.visits()[3], 2);
        assert_eq!(q.visits().iter().sum::<u32>(), 2);
        assert_eq!(q.coverage(), 0.5);
    }

    #[test]
    fn terminated_and_truncated_targets_differ() {
        // A truncated step is an ordinary step for the update: it bootstraps from s'.
        let mut ended = QValues::new(2);
        let mut cut = QValues::new(2);
        for q in [&mut ended, &mut cut] {
            q.set(1, 2, 5.0);
        }
        ended.update(0, 0, -1.0, None, HALVES);
        cut.update(0, 0, -1.0, Some(1), HALVES);
        assert_eq!(ended.get(0, 0), -0.5); // 0.5 * (-1)
        assert_eq!(cut.get(0, 0), 0.75); // 0.5 * (-1 + 0.5 * 5)
    }

    #[test]
    fn greedy_breaks_ties_towards_the_lowest_index() {
        let mut q = QValues::new(1);
        assert_eq!(q.greedy(0), 0);
        q.set(0, 2, 1.0);
        q.set(0, 4, 1.0);
        assert_eq!(q.greedy(0), 2);
        q.set(0, 1, -0.5);
        assert_eq!(q.greedy(0), 2);
        assert_eq!(q.max(0), 1.0);
    }

    #[test]
    fn epsilon_greedy_explores_at_the_asked_rate() {
        let mut q = QValues::new(1);
        q.set(0, 3, 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        assert!((0..1000).all(|_| q.epsilon_greedy(0, 0.0, &mut rng) == 3));
        let off = (0..20_000)
            .filter(|_| q.epsilon_greedy(0, 0.5, &mut rng) != 3)
            .count() as f64
            / 20_000.0;
        // Exploring half the time, 4 of 5 random picks leave the greedy action: 0.4.
        assert!((off - 0.4).abs() < 0.02, "{off}");
    }

    #[test]
    fn from_parts_checks_sizes_and_recounts_coverage() {
        assert!(QValues::from_parts(3, vec![0.0; 15], vec![0; 14]).is_none());
        assert!(QValues::from_parts(3, vec![0.0; 10], vec![0; 15]).is_none());
        let mut visits = vec![0; 15];
        visits[7] = 4;
        let q = QValues::from_parts(3, vec![0.0; 15], visits).unwrap();
        assert!((q.coverage() - 1.0 / 3.0).abs() < 1e-12);
        assert!(q.check_finite().is_ok());
        let mut values = vec![0.0; 15];
        values[7] = f32::NAN;
        let q = QValues::from_parts(3, values, vec![0; 15]).unwrap();
        assert_eq!(
            q.check_finite().unwrap_err(),
            "table value of state 1, action 2 must be finite, got NaN"
        );
    }
}

//! The one-slot cache of each game's last observation and its table state.

use super::{Discretizer, FittedDiscretizer};

/// The state of the last observation discretized. A step's `act` and `learn` see the same
/// observation (and the next step's `act` sees this step's s'), so with this one slot each env step
/// discretizes once. The key is the observation's exact bits, so a hit can never be wrong.
#[derive(Debug, Clone)]
pub(super) struct StateCache {
    observation: Vec<f32>,
    state: usize,
    valid: bool,
}

impl StateCache {
    pub(super) fn new(observation_size: usize) -> Self {
        StateCache {
            observation: vec![0.0; observation_size],
            state: 0,
            valid: false,
        }
    }

    #[inline]
    pub(super) fn state_of(&mut self, discretizer: &FittedDiscretizer, obs: &[f32]) -> usize {
        let same = self.valid
            && self.observation.len() == obs.len()
            && self
                .observation
                .iter()
                .zip(obs)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        if same {
            return self.state;
        }
        let state = discretizer.state(obs);
        self.valid = self.observation.len() == obs.len();
        if self.valid {
            self.observation.copy_from_slice(obs);
            self.state = state;
        }
        state
    }
}

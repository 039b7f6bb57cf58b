//! PQN's settings (the `[pqn]` table of a config file), a doc line per field, and their checked
//! form: a learner is only ever built from [`PqnSettings`], which [`PqnConfig::check`] alone makes.

use crate::learn::linear::LinearSchedule;
use serde::{Deserialize, Serialize};

/// Most environments PQN may collect from at once (`envs`).
pub const MAX_ENVS: usize = 4096;
/// Longest rollout, env steps per environment (`rollout_steps`).
pub const MAX_ROLLOUT_STEPS: usize = 4096;

/// PQN settings. Every field has a default (the reference implementation's MinAtar settings
/// where it has one, `docs/learners.md`); unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PqnConfig {
    /// N, the games stepped together, one batched forward pass over them per step.
    pub envs: usize,
    /// T, env steps per game in a rollout; targets and updates come once per rollout.
    pub rollout_steps: usize,
    /// Hidden layer widths, each followed by a LayerNorm and ReLU.
    pub hidden: Vec<usize>,
    /// omega, the discount per env step.
    pub discount: f32,
    /// lambda of the Q(lambda) returns (0: one-step targets, 1: Monte-Carlo returns).
    pub lambda: f32,
    /// E, passes over a rollout's transitions per update.
    pub epochs: usize,
    /// M, minibatches each pass is split into.
    pub minibatches: usize,
    /// Adam step size at the start.
    pub learning_rate: f32,
    /// Adam step size once `learning_rate_decay_steps` env steps are played (linear in between).
    pub learning_rate_end: f32,
    /// Env steps of the step-size decay.
    pub learning_rate_decay_steps: u64,
    /// Global gradient L2-norm clip of each minibatch update.
    pub grad_clip_norm: f32,
    /// Exploration at the start.
    pub epsilon_start: f64,
    /// Exploration floor.
    pub epsilon_end: f64,
    /// Env steps over which epsilon falls linearly from start to end.
    pub epsilon_decay_steps: u64,
    /// Rewards are multiplied by this before they are learned from.
    pub reward_scale: f32,
    /// k, env steps each decision holds its action for (`learn::held`).
    pub decision_interval: usize,
    /// Threads the batched simulator steps the N games on (the results do not depend on it; the
    /// network's passes stay on the trainer's thread).
    pub threads: usize,
}

impl Default for PqnConfig {
    fn default() -> Self {
        PqnConfig {
            envs: 128,
            rollout_steps: 32,
            hidden: vec![64, 64],
            // The paper's omega (the reference implementation's is 0.99, the tuned slow preset's).
            discount: 0.9,
            lambda: 0.65,
            epochs: 2,
            minibatches: 32,
            learning_rate: 5e-4,
            learning_rate_end: 0.0,
            learning_rate_decay_steps: 10_000_000,
            grad_clip_norm: 10.0,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay_steps: 1_000_000,
            reward_scale: 1.0,
            decision_interval: 1,
            threads: 1,
        }
    }
}

/// A PQN setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("pqn.{key} {message}")]
pub struct PqnConfigError {
    pub key: &'static str,
    pub message: String,
}

/// [`PqnConfig`] checked: every value in range. Read through `Deref`.
#[derive(Debug, Clone, PartialEq)]
pub struct PqnSettings(PqnConfig);

impl std::ops::Deref for PqnSettings {
    type Target = PqnConfig;
    fn deref(&self) -> &PqnConfig {
        &self.0
    }
}

impl PqnConfig {
    /// Whether these are the defaults (a config file leaves the table out).
    pub fn is_default(&self) -> bool {
        *self == PqnConfig::default()
    }

    /// Checks every value; the error names the key and the value.
    pub fn check(&self) -> Result<PqnSettings, PqnConfigError> {
        let bad = |key, message: String| Err(PqnConfigError { key, message });
        use crate::learn::held::MAX_DECISION_INTERVAL;
        use crate::learn::nn::{MAX_HIDDEN_LAYERS, MAX_WIDTH};
        if self.hidden.is_empty()
            || self.hidden.len() > MAX_HIDDEN_LAYERS
            || self.hidden.iter().any(|w| !(2..=MAX_WIDTH).contains(w))
        {
            return bad(
                "hidden",
                format!(
                    "must have 1 to {MAX_HIDDEN_LAYERS} layers of 2 to {MAX_WIDTH} units (a LayerNorm of one unit is constant), got {:?}",
                    self.hidden
                ),
            );
        }
        for (key, v, range) in [
            ("envs", self.envs, 1..=MAX_ENVS),
            ("rollout_steps", self.rollout_steps, 1..=MAX_ROLLOUT_STEPS),
            ("epochs", self.epochs, 1..=1000),
            ("threads", self.threads, 1..=256),
            (
                "minibatches",
                self.minibatches,
                1..=MAX_ENVS * MAX_ROLLOUT_STEPS,
            ),
            (
                "decision_interval",
                self.decision_interval,
                1..=MAX_DECISION_INTERVAL,
            ),
        ] {
            if !range.contains(&v) {
                return bad(
                    key,
                    format!("must be in {}..={}, got {v}", range.start(), range.end()),
                );
            }
        }
        for (key, v) in [("discount", self.discount), ("lambda", self.lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(key, format!("must be in [0, 1], got {v}"));
            }
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                format!("must be > 0, got {}", self.learning_rate),
            );
        }
        if !(self.learning_rate_end.is_finite()
            && (0.0..=self.learning_rate).contains(&self.learning_rate_end))
        {
            return bad(
                "learning_rate_end",
                format!(
                    "must be in [0, learning_rate], got {}",
                    self.learning_rate_end
                ),
            );
        }
        if self.grad_clip_norm.is_nan() || self.grad_clip_norm <= 0.0 {
            return bad(
                "grad_clip_norm",
                format!("must be > 0, got {}", self.grad_clip_norm),
            );
        }
        if !(self.reward_scale.is_finite() && self.reward_scale > 0.0) {
            return bad(
                "reward_scale",
                format!("must be > 0, got {}", self.reward_scale),
            );
        }
        for (key, v) in [
            ("learning_rate_decay_steps", self.learning_rate_decay_steps),
            ("epsilon_decay_steps", self.epsilon_decay_steps),
        ] {
            if v == 0 {
                return bad(key, "must be >= 1, got 0".into());
            }
        }
        for (key, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(key, format!("must be in [0, 1], got {v}"));
            }
        }
        Ok(PqnSettings(self.clone()))
    }
}

impl PqnSettings {
    /// Layer sizes for an observation of `inputs` numbers.
    pub fn sizes(&self, inputs: usize) -> Vec<usize> {
        let mut sizes = vec![inputs];
        sizes.extend(&self.hidden);
        sizes.push(crate::sim::Action::COUNT);
        sizes
    }

    /// epsilon after `env_steps` env steps (linear decay, then the floor).
    pub fn epsilon(&self, env_steps: u64) -> f64 {
        LinearSchedule::new(
            self.epsilon_start,
            self.epsilon_end,
            self.epsilon_decay_steps,
        )
        .at(env_steps)
    }

    /// The Adam step size after `env_steps` env steps (linear decay, then the end value).
    pub fn learning_rate(&self, env_steps: u64) -> f32 {
        // In f64, the end given back exactly (an f32 widened and narrowed).
        LinearSchedule::new(
            f64::from(self.learning_rate),
            f64::from(self.learning_rate_end),
            self.learning_rate_decay_steps,
        )
        .at(env_steps) as f32
    }

    /// The settings as given.
    pub fn config(&self) -> &PqnConfig {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impossible_values_are_refused_by_name() {
        assert!(PqnConfig::default().check().is_ok());
        for (edit, key) in [
            (
                PqnConfig {
                    envs: 0,
                    ..Default::default()
                },
                "pqn.envs",
            ),
            (
                PqnConfig {
                    lambda: 1.5,
                    ..Default::default()
                },
                "pqn.lambda",
            ),
            (
                PqnConfig {
                    hidden: vec![64, 1],
                    ..Default::default()
                },
                "pqn.hidden",
            ),
            (
                PqnConfig {
                    decision_interval: 0,
                    ..Default::default()
                },
                "pqn.decision_interval",
            ),
            (
                PqnConfig {
                    learning_rate_end: 1.0,
                    ..Default::default()
                },
                "pqn.learning_rate_end",
            ),
            (
                PqnConfig {
                    grad_clip_norm: f32::NAN,
                    ..Default::default()
                },
                "pqn.grad_clip_norm",
            ),
        ] {
            let err = edit.check().unwrap_err().to_string();
            assert!(err.starts_with(key), "{err}");
        }
    }

    /// By hand: epsilon 1 -> 0.05 over 1M steps is 0.525 at 500k; the step size 5e-4 -> 0 over
    /// 10M is 2.5e-4 at 5M and stays 0 after.
    #[test]
    fn schedules_are_linear_then_flat() {
        let s = PqnConfig::default().check().unwrap();
        assert!((s.epsilon(500_000) - 0.525).abs() < 1e-12);
        assert_eq!(s.epsilon(5_000_000), 0.05);
        assert!((s.learning_rate(5_000_000) - 2.5e-4).abs() < 1e-9);
        assert_eq!(s.learning_rate(20_000_000), 0.0);
    }
}

//! What a training run records of its episodes: how each ended, the finished episode's row of
//! `metrics.csv`, and each environment's episode in progress.

use crate::scenario::Phase;
use crate::sim::{Outcome, World};
use serde::{Deserialize, Serialize};

/// How a training episode ended: the game's three ends, or cut off by the step budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EpisodeEnd {
    /// A pursuer came within the capture radius.
    Captured,
    /// The regime's success.
    Escaped,
    /// Fast regime: the horizon came first.
    Timeout,
    /// The run's step budget ended the episode; it counts in no rate.
    Truncated,
}

impl EpisodeEnd {
    pub fn as_str(self) -> &'static str {
        match self {
            EpisodeEnd::Captured => "captured",
            EpisodeEnd::Escaped => "escaped",
            EpisodeEnd::Timeout => "timeout",
            EpisodeEnd::Truncated => "truncated",
        }
    }

    /// The regime's success (`escaped`).
    pub fn is_success(self) -> bool {
        self == EpisodeEnd::Escaped
    }

    /// The episode ended inside the task (not cut off by the budget), so it counts in rates.
    pub fn is_complete(self) -> bool {
        self != EpisodeEnd::Truncated
    }

    /// The game's outcome, for an episode the game ended.
    pub fn outcome(self) -> Option<Outcome> {
        match self {
            EpisodeEnd::Captured => Some(Outcome::Captured),
            EpisodeEnd::Escaped => Some(Outcome::Escaped),
            EpisodeEnd::Timeout => Some(Outcome::Timeout),
            EpisodeEnd::Truncated => None,
        }
    }
}

impl From<Outcome> for EpisodeEnd {
    fn from(o: Outcome) -> Self {
        match o {
            Outcome::Captured => EpisodeEnd::Captured,
            Outcome::Escaped => EpisodeEnd::Escaped,
            Outcome::Timeout => EpisodeEnd::Timeout,
        }
    }
}

/// One finished training episode: a row of a run's `metrics.csv` (the field order is the
/// column order) and what the dashboard plots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// 0-based episode index.
    pub episode: u64,
    /// Env steps so far, this episode included.
    pub env_steps: u64,
    #[serde(rename = "return")]
    pub episode_return: f64,
    /// Steps in this episode.
    pub length: u32,
    pub outcome: EpisodeEnd,
    pub epsilon: f64,
    /// Mean TD loss over the episode's updates (empty if none).
    pub td_loss: Option<f64>,
    /// Mean Q of the episode's updates (empty if none).
    pub q_mean: Option<f64>,
    /// Reward phase the episode was played in.
    pub phase: Phase,
    /// Seconds of training so far (summed over resumed sessions), to the millisecond; the run
    /// folder stamps it (the trainer leaves 0). The one column that differs between two runs of
    /// the same command.
    pub wall_s: f64,
}

impl EpisodeRecord {
    /// The episode reached the regime's success.
    pub fn is_success(&self) -> bool {
        self.outcome.is_success()
    }

    /// The episode ended inside the task, so it counts in rates.
    pub fn is_complete(&self) -> bool {
        self.outcome.is_complete()
    }
}

/// One environment's episode in progress: its steps, return, loss sums, and the env's world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvEpisode {
    pub episode_steps: u32,
    pub episode_return: f64,
    pub loss_sum: f64,
    pub q_sum: f64,
    pub updates_in_episode: u64,
    pub world: World,
    /// The seed the episode started from; on restore it gives back the start distances of the
    /// fast-regime rule.
    pub episode_seed: u64,
}

impl EnvEpisode {
    pub(super) fn start(world: World, episode_seed: u64) -> Self {
        EnvEpisode {
            episode_steps: 0,
            episode_return: 0.0,
            loss_sum: 0.0,
            q_sum: 0.0,
            updates_in_episode: 0,
            world,
            episode_seed,
        }
    }
}

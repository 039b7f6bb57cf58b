//! The round a batched step plays ahead of the trainer, and how a checkpoint keeps it: several
//! environments are stepped in one call at a round's start and handed out one by one, so a state
//! saved mid-round has environments already stepped (`CHECKPOINT_V3_ROUND`, `docs/formats.md`).

use super::games::Games;
use super::{Trainer, TrainerState};
use crate::scenario::Scenario;
use crate::sim::World;
use serde::{Deserialize, Serialize};

/// What a round's batched step has played ahead of the trainer: environments `next_env..` are
/// already stepped (their worlds after the step, their results), while the trainer's state still
/// shows them before it. A checkpoint taken mid-round keeps it (checkpoint format
/// `CHECKPOINT_V3_ROUND`, `docs/formats.md`), so a resume hands out the same results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoundAhead {
    /// Each stepped environment's world after the step, environment `next_env` first.
    pub worlds: Vec<World>,
    /// Their observations after the step, end to end.
    pub observations: Vec<f32>,
    pub rewards: Vec<f64>,
    /// [`crate::sim::batch::outcome_code`] of each.
    pub outcomes: Vec<u8>,
}

impl Trainer {
    /// Puts back the part of a round that its batched step played ahead of a mid-round state.
    pub(super) fn resume_round(&mut self, round: Option<RoundAhead>) {
        let j = self.state.next_env;
        if j == 0 || matches!(self.games, Games::One(_)) {
            return;
        }
        let n = self.scenario().observation_size();
        match round {
            Some(round) => {
                let Games::Batch {
                    batch,
                    observations,
                    rewards,
                    terminated,
                    outcomes,
                    ..
                } = &mut self.games
                else {
                    unreachable!("a batch, checked above")
                };
                // Environments before `j` have had their turn: their observation lives in the
                // batch's buffer until the round's end (`Trainer::obs`).
                observations[..j * n].copy_from_slice(&self.obs[..j * n]);
                for (k, i) in (j..self.state.envs()).enumerate() {
                    let row = &mut observations[i * n..(i + 1) * n];
                    let seed = self.state.in_progress[i].episode_seed;
                    batch.restore_env(i, seed, round.worlds[k], row);
                    row.copy_from_slice(&round.observations[k * n..(k + 1) * n]);
                    rewards[i] = round.rewards[k];
                    outcomes[i] = round.outcomes[k];
                    terminated[i] = round.outcomes[k] != 0;
                }
            }
            None => {
                self.games.step_round(&self.state.round_actions);
                // Environments before `j` had had their turn: put them back as they were, their
                // observation where a mid-round one lives (`Trainer::obs`).
                let mut row = vec![0.0; n];
                for i in 0..j {
                    let episode = &self.state.in_progress[i];
                    let world = (episode.world.step > 0).then_some(episode.world);
                    self.games.start(i, episode.episode_seed, world, &mut row);
                    if let Games::Batch { observations, .. } = &mut self.games {
                        observations[i * n..(i + 1) * n].copy_from_slice(&row);
                    }
                }
            }
        }
    }

    /// What the round in progress has played ahead of the state (`None` between rounds, and
    /// with one environment): with [`Trainer::state`], everything a resume needs.
    pub fn round_ahead(&self) -> Option<RoundAhead> {
        let j = self.state.next_env;
        let Games::Batch {
            batch,
            observations,
            rewards,
            outcomes,
            ..
        } = &self.games
        else {
            return None;
        };
        if j == 0 {
            return None;
        }
        let (k, n) = (self.state.envs(), batch.observation_size());
        Some(RoundAhead {
            worlds: (j..k).map(|i| batch.world(i)).collect(),
            observations: observations[j * n..].to_vec(),
            rewards: rewards[j..].to_vec(),
            outcomes: outcomes[j..].to_vec(),
        })
    }

    /// Whether a round ahead fits this state: one entry per environment still to take its turn,
    /// each world of the scenario's pursuers and finite, each outcome a known code.
    pub fn check_round(
        scenario: &Scenario,
        state: &TrainerState,
        round: &RoundAhead,
    ) -> Result<(), String> {
        let ahead = state.envs().saturating_sub(state.next_env);
        let n = scenario.observation_size();
        if state.next_env == 0
            || round.worlds.len() != ahead
            || round.rewards.len() != ahead
            || round.outcomes.len() != ahead
            || round.observations.len() != ahead * n
        {
            return Err("the round played ahead does not fit the environments in progress".into());
        }
        let finite = round.worlds.iter().all(|w| {
            w.pursuer_count() == scenario.pursuers
                && std::iter::once(&w.evader).chain(w.pursuers()).all(|a| {
                    a.pos.x.is_finite()
                        && a.pos.y.is_finite()
                        && a.vel.x.is_finite()
                        && a.vel.y.is_finite()
                })
        });
        if !finite
            || round.rewards.iter().any(|r| !r.is_finite())
            || round.outcomes.iter().any(|&o| o > 3)
            || round.observations.iter().any(|o| !o.is_finite())
        {
            return Err("the round played ahead holds a damaged world, reward or outcome".into());
        }
        Ok(())
    }
}
